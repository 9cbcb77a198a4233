"""An LQG servo designed on a (reduced) model and run on the full design model.

Plant y = [theta_c (arcsec), omega_m (rad/s)] from the velocity demand R (V).
Design (the same weights for every model, so only the model differs):
LQR on the dish position, ``J = int(q theta_c^2 + R^2)``; Kalman filter with
process noise at the input (``W = w^2 B B'``) and the measurement noise of
the encoder (one count / sqrt 12) and the tacho (5 mV); reference gain N for
unit DC gain on the design model; ``u = -K x_hat + N r``. Riccati equations
by ``gmrt_lqg.riccati.care`` (several routes, the residual checked).
The controller is then closed around the *full* model and measured: poles,
step (overshoot, settling, steady error, peak demand), -3 dB bandwidth,
margins at the plant input.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import scipy.linalg as sla

from .balanced import freqresp

__all__ = ['LqgWeights', 'Controller', 'design', 'evaluate']

ARCSEC = 180.0 / math.pi * 3600.0


@dataclasses.dataclass(frozen=True)
class LqgWeights:
    q: float = 1e-3               # 1/arcsec^2 on theta_c (R: 1 per V^2): a 1.4 Hz loop, as the 20 Hz LQG
    w: float = 0.3                # V, process noise at the input
    sigma_theta: float = 9.89 / math.sqrt(12.0)   # arcsec: 17-bit encoder
    sigma_omega: float = 0.005 / 0.162338         # rad/s: 5 mV of tacho noise


@dataclasses.dataclass
class Controller:
    K: np.ndarray
    L: np.ndarray
    N: float
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    order: int
    residuals: tuple


def design(A, B, C, wts: LqgWeights = LqgWeights()) -> Controller:
    """LQG servo on (A, B, C) with outputs [theta_c arcsec, omega_m rad/s]."""
    from gmrt_lqg.riccati import care
    n = A.shape[0]
    Ct = C[[0]]
    Q = wts.q * Ct.T @ Ct
    reg = care(A, B, Q, np.eye(1), label='reduced-model LQR')
    K = reg.K
    W = wts.w ** 2 * B @ B.T
    V = np.diag([wts.sigma_theta ** 2, wts.sigma_omega ** 2])
    est = care(A.T, C.T, W + 1e-12 * np.eye(n) * np.max(np.abs(W)), V, label='reduced-model Kalman')
    L = est.K.T
    Acl = A - B @ K
    N = 1.0 / (Ct @ np.linalg.solve(-Acl, B)).item()
    return Controller(K, L, N, A, B, C, n, (reg.residual, est.residual))


def evaluate(ctrl: Controller, A, B, C, step_arcsec: float = 60.0) -> dict:
    """The controller on the plant (A, B, C): closed-loop figures (see the module doc)."""
    n, nc = A.shape[0], ctrl.order
    Ac = ctrl.A - ctrl.B @ ctrl.K - ctrl.L @ ctrl.C
    # closed loop on [x; xh], input r
    Acl = np.block([[A, -B @ ctrl.K], [ctrl.L @ C, Ac]])
    Bcl = np.vstack([B * ctrl.N, ctrl.B * ctrl.N])
    Ccl = np.hstack([C[[0]], np.zeros((1, nc))])
    Cu = np.hstack([np.zeros((1, n)), -ctrl.K])
    Du = np.array([[ctrl.N]])
    ev = np.linalg.eigvals(Acl)
    out = {'controller_order': nc, 'stable': bool(np.max(ev.real) < 0),
           'slowest_pole': float(-np.max(ev.real)), 'riccati_residual': max(ctrl.residuals)}
    if not out['stable']:
        return out
    T = 20.0
    dt = 0.002
    Phi = sla.expm(np.block([[Acl, Bcl], [np.zeros((1, Acl.shape[0] + 1))]]) * dt)
    Ad, Bd = Phi[:-1, :-1], Phi[:-1, -1:]
    x = np.zeros((Acl.shape[0], 1))
    y, u = [], []
    r = step_arcsec
    for _ in range(int(T / dt)):
        x = Ad @ x + Bd * r
        y.append((Ccl @ x).item())
        u.append((Cu @ x + Du * r).item())
    y, u = np.array(y), np.array(u)
    t = dt * np.arange(1, y.size + 1)
    final = y[-1]
    outside = np.flatnonzero(np.abs(y - final) > 0.02 * abs(final))
    out.update(overshoot_pct=float(100 * (y.max() - final) / final), settling_s=float(t[outside[-1]]) if outside.size else 0.0,
               steady_error_pct=float(100 * (final - r) / r), peak_demand_V_per_arcmin=float(np.max(np.abs(u)) * 60.0 / r))
    f = np.geomspace(1e-3, 50.0, 1500)
    w = 2 * np.pi * f
    Tr = freqresp(Acl, Bcl, Ccl, np.zeros((1, 1)), w)[:, 0, 0]
    mag = np.abs(Tr) / abs(Tr[0])
    below = np.flatnonzero(mag < 1 / math.sqrt(2))
    out['bandwidth_hz'] = float(f[below[0]]) if below.size else float('nan')
    # loop broken at the plant input: L = Kc G, Kc = K (sI - Ac)^-1 L
    G = freqresp(A, B, C, np.zeros((C.shape[0], 1)), w)
    Kc = freqresp(Ac, ctrl.L, ctrl.K, np.zeros((1, C.shape[0])), w)
    Lin = np.einsum('fij,fjk->fik', Kc, G)[:, 0, 0]
    from gmrt_analysis.freqresp import crossover_margins
    m = crossover_margins(f, Lin)
    out.update(phase_margin_deg=m.phase_margin_deg, gain_margin_db=m.gain_margin_db, crossover_hz=m.crossover_hz,
               vector_margin=float(np.min(np.abs(1 + Lin))))
    return out
