"""The drive's safe stop, a latched state machine (ROS-free).

    running --enter(reason)--> ramping --(level reaches 0 V)--> stopped
       ^                          |                                |
       +-------- reset() ---------+--------------------------------+

Once entered (a lost controller or test input, whatever the tick alignment),
the velocity-loop input ramps from its present value to zero at `rate` (V/s)
and stays there: nothing but :meth:`reset` (the operator's
``ros2 param set /drive reset_safe_stop true``) leaves it. Re-entry after a
reset is bumpless: while stopped, every controller tracks the applied demand
(the ramp level, ``controller: safe_stop``), so the first demand after the
reset starts from it.

The ramp implies a stopping distance: from a velocity demand V0 the motor
speed command falls linearly to zero in V0 / rate seconds, so the motor turns
through about omega(V0) x V0 / (2 rate) more (plus the velocity loop's lag),
:func:`stopping_angle`.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ['SafeStop', 'stopping_angle', 'RUNNING', 'RAMPING', 'STOPPED']

RUNNING, RAMPING, STOPPED = 'running', 'ramping', 'stopped'


class SafeStop:
    """Ramp-to-zero-and-latch of the velocity-loop input (V); `h` the step (s) of :meth:`ramp`."""

    def __init__(self, rate: float, h: float):
        if not (math.isfinite(rate) and rate > 0):
            raise ValueError(f'safe_stop_rate must be a positive number of V/s, got {rate!r}')
        self.rate = float(rate)
        self.h = float(h)
        self.state = RUNNING
        self.level = 0.0
        self.reason = ''
        self.entered_ns: int | None = None
        self.entries = 0

    @property
    def active(self) -> bool:
        """True while ramping or stopped (the controllers' demands are not applied)."""
        return self.state != RUNNING

    def enter(self, level: float, reason: str, t_ns: int | None = None) -> bool:
        """Start ramping from `level` (V, the input applied now). True if newly entered (else no change)."""
        if self.active:
            return False
        self.state = RAMPING if level != 0.0 else STOPPED
        self.level = float(level)
        self.reason = reason
        self.entered_ns = t_ns
        self.entries += 1
        return True

    def ramp(self, n: int) -> np.ndarray:
        """The next `n` samples (one per step h) of the ramp; latches at 0 V (state stopped)."""
        lvl = self.level
        if lvl == 0.0:
            self.state = STOPPED if self.active else RUNNING
            return np.zeros(n)
        steps = self.rate * self.h * np.arange(1, n + 1)
        out = np.maximum(lvl - steps, 0.0) if lvl > 0 else np.minimum(lvl + steps, 0.0)
        self.level = float(out[-1])
        if self.level == 0.0:
            self.state = STOPPED
        return out

    def reset(self) -> bool:
        """The operator's reset: back to running (the controllers take over bumplessly). True if it was active."""
        if not self.active:
            return False
        self.state = RUNNING
        self.level = 0.0
        self.reason = ''
        return True


def stopping_angle(level: float, rate: float, rad_per_s_per_volt: float, lag: float = 0.0) -> float:
    """Motor angle (rad) turned while a velocity demand ramps from `level` V to 0 at `rate` V/s.

    `rad_per_s_per_volt`: motor speed per volt of velocity demand (2000 rpm / 10 V at the seed's
    scaling); `lag`: the velocity loop's lag (s) during which the speed of `level` goes on."""
    w0 = abs(level) * rad_per_s_per_volt
    return w0 * (abs(level) / (2.0 * rate) + lag)
