"""Pointing-error statistics of one run, and their pooling over many.

Per run the error samples (arcsec) give mean square, mean, peak, 99th percentile, and a
histogram of |e| on fixed log-spaced bins (HIST_EDGES), so that percentiles of a whole
population (all seeds and antennas at a speed) are read from the summed histograms,
within a bin's width (50 bins per decade: 4.7 %), instead of averaging per-run percentiles.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ['HIST_EDGES', 'run_stats', 'pooled_percentile', 'pooled_rms']

#: |error| bin edges (arcsec): 0, then 1e-2 ... 1e6 at 50 per decade, then inf
HIST_EDGES = np.concatenate([[0.0], np.logspace(-2, 6, 401), [np.inf]])


def run_stats(e: np.ndarray) -> dict:
    """Statistics of the error samples `e` (arcsec)."""
    a = np.abs(e)
    counts, _ = np.histogram(a, HIST_EDGES)
    return {'ms_arcsec2': float(np.mean(e * e)), 'rms_arcsec': float(math.sqrt(np.mean(e * e))),
            'mean_arcsec': float(np.mean(e)), 'std_arcsec': float(np.std(e)),
            'p99_arcsec': float(np.percentile(a, 99.0)), 'peak_arcsec': float(a.max()),
            'hist': counts.astype(float)}


def pooled_percentile(hists: np.ndarray, q: float) -> float:
    """Percentile `q` (0-100) of |e| from summed histogram counts (rows: runs), log-interpolated in the bin."""
    c = np.asarray(hists, float)
    c = c.sum(axis=0) if c.ndim == 2 else c
    total = c.sum()
    if total <= 0:
        return float('nan')
    cum = np.cumsum(c)
    target = q / 100.0 * total
    i = int(np.searchsorted(cum, target))
    i = min(i, len(c) - 1)
    lo, hi = HIST_EDGES[i], HIST_EDGES[i + 1]
    before = cum[i - 1] if i > 0 else 0.0
    frac = (target - before) / c[i] if c[i] > 0 else 0.0
    if lo <= 0:
        return float(hi * frac)
    if not np.isfinite(hi):
        return float(lo)
    return float(lo * (hi / lo) ** frac)


def pooled_rms(ms: np.ndarray) -> float:
    """rms of a population of equally long runs: sqrt of the mean of their mean squares."""
    ms = np.asarray(ms, float)
    return float(math.sqrt(ms.mean())) if ms.size else float('nan')
