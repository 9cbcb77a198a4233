"""Linear quadratic tracking regulator with a ramp reference model (eq 3.29-3.56, second program).

Reference model v' = Ar v, theta_ref = Cr v with Ar = [[0, 1], [0, 0]], Cr = [1, 0]
(eq 3.30-3.31); v0 = [0, ramp_rate]. Weights (eq 3.33-3.38): L = C'(C C')^-1,
C_bar = I - L C, Q = C_bar' Q1 C_bar + C' Q2 C with C the dish-position row.
The partitioned Riccati equations (eq 3.46-3.47) are solved as the program does:
P from the CARE (lqr), P12 from the Sylvester equation
(A' - P B R^-1 B') P12 + P12 Ar = Q L Cr (MATLAB lyap). Seed sign convention:

    u = K1 x + K2 v,   K1 = -R^-1 B'P,   K2 = -R^-1 B'P12      (eq 3.49-3.51)
"""
from __future__ import annotations

import dataclasses

import numpy as np
import scipy.linalg as sla

from gmrt_common.axis_params import AxisParams
from gmrt_lqg.checks import DesignError, check_psd, diag_weight
from gmrt_lqg.design_model import STATE_LABELS, DesignModel, design_model
from gmrt_lqg.metrics import Margins, bandwidth, margins
from gmrt_lqg.regulator import lq_regulator
from gmrt_lqg.riccati import RiccatiSolution

__all__ = ['AR', 'CR', 'TrackerDesign', 'tracker_weights', 'tracker_design', 'sylvester_residual',
           'solve_sylvester_refined',
           'tracker_closed_loop', 'tracker_response', 'reference_tf']

AR = np.array([[0.0, 1.0], [0.0, 0.0]])
CR = np.array([[1.0, 0.0]])


@dataclasses.dataclass(frozen=True)
class TrackerDesign:
    """K1 (1x10), K2 (1x2) in the seed's sign convention; P, P12; closed-loop poles (1/s);
    bandwidth (Hz, theta_ref -> theta_c through K2); margins of the state-feedback loop."""

    K1: np.ndarray
    K2: np.ndarray
    P: np.ndarray
    P12: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    L: np.ndarray
    solution: RiccatiSolution
    sylvester_residual: float
    poles: np.ndarray
    bandwidth_hz: float
    margins: Margins
    model: DesignModel


