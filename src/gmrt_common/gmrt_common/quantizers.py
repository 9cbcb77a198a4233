"""DAC and absolute-encoder quantization (seed section 2.2.1): the servo computer's 12-bit DAC and the
plant's 17-bit encoder, on the ground floor so that the plant and the position loop share one rule."""
from __future__ import annotations

import math

__all__ = ['dac', 'encoder', 'encoder_lsb']


def dac(code: float, bits: int, v_range: float, quantize: bool = True) -> float:
    """Bipolar DAC: input code (counts, full scale +-2**(bits-1)) -> output volts over +-v_range.

    The code is clamped to [-2**(bits-1), 2**(bits-1) - 1]; with `quantize` it is
    rounded to a whole count first.
    """
    half = float(1 << (bits - 1))
    if quantize:
        code = round(code)
    code = min(max(code, -half), half - 1.0)
    return code * v_range / half


def encoder_lsb(bits: int) -> float:
    """One count of a `bits`-bit absolute encoder (rad)."""
    return 2.0 * math.pi / (1 << bits)


def encoder(theta: float, bits: int, quantize: bool = True) -> float:
    """Reading (rad) of an absolute encoder: truncation to whole counts."""
    if not quantize:
        return theta
    lsb = encoder_lsb(bits)
    return math.floor(theta / lsb) * lsb
