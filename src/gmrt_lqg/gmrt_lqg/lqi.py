"""LQ tracking with integral action (the report's open item, section 3.6).

The eq 3.16 model is augmented with the integral of the dish position error,
xi' = theta_c - theta_ref, so a constant disturbance torque (steady wind on the
dish, input Bw) leaves no steady position error. Cost: the tracker's Q (eq 3.38)
on x, `lqg.integral_Q` on xi, R on u; reference model and feed-forward as in the
tracker. With z = [x; xi], the partitioned Riccati equations are

    P11: CARE of (Az, Bz, blkdiag(Q, Qi), R)
    P12: (Az - Bz Kz)' P12 + P12 Ar = [Q L Cr; 0] - P11 Ez,   Ez = [0; -Cr] (v enters xi')

Seed sign convention: u = K1 x + Ki xi + K2 v.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from gmrt_common.axis_params import AxisParams
from gmrt_lqg.checks import DesignError
from gmrt_lqg.design_model import STATE_LABELS, DesignModel, design_model
from gmrt_lqg.metrics import Margins, bandwidth, margins
from gmrt_lqg.regulator import lq_regulator
from gmrt_lqg.riccati import RiccatiSolution
from gmrt_lqg.tracker import AR, CR, solve_sylvester_refined, sylvester_residual, tracker_weights

__all__ = ['LqiDesign', 'lqi_design', 'augmented', 'disturbance_step', 'LABELS']

LABELS = STATE_LABELS + ('xi (integral of theta_c - theta_ref)',)


@dataclasses.dataclass(frozen=True)
class LqiDesign:
    """K1 (1x10), Ki (1x1, V/(rad s)), K2 (1x2); closed-loop poles of the 11-state loop (1/s)."""

    K1: np.ndarray
    Ki: np.ndarray
    K2: np.ndarray
    solution: RiccatiSolution
    sylvester_residual: float
    poles: np.ndarray
    bandwidth_hz: float
    margins: Margins
    model: DesignModel


def augmented(m: DesignModel) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(Az, Bz, Bwz, Ez): the model with xi' = theta_c - theta_ref appended."""
    n = m.n
    Az = np.zeros((n + 1, n + 1))
    Az[:n, :n] = m.A
    Az[n, :n] = m.C_theta[0]
    Bz = np.vstack([m.B, [[0.0]]])
    Bwz = np.vstack([m.Bw, [[0.0]]])
    Ez = np.vstack([np.zeros((n, 2)), -CR])
    return Az, Bz, Bwz, Ez


def lqi_design(p: AxisParams) -> LqiDesign:
    m = design_model(p)
    Q, R, L = tracker_weights(p, m)
    qi = p.lqg.integral_Q
    if qi <= 0:
        raise DesignError(f'Qi (lqg.integral_Q) is {qi:g}: the integral state xi would not be weighted and the '
                          f'LQI problem is not detectable; give lqg.integral_Q > 0')
    n = m.n
    Az, Bz, _, Ez = augmented(m)
    Qz = np.zeros((n + 1, n + 1))
    Qz[:n, :n] = Q
    Qz[n, n] = qi
    sol = lq_regulator(Az, Bz, Qz, R, q_name='Q (eq 3.38 with lqg.integral_Q on xi)', r_name='R (lqg.tracker_R)',
                       labels=LABELS, label='LQI')
    Kz = sol.K
    Ri = np.linalg.inv(R)
    Acl = Az - Bz @ Kz
    Mq = np.vstack([Q @ L @ CR, np.zeros((1, 2))])
    rhs = Mq - sol.P @ Ez
    P12 = solve_sylvester_refined(Acl.T, AR, rhs)
    sres = sylvester_residual(Acl.T, AR, rhs, P12)
    K2 = -Ri @ Bz.T @ P12
    K1, Ki = -Kz[:, :n], -Kz[:, n:]
    # theta_ref -> theta_c: the reference enters through Ez (xi), K2[0] r and K2[1] r'
    b = Bz[:, 0]
    Bt = (Acl @ b * K2[0, 1] + b * K2[0, 0] + Ez[:, 0])[:, None]
    Ct = np.zeros((1, n + 1))
    Ct[0, 4] = 1.0
    bw = bandwidth(Acl, Bt, Ct, np.array([[b[4] * K2[0, 1]]]))
    mg = margins(Az, Bz, Kz, np.zeros((1, 1)))
    return LqiDesign(K1, Ki, K2, sol, sres, np.linalg.eigvals(Acl), bw, mg, m)


def disturbance_step(A_cl: np.ndarray, Bw: np.ndarray, tau: float) -> np.ndarray:
    """Steady state of x' = A_cl x + Bw tau for a stable A_cl (rad, V)."""
    return -np.linalg.solve(A_cl, Bw[:, 0] * tau)
