"""Grey-box estimation of one antenna's physical parameters from one recording.

The parameters that vary between antennas (seed section 2.4): J_uc, K_ad,
K_gp, the motor's Coulomb friction T_c (stiction T_s moved with it), R_m,
K_t and the current-loop gain (forward_gain, also reported as the loop's
bandwidth). They are fitted jointly as log factors on the configured values
by bounded least squares (scipy ``least_squares``, forward differences) on
the doctor's noise-weighted residuals of the nonlinear closed loop (training
blocks; :mod:`.doctor_engine`). Reported:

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

    def as_json(self) -> dict:
        return {'params': {n: {'value': self.values[n], 'sd': self.sd[n], 'configured': self.configured[n],
                               'unit': PARAMS[n][1], 'key': PARAMS[n][0]} for n in self.names},
                'correlation': {'names': self.names, 'matrix': np.round(self.corr, 4).tolist()},
                'fit_percent': self.fit_pct, 'fit_percent_nominal': self.fit_pct_nominal, 'resid': self.resid,
                'cost': self.cost, 'cost_nominal': self.cost_nominal, 'tau_samples': self.tau,
                'simulations': self.runs, 'current_loop_bandwidth_hz': self.bandwidth_hz, 'notes': self.notes}


def estimate(rec, p: AxisParams, names=DEFAULT, max_nfev: int = 12, progress=None) -> GreyBoxResult:
    """Fit `names` (see PARAMS) on `rec` starting from `p`."""
    bad = [n for n in names if n not in PARAMS]
    if bad:
        raise ValueError(f"unknown parameter(s) {', '.join(bad)}; choose from {', '.join(PARAMS)}")
    eng = Engine(rec, p)
    p0 = eng.p0
    names = list(names)
    if 'T_c' in names and not p0.effects.coulomb_friction.enabled:
        p0 = replace(p0, {'effects.coulomb_friction.enabled': True})
    k = len(names)
    tick = progress or (lambda f: None)
    memo: dict = {}

    def run(z):
        key = tuple(np.round(z, 10))
        if key not in memo:
            try:
                q = apply(p0, names, z)
                pred = eng.predict(q)
                rho = eng.rho(pred)
                memo[key] = (pred, rho, eng.residuals(pred, 'train', rho), q)
            except (ParamError, ValueError):
                memo[key] = (None, None, None, None)
        return memo[key]

    n_train = eng.residuals(eng.nominal, 'train').size

    def f(z):
        r = run(z)[2]
        tick(min(len(memo) / ((max_nfev + 1) * (k + 1)), 0.99))
        return r if r is not None else np.full(n_train, 1e3)

    z0 = np.zeros(k)
    sol = scipy.optimize.least_squares(f, z0, bounds=(-BOUND, BOUND), method='trf', diff_step=2e-3,
                                       max_nfev=max_nfev, xtol=1e-4, ftol=1e-6, x_scale=0.1)
    z = sol.x
    pred, rho, r, q = run(z)
    J = sol.jac
    cost = float(r @ r)
    cost0 = float(f(z0) @ f(z0))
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
                         eng.runs, bw, notes)
