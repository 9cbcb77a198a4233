"""In-process runner of the node graph: the same cores, the same order, bit-identical to the ROS graph.

The ROS graph (``gmrt up``) runs the plant, drive, controllers, command source
and wind as processes exchanging messages in lockstep; this runner calls the
same ROS-free logic classes (:class:`gmrt_plant.plant_core.PlantLogic`,
:class:`gmrt_velocity_loop.drive_core.DriveLogic`,
:class:`gmrt_common.graph.ControllerHost`, :class:`gmrt_plant.wind.WindCore`)
in the order the lockstep protocol imposes, and records what each topic would
carry. A test holds the two equal, field for field.

Lockstep order, per exchange interval k (t_k = k x exchange period):

1. the plant publishes the measurement at t_k (and at base ticks the encoder sample);
2. at a base tick: the command source's reference and test-input chunk; every
   controller that ticks at t_k computes its demand from the encoder sample,
   the reference, the drive state at t_k (LQG: z) and the applied demand of the
   previous base tick; the drive applies the active controller's demand;
3. the drive computes interval k (current waveform) and its state at t_{k+1};
4. the plant integrates interval k with that waveform and the wind samples.

    from gmrt_sim.graph_scenario import load_scenario
    res = GraphRunner(load_scenario('config/scenarios/velocity_step.yaml')).run()
    res['plant/state']['omega_m']
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

from gmrt_common.graph import (TOPICS, ControllerHost, Rates, base_tick, controller_meas, controller_period,
                               demand_topic, make_controller, reference_at, seconds, test_chunk)
from gmrt_plant.mechanics import STATES as MECH_STATES
from gmrt_plant.plant_core import PlantLogic, rest_state
from gmrt_plant.wind import WindCore
from gmrt_position_loop.commands import from_spec
from gmrt_velocity_loop.bandwidth import effective
from gmrt_sim.graph_scenario import GraphScenario
from gmrt_velocity_loop.drive_core import STATES as DRIVE_STATES
from gmrt_velocity_loop.drive_core import DriveLogic

__all__ = ['GraphRunner', 'GraphResult', 'initial_conditions', 'graph_rates', 'controllers_of', 'FIELDS']

#: fields recorded per topic (the message fields, plus t = header stamp in s)
FIELDS = {
    TOPICS['measurement']: ('step', 'tacho_a', 'tacho_b', 'current_a', 'current_b', 'encoder_counts',
                            'encoder_angle', 'interlock'),
    TOPICS['encoder']: ('step', 'tacho_a', 'tacho_b', 'current_a', 'current_b', 'encoder_counts',
                        'encoder_angle', 'interlock'),
    TOPICS['plant_state']: ('step',) + MECH_STATES + ('current', 'tau_friction', 'tau_wind', 'delta_mesh',
                                                      'in_gap', 'interlock'),
    TOPICS['current']: ('step', 'dt', 'current'),
    TOPICS['drive_state']: ('step', 'demand', 'v_cmd', 'e_a', 'i_a', 'v5', 'v6', 'w', 'z', 'clamped',
                            'saturated', 'safe_stop'),
    TOPICS['applied']: ('tick', 'demand', 'controller', 'safe_stop', 'fault', 'rejected'),
    TOPICS['reference']: ('tick', 'position'),
    TOPICS['test_input']: ('tick', 'dt', 'samples'),
    TOPICS['wind']: ('index', 'duration', 'torque', 'speed'),
    'demand': ('tick', 'demand', 'controller', 'active'),
}


def controllers_of(sc: GraphScenario) -> tuple[str, ...]:
    """Controllers the drive listens to in a scenario (whether or not their nodes run)."""
    return tuple(sc.graph.controllers)


def graph_rates(p, sc: GraphScenario) -> Rates:
    """The time grid of a scenario's graph (p: the effective parameter set)."""
    g = sc.graph
    periods = [controller_period(p, c) for c in ('position_loop',) + controllers_of(sc)]
    return Rates.from_hz(p.sim.h, g.exchange_rate, base_tick(periods), g.state_rate, g.wind_rate, g.clock_rate)


