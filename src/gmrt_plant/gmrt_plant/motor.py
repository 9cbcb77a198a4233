"""Armature circuit of the brushed DC motor (seed eq 2.1).

    L_a dI_a/dt = E_a - K_b omega_m - R_m I_a ,   tau_m = K_t I_a

Inputs: ``E_a`` (V) armature voltage, ``omega_m`` (rad/s) motor speed.
Outputs: ``I_a`` (A), ``tau_m`` (N m).
"""
from __future__ import annotations

import control as ct

from gmrt_common.axis_params import MotorParams

__all__ = ['armature_block']


def armature_block(motor: MotorParams, name: str = 'armature') -> ct.StateSpace:
    """Armature as a named python-control block (one state, I_a)."""
    L, R = motor.L_a, motor.R_m
    A = [[-R / L]]
    B = [[1.0 / L, -motor.K_b / L]]
    C = [[1.0], [motor.K_t]]
    D = [[0.0, 0.0], [0.0, 0.0]]
    return ct.ss(A, B, C, D, states=['I_a'], inputs=['E_a', 'omega_m'],
                 outputs=['I_a', 'tau_m'], name=name)
