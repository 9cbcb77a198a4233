"""Four-inertia lumped mechanics of one axis (seed Table 2.4, eq 2.16, 3.11).

States (eq 2.16 without I_a), SI units::

    theta_m, omega_m   motor angle, speed          rad, rad/s  (motor side of the gearbox)
    theta_g, omega_g   pinion (gearbox output)     rad, rad/s
    theta_c, omega_c   controlled inertia (dish)   rad, rad/s  (axis angle; the encoder reads theta_c)
    theta_uc, omega_uc uncontrolled inertia        rad, rad/s  (quadripod and feed)

Inputs (N m): ``tau_m`` motor electromagnetic torque, ``tau_f`` friction
torque at the motor (sign included), ``tau_w`` wind torque on the controlled
inertia, ``tau_bl`` backlash offset added to the torque across the dead band.
Output ``delta_mesh`` (rad, referred to the bull gear) is the twist across the
dead band: the pinion/bull-gear mesh twist theta_g/N_s - theta_c (backlash
``at: mesh``, the default) or the gearbox's twist (theta_m/N - theta_g)/N_s
(``at: gearbox``, a dead band between the motor and the pinion); ``tau_bl`` is
referred to the bull gear the same way.
"""
from __future__ import annotations

import numpy as np
import control as ct

from gmrt_common.axis_params import MechanicsParams, MotorParams

__all__ = ['STATES', 'INPUTS', 'BACKLASH_AT', 'backlash_stiffness', 'mechanics_matrices', 'mechanics_block',
           'motor_only_block']

STATES = ('theta_m', 'omega_m', 'theta_g', 'omega_g', 'theta_c', 'omega_c', 'theta_uc', 'omega_uc')
INPUTS = ('tau_m', 'tau_f', 'tau_w', 'tau_bl')
#: where a backlash dead band can sit: the pinion / bull-gear mesh, or the gearbox (motor to pinion)
BACKLASH_AT = ('mesh', 'gearbox')


def backlash_stiffness(mech: MechanicsParams, at: str = 'mesh') -> float:
    """Stiffness across the dead band at `at`, referred to the bull gear (N m/rad): K_gp at the mesh,
    K_mg N_s^2 in the gearbox (K_mg is the gearbox's stiffness at the pinion shaft)."""
    if at not in BACKLASH_AT:
        raise ValueError(f'backlash at {at!r}: must be one of {", ".join(BACKLASH_AT)}')
    return mech.K_gp if at == 'mesh' else mech.K_mg * mech.N_s**2


