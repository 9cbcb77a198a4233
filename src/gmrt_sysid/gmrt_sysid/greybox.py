"""Grey-box estimation of one antenna's physical parameters from one recording.

The parameters that vary between antennas (seed section 2.4): J_uc, K_ad,
K_gp, the motor's Coulomb friction T_c (stiction T_s moved with it), R_m,
K_t and the current-loop gain (forward_gain, also reported as the loop's
bandwidth). They are fitted jointly
as log factors on the configured values by trust-region least squares
(scipy ``least_squares``) on the doctor's noise-weighted residuals of the
nonlinear closed loop (training blocks; :mod:`.doctor_engine`, every
parameter set simulated exactly). The search runs in the valley's axes: the
SVD of the sensitivities at the start rotates and scales the log factors so
that the poorly determined combination (for J_uc and K_ad: both moving the
anti-resonance together) is searched as easily as the well determined one;
further starts along that axis check that the minimum is the only one.
Reported:

* values with 1-sigma uncertainties and their correlation matrix, from the
  Gauss-Newton covariance ``s^2 tau (J'J)^-1`` (tau the residual's
  integrated autocorrelation time: the samples are not independent);
* MATLAB's ``compare`` fit per signal, ``100 (1 - ||y - y_hat|| / ||y - mean y||)`` %,
  on the held-out blocks;
* a whiteness test of the residuals as MATLAB's ``resid``: the normalised
  autocorrelation at lags 1..25 against the 99 % band +-2.58 / sqrt(N),
  and the cross-correlation with the test input at lags -25..25.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import scipy.optimize

from gmrt_common.axis_params import AxisParams
from gmrt_common.params import ParamError, replace

from .doctor_engine import Engine

__all__ = ['PARAMS', 'GreyBoxResult', 'estimate', 'fit_percent', 'whiteness']

#: name -> (config key, unit)
PARAMS = {
    'J_uc': ('mechanics.J_uc', 'kg m^2'),
    'K_ad': ('mechanics.K_ad', 'N m/rad'),
    'K_gp': ('mechanics.K_gp', 'N m/rad'),
    'J_c': ('mechanics.J_c', 'kg m^2'),
    'T_c': ('effects.coulomb_friction.T_c', 'N m'),
    'R_m': ('motor.R_m', 'ohm'),
    'K_t': ('motor.K_t', 'N m/A'),
    'forward_gain': ('current_loop.forward_gain', '1'),
}
DEFAULT = ('J_uc', 'K_ad', 'K_gp', 'T_c', 'R_m', 'K_t', 'forward_gain')
BOUND = math.log(4.0)          # factors within 1/4 .. 4 of the configured values


def _get(p: AxisParams, key: str) -> float:
    obj = p
    for part in key.split('.'):
        obj = getattr(obj, part)
    return float(obj)


def apply(p: AxisParams, names, logf) -> AxisParams:
    ch = {}
    for n, z in zip(names, logf):
        key = PARAMS[n][0]
        v = _get(p, key) * math.exp(float(z))
        ch[key] = v
        if n == 'T_c':        # stiction keeps its margin over sliding friction
            ch['effects.coulomb_friction.T_s'] = _get(p, 'effects.coulomb_friction.T_s') * math.exp(float(z))
            ch['effects.coulomb_friction.enabled'] = True
    return replace(p, ch)


def fit_percent(y: np.ndarray, yhat: np.ndarray) -> float:
    """MATLAB compare's NRMSE fit (%)."""
    d = np.linalg.norm(y - np.mean(y))
    return float(100.0 * (1.0 - np.linalg.norm(y - yhat) / d)) if d > 0 else float('nan')


def whiteness(e: np.ndarray, u: np.ndarray | None = None, lags: int = 25) -> dict:
    """MATLAB resid's tests: autocorrelation of e (lags 1..`lags`) and cross-correlation with u."""
    e = np.asarray(e, float) - np.mean(e)
    n = e.size
    band = 2.58 / math.sqrt(n)
    r0 = float(e @ e)
    ac = np.array([float(e[:-k] @ e[k:]) / r0 for k in range(1, lags + 1)])
    out = {'band_99': band, 'autocorr': ac.tolist(), 'autocorr_outside': int(np.sum(np.abs(ac) > band)),
           'autocorr_max': float(np.max(np.abs(ac))), 'white': bool(np.all(np.abs(ac) <= band))}
    if u is not None:
        u = np.asarray(u, float) - np.mean(u)
        den = math.sqrt(r0 * float(u @ u))
        xc = []
        for k in range(-lags, lags + 1):
            xc.append(float(e[k:] @ u[:n - k]) / den if k >= 0 else float(e[:n + k] @ u[-k:]) / den)
        xc = np.array(xc)
        out.update(crosscorr_outside=int(np.sum(np.abs(xc) > band)), crosscorr_max=float(np.max(np.abs(xc))),
                   independent=bool(np.all(np.abs(xc) <= band)))
    return out


