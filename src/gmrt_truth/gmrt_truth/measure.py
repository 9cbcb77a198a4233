"""Measurements on the truth itself: small-signal linearisation of its own equations and the
closed current loop's bandwidth.

The closed current loop is V_cmd -> I_a with the velocity loop open and the
mechanics attached (back-EMF included); its bandwidth is the highest frequency at
which |I_a / V_cmd| is within -3 dB of the DC gain, as the project defines it
(``gmrt_velocity_loop.bandwidth``). Here it is computed on the truth's own
equations, linearised numerically at rest (central differences of the compiled
right-hand side), so a current loop slowed by inductance, amplifier lag or PI
gain is measured as the physics it is.
"""
from __future__ import annotations

import numpy as np

from .axis import Axis
from .layout import N_STATES, X
from .plant import ABSENT, N_SIG, eval_rhs, initial_modes, new_history
from .run import H_STEP

__all__ = ['small_signal', 'linearize', 'frequency_response', 'current_loop_bandwidth', 'phase_45_frequency',
           'is_stable', 'FREQS']

#: the frequency grid of the bandwidth search (Hz), the project's
FREQS = np.logspace(-1, np.log10(5000.0), 1500)


def small_signal(axis: Axis, open_loop: bool = True) -> Axis:
    """The axis with every nonsmooth element made linear: no friction, no dead bands (the
    contact stiffness and damping kept as a plain spring), no limits, no delays."""
    q = axis.copy()
    for k in ('Tc_m', 'Ts_m', 'Tc_c', 'Ts_c', 'E_dz', 'd_tacho', 'd_cmd', 'lim_kind', 'cog_a', 'ecc_a',
              'bl_gp_half', 'bl_mg_half'):
        q[k] = 0.0
    q['V_clamp'] = 1e9
    q['E_max'] = 1e9
    q['V_d_max'] = 1e9
    q['open_loop'] = 1.0 if open_loop else 0.0
    return q


def linearize(axis: Axis, open_loop: bool = True, dT0: float = 0.0):
    """(A, B) of the truth's equations at rest (input: V_cmd with `open_loop`, else the card's demand)."""
    q = small_signal(axis, open_loop)
    p = q.v
    md = initial_modes(p)
    md[:] = np.where(md == ABSENT, ABSENT, 0)
    md[0] = md[1] = ABSENT            # friction elements removed
    hist, hm, hh = new_history(p, H_STEP, 0.0, 0.0, 0.0)
    x0 = np.zeros(N_STATES)
    x0[X.dT] = dT0
    dx = np.zeros(N_STATES)
    sg = np.zeros(N_SIG)

    def f(x, u):
        eval_rhs(0.0, x, u, 0.0, p, md, hist, hm, hh, H_STEP, dx, sg)
        return dx.copy()

    scale = np.ones(N_STATES)
    for i in (X.theta_m, X.theta_g, X.theta_c, X.theta_uc, X.theta_y):
        scale[i] = 1e-6
    A = np.empty((N_STATES, N_STATES))
    for j in range(N_STATES):
        e = 1e-6 * scale[j]
        xp, xm = x0.copy(), x0.copy()
        xp[j] += e
        xm[j] -= e
        A[:, j] = (f(xp, 0.0) - f(xm, 0.0)) / (2 * e)
    B = (f(x0, 1e-6) - f(x0, -1e-6)) / 2e-6
    return A, B


def frequency_response(A: np.ndarray, B: np.ndarray, out: int, freqs: np.ndarray) -> np.ndarray:
    """Complex response of state `out` to the input at `freqs` (Hz)."""
    n = A.shape[0]
    I = np.eye(n)
    return np.array([np.linalg.solve(2j * np.pi * f * I - A, B)[out] for f in freqs])


def _crossing(y: np.ndarray, level: float, last: bool) -> float:
    """Frequency (Hz, log-linear between grid points) where y crosses `level` downwards:
    the last such crossing of the grid, or the first."""
    down = np.flatnonzero((y[:-1] >= level) & (y[1:] < level))
    if down.size == 0:
        return float(FREQS[-1] if np.all(y >= level) else FREQS[0])
    i = down[-1] if last else down[0]
    frac = (y[i] - level) / (y[i] - y[i + 1])
    return float(np.exp(np.log(FREQS[i]) + frac * np.log(FREQS[i + 1] / FREQS[i])))


def current_loop_bandwidth(axis: Axis, dT0: float = 0.0) -> float:
    """-3 dB bandwidth (Hz) of the truth's closed current loop V_cmd -> I_a (see the module doc)."""
    A, B = linearize(axis, open_loop=True, dT0=dT0)
    dc = abs(frequency_response(A, B, X.I_a, np.array([1e-3]))[0])
    return _crossing(np.abs(frequency_response(A, B, X.I_a, FREQS)), dc / np.sqrt(2.0), last=True)


def phase_45_frequency(axis: Axis, dT0: float = 0.0) -> float:
    """Frequency (Hz) at which the closed current loop's phase first reaches -45 deg: a monotonic
    companion of the -3 dB bandwidth (which is ill-conditioned where the loop is flat near -3 dB)."""
    A, B = linearize(axis, open_loop=True, dT0=dT0)
    ph = np.unwrap(np.angle(frequency_response(A, B, X.I_a, FREQS)))
    return _crossing(ph, -np.pi / 4, last=False)


def is_stable(axis: Axis, open_loop: bool = False) -> bool:
    """All small-signal poles in the left half plane (rigid-body and absent states excepted)."""
    A, _ = linearize(axis, open_loop)
    return bool(np.all(np.linalg.eigvals(A).real < 1e-6))
