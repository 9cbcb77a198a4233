"""One run of the wind study: an antenna tracking in gusts under one controller.

The sweep's run function (``gmrt_study.runs:run_case``, for gmrt_sweep). The project's
batch simulator (gmrt_sim.batch: the full nonlinear axis, friction, current and DAC limits,
DAC and encoder quantization) tracks a ramp at `rate_arcsec_s` from steady tracking while
the gust torque of `wind_model` at `speed_kmh` acts on the dish; the first `warmup_s` are
dropped (the loop settles from its steady start into the gusts), the rest, sampled at
20 Hz, gives the pointing error e = theta_ref - theta_c (the dish against the reference).

The set-up per antenna and controller (analog model, LQG design) is cached in the worker;
every run builds its controller and its gust afresh, so a result depends on its spec and
seed only.
"""
from __future__ import annotations

import functools
import json
import math
import warnings

import numpy as np

from gmrt_common.params import load_params, replace
from gmrt_study.fleet import FLEET_KEYS
from gmrt_study.gusts import GustModel
from gmrt_study.linear import ARCSEC, CONTROLLERS, controller_params, design_of
from gmrt_study.stats import run_stats

__all__ = ['run_case', 'HeldSeries', 'simulator_for', 'make_controller', 'RECORD_DT', 'tracking_run']

#: sample period of the recorded error (s): 20 Hz, the LQG tick (a multiple of both controllers' periods)
RECORD_DT = 0.05


class HeldSeries:
    """Samples held over `dt` each: value(t) = x[floor(t / dt)] (last sample after the end)."""

    def __init__(self, x: np.ndarray, dt: float):
        self.x, self.dt = np.asarray(x, float), float(dt)

    def __call__(self, t):
        i = np.minimum(np.floor(np.asarray(t, float) / self.dt + 1e-9).astype(np.int64), len(self.x) - 1)
        i = np.maximum(i, 0)
        return self.x[i] if np.ndim(t) else float(self.x[int(i)])


@functools.lru_cache(maxsize=8)
def _params(config: str, overrides: str, h: float):
    p = load_params(config)
    ch = dict(json.loads(overrides))
    ch['sim.h'] = h
    return replace(p, ch, source=f'{config} (study antenna)')


@functools.lru_cache(maxsize=8)
def _simulator(config: str, overrides: str, h: float):
    from gmrt_sim.batch import Simulator
    return Simulator(_params(config, overrides, h))


def simulator_for(spec: dict):
    """(Simulator, parameter set) of the case's antenna (cached per worker)."""
    ov = json.dumps(sorted((k, spec[k]) for k in FLEET_KEYS if k in spec))
    return _simulator(spec['config'], ov, float(spec['h_s'])), _params(spec['config'], ov, float(spec['h_s']))


def make_controller(p, spec: dict):
    """A fresh controller for the case: the classical loop, or the LQG (designed on the nominal set by default)."""
    c = spec['controller']
    if c not in CONTROLLERS:
        raise ValueError(f'controller must be one of {", ".join(CONTROLLERS)}, got {c!r}')
    if c == 'classical':
        return 'position_loop'
    from gmrt_lqg.controller import LqgController
    base = p if spec['design'] == 'antenna' else _params(spec['design_config'], '[]', float(spec['h_s']))
    return LqgController(controller_params(p, c), design_of(base, c))


def tracking_run(spec: dict, torque: np.ndarray, dt: float, duration: float, record_every: float = RECORD_DT):
    """Simulate the case's antenna tracking at its rate with `torque` (N m, held `dt`); returns the Result."""
    from gmrt_position_loop.commands import Ramp
    from gmrt_sim.batch import Scenario
    sim, p = simulator_for(spec)
    ref = Ramp(rate=float(spec['rate_arcsec_s']) / ARCSEC)
    sc = Scenario(duration=duration, reference=ref, wind=HeldSeries(torque, dt), controller=make_controller(p, spec),
                  initial='tracking', record_every=record_every)
    return sim.run(sc), ref, p


def run_case(spec: dict, seed: np.random.SeedSequence) -> dict:
    """Pointing statistics of one case (see the module docstring)."""
    warnings.simplefilter('ignore')        # scipy's conditioning notes from the Riccati route checks
    dur, warm = float(spec['duration_s']), float(spec['warmup_s'])
    if not (dur > warm >= 0):
        raise ValueError(f'duration_s ({dur}) must exceed warmup_s ({warm})')
    dt = float(spec['wind_dt_s'])
    n = int(math.ceil(dur / dt)) + 2
    model = GustModel(spec['wind_model'], float(spec['turbulence']), float(spec['length_m']),
                      float(spec['torque_coefficient']))
    if spec['speed_kmh'] > 0:
        tau, v = model.torque(float(spec['speed_kmh']), seed, dt, n)
    else:
        tau, v = np.zeros(n), np.zeros(n)
    r, ref, p = tracking_run(spec, tau, dt, dur)
    sel = r.t > warm + 1e-9
    e = (ref(r.t[sel]) - r.signal('theta_c')[sel]) * ARCSEC
    out = run_stats(e)
    tick = r.t_tick >= warm
    e_enc = (r.theta_ref[tick] - r.encoder[tick]) * ARCSEC
    i_max = p.effects.current_saturation.I_max if p.effects.current_saturation.enabled else math.inf
    ia = np.abs(r.signal('I_a')[sel])
    w = tau[int(warm / dt):int(dur / dt)]
    out.update({'rms_encoder_arcsec': float(np.sqrt(np.mean(e_enc ** 2))),
                'current_limited_fraction': float(np.mean(ia >= 0.99 * i_max)),
                'max_current_A': float(ia.max()),
                'torque_mean_kNm': float(w.mean() / 1e3), 'torque_std_kNm': float(w.std() / 1e3),
                'gust_std_ms': float(v[int(warm / dt):int(dur / dt)].std())})
    return out
