"""Frequency responses of the current and velocity loops, from the assembled analog model."""
from __future__ import annotations

import dataclasses

import control as ct
import numpy as np

from gmrt_common.axis_params import AxisParams
from gmrt_common.params import replace
from gmrt_analysis.freqresp import Margins, crossover_margins, first_crossing, rolloff_bandwidth
from gmrt_plant.mechanics import mechanics_block, motor_only_block
from gmrt_plant.motor import armature_block
from gmrt_sim.analog import analog_system
from gmrt_velocity_loop.bandwidth import effective
from gmrt_velocity_loop.current_loop import dc_gain, pi_impedance

__all__ = ['LoopResponse', 'current_loop', 'velocity_loop', 'armature_admittance']


@dataclasses.dataclass
class LoopResponse:
    """Open loop L, closed loop T (complex, at f Hz), the plant it closes around, and figures of merit."""

    f: np.ndarray
    open: np.ndarray
    closed: np.ndarray
    plant: np.ndarray
    dc_gain: float
    bandwidth_hz: float
    first_crossing_hz: float
    margins: Margins


def _fr(sys: ct.StateSpace, out: str, inp: str, f: np.ndarray) -> np.ndarray:
    H = np.asarray(sys.frequency_response(2 * np.pi * f, squeeze=False).complex)
    return H[list(sys.output_labels).index(out), list(sys.input_labels).index(inp), :]


def armature_admittance(p: AxisParams, f: np.ndarray) -> np.ndarray:
    """Y(j w) = I_a / E_a (A/V) of the armature driving the mechanics (back-EMF included)."""
    mech = (mechanics_block(p.mechanics, p.motor) if p.sim.load == 'antenna' else motor_only_block(p.motor))
    arm = armature_block(p.motor)
    sys = ct.interconnect([mech, arm], inplist=['E_a'], inputs=['E_a'], outlist=['I_a'], outputs=['I_a'],
                          check_unused=False)
    return _fr(sys, 'I_a', 'E_a', f)


def _linear_view(p: AxisParams) -> AxisParams:
    """Frequency responses use the equivalent motor: the pair is built to equal it in the linear regime."""
    p = effective(p)
    return replace(p, {'sim.motors': 'equivalent'}) if p.sim.motors == 'pair' else p


def current_loop(p: AxisParams, f: np.ndarray | None = None) -> LoopResponse:
    """MCC current loop: open loop broken at the shunt feedback; closed loop V_cmd -> I_a (A/V)."""
    p = _linear_view(p)
    f = np.logspace(-1, np.log10(5000.0), 1200) if f is None else f
    cl = p.current_loop
    Y = armature_admittance(p, f)
    Z = pi_impedance(cl, 2j * np.pi * f)
    L = cl.forward_gain * cl.K_amp * cl.R_shunt / cl.R24 * Z * Y
    T = _fr(analog_system(p, clamped=True), 'I_a', 'V_cmd_hold', f)
    g0 = dc_gain(cl)
    m = np.abs(T)
    return LoopResponse(f, L, T, Y, g0, rolloff_bandwidth(f, m, g0), first_crossing(f, m, g0),
                        crossover_margins(f, L))


def velocity_loop(p: AxisParams, f: np.ndarray | None = None) -> LoopResponse:
    """Velocity loop: open loop broken at the card's tacho input; closed loop V_d -> V_tacho (V/V).

    `plant` is the uncompensated path current command (V) -> tacho (V) with the current loop closed.
    """
    p = _linear_view(p)
    f = np.logspace(-2, 2, 2000) if f is None else f
    op = analog_system(p, open_tacho=True)
    L = -_fr(op, 'V_tacho', 'V_tacho_fb', f)
    T = _fr(analog_system(p), 'V_tacho', 'V_d', f)
    G = _fr(analog_system(p, clamped=True), 'V_tacho', 'V_cmd_hold', f)
    m = np.abs(T)
    return LoopResponse(f, L, T, G, float(m[0]), rolloff_bandwidth(f, m), first_crossing(f, m),
                        crossover_margins(f, L))
