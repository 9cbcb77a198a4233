"""Sampled-data design of the LQG tracker at rate 1/T (zero-order hold, exact).

The continuous weights of chapter 3 are carried to the samples exactly:

* plant: Phi = e^{AT}, Gamma = int_0^T e^{As} B ds (ZOH: the DAC holds u);
* cost: the integral of the tracker's x'Qx + u'Ru over each hold interval (Van Loan),
  which gives Qd, a cross term Sd and Rd; the reference model is carried along;
* integral action: xi[k+1] = xi[k] + T (theta_c[k] - theta_ref[k]), weight Qi T;
* process noise: Qn = int_0^T e^{As} Q e^{A's} ds; measurement noise Rn = R / T
  (intensity averaged over a sample).

The integrals are built by doubling from T / 2^k (|A| T / 2^k < 1): one Van Loan
exponential of the whole interval overflows here (e^{625 T} for the pinion mode).

Gains (seed sign): u[k] = K1 x^[k] + Ki xi[k] + K2 v[k], v = [theta_ref, omega_ref].
Estimator (current form): x^[k] = x-[k] + M (y[k] - C x-[k]), x-[k+1] = Phi x^[k] + Gamma u[k].
"""
from __future__ import annotations

import dataclasses

import numpy as np
import scipy.linalg as sla

from gmrt_common.axis_params import AxisParams
from gmrt_lqg.checks import DesignError, as_matrix, check_detectable, check_pd, check_psd, check_stabilisable
from gmrt_lqg.design_model import MEASURED, STATE_LABELS, DesignModel, design_model
from gmrt_lqg.estimator import estimator_weights
from gmrt_lqg.regulator import lq_regulator
from gmrt_lqg.riccati import RiccatiSolution, dare
from gmrt_lqg.tracker import AR, CR, tracker_design, tracker_weights

__all__ = ['zoh', 'sampled_cost', 'sampled_noise', 'DiscreteDesign', 'discrete_design', 'kalman_gain_discrete']


def _substeps(A: np.ndarray, T: float) -> int:
    nrm = np.linalg.norm(A, 1) * T
    return max(0, int(np.ceil(np.log2(max(nrm, 1e-300)))) + 1)


