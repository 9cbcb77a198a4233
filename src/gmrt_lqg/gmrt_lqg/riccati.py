"""Trustworthy solutions of the algebraic Riccati equations of a badly conditioned design.

The eq 3.16 model has cond(A) ~ 5e23 (a 550 Hz pinion mode next to a rigid-body
integrator); Riccati solvers disagree on it. Each equation here is solved by
several independent routes and a solution is accepted only when

* its componentwise relative residual (invariant under diagonal state scaling,
  unlike the normwise one, which hides wrong solutions here) is below `tol`,
* it is stabilising and P is symmetric positive semi-definite, and
* at least two independent routes (scipy, own Schur/QZ, Newton; python-control counts
  as scipy unless slycot is installed) agree on the gain (entrywise, relative to the
  row's largest).

Otherwise :class:`RiccatiError` says which routes failed and how. Routes (CARE):
``scipy`` (solve_continuous_are, balanced), ``scipy-unbalanced``,
``python-control`` (control.care: slycot when installed, else scipy),
``schur-scaled`` (own: ordered real Schur of the Hamiltonian after a symplectic
power-of-2 diagonal scaling), ``newton`` (own: Newton-Kleinman on Lyapunov
equations, from K = 0 when A is stable, else from the best other route).
The DARE has the same five, with scipy's discrete solver, an ordered QZ of
the symplectic pencil and Newton-Hewer on Stein equations.

Convention: CARE  A'P + PA - (PB + S) R^-1 (B'P + S') + Q = 0,  K = R^-1 (B'P + S');
DARE  P = A'PA - (A'PB + S)(R + B'PB)^-1 (B'PA + S') + Q,  K = (R + B'PB)^-1 (B'PA + S');
u = -K x in both.
"""
from __future__ import annotations

import dataclasses
import warnings
from typing import Callable

import numpy as np
import scipy.linalg as sla

__all__ = ['RiccatiError', 'Candidate', 'RiccatiSolution', 'care', 'dare', 'care_residual', 'dare_residual',
           'gain_spread']

TOL_RESIDUAL = 1e-7
TOL_AGREE = 1e-5


class RiccatiError(RuntimeError):
    """No Riccati solution could be trusted; the message lists each route and why it was rejected."""


@dataclasses.dataclass(frozen=True)
class Candidate:
    """One route's answer: residual (componentwise), normwise residual, stabilising, error text."""

    solver: str
    P: np.ndarray | None
    K: np.ndarray | None
    residual: float
    residual_norm: float
    stabilising: bool
    error: str | None = None
    trusted: bool = False
    agrees: bool = False

    def summary(self) -> str:
        if self.error:
            return f'{self.solver}: failed ({self.error})'
        tag = 'trusted' if self.trusted and self.agrees else ('trusted, disagrees' if self.trusted else 'rejected')
        return (f'{self.solver}: residual {self.residual:.2e} (normwise {self.residual_norm:.2e}), '
                f'{"stabilising" if self.stabilising else "NOT stabilising"}, {tag}')


@dataclasses.dataclass(frozen=True)
class RiccatiSolution:
    """The accepted solution: P, gain K (u = -K x), its residual, the route, and every route's answer."""

    P: np.ndarray
    K: np.ndarray
    residual: float
    solver: str
    spread: float
    candidates: tuple[Candidate, ...]
    label: str
    closed_loop_poles: np.ndarray

    def report(self) -> str:
        lines = [f'{self.label}: accepted {self.solver}, residual {self.residual:.2e}, '
                 f'solver spread {self.spread:.1e}']
        lines += ['  ' + c.summary() for c in self.candidates]
        return '\n'.join(lines)


# ---------------------------------------------------------------- residuals

def _prep(A, B, Q, R, S):
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    Q = np.asarray(Q, float)
    R = np.atleast_2d(np.asarray(R, float))
    S = np.zeros((A.shape[0], B.shape[1])) if S is None else np.asarray(S, float)
    return A, B, Q, R, S


def _ratio(F: np.ndarray, D: np.ndarray) -> float:
    tiny = np.finfo(float).tiny + 1e-300
    den = D + 1e-15 * np.max(D) + tiny
    return float(np.max(np.abs(F) / den))


