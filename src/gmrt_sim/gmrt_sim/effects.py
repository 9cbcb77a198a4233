"""Turn a parameter set's switchable effects into simulator settings.

Parameter deviations (inertia, stiffness, resistance, torque constant) are
plain parameter values; the effects here change the model's structure or
limits: friction, backlash, current-loop bandwidth, current and speed
saturation, quantization, delay.
"""
from __future__ import annotations

import functools

import numpy as np
import scipy.optimize

from gmrt_common.axis_params import AxisParams
from gmrt_common.params import replace
from gmrt_velocity_loop.current_loop import dc_gain

__all__ = ['current_loop_bandwidth', 'with_current_loop_bandwidth', 'effective', 'v_cmd_limit']


def current_loop_bandwidth(p: AxisParams, f_max: float = 5000.0) -> float:
    """Closed current-loop -3 dB bandwidth (Hz): V_cmd -> I_a with the velocity loop open."""
    from gmrt_sim.analog import INPUTS, OUTPUTS, analog_system
    if p.sim.motors == 'pair':   # each motor's loop is the equivalent's loop by construction
        p = replace(p, {'sim.motors': 'equivalent'})
    sys = analog_system(p, clamped=True)
    f = np.logspace(-1, np.log10(f_max), 1500)
    H = np.asarray(sys.frequency_response(2 * np.pi * f, squeeze=False).complex)
    H = H[OUTPUTS.index('I_a'), INPUTS.index('V_cmd_hold'), :]
    m = np.abs(H)
    above = np.nonzero(m >= dc_gain(p.current_loop) / np.sqrt(2.0))[0]
    if above.size == 0:
        return float(f[0])
    i = above[-1]
    if i + 1 >= f.size:
        return float(f[-1])
    # log-linear interpolation of the crossing
    target = dc_gain(p.current_loop) / np.sqrt(2.0)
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
                         f'reached by this current loop (range {current_loop_bandwidth(replace(p, {"current_loop.forward_gain": 1e-3})):.3g}'
                         f' to {current_loop_bandwidth(replace(p, {"current_loop.forward_gain": 1e4})):.3g} Hz)')
    g = np.exp(scipy.optimize.brentq(err, lo, hi, xtol=1e-6))
    return replace(p, {'current_loop.forward_gain': float(g)})


def effective(p: AxisParams) -> AxisParams:
    """The parameter set the simulator runs: effects that act through parameters applied."""
    cb = p.effects.current_loop_bandwidth
    if cb.enabled:
        p = with_current_loop_bandwidth(p, cb.bandwidth_hz)
    return p


def v_cmd_limit(p: AxisParams) -> float:
    """Clamp of the current command (V): the op-amp rail, or the current limit if lower."""
    lim = p.velocity_loop.V_cmd_max
    cs = p.effects.current_saturation
    if cs.enabled:
        lim = min(lim, cs.I_max / dc_gain(p.current_loop))
    return lim