def mechanics_matrices(mech: MechanicsParams, motor: MotorParams, engaged: bool = True,
                       backlash_at: str = 'mesh') -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of eq 3.11 with inputs `INPUTS`; `engaged=False` removes the stiffness across the dead
    band at `backlash_at` (K_gp at the mesh, K_mg in the gearbox: the backlash gap)."""
    backlash_stiffness(mech, backlash_at)
    jm, bm = motor.J_m, motor.B_m
    jg, jc, juc = mech.J_g, mech.J_c, mech.J_uc
    bg, bc, buc = mech.B_g, mech.B_c, mech.B_uc
    kmg, kad, n, ns = mech.K_mg, mech.K_ad, mech.N, mech.N_s
    kgp = mech.K_gp
    if not engaged:
        if backlash_at == 'mesh':
            kgp = 0.0
        else:
            kmg = 0.0
    A = np.zeros((8, 8))
    A[0, 1] = 1.0
    A[1, 0] = -kmg / (jm * n**2)
    A[1, 1] = -bm / jm
    A[1, 2] = kmg / (jm * n)
    A[2, 3] = 1.0
    A[3, 0] = kmg / (jg * n)
    A[3, 2] = -(kmg + kgp / ns**2) / jg
    A[3, 3] = -bg / jg
    A[3, 4] = kgp / (jg * ns)
    A[4, 5] = 1.0
    A[5, 2] = kgp / (jc * ns)
    A[5, 4] = -(kgp + kad) / jc
    A[5, 5] = -(bc + buc) / jc
    A[5, 6] = kad / jc
    A[5, 7] = buc / jc
    A[6, 7] = 1.0
    A[7, 4] = kad / juc
    A[7, 5] = buc / juc
    A[7, 6] = -kad / juc
    A[7, 7] = -buc / juc
    B = np.zeros((8, 4))
    B[1, 0] = 1.0 / jm          # tau_m
    B[1, 1] = 1.0 / jm          # tau_f
    B[5, 2] = 1.0 / jc          # tau_w on the controlled inertia
    if backlash_at == 'mesh':
        B[3, 3] = -1.0 / (jg * ns)  # tau_bl: mesh torque reacts on the pinion through N_s ...
        B[5, 3] = 1.0 / jc          # ... and drives the controlled inertia
    else:
        B[1, 3] = -1.0 / (jm * n * ns)  # tau_bl (at the bull gear): the gearbox torque reacts on the motor ...
        B[3, 3] = 1.0 / (jg * ns)       # ... and drives the pinion
    return A, B


def mechanics_block(mech: MechanicsParams, motor: MotorParams, engaged: bool = True,
                    name: str = 'mechanics', backlash_at: str = 'mesh') -> ct.StateSpace:
    """The mechanics as a named python-control block; outputs are the states and delta_mesh (the twist
    across the dead band at `backlash_at`, referred to the bull gear)."""
    A, B = mechanics_matrices(mech, motor, engaged, backlash_at)
    C = np.vstack([np.eye(8), np.zeros((1, 8))])
    if backlash_at == 'mesh':
        C[8, 2] = 1.0 / mech.N_s
        C[8, 4] = -1.0
    else:
        C[8, 0] = 1.0 / (mech.N * mech.N_s)
        C[8, 2] = -1.0 / mech.N_s
    D = np.zeros((9, 4))
    return ct.ss(A, B, C, D, states=list(STATES), inputs=list(INPUTS),
                 outputs=list(STATES) + ['delta_mesh'], name=name)


def motor_only_block(motor: MotorParams, name: str = 'mechanics') -> ct.StateSpace:
    """The bare motor shaft (section 2.2 motor test): states theta_m, omega_m."""
    A = np.array([[0.0, 1.0], [0.0, -motor.B_m / motor.J_m]])
    B = np.zeros((2, 4))
    B[1, 0] = B[1, 1] = 1.0 / motor.J_m
    return ct.ss(A, B, np.eye(2), np.zeros((2, 4)), states=['theta_m', 'omega_m'],
                 inputs=list(INPUTS), outputs=['theta_m', 'omega_m'], name=name)


PAIR_STATES = ('theta_m_a', 'omega_m_a', 'theta_g_a', 'omega_g_a', 'theta_m_b', 'omega_m_b', 'theta_g_b',
               'omega_g_b', 'theta_c', 'omega_c', 'theta_uc', 'omega_uc')
PAIR_INPUTS = ('tau_m_a', 'tau_m_b', 'tau_f_a', 'tau_f_b', 'tau_w', 'tau_bl_a', 'tau_bl_b')


def mechanics_pair_block(mech: MechanicsParams, motor: MotorParams, engaged_a: bool = True,
                         engaged_b: bool = True, name: str = 'mechanics') -> ct.StateSpace:
    """The two counter-torqued drive chains (motor A and B, each with gearbox and pinion) on one bull gear.

    The seed's equivalent motor is split into two identical halves: each chain has
    J_m/2, B_m/2, J_g/2, B_g/2, K_mg/2 and meshes with K_gp/2, so that two chains
    moving together are exactly the equivalent chain. Inputs `PAIR_INPUTS` (N m),
    outputs the states and the two mesh twists delta_mesh_a, delta_mesh_b (rad).
    """
    jm, bm = motor.J_m / 2, motor.B_m / 2
    jg, bg, kmg = mech.J_g / 2, mech.B_g / 2, mech.K_mg / 2
    jc, juc, bc, buc, kad = mech.J_c, mech.J_uc, mech.B_c, mech.B_uc, mech.K_ad
    n, ns = mech.N, mech.N_s
    A = np.zeros((12, 12))
    B = np.zeros((12, 7))
    ic, iuc = 8, 10
    for k, engaged in enumerate((engaged_a, engaged_b)):
        o = 4 * k
        kgp = mech.K_gp / 2 if engaged else 0.0
        A[o, o + 1] = 1.0
        A[o + 1, o] = -kmg / (jm * n**2)
        A[o + 1, o + 1] = -bm / jm
        A[o + 1, o + 2] = kmg / (jm * n)
        A[o + 2, o + 3] = 1.0
        A[o + 3, o] = kmg / (jg * n)
        A[o + 3, o + 2] = -(kmg + kgp / ns**2) / jg
        A[o + 3, o + 3] = -bg / jg
        A[o + 3, ic] = kgp / (jg * ns)
        A[ic + 1, o + 2] += kgp / (jc * ns)
        A[ic + 1, ic] -= kgp / jc
        B[o + 1, k] = 1.0 / jm           # tau_m
        B[o + 1, 2 + k] = 1.0 / jm       # tau_f
        B[o + 3, 5 + k] = -1.0 / (jg * ns)   # tau_bl on the pinion ...
        B[ic + 1, 5 + k] = 1.0 / jc          # ... and on the bull gear
    A[ic, ic + 1] = 1.0
    A[ic + 1, ic] -= kad / jc
    A[ic + 1, ic + 1] = -(bc + buc) / jc
    A[ic + 1, iuc] = kad / jc
    A[ic + 1, iuc + 1] = buc / jc
    A[iuc, iuc + 1] = 1.0
    A[iuc + 1, ic] = kad / juc
    A[iuc + 1, ic + 1] = buc / juc
    A[iuc + 1, iuc] = -kad / juc
    A[iuc + 1, iuc + 1] = -buc / juc
    B[ic + 1, 4] = 1.0 / jc              # wind
    C = np.vstack([np.eye(12), np.zeros((2, 12))])
    C[12, 2], C[12, ic] = 1.0 / ns, -1.0
    C[13, 6], C[13, ic] = 1.0 / ns, -1.0
    return ct.ss(A, B, C, np.zeros((14, 7)), states=list(PAIR_STATES), inputs=list(PAIR_INPUTS),
                 outputs=list(PAIR_STATES) + ['delta_mesh_a', 'delta_mesh_b'], name=name)
