"""The truth's nominal axis against the project's batch simulator, and its own numerics.

The project's simulator (gmrt_sim.batch) is used only here, never inside gmrt_truth.
It holds its inputs over its 0.5 ms step (zero-order hold) and records outputs at step
ends with the input of the step just finished; the truth is fed the same held input so
the comparison measures the models, not the input convention. Residuals are relative
to each signal's rms deviation from its mean.
"""
import math

import numpy as np
import pytest

from gmrt_truth.axis import load_axis
from gmrt_truth.layout import Y
from gmrt_truth.run import Drive, simulate

H_PROJECT = 5e-4


@pytest.fixture(scope='module')
def cfg(config_dir):
    return str(config_dir / 'azimuth.yaml')


@pytest.fixture(scope='module')
def axis(cfg):
    return load_axis(cfg)


def _zoh(f):
    return lambda t: f(np.floor(np.asarray(t, dtype=float) / H_PROJECT + 1e-9) * H_PROJECT)


def _compare(cfg, axis, scenario, drive):
    from gmrt_common.params import load_params
    from gmrt_sim.batch import Simulator
    r = Simulator(load_params(cfg)).run(scenario)
    q = simulate(axis, drive)
    idx = np.round(r.t / 1e-4).astype(int)
    out = {}
    for name, col in (('V_tacho', Y.V_tA), ('I_a', Y.I_a), ('V_cmd', Y.V_cmd)):
        a, b = r.signal(name), q.y[idx, col]
        out[name] = float(np.sqrt(np.mean((a - b) ** 2)) / np.std(a))
    lsb = 2 * math.pi / (1 << 17)
    out['encoder_counts_off'] = float(np.max(np.abs(r.encoder - q.encoder)) / lsb)
    out['encoder_share_off'] = float(np.mean(np.abs(r.encoder - q.encoder) > 0.5 * lsb))
    return out


def test_velocity_step_agrees(cfg, axis):
    from gmrt_position_loop.commands import VelocityStep
    from gmrt_sim.batch import Scenario
    f = VelocityStep(1.0, 0.5)
    d = _compare(cfg, axis, Scenario(duration=8, test_input=f, controller='none'), Drive(8, test=_zoh(f)))
    # measured: 0.004 % (tacho), 0.011 % (current), 0.011 % (cmd A) of the rms; encoder identical
    assert d['V_tacho'] < 5e-4 and d['I_a'] < 1e-3 and d['V_cmd'] < 1e-3, d
    assert d['encoder_counts_off'] == 0.0, d


def test_log_sweep_agrees(cfg, axis):
    from gmrt_position_loop.commands import LogSweep
    from gmrt_sim.batch import Scenario
    f = LogSweep(0.5, 0.2, 20.0, 26.0, 1.0)
    d = _compare(cfg, axis, Scenario(duration=28, test_input=f, controller='none'), Drive(28, test=_zoh(f)))
    # measured (60 s sweep): 0.07 % / 0.06 % / 0.06 %; the stick-slip instants differ within a step
    assert d['V_tacho'] < 3e-3 and d['I_a'] < 3e-3 and d['V_cmd'] < 3e-3, d
    assert d['encoder_counts_off'] <= 1 and d['encoder_share_off'] < 0.02, d


def test_position_step_agrees(cfg, axis):
    from gmrt_position_loop.commands import Step
    from gmrt_sim.batch import Scenario
    th0 = 0.3
    f = Step(math.radians(0.5), 1.0, start=th0)
    d = _compare(cfg, axis, Scenario(duration=40, reference=f, controller='position_loop', theta0=th0),
                 Drive(40, reference=f, theta0=th0))
    assert d['V_tacho'] < 1e-3 and d['I_a'] < 1e-3 and d['V_cmd'] < 1e-3, d
    assert d['encoder_counts_off'] == 0.0, d


def test_tracking_ramp_agrees(cfg, axis):
    from gmrt_position_loop.commands import SIDEREAL_RATE, Ramp
    from gmrt_sim.batch import Scenario
    th0 = 0.3
    f = Ramp(SIDEREAL_RATE, 0.0, start=th0)
    d = _compare(cfg, axis, Scenario(duration=20, reference=f, controller='position_loop', theta0=th0,
                                     initial='tracking'),
                 Drive(20, reference=f, theta0=th0, initial='tracking', rate=SIDEREAL_RATE))
    assert d['V_tacho'] < 1e-3 and d['I_a'] < 1e-3 and d['V_cmd'] < 1e-3, d
    assert d['encoder_counts_off'] == 0.0, d


