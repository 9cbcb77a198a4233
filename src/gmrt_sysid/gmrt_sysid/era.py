"""Eigensystem Realization Algorithm (Juang & Pappa 1985) from input/output data.

1. Markov parameters (the impulse response h_0, h_1, ... of every output to
   the input) by least squares on a finite impulse response of `L` taps,
   with their standard errors;
2. the Hankel matrix is sized from the data: the impulse response is used up
   to its last tap that stands 3 sigma above its noise, and split into
   ``r`` block rows and ``s`` columns with ``r + s = that length``;
3. SVD of the Hankel matrix ``H(0) = U S V'``; the order is the number of
   singular values above the noise (3 x the norm a Hankel of the taps' noise
   would have, sigma (sqrt(r p) + sqrt(s))) plus 4, rounded up to even:
   over-ordered, so that weak modes (the 6 Hz mode is 1 % of the 1.2 Hz
   one in the tacho) get states, and the noise modes that come with them
   are screened out by the stabilisation diagram, unless the order is given;
4. ``A = S^-1/2 U' H(1) V S^-1/2``, ``B`` the first column block of
   ``S^1/2 V'``, ``C`` the first row block of ``U S^1/2``, ``D = h_0``.

:func:`stabilisation` runs 3-4 for every even order up to a maximum: a mode
that stays put (frequency within 1 %, damping within 5 % of the previous
order) is physical; one that wanders is a noise mode.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from .iddata import IdData
from .modal import Mode, modes

__all__ = ['Markov', 'markov', 'EraModel', 'era', 'hankel_size', 'stabilisation', 'stable_count', 'choose_size']


@dataclasses.dataclass
class Markov:
    h: np.ndarray            # (L, p) taps: h[k] = response at sample k to a unit sample at 0
    sd: np.ndarray           # (L, p) standard errors
    dt: float

    @property
    def significant_length(self) -> int:
        """Taps up to the last where the response's envelope (rms over 10 taps, all outputs, in noise
        units) stands at twice the noise (at least 16); single 3-sigma taps of noise do not count."""
        z2 = np.mean((self.h / np.maximum(self.sd, 1e-300)) ** 2, axis=1)
        env = np.sqrt(np.convolve(z2, np.ones(10) / 10, mode='same'))
        idx = np.flatnonzero(env > 2.0)
        return int(max(16, (idx[-1] + 1) if idx.size else 16))


def markov(d: IdData, taps: int | None = None) -> Markov:
    """Least-squares FIR of `taps` taps (default: 6 s of response, at most a fifth of the record)."""
    L = taps or int(min(round(6.0 / d.dt), d.n // 5))
    u = d.u
    N = u.size
    # regression matrix of delayed inputs (Toeplitz)
    Phi = np.zeros((N - L, L))
    for k in range(L):
        Phi[:, k] = u[L - k:N - k]
    Y = d.y[L:]
    theta, *_ = np.linalg.lstsq(Phi, Y, rcond=None)
    res = Y - Phi @ theta
    s2 = np.sum(res ** 2, axis=0) / max(N - 2 * L, 1)
    cov_diag = np.diag(np.linalg.pinv(Phi.T @ Phi))
    sd = np.sqrt(np.outer(cov_diag, s2))
    return Markov(theta, sd, d.dt)


def hankel_size(mk: Markov) -> tuple[int, int]:
    """(block rows r, columns s) from the significant length of the impulse response."""
    n = mk.significant_length - 1          # h_0 is D; h_1 .. h_n build H(0) and H(1)
    r = max(4, n // 2)
    s = max(4, n - r - 1)
    return r, s


def _hankels(mk: Markov, r: int, s: int):
    p = mk.h.shape[1]
    need = r + s + 1
    if mk.h.shape[0] < need:
        raise ValueError(f'the Hankel matrix {r} x {s} needs {need} Markov parameters, {mk.h.shape[0]} available')
    H0 = np.zeros((r * p, s))
    H1 = np.zeros((r * p, s))
    for i in range(r):
        for j in range(s):
            H0[i * p:(i + 1) * p, j] = mk.h[1 + i + j]
            H1[i * p:(i + 1) * p, j] = mk.h[2 + i + j]
    return H0, H1


@dataclasses.dataclass
class EraModel:
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt: float
    sv: np.ndarray           # Hankel singular values
    order: int
    r: int
    s: int
    noise_sv: float          # the singular-value level of noise

    def modes(self, f_max: float | None = None) -> list[Mode]:
        return modes(self.A, self.dt, f_max)


def _realise(H0, H1, U, S, Vt, n, p, h0, dt, r, s, noise):
    Sr = S[:n]
    isq = 1.0 / np.sqrt(Sr)
    A = (isq[:, None] * U[:, :n].T) @ H1 @ (Vt[:n].T * isq[None, :])
    ctrb = np.sqrt(Sr)[:, None] * Vt[:n]
    obsv = U[:, :n] * np.sqrt(Sr)[None, :]
    return EraModel(A, ctrb[:, :1], obsv[:p], h0[None, :].T, dt, S, n, r, s, noise)


def era(mk: Markov, order: int | None = None, r: int | None = None, s: int | None = None) -> EraModel:
    """ERA on Markov parameters; Hankel size and order from the data unless given (see choose_size)."""
    r0, s0 = hankel_size(mk)
    r, s = r or r0, s or s0
    p = mk.h.shape[1]
    H0, H1 = _hankels(mk, r, s)
    U, S, Vt = np.linalg.svd(H0, full_matrices=False)
    sig = float(np.median(mk.sd[1:r + s + 1]))
    noise = 3.0 * sig * (math.sqrt(r * p) + math.sqrt(s))
    n = order if order is not None else int(2 * math.ceil((max(2, np.sum(S > noise)) + 4) / 2))
    n = min(n, S.size)
    return _realise(H0, H1, U, S, Vt, n, p, mk.h[0], mk.dt, r, s, noise)


def stabilisation(mk: Markov, max_order: int, r: int | None = None, s: int | None = None,
                  f_max: float | None = None, df: float = 0.01, dz: float = 0.05) -> list[dict]:
    """For each even order 2..max_order: the modes, each flagged stable against the previous order
    (frequency within `df`, damping within `dz`, relative, damping floored at 0.05), and `run`: for how
    many consecutive orders up to this one it has been stable."""
    r0, s0 = hankel_size(mk)
    r, s = r or r0, s or s0
    p = mk.h.shape[1]
    H0, H1 = _hankels(mk, r, s)
    U, S, Vt = np.linalg.svd(H0, full_matrices=False)
    out, prev = [], []
    for n in range(2, min(max_order, S.size) + 1, 2):
        m = _realise(H0, H1, U, S, Vt, n, p, mk.h[0], mk.dt, r, s, 0.0).modes(f_max)
        rows = []
        for md in m:
            near = [q for q in prev if abs(q['freq_hz'] - md.freq_hz) <= df * md.freq_hz
                    and abs(q['damping'] - md.damping) <= dz * max(md.damping, 0.05)]
            phys = 0.0 < md.damping < 1.0
            run = (max(q['run'] for q in near) + 1) if (near and phys) else (1 if phys else 0)
            rows.append({'freq_hz': md.freq_hz, 'damping': md.damping, 'stable': bool(near) and phys, 'run': run})
        out.append({'order': n, 'modes': rows})
        prev = rows
    return out


def stable_count(diagram: list[dict], min_run: int = 3) -> tuple[int, int]:
    """(most modes stable over `min_run` consecutive orders at one order, the lowest such order)."""
    best = (0, diagram[-1]['order'] if diagram else 2)
    for row in diagram:
        k = sum(1 for q in row['modes'] if q['run'] >= min_run)
        if k > best[0]:
            best = (k, row['order'])
    return best


def choose_size(mk: Markov, max_order: int = 20, f_max: float | None = None) -> tuple[int, int, int]:
    """(r, s, order) from the data: among Hankel sizes up to the significant length, the one whose
    stabilisation diagram holds the most modes stable over 3 orders (ties: the smaller matrix), and
    the lowest order at which they all stand. A large Hankel favours the slow, strong 1.2 Hz mode and
    buries the weak, fast 6 Hz one under noise; a small one the reverse."""
    r_max, _ = hankel_size(mk)
    sizes = sorted({r for r in (8, 12, 16, 24, 32, 48, 64, 96) if r < r_max} | {r_max})
    best = None
    for r in sizes:
        k, n = stable_count(stabilisation(mk, max_order, r, r, f_max))
        if best is None or k > best[0]:
            best = (k, r, n)
    _, r, n = best
    return r, r, n
