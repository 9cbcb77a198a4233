"""Reading a log sine sweep (eq 2.21-2.22) as a frequency response, as the seed does by eye.

The gain at the instantaneous frequency f(t) is the ratio of the output's
envelope to the input's (analytic-signal magnitude), smoothed over a fraction
of a cycle. The anti-resonance is the deepest dip; the resonance the highest
point after it.
"""
from __future__ import annotations

import dataclasses

import numpy as np
from scipy.signal import hilbert

__all__ = ['SweepGain', 'sweep_gain']


@dataclasses.dataclass(frozen=True)
class SweepGain:
    """Gain |y|/|u| (output units per input unit) at instantaneous frequency f (Hz)."""

    f: np.ndarray
    gain: np.ndarray

    def dip(self, lo: float, hi: float) -> tuple[float, float]:
        """(frequency Hz, gain relative to the low-frequency gain) of the deepest dip in [lo, hi]."""
        sel = (self.f >= lo) & (self.f <= hi)
        i = int(np.argmin(self.gain[sel]))
        return float(self.f[sel][i]), float(self.gain[sel][i] / self.low_gain())

    def peak_after(self, f_from: float, hi: float) -> tuple[float, float]:
        sel = (self.f > f_from) & (self.f <= hi)
        i = int(np.argmax(self.gain[sel]))
        return float(self.f[sel][i]), float(self.gain[sel][i] / self.low_gain())

    def low_gain(self) -> float:
        n = max(1, self.f.size // 20)
        return float(np.median(self.gain[:n]))


def sweep_gain(t: np.ndarray, u: np.ndarray, y: np.ndarray, sweep, settle: float = 3.0) -> SweepGain:
    """Gain along sweep `sweep` (a gmrt_position_loop.commands.LogSweep) from input u and output y at t."""
    y = y - np.mean(y[(t >= sweep.t0) & (t <= sweep.t0 + sweep.T)])
    eu = np.abs(hilbert(u))
    ey = np.abs(hilbert(y))
    sel = (t >= sweep.t0 + settle) & (t <= sweep.t0 + sweep.T - settle)
    f = sweep.frequency(t[sel])
    g = ey[sel] / np.maximum(eu[sel], 1e-12 * np.max(eu))
    dt = float(np.median(np.diff(t)))
    # smooth over half a cycle of the local frequency (at most 1 s)
    k = int(max(3, min(1.0, 0.5 / float(np.median(f))) / dt))
    g = np.convolve(g, np.ones(k) / k, mode='same')
    trim = k
    return SweepGain(f[trim:-trim], g[trim:-trim])
