"""Plant core, wind, and the split plant/drive graph against the monolithic batch simulator."""
import math
from pathlib import Path

import numpy as np
import pytest
import scipy.signal

from gmrt_common.graph import Rates, to_ns
from gmrt_common.params import load_params, replace
from gmrt_plant.plant_core import (INTERLOCK_CURRENT_LIMIT, INTERLOCK_FINAL_LIMIT_HIGH, INTERLOCK_INPUT_FAULT,
                                   INTERLOCK_OVERSPEED, PlantCore, PlantLogic, rest_state)
from gmrt_plant.wind import WindCore, davenport_psd
from gmrt_velocity_loop.bandwidth import effective

ROOT = Path(__file__).resolve().parents[3]
AZ = ROOT / 'config' / 'azimuth.yaml'


@pytest.fixture(scope='module')
def p():
    return effective(load_params(AZ))


def rates(p, ex=200.0):
    return Rates.from_hz(p.sim.h, ex, to_ns(0.05))


def test_current_clamped_at_the_hardware_limit(p):
    core = PlantCore(p, 10, current_limit=80.0)
    core.advance(np.full(10, 200.0))
    assert core.last_current == 80.0
    assert core.interlock & INTERLOCK_CURRENT_LIMIT
    core.advance(np.full(10, 10.0))
    assert not core.interlock & INTERLOCK_CURRENT_LIMIT      # not latched
    assert core.measure().current_a == pytest.approx(5.0)    # equivalent motor: half per motor


def test_overspeed_trips_and_brakes(p):
    x = rest_state(p)
    x[1] = 1.12 * p.limits.speed_max          # omega_m beyond 110 % of 2000 rpm
    x[3] = x[1] / p.mechanics.N
    x[5] = x[3] / p.mechanics.N_s
    x[7] = x[5]
    x2 = x.copy()
    x2[[1, 3, 5, 7]] *= 1.05 / 1.12                   # 105 %: a full-demand overshoot, no trip
    ok = PlantCore(p, 10, initial_state=x2)
    ok.advance(np.zeros(10))
    assert not ok.interlock
    core = PlantCore(p, 10, initial_state=x)
    core.advance(np.zeros(10))
    assert core.interlock & INTERLOCK_OVERSPEED
    assert core.x[[1, 3, 5, 7]].tolist() == [0.0] * 4      # the brake stops the axis
    th = core.x.copy()
    core.advance(np.full(10, 50.0))                           # drive cut while tripped
    assert core.last_current == 0.0 and np.array_equal(core.x, th)
    core.reset_interlocks()
    core.advance(np.zeros(10))
    assert not core.interlock


def test_final_limit_switch_stops_the_axis(p):
    x = rest_state(p, p.limits.travel_max - 1e-6)
    rate = 0.005                                              # rad/s outward at the dish
    x[5], x[7], x[3], x[1] = rate, rate, rate * p.mechanics.N_s, rate * p.mechanics.N_s * p.mechanics.N
    core = PlantCore(p, 10, initial_state=x)
    for _ in range(20):
        core.advance(np.zeros(10))
    assert core.interlock & INTERLOCK_FINAL_LIMIT_HIGH
    assert core.x[5] == 0.0
    # inward motion after the operator's reset is allowed
    core.reset_interlocks()
    core.advance(np.full(10, -20.0))
    assert not core.interlock & INTERLOCK_FINAL_LIMIT_HIGH


def test_bad_current_rejected_counted_held(p):
    r = rates(p)
    lg = PlantLogic(p, r)
    lg.advance(np.full(r.n_sub, 3.0))
    lg.advance(np.array([math.nan] * r.n_sub))
    assert lg.current_guard.rejected == 1 and 'NaN' in lg.current_guard.last_reason or 'non-finite' in \
        lg.current_guard.last_reason
    assert lg.core.last_current == 3.0                        # last good value held
    assert lg.core.interlock & INTERLOCK_INPUT_FAULT
    lg.advance(np.full(r.n_sub, 1e6))                         # beyond 10 x the limit: rejected
    assert lg.current_guard.rejected == 2
    lg.advance(np.full(r.n_sub - 1, 1.0))                     # malformed
    assert lg.current_guard.rejected == 3
    lg.put_wind(0, math.inf)
    assert lg.wind_guard.rejected == 1


def test_wind_deterministic_and_davenport():
    a = WindCore(10.0, 0.15, 1000.0, seed=7, dt=0.05)
    b = WindCore(10.0, 0.15, 1000.0, seed=7, dt=0.05)
    c = WindCore(10.0, 0.15, 1000.0, seed=8, dt=0.05)
    sa = [a.sample() for _ in range(200)]
    assert sa == [b.sample() for _ in range(200)]
    assert sa != [c.sample() for _ in range(200)]
    w = WindCore(10.0, 0.15, 1000.0, seed=3, dt=0.05)
    v = np.array([w.gust.next() for _ in range(2 ** 17)])
    assert v.std() == pytest.approx(1.5, rel=0.15)            # turbulence intensity x mean speed
    f, P = scipy.signal.welch(v, fs=20.0, nperseg=2 ** 14)
    band = (f > 0.01) & (f < 0.3)
    assert np.median(P[band] / davenport_psd(f[band], 10.0, 0.15)) == pytest.approx(1.0, abs=0.25)
    torque, speed = WindCore(10.0, 0.0, 1000.0, seed=1, dt=0.05).sample()
    assert (torque, speed) == (1000.0 * 100.0, 10.0)          # k V^2 without gusts


def test_graph_runner_matches_the_batch_simulator(p):
    """The split (drive node: card + MCC + armature; plant node: mechanics) against the monolith."""
    from gmrt_position_loop.commands import Step, VelocityStep
    from gmrt_sim.batch import Scenario, Simulator
    from gmrt_sim.graph_runner import GraphRunner
    from gmrt_sim.graph_scenario import scenario_from_dict
    base = load_params(AZ)
    nodes = ['plant', 'drive', 'position_loop', 'command_source']
    sc = scenario_from_dict({'name': 'vs', 'params': str(AZ), 'duration': 3.0, 'controller': 'none',
                             'test_input': {'kind': 'velocity_step', 'amplitude': 1.0, 't0': 0.5},
                             'graph': {'nodes': nodes}})
    g = GraphRunner(sc).run()['plant/state']
    b = Simulator(base).run(Scenario(duration=3.0, test_input=VelocityStep(1.0, 0.5), controller='none'))
    om = np.interp(g['t'], b.t, b.signal('omega_m'))
    assert np.abs(g['omega_m'] - om).max() < 2e-3 * np.abs(om).max()
    sc = scenario_from_dict({'name': 'ps', 'params': str(AZ), 'duration': 10.0, 'controller': 'position_loop',
                             'reference': {'kind': 'step', 'amplitude': 0.001}, 'graph': {'nodes': nodes}})
    g = GraphRunner(sc).run()['plant/state']
    b = Simulator(base).run(Scenario(duration=10.0, reference=Step(0.001), controller='position_loop'))
    th = np.interp(g['t'], b.t, b.signal('theta_c'))
    assert np.abs(g['theta_c'] - th).max() < 0.01 * 0.001
