"""Drive core and drive logic: swaps, input validation, safe stop, and the closed velocity loop
of the graph against the continuous-time model."""
import math
from pathlib import Path

import numpy as np
import pytest

from gmrt_common.graph import Rates, controller_period, to_ns
from gmrt_common.params import load_params
from gmrt_velocity_loop.bandwidth import effective
from gmrt_velocity_loop.drive_core import DriveLogic

ROOT = Path(__file__).resolve().parents[3]
AZ = ROOT / 'config' / 'azimuth.yaml'


@pytest.fixture(scope='module')
def p():
    return effective(load_params(AZ))


def logic(p, **kw):
    periods = {c: controller_period(p, c) for c in ('position_loop', 'lqg')}
    r = Rates.from_hz(p.sim.h, 200.0, to_ns(0.05))
    return DriveLogic(p, r, periods, **kw), r


def test_invalid_controller_refused_with_reason(p):
    lg, _ = logic(p)
    ok, reason = lg.request('pid_from_the_internet')
    assert not ok and 'position_loop, lqg, none' in reason and 'unchanged' in reason
    assert lg.pending is None and lg.active == 'position_loop'
    with pytest.raises(ValueError):
        logic(p, controller='bogus')


def test_swap_waits_for_the_swap_grid(p):
    lg, r = logic(p)
    assert lg.swap_grid == to_ns(0.1)
    assert lg.request('lqg') == (True, '')
    assert lg.controller_for_tick(to_ns(0.05)) == 'position_loop'   # a 20 Hz tick only: no swap yet
    assert lg.controller_for_tick(to_ns(0.1)) == 'lqg'
    lg2, _ = logic(p, schedule=((0.12, 'none'),))
    assert lg2.controller_for_tick(to_ns(0.1)) == 'position_loop'
    assert lg2.controller_for_tick(to_ns(0.2)) == 'none'


def test_bad_demand_rejected_and_held(p):
    lg, r = logic(p, initial_command=0.5)
    lg.controller_for_tick(0)
    assert lg.begin_tick(0, 1.25) == (1.25, 'position_loop', False)
    for bad in (math.nan, math.inf, 11.0):
        lg.controller_for_tick(to_ns(0.1))
        v, who, fault = lg.begin_tick(to_ns(0.1), bad)
        assert (v, fault) == (1.25, True)
    assert lg.demand_guard.rejected == lg.rejected_demands == 3
    lg.tacho_guard.check(math.nan)
    assert lg.tacho_guard.rejected == 1


def test_silent_input_ramps_the_demand_to_zero(p):
    lg, r = logic(p, controller='position_loop', safe_stop_rate=2.0)
    lg.controller_for_tick(0)
    lg.begin_tick(0, 3.0)
    lg.put_test_chunk(np.zeros(r.steps_per_tick))
    for k in range(r.per_tick):
        lg.interval(k, 0.0)
    lg.controller_for_tick(to_ns(0.1))
    v, who, _ = lg.begin_tick(to_ns(0.1), None, silent=True)
    assert who == 'safe_stop' and lg.silent
    levels = []
    for k in range(r.per_tick, r.per_tick + 400):     # 2 s
        lg.interval(k, 0.0)
        levels.append(lg.core.last_input)
    # 3 V at 2 V/s: 1 V left after 1 s, 0 from 1.5 s on
    assert levels[199] == pytest.approx(1.0, abs=0.02)
    assert levels[-1] == 0.0 and min(levels) >= 0.0
    lg.controller_for_tick(to_ns(2.2))
    v, who, _ = lg.begin_tick(to_ns(2.2), 0.7)                 # the input is back: still latched
    assert (v, who, lg.silent) == (0.0, 'safe_stop', True)
    assert lg.reset_safe_stop()                                # the operator's reset
    lg.controller_for_tick(to_ns(2.3))
    v, who, _ = lg.begin_tick(to_ns(2.3), 0.7)
    assert (v, who, lg.silent) == (0.7, 'position_loop', False)
    assert [e[0] for e in lg.events] == ['safe_stop', 'safe_stop_reset']


def test_velocity_loop_response_of_the_graph_matches_the_continuous_model():
    from gmrt_analysis.graph_response import bandwidth, continuous_response, linear_params, velocity_loop_response
    raw = load_params(AZ)
    freqs = [0.3, 2.0, 2.75, 3.5, 10.0]
    r = velocity_loop_response(raw, freqs, 200.0, 'linear', batch=False, settle=3.0, periods=2)
    H, Hc = r['graph'], r['continuous']
    gain_db = 20 * np.log10(np.abs(H / Hc))
    phase = np.degrees(np.angle(H / Hc))
    assert np.abs(gain_db).max() < 0.1
    assert np.abs(phase).max() < 1.5
    dc = abs(continuous_response(linear_params(raw), [1e-3])[0])
    fd = np.logspace(-1, 1.3, 600)
    bw_c = bandwidth(fd, continuous_response(linear_params(raw), fd), dc)
    assert bw_c == pytest.approx(2.74, abs=0.03)
    assert bandwidth(freqs, H, dc) == pytest.approx(bandwidth(freqs, Hc, dc), rel=0.01)
