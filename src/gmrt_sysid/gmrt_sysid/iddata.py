"""Input/output data for the realisation and subspace methods, from a recording.

The test input u (V) and the measured outputs (tacho V, current A, cmd A V)
after the analysis start (an offset settled), means removed, low-pass
filtered and decimated to `fs` (zero-phase FIR, 8th of the rate kept well
below the new Nyquist frequency), each output divided by its rms so that no
channel dominates the SVDs by its units.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy import signal as sps

__all__ = ['IdData', 'from_recording']


@dataclasses.dataclass
class IdData:
    u: np.ndarray            # (N,) input, V, mean removed
    y: np.ndarray            # (N, p) outputs, each divided by `scale`
    dt: float                # s
    names: list[str]
    scale: np.ndarray        # (p,) output scales (signal units)
    t0: float                # s, time of the first sample

    @property
    def n(self) -> int:
        return self.u.size

    def blocks(self, k: int) -> list['IdData']:
        """`k` contiguous pieces (for the spread of the estimates)."""
        m = self.n // k
        return [dataclasses.replace(self, u=self.u[i * m:(i + 1) * m], y=self.y[i * m:(i + 1) * m],
                                    t0=self.t0 + i * m * self.dt) for i in range(k)]


def _decimate(x: np.ndarray, q: int) -> np.ndarray:
    out = x
    while q > 1:                          # in stages of at most 10 (scipy's advice)
        s = next(d for d in (10, 8, 5, 4, 3, 2, q) if q % d == 0)
        out = sps.decimate(out, s, ftype='fir', zero_phase=True)
        q //= s
    return out


def from_recording(rec, fs: float = 50.0, start: float | None = None, outputs=('V_tacho', 'I_a', 'V_cmd'),
                   end: float | None = None) -> IdData:
    """Id data from a velocity-loop recording (see the module doc)."""
    from .cli_frf import analysis_window
    if rec.test_input is None:
        raise ValueError('the recording has no test input: identification needs the input')
    t = rec.times('test_input')
    s0 = analysis_window(rec)[0] if start is None else start
    fs_in = 1.0 / float(np.median(np.diff(t)))
    q = int(round(fs_in / fs))
    if q < 1 or abs(fs_in / q - fs) > 1e-6 * fs:
        raise ValueError(f'the recording at {fs_in:g} Hz cannot be decimated to {fs:g} Hz by a whole factor')
    m = (t >= s0) & (t <= (end if end is not None else math.inf))
    if m.sum() < 200 * q:
        raise ValueError(f'{m.sum()} samples after {s0:g} s: too short to identify a model at {fs:g} Hz')
    names = [n for n in outputs if n in rec.analog]
    if not names:
        raise ValueError(f"the recording has none of the outputs {', '.join(outputs)}")
    u = rec.test_input[m] - np.mean(rec.test_input[m])
    cols = []
    for n in names:
        tn = rec.times(n)
        y = rec.analog[n] if (tn.size == t.size and np.allclose(tn, t)) else np.interp(t, tn, rec.analog[n])
        cols.append(y[m] - np.mean(y[m]))
    ud = _decimate(u, q)
    yd = np.column_stack([_decimate(c, q) for c in cols])
    # drop the filter's edge transients
    e = 10
    ud, yd = ud[e:-e], yd[e:-e]
    scale = np.sqrt(np.mean(yd ** 2, axis=0))
    scale[scale == 0] = 1.0
    return IdData(ud, yd / scale, q / fs_in, names, scale, float(t[m][0] + e * q / fs_in))
