"""Hankel singular values and square-root balanced truncation, continuous and discrete, own implementation.

* **stable/unstable split**: an ordered real Schur form puts the modes with
  Re s >= -eps (discrete: |z| >= 1 - eps; the rigid-body integrator of the
  design model) first; a Sylvester equation decouples them, so
  ``G = G_u + G_s`` exactly. G_u is kept whole; only G_s is truncated
  (balanced truncation of an unstable system is undefined: its Gramians are);
* the states are first scaled by a power-of-2 diagonal (``matrix_balance``:
  the design model's A has cond 5e23), which changes no transfer function;
* Gramians by Lyapunov / Stein equations, their Cholesky-like square roots
  ``P = Lc Lc'``, ``Q = Lo Lo'`` (from eigen-decompositions, robust to
  semi-definiteness), ``Lo' Lc = U S V'``; the Hankel singular values are S;
  ``T = Lc V S^-1/2``, ``Ti = S^-1/2 U' Lo'`` (Laub et al. 1987; Tombs &
  Postlethwaite 1987), and the reduced model keeps the first r columns/rows;
* **error bound**: ``||G_s - G_sr||_inf <= 2 sum(S[r:])`` (Glover 1984; Enns),
  for the discrete case as well (Al-Saggaf & Franklin 1987). :func:`hinf_norm`
  evaluates the error on a dense frequency grid refined around its peak.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import scipy.linalg as sla
from scipy import optimize

__all__ = ['Split', 'split', 'hsv', 'Reduced', 'balanced_truncation', 'hinf_norm', 'freqresp']


@dataclasses.dataclass
class Split:
    """G = (Au, Bu, Cu) + (As, Bs, Cs) + D."""

    Au: np.ndarray
    Bu: np.ndarray
    Cu: np.ndarray
    As: np.ndarray
    Bs: np.ndarray
    Cs: np.ndarray
    D: np.ndarray
    dt: float | None


def _scale(A, B, C):
    _, (sca, _) = sla.matrix_balance(A, permute=False, separate=True)
    return A / sca[:, None] * sca[None, :], B / sca[:, None], C * sca[None, :]


def split(A, B, C, D, dt: float | None = None, eps: float = 1e-6) -> Split:
    """Stable/unstable split (see the module doc); `dt` None for continuous."""
    A, B, C = _scale(np.asarray(A, float), np.asarray(B, float), np.asarray(C, float))
    scale = max(1.0, float(np.max(np.abs(np.linalg.eigvals(A)))) if dt is None else 1.0)
    if dt is None:
        unstable = lambda re, im: re >= -eps * scale   # noqa: E731
        T, Z, k = sla.schur(A, output='real', sort=unstable)
    else:
        T, Z, k = sla.schur(A, output='real', sort=lambda re, im: math.hypot(re, im) >= 1.0 - eps)
    B2, C2 = Z.T @ B, C @ Z
    n = A.shape[0]
    A11, A12, A22 = T[:k, :k], T[:k, k:], T[k:, k:]
    # X with A11 X - X A22 = -A12 decouples: [I X; 0 I]^-1 T [I X; 0 I] = diag(A11, A22)
    X = sla.solve_sylvester(A11, -A22, -A12) if k and k < n else np.zeros((k, n - k))
    Bu = B2[:k] - X @ B2[k:]
    Cs = C2[:, k:] + C2[:, :k] @ X
    return Split(A11, Bu, C2[:, :k], A22, B2[k:], Cs, np.asarray(D, float), dt)


def _sqrt_psd(M):
    w, V = np.linalg.eigh(0.5 * (M + M.T))
    return V * np.sqrt(np.clip(w, 0.0, None))[None, :]


def _gramians(A, B, C, dt):
    if dt is None:
        P = sla.solve_continuous_lyapunov(A, -B @ B.T)
        Q = sla.solve_continuous_lyapunov(A.T, -C.T @ C)
    else:
        P = sla.solve_discrete_lyapunov(A, B @ B.T)
        Q = sla.solve_discrete_lyapunov(A.T, C.T @ C)
    return P, Q


def hsv(A, B, C, dt: float | None = None) -> np.ndarray:
    """Hankel singular values of a stable system (continuous when dt is None)."""
    P, Q = _gramians(*_scale(np.asarray(A, float), np.asarray(B, float), np.asarray(C, float)), dt)
    Lc, Lo = _sqrt_psd(P), _sqrt_psd(Q)
    return np.linalg.svd(Lo.T @ Lc, compute_uv=False)


@dataclasses.dataclass
class Reduced:
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt: float | None
    hsv: np.ndarray           # of the stable part
    n_unstable: int
    order: int
    error_bound: float        # 2 x the sum of the discarded values

    def ss(self):
        import control as ct
        return ct.ss(self.A, self.B, self.C, self.D, 0 if self.dt is None else self.dt)


def balanced_truncation(A, B, C, D, order: int, dt: float | None = None) -> Reduced:
    """Square-root balanced truncation to `order` states, the unstable part kept whole."""
    sp = split(A, B, C, D, dt)
    nu = sp.Au.shape[0]
    rs = order - nu
    if rs < 0:
        raise ValueError(f'order {order} is below the {nu} unstable/marginal state(s), which are kept whole')
    if rs > sp.As.shape[0]:
        raise ValueError(f'order {order} exceeds the model order {nu + sp.As.shape[0]}')
    P, Q = _gramians(sp.As, sp.Bs, sp.Cs, dt)
    Lc, Lo = _sqrt_psd(P), _sqrt_psd(Q)
    U, S, Vt = np.linalg.svd(Lo.T @ Lc)
    isq = 1.0 / np.sqrt(S[:rs])
    T = Lc @ Vt[:rs].T * isq[None, :]
    Ti = isq[:, None] * U[:, :rs].T @ Lo.T
    Ar, Br, Cr = Ti @ sp.As @ T, Ti @ sp.Bs, sp.Cs @ T
    A_ = sla.block_diag(sp.Au, Ar)
    B_ = np.vstack([sp.Bu, Br])
    C_ = np.hstack([sp.Cu, Cr])
    return Reduced(A_, B_, C_, sp.D.copy(), dt, S, nu, order, float(2.0 * np.sum(S[rs:])))


def freqresp(A, B, C, D, w: np.ndarray, dt: float | None = None) -> np.ndarray:
    """G at the frequencies w (rad/s): array (len(w), p, m)."""
    n = A.shape[0]
    out = np.empty((w.size, C.shape[0], B.shape[1]), dtype=complex)
    I = np.eye(n)
    for i, wi in enumerate(w):
        s = 1j * wi if dt is None else np.exp(1j * wi * dt)
        out[i] = C @ np.linalg.solve(s * I - A, B) + D
    return out


def hinf_norm(A, B, C, D, dt: float | None = None, w_lo: float = 1e-3, w_hi: float | None = None,
              n: int = 3000) -> tuple[float, float]:
    """(||G||_inf, peak frequency rad/s) of a stable system: dense grid, then a bounded 1-D refinement."""
    w_hi = w_hi or (math.pi / dt if dt else 1e5)
    w = np.geomspace(w_lo, w_hi * (0.999999 if dt else 1.0), n)

    def sv(wi):
        return float(np.linalg.svd(freqresp(A, B, C, D, np.array([wi]), dt)[0], compute_uv=False)[0])

    vals = np.array([sv(x) for x in w])
    i = int(np.argmax(vals))
    lo, hi = w[max(i - 1, 0)], w[min(i + 1, w.size - 1)]
    r = optimize.minimize_scalar(lambda lw: -sv(math.exp(lw)), bounds=(math.log(lo), math.log(hi)),
                                 method='bounded', options={'xatol': 1e-6})
    best = max(vals[i], -r.fun)
    return float(best), float(w[i] if vals[i] >= -r.fun else math.exp(r.x))
