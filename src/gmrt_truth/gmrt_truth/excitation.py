"""Test signals of the truth's tests, built from JSON-able specs (this package's own code).

A spec is a mapping ``{'kind': ..., ...}``; :func:`signal` turns it into a vectorised
function of time. Kinds (volts at the velocity-loop test input, or radians for a
position reference):

==============  ===========================================================
``step``        ``amplitude`` at ``t0`` (s), optional ``rise`` (s, straight ramp)
``staircase``   ``levels`` (list), each held ``dwell`` s from ``t0``, ramps of ``rise`` s
``log_sweep``   eq 2.21-2.22: ``amplitude``, ``f0`` -> ``fT`` (Hz) over ``T`` s from ``t0``
``sine``        ``amplitude``, ``frequency`` (Hz) from ``t0``
``prbs``        +-``amplitude``, one random bit per ``bit_time`` s from ``t0`` (``seed``)
``sum``         ``parts``: a list of specs added
``hold``        ``value`` (a constant position)
``pos_step``    ``start`` (rad) then ``start + amplitude`` from ``t0``
``ramp``        ``start`` + ``rate`` (rad/s) x (t - t0) for t > t0
==============  ===========================================================

:func:`doctor_spec` rewrites a spec in the project's command grammar
(``gmrt_position_loop.commands.from_spec``) when it has an exact equivalent there,
else returns None (a PRBS or a staircase is given to the doctor as samples only).
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

__all__ = ['signal', 'doctor_spec', 'smoothness']


def _ramp01(t, t0, rise):
    if rise <= 0:
        return (t >= t0).astype(float)
    return np.clip((t - t0) / rise, 0.0, 1.0)


def signal(spec: dict) -> Callable:
    """A vectorised f(t) from a spec (see the module doc)."""
    k = spec['kind']
    if k == 'sum':
        parts = [signal(s) for s in spec['parts']]
        return lambda t: sum(f(np.asarray(t, dtype=float)) for f in parts)
    if k == 'step':
        a, t0, rise = float(spec['amplitude']), float(spec.get('t0', 0.0)), float(spec.get('rise', 0.0))
        return lambda t: a * _ramp01(np.asarray(t, dtype=float), t0, rise)
    if k == 'staircase':
        levels = np.asarray(spec['levels'], dtype=float)
        t0, dwell, rise = float(spec['t0']), float(spec['dwell']), float(spec.get('rise', 0.0))
        steps = np.diff(np.concatenate([[0.0], levels]))

        def f(t):
            t = np.asarray(t, dtype=float)
            out = np.zeros_like(t)
            for i, s in enumerate(steps):
                out = out + s * _ramp01(t, t0 + i * dwell, rise)
            return out
        return f
    if k == 'log_sweep':
        a, f0, fT, T, t0 = (float(spec[n]) for n in ('amplitude', 'f0', 'fT', 'T', 't0'))
        lb = math.log(fT / f0) / T

        def f(t):
            tau = np.asarray(t, dtype=float) - t0
            ph = 2.0 * math.pi * f0 * np.expm1(lb * tau) / lb
            return np.where((tau >= 0) & (tau <= T), a * np.sin(ph), 0.0)
        return f
    if k == 'sine':
        a, fr, t0 = float(spec['amplitude']), float(spec['frequency']), float(spec.get('t0', 0.0))

        def f(t):
            tau = np.asarray(t, dtype=float) - t0
            return np.where(tau >= 0, a * np.sin(2 * math.pi * fr * tau), 0.0)
        return f
    if k == 'prbs':
        a, bt, t0 = float(spec['amplitude']), float(spec['bit_time']), float(spec.get('t0', 0.0))
        n = int(spec.get('n_bits', 4096))
        bits = np.where(np.random.default_rng(int(spec['seed'])).random(n) < 0.5, -1.0, 1.0)

        def f(t):
            tau = np.asarray(t, dtype=float) - t0
            i = np.clip(np.floor(np.maximum(tau, 0.0) / bt).astype(int), 0, n - 1)
            return np.where(tau >= 0, a * bits[i], 0.0)
        return f
    if k == 'hold':
        v = float(spec['value'])
        return lambda t: v + 0.0 * np.asarray(t, dtype=float)
    if k == 'pos_step':
        s0, a, t0 = float(spec['start']), float(spec['amplitude']), float(spec['t0'])
        return lambda t: s0 + a * (np.asarray(t, dtype=float) >= t0)
    if k == 'ramp':
        s0, r, t0 = float(spec['start']), float(spec['rate']), float(spec.get('t0', 0.0))
        return lambda t: s0 + r * np.maximum(np.asarray(t, dtype=float) - t0, 0.0)
    raise ValueError(f'unknown test signal kind {k!r}')


def doctor_spec(spec: dict) -> dict | None:
    """The spec in the project's command grammar when it has an exact equivalent there, else None."""
    k = spec['kind']
    if k == 'sum':
        parts = [doctor_spec(s) for s in spec['parts']]
        return None if any(p is None for p in parts) else {'kind': 'sum', 'parts': parts}
    if k == 'step':
        if spec.get('rise', 0.0) > 0:
            return {'kind': 'ramp_step', 'amplitude': spec['amplitude'], 'rise': spec['rise'], 't0': spec['t0']}
        return {'kind': 'velocity_step', 'amplitude': spec['amplitude'], 't0': spec['t0']}
    if k == 'log_sweep':
        return {n: spec[n] for n in ('kind', 'amplitude', 'f0', 'fT', 'T', 't0')}
    if k == 'sine':
        return {'kind': 'sine', 'amplitude': spec['amplitude'], 'frequency': spec['frequency'], 't0': spec['t0']}
    if k == 'pos_step':
        return {'kind': 'step', 'amplitude': spec['amplitude'], 't0': spec['t0'], 'start': spec['start']}
    if k == 'ramp':
        return {'kind': 'ramp', 'rate': spec['rate'], 't0': spec.get('t0', 0.0), 'start': spec['start']}
    return None


def smoothness(spec: dict) -> str:
    """'steps' when the signal is piecewise constant (steps, staircase without ramps, PRBS), else 'smooth'."""
    k = spec['kind']
    if k == 'sum':
        return 'steps' if all(smoothness(s) == 'steps' for s in spec['parts']) else 'smooth'
    if k in ('prbs', 'pos_step', 'hold'):
        return 'steps'
    if k in ('step', 'staircase'):
        return 'steps' if spec.get('rise', 0.0) <= 0 else 'smooth'
    return 'smooth'
