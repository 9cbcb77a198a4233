"""Classical position loop vs LQG vs LQG with integral action, on the same simulated axis.

`compare_controllers(config)` runs each controller through the same scenarios in the
project's batch simulator (gmrt_sim.batch: the full analog model with friction,
saturations and DAC/encoder quantization as the parameter set switches them), or,
with ``simulator='linear'``, in the linear analog model sampled at each controller's
tick (no friction, no quantization, DAC limit kept):

* position step (default 1 deg, the chapter 2 step): overshoot, settling time (2 % band),
  peak motor current;
* sidereal ramp from steady tracking: mean tracking error over the second half;
* constant disturbance torque on the dish (steady wind): the position error left at the end
  (mean over the last 20 s), of the dish and as the encoder reads it (what a controller
  can drive to zero; the two differ by the 17-bit encoder's count, 9.9 arcsec, at most);
* closed-loop bandwidth (-3 dB, theta_ref -> theta_c) of the linear sampled loop on the
  analog model.

The classical loop runs at position_loop.T (10 Hz), the LQG controllers at lqg.rate.
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import sys

import numpy as np

from gmrt_common.axis_params import AxisParams
from gmrt_common.params import load_params, replace
from gmrt_lqg.analysis import Plant, analog_plant, classical_loop, sampled_loop
from gmrt_lqg.controller import LqgController
from gmrt_lqg.discrete import discrete_design, zoh
from gmrt_lqg.metrics import bandwidth, step_metrics

__all__ = ['ComparisonTable', 'compare_controllers', 'classical_bandwidth', 'main', 'ARCSEC', 'TAU_WIND']

ARCSEC = 180.0 / math.pi * 3600.0
#: default steady wind torque on the dish (N m): order of a 10 m/s wind on a 45 m dish
#: (0.5 rho v^2 A D c_m with rho 1.2, A 1590 m^2, D 45 m, c_m ~ 0.02 for the open mesh)
TAU_WIND = 1.0e5


@dataclasses.dataclass(frozen=True)
class ComparisonTable:
    """Rows (metric, unit, values per controller) and the settings they were made with."""

    columns: tuple[str, ...]
    rows: tuple[tuple[str, str, tuple[float, ...]], ...]
    settings: dict

    def value(self, metric: str, column: str) -> float:
        for name, _, vals in self.rows:
            if name == metric:
                return vals[self.columns.index(column)]
        raise KeyError(metric)

    def text(self) -> str:
        head = '| metric | unit | ' + ' | '.join(self.columns) + ' |'
        sep = '|---|---|' + '---|' * len(self.columns)
        body = ['| ' + name + ' | ' + unit + ' | ' + ' | '.join(_fmt(v) for v in vals) + ' |'
                for name, unit, vals in self.rows]
        notes = ', '.join(f'{k} = {v}' for k, v in self.settings.items())
        return '\n'.join([head, sep] + body + ['', notes])

    def as_dict(self) -> dict:
        return {'columns': list(self.columns),
                'rows': [{'metric': n, 'unit': u, 'values': list(v)} for n, u, v in self.rows],
                'settings': self.settings}


def _fmt(v: float) -> str:
    if v is None or not np.isfinite(v):
        return 'inf' if v == np.inf else 'n/a'
    a = abs(v)
    return f'{v:.3g}' if a >= 1e-3 or a == 0 else f'{v:.2e}'


def classical_bandwidth(p: AxisParams, plant: Plant) -> float:
    """-3 dB bandwidth (Hz) of the classical sampled loop: G2 on the scaled error, DAC counts -> V."""
    return classical_loop(p, plant).bandwidth_hz()


def _controllers(p: AxisParams):
    """(name, params for the run, controller factory) for the three controllers."""
    out = [('classical', p, lambda q: 'position_loop')]
    for name, integral in (('LQG', False), ('LQG + integral', True)):
        q = replace(p, {'lqg.integral_action': integral, 'position_loop.T': 1.0 / p.lqg.rate},
                    source=f'compare_controllers ({name})')
        out.append((name, q, lambda q: LqgController(q)))
    return out


def _run_batch(q: AxisParams, make, reference, duration, wind=None, initial='rest'):
    from gmrt_sim.batch import Scenario, Simulator
    from gmrt_position_loop.commands import Zero
    sim = Simulator(q)
    sc = Scenario(duration=duration, reference=reference, wind=wind or Zero(), controller=make(q),
                  initial=initial, record_every=0.001)   # 1 kHz: the current peak lasts milliseconds
    r = sim.run(sc)
    return (r.t, r.signal('theta_c'), np.asarray(reference(r.t), float), r.signal('I_a'),
            (r.t_tick, r.theta_ref - r.encoder))


def _run_linear(q: AxisParams, make, reference, duration, wind=None, initial='rest'):
    """Linear analog model at the controller tick; DAC limit as the controller applies it."""
    from gmrt_sim.analog import INPUTS, OUTPUTS, analog_system
    sys_ = analog_system(q)
    A, B, C = np.asarray(sys_.A), np.asarray(sys_.B), np.asarray(sys_.C)
    Bu = B[:, [INPUTS.index('V_d'), INPUTS.index('tau_w')]]
    T = q.position_loop.T
    Phi, G = zoh(A, Bu, T)
    states = list(sys_.state_labels)
    iz = next(i for i, s in enumerate(states) if s.endswith('_z'))
    io, ith, ii = (OUTPUTS.index(k) for k in ('omega_m', 'theta_c', 'I_a'))
    ctrl = make(q)
    if ctrl == 'position_loop':
        from gmrt_position_loop.position_loop import PositionLoop
        ctrl = PositionLoop(q)
    n_t = int(round(duration / T))
    t = np.arange(n_t) * T
    x = np.zeros(A.shape[0])
    ref = np.asarray(reference(t), float) * np.ones(n_t)
    tw = np.zeros(n_t) if wind is None else np.asarray(wind(t), float) * np.ones(n_t)
    th, cur = np.zeros(n_t), np.zeros(n_t)
    for k in range(n_t):
        meas = {'encoder': float(C[ith] @ x), 'tacho': q.motor.k_tacho * float(C[io] @ x), 'z': float(x[iz])}
        th[k], cur[k] = meas['encoder'], float(C[ii] @ x)
        u = float(ctrl.step(t[k], ref[k], meas))
        x = Phi @ x + G[:, 0] * u + G[:, 1] * tw[k]
    return t, th, ref, cur, (t, ref - th)


def compare_controllers(config, step: float = math.radians(1.0), tau_w: float = TAU_WIND,
                        simulator: str = 'batch') -> ComparisonTable:
    """The comparison table for parameter file (or AxisParams) `config`.

    `step` (rad): position step; `tau_w` (N m): constant disturbance torque on the dish;
    `simulator`: 'batch' (gmrt_sim.batch) or 'linear'.
    """
    p = load_params(config) if not isinstance(config, AxisParams) else config
    if simulator == 'batch':
        try:
            import gmrt_sim.batch  # noqa: F401
            run = _run_batch
        except ImportError:
            run, simulator = _run_linear, 'linear (gmrt_sim.batch not available)'
    elif simulator == 'linear':
        run = _run_linear
    else:
        raise ValueError(f"simulator must be 'batch' or 'linear', got {simulator!r}")
    from gmrt_position_loop.commands import Hold, Ramp, Step
    ana = analog_plant(p)
    cols, vals = [], {k: [] for k in ('os', 'ts', 'ipk', 'ramp', 'wind', 'wind_enc', 'bw')}
    t_step, t_ramp, t_wind = 120.0, 100.0, 200.0
    for name, q, make in _controllers(p):
        cols.append(name)
        t, th, ref, cur, _ = run(q, make, Step(step, t0=1.0), t_step)
        sm = step_metrics(t[t >= 1.0] - 1.0, th[t >= 1.0], step)
        vals['os'].append(sm['overshoot_pct'])
        vals['ts'].append(sm['settling_s'])
        vals['ipk'].append(float(np.max(np.abs(cur))))
        t, th, ref, _, _ = run(q, make, Ramp(rate=p.lqg.ramp_rate), t_ramp, initial='tracking')
        sel = t >= t_ramp / 2
        vals['ramp'].append(float(np.mean(ref[sel] - th[sel]) * ARCSEC))
        wind = (lambda tt, tw=tau_w: tw * (np.asarray(tt, float) >= 5.0))
        t, th, ref, _, (tt, e_enc) = run(q, make, Hold(0.0), t_wind, wind=wind)
        sel = t >= t_wind - 20.0
        vals['wind'].append(float(np.mean(ref[sel] - th[sel]) * ARCSEC))
        vals['wind_enc'].append(float(np.mean(e_enc[tt >= t_wind - 20.0]) * ARCSEC))
        if name == 'classical':
            vals['bw'].append(classical_bandwidth(p, ana))
        else:
            vals['bw'].append(sampled_loop(discrete_design(q), ana).bandwidth_hz)
    rows = (('position step overshoot', '%', tuple(vals['os'])),
            ('position step settling time (2 % band)', 's', tuple(vals['ts'])),
            ('peak motor current (step)', 'A', tuple(vals['ipk'])),
            ('ramp tracking error (mean, 2nd half)', 'arcsec', tuple(vals['ramp'])),
            ('closed-loop bandwidth (-3 dB)', 'Hz', tuple(vals['bw'])),
            ('steady error under constant disturbance torque', 'arcsec', tuple(vals['wind'])),
            ('the same error as the encoder reads it', 'arcsec', tuple(vals['wind_enc'])))
    settings = {'step': f'{math.degrees(step):g} deg', 'ramp': f'{p.lqg.ramp_rate * ARCSEC:g} arcsec/s',
                'tau_w': f'{tau_w:g} N m', 'simulator': simulator,
                'rates': f'classical {1 / p.position_loop.T:g} Hz, LQG {p.lqg.rate:g} Hz'}
    return ComparisonTable(tuple(cols), rows, settings)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='gmrt compare-controllers', description=__doc__.split('\n')[0])
    ap.add_argument('--config', default='config/azimuth.yaml', help='parameter file')
    ap.add_argument('--step-deg', type=float, default=1.0, help='position step (deg)')
    ap.add_argument('--tau-w', type=float, default=TAU_WIND, help='constant disturbance torque (N m)')
    ap.add_argument('--simulator', choices=('batch', 'linear'), default='batch')
    ap.add_argument('--json', action='store_true', help='print the table as JSON')
    a = ap.parse_args(argv)
    from gmrt_common.cli_numbers import number
    number('--tau-w', a.tau_w, unit='N m', note='the steady wind torque on the dish; negative: the other way')
    p = load_params(a.config)
    top = math.degrees(p.limits.travel_max)
    number('--step-deg', a.step_deg, gt=0, le=round(top, 6), unit='deg',
           note=f'the step from 0 stays inside the travel, limits.travel_max of {a.config}')
    tab = compare_controllers(p, math.radians(a.step_deg), a.tau_w, a.simulator)
    if a.json:
        import json
        print(json.dumps(tab.as_dict(), indent=2))
    else:
        print(tab.text())
    return 0


if __name__ == '__main__':
    sys.exit(main())
