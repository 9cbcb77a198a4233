"""The closed current loop's bandwidth: measure it, or impose it by re-solving the loop gain.

The effect ``effects.current_loop_bandwidth`` acts through a parameter: it
replaces ``current_loop.forward_gain`` by the value that gives the requested
-3 dB bandwidth. :func:`effective` returns the parameter set every runner
uses (batch simulator, graph cores, nodes, the doctor).
"""
from __future__ import annotations

import functools

import control as ct
import numpy as np
import scipy.optimize

from gmrt_common.axis_params import AxisParams
from gmrt_common.params import replace
from gmrt_plant.mechanics import mechanics_block, motor_only_block
from gmrt_plant.motor import armature_block
from gmrt_velocity_loop.current_loop import dc_gain, mcc_block

__all__ = ['current_loop_system', 'current_loop_bandwidth', 'with_current_loop_bandwidth', 'effective']


def current_loop_system(p: AxisParams) -> ct.StateSpace:
    """MCC + amplifier + armature driving the mechanics: V_cmd (V) -> I_a (A), velocity loop open."""
    mech = mechanics_block(p.mechanics, p.motor) if p.sim.load == 'antenna' else motor_only_block(p.motor)
    return ct.interconnect([mech, armature_block(p.motor), mcc_block(p.current_loop)],
                           inplist=['V_cmd'], inputs=['V_cmd'], outlist=['I_a'], outputs=['I_a'],
                           check_unused=False)


def current_loop_bandwidth(p: AxisParams, f_max: float = 5000.0) -> float:
    """Closed current-loop -3 dB bandwidth (Hz): the highest frequency within -3 dB of the DC gain.

    Each motor of the pair has the equivalent's loop by construction, so both
    topologies give the same figure.
    """
    f = np.logspace(-1, np.log10(f_max), 1500)
    H = np.asarray(current_loop_system(p).frequency_response(2 * np.pi * f, squeeze=False).complex)[0, 0]
    m = np.abs(H)
    target = dc_gain(p.current_loop) / np.sqrt(2.0)
    above = np.nonzero(m >= target)[0]
    if above.size == 0:
        return float(f[0])
    i = above[-1]
    if i + 1 >= f.size:
        return float(f[-1])
    x0, x1 = np.log(f[i]), np.log(f[i + 1])
    y0, y1 = m[i] - target, m[i + 1] - target
    return float(np.exp(x0 - y0 * (x1 - x0) / (y1 - y0)))


@functools.lru_cache(maxsize=64)
def with_current_loop_bandwidth(p: AxisParams, bandwidth_hz: float) -> AxisParams:
    """`p` with current_loop.forward_gain solved so the closed current loop has `bandwidth_hz`."""
    def err(log_g):
        q = replace(p, {'current_loop.forward_gain': float(np.exp(log_g))})
        return np.log(current_loop_bandwidth(q)) - np.log(bandwidth_hz)
    lo, hi = np.log(1.0001e-3), np.log(0.9999e4)  # inside the parameter's range
    if err(lo) > 0 or err(hi) < 0:
        raise ValueError(f'effects.current_loop_bandwidth.bandwidth_hz = {bandwidth_hz} Hz cannot be '
                         f'reached by this current loop (forward_gain from 1e-3 to 1e4)')
    g = np.exp(scipy.optimize.brentq(err, lo, hi, xtol=1e-6))
    return replace(p, {'current_loop.forward_gain': float(g)})


def effective(p: AxisParams) -> AxisParams:
    """The parameter set the runners use: effects that act through parameters applied."""
    cb = p.effects.current_loop_bandwidth
    if cb.enabled:
        p = with_current_loop_bandwidth(p, cb.bandwidth_hz)
    return p
