"""Position compensator G2 of the servo computer (seed eq 2.12-2.13), bilinear at T.

    G2(s) = G21 (T21 s + 1)(T22 s + 1) / (s (T23 s + 1))

Input: position error in degrees times `error_scale` (1024). Output: velocity
demand in volts before the DAC. The discrete form is a direct-form-II
transposed filter with explicit state, so a node, the batch simulator and a
test all run the same difference equation.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import scipy.signal

from gmrt_common.axis_params import PositionLoopParams

__all__ = ['G2Coefficients', 'g2_coefficients', 'G2']


@dataclasses.dataclass(frozen=True)
class G2Coefficients:
    """y[k] = sum b[i] e[k-i] - sum a[i] y[k-i], a[0] = 1 (volts per scaled degree)."""

    b: tuple[float, ...]
    a: tuple[float, ...]


def g2_coefficients(pl: PositionLoopParams) -> G2Coefficients:
    """Bilinear (Tustin) transform of G2 at the sampling period T, without prewarping."""
    num = pl.G21 * np.polymul([pl.T21, 1.0], [pl.T22, 1.0])
    den = np.polymul([1.0, 0.0], [pl.T23, 1.0])
    b, a = scipy.signal.bilinear(np.trim_zeros(num, 'f'), den, fs=1.0 / pl.T)
    return G2Coefficients(tuple(float(x) for x in b / a[0]), tuple(float(x) for x in a / a[0]))


class G2:
    """The discrete compensator with its state; `step(e)` is one sample."""

    def __init__(self, pl: PositionLoopParams):
        self.coef = g2_coefficients(pl)
        self.state = np.zeros(len(self.coef.a) - 1)

    def reset(self, output: float = 0.0, error: float = 0.0) -> None:
        """Set the state so the filter is in equilibrium-free hold: the next output is `output` for input `error`.

        Used for bumpless transfer: the position loop takes over from the last
        command that drove the velocity loop.
        """
        b, a = self.coef.b, self.coef.a
        # DF-II transposed: y = b0 e + s0. Choose s so that y = output now, and the
        # remaining state carries the integrator (s1 from the steady relation s1 = b2 e - a2 y).
        self.state[:] = 0.0
        if len(self.state) >= 2:
            self.state[1] = b[2] * error - a[2] * output
        self.state[0] = output - b[0] * error

    def step(self, e: float) -> float:
        b, a, s = self.coef.b, self.coef.a, self.state
        y = b[0] * e + s[0]
        for i in range(len(s) - 1):
            s[i] = b[i + 1] * e - a[i + 1] * y + s[i + 1]
        s[-1] = b[-1] * e - a[-1] * y
        return y