def zoh(A: np.ndarray, B: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """(Phi, Gamma) of x' = A x + B u with u held over T."""
    n, m = B.shape
    E = sla.expm(np.block([[A, B], [np.zeros((m, n + m))]]) * T)
    return E[:n, :n], E[:n, n:]


def _gramian_doubling(F: np.ndarray, W: np.ndarray, T: float, transpose: bool) -> np.ndarray:
    """int_0^T e^{F's} W e^{Fs} ds (transpose=True) or int_0^T e^{Fs} W e^{F's} ds, by doubling."""
    k = _substeps(F, T)
    h = T / 2 ** k
    n = F.shape[0]
    G = F.T if transpose else F
    # Van Loan on the short interval: expm([[-G, W], [0, G']] h) = [[., E12], [0, E22]], X = E22' E12
    M = np.block([[-G, W], [np.zeros((n, n)), G.T]]) * h
    E = sla.expm(M)
    X = E[n:, n:].T @ E[:n, n:]
    Ph = sla.expm(F * h)
    for _ in range(k):
        X = X + (Ph.T @ X @ Ph if transpose else Ph @ X @ Ph.T)
        Ph = Ph @ Ph
    return 0.5 * (X + X.T)


def sampled_cost(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, T: float
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Qd, Sd, Rd): the integral of x'Qx + u'Ru over one hold interval, in x[k], u[k]."""
    n, m = B.shape
    F = np.block([[A, B], [np.zeros((m, n + m))]])
    W = sla.block_diag(Q, R)
    Wd = _gramian_doubling(F, W, T, transpose=True)
    return Wd[:n, :n], Wd[:n, n:], Wd[n:, n:]


def sampled_noise(A: np.ndarray, Qc: np.ndarray, T: float) -> np.ndarray:
    """Covariance of the state noise accumulated over T from white noise of intensity Qc."""
    return _gramian_doubling(A, Qc, T, transpose=False)


def kalman_gain_discrete(Phi: np.ndarray, C: np.ndarray, Qn: np.ndarray, Rn: np.ndarray, T: float,
                         label: str = 'discrete estimator') -> tuple[np.ndarray, RiccatiSolution]:
    """Current-estimator gain M = P C' (C P C' + Rn)^-1 (P: a priori covariance), checked."""
    n = Phi.shape[0]
    Qn = check_psd('Qn (sampled lqg.estimator_Q)', as_matrix('Qn', Qn, (n, n)), STATE_LABELS)
    Rn = check_pd('Rn (sampled lqg.estimator_R)', as_matrix('Rn', Rn, (C.shape[0], C.shape[0])), MEASURED)
    check_detectable(f'{label}: (Phi, C)', Phi, C, STATE_LABELS, continuous=False, dt=T)
    check_stabilisable(f'{label}: (Phi, Qn)', Phi, Qn, STATE_LABELS, continuous=False, dt=T)
    sol = dare(Phi.T, C.T, Qn, Rn, label=label)
    P = sol.P
    M = P @ C.T @ np.linalg.inv(C @ P @ C.T + Rn)
    return M, sol


@dataclasses.dataclass(frozen=True)
class DiscreteDesign:
    """The sampled LQG tracker at period T (s).

    Phi, Gamma, Gw (wind torque), C: the ZOH design model; Ard: reference model;
    K1 (1x10), Ki (1x1, zero without integral action), K2 (1x2): u = K1 x^ + Ki xi + K2 v;
    M (10x3): current-estimator gain; estimator designed on `estimator_model`.
    """

    T: float
    Phi: np.ndarray
    Gamma: np.ndarray
    Gw: np.ndarray
    C: np.ndarray
    Ard: np.ndarray
    K1: np.ndarray
    Ki: np.ndarray
    K2: np.ndarray
    M: np.ndarray
    integral: bool
    estimator_model: str
    regulator: RiccatiSolution
    filter: RiccatiSolution
    model: DesignModel
    u_max: float

    @property
    def rate(self) -> float:
        return 1.0 / self.T


def discrete_design(p: AxisParams, rate: float | None = None, integral: bool | None = None) -> DiscreteDesign:
    """Design at `rate` Hz (default lqg.rate) with/without integral action (default lqg.integral_action)."""
    rate = p.lqg.rate if rate is None else float(rate)
    integral = p.lqg.integral_action if integral is None else bool(integral)
    if not rate > 0:
        raise DesignError(f'lqg.rate is {rate}: the controller needs a positive sample rate (Hz)')
    T = 1.0 / rate
    m = design_model(p)
    n = m.n
    Q, R, L = tracker_weights(p, m)
    Phi, GG = zoh(m.A, np.hstack([m.B, m.Bw]), T)
    Gamma, Gw = GG[:, :1], GG[:, 1:]
    Ard = sla.expm(AR * T)
    # sampled cost of (x, v) with the tracker's Q_TR (eq 3.44)
    A12 = sla.block_diag(m.A, AR)
    B12 = np.vstack([m.B, np.zeros((2, 1))])
    QTR = np.block([[Q, -Q @ L @ CR], [-CR.T @ L.T @ Q, CR.T @ L.T @ Q @ L @ CR]])
    Qd, Sd, Rd = sampled_cost(A12, B12, QTR, R, T)
    nz = n + (1 if integral else 0)
    Pz = np.zeros((nz, nz))
    Pz[:n, :n] = Phi
    Gz = np.vstack([Gamma, np.zeros((nz - n, 1))])
    F12 = np.zeros((nz, 2))
    Qz = np.zeros((nz, nz))
    Qz[:n, :n] = Qd[:n, :n]
    Sz = np.zeros((nz, 1))
    Sz[:n] = Sd[:n]
    Qz12 = np.zeros((nz, 2))
    Qz12[:n] = Qd[:n, n:]
    labels = list(STATE_LABELS)
    if integral:
        if p.lqg.integral_Q <= 0:
            raise DesignError(f'Qi (lqg.integral_Q) is {p.lqg.integral_Q:g} with lqg.integral_action true: the '
                              f'integral state would not be weighted (not detectable); give lqg.integral_Q > 0')
        Pz[n, :n] = T * m.C_theta[0]
        Pz[n, n] = 1.0
        F12[n] = -T * CR[0]
        Qz[n, n] = p.lqg.integral_Q * T
        labels.append('xi (integral of theta_c - theta_ref)')
    reg = lq_regulator(Pz, Gz, Qz, Rd, S=Sz, dt=T, q_name='Qd (sampled tracker Q from lqg.tracker_Q1/Q2'
                       + (', lqg.integral_Q' if integral else '') + ')', r_name='Rd (sampled lqg.tracker_R)',
                       labels=labels, label=f'discrete LQ tracker at {rate:g} Hz')
    P11, K = reg.P, reg.K
    W = Rd + Gz.T @ P11 @ Gz
    Acl = Pz - Gz @ K
    S2 = Sd[n:].T                                # 1x2 cross term of v and u
    C0 = Acl.T @ P11 @ F12 - K.T @ S2 + Qz12
    # Stein equation P12 = Acl' P12 Ard + C0
    Mk = np.eye(nz * 2) - np.kron(Ard.T, Acl.T)
    P12 = np.linalg.solve(Mk, C0.reshape(-1, order='F')).reshape((nz, 2), order='F')
    K2 = -np.linalg.solve(W, Gz.T @ P11 @ F12 + Gz.T @ P12 @ Ard + S2)
    K1 = -K[:, :n]
    Ki = -K[:, n:] if integral else np.zeros((1, 1))
    # estimator on the plant or, as the third program, on the tracker's closed loop
    Qe, Re = estimator_weights(p, m)
    if p.lqg.estimator_model == 'closed_loop':
        Af = m.A + m.B @ tracker_design(p).K1
        Phi_f = sla.expm(Af * T)
    else:
        Af, Phi_f = m.A, Phi
    Qn = sampled_noise(Af, Qe, T)
    Mf, fsol = kalman_gain_discrete(Phi_f, m.C, Qn, Re / T, T, label=f'discrete estimator at {rate:g} Hz')
    return DiscreteDesign(T, Phi, Gamma, Gw, m.C, Ard, K1, Ki, K2, Mf, integral, p.lqg.estimator_model,
                          reg, fsol, m, p.position_loop.dac_range)
