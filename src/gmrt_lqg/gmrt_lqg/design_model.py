"""The eq 3.16 design model: mechanics + motor + counter-torque card, current loop as a gain.

States (the programs' x1..x10), SI units and volts::

    x1 theta_m  x2 omega_m   motor angle (rad), speed (rad/s)
    x3 theta_g  x4 omega_g   pinion
    x5 theta_c  x6 omega_c   controlled inertia: the dish axis angle the encoder reads
    x7 theta_uc x8 omega_uc  uncontrolled inertia (quadripod and feed)
    x9 z        lag state Z of the card's feedback network (V): U2 = Z + Zz0 U1
    x10 w       lead state W of the tacho network (A): F = W + Zw0 K omega_m

Input R (V) is the velocity demand from the DAC; the optional second input is a
wind torque tau_w (N m) on the controlled inertia. The current loop is the gain
1/kf (A per volt of card output U2, section 3.2), so the motor current is
I_a = U2 / kf (eq 3.18) and the torque K_t I_a.

The programs' scalars: K = 2 k_tacho / R25 (both tachos; here k_tacho (1/R25 + 1/R27)
with tacho B connected), N = 1/R26 (here reference_pot / R26). For the seed sets
(R25 = R27, pot 1) these are the programs' numbers exactly.
"""
from __future__ import annotations

import dataclasses

import control as ct
import numpy as np

from gmrt_common.axis_params import AxisParams
from gmrt_plant.mechanics import mechanics_matrices
from gmrt_velocity_loop.velocity_loop import coefficients

__all__ = ['STATES', 'STATE_LABELS', 'MEASURED', 'DesignModel', 'design_model', 'design_matrices',
           'design_ss', 'rigid_mode']

STATES = ('theta_m', 'omega_m', 'theta_g', 'omega_g', 'theta_c', 'omega_c', 'theta_uc', 'omega_uc', 'z', 'w')
#: labels used in messages: "x5 (theta_c)"
STATE_LABELS = tuple(f'x{i + 1} ({s})' for i, s in enumerate(STATES))
#: measured signals: tacho (omega_m), 17-bit encoder (theta_c), the card's lag state x9
MEASURED = ('omega_m', 'theta_c', 'z')


@dataclasses.dataclass(frozen=True)
class DesignModel:
    """Matrices of eq 3.16-3.18.

    A (10x10), B (10x1, V demand), Bw (10x1, wind torque N m on J_c), C (3x10, measured
    y = [omega_m, theta_c, z]), C_I (1x10) and D_I (1x1): motor current I_a = C_I x + D_I R (A),
    C_theta (1x10): dish position theta_c. K (A/(rad/s)), N (A/V), N_gear, N_s (gear ratios),
    lead_lag: eq 3.1-3.10 numbers.
    """

    A: np.ndarray
    B: np.ndarray
    Bw: np.ndarray
    C: np.ndarray
    C_I: np.ndarray
    D_I: np.ndarray
    C_theta: np.ndarray
    K: float
    N: float
    kf: float
    N_gear: float
    N_s: float
    lead_lag: object

    @property
    def n(self) -> int:
        return self.A.shape[0]


def design_model(p: AxisParams) -> DesignModel:
    """Build eq 3.16 from `p` (motor.K_t, k_tacho, J_m, B_m; mechanics.*; velocity_loop.*; design.kf)."""
    vl, kf, kt, jm, bm = p.velocity_loop, p.design.kf, p.motor.K_t, p.motor.J_m, p.motor.B_m
    c = coefficients(vl)
    Zw0, Zw1, Pw1, Zz0, Zz1, Pz1 = c.Z_w0, c.Z_w1, c.P_w1, c.Z_z0, c.Z_z1, c.P_z1
    if vl.tacho_b_connected and vl.R25 == vl.R27:
        K = 2 * p.motor.k_tacho / vl.R25      # the programs' K = 2*.1614/R25
    else:
        K = p.motor.k_tacho * (1.0 / vl.R25 + (1.0 / vl.R27 if vl.tacho_b_connected else 0.0))
    N = vl.reference_pot / vl.R26             # the programs' N = 1/R26
    A2, B2 = mechanics_matrices(p.mechanics, p.motor)
    A = np.zeros((10, 10))
    A[:8, :8] = A2
    # row 2 (motor speed), written in the programs' operation order
    A[1, 1] = -bm / jm - Zz0 * Zw0 * K * kt / (kf * jm)
    A[1, 8] = kt * 1 / (jm * kf)
    A[1, 9] = -kt * 1 * Zz0 / (jm * kf)
    # row 9: Z' = -Pz1 Z + (Zz1 - Zz0 Pz1) U1,  U1 = N R - W - Zw0 K omega_m  (eq 3.6-3.8)
    A[8, 1] = -Zw0 * K * (Zz1 - Zz0 * Pz1)
    A[8, 8] = -Pz1
    A[8, 9] = -(Zz1 - Zz0 * Pz1)
    # row 10: W' = -Pw1 W + (Zw1 - Zw0 Pw1) K omega_m  (eq 3.1-3.3)
    A[9, 1] = K * (Zw1 - Zw0 * Pw1)
    A[9, 9] = -Pw1
    B = np.zeros((10, 1))
    B[1, 0] = kt * Zz0 * N / (jm * kf)
    B[8, 0] = N * (Zz1 - Zz0 * Pz1)
    # motor current I_a = U2 / kf (eq 3.18), U2 = Z + Zz0 U1
    c_u2 = np.zeros(10)
    c_u2[1] = -Zz0 * Zw0 * K
    c_u2[8] = 1.0
    c_u2[9] = -Zz0
    Bw = np.zeros((10, 1))
    Bw[:8, 0] = B2[:, 2]
    C = np.zeros((3, 10))
    for i, s in enumerate(MEASURED):
        C[i, STATES.index(s)] = 1.0
    C_theta = np.zeros((1, 10))
    C_theta[0, 4] = 1.0
    return DesignModel(A=A, B=B, Bw=Bw, C=C, C_I=(c_u2 / kf)[None, :], D_I=np.array([[Zz0 * N / kf]]),
                       C_theta=C_theta, K=K, N=N, kf=kf, N_gear=p.mechanics.N, N_s=p.mechanics.N_s,
                       lead_lag=c)


def design_matrices(p: AxisParams) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of eq 3.16 as the Appendix A programs build them."""
    m = design_model(p)
    return m.A, m.B


def design_ss(p: AxisParams, wind: bool = False) -> ct.StateSpace:
    """Eq 3.16 as a named python-control system.

    Inputs: R (V) [, tau_w (N m)]. Outputs: omega_m (rad/s), theta_c (rad), z (V), I_a (A).
    """
    m = design_model(p)
    B = np.hstack([m.B, m.Bw]) if wind else m.B
    C = np.vstack([m.C, m.C_I])
    D = np.zeros((4, B.shape[1]))
    D[3, 0] = m.D_I[0, 0]
    return ct.ss(m.A, B, C, D, states=list(STATES), inputs=['R', 'tau_w'][:B.shape[1]],
                 outputs=list(MEASURED) + ['I_a'], name='design_model')


def rigid_mode(m: DesignModel) -> np.ndarray:
    """The rigid-body direction r (A r = 0): every angle moved together, theta_c = 1 rad."""
    r = np.zeros(10)
    r[4] = r[6] = 1.0
    r[2] = m.N_s
    r[0] = m.N_gear * m.N_s
    return r
