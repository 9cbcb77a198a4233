"""Counter-torque card velocity compensator (seed eq 2.7-2.11, 3.1-3.10).

Tacho lead networks (eq 2.7-2.8) in observer canonical form (eq 3.1-3.5)::

    G_s(s) = (Z_w0 s + Z_w1) / (s + P_w1)        V/V
    w' = -P_w1 w + (Z_w1 - Z_w0 P_w1) V_tacho,   G_s V_tacho = w + Z_w0 V_tacho

Summing junction (eq 2.10) and lag network impedance (eq 2.9, 3.6)::

    U1 = P1 V_d / R26 - (G_s1 V_tA) / R25 - (G_s2 V_tB) / R27     A
    G_f(s) = (Z_z0 s + Z_z1) / (s + P_z1)                         ohm
    z' = -P_z1 z + (Z_z1 - Z_z0 P_z1) U1,   V_cmd = z + Z_z0 U1   V

P_z1, Z_z0, Z_z1 take the programs' forms (no stray "+1", seed-figures note).
``V_cmd`` is the current command (cmd A/B); it is clamped to the current
limit. While clamped the block takes ``V_cmd_hold`` and reports the free value.
"""
from __future__ import annotations

import dataclasses

import control as ct
import numpy as np

from gmrt_common.axis_params import VelocityLoopParams

__all__ = ['LeadLag', 'coefficients', 'ct_card_block']


@dataclasses.dataclass(frozen=True)
class LeadLag:
    """Eq 3.1-3.10 coefficients. Z_w0 (1), Z_w1, P_w1 (1/s); Z_z0 (ohm), Z_z1 (ohm/s), P_z1 (1/s)."""

    Z_w0: float
    Z_w1: float
    P_w1: float
    Z_z0: float
    Z_z1: float
    P_z1: float


def coefficients(vl: VelocityLoopParams) -> LeadLag:
    """The lead/lag coefficients as the Appendix A programs compute them."""
    R1, R2, R3, R4, C4 = vl.R1, vl.R2, vl.R3, vl.R4, vl.C4
    den = R1 * R2 + (R1 + R2) * (R3 + R4)
    return LeadLag(
        Z_w0=R4 * (R1 + R2) / den,
        Z_w1=R4 / (den * C4),
        P_w1=(R1 + R3 + R4) / (den * C4),
        Z_z0=vl.R28 * vl.R66 / (vl.R28 + vl.R66),
        Z_z1=vl.R66 / ((vl.R66 + vl.R28) * vl.C5),
        P_z1=1.0 / ((vl.R28 + vl.R66) * vl.C5),
    )


def ct_card_block(vl: VelocityLoopParams, pair: bool = False, clamped: bool = False,
                  name: str = 'ct_card') -> ct.StateSpace:
    """The card as a named block.

    Inputs: V_d (V demand, test input included), V_tacho (V; with `pair`, V_tacho_a and
    V_tacho_b), V_cmd_hold (V, used while `clamped`). Outputs: V_cmd, V_cmd_free (V).
    States: w (or w_a, w_b) lead, z lag (both V x ohm-scaled as in eq 3.16).
    """
    c = coefficients(vl)
    g_ref = vl.reference_pot / vl.R26
    g_a = 1.0 / vl.R25
    g_b = (1.0 / vl.R27) if vl.tacho_b_connected else 0.0
    bw = c.Z_w1 - c.Z_w0 * c.P_w1
    bz = c.Z_z1 - c.Z_z0 * c.P_z1
    if pair:
        states = ['w_a', 'w_b', 'z']
        inputs = ['V_d', 'V_tacho_a', 'V_tacho_b', 'V_cmd_hold']
        # U1 = g_ref V_d - g_a (w_a + Zw0 V_ta) - g_b (w_b + Zw0 V_tb)
        u1_x = np.array([-g_a, -g_b, 0.0])
        u1_u = np.array([g_ref, -g_a * c.Z_w0, -g_b * c.Z_w0, 0.0])
        A = np.array([[-c.P_w1, 0.0, 0.0], [0.0, -c.P_w1, 0.0], [0.0, 0.0, -c.P_z1]])
        B = np.zeros((3, 4))
        B[0, 1] = bw
        B[1, 2] = bw
    else:
        states = ['w', 'z']
        inputs = ['V_d', 'V_tacho', 'V_cmd_hold']
        g_t = g_a + g_b
        u1_x = np.array([-g_t, 0.0])
        u1_u = np.array([g_ref, -g_t * c.Z_w0, 0.0])
        A = np.array([[-c.P_w1, 0.0], [0.0, -c.P_z1]])
        B = np.zeros((2, 3))
        B[0, 1] = bw
    A[-1] += bz * u1_x
    B[-1] += bz * u1_u
    n = len(states)
    c_free = np.zeros(n)
    c_free[-1] = 1.0
    c_free += c.Z_z0 * u1_x
    d_free = c.Z_z0 * u1_u
    if clamped:
        c_cmd = np.zeros(n)
        d_cmd = np.zeros(len(inputs))
        d_cmd[-1] = 1.0
    else:
        c_cmd, d_cmd = c_free, d_free
    C = np.vstack([c_cmd, c_free])
    D = np.vstack([d_cmd, d_free])
    return ct.ss(A, B, C, D, states=states, inputs=inputs, outputs=['V_cmd', 'V_cmd_free'], name=name)