def care_residual(A, B, Q, R, P, S=None) -> tuple[float, float]:
    """(componentwise, normwise) relative residual of the CARE at P."""
    A, B, Q, R, S = _prep(A, B, Q, R, S)
    Ri = np.linalg.inv(R)
    PB = P @ B + S
    F = A.T @ P + P @ A - PB @ Ri @ PB.T + Q
    D = np.abs(A.T) @ np.abs(P) + np.abs(P) @ np.abs(A) + np.abs(PB) @ np.abs(Ri) @ np.abs(PB.T) + np.abs(Q)
    nrm = np.linalg.norm(F) / (2 * np.linalg.norm(A.T @ P) + np.linalg.norm(PB @ Ri @ PB.T)
                               + np.linalg.norm(Q) + np.finfo(float).tiny)
    return _ratio(F, D), float(nrm)


def dare_residual(A, B, Q, R, P, S=None) -> tuple[float, float]:
    """(componentwise, normwise) relative residual of the DARE at P."""
    A, B, Q, R, S = _prep(A, B, Q, R, S)
    W = R + B.T @ P @ B
    Wi = np.linalg.inv(W)
    APB = A.T @ P @ B + S
    F = A.T @ P @ A - P - APB @ Wi @ APB.T + Q
    D = (np.abs(A.T) @ np.abs(P) @ np.abs(A) + np.abs(P) + np.abs(APB) @ np.abs(Wi) @ np.abs(APB.T)
         + np.abs(Q))
    nrm = np.linalg.norm(F) / (np.linalg.norm(A.T @ P @ A) + np.linalg.norm(P) + np.linalg.norm(APB @ Wi @ APB.T)
                               + np.linalg.norm(Q) + np.finfo(float).tiny)
    return _ratio(F, D), float(nrm)


def gain_spread(K1: np.ndarray, K2: np.ndarray) -> float:
    """Largest entrywise gain difference, relative to the largest entry of its row."""
    K1, K2 = np.atleast_2d(K1), np.atleast_2d(K2)
    scale = np.maximum(np.max(np.abs(K1), axis=1, keepdims=True), np.finfo(float).tiny)
    return float(np.max(np.abs(K1 - K2) / scale))


# ---------------------------------------------------------------- scaling

def _pow2(x: np.ndarray) -> np.ndarray:
    return np.exp2(np.round(np.log2(x)))


