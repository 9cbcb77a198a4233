"""Frequency-response measures: bandwidth, anti-resonance, resonance, margins."""
from __future__ import annotations

import dataclasses

import numpy as np

__all__ = ['rolloff_bandwidth', 'first_crossing', 'notch', 'crossover_margins', 'Margins', 'modal_pairs']


def _interp_log(f: np.ndarray, m: np.ndarray, i: int, target: float) -> float:
    x0, x1 = np.log(f[i]), np.log(f[i + 1])
    y0, y1 = m[i] - target, m[i + 1] - target
    return float(np.exp(x0 - y0 * (x1 - x0) / (y1 - y0))) if y1 != y0 else float(f[i])


def rolloff_bandwidth(f: np.ndarray, mag: np.ndarray, dc: float | None = None) -> float:
    """Highest frequency (Hz) where |H| is still >= |H(0)|/sqrt(2): the -3 dB roll-off.

    A narrow notch (anti-resonance) below it does not end the band; this is how
    the seed reads its closed-loop Bode plots (Table 2.5).
    """
    dc = float(mag[0] if dc is None else dc)
    target = dc / np.sqrt(2.0)
    above = np.nonzero(mag >= target)[0]
    if above.size == 0:
        return float(f[0])
    i = int(above[-1])
    return float(f[-1]) if i + 1 >= f.size else _interp_log(f, mag, i, target)


def first_crossing(f: np.ndarray, mag: np.ndarray, dc: float | None = None) -> float:
    """Lowest frequency (Hz) where |H| falls below |H(0)|/sqrt(2)."""
    dc = float(mag[0] if dc is None else dc)
    target = dc / np.sqrt(2.0)
    below = np.nonzero(mag < target)[0]
    if below.size == 0:
        return float(f[-1])
    i = int(below[0])
    return float(f[0]) if i == 0 else _interp_log(f, mag, i - 1, target)


def notch(f: np.ndarray, mag: np.ndarray, lo: float, hi: float) -> tuple[float, float]:
    """(frequency Hz, depth dB re |H(0)|) of the deepest minimum of |H| in [lo, hi]."""
    sel = (f >= lo) & (f <= hi)
    i = int(np.argmin(mag[sel]))
    return float(f[sel][i]), float(20 * np.log10(mag[sel][i] / mag[0]))


@dataclasses.dataclass(frozen=True)
class Margins:
    """Crossover frequency (Hz), phase margin (deg), gain margin (dB; inf when the phase never crosses -180)."""

    crossover_hz: float
    phase_margin_deg: float
    gain_margin_db: float
    phase_crossover_hz: float


def crossover_margins(f: np.ndarray, L: np.ndarray) -> Margins:
    """Margins of a loop gain L(j 2 pi f) (negative feedback convention)."""
    mag = np.abs(L)
    ph = np.unwrap(np.angle(L))
    idx = np.nonzero((mag[:-1] >= 1.0) & (mag[1:] < 1.0))[0]
    if idx.size == 0:
        fc, pm = float('nan'), float('inf')
    else:
        i = int(idx[-1])
        fc = _interp_log(f, mag, i, 1.0)
        pm = float(180.0 + np.degrees(np.interp(np.log(fc), np.log(f[i:i + 2]), ph[i:i + 2])))
        pm = (pm + 180.0) % 360.0 - 180.0
    # phase crossover: unwrapped phase through -180 (mod 360)
    wrapped = (np.degrees(ph) + 180.0) % 360.0 - 180.0
    jdx = np.nonzero((np.abs(np.diff(wrapped)) > 180.0))[0]
    if jdx.size == 0:
        return Margins(fc, pm, float('inf'), float('nan'))
    j = int(jdx[0])
    return Margins(fc, pm, float(-20 * np.log10(mag[j])), float(f[j]))


def modal_pairs(roots: np.ndarray, f_lo: float, f_hi: float) -> list[tuple[float, float]]:
    """(natural frequency Hz, damping ratio) of complex roots with frequency in [f_lo, f_hi]."""
    out = []
    for r in roots:
        if r.imag > 0:
            wn = abs(r)
            fn = wn / (2 * np.pi)
            if f_lo <= fn <= f_hi:
                out.append((float(fn), float(-r.real / wn)))
    return sorted(out)
