"""Modal tables of identified discrete-time models: frequency (Hz), damping, and their spread.

A pole z of a model sampled at dt is the continuous s = ln(z) / dt; its
natural frequency |s| / 2 pi and damping -Re(s) / |s|. Only the oscillatory
modes (Im s > 0) and the real ones inside the band are listed.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

__all__ = ['Mode', 'modes', 'match', 'with_spread', 'model_modes']


@dataclasses.dataclass
class Mode:
    freq_hz: float
    damping: float
    freq_sd: float = math.nan       # 1 sigma, from the spread over data blocks
    damping_sd: float = math.nan
    stable_in: int = 0              # how many blocks found it

    def as_json(self) -> dict:
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in self.__dict__.items()}


def modes(A: np.ndarray, dt: float, f_max: float | None = None, oscillatory_only: bool = True) -> list[Mode]:
    """Modes of a discrete A (sampled at dt), sorted by frequency."""
    out = []
    for z in np.linalg.eigvals(A):
        if abs(z) < 1e-12:
            continue
        s = np.log(complex(z)) / dt
        if oscillatory_only and s.imag <= 1e-9:
            continue
        if not oscillatory_only and s.imag < -1e-9:
            continue
        wn = abs(s)
        f = wn / (2 * math.pi)
        if f_max is not None and f > f_max:
            continue
        out.append(Mode(float(f), float(-s.real / wn) if wn > 0 else 1.0))
    return sorted(out, key=lambda m: m.freq_hz)


def match(ref: list[Mode], cand: list[Mode], tol: float = 0.1) -> list[Mode | None]:
    """For each mode of `ref`, the mode of `cand` nearest in frequency within `tol` (relative), or None."""
    out = []
    for m in ref:
        best = min(cand, key=lambda c: abs(c.freq_hz - m.freq_hz), default=None)
        out.append(best if best is not None and abs(best.freq_hz - m.freq_hz) <= tol * m.freq_hz else None)
    return out


def with_spread(full: list[Mode], per_block: list[list[Mode]]) -> list[Mode]:
    """The full-data modes with 1-sigma uncertainties: the spread over k blocks / sqrt(k)."""
    out = []
    for i, m in enumerate(full):
        got = [b[i] for b in (match(full, blk) for blk in per_block) if b[i] is not None]
        k = len(got)
        if k >= 2:
            fs = np.array([g.freq_hz for g in got])
            zs = np.array([g.damping for g in got])
            out.append(Mode(m.freq_hz, m.damping, float(fs.std(ddof=1) / math.sqrt(k)),
                            float(zs.std(ddof=1) / math.sqrt(k)), k))
        else:
            out.append(Mode(m.freq_hz, m.damping, math.nan, math.nan, k))
    return out


def model_modes(p, f_max: float = 25.0) -> list[Mode]:
    """Closed velocity-loop modes of the config's linear analog model (test input to tacho)."""
    from gmrt_analysis.loops import _linear_view
    from gmrt_sim.analog import analog_system
    sys = analog_system(_linear_view(p))
    out = []
    for s in np.linalg.eigvals(sys.A):
        if s.imag > 1e-9:
            wn = abs(s)
            if wn / (2 * math.pi) <= f_max:
                out.append(Mode(float(wn / (2 * math.pi)), float(-s.real / wn)))
    return sorted(out, key=lambda m: m.freq_hz)
