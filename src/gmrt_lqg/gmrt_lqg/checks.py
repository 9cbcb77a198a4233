"""Refuse bad design input: weights that are not (semi-)definite, dimension mismatches,
designs that are not stabilisable or not detectable.

Every error is a :class:`DesignError` that names the matrix, where it comes from
(the config key), the state or mode concerned, and the fix.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np
import scipy.linalg

__all__ = ['DesignError', 'as_matrix', 'check_shape', 'check_psd', 'check_pd', 'check_stabilisable',
           'check_detectable', 'diag_weight']


class DesignError(ValueError):
    """A controller or estimator design cannot be made from this input; the message says why and where."""


def _labels(labels: Sequence[str] | None, n: int, stem: str = 'x') -> list[str]:
    if labels is not None and len(labels) == n:
        return list(labels)
    return [f'{stem}{i + 1}' for i in range(n)]


def as_matrix(name: str, M, shape: tuple[int, int] | None = None) -> np.ndarray:
    """`M` as a finite 2-D float array (a scalar becomes 1x1); checks `shape` when given."""
    try:
        A = np.atleast_2d(np.asarray(M, dtype=float))
    except (TypeError, ValueError):
        raise DesignError(f'{name} is not a numeric matrix: {M!r}') from None
    if A.ndim != 2:
        raise DesignError(f'{name} must be a matrix, got an array of {A.ndim} dimensions')
    if not np.all(np.isfinite(A)):
        i, j = np.argwhere(~np.isfinite(A))[0]
        raise DesignError(f'{name} has a non-finite entry {A[i, j]} at ({i + 1}, {j + 1}); give a finite number')
    if shape is not None:
        check_shape(name, A, shape)
    return A


def check_shape(name: str, M: np.ndarray, shape: tuple[int, int]) -> None:
    if M.shape != tuple(shape):
        raise DesignError(f'{name} has shape {M.shape[0]}x{M.shape[1]}, expected {shape[0]}x{shape[1]} '
                          f'(dimension mismatch); give {shape[0]}x{shape[1]}')


def diag_weight(name: str, values: Sequence[float], n: int) -> np.ndarray:
    """Diagonal weight matrix from a list of `n` numbers (a config tuple)."""
    v = np.asarray(values, dtype=float).ravel()
    if v.size != n:
        raise DesignError(f'{name} has {v.size} diagonal entries, expected {n} (dimension mismatch)')
    return np.diag(v)


def _symmetric(name: str, M: np.ndarray) -> np.ndarray:
    if M.shape[0] != M.shape[1]:
        raise DesignError(f'{name} must be square, got {M.shape[0]}x{M.shape[1]}')
    scale = max(np.max(np.abs(M)), np.finfo(float).tiny)
    asym = np.max(np.abs(M - M.T))
    if asym > 1e-9 * scale:
        i, j = np.unravel_index(np.argmax(np.abs(M - M.T)), M.shape)
        raise DesignError(f'{name} is not symmetric: entry ({i + 1}, {j + 1}) = {M[i, j]:.6g} but '
                          f'({j + 1}, {i + 1}) = {M[j, i]:.6g}; a weight or covariance must be symmetric')
    return 0.5 * (M + M.T)


def check_psd(name: str, M: np.ndarray, labels: Sequence[str] | None = None) -> np.ndarray:
    """Symmetrised `M`; raises unless it is positive semi-definite (eigenvalues >= -1e-12 max)."""
    M = _symmetric(name, M)
    w, V = np.linalg.eigh(M)
    tol = 1e-12 * max(np.max(np.abs(w)), np.finfo(float).tiny)
    if w[0] < -tol:
        lab = _labels(labels, M.shape[0])
        k = int(np.argmax(np.abs(V[:, 0])))
        raise DesignError(f'{name} is not positive semi-definite: eigenvalue {w[0]:.6g} on state {lab[k]}; '
                          f'make every weight >= 0')
    return M


def check_pd(name: str, M: np.ndarray, labels: Sequence[str] | None = None) -> np.ndarray:
    """Symmetrised `M`; raises unless it is positive definite."""
    M = _symmetric(name, M)
    w, V = np.linalg.eigh(M)
    if w[0] <= 1e-14 * max(np.max(np.abs(w)), np.finfo(float).tiny) or w[0] <= 0.0:
        lab = _labels(labels, M.shape[0], 'u')
        k = int(np.argmax(np.abs(V[:, 0])))
        raise DesignError(f'{name} is not positive definite: eigenvalue {w[0]:.6g} on {lab[k]}; '
                          f'make every weight > 0')
    return M


def _balanced(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Diagonal similarity D (as a vector) balancing A; returns (D^-1 A D, d)."""
    _, (s, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    return (A / s[:, None]) * s[None, :], s


def _unstable_modes(A: np.ndarray, continuous: bool):
    """Eigen-decomposition of the balanced A, with the modes that are not strictly stable."""
    Ab, s = _balanced(A)
    lam, VL, VR = scipy.linalg.eig(Ab, left=True, right=True)
    rho = max(np.max(np.abs(lam)), 1.0)
    if continuous:
        bad = lam.real >= -1e-9 * rho
    else:
        bad = np.abs(lam) >= 1.0 - 1e-9
    return lam, VL, VR, s, bad


def _mode_text(lam: complex, continuous: bool, dt: float | None) -> str:
    if continuous:
        f = abs(lam.imag) / (2 * np.pi)
    else:
        f = abs(np.angle(lam)) / (2 * np.pi * (dt or 1.0))
    return f'mode {lam.real:.4g}{lam.imag:+.4g}j ({f:.3g} Hz)'


def check_stabilisable(name: str, A: np.ndarray, B: np.ndarray, labels: Sequence[str] | None = None,
                       continuous: bool = True, dt: float | None = None, tol: float = 1e-10) -> None:
    """PBH test: every mode that is not stable must be reachable from B (left eigenvector w, w' B != 0)."""
    lam, VL, _, s, bad = _unstable_modes(A, continuous)
    Bb = B / s[:, None]
    lab = _labels(labels, A.shape[0])
    for i in np.flatnonzero(bad):
        w = VL[:, i]
        g = np.linalg.norm(w.conj() @ Bb) / (np.linalg.norm(w) * max(np.linalg.norm(Bb), np.finfo(float).tiny))
        if g < tol:
            k = int(np.argmax(np.abs(w) / s))
            raise DesignError(f'{name} is not stabilisable: {_mode_text(lam[i], continuous, dt)} cannot be '
                              f'moved by the input (mostly state {lab[k]}); give the input a path to it '
                              f'or remove that state')


def check_detectable(name: str, A: np.ndarray, C: np.ndarray, labels: Sequence[str] | None = None,
                     continuous: bool = True, dt: float | None = None, tol: float = 1e-10,
                     weight: bool = False) -> None:
    """PBH test: every mode that is not stable must be seen by C (or by the weight Q when `weight`)."""
    lam, _, VR, s, bad = _unstable_modes(A, continuous)
    Cb = C * s[None, :]
    lab = _labels(labels, A.shape[0])
    for i in np.flatnonzero(bad):
        v = VR[:, i]
        g = np.linalg.norm(Cb @ v) / (np.linalg.norm(v) * max(np.linalg.norm(Cb), np.finfo(float).tiny))
        if g < tol:
            k = int(np.argmax(np.abs(v * s)))
            what = 'weighted in Q' if weight else 'seen by the measurements'
            fix = 'put weight on that state' if weight else 'measure it or a state coupled to it'
            raise DesignError(f'{name} is not detectable: {_mode_text(lam[i], continuous, dt)} is not {what} '
                              f'(mostly state {lab[k]}); {fix}')
