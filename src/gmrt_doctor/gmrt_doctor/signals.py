"""Test signals: from specs (what a function generator or a command source was set
to), from recorded samples, and the bench's tests.

A spec is a mapping in the format of :func:`gmrt_position_loop.commands.from_spec`
(``{'kind': 'log_sweep', 'amplitude': 0.5, ...}``, ``{'kind': 'sum', 'parts':
[spec, ...]}`` for composite tests, ``{'kind': 'ramp_step', ...}``).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.interpolate import CubicSpline, PchipInterpolator

from gmrt_position_loop import commands

__all__ = ['input_from_spec', 'Sum', 'RampStep', 'SampledInput', 'TickReference', 'TESTS', 'test_spec',
           'DEFAULT_TEST']


Sum, RampStep = commands.Sum, commands.RampStep


def input_from_spec(spec):
    """A callable test signal / reference from a spec (gmrt_position_loop.commands.from_spec)."""
    return commands.from_spec(spec)


class SampledInput:
    """A recorded input replayed as a function of time.

    ``mode='zoh'``: the sample at t_i holds over [t_i, t_i+1) (a DAQ reading of a
    piecewise-constant signal: steps, PRBS); ``'spline'``: a cubic spline (smooth
    signals: sweeps, sines; a 28 Hz sine read at 500 Hz is off by 1e-4 of its
    amplitude, where shape-preserving ``'pchip'`` flattens its peaks by 1e-2); ``'pchip'``: shape-preserving cubic
    interpolation (smooth signals: sweeps, sines). Before the first sample the
    signal is 0 (the test had not started); after the last it holds.
    """

    def __init__(self, t: np.ndarray, u: np.ndarray, mode: str = 'auto', lead: float = 0.0):
        self.t = np.asarray(t, dtype=float)
        self.u = np.asarray(u, dtype=float)
        if mode == 'auto':
            mode = self.guess_mode(self.u)
        self.mode = mode
        self._pchip = (PchipInterpolator(self.t, self.u, extrapolate=False) if mode == 'pchip' else
                       CubicSpline(self.t, self.u, extrapolate=False) if mode == 'spline' else None)
        period = float(np.median(np.diff(self.t))) if self.t.size > 1 else 0.0
        self._eps = 1e-6 * period
        # zoh: a step seen between two samples happened somewhere in between; `lead` (0..1 of a
        # period) places it that far before the sample that first shows it
        self.lead = float(lead)
        self._shift = self.lead * period + self._eps

    @staticmethod
    def guess_mode(u: np.ndarray) -> str:
        """'zoh' when most consecutive samples are equal within the noise (piecewise constant)."""
        d = np.abs(np.diff(u))
        if d.size == 0:
            return 'zoh'
        noise = 1.4826 * np.median(np.abs(np.diff(d))) + 1e-12
        scale = np.max(np.abs(u)) + 1e-12
        flat = np.mean(d <= max(4.0 * noise, 1e-6 * scale))
        return 'zoh' if flat > 0.7 else 'spline'

    def with_lead(self, lead: float) -> 'SampledInput':
        """The same samples with their steps placed `lead` periods earlier (zoh)."""
        return SampledInput(self.t, self.u, self.mode, lead)

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        if self.mode == 'zoh':
            # a sample holds from its own stamp: tolerate float jitter in the stamps
            i = np.searchsorted(self.t, t + self._shift, side='right') - 1
            out = np.where(i >= 0, self.u[np.clip(i, 0, self.u.size - 1)], 0.0)
        else:
            out = self._pchip(np.clip(t, self.t[0], self.t[-1]))
            out = np.where(t < self.t[0], 0.0, out)
        return out if out.ndim else float(out)


class TickReference:
    """A position reference recorded at the servo computer's ticks, replayed exactly (held between ticks).

    `rate` (rad/s) and `start` (rad) describe the reference at t = 0 for the
    simulator's 'tracking' initial state.
    """

    def __init__(self, t_tick: np.ndarray, theta_ref: np.ndarray):
        self.t = np.asarray(t_tick, dtype=float)
        self.u = np.asarray(theta_ref, dtype=float)
        n = min(self.u.size, 11)
        self.rate = float(np.polyfit(self.t[:n], self.u[:n], 1)[0]) if n >= 3 else 0.0
        self.start = float(self.u[0])

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        # a tick's value is read at its own stamp: tolerate float jitter in the stamps
        i = np.searchsorted(self.t, t + 1e-9, side='right') - 1
        out = self.u[np.clip(i, 0, self.u.size - 1)]
        return out if out.ndim else float(out)


ARCSEC = math.pi / 180.0 / 3600.0

#: the bench's tests: (loop, duration s, spec). The composite test is the default: it
#: excites every candidate effect in 60 s (docs/doctor.md "The bench's test").
TESTS = {
    'composite': ('velocity', 60.0, {'kind': 'sum', 'parts': [
        # large signal: +-3.5 V (700 rpm) reached along 0.25 s / 0.5 s ramps: the
        # current peaks at 76 A (just under the 80 A limit) with the amplifier below
        # its 150 V rail
        {'kind': 'ramp_step', 'amplitude': 3.5, 'rise': 0.25, 't0': 1.0},
        {'kind': 'ramp_step', 'amplitude': -7.0, 'rise': 0.5, 't0': 4.0},
        {'kind': 'ramp_step', 'amplitude': 3.5, 'rise': 0.25, 't0': 7.0},
        # small signal, 0.2 to 20 Hz: the 1-1.2 Hz anti-resonance/resonance pair,
        # the velocity-loop bandwidth, the current loop above it
        {'kind': 'log_sweep', 'amplitude': 0.5, 'f0': 0.2, 'fT': 20.0, 'T': 30.0, 't0': 10.0},
        # slow reversals at low speed (friction, backlash, encoder counts)
        {'kind': 'sine', 'amplitude': 0.25, 'frequency': 0.1, 't0': 42.0},
    ]}),
    'velocity_step': ('velocity', 20.0, {'kind': 'velocity_step', 'amplitude': 1.0, 't0': 0.5}),
    'log_sweep': ('velocity', 60.0, {'kind': 'log_sweep', 'amplitude': 0.5, 'f0': 0.2, 'fT': 20.0,
                                     'T': 56.0, 't0': 2.0}),
    'prbs': ('velocity', 60.0, {'kind': 'prbs', 'amplitude': 1.0, 'bit_time': 0.1, 'order': 9, 't0': 1.0}),
    'sine': ('velocity', 30.0, {'kind': 'sine', 'amplitude': 0.5, 'frequency': 1.0, 't0': 1.0}),
    'position_step': ('position', 90.0, {'kind': 'step', 'amplitude': math.radians(0.5), 't0': 1.0}),
    'position_ramp': ('position', 60.0, {'kind': 'ramp', 'rate': commands.SIDEREAL_RATE, 't0': 0.0}),
}
DEFAULT_TEST = 'composite'


def test_spec(name: str) -> tuple[str, float, dict]:
    if name not in TESTS:
        raise ValueError(f"unknown test {name!r}; choose one of {', '.join(TESTS)}")
    return TESTS[name]
