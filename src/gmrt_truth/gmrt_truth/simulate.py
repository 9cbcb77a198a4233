"""Simulate a case, record it as a bag, and return its truth (JSON-able)."""
from __future__ import annotations

import copy
import math
import time
from pathlib import Path

import numpy as np

from .axis import load_axis
from .bag import write_bag
from .cases import TEST_KIND, Case
from .daq import sample
from .effects import POSITION_TESTS, Setup, form
from .excitation import doctor_spec, signal
from .run import Drive, simulate
from .servo import Encoder
from .wind import Gusts

__all__ = ['simulate_case', 'run_case', 'build', 'recording']

WIND_RATE = 20.0        # Hz, wind/torque samples


def build(case: Case, config_path: str):
    """(nominal axis, truth axis, setup, effects with their solved params, drive, generator signal, wind)."""
    nominal = load_axis(config_path)
    axis = nominal.copy()
    setup = Setup()
    effects = copy.deepcopy(case.effects)
    for e in effects:
        form(e['family'], e['form']).apply(axis, e['params'], setup)
        e['description'] = form(e['family'], e['form']).describe(e['params'])
    t = case.test
    gen = signal(t['signal']) if t.get('signal') else None
    ref = signal(t['reference']) if t.get('reference') else None
    wind_spec = t.get('wind') or setup.disturbance
    wind = None
    if wind_spec:
        wind = Gusts(wind_spec['mean_speed'], wind_spec['turbulence'], wind_spec['k_w'], wind_spec['seed'])
    drive = Drive(duration=float(t['duration']), test=gen, reference=ref,
                  wind=wind.interpolated(float(t['duration'])) if wind else None,
                  initial=t['initial'], theta0=float(t['theta0']), rate=float(t['rate']))
    return nominal, axis, setup, effects, drive, gen, wind


def recording(case: Case, axis, setup: Setup, run, gen, wind) -> dict:
    """What the bag holds: the DAQ channels, the servo ticks, the wind if it was recorded."""
    daq = dict(case.daq)
    daq['gain'] = {**daq.get('gain', {}), **setup.daq_gain}
    daq['offset'] = {**daq.get('offset', {}), **setup.daq_offset}
    position = case.test['kind'] in POSITION_TESTS
    s = sample(run, daq, float(case.test['duration']), None if position else gen)
    enc = Encoder(axis.digital['encoder_bits'], axis.digital['encoder_rounding'], axis.digital['encoder_offset'])
    rec = {'t': s['t'], 'V_tacho': s['V_tacho'], 'V_tacho_b': s['V_tacho_b'], 'I_a_a': s['I_a_a'],
           'I_a_b': s['I_a_b'], 'V_cmd': s['V_cmd'], 't_V_cmd': s['t_V_cmd'],
           'encoder_at_t': enc.read(s['theta_c']), 'encoder_lsb': enc.lsb or 2 * math.pi / (1 << 17),
           't_tick': run.t_tick, 'encoder': run.encoder, 'demand': run.demand,
           'theta_ref': run.theta_ref if position else None,
           'controller': 'position_loop' if position else 'none',
           'test_input': None if position else s['test_input']}
    if wind is not None and setup.wind_recorded and case.test.get('wind'):
        tw = np.arange(0.0, float(case.test['duration']), 1.0 / WIND_RATE)
        rec['t_wind'], rec['wind'], rec['wind_speed'] = tw, wind(tw), wind.speed(tw)
    return rec


def _scenario(case: Case) -> dict:
    t = case.test
    position = t['kind'] in POSITION_TESTS
    sc = {'name': f"truth {t['kind']}", 'description': 'recorded by gmrt_truth (independent simulator)',
          'duration': float(t['duration']), 'initial': t['initial'],
          'controller': 'position_loop' if position else 'none'}
    if t.get('give_spec'):
        spec = doctor_spec(t['reference'] if position else t['signal'])
        if spec is not None:
            sc['reference' if position else 'test_input'] = spec
    return sc


def run_case(case: Case, config_path: str):
    """Simulate `case` and record it: (truth without the bag's name, recording dict, run)."""
    t0 = time.perf_counter()
    nominal, axis, setup, effects, drive, gen, wind = build(case, config_path)
    run = simulate(axis, drive)
    rec = recording(case, axis, setup, run, gen, wind)
    lib, ool = [], []
    for e in effects:
        f = form(e['family'], e['form'])
        entry = {'family': e['family'], 'form': e['form'], 'description': e['description'],
                 'where': f.where, 'doctor_form': f.doctor,
                 'physical': _jsonable(f.physical(nominal, axis, e['params'], run)), 'params': _jsonable(e['params'])}
        (ool if e['family'] == 'out_of_library' else lib).append(entry)
    truth = {'category': case.category, 'effects': lib, 'out_of_library': ool, 'test': _jsonable(case.test),
             'test_kind': TEST_KIND[case.test['kind']], 'daq': _jsonable(case.daq), 'seed': case.seed,
             'events': run.events, 'duration': float(case.test['duration']),
             'seconds': time.perf_counter() - t0, 'simulation_seconds': run.seconds,
             'simulation_cpu_seconds': run.cpu_seconds}
    return truth, rec, run


def simulate_case(case: Case, config_path: str, bag_path: str, visibility: bool = False) -> dict:
    """Simulate `case` on the axis of `config_path`, write the bag to `bag_path` (atomically),
    and return the truth: {'effects': [{family, form, description, physical, params}],
    'out_of_library': [...], 'test', 'daq', 'seconds', ...} (see the package docstring).
    `case` may also be the dict of a Case (``json.loads(case.to_json())``). `visibility`: add
    'visibility', each effect's signature against the noise (:mod:`gmrt_truth.visibility`; one
    more simulation per effect)."""
    t0 = time.perf_counter()
    if isinstance(case, dict):          # a case read back from JSON
        case = Case(**case)
    if Path(bag_path).exists():
        raise FileExistsError(f'{bag_path} exists already; give a new bag path')
    truth, rec, _ = run_case(case, config_path)
    vis_s = 0.0
    if visibility:
        from .visibility import signatures
        t1 = time.perf_counter()
        truth['visibility'] = signatures(case, config_path, full=rec)
        vis_s = time.perf_counter() - t1
        truth['visibility_seconds'] = vis_s
    write_bag(bag_path, rec, _scenario(case), TEST_KIND[case.test['kind']])
    truth['bag'] = str(Path(bag_path))
    truth['seconds'] = time.perf_counter() - t0 - vis_s      # the recording's own (without the signatures)
    return truth


def _jsonable(v):
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, (np.floating, float)):
        return float(v)
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, np.bool_):
        return bool(v)
    return v