def initial_conditions(p, sc: GraphScenario, tau_w0: float = 0.0) -> dict:
    """Initial plant state, drive state and DAC demand of a scenario (p: effective parameters).

    'rest': everything at rest at theta0. 'tracking': the steady motion of the
    reference's rate (the batch simulator's :meth:`tracking_state`), split into
    the plant's mechanics states and the drive's electrical states.
    """
    if sc.initial == 'rest':
        return {'plant': [float(v) for v in rest_state(p, sc.theta0)], 'drive': [0.0] * len(DRIVE_STATES),
                'command': 0.0, 'reset': False}
    from gmrt_sim.batch import Simulator
    sim = Simulator(p)
    ref = from_spec(sc.reference)
    rate = float(getattr(ref, 'rate', 0.0))
    theta0 = float(np.asarray(ref(0.0))) if hasattr(ref, 'start') else sc.theta0
    x, vd0 = sim.tracking_state(rate, theta0, tau_w0)
    m = sim.model
    mech = [s for s in MECH_STATES if p.sim.load == 'antenna' or s in ('theta_m', 'omega_m')]
    plant = [float(x[m.state_index(s)]) for s in mech]
    drive = [float(x[m.state_index(s)]) for s in DRIVE_STATES]
    return {'plant': plant, 'drive': drive, 'command': float(vd0), 'reset': True}


class GraphResult(dict):
    """{topic: {field: array}}; every topic has 't' (s, the header stamp)."""

    def signal(self, topic: str, field: str) -> tuple[np.ndarray, np.ndarray]:
        d = self[topic]
        return d['t'], d[field]


class _Recorder:
    def __init__(self):
        self.rows: dict[str, list] = {}

    def add(self, topic: str, t_ns: int, *values) -> None:
        self.rows.setdefault(topic, []).append((t_ns,) + values)

    def result(self) -> GraphResult:
        out = GraphResult()
        for topic, rows in self.rows.items():
            fields = FIELDS['demand'] if topic.endswith('/demand') else FIELDS[topic]
            cols = list(zip(*rows))
            d = {'t': np.array(cols[0], dtype=np.int64) / 1e9}
            for name, col in zip(fields, cols[1:]):
                if col and isinstance(col[0], np.ndarray):
                    d[name] = np.stack(col)
                elif col and isinstance(col[0], str):
                    d[name] = np.array(col, dtype=object)
                else:
                    d[name] = np.array(col)
            out[topic] = d
        return out