def _symplectic_scaling(A: np.ndarray, G: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """Diagonal d (powers of 2) for x = diag(d) xs, from balancing the Hamiltonian pattern."""
    n = A.shape[0]
    H = np.block([[np.abs(A), np.abs(G)], [np.abs(Q), np.abs(A.T)]])
    _, (s, _) = sla.matrix_balance(H, permute=False, separate=True)
    return _pow2(np.sqrt(s[:n] / s[n:]))


def _scaled(A, B, Q, d):
    """Problem in xs = x / d: As = D^-1 A D, Bs = D^-1 B, Qs = D Q D (P = D^-1 Ps D^-1)."""
    return (A / d[:, None]) * d[None, :], B / d[:, None], Q * np.outer(d, d)


# ---------------------------------------------------------------- CARE routes

def _care_schur(A, B, Q, R):
    G = B @ np.linalg.solve(R, B.T)
    d = _symplectic_scaling(A, G, Q)
    As, Bs, Qs = _scaled(A, B, Q, d)
    Gs = Bs @ np.linalg.solve(R, Bs.T)
    n = A.shape[0]
    H = np.block([[As, -Gs], [-Qs, -As.T]])
    T, Z, sdim = sla.schur(H, output='real', sort='lhp')
    if sdim != n:
        raise np.linalg.LinAlgError(f'Hamiltonian has {sdim} stable eigenvalues, expected {n} '
                                    f'(eigenvalues on the imaginary axis)')
    U11, U21 = Z[:n, :n], Z[n:, :n]
    Ps = np.linalg.solve(U11.T, U21.T).T
    Ps = 0.5 * (Ps + Ps.T)
    return Ps / np.outer(d, d)


def _care_newton(A, B, Q, R, P0=None, iters=60):
    G = B @ np.linalg.solve(R, B.T)
    d = _symplectic_scaling(A, G, Q)
    As, Bs, Qs = _scaled(A, B, Q, d)
    Ks = np.zeros((B.shape[1], A.shape[0])) if P0 is None else np.linalg.solve(R, Bs.T @ (P0 * np.outer(d, d)))
    for _ in range(iters):
        Ak = As - Bs @ Ks
        if np.max(np.linalg.eigvals(Ak).real) >= 0:
            raise np.linalg.LinAlgError('Newton iterate is not stabilising')
        X = sla.solve_continuous_lyapunov(Ak.T, -(Qs + Ks.T @ R @ Ks))
        X = 0.5 * (X + X.T)
        Kn = np.linalg.solve(R, Bs.T @ X)
        step = gain_spread(Kn, Ks)
        Ks = Kn
        if step < 1e-12:
            break
    return X / np.outer(d, d)


def _care_scipy(balanced):
    def solve(A, B, Q, R):
        return sla.solve_continuous_are(A, B, Q, R, balanced=balanced)
    return solve


def _control_name() -> str:
    """python-control's backend: slycot when installed, else scipy (then not an independent route)."""
    try:
        import slycot  # noqa: F401
        return 'python-control(slycot)'
    except ImportError:
        return 'python-control(scipy)'


def _care_control(A, B, Q, R):
    import control as ct
    X, _, _ = ct.care(A, B, Q, R)
    return np.asarray(X)


# ---------------------------------------------------------------- DARE routes

def _dare_qz(A, B, Q, R):
    G = B @ np.linalg.solve(R, B.T)
    d = _symplectic_scaling(A, G, Q)
    As, Bs, Qs = _scaled(A, B, Q, d)
    Gs = Bs @ np.linalg.solve(R, Bs.T)
    n = A.shape[0]
    I, O = np.eye(n), np.zeros((n, n))
    L = np.block([[As, O], [-Qs, I]])
    M = np.block([[I, Gs], [O, As.T]])
    _, _, alpha, beta, _, Z = sla.ordqz(L, M, sort='iuc', output='real')
    inside = np.abs(alpha) < np.abs(beta)
    if int(np.sum(inside)) != n:
        raise np.linalg.LinAlgError(f'symplectic pencil has {int(np.sum(inside))} eigenvalues inside the unit '
                                    f'circle, expected {n}')
    U11, U21 = Z[:n, :n], Z[n:, :n]
    Ps = np.linalg.solve(U11.T, U21.T).T
    Ps = 0.5 * (Ps + Ps.T)
    return Ps / np.outer(d, d)


def _dare_newton(A, B, Q, R, P0=None, iters=80):
    G = B @ np.linalg.solve(R, B.T)
    d = _symplectic_scaling(A, G, Q)
    As, Bs, Qs = _scaled(A, B, Q, d)
    if P0 is None:
        Ks = np.zeros((B.shape[1], A.shape[0]))
    else:
        Ps0 = P0 * np.outer(d, d)
        Ks = np.linalg.solve(R + Bs.T @ Ps0 @ Bs, Bs.T @ Ps0 @ As)
    for _ in range(iters):
        Ak = As - Bs @ Ks
        if np.max(np.abs(np.linalg.eigvals(Ak))) >= 1.0:
            raise np.linalg.LinAlgError('Newton iterate is not stabilising')
        X = sla.solve_discrete_lyapunov(Ak.T, Qs + Ks.T @ R @ Ks)
        X = 0.5 * (X + X.T)
        Kn = np.linalg.solve(R + Bs.T @ X @ Bs, Bs.T @ X @ As)
        step = gain_spread(Kn, Ks)
        Ks = Kn
        if step < 1e-12:
            break
    return X / np.outer(d, d)


def _dare_scipy(balanced):
    def solve(A, B, Q, R):
        return sla.solve_discrete_are(A, B, Q, R, balanced=balanced)
    return solve


def _dare_control(A, B, Q, R):
    import control as ct
    X, _, _ = ct.dare(A, B, Q, R)
    return np.asarray(X)


# ---------------------------------------------------------------- driver

def _family(solver: str) -> str:
    """Routes sharing code count once in the cross-check (python-control without slycot is scipy)."""
    if solver.startswith('scipy') or solver == 'python-control(scipy)':
        return 'scipy'
    if solver.startswith('newton'):
        return 'newton'
    if solver.startswith('python-control'):
        return 'slycot'
    return 'own-schur'


def _solve(kind: str, A, B, Q, R, S, label: str, tol: float, tol_agree: float) -> RiccatiSolution:
    A, B, Q, R, S = _prep(A, B, Q, R, S)
    Ri = np.linalg.inv(R)
    # remove the cross term: At = A - B R^-1 S', Qt = Q - S R^-1 S' (same P)
    At = A - B @ Ri @ S.T
    Qt = Q - S @ Ri @ S.T
    Qt = 0.5 * (Qt + Qt.T)
    continuous = kind == 'care'
    if continuous:
        routes: list[tuple[str, Callable]] = [('scipy', _care_scipy(True)), ('scipy-unbalanced', _care_scipy(False)),
                                              (_control_name(), _care_control), ('schur-scaled', _care_schur)]
        newton, resid = _care_newton, care_residual
        ev0 = np.linalg.eigvals(At)
        stable0 = np.max(ev0.real) < -1e-9 * max(np.max(np.abs(ev0)), 1.0)  # a numerical 0 is not stable
    else:
        routes = [('scipy', _dare_scipy(True)), ('scipy-unbalanced', _dare_scipy(False)),
                  (_control_name(), _dare_control), ('qz-scaled', _dare_qz)]
        newton, resid = _dare_newton, dare_residual
        stable0 = np.max(np.abs(np.linalg.eigvals(At))) < 1 - 1e-9

    def gain(P):
        if continuous:
            return Ri @ (B.T @ P + S.T)
        return np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A + S.T)

    def evaluate(name, fn) -> Candidate:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter('ignore')
                P = fn()
            P = np.asarray(P, float)
            if not np.all(np.isfinite(P)):
                raise np.linalg.LinAlgError('non-finite solution')
            P = 0.5 * (P + P.T)
            K = gain(P)
            r, rn = resid(A, B, Q, R, P, S)
            ev = np.linalg.eigvals(A - B @ K)
            stab = bool(np.max(ev.real) < 0) if continuous else bool(np.max(np.abs(ev)) < 1)
            w = np.linalg.eigvalsh(P)
            psd = w[0] >= -1e-8 * max(abs(w[-1]), np.finfo(float).tiny)
            return Candidate(name, P, K, r, rn, stab, None if psd else 'P is not positive semi-definite',
                             trusted=bool(r <= tol and stab and psd))
        except Exception as exc:  # every failure is recorded and reported
            return Candidate(name, None, None, np.inf, np.inf, False, f'{type(exc).__name__}: {exc}'.strip())

    cands = [evaluate(name, lambda fn=fn: fn(At, B, Qt, R)) for name, fn in routes]
    if stable0:
        cands.append(evaluate('newton', lambda: newton(At, B, Qt, R)))
    else:
        good = [c for c in cands if c.P is not None and c.stabilising]
        if good:
            best = min(good, key=lambda c: c.residual)
            cands.append(evaluate(f'newton(from {best.solver})', lambda: newton(At, B, Qt, R, best.P)))
        else:
            cands.append(Candidate('newton', None, None, np.inf, np.inf, False,
                                   'no stabilising starting gain (no route gave one)'))
    trusted = [c for c in cands if c.trusted]
    # the largest group of trusted routes that agree with each other
    best_group: list[Candidate] = []
    for c in trusted:
        group = [o for o in trusted if gain_spread(c.K, o.K) <= tol_agree]
        if len(group) > len(best_group) or (len(group) == len(best_group) and best_group
                                            and min(g.residual for g in group) < min(g.residual for g in best_group)):
            best_group = group
    names = {c.solver for c in best_group}
    cands = [dataclasses.replace(c, agrees=c.solver in names) for c in cands]
    if len({_family(c.solver) for c in best_group}) < 2:
        detail = '\n  '.join(c.summary() for c in cands)
        why = ('no route gave a trusted solution' if not trusted else
               'fewer than two independent routes (scipy / own Schur or QZ / Newton) agree on the gain')
        raise RiccatiError(f'{label}: {why} (residual tol {tol:g}, agreement tol {tol_agree:g}); '
                           f'the design is too badly conditioned or not stabilisable/detectable:\n  {detail}\n'
                           f'Fix: check the weights and the model, or rescale the states.')
    chosen = min(best_group, key=lambda c: c.residual)
    spread = max(gain_spread(chosen.K, g.K) for g in best_group)
    poles = np.linalg.eigvals(A - B @ chosen.K)
    return RiccatiSolution(chosen.P, chosen.K, chosen.residual, chosen.solver, spread, tuple(cands), label,
                           poles)


def care(A, B, Q, R, S=None, label: str = 'CARE', tol: float = TOL_RESIDUAL,
         tol_agree: float = TOL_AGREE) -> RiccatiSolution:
    """Stabilising solution of the continuous Riccati equation, cross-checked (module docstring)."""
    return _solve('care', A, B, Q, R, S, label, tol, tol_agree)


def dare(A, B, Q, R, S=None, label: str = 'DARE', tol: float = TOL_RESIDUAL,
         tol_agree: float = TOL_AGREE) -> RiccatiSolution:
    """Stabilising solution of the discrete Riccati equation, cross-checked (module docstring)."""
    return _solve('dare', A, B, Q, R, S, label, tol, tol_agree)
