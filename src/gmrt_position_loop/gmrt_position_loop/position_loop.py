"""The servo computer's position loop: encoder in, DAC volts out, every T seconds.

    e   = degrees(theta_ref - theta_encoder) * error_scale     (scaled deg)
    c   = G2(e)                                                (DAC counts)
    V_d = DAC(c)                                               (V, 12 bit: 2048 counts = 10 V)

The compensator's output is a DAC code, not volts: with volts the loop would
cross over near 13 Hz, above the 5 Hz Nyquist rate of the 10 Hz loop; with
counts it crosses at 0.025 Hz with 30 deg phase margin, which is what gives
the seed's 44 % overshoot and 64 s settling.
"""
from __future__ import annotations

import math

from gmrt_common.axis_params import AxisParams
from gmrt_position_loop.compensator import G2
from gmrt_common.quantizers import dac

__all__ = ['PositionLoop']


class PositionLoop:
    """Classical position loop; `step` is one servo-computer tick."""

    name = 'position_loop'

    def __init__(self, p: AxisParams):
        self.pl = p.position_loop
        q = p.effects.quantization
        self.quantize = q.enabled
        self.dac_bits = q.dac_bits
        self.g2 = G2(self.pl)
        self.last_output = 0.0

    def error(self, theta_ref: float, theta_enc: float) -> float:
        """Scaled position error (deg x error_scale)."""
        return math.degrees(theta_ref - theta_enc) * self.pl.error_scale

    def step(self, t: float, theta_ref: float, meas: dict) -> float:
        """One tick: reference (rad) and measurement {'encoder': rad, ...} -> DAC volts."""
        code = self.g2.step(self.error(theta_ref, meas['encoder']))
        self.last_output = dac(code, self.dac_bits, self.pl.dac_range, self.quantize)
        return self.last_output

    def volts_to_code(self, v: float) -> float:
        return v * (1 << (self.dac_bits - 1)) / self.pl.dac_range

    def reset_from(self, t: float, theta_ref: float, meas: dict, last_command: float) -> None:
        """Bumpless take-over: the next tick starts from `last_command` (V) at the present error."""
        self.g2.reset(output=self.volts_to_code(last_command), error=self.error(theta_ref, meas['encoder']))
        self.last_output = last_command
