"""DAC and absolute-encoder quantization (seed section 2.2.1)."""
from __future__ import annotations

import math

__all__ = ['dac', 'encoder', 'encoder_lsb']


def dac(v: float, bits: int, v_range: float, quantize: bool = True) -> float:
    """Bipolar DAC over +-v_range (V): clamp, then round to one of 2**bits codes."""
    lsb = 2.0 * v_range / (1 << bits)
    v = min(max(v, -v_range), v_range - lsb)
    if not quantize:
        return v
    return round(v / lsb) * lsb


def encoder_lsb(bits: int) -> float:
    """One count of a `bits`-bit absolute encoder (rad)."""
    return 2.0 * math.pi / (1 << bits)


def encoder(theta: float, bits: int, quantize: bool = True) -> float:
    """Reading (rad) of an absolute encoder: truncation to whole counts."""
    if not quantize:
        return theta
    lsb = encoder_lsb(bits)
    return math.floor(theta / lsb) * lsb
