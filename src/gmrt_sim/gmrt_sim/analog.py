"""The continuous (analog) part of one axis, assembled from the component blocks.

Counter-torque card -> MCC PI + SCR amplifier -> armature -> mechanics, with
the tacho feeding back; everything between the DAC and the encoder. The
assembly is linear in each *mode* of its three piecewise-linear elements:

* ``clamped``   the current command V_cmd sits on the current limit
* ``saturated`` the amplifier output E_a sits on +-E_max (v5 held)
* ``gap``       the pinion is inside the backlash dead band (mesh torque 0)

:func:`analog_system` returns the python-control system of one mode;
:class:`AnalogModel` holds all modes, their exact (zero-order-hold)
discretisation at step h, and the output rows the simulator needs.
"""
from __future__ import annotations

import dataclasses
import itertools

import control as ct
import numpy as np

from gmrt_common.axis_params import AxisParams
from gmrt_common.discrete import discretize
from gmrt_plant.mechanics import mechanics_block, motor_only_block
from gmrt_plant.motor import armature_block
from gmrt_velocity_loop.current_loop import mcc_block
from gmrt_velocity_loop.velocity_loop import ct_card_block

__all__ = ['INPUTS', 'OUTPUTS', 'analog_system', 'AnalogModel', 'mode_index', 'N_MODES']

#: external inputs, in order: demand (V), friction torque, wind torque, backlash offset (N m), V_cmd hold (V)
INPUTS = ('V_d', 'tau_f', 'tau_w', 'tau_bl', 'V_cmd_hold')
#: named outputs available from every mode
OUTPUTS = ('omega_m', 'theta_c', 'I_a', 'V_cmd', 'V_cmd_free', 'E_a', 'dv5_free', 'V_tacho', 'delta_mesh')
N_MODES = 8


def mode_index(clamped: bool, saturated: bool, gap: bool) -> int:
    return int(clamped) | (int(saturated) << 1) | (int(gap) << 2)


def analog_system(p: AxisParams, clamped: bool = False, saturated: bool = False,
                  gap: bool = False, open_tacho: bool = False) -> ct.StateSpace:
    """Interconnected analog system of one mode; inputs `INPUTS`, outputs `OUTPUTS`.

    With `open_tacho` the card's tacho input is cut from the tacho and becomes an
    extra last input ``V_tacho_fb`` (V): the open velocity loop, for Bode plots.
    """
    if p.sim.motors != 'equivalent':
        raise NotImplementedError("sim.motors: 'pair' is not available in the batch simulator yet; "
                                  "use 'equivalent'")
    if p.sim.load == 'antenna':
        mech = mechanics_block(p.mechanics, p.motor, mesh_engaged=not gap)
    else:
        mech = motor_only_block(p.motor)
        mech = ct.ss(mech.A, mech.B, np.vstack([mech.C, np.zeros((1, 2))]), np.zeros((3, 4)),
                     states=['theta_m', 'omega_m'], inputs=list(mech.input_labels),
                     outputs=['theta_m', 'omega_m', 'delta_mesh'], name='mechanics')
    arm = armature_block(p.motor)
    mcc = mcc_block(p.current_loop, saturated=saturated)
    card = ct_card_block(p.velocity_loop, clamped=clamped)
    inputs = list(INPUTS)
    if open_tacho:
        card = ct.ss(card.A, card.B, card.C, card.D, states=list(card.state_labels),
                     inputs=['V_d', 'V_tacho_fb', 'V_cmd_hold'], outputs=list(card.output_labels),
                     name='ct_card')
        inputs.append('V_tacho_fb')
    tacho = ct.ss([], [], [], [[p.motor.k_tacho]], inputs=['omega_m'], outputs=['V_tacho'], name='tacho')
    theta_c = 'theta_c' if p.sim.load == 'antenna' else 'theta_m'
    sys = ct.interconnect(
        [mech, arm, mcc, card, tacho],
        inplist=inputs, inputs=inputs,
        outlist=['omega_m', theta_c, 'I_a', 'V_cmd', 'V_cmd_free', 'E_a', 'dv5_free', 'V_tacho', 'delta_mesh'],
        outputs=list(OUTPUTS), check_unused=False, name='analog')
    return sys


@dataclasses.dataclass
class AnalogModel:
    """All modes of the analog system, continuous and discretised at step `h`.

    Arrays are stacked by mode index (see :func:`mode_index`): ``A[m]``,
    ``B[m]`` continuous; ``Phi[m]``, ``Gam[m]`` discrete; ``C[m]``, ``D[m]``
    outputs `OUTPUTS`.
    """

    p: AxisParams
    h: float
    states: tuple[str, ...]
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    Phi: np.ndarray
    Gam: np.ndarray

    @classmethod
    def build(cls, p: AxisParams, h: float | None = None) -> 'AnalogModel':
        h = p.sim.h if h is None else h
        mats = []
        states = None
        for m in range(N_MODES):
            clamped, saturated, gap = bool(m & 1), bool(m & 2), bool(m & 4)
            if gap and p.sim.load != 'antenna':
                mats.append(mats[m - 4])
                continue
            sys = analog_system(p, clamped, saturated, gap)
            states = states or tuple(sys.state_labels)
            assert tuple(sys.state_labels) == states
            Phi, Gam = discretize(sys.A, sys.B, h)
            mats.append((sys.A, sys.B, sys.C, sys.D, Phi, Gam))
        A, B, C, D, Phi, Gam = (np.ascontiguousarray(np.stack(z)) for z in zip(*mats))
        return cls(p, h, states, A, B, C, D, Phi, Gam)

    def state_index(self, name: str) -> int:
        """Index of a state by its label (labels are prefixed by their block, e.g. 'mechanics_theta_c')."""
        for i, s in enumerate(self.states):
            if s == name or s.split('_', 1)[-1] == name or s.endswith('_' + name):
                return i
        raise KeyError(name)

    def output_index(self, name: str) -> int:
        return OUTPUTS.index(name)

    def linear(self, clamped: bool = False, saturated: bool = False, gap: bool = False) -> ct.StateSpace:
        m = mode_index(clamped, saturated, gap)
        return ct.ss(self.A[m], self.B[m], self.C[m], self.D[m], inputs=list(INPUTS),
                     outputs=list(OUTPUTS), states=list(self.states))