def test_step_size_convergence(axis):
    """Halving the integration step changes a sweep response by far less than the DAQ noise."""
    from gmrt_truth.excitation import signal
    f = signal({'kind': 'sum', 'parts': [{'kind': 'step', 'amplitude': 2.0, 't0': 0.2, 'rise': 0.1},
                                         {'kind': 'log_sweep', 'amplitude': 0.5, 'f0': 1.0, 'fT': 30.0, 'T': 3.0,
                                          't0': 1.5}]})
    a = simulate(axis, Drive(5.0, test=f))
    b = simulate(axis, Drive(5.0, test=f), h=2.5e-5)
    for col, tol in ((Y.V_tA, 1e-4), (Y.I_a, 2e-3), (Y.V_cmd, 1e-4)):   # V, A, V
        assert np.max(np.abs(a.y[:, col] - b.y[:, col])) < tol


def test_lead_network_is_eq_2_7(axis):
    """The tacho lead network's circuit (R1 bridged by R2 + C4, divider R3 / R4) has eq 2.7's transfer function."""
    from gmrt_truth.layout import N_STATES, X
    from gmrt_truth.run import rhs
    q = axis.copy()
    R1, R2, R3, R4, C4 = (q[k] for k in ('R1', 'R2', 'R3', 'R4', 'C4'))
    # one state v_C4, input V_t = k_tacho omega_m: read the derivative and the card current by finite differences
    x0 = np.zeros(N_STATES)
    e = 1e-3

    def at(v, w):
        x = x0.copy()
        x[X.v_C4a], x[X.omega_m] = v, w
        dx, sg = rhs(q, x)
        return dx[X.v_C4a]
    kt = q['k_tacho']
    A = (at(e, 0) - at(-e, 0)) / (2 * e)
    Bw = (at(0, e) - at(0, -e)) / (2 * e * kt)
    g12 = 1 / R1 + 1 / R2
    den = 1 + (R3 + R4) * g12
    C, D = -R4 / (R2 * den), R4 * g12 / den
    for f in (0.1, 10.0, 100.0, 1000.0):
        s = 2j * math.pi * f
        mine = C * Bw / (s - A) + D
        seed = (R4 + R4 * (R1 + R2) * C4 * s) / ((R1 + R3 + R4) + (R1 * R2 + (R1 + R2) * (R3 + R4)) * C4 * s)
        assert abs(mine - seed) < 1e-6 * abs(seed)


def main() -> None:
    """Print the agreement figures of the README (60 s sweep, 90 s position step, 60 s ramp), and what
    the project's zero-order hold of the test input costs against a continuous generator."""
    import time
    from gmrt_common.params import load_params  # noqa: F401 (the project's loader, as in the tests)
    from gmrt_position_loop.commands import SIDEREAL_RATE, LogSweep, Ramp, Step, VelocityStep
    from gmrt_sim.batch import Scenario
    from pathlib import Path
    cfg = str(Path(__file__).resolve().parents[3] / 'config' / 'azimuth.yaml')
    axis = load_axis(cfg)
    th0 = 0.3
    runs = [
        ('velocity step 1 V, 10 s', Scenario(duration=10, test_input=VelocityStep(1.0, 0.5), controller='none'),
         Drive(10, test=_zoh(VelocityStep(1.0, 0.5)))),
        ('log sweep 0.5 V 0.2-20 Hz, 60 s', Scenario(duration=60, test_input=LogSweep(0.5, 0.2, 20.0, 56.0, 2.0),
                                                       controller='none'),
         Drive(60, test=_zoh(LogSweep(0.5, 0.2, 20.0, 56.0, 2.0)))),
        ('position step 0.5 deg, 90 s', Scenario(duration=90, reference=Step(math.radians(0.5), 1.0, start=th0),
                                                 controller='position_loop', theta0=th0),
         Drive(90, reference=Step(math.radians(0.5), 1.0, start=th0), theta0=th0)),
        ('sidereal ramp from tracking, 60 s', Scenario(duration=60, reference=Ramp(SIDEREAL_RATE, 0.0, start=th0),
                                                       controller='position_loop', theta0=th0, initial='tracking'),
         Drive(60, reference=Ramp(SIDEREAL_RATE, 0.0, start=th0), theta0=th0, initial='tracking',
               rate=SIDEREAL_RATE)),
        ('log sweep, the truth\'s continuous generator', Scenario(duration=60, test_input=LogSweep(
            0.5, 0.2, 20.0, 56.0, 2.0), controller='none'), Drive(60, test=LogSweep(0.5, 0.2, 20.0, 56.0, 2.0))),
    ]
    print(f"{'test':46s} {'V_tacho':>9s} {'I_a':>9s} {'V_cmd':>9s}  encoder (counts off, share)   truth CPU s")
    for name, sc, dr in runs:
        t0 = time.process_time()
        d = _compare(cfg, axis, sc, dr)
        print(f"{name:46s} {100 * d['V_tacho']:8.3f}% {100 * d['I_a']:8.3f}% {100 * d['V_cmd']:8.3f}%  "
              f"{d['encoder_counts_off']:3.0f} {100 * d['encoder_share_off']:5.1f} %"
              f"{time.process_time() - t0:22.1f}")


if __name__ == '__main__':
    main()
