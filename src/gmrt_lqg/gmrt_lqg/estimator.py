"""Optimal (Kalman) estimator from the three measured signals (eq 3.57-3.70, third program).

Measured y = [omega_m (tacho), theta_c (17-bit encoder), z (x9)]. x9 is the lag state of
the counter-torque card's feedback network R66 || (R28 + C5): z = V_C5 R66 / (R28 + R66),
the C5 capacitor voltage scaled by the divider, an internal voltage of the analog card
read by an extra ADC channel (equivalently z = V_cmd - Zz0 U1, the card output less its
proportional part).

Seed form: xe' = (A + Ke C) xe + B u - Ke y, Ke = -P C' R^-1 with
P A_d' + A_d P - P C' R^-1 C P + Q = 0 (eq 3.66-3.67). The third program designs on
A_d = A + B K1 (lqr((a+b*k1)', c', q, r)); `lqg.estimator_model: plant` uses A_d = A (the
Kalman filter of the plant). The estimation error of the implemented observer follows
A + Ke C either way; both are reported.

Weights: the program's q has 10e5 (= 1e6) on x1 and x10 where eq 3.69 prints 10^5, and
its 20 sits at (9,9) where eq 3.69 prints it at (9,8). The program's 1e6 reproduces
eq 3.68 (to 5e-5); 1e5 does not (entries off by up to 100 %).
"""
from __future__ import annotations

import dataclasses

import numpy as np
import scipy.linalg as sla

from gmrt_common.axis_params import AxisParams
from gmrt_lqg.checks import (DesignError, as_matrix, check_detectable, check_pd, check_psd, check_stabilisable,
                             diag_weight)
from gmrt_lqg.design_model import MEASURED, STATE_LABELS, DesignModel
from gmrt_lqg.riccati import RiccatiSolution, care
from gmrt_lqg.tracker import TrackerDesign, tracker_closed_loop, tracker_design

__all__ = ['EstimatorDesign', 'estimator_weights', 'estimator_design', 'kalman_gain', 'estimator_errors',
           'TABLE_3_1']

#: Table 3.1 of the seed: steady-state |x - xe| (rad, V)
TABLE_3_1 = {'theta_m': 0.079, 'theta_g': 4.7414e-5, 'theta_c': 3.7711e-6, 'theta_uc': 3.7935e-6,
             'z': 1.6719e-6, 'w': 3.8639e-5}


@dataclasses.dataclass(frozen=True)
class EstimatorDesign:
    """Ke (10x3, seed sign), P, the matrix it was designed on, error poles eig(A + Ke C) (1/s)."""

    Ke: np.ndarray
    P: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    A_design: np.ndarray
    model_name: str
    solution: RiccatiSolution
    error_poles: np.ndarray
    design_poles: np.ndarray
    tracker: TrackerDesign
    model: DesignModel


def estimator_weights(p: AxisParams, m: DesignModel) -> tuple[np.ndarray, np.ndarray]:
    Q = diag_weight('Q (lqg.estimator_Q)', p.lqg.estimator_Q, m.n)
    R = diag_weight('R (lqg.estimator_R)', p.lqg.estimator_R, len(MEASURED))
    return Q, R


def kalman_gain(A_d, C, Q, R, *, q_name: str = 'Q (lqg.estimator_Q)', r_name: str = 'R (lqg.estimator_R)',
                label: str = 'estimator') -> tuple[np.ndarray, RiccatiSolution]:
    """Ke = -P C' R^-1 for the filter Riccati equation on A_d, checked (dual of the regulator)."""
    n = A_d.shape[0]
    C = as_matrix('C (measurements)', C)
    if C.shape[1] != n:
        raise DesignError(f'C (measurements) has {C.shape[1]} columns but the model has {n} states '
                          f'(dimension mismatch)')
    Q = check_psd(q_name, as_matrix(q_name, Q, (n, n)), STATE_LABELS if n == 10 else None)
    R = check_pd(r_name, as_matrix(r_name, R, (C.shape[0], C.shape[0])), MEASURED if C.shape[0] == 3 else None)
    labels = STATE_LABELS if n == 10 else None
    check_detectable(f'{label}: (A, C)', A_d, C, labels)
    check_stabilisable(f'{label}: (A, {q_name})', A_d, Q, labels)
    sol = care(A_d.T, C.T, Q, R, label=label)
    return -sol.K.T, sol


def estimator_design(p: AxisParams, tracker: TrackerDesign | None = None) -> EstimatorDesign:
    td = tracker if tracker is not None else tracker_design(p)
    m = td.model
    Q, R = estimator_weights(p, m)
    A_d = m.A + m.B @ td.K1 if p.lqg.estimator_model == 'closed_loop' else m.A
    Ke, sol = kalman_gain(A_d, m.C, Q, R)
    return EstimatorDesign(Ke, sol.P, Q, R, A_d, p.lqg.estimator_model, sol,
                           np.linalg.eigvals(m.A + Ke @ m.C), np.linalg.eigvals(A_d + Ke @ m.C), td, m)


def _zoh(A: np.ndarray, B: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    n, k = B.shape
    E = sla.expm(np.block([[A, B], [np.zeros((k, n + k))]]) * T)
    return E[:n, :n], E[:n, n:]


def estimator_errors(ed: EstimatorDesign, ramp_rate: float, T: float = 0.1, t_end: float = 100.0) -> dict:
    """The third program's experiment: plant under full state feedback (atr) from v0 = [0, rate],
    estimator ae = A + Ke C + B K1 fed [v, y] held over each T (lsim's zero-order hold).

    In exact arithmetic x - xe stays 0 (both start at 0 and share the closed loop); what is
    left is the hold: each state lags by about its rate times T. Returns t, x, xe, error.
    """
    td, m = ed.tracker, ed.model
    atr, _ = tracker_closed_loop(td)
    t = np.arange(0.0, t_end + T / 2, T)
    Phi = sla.expm(atr * T)
    X = np.empty((len(t), atr.shape[0]))
    X[0] = 0.0
    X[0, m.n + 1] = ramp_rate
    for i in range(1, len(t)):
        X[i] = Phi @ X[i - 1]
    y = X[:, :m.n] @ m.C.T
    ae = m.A + ed.Ke @ m.C + m.B @ td.K1
    be = np.hstack([m.B @ td.K2, -ed.Ke])
    Pe, Ge = _zoh(ae, be, T)
    inp = np.hstack([X[:, m.n:], y])
    xe = np.empty((len(t), m.n))
    xe[0] = 0.0
    for i in range(1, len(t)):
        xe[i] = Pe @ xe[i - 1] + Ge @ inp[i - 1]
    return {'t': t, 'x': X[:, :m.n], 'xe': xe, 'error': X[:, :m.n] - xe}
