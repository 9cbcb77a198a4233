"""N4SID (Van Overschee & De Moor 1994), the deterministic-stochastic subspace method, own implementation.

With `i` block rows: past and future block Hankel matrices of inputs and
outputs, the oblique projection of the future outputs along the future
inputs onto the past data ``O_i = Y_f /_{U_f} W_p`` (through an LQ
factorisation), its SVD ``O_i = U S V'`` giving the extended observability
matrix ``Gamma_i = U_n S_n^1/2`` and the state sequence, and finally A, B, C, D
by least squares on ``[X_{i+1}; Y_i] = [A B; C D] [X_i; U_i]``.
The order is the number of singular values above the largest gap (or given).
"""
from __future__ import annotations

import dataclasses

import numpy as np

from .iddata import IdData
from .modal import Mode, modes

__all__ = ['N4sidModel', 'n4sid', 'block_hankel']


@dataclasses.dataclass
class N4sidModel:
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt: float
    sv: np.ndarray
    order: int
    block_rows: int

    def modes(self, f_max: float | None = None) -> list[Mode]:
        return modes(self.A, self.dt, f_max)


def block_hankel(x: np.ndarray, rows: int, cols: int) -> np.ndarray:
    """Block Hankel matrix of a (N, m) series: `rows` block rows, `cols` columns."""
    m = x.shape[1]
    H = np.empty((rows * m, cols))
    for i in range(rows):
        H[i * m:(i + 1) * m] = x[i:i + cols].T
    return H


def n4sid(d: IdData, order: int | None = None, block_rows: int = 20) -> N4sidModel:
    """N4SID on id data (see the module doc)."""
    u = d.u[:, None]
    y = d.y
    i = block_rows
    m, p = u.shape[1], y.shape[1]
    j = d.n - 2 * i + 1
    if j < 4 * i * (m + p):
        raise ValueError(f'{d.n} samples are too few for {i} block rows')
    U = block_hankel(u, 2 * i, j) / np.sqrt(j)
    Y = block_hankel(y, 2 * i, j) / np.sqrt(j)
    Up, Uf = U[:i * m], U[i * m:]
    Yp, Yf = Y[:i * p], Y[i * p:]
    Wp = np.vstack([Up, Yp])
    # oblique projection Y_f /_{U_f} W_p via least squares on [U_f; W_p]
    Z = np.vstack([Uf, Wp])
    coef, *_ = np.linalg.lstsq(Z.T, Yf.T, rcond=None)
    Lw = coef[Uf.shape[0]:].T                      # the part along W_p
    O = Lw @ Wp
    Us, S, _ = np.linalg.svd(O, full_matrices=False)
    if order is None:
        lg = np.log(S[:min(30, S.size - 1)] + 1e-300)
        order = int(np.argmax(lg[:-1] - lg[1:]) + 1)
    n = order
    Gam = Us[:, :n] * np.sqrt(S[:n])
    Gam_m = Gam[:-p]                                # Gamma_{i-1}
    Xi = np.linalg.pinv(Gam) @ O
    # state at i+1: the projection with one more block row of past
    Wp1 = np.vstack([U[:(i + 1) * m], Y[:(i + 1) * p]])
    Uf1 = U[(i + 1) * m:]
    Yf1 = Y[(i + 1) * p:]
    Z1 = np.vstack([Uf1, Wp1])
    coef1, *_ = np.linalg.lstsq(Z1.T, Yf1.T, rcond=None)
    O1 = coef1[Uf1.shape[0]:].T @ Wp1
    Xi1 = np.linalg.pinv(Gam_m) @ O1
    Yi = Y[i * p:(i + 1) * p]
    Ui = U[i * m:(i + 1) * m]
    lhs = np.vstack([Xi1, Yi])
    rhs = np.vstack([Xi, Ui])
    theta, *_ = np.linalg.lstsq(rhs.T, lhs.T, rcond=None)
    theta = theta.T
    A, B = theta[:n, :n], theta[:n, n:]
    C, D = theta[n:, :n], theta[n:, n:]
    return N4sidModel(A, B, C, D, d.dt, S, n, i)
