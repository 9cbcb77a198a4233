"""The plant's interlock bits (gmrt_msgs/Measurement INTERLOCK_*) and what a run's record says about them.

Latched trips (overspeed, the final limit switches) cut the drive and brake the
axis until the operator resets them; the current-limit and input-fault bits
say what happened in the last exchange interval. :func:`interlock_events` reads
a recorded or re-simulated ``interlock`` series and returns, per bit, when it
was first set, for how many samples, and the axis angle there, so that a tool
can say "final limit LOW tripped at 1.31 s" instead of showing a diverging trace.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

__all__ = ['INTERLOCK_OVERSPEED', 'INTERLOCK_FINAL_LIMIT_LOW', 'INTERLOCK_FINAL_LIMIT_HIGH',
           'INTERLOCK_CURRENT_LIMIT', 'INTERLOCK_INPUT_FAULT', 'LATCHED', 'BITS', 'InterlockEvent',
           'interlock_events', 'describe']

INTERLOCK_OVERSPEED = 1
INTERLOCK_FINAL_LIMIT_LOW = 2
INTERLOCK_FINAL_LIMIT_HIGH = 4
INTERLOCK_CURRENT_LIMIT = 8
INTERLOCK_INPUT_FAULT = 16
#: the trips that latch (drive cut, brake on until reset)
LATCHED = INTERLOCK_OVERSPEED | INTERLOCK_FINAL_LIMIT_LOW | INTERLOCK_FINAL_LIMIT_HIGH

#: bit -> (short name, what it means)
BITS = {
    INTERLOCK_OVERSPEED: ('overspeed', 'motor speed beyond overspeed_factor x limits.speed_max: drive cut, brake on'),
    INTERLOCK_FINAL_LIMIT_LOW: ('final limit LOW', 'axis at or below limits.travel_min moving outward: drive cut, '
                                                   'brake on'),
    INTERLOCK_FINAL_LIMIT_HIGH: ('final limit HIGH', 'axis at or above limits.travel_max moving outward: drive cut, '
                                                     'brake on'),
    INTERLOCK_CURRENT_LIMIT: ('current limit', 'applied current clamped at the plant\'s hardware current_limit'),
    INTERLOCK_INPUT_FAULT: ('input fault', 'a drive-current or wind message was rejected by the plant'),
}


@dataclasses.dataclass(frozen=True)
class InterlockEvent:
    """One interlock bit in a run: first set at `t` (s), set in `samples` samples; `angle` (rad) there."""

    bit: int
    t: float
    samples: int
    angle: float = math.nan

    @property
    def latched(self) -> bool:
        return bool(self.bit & LATCHED)

    @property
    def name(self) -> str:
        return BITS[self.bit][0]

    def text(self) -> str:
        where = f' at axis angle {math.degrees(self.angle):.4g} deg' if math.isfinite(self.angle) else ''
        kind = 'tripped (latched: ' if self.latched else 'hit ('
        return (f'{self.name} {kind}{BITS[self.bit][1]}) at t = {self.t:.3f} s{where}; set in {self.samples} '
                f'sample(s)')


def interlock_events(t, bits, angle=None) -> list[InterlockEvent]:
    """Per interlock bit that is ever set in the series `bits` (sampled at times `t`, s), its first event."""
    bits = np.asarray(bits, dtype=np.int64).ravel()
    t = np.asarray(t, dtype=float).ravel()
    ang = None if angle is None else np.asarray(angle, dtype=float).ravel()
    out = []
    for bit in BITS:
        on = np.nonzero(bits & bit)[0]
        if on.size:
            i = int(on[0])
            out.append(InterlockEvent(bit, float(t[i]), int(on.size),
                                      float(ang[i]) if ang is not None and ang.size == bits.size else math.nan))
    return out


def describe(bits: int) -> str:
    """'overspeed, final limit LOW' for a bit field ('clear' for 0)."""
    names = [name for bit, (name, _) in BITS.items() if int(bits) & bit]
    return ', '.join(names) if names else 'clear'
