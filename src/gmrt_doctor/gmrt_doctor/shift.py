"""A channel's samples read off a finer, evenly spaced signal, shifted by a time d.

The objective compares every analog channel after shifting the model's signal
by the channel's skew (:meth:`.objective.Objective.align`), which it searches
for every prediction: dozens of linear interpolations per channel. When the
channel's instants fall on the simulator's grid (a DAQ period that is a whole
number of simulator steps, as every recording of the graph and of the truth
bench has), every instant shifted by d lands at the same fraction of a step,
so the interpolation is two strided slices and one blend: the values of
``np.interp(t + d, tf, yf)`` (ends held, as ``np.interp`` holds them), at a
fraction of its cost. Off the grid, :func:`lattice` returns None and the
caller interpolates.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

__all__ = ['Lattice', 'Shifted', 'lattice']

#: steps the channel's instants may lie beyond the fine grid's ends (a first sample at t = 0, before
#: the simulator's first row at t = h: read as the first row, as np.interp holds the ends)
OVERHANG = 8


@dataclasses.dataclass(frozen=True)
class Lattice:
    """Channel instants t_k = tf[0] + (i0 + stride k) h, k < n, on a fine grid of step h and size nf."""

    h: float
    i0: int
    stride: int
    n: int
    nf: int

    def _index(self, d: float) -> tuple[int, float]:
        u = self.i0 + d / self.h
        i = math.floor(u + 1e-9)
        return i, max(u - i, 0.0)


class Shifted:
    """A fine signal `yf` on lattice `lat`, read at the channel's instants shifted by up to `reach` s."""

    def __init__(self, lat: Lattice, yf: np.ndarray, reach: float):
        self.lat = lat
        self.yf = np.asarray(yf, dtype=float)
        self.pad = int(math.ceil(abs(reach) / lat.h)) + 2 + OVERHANG
        self.ypad = np.pad(self.yf, self.pad, mode='edge')

    def at(self, d: float) -> np.ndarray:
        """``np.interp(t + d, tf, yf)`` at the channel's instants t."""
        lat = self.lat
        i, phi = lat._index(d)
        if abs(i - lat.i0) > self.pad - 2 - OVERHANG:
            raise ValueError(f'a shift of {d} s reaches past the {self.pad}-step padding')
        s = self.pad + i
        end = s + lat.stride * (lat.n - 1) + 1
        a = self.ypad[s:end:lat.stride]
        if phi == 0.0:
            return a.copy()
        b = self.ypad[s + 1:end + 1:lat.stride]
        return a + phi * (b - a)

    def slope_at(self, d: float) -> np.ndarray:
        """``np.interp(t + d, tf, np.gradient(yf, tf))`` at the channel's instants t (one-sided ends)."""
        lat = self.lat
        i, phi = lat._index(d)
        j = np.arange(lat.n) * lat.stride + i
        out = None
        for jj, wt in ((j, 1.0 - phi), (j + 1, phi)):
            if wt == 0.0:
                continue
            jc = np.clip(jj, 0, lat.nf - 1)
            hi = np.minimum(jc + 1, lat.nf - 1)
            lo = np.maximum(jc - 1, 0)
            g = (self.yf[hi] - self.yf[lo]) / (lat.h * (hi - lo))
            out = wt * g if out is None else out + wt * g
        return out


def lattice(t: np.ndarray, tf: np.ndarray) -> Lattice | None:
    """The lattice of instants `t` on the evenly spaced fine grid `tf`, or None when they are not on one."""
    t = np.asarray(t, dtype=float)
    tf = np.asarray(tf, dtype=float)
    if t.size < 2 or tf.size < 3:
        return None
    h = float(tf[1] - tf[0])
    if h <= 0.0 or abs(float(tf[-1] - tf[0]) - h * (tf.size - 1)) > 1e-6 * h:
        return None
    if float(np.max(np.abs(np.diff(tf) - h))) > 1e-6 * h:
        return None
    u = (t - tf[0]) / h
    k = np.round(u)
    if float(np.max(np.abs(u - k))) > 1e-6:
        return None
    i0 = int(k[0])
    stride = int(k[1] - k[0])
    if stride < 1 or np.any(k != i0 + stride * np.arange(t.size)):
        return None
    if i0 < -OVERHANG or i0 + stride * (t.size - 1) > tf.size - 1 + OVERHANG:
        return None
    return Lattice(h=h, i0=i0, stride=stride, n=int(t.size), nf=int(tf.size))
