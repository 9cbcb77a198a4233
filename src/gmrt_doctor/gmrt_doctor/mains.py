"""Mains pick-up: a DAQ nuisance estimated, not assumed.

An analog channel wired past the drive cabinet picks up the mains (50 Hz in
India, 60 Hz elsewhere) and its harmonics. That is neither the model's
business nor white noise: it would inflate a channel's residual above its
noise floor (the robust floor of the residual's second difference does not
see a narrow line) and read as a mismatch on a recording the model explains.

:func:`estimate` finds the line in the nominal model's residual (the
strongest peak in 49.5-50.5 Hz or 59.5-60.5 Hz, refined to 1 mHz, kept when it
stands well above the neighbouring spectrum); :class:`Mains` then projects
the line and its harmonics below 0.45 x the sample rate out of any residual
(weighted least squares on the training samples, the same for every
candidate).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import scipy.signal

__all__ = ['Mains', 'estimate']

#: a line is kept when its periodogram peak is this many times the median of its neighbourhood
#: (about 17 times the mean of white noise: one false line in millions of white recordings, while a
#: line of 5 % of the noise's amplitude in a 40 s record at 500 Hz stands 50 times above it)
LINE_RATIO = 25.0


@dataclasses.dataclass
class Mains:
    """A mains line at `f` (Hz) with its harmonics, on the time base `t` (s)."""

    f: float
    t: np.ndarray
    harmonics: tuple[int, ...]

    def __post_init__(self):
        cols = []
        for k in self.harmonics:
            w = 2.0 * math.pi * k * self.f * self.t
            cols += [np.cos(w), np.sin(w)]
        self.B = np.column_stack(cols)

    def remove(self, r: np.ndarray, mask: np.ndarray, w: np.ndarray | None = None) -> np.ndarray:
        """`r` less its mains content, fitted on the samples of `mask` (weights `w`)."""
        rr = r[mask] if w is None else r[mask] * w[mask]
        return r - self.B @ (self._solver(mask, w) @ rr)

    def _solver(self, mask: np.ndarray, w: np.ndarray | None) -> np.ndarray:
        """The least-squares solver (pseudo-inverse) of the weighted columns on `mask`: one per
        (mask, weights) pair, which an objective keeps for every candidate it scores."""
        last = getattr(self, '_last', None)
        if last is not None and last[0] is mask and last[1] is w:
            return last[2]
        B = self.B[mask]
        if w is not None:
            B = B * w[mask, None]
        P = np.linalg.pinv(B, rcond=np.finfo(float).eps * max(B.shape))
        self._last = (mask, w, P)
        return P

    def describe(self) -> str:
        return f'{self.f:.3f} Hz (harmonics {", ".join(str(k) for k in self.harmonics)})'


def _uniform(x: np.ndarray) -> bool:
    """Whether `x` is evenly spaced (to 1e-6 of its step)."""
    if x.size < 3:
        return False
    d = np.diff(x)
    step = float(d[0])
    return step > 0.0 and float(np.max(np.abs(d - step))) <= 1e-6 * step


def _powers(t: np.ndarray, r: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Periodogram of `r` at the frequencies `f` (Hz): |sum r e^(-2 pi i f t)|^2 / N.

    Evenly spaced samples and frequencies: the chirp z-transform (an FFT's cost for the whole
    grid); otherwise the sums themselves, in blocks (memory bounded)."""
    f = np.atleast_1d(np.asarray(f, dtype=float))
    if f.size >= 16 and _uniform(f) and _uniform(t):
        dt, df = float(t[1] - t[0]), float(f[1] - f[0])
        # |.|^2 does not see the phase of the first sample's time, so the sum may start at n = 0
        X = scipy.signal.czt(r, m=f.size, w=np.exp(-2j * math.pi * df * dt), a=np.exp(2j * math.pi * f[0] * dt))
        return np.abs(X) ** 2 / r.size
    out = np.empty(f.size)
    step = max(1, int(2e6 // max(t.size, 1)))
    for a in range(0, f.size, step):
        E = np.exp(-2j * math.pi * np.outer(f[a:a + step], t))
        out[a:a + step] = np.abs(E @ r) ** 2 / r.size
    return out


def _power(t: np.ndarray, r: np.ndarray, f: float) -> float:
    return float(_powers(t, r, np.array([f]))[0])


def estimate(t: np.ndarray, r: np.ndarray) -> Mains | None:
    """The mains line in residual `r` sampled at `t`, or None when there is none."""
    t = np.asarray(t, dtype=float)
    r = np.asarray(r, dtype=float) - np.mean(r)
    if t.size < 256:
        return None
    fs = 1.0 / float(np.median(np.diff(t)))
    dur = float(t[-1] - t[0])
    best = None
    for f0 in (50.0, 60.0):
        if f0 > 0.45 * fs:
            continue
        grid = np.arange(f0 - 0.5, f0 + 0.5, 0.25 / dur)         # the grid's tolerance is +-1 %
        P = _powers(t, r, grid)
        k = int(np.argmax(P))
        # neighbourhood: the spectrum 2-8 Hz away from the line (the line's own leakage excluded)
        sides = [s[(s > 0.5) & (s < 0.49 * fs)] for s in (np.arange(f0 - 8.0, f0 - 2.0, 0.1),
                                                          np.arange(f0 + 2.0, f0 + 8.0, 0.1))]
        nb = [_powers(t, r, s) for s in sides if s.size]
        ref = float(np.median(np.concatenate(nb))) if nb else 0.0
        if ref > 0 and P[k] > LINE_RATIO * ref and (best is None or P[k] > best[1]):
            best = (float(grid[k]), float(P[k]))
    if best is None:
        return None
    f = best[0]
    step = 0.25 / dur
    for _ in range(12):                 # refine: golden-section-like shrinking search around the peak
        cand = np.array([f - step, f, f + step])
        f = float(cand[int(np.argmax(_powers(t, r, cand)))])
        step /= 2.0
        if step < 1e-3:
            break
    harm = tuple(k for k in (1, 2, 3) if k * f < 0.45 * fs)
    return Mains(f, t, harm)
