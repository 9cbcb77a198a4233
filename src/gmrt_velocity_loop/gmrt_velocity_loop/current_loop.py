"""MCC card current loop: the PI summing amplifier of eq 2.4-2.6 and the SCR amplifier.

The PI feedback impedance (eq 2.4) is C5 in parallel with R22 + C6; its two
capacitor voltages are the states::

    v5   volts across C5 (the PI output)        V
    v6   volts across C6                        V

Input current into the summing junction (eq 2.6, error form)::

    i_in = k_ref V_cmd / R23 - R_shunt I_a / R24          A

Output ``E_a = K_amp * forward_gain * v5`` (V) drives the armature. The
amplifier output is limited to +-E_max: while saturated, v5 is held at its
limit (the op-amp sits on its rail; C5 cannot charge further) and
``dv5_free`` (V/s) tells whether the error would drive it back.

With ``amp_lag`` > 0 the SCR amplifier is a first-order lag rather than an
ideal gain (a third state ``e``, V, the amplifier output)::

    amp_lag e' = K_amp forward_gain v5 - e,   E_a = e
"""
from __future__ import annotations

import control as ct
import numpy as np

from gmrt_common.axis_params import CurrentLoopParams

__all__ = ['mcc_block', 'pi_impedance', 'dc_gain', 'v5_limit', 'v_cmd_limit', 'v_ref_limit']


def mcc_block(cl: CurrentLoopParams, saturated: bool = False, name: str = 'mcc') -> ct.StateSpace:
    """MCC PI + SCR amplifier as a named block. Inputs V_cmd (V), I_a (A); outputs E_a (V), dv5_free (V/s)."""
    R22, C5, C6 = cl.R22, cl.C5, cl.C6
    a_in = np.array([cl.k_ref / cl.R23, -cl.R_shunt / cl.R24])  # i_in per (V_cmd, I_a)
    # free dynamics
    A = np.array([[-1.0 / (R22 * C5), 1.0 / (R22 * C5)],
                  [1.0 / (R22 * C6), -1.0 / (R22 * C6)]])
    B = np.vstack([a_in / C5, np.zeros(2)])
    C = np.array([[cl.K_amp * cl.forward_gain, 0.0], A[0]])
    D = np.vstack([np.zeros(2), B[0]])
    if saturated:
        A = A.copy()
        B = B.copy()
        A[0] = 0.0
        B[0] = 0.0
    states = ['v5', 'v6']
    if cl.amp_lag > 0.0:
        k = cl.K_amp * cl.forward_gain
        A = np.block([[A, np.zeros((2, 1))], [np.array([[k / cl.amp_lag, 0.0, -1.0 / cl.amp_lag]])]])
        B = np.vstack([B, np.zeros((1, 2))])
        C = np.array([[0.0, 0.0, 1.0], np.r_[C[1], 0.0]])
        states.append('e')
    return ct.ss(A, B, C, D, states=states, inputs=['V_cmd', 'I_a'],
                 outputs=['E_a', 'dv5_free'], name=name)


def pi_impedance(cl: CurrentLoopParams, s: np.ndarray) -> np.ndarray:
    """Eq 2.4: Z(s) = (R22 C6 s + 1) / (s [(C5 + C6) + R22 C6 C5 s])   (ohm)."""
    return (cl.R22 * cl.C6 * s + 1.0) / (s * ((cl.C5 + cl.C6) + cl.R22 * cl.C6 * cl.C5 * s))


def dc_gain(cl: CurrentLoopParams) -> float:
    """Closed current-loop DC gain I_a / V_cmd (A/V): the PI integrator balances the two inputs."""
    return cl.k_ref * cl.R24 / (cl.R23 * cl.R_shunt)


def v5_limit(cl: CurrentLoopParams) -> float:
    """PI output (V) at which the amplifier reaches E_max."""
    return cl.E_max / (cl.K_amp * cl.forward_gain)


def v_cmd_limit(p) -> float:
    """Clamp of the current command (V) for AxisParams `p`: the card's op-amp rail, or the
    current limit (effects.current_saturation) if lower and it acts on the command."""
    lim = p.velocity_loop.V_cmd_max
    cs = p.effects.current_saturation
    if cs.enabled and cs.at == 'command':
        lim = min(lim, cs.I_max / dc_gain(p.current_loop))
    return lim


def v_ref_limit(p) -> float:
    """Clamp (V, in current-command volts) of the MCC card's current reference when the current
    limit acts inside the card (effects.current_saturation.at: current_loop); never above the
    card's rail, which clamps the command first."""
    cs = p.effects.current_saturation
    return min(p.velocity_loop.V_cmd_max, cs.I_max / dc_gain(p.current_loop))
