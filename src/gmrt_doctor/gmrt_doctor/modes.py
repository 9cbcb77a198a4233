"""A resonance the model does not have: a narrow peak left in the residual, far from every mode.

The fitted model's structure in frequency is its mechanics' modes (free, and with
the motor shaft held: the anti-resonances a sweep shows, seed 2.3.2) and its
closed velocity loop's modes. A residual that still stands above its floor after
the effects found, concentrated in one band whose peak lies more than MODE_RATIO
away (in frequency ratio) from every one of those, is a mode the library cannot
produce: an appendage of the dish, the motor's mount, a drive-train mode. The
doctor then says ``unexplained`` and names the frequency, keeping the effects it
found (they may be real: an appendage adds inertia below its mode).
"""
from __future__ import annotations

import math

import numpy as np

from gmrt_common.axis_params import AxisParams

__all__ = ['model_mode_frequencies', 'unmodelled_resonance', 'MODE_RATIO', 'PEAK_DB', 'PEAK_SHARE']

#: least frequency ratio between a residual's peak and every mode of the model
MODE_RATIO = 1.5
#: least height of the peak over the noise floor (dB) and share of the signal's excess power in its band
PEAK_DB = 12.0
PEAK_SHARE = 0.5
#: lowest peak considered (Hz): below, drifts and the position loop's own slow dynamics
F_MIN = 0.5


def model_mode_frequencies(p: AxisParams) -> list[float]:
    """Natural frequencies (Hz) of the model's mechanics (free and motor held) and closed velocity loop."""
    from gmrt_plant.mechanics import mechanics_matrices
    from gmrt_sim.analog import analog_system
    from gmrt_velocity_loop.bandwidth import effective
    out = []
    if p.sim.load == 'antenna':
        A, _ = mechanics_matrices(p.mechanics, p.motor)
        for M in (A, A[2:, 2:]):
            ev = np.linalg.eigvals(M)
            out += [abs(s) / (2 * math.pi) for s in ev if s.imag > 1e-9]
    q = effective(p)
    if q.sim.motors != 'equivalent':
        from gmrt_common.params import replace
        q = replace(q, {'sim.motors': 'equivalent'})
    ev = np.linalg.eigvals(analog_system(q).A)
    out += [abs(s) / (2 * math.pi) for s in ev if s.imag > 1e-9]
    return sorted(float(f) for f in out)


def unmodelled_resonance(remainder: dict, p: AxisParams, fs_hz: dict) -> dict | None:
    """The strongest narrow residual peak far from every model mode, or None.

    `remainder`: :func:`gmrt_doctor.diagnose._verdict`'s (``mismatched_signals``, ``bands``);
    `fs_hz`: each signal's sample rate. Returns {'signal', 'f_hz', 'peak_db', 'share', 'model_modes_hz'}."""
    try:
        modes = model_mode_frequencies(p)
    except Exception:               # noqa: BLE001 - a model without a linear view has no modes to compare
        return None
    best = None
    for name in remainder.get('mismatched_signals', []):
        if name in ('encoder', 'demand'):
            continue
        for b in remainder.get('bands', {}).get(name, [])[:1]:       # the band holding most of the power
            f = b['f_peak']
            if f < F_MIN or f > 0.4 * fs_hz.get(name, math.inf):
                continue
            if b['peak_db_above_noise'] < PEAK_DB or b['power_share'] < PEAK_SHARE:
                continue
            if any(max(f / m, m / f) < MODE_RATIO for m in modes if m > 0):
                continue
            if best is None or b['peak_db_above_noise'] > best['peak_db']:
                best = {'signal': name, 'f_hz': f, 'peak_db': b['peak_db_above_noise'], 'share': b['power_share'],
                        'model_modes_hz': [round(m, 3) for m in modes if m < 50.0]}
    return best
