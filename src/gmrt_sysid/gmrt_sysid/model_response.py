"""The model's linear frequency response from the velocity-loop test input to the measured signals.

The analog model of a config (``gmrt_sim.analog.analog_system``, the linear
mode: no clamp, no rail, mesh engaged; friction is the simulator's, outside
the linear model) from ``V_d`` (V, where the test input enters the card) to
``V_tacho`` (V), ``I_a`` (A) and ``V_cmd`` (V).
"""
from __future__ import annotations

import numpy as np

from gmrt_common.axis_params import AxisParams

__all__ = ['model_frf', 'OUTPUTS']

OUTPUTS = ('V_tacho', 'I_a', 'V_cmd')


def model_frf(p: AxisParams, f: np.ndarray, outputs=OUTPUTS, input_hold: float = 0.0) -> dict[str, np.ndarray]:
    """{output: H(j 2 pi f)} from the test input, for each output.

    `input_hold` (s): the input is sampled and held over this step (the batch
    simulator holds the test input over its step h = 0.5 ms: half a step of
    delay, 1.8 deg at 20 Hz); 0 for a continuous test input.
    """
    from gmrt_analysis.loops import _linear_view
    from gmrt_sim.analog import analog_system
    sys = analog_system(_linear_view(p))
    w = 2 * np.pi * np.asarray(f, dtype=float)
    H = np.asarray(sys.frequency_response(w, squeeze=False).complex)
    i_in = list(sys.input_labels).index('V_d')
    zoh = np.exp(-0.5j * w * input_hold) * np.sinc(w * input_hold / (2 * np.pi)) if input_hold else 1.0
    return {o: zoh * H[list(sys.output_labels).index(o), i_in, :] for o in outputs}