def tracker_weights(p: AxisParams, m: DesignModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Q of eq 3.38, R, L of eq 3.33)."""
    C = m.C_theta
    L = C.T @ np.linalg.inv(C @ C.T)
    Cbar = np.eye(m.n) - L @ C
    Q1 = check_psd('Q1 (lqg.tracker_Q1)', diag_weight('Q1 (lqg.tracker_Q1)', p.lqg.tracker_Q1, m.n), STATE_LABELS)
    Q2 = np.array([[p.lqg.tracker_Q2]])
    if Q2[0, 0] < 0:
        raise DesignError(f'Q2 (lqg.tracker_Q2) is not positive semi-definite: {Q2[0, 0]:g} on the dish '
                          f'position error; make it >= 0')
    Q = Cbar.T @ Q1 @ Cbar + C.T @ Q2 @ C
    return Q, np.array([[p.lqg.tracker_R]]), L


def sylvester_residual(M: np.ndarray, N: np.ndarray, C: np.ndarray, X: np.ndarray) -> float:
    """Componentwise relative residual of M X + X N = C."""
    F = M @ X + X @ N - C
    D = np.abs(M) @ np.abs(X) + np.abs(X) @ np.abs(N) + np.abs(C)
    return float(np.max(np.abs(F) / (D + 1e-15 * np.max(D) + 1e-300)))


def solve_sylvester_refined(M: np.ndarray, N: np.ndarray, C: np.ndarray, steps: int = 3) -> np.ndarray:
    """M X + X N = C by Bartels-Stewart (scipy) in balanced coordinates, with iterative refinement."""
    _, (s, _) = sla.matrix_balance(M, permute=False, separate=True)
    Ms = (M / s[:, None]) * s[None, :]          # Ms = S^-1 M S, X = S Xs
    Cs = C / s[:, None]
    Xs = sla.solve_sylvester(Ms, N, Cs)
    for _ in range(steps):
        Xs = Xs + sla.solve_sylvester(Ms, N, Cs - (Ms @ Xs + Xs @ N))
    return Xs * s[:, None]


def tracker_design(p: AxisParams) -> TrackerDesign:
    m = design_model(p)
    Q, R, L = tracker_weights(p, m)
    sol = lq_regulator(m.A, m.B, Q, R, q_name='Q (eq 3.38 from lqg.tracker_Q1, lqg.tracker_Q2)',
                       r_name='R (lqg.tracker_R)', labels=STATE_LABELS, label='LQTR')
    P = sol.P
    Ri = np.linalg.inv(R)
    M = m.A.T - P @ m.B @ Ri @ m.B.T
    rhs = Q @ L @ CR
    P12 = solve_sylvester_refined(M, AR, rhs)
    sres = sylvester_residual(M, AR, rhs, P12)
    K1 = -Ri @ m.B.T @ P
    K2 = -Ri @ m.B.T @ P12
    Acl = m.A + m.B @ K1
    Ar_, Br_, Cr_, Dr_ = reference_tf(m, K1, K2)
    bw = bandwidth(Ar_, Br_, Cr_, Dr_)
    mg = margins(m.A, m.B, -K1, np.zeros((1, 1)))
    return TrackerDesign(K1, K2, P, P12, Q, R, L, sol, sres, np.linalg.eigvals(Acl), bw, mg, m)


def reference_tf(m: DesignModel, K1: np.ndarray, K2: np.ndarray):
    """(A, B, C, D) from theta_ref to theta_c with v = [theta_ref, d theta_ref / dt].

    The rate feed-forward K2[1] s is realised by an extra state (a proper system):
    theta_ref enters through K2[0] + K2[1] s, so x' = Acl x + B K2[0] r + B K2[1] r'.
    With xt = x - B K2[1] r: xt' = Acl xt + (Acl B K2[1] + B K2[0]) r, theta_c = C xt + C B K2[1] r.
    """
    Acl = m.A + m.B @ K1
    b = m.B[:, 0]
    Bt = (Acl @ b * K2[0, 1] + b * K2[0, 0])[:, None]
    return Acl, Bt, m.C_theta, np.array([[(m.C_theta @ b)[0] * K2[0, 1]]])


def tracker_closed_loop(d: TrackerDesign) -> tuple[np.ndarray, np.ndarray]:
    """The program's 12-state autonomous closed loop [x; v] and its input column (B; 0; 0)."""
    m = d.model
    A = np.block([[m.A + m.B @ d.K1, m.B @ d.K2], [np.zeros((2, m.n)), AR]])
    return A, np.vstack([m.B, np.zeros((2, 1))])


def tracker_response(d: TrackerDesign, ramp_rate: float, t_end: float = 100.0, dt: float = 0.01) -> dict:
    """The program's ramp response from rest: x0 = 0, v0 = [0, ramp_rate].

    Returns t, x (n_t x 12), u (V), I_a (A), theta_c, theta_ref (rad), omega_c (rad/s).
    """
    m = d.model
    A, _ = tracker_closed_loop(d)
    t = np.arange(0.0, t_end + dt / 2, dt)
    Phi = sla.expm(A * dt)
    x = np.empty((len(t), A.shape[0]))
    x[0] = 0.0
    x[0, m.n + 1] = ramp_rate
    for i in range(1, len(t)):
        x[i] = Phi @ x[i - 1]
    u = (x[:, :m.n] @ d.K1.T + x[:, m.n:] @ d.K2.T)[:, 0]
    cur = (x[:, :m.n] @ m.C_I.T)[:, 0] + m.D_I[0, 0] * u
    return {'t': t, 'x': x, 'u': u, 'I_a': cur, 'theta_c': x[:, 4], 'theta_ref': x[:, m.n],
            'omega_c': x[:, 5]}
