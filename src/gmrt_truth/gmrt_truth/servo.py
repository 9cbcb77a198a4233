"""The servo computer's digital position loop (seed section 2.2.1, eq 2.12-2.13).

Every T = 0.1 s: read the absolute encoder, e = 1024 x (theta_ref - encoder) in
degrees, run G2 (the bilinear transform of eq 2.12 at T, as a direct-form-I
difference equation), and write the result as a DAC code (2048 counts = 10 V;
12 bits, clamped to the code range). The filter keeps its unclamped output
(no anti-windup; the seed describes none).
"""
from __future__ import annotations

import math

import numpy as np
from numpy.polynomial import polynomial as npoly

__all__ = ['bilinear', 'G2Filter', 'Encoder', 'dac_volts']


def bilinear(num_s, den_s, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Tustin transform s = (2/T)(z - 1)/(z + 1) of num(s)/den(s) (coefficients highest power first).

    Returns (b, a) in powers of z^-1, a[0] = 1.
    """
    num = np.asarray(num_s, dtype=float)[::-1]      # ascending powers of s
    den = np.asarray(den_s, dtype=float)[::-1]
    n = max(num.size, den.size) - 1
    c = 2.0 / T
    zm1, zp1 = np.array([-1.0, 1.0]), np.array([1.0, 1.0])     # (z - 1), (z + 1) ascending in z

    def sub(poly):
        out = np.zeros(n + 1)
        for i, coef in enumerate(poly):
            term = coef * c ** i * npoly.polymul(npoly.polypow(zm1, i), npoly.polypow(zp1, n - i))
            out[:term.size] += term
        return out

    b, a = sub(num), sub(den)                        # ascending powers of z
    b, a = b[::-1], a[::-1]                          # descending powers of z == ascending z^-1
    return b / a[0], a / a[0]


class G2Filter:
    """G2(s) = G21 (T21 s + 1)(T22 s + 1) / (s (T23 s + 1)), error in scaled degrees -> DAC counts."""

    def __init__(self, d: dict):
        num = d['G21'] * np.polymul([d['T21'], 1.0], [d['T22'], 1.0])
        num = np.trim_zeros(num, 'f')
        den = np.polymul([1.0, 0.0], [d['T23'], 1.0])
        self.b, self.a = bilinear(num, den, d['T'])
        self.e = np.zeros(self.b.size)          # e[k], e[k-1], ...
        self.y = np.zeros(self.a.size)          # y[k], y[k-1], ...

    def preset(self, y_steady: float) -> None:
        """At rest on a steady motion: zero error, output y_steady (the integrator holds it)."""
        self.e[:] = 0.0
        self.y[:] = y_steady

    def step(self, err: float) -> float:
        self.e[1:] = self.e[:-1]
        self.e[0] = err
        self.y[1:] = self.y[:-1]
        self.y[0] = float(self.b @ self.e - self.a[1:] @ self.y[1:])
        return self.y[0]


class Encoder:
    """Absolute encoder of the axis: `bits` (0: ideal), truncating or rounding, index offset in counts."""

    def __init__(self, bits: int, rounding: bool = False, offset_counts: float = 0.0):
        self.bits = int(bits)
        self.rounding = bool(rounding)
        self.offset = float(offset_counts)
        self.lsb = 2.0 * math.pi / (1 << self.bits) if self.bits else 0.0

    def read(self, theta):
        if not self.bits:
            return np.asarray(theta, dtype=float) if np.ndim(theta) else float(theta)
        q = np.asarray(theta, dtype=float) / self.lsb - self.offset
        c = np.floor(q + 0.5) if self.rounding else np.floor(q)
        out = c * self.lsb
        return out if np.ndim(out) else float(out)


def dac_volts(code: float, bits: int, v_range: float) -> float:
    """Bipolar DAC: code (counts; full scale 2**(bits-1) = v_range) rounded and clamped -> volts.
    bits = 0: an ideal converter (the value clamped to +-v_range only)."""
    if not bits:
        return max(-v_range, min(v_range, code * v_range / 2048.0))
    half = float(1 << (bits - 1))
    # the compensator's output is in 12-bit counts (2048 = 10 V); a coarser DAC keeps the scale
    scale = half / 2048.0
    c = math.floor(code * scale + 0.5)
    c = max(-half, min(half - 1.0, c))
    return c * v_range / half
