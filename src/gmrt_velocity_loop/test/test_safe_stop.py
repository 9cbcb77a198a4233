"""The safe stop as a state machine (issue 11): entered on a lost input whatever the tick alignment,
it ramps to zero and latches until the operator's reset; the demand inbox's stamp rules."""
import math

import numpy as np
import pytest

from gmrt_common.graph import InputGuard, Rates, to_ns
from gmrt_common.params import load_params
from gmrt_velocity_loop.demand_inbox import DemandInbox
from gmrt_velocity_loop.drive_core import DriveLogic
from gmrt_velocity_loop.safe_stop import RAMPING, RUNNING, STOPPED, SafeStop

from pathlib import Path

AZ = Path(__file__).resolve().parents[3] / 'config' / 'azimuth.yaml'


def test_state_machine_ramps_latches_and_resets():
    s = SafeStop(rate=2.0, h=5e-4)
    assert s.state == RUNNING and not s.active
    assert s.enter(0.53, 'mine/demand silent', 0)
    assert s.state == RAMPING and not s.enter(0.9, 'again')         # entering twice changes nothing
    out = np.concatenate([s.ramp(10) for _ in range(100)])          # 0.5 s
    assert out[0] == pytest.approx(0.53 - 2.0 * 5e-4)
    assert np.all(np.diff(out) <= 0) and out.min() >= 0.0
    assert s.state == STOPPED and s.level == 0.0                    # 0.53 V at 2 V/s: zero after 0.265 s
    assert not np.any(np.concatenate([s.ramp(10) for _ in range(1000)]))   # stays at zero
    assert s.state == STOPPED
    assert s.reset() and s.state == RUNNING and not s.reset()
    neg = SafeStop(2.0, 5e-4)
    neg.enter(-1.0, 'x')
    assert np.concatenate([neg.ramp(10) for _ in range(200)]).max() <= 0.0 and neg.state == STOPPED
    with pytest.raises(ValueError):
        SafeStop(0.0, 5e-4)


@pytest.fixture(scope='module')
def p():
    from gmrt_velocity_loop.bandwidth import effective
    return effective(load_params(AZ))


@pytest.mark.parametrize('period_ms', [50, 100])
def test_latches_whatever_the_tick_alignment(p, period_ms):
    """The drive's base tick 50 ms; a controller at 100 ms (ticks on every other base tick) and one at 50 ms:
    once lost, every following tick stays in safe stop (the bug: a 100 ms controller toggled every 50 ms)."""
    period = to_ns(period_ms / 1000)
    rates = Rates.from_hz(p.sim.h, 200.0, to_ns(0.05))
    lg = DriveLogic(p, rates, {'mine': period}, controller='mine', initial_command=0.0)
    who = []
    for j in range(200):                          # 10 s of base ticks
        t = j * rates.tick
        lg.controller_for_tick(t)
        if t < to_ns(1.0):
            v, w, _ = lg.begin_tick(t, 0.53 if lg.needs_demand(t) else None)
        else:
            v, w, _ = lg.begin_tick(t, None, silent=lg.needs_demand(t))
        who.append(w)
        for k in range(rates.per_tick):
            lg.interval(j * rates.per_tick + k, 0.0)
    assert set(who[:20]) == {'mine'}
    assert set(who[20:]) == {'safe_stop'}, who[18:30]
    assert lg.core.last_input == 0.0 and lg.silent


def inbox(period=to_ns(0.1)):
    return DemandInbox('mine', period, InputGuard('mine/demand', -10, 10, 'V'))


def test_inbox_stamp_rules():
    b = inbox()
    now, done = to_ns(1.0), to_ns(0.9)
    assert not b.offer(to_ns(1.0), 1.0, 'bogus', now, done)
    assert "controller field 'bogus'" in b.guard.last_reason
    assert not b.offer(to_ns(1.007), 1.0, 'mine', now, done)
    assert 'off-grid' in b.guard.last_reason
    assert not b.offer(to_ns(1.1), 1.0, 'mine', now, done)          # one period ahead of the plant
    assert 'early' in b.guard.last_reason
    assert not b.offer(to_ns(0.9), 1.0, 'mine', now, done)
    assert 'stale' in b.guard.last_reason
    assert b.guard.rejected == 4 and not b.has(to_ns(1.0))          # nothing answered the tick
    assert b.offer(to_ns(1.0), 2.0, 'mine', now, done)
    assert not b.offer(to_ns(1.0), 3.0, 'mine', now, done)          # duplicate: the first stands
    assert 'duplicate' in b.guard.last_reason and b.take(to_ns(1.0)) == 2.0
    assert b.guard.rejected == 5
    c = inbox()
    assert c.offer(to_ns(1.0), math.nan, 'mine', now, done)         # a bad value answers its tick, counted once
    assert c.guard.rejected == 1 and 'NaN' in c.guard.last_reason and math.isnan(c.take(to_ns(1.0)))
    assert not c.offer(to_ns(0.5), 1.0, 'mine', now, done, count_stale=False) and c.guard.rejected == 1
