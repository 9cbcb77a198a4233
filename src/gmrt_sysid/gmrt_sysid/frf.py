"""Frequency-response estimation from a test input u and a measured output y (Welch averaging).

* ``H1 = S_uy / S_uu``: unbiased when the noise is on the output (the usual
  case here: the test input is the function generator's, read cleanly);
* ``H2 = S_yy / S_yu``: unbiased when the noise is on the input;
* coherence ``g2 = |S_uy|^2 / (S_uu S_yy)``; H1 <= |H| <= H2 and
  ``H1 / H2 = g2``;
* confidence band of H1 (Bendat & Piersol, *Random Data*, eq 9.90): with
  ``n_d`` independent averages the true H lies, with probability `level`,
  within a circle of relative radius
  ``r = sqrt(2 / (n_d - 2) F(2, 2 n_d - 4; level) (1 - g2) / g2)`` around H1;
  the band is |H1|(1 +- r) in magnitude and +-asin(r) in phase.

Two ways of averaging (``method``):

* ``welch``: segments of `segment_s` seconds, windowed and overlapped; for
  stationary tests (PRBS, multisine, noise). ``n_d`` is the number of
  segments corrected for their overlap (Welch 1967: for a Hann window at 50 %
  overlap the segments are 17 % correlated);
* ``smoothed``: one transform of the whole record (means removed), the
  spectra averaged over `bins` neighbouring bins (Daniell); for sweeps and
  other transient tests, whose response a short segment cuts off (Welch on a
  0.2-20 Hz log sweep with 10-20 s segments is off by 1-3 dB around the
  1.2 Hz pair; the whole record is exact). ``n_d`` = `bins`.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy import signal as sps
from scipy import stats

__all__ = ['FRF', 'estimate', 'smoothed', 'effective_averages', 'WINDOWS']

WINDOWS = ('hann', 'hamming', 'blackman', 'boxcar', 'flattop', 'tukey')


@dataclasses.dataclass
class FRF:
    """An estimated frequency response, per frequency f (Hz)."""

    f: np.ndarray
    H1: np.ndarray
    H2: np.ndarray
    coherence: np.ndarray
    Suu: np.ndarray
    Syy: np.ndarray
    Suy: np.ndarray
    n_avg: float                 # effective number of independent averages
    nperseg: int
    fs: float
    window: str

    def radius(self, level: float = 0.95) -> np.ndarray:
        """Relative radius of the H1 confidence circle at `level` (inf where n_avg <= 2 or g2 = 0)."""
        nd = self.n_avg
        g2 = np.clip(self.coherence, 1e-12, 1.0)
        if nd <= 2.0:
            return np.full(self.f.shape, np.inf)
        F = stats.f.ppf(level, 2, 2.0 * nd - 4.0)
        return np.sqrt(2.0 / (nd - 2.0) * F * (1.0 - g2) / g2)

    def band(self, level: float = 0.95):
        """(mag_lo_dB, mag_hi_dB, phase_halfwidth_deg) of the H1 band."""
        r = self.radius(level)
        mag = 20 * np.log10(np.abs(self.H1) + 1e-300)
        with np.errstate(divide='ignore', invalid='ignore'):
            lo = mag + 20 * np.log10(np.clip(1.0 - r, 1e-6, None))
            hi = mag + 20 * np.log10(1.0 + r)
            ph = np.degrees(np.arcsin(np.clip(r, 0.0, 1.0)))
        ph = np.where(r >= 1.0, 180.0, ph)
        return lo, hi, ph


def effective_averages(n: int, nperseg: int, noverlap: int, window: str) -> float:
    """Welch's equivalent number of independent segments for `n` samples."""
    step = nperseg - noverlap
    k = 1 + (n - nperseg) // step if n >= nperseg else 0
    if k <= 1:
        return float(k)
    w = sps.get_window(window, nperseg)
    den = float(np.sum(w ** 2))
    rho = [float(np.sum(w[: nperseg - j * step] * w[j * step:])) / den for j in range(1, nperseg // step + 1)
           if j * step < nperseg]
    corr = 1.0 + 2.0 * sum((1.0 - j / k) * r ** 2 for j, r in enumerate(rho, start=1))
    return float(k / corr)


def smoothed(u: np.ndarray, y: np.ndarray, fs: float, bins: int = 5) -> FRF:
    """H1, H2 and coherence from one transform of the whole record, spectra averaged over `bins` bins."""
    u = np.asarray(u, dtype=float) - np.mean(u)
    y = np.asarray(y, dtype=float) - np.mean(y)
    if u.shape != y.shape or u.ndim != 1 or u.size < 16:
        raise ValueError(f'u and y must be 1-D of equal length (>= 16), got {u.shape} and {y.shape}')
    if bins < 3 or bins % 2 == 0:
        raise ValueError(f'bins {bins}: an odd number >= 3')
    U, Y = np.fft.rfft(u), np.fft.rfft(y)
    f = np.fft.rfftfreq(u.size, 1.0 / fs)
    k = np.ones(bins) / bins
    sm = lambda x: np.convolve(x, k, mode='same')   # noqa: E731
    scale = 2.0 / (fs * u.size)
    Suu, Syy, Suy = (scale * sm(np.abs(U) ** 2), scale * sm(np.abs(Y) ** 2), scale * sm(np.conj(U) * Y))
    with np.errstate(divide='ignore', invalid='ignore'):
        H1, H2 = Suy / Suu, Syy / np.conj(Suy)
        g2 = np.nan_to_num(np.clip(np.abs(Suy) ** 2 / (Suu * Syy), 0.0, 1.0))
    return FRF(f, H1, H2, g2, Suu, Syy, Suy, float(bins), u.size, fs, f'smoothed over {bins} bins')


def estimate(u: np.ndarray, y: np.ndarray, fs: float, nperseg: int | None = None, window: str = 'hann',
             overlap: float = 0.5, segment_s: float | None = None, method: str = 'welch', bins: int = 5) -> FRF:
    """H1, H2 and coherence of y over u, sampled at fs (Hz), by Welch averaging.

    `segment_s` (s) or `nperseg` (samples) sets the segment, i.e. the resolution
    fs / nperseg; default 20 s (0.05 Hz, a tenth of the 1.2 Hz resonance's
    half-power width), at most an eighth of the record.
    """
    if method == 'smoothed':
        return smoothed(u, y, fs, bins)
    if method != 'welch':
        raise ValueError(f'method {method!r}: welch or smoothed')
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    if u.shape != y.shape or u.ndim != 1:
        raise ValueError(f'u and y must be 1-D of equal length, got {u.shape} and {y.shape}')
    if window not in WINDOWS:
        raise ValueError(f"window {window!r}: choose one of {', '.join(WINDOWS)}")
    if not 0.0 <= overlap < 1.0:
        raise ValueError(f'overlap {overlap}: must be in [0, 1)')
    if nperseg is None:
        seg = segment_s if segment_s is not None else 20.0
        nperseg = int(round(seg * fs))
        nperseg = min(nperseg, max(u.size // 8, 16)) if segment_s is None else nperseg
    nperseg = int(min(nperseg, u.size))
    if nperseg < 16:
        raise ValueError(f'{u.size} samples: too short for a frequency response')
    noverlap = int(round(overlap * nperseg))
    win = ('tukey', 0.25) if window == 'tukey' else window
    kw = dict(fs=fs, window=win, nperseg=nperseg, noverlap=noverlap, detrend='constant')
    f, Suu = sps.welch(u, **kw)
    _, Syy = sps.welch(y, **kw)
    _, Suy = sps.csd(u, y, **kw)           # scipy: E[conj(U) Y]
    with np.errstate(divide='ignore', invalid='ignore'):
        H1 = Suy / Suu
        H2 = Syy / np.conj(Suy)
        g2 = np.abs(Suy) ** 2 / (Suu * Syy)
    g2 = np.nan_to_num(np.clip(g2, 0.0, 1.0))
    nd = effective_averages(u.size, nperseg, noverlap, win if isinstance(win, str) else 'hann')
    return FRF(f, H1, H2, g2, Suu, Syy, Suy, nd, nperseg, fs, window)
