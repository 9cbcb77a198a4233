"""A small run function to show and test the engine: statistics of seeded Gaussian noise.

``spec``: n (samples), scale, and optionally fail (raise, to test error reporting) and
work (seconds of busy computation, to test scheduling).
"""
from __future__ import annotations

import time

import numpy as np

__all__ = ['noise_stats']


def noise_stats(spec: dict, seed: np.random.SeedSequence) -> dict:
    rng = np.random.default_rng(seed)
    x = spec.get('scale', 1.0) * rng.standard_normal(int(spec['n']))
    if spec.get('fail'):
        raise ValueError(f'asked to fail (n = {spec["n"]})')
    t_end = time.perf_counter() + float(spec.get('work', 0.0))
    while time.perf_counter() < t_end:
        pass
    return {'mean': float(x.mean()), 'rms': float(np.sqrt(np.mean(x**2))), 'n_used': int(x.size),
            'positive': bool(x.mean() > 0), 'first': x[:4].copy()}