@dataclasses.dataclass
class GreyBoxResult:
    names: list[str]
    values: dict                 # physical, fitted
    configured: dict
    sd: dict                     # 1 sigma, physical
    corr: np.ndarray
    p_fit: AxisParams
    fit_pct: dict                # signal -> % (held-out blocks)
    fit_pct_nominal: dict
    resid: dict                  # signal -> whiteness test
    cost: float
    cost_nominal: float
    tau: float
    runs: int
    bandwidth_hz: float | None
    notes: list
    starts: list = dataclasses.field(default_factory=list)     # every start: cost, factors, evaluations
    axes: list = dataclasses.field(default_factory=list)       # principal axes of the covariance, best first

    def as_json(self) -> dict:
        return {'params': {n: {'value': self.values[n], 'sd': self.sd[n], 'configured': self.configured[n],
                               'unit': PARAMS[n][1], 'key': PARAMS[n][0]} for n in self.names},
                'correlation': {'names': self.names, 'matrix': np.round(self.corr, 4).tolist()},
                'fit_percent': self.fit_pct, 'fit_percent_nominal': self.fit_pct_nominal, 'resid': self.resid,
                'cost': self.cost, 'cost_nominal': self.cost_nominal, 'tau_samples': self.tau,
                'simulations': self.runs, 'current_loop_bandwidth_hz': self.bandwidth_hz, 'notes': self.notes,
                'starts': self.starts, 'principal_axes': self.axes}


def _steps(z: np.ndarray) -> np.ndarray:
    """Penalty residuals for log factors beyond +-BOUND (the search is unbounded in the valley's axes)."""
    return 1e4 * np.clip(np.abs(z) - BOUND, 0.0, None)


