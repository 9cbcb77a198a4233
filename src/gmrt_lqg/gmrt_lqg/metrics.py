"""Frequency and time-domain figures of merit, computed from state-space matrices directly.

The design model is too badly conditioned for transfer-function polynomials, so
frequency responses are evaluated by solving (s I - A) X = B at each frequency
in balanced coordinates; `s = j w` (continuous) or `s = exp(j w T)` (discrete).
"""
from __future__ import annotations

import dataclasses

import numpy as np
import scipy.linalg as sla

__all__ = ['freqresp', 'Margins', 'margins', 'bandwidth', 'step_metrics', 'frequency_grid']


def frequency_grid(dt: float | None = None, f_lo: float = 1e-3, f_hi: float = 1e3, n: int = 3000) -> np.ndarray:
    """Log-spaced frequencies in Hz, up to Nyquist for a sampled system."""
    if dt is not None:
        f_hi = min(f_hi, 0.5 / dt * (1 - 1e-9))
    return np.logspace(np.log10(f_lo), np.log10(f_hi), n)


def freqresp(A, B, C, D, f_hz: np.ndarray, dt: float | None = None) -> np.ndarray:
    """Complex response, shape (len(f), outputs, inputs)."""
    A, B, C, D = (np.atleast_2d(np.asarray(M, float)) for M in (A, B, C, D))
    _, (s, _) = sla.matrix_balance(A, permute=False, separate=True)
    Ab = (A / s[:, None]) * s[None, :]
    Bb = B / s[:, None]
    Cb = C * s[None, :]
    n = A.shape[0]
    w = 2 * np.pi * np.asarray(f_hz, float)
    z = np.exp(1j * w * dt) if dt is not None else 1j * w
    out = np.empty((len(w), C.shape[0], B.shape[1]), complex)
    eye = np.eye(n)
    for i, zi in enumerate(z):
        out[i] = Cb @ np.linalg.solve(zi * eye - Ab, Bb) + D
    return out


@dataclasses.dataclass(frozen=True)
class Margins:
    """Classical margins of a SISO loop L (negative feedback, 1 + L).

    gain_margin_db: gain increase that destabilises (inf when none); gain_margin_low_db: gain
    decrease that destabilises (negative dB, -inf when none); phase_margin_deg at the
    lowest-margin gain crossover; vector_margin = min |1 + L| (disk margin, 1 = ideal);
    delay_margin_s: extra loop delay that destabilises (min over gain crossovers).
    """

    gain_margin_db: float
    gain_margin_low_db: float
    gain_crossover_hz: float
    phase_margin_deg: float
    phase_crossover_hz: float
    vector_margin: float
    delay_margin_s: float

    def text(self) -> str:
        up = 'inf' if not np.isfinite(self.gain_margin_db) else f'+{self.gain_margin_db:.1f} dB'
        lo = '-inf' if not np.isfinite(self.gain_margin_low_db) else f'{self.gain_margin_low_db:.1f} dB'
        return (f'gain margin {up} / {lo}, phase margin {self.phase_margin_deg:.1f} deg at {self.gain_crossover_hz:.3g} Hz, '
                f'vector margin {self.vector_margin:.2f}, delay margin {self.delay_margin_s * 1e3:.0f} ms')


def margins(A, B, C, D, dt: float | None = None, f_hz: np.ndarray | None = None) -> Margins:
    """Margins of the SISO loop gain given by (A, B, C, D)."""
    f = frequency_grid(dt, 1e-4, 2e3, 6000) if f_hz is None else f_hz
    L = freqresp(A, B, C, D, f, dt)[:, 0, 0]
    mag = np.abs(L)
    ph = np.unwrap(np.angle(L))
    vm = float(np.min(np.abs(1 + L)))
    # gain crossovers: |L| passes 1
    pm, wgc, dm = np.inf, np.nan, np.inf
    for i in np.flatnonzero(np.diff(np.sign(mag - 1.0)) != 0):
        t = (0 - np.log(mag[i])) / (np.log(mag[i + 1]) - np.log(mag[i]))
        fc = np.exp(np.log(f[i]) + t * (np.log(f[i + 1]) - np.log(f[i])))
        phc = ph[i] + t * (ph[i + 1] - ph[i])
        m = (np.degrees(phc) + 180.0) % 360.0
        m = m - 360.0 if m > 180.0 else m
        if m < pm:
            pm, wgc = m, fc
        if m > 0:
            dm = min(dm, np.radians(m) / (2 * np.pi * fc))
        else:
            dm = 0.0
    # phase crossovers: phase passes -180 (mod 360)
    gm, gl, wpc = np.inf, -np.inf, np.nan
    k = np.floor((ph + np.pi) / (2 * np.pi))
    for i in np.flatnonzero(np.diff(k) != 0):
        gdb = -10 * np.log10(mag[i] * mag[i + 1])
        if 0 <= gdb < gm:
            gm, wpc = gdb, np.sqrt(f[i] * f[i + 1])
        elif gdb < 0 and gdb > gl:
            gl = gdb
    return Margins(float(gm), float(gl), float(wgc), float(pm), float(wpc), vm, float(dm))


def bandwidth(A, B, C, D, dt: float | None = None, n: int = 4000) -> float:
    """-3 dB frequency (Hz) of a SISO closed loop, relative to its low-frequency gain (`n` log-spaced points)."""
    f = frequency_grid(dt, 1e-4, 1e3, n)
    H = np.abs(freqresp(A, B, C, D, f, dt)[:, 0, 0])
    ref = H[0]
    below = np.flatnonzero(H < ref / np.sqrt(2))
    if below.size == 0:
        return float('inf')
    i = below[0]
    if i == 0:
        return float(f[0])
    t = (np.log(ref / np.sqrt(2)) - np.log(H[i - 1])) / (np.log(H[i]) - np.log(H[i - 1]))
    return float(np.exp(np.log(f[i - 1]) + t * (np.log(f[i]) - np.log(f[i - 1]))))


def step_metrics(t: np.ndarray, y: np.ndarray, final: float, band: float = 0.02) -> dict:
    """Overshoot (% of the final value) and settling time (s) into +-`band` of it."""
    t, y = np.asarray(t), np.asarray(y)
    over = max(0.0, (np.max(y) - final) / abs(final) * 100.0) if final != 0 else np.nan
    outside = np.flatnonzero(np.abs(y - final) > band * abs(final))
    if outside.size == 0:
        ts = 0.0
    elif outside[-1] == len(t) - 1:
        ts = float('inf')
    else:
        ts = float(t[outside[-1] + 1])
    return {'overshoot_pct': float(over), 'settling_s': ts}