class GraphRunner:
    """Runs a scenario's graph in one process (lockstep semantics)."""

    def __init__(self, sc: GraphScenario, record_fast: bool = True,
                 inputs: dict | None = None):
        """`inputs`: recorded open-loop inputs to drive the run with instead of the scenario's sources
        ({'reference': {t_ns: rad}, 'test_input': {t_ns: samples}, 'wind': {index: torque},
        'switches': [(t, name)]}), as `gmrt replay` takes them from a bag."""
        self.sc = sc
        self.params = sc.params
        self.p = effective(sc.params)
        self.rates = graph_rates(self.p, sc)
        self.record_fast = record_fast
        self.inputs = inputs or {}

    def run(self, progress: Callable[[float], None] | None = None) -> GraphResult:
        sc, p, r = self.sc, self.p, self.rates
        g = sc.graph
        periods = {c: controller_period(p, c) for c in controllers_of(sc)}
        names = tuple(c for c in ('position_loop', 'lqg') if sc.has(c))     # the controllers that run here
        wind = None
        if sc.wind is not None:
            w = sc.wind
            wind = WindCore(w['mean_speed'], w['turbulence'], w['torque_coefficient'], int(w['seed']),
                            seconds(r.wind))
        wind_rec = self.inputs.get('wind')
        plant = PlantLogic(p, r, g.current_limit, wind_expected=wind is not None or wind_rec is not None)
        # the first wind sample is needed for the initial condition (steady tracking against it)
        wind_buf: list[tuple[float, float]] = []

        def wind_sample(i: int) -> tuple[float, float]:
            while len(wind_buf) <= i:
                if wind_rec is not None:
                    wind_buf.append((float(wind_rec.get(len(wind_buf), 0.0)), math.nan))
                else:
                    wind_buf.append(wind.sample())
            return wind_buf[i]

        tau0 = wind_sample(0)[0] if plant.wind_expected else 0.0
        init = initial_conditions(p, sc, tau0)
        plant.core.x[:] = init['plant']
        schedule = self.inputs.get('switches', sc.switches)
        drive = DriveLogic(p, r, periods, sc.controller, g.tacho_mode, init['drive'], init['command'],
                           schedule=schedule, test_expected=sc.has('command_source'),
                           input_timeout=g.input_timeout)
        hosts = {c: ControllerHost(c, make_controller(c, p), p.position_loop.dac_range) for c in names}
        ref_src = from_spec(sc.reference)
        test_src = from_spec(sc.test_input)
        ref_rec = self.inputs.get('reference')
        test_rec = self.inputs.get('test_input')
        rec = _Recorder()
        T_ms, T_enc, T_ps, T_cur, T_ds = (TOPICS[k] for k in ('measurement', 'encoder', 'plant_state', 'current',
                                                              'drive_state'))
        n_int = int(math.ceil(round(sc.duration * 1e9) / r.exchange - 1e-9))
        applied_prev = None
        next_wind = 0
        #: replay: the recorded demands of controllers this process cannot run (fed open-loop), and the
        #: recorded safe stops (a wall-clock decision of the drive) and their resets, by tick
        fed = {c: d for c, d in self.inputs.get('demands', {}).items() if c not in hosts}
        stops = dict(self.inputs.get('safe_stops', {}))

        def drive_state_row(t_ns: int, k: int) -> None:
            d = drive.core.state_dict()
            rec.add(T_ds, t_ns, k, d['demand'], d['v_cmd'], d['e_a'], d['i_a'], d['v5'], d['v6'], d['w'], d['z'],
                    d['clamped'], d['saturated'], d['safe_stop'])

        drive_state_row(0, 0)
        for k in range(n_int):
            t_ns = k * r.exchange
            m = plant.core.measure()
            row = (m.step, m.tacho_a, m.tacho_b, m.current_a, m.current_b, m.encoder_counts, m.encoder_angle,
                   m.interlock)
            if self.record_fast:
                rec.add(T_ms, t_ns, *row)
            if r.is_state(k):
                s = plant.core.state_dict()
                rec.add(T_ps, t_ns, k, *[s[f] for f in FIELDS[T_ps][1:]])
            if t_ns % r.tick == 0:
                j = t_ns // r.tick
                rec.add(T_enc, t_ns, *row)
                t = seconds(t_ns)
                if sc.has('command_source'):
                    ref = ref_rec[t_ns] if ref_rec is not None and t_ns in ref_rec else reference_at(ref_src, t_ns)
                    chunk = (np.asarray(test_rec[t_ns], dtype=float) if test_rec is not None and t_ns in test_rec
                             else test_chunk(test_src, t_ns, r.h, r.steps_per_tick))
                    rec.add(TOPICS['reference'], t_ns, j, ref)
                    rec.add(TOPICS['test_input'], t_ns, j, seconds(r.h), chunk)
                    drive.put_test_chunk(chunk)
                else:
                    ref = 0.0
                ds = drive.core.state_dict()
                demands = {}
                for c, host in hosts.items():
                    if t_ns % periods[c]:
                        continue
                    zw = (ds['z'], ds['w']) if c == 'lqg' else (math.nan, math.nan)
                    meas = controller_meas(m.encoder_angle, m.tacho_a, m.current_a + m.current_b, *zw)
                    if k == 0 and init['reset']:
                        host.initialise(t, ref, meas, init['command'])
                    u = host.tick(t, ref, meas, applied_prev)
                    demands[c] = u
                    rec.add(demand_topic(c), t_ns, j, u, c, host.active)
                for c, recorded in fed.items():
                    if t_ns % periods[c] == 0 and t_ns in recorded:
                        demands[c] = recorded[t_ns]
                        rec.add(demand_topic(c), t_ns, j, recorded[t_ns], c, False)
                if stops.get(t_ns) == 'reset':
                    drive.reset_safe_stop()
                active = drive.controller_for_tick(t_ns)
                if stops.get(t_ns) == 'stop':
                    drive.enter_safe_stop('recorded safe stop', t_ns)
                value, who, fault = drive.begin_tick(t_ns, demands.get(active))
                rec.add(TOPICS['applied'], t_ns, j, value, who, drive.silent, fault, drive.rejected_demands)
                applied_prev = (who, value)
            cur = drive.interval(k, m.tacho_a)
            if self.record_fast:
                rec.add(T_cur, t_ns, k, seconds(r.h), cur)
            if r.is_state(k + 1):
                drive_state_row(t_ns + r.exchange, k + 1)
            if plant.wind_expected:
                need = plant.wind_index_needed(k)
                while next_wind <= need:
                    torque, speed = wind_sample(next_wind)
                    plant.put_wind(next_wind, torque)
                    rec.add(TOPICS['wind'], next_wind * r.wind, next_wind, seconds(r.wind), torque, speed)
                    next_wind += 1
            plant.advance(cur)
            if progress is not None and k % 5000 == 0:
                progress(k / n_int)
        if r.is_state(n_int):     # the sample at t = duration closes the record
            s = plant.core.state_dict()
            rec.add(T_ps, n_int * r.exchange, n_int, *[s[f] for f in FIELDS[T_ps][1:]])
        return rec.result()