def estimate(rec, p: AxisParams, names=DEFAULT, max_nfev: int = 30, restarts: int = 2, progress=None,
             step: float = 2e-3) -> GreyBoxResult:
    """Fit `names` (see PARAMS) on `rec` starting from `p`.

    The search (module doc): the Jacobian at the start gives the valley's axes (SVD of the
    noise-weighted sensitivities); the trust-region least squares runs in those axes scaled by
    their singular values, so a step along the poorly determined combination is as cheap as
    one along the well determined one. `restarts` further starts lie 0.2 (log) either side
    along the least determined axis; the lowest cost wins and the others are reported.
    Derivatives are forward differences of `step` in the log factors (simulations are exact:
    see :mod:`.doctor_engine`). `max_nfev`: least-squares evaluations per start.
    """
    bad = [n for n in names if n not in PARAMS]
    if bad:
        raise ValueError(f"unknown parameter(s) {', '.join(bad)}; choose from {', '.join(PARAMS)}")
    names = list(names)
    if len(set(names)) != len(names) or not names:
        raise ValueError(f'--params needs distinct names from {", ".join(PARAMS)}')
    if max_nfev < 1 or restarts < 0:
        raise ValueError(f'--iterations {max_nfev} / --restarts {restarts}: need at least 1 iteration and 0 restarts')
    eng = Engine(rec, p)
    p0 = eng.p0
    if 'T_c' in names and not p0.effects.coulomb_friction.enabled:
        p0 = replace(p0, {'effects.coulomb_friction.enabled': True})
    k = len(names)
    tick = progress or (lambda f: None)
    budget = (k + 1) + (1 + restarts) * max_nfev * (k + 1) + k
    memo: dict = {}

    def run(z):
        key = tuple(np.round(np.asarray(z, float), 12))
        if key not in memo:
            zc = np.clip(np.asarray(z, float), -BOUND, BOUND)
            try:
                q = apply(p0, names, zc)
                pred = eng.predict(q)
                rho = eng.rho(pred)
                memo[key] = (pred, rho, eng.residuals(pred, 'train', rho), q)
            except (ParamError, ValueError):
                memo[key] = (None, None, None, None)
            tick(min(len(memo) / budget, 0.99))
        return memo[key]

    n_train = eng.residuals(eng.nominal, 'train').size

    def f(z):
        r = run(z)[2]
        return np.concatenate([r if r is not None else np.full(n_train, 1e3), _steps(z)])

    def jac(z):
        r0 = f(z)
        J = np.empty((r0.size, k))
        for i in range(k):
            e = np.zeros(k)
            e[i] = step
            J[:, i] = (f(z + e) - r0) / step
        return J

    z0 = np.zeros(k)
    J0 = jac(z0)
    _, S, Vt = np.linalg.svd(J0, full_matrices=False)
    S = np.maximum(S, S[0] * 1e-8 + 1e-300)
    T = Vt.T / S                     # z = T w: the valley's axes, unit cost curvature each
    starts = [np.zeros(k)]
    for j in range(restarts):
        sgn = 1.0 if j % 2 == 0 else -1.0
        starts.append(S * (Vt @ (sgn * 0.2 * (1 + j // 2) * Vt[-1])))
    tried = []
    for w0 in starts:
        sol = scipy.optimize.least_squares(lambda w: f(T @ w), w0, jac=lambda w: jac(T @ w) @ T, method='trf',
                                           x_scale=1.0, max_nfev=max_nfev, xtol=1e-9, ftol=1e-7, gtol=1e-10)
        zs = T @ sol.x
        tried.append((float(2 * sol.cost), zs, int(sol.nfev), sol.status))
    tried.sort(key=lambda x: x[0])
    z = np.clip(tried[0][1], -BOUND, BOUND)
    pred, rho, r, q = run(z)
    J = jac(z)[:n_train]
    cost = float(r @ r)
    cost0 = float(f(z0)[:n_train] @ f(z0)[:n_train])
    tau = eng.corr_time(rho)
    s2 = cost / max(r.size - k, 1)
    try:
        cov = s2 * tau * np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        cov = np.full((k, k), np.inf)
    sdz = np.sqrt(np.clip(np.diag(cov), 0, None))
    with np.errstate(invalid='ignore', divide='ignore'):
        corr = cov / np.outer(sdz, sdz)
    values = {n: _get(q, PARAMS[n][0]) for n in names}
    configured = {n: _get(p, PARAMS[n][0]) for n in names}
    sd = {n: float(values[n] * sdz[i]) for i, n in enumerate(names)}   # log -> physical (first order)
    notes = []
    for i, n in enumerate(names):
        if abs(abs(z[i]) - BOUND) < 1e-3:
            notes.append(f'{n} ended at the bound of its range (x{math.exp(z[i]):.3g}): not determined')
        if sdz[i] > 0.5:
            notes.append(f'{n} is poorly determined by this recording (1 sigma {100 * sdz[i]:.0f} %)')
    for i in range(k):
        for j in range(i + 1, k):
            if abs(corr[i, j]) > 0.9:
                notes.append(f'{names[i]} and {names[j]} are correlated {corr[i, j]:+.2f}: this recording barely '
                             f'tells them apart')
    starts_out = []
    for c, zs, nfev, status in tried:
        far = float(np.max(np.abs(zs - z) / np.maximum(sdz, 1e-12)))
        starts_out.append({'cost': c, 'factors': {n: math.exp(float(v)) for n, v in zip(names, zs)},
                           'evaluations': nfev, 'status': int(status), 'sigmas_from_best': far})
        if far > 3.0 and c < cost + s2 * tau * (k + 3 * math.sqrt(2 * k)):
            notes.append(f'another start ended {far:.1f} sigma away at a cost as good ({c:.6g} vs {cost:.6g}): '
                         'the recording has more than one minimum')
    evals, evecs = np.linalg.eigh(cov)
    axes = [{'sd_log': float(math.sqrt(max(ev, 0.0))),
             'combination': {n: float(v) for n, v in zip(names, vec / np.max(np.abs(vec)))}}
            for ev, vec in sorted(zip(evals, evecs.T), key=lambda x: x[0])]
    fit_pct, fit0, resid = {}, {}, {}
    u = rec.test_input
    for nme in eng.names:
        if nme not in rec.analog:
            continue
        y = eng.recorded(nme)
        m = eng.mask(nme, 'heldout')
        fit_pct[nme] = fit_percent(y[m], pred.analog[nme][m])
        fit0[nme] = fit_percent(y[m], eng.nominal.analog[nme][m])
        e = y - pred.analog[nme]
        uu = u if (u is not None and u.size == e.size) else None
        resid[nme] = whiteness(e, uu)
    bw = None
    if 'forward_gain' in names:
        from gmrt_velocity_loop.bandwidth import current_loop_bandwidth
        bw = float(current_loop_bandwidth(q))
    return GreyBoxResult(names, values, configured, sd, corr, q, fit_pct, fit0, resid, cost, cost0, tau,
                         eng.runs, bw, notes, starts_out, axes)
