"""Linear quadratic regulator on the eq 3.16 model (eq 3.19-3.28, the first program).

u = -K x with K = R^-1 B'P (MATLAB's lqr; the report's eq 3.25 writes the sign
into K, eq 3.28 prints this K). The response is the program's: zero input, the
dish `lqg.lqr_offset` off (0.4167 deg), motor current by the program's `curr`
formula I_a = (C_I x + D_I u) (eq 3.18).
"""
from __future__ import annotations

import dataclasses

import numpy as np
import scipy.linalg as sla

from gmrt_common.axis_params import AxisParams
from gmrt_lqg.checks import diag_weight
from gmrt_lqg.design_model import STATE_LABELS, DesignModel, design_model, rigid_mode
from gmrt_lqg.metrics import Margins, bandwidth, margins
from gmrt_lqg.regulator import lq_regulator
from gmrt_lqg.riccati import RiccatiSolution

__all__ = ['LqrDesign', 'lqr_design', 'program_x0', 'lqr_response', 'PROGRAM_NS_X0']

#: the first program's x0 writes the slew-ring ratio as 12.5 (its model uses ns = 12.6)
PROGRAM_NS_X0 = 12.5


@dataclasses.dataclass(frozen=True)
class LqrDesign:
    """K (1x10, V per state unit; u = -K x), the Riccati solution, closed-loop poles (1/s),
    bandwidth (Hz, theta_ref -> theta_c with u = -K (x - r theta_ref)), margins at the plant input."""

    K: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    solution: RiccatiSolution
    poles: np.ndarray
    bandwidth_hz: float
    margins: Margins
    model: DesignModel


def lqr_design(p: AxisParams) -> LqrDesign:
    m = design_model(p)
    Q = diag_weight('Q (lqg.lqr_Q)', p.lqg.lqr_Q, m.n)
    R = np.array([[p.lqg.lqr_R]])
    sol = lq_regulator(m.A, m.B, Q, R, q_name='Q (lqg.lqr_Q)', r_name='R (lqg.lqr_R)', labels=STATE_LABELS,
                       label='LQR')
    K = sol.K
    Acl = m.A - m.B @ K
    r = rigid_mode(m)
    bw = bandwidth(Acl, m.B @ (K @ r)[:, None], m.C_theta, np.zeros((1, 1)))
    mg = margins(m.A, m.B, K, np.zeros((1, 1)))
    return LqrDesign(K, Q, R, sol, np.linalg.eigvals(Acl), bw, mg, m)


def program_x0(m: DesignModel, offset: float, ns_x0: float = PROGRAM_NS_X0) -> np.ndarray:
    """The first program's x0: theta_m = n ns theta, theta_g = ns theta, theta_c = theta_uc = theta.

    With `ns_x0` = m.N_s this is the consistent rigid offset (no initial mesh twist).
    """
    x0 = rigid_mode(m) * offset
    x0[2] = ns_x0 * offset
    x0[0] = m.N_gear * ns_x0 * offset
    return x0


def lqr_response(d: LqrDesign, x0: np.ndarray, t_end: float = 50.0, dt: float = 0.01) -> dict:
    """Zero-input response of the closed loop from x0 (exact at the samples, like lsim).

    Returns t (s), x (n_t x 10), u (V), I_a (A), theta_c (rad).
    """
    m = d.model
    t = np.arange(0.0, t_end + dt / 2, dt)
    Phi = sla.expm((m.A - m.B @ d.K) * dt)
    x = np.empty((len(t), m.n))
    x[0] = x0
    for i in range(1, len(t)):
        x[i] = Phi @ x[i - 1]
    u = -(x @ d.K.T)[:, 0]
    cur = (x @ m.C_I.T)[:, 0] + m.D_I[0, 0] * u
    return {'t': t, 'x': x, 'u': u, 'I_a': cur, 'theta_c': x[:, 4]}
