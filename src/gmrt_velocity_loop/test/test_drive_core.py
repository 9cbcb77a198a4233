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
    assert lg.controller_for_tick(to_ns(0.1)) == 'lqg'             # asked again (the drive waited): once
    # the swap is an event (gmrt up prints it; `ros2 param set` alone said nothing)
    assert lg.events == [('controller_swap', 'info', '', 'position_loop -> lqg at 0.100 s')]
    lg2, _ = logic(p, schedule=((0.12, 'none'),))
    assert lg2.controller_for_tick(to_ns(0.1)) == 'position_loop'
    assert lg2.controller_for_tick(to_ns(0.2)) == 'none'
    assert [e[3] for e in lg2.events] == ['position_loop -> none at 0.200 s']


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


def _run_ticks(lg, r, t_end: float, answer):
    """Base ticks up to t_end (s): the active controller answers answer(t_ns) at its ticks (None: no answer).
    Returns the per-tick (t_ns, applied V, controller, fault) rows."""
    rows = []
    for j in range(int(round(t_end * 1e9)) // r.tick):
        t = j * r.tick
        lg.controller_for_tick(t)
        rows.append((t, *lg.begin_tick(t, answer(t) if lg.needs_demand(t) else None)))
        lg.put_test_chunk(np.zeros(r.steps_per_tick))
        for k in range(j * r.per_tick, (j + 1) * r.per_tick):
            lg.interval(k, 0.0)
    return rows


@pytest.mark.parametrize('controller', ['position_loop', 'lqg'])
def test_all_nan_controller_is_lost_after_input_timeout(p, controller):
    """Issue 11: a controller whose every answer is NaN from t = 2 s on (it still answers every tick, so it is
    never silent) is lost once no valid demand has come for input_timeout (1 s) of sim time: the safe stop is
    entered at 2 + 1 = 3 s exactly, a safety event, and it ramps to 0 V and latches (the answers that come
    valid again change nothing). Sim time only: the same tick every run."""
    lg, r = logic(p, controller=controller, safe_stop_rate=2.0, input_timeout=1.0)

    def answer(t):
        return 1.5 if t < to_ns(2.0) or t >= to_ns(4.0) else math.nan

    rows = _run_ticks(lg, r, 6.0, answer)
    who = [w for _, _, w, _ in rows]
    k = who.index('safe_stop')
    assert rows[k][0] == to_ns(3.0)
    assert set(who[:k]) == {controller} and set(who[k:]) == {'safe_stop'}      # latched
    assert all(f for t, _, _, f in rows[:k] if t >= to_ns(2.0) and lg.needs_demand(t))   # held, rejected
    assert all(v == 1.5 for _, v, _, _ in rows[:k])                          # the last good demand held
    levels = np.array([v for _, v, _, _ in rows[k:]])
    assert np.all(np.diff(levels) <= 0) and levels[-1] == 0.0                # 1.5 V at 2 V/s: 0 V after 0.75 s
    stops = [e for e in lg.events if e[0] == 'safe_stop']
    assert len(stops) == 1 and stops[0][1] == 'safety' and stops[0][2] == f'{controller}/demand'
    assert 'no valid demand' in stops[0][3] and 'input_timeout 1 s' in stops[0][3], stops
    assert lg.core.stop.entered_ns == to_ns(3.0)
    # the same from a start that is NaN at once: lost at input_timeout
    lg2, _ = logic(p, controller=controller, input_timeout=1.0)
    rows2 = _run_ticks(lg2, r, 2.0, lambda t: math.nan)
    assert next(t for t, _, w, _ in rows2 if w == 'safe_stop') == to_ns(1.0) + lg2.periods[controller]


def test_sporadic_bad_answers_and_a_swap_are_not_a_lost_controller(p):
    """Single NaN answers between valid ones, and a controller swapped in whose clock starts at the swap: no
    safe stop (the timeout counts from the last valid demand of the active controller)."""
    lg, r = logic(p, controller='position_loop', input_timeout=0.3, schedule=((1.0, 'lqg'),))
    rows = _run_ticks(lg, r, 3.0, lambda t: math.nan if (t // to_ns(0.1)) % 3 == 1 else 0.5)
    assert 'safe_stop' not in [w for _, _, w, _ in rows] and not lg.silent
    assert any(f for *_, f in rows)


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
