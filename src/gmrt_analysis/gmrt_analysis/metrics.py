"""Time-domain figures of merit: step overshoot and settling, ramp tracking error."""
from __future__ import annotations

import dataclasses

import numpy as np

__all__ = ['StepMetrics', 'step_metrics', 'TrackingMetrics', 'tracking_metrics', 'ARCSEC_PER_RAD']

ARCSEC_PER_RAD = 180.0 / np.pi * 3600.0


@dataclasses.dataclass(frozen=True)
class StepMetrics:
    """Overshoot (% of the step), settling time (s, last exit from the +-band), rise time 10-90 % (s)."""

    overshoot_pct: float
    settling_s: float
    rise_s: float
    band_pct: float
    final: float


def step_metrics(t: np.ndarray, y: np.ndarray, start: float, target: float, t0: float = 0.0,
                 band_pct: float = 2.0) -> StepMetrics:
    """Metrics of a step from `start` to `target` applied at `t0` (same units as y)."""
    amp = target - start
    rel = (y - start) / amp
    after = t >= t0
    tt, rr = t[after] - t0, rel[after]
    overshoot = max(0.0, float(rr.max() - 1.0) * 100.0)
    out = np.nonzero(np.abs(rr - 1.0) > band_pct / 100.0)[0]
    if out.size == 0:
        settling = 0.0
    elif out[-1] + 1 >= tt.size:
        settling = float('inf')
    else:
        settling = float(tt[out[-1] + 1])
    i10 = np.argmax(rr >= 0.1)
    i90 = np.argmax(rr >= 0.9)
    rise = float(tt[i90] - tt[i10]) if rr.max() >= 0.9 else float('inf')
    return StepMetrics(overshoot, settling, rise, band_pct, float(y[-1]))


@dataclasses.dataclass(frozen=True)
class TrackingMetrics:
    """Tracking error e = reference - position over the steady window (arcsec)."""

    mean_arcsec: float
    rms_arcsec: float
    peak_arcsec: float
    window_s: tuple[float, float]


def tracking_metrics(t: np.ndarray, reference: np.ndarray, position: np.ndarray,
                     t_from: float) -> TrackingMetrics:
    sel = t >= t_from
    e = (reference[sel] - position[sel]) * ARCSEC_PER_RAD
    return TrackingMetrics(float(e.mean()), float(np.sqrt(np.mean(e**2))), float(np.abs(e).max()),
                           (float(t[sel][0]), float(t[sel][-1])))
