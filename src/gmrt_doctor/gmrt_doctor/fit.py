"""Grey-box fit of one candidate effect on the nonlinear closed loop.

Every evaluation replays the recording through the full hybrid simulator
with the candidate's parameters (friction stick-slip, clamps, backlash,
delay and quantization as the simulator has them), and compares on the
training blocks (:class:`.objective.Objective`).

Search, by the shape of the cost:

* ``ls``: a coarse grid over the plausible range (the costs of backlash,
  friction, current limits and the mechanical modes are multimodal or flat
  in parts), then bounded least squares (scipy ``least_squares``, trust
  region reflective) from the best grid point, in coordinates normalised to
  [0, 1] (log for scale parameters), forward-difference Jacobian;
* ``zoom``: grid, then a multi-resolution search around the best point,
  each level three times finer (the delay's cost is piecewise constant at the
  0.5 ms step, backlash's is rugged: impacts make it jagged at the arcsec
  scale, so gradients are useless);
* ``grid``: integers (quantization bits), exhaustive.

Uncertainty: the Gauss-Newton covariance s^2 tau (J'J)^-1 at the optimum in
normalised coordinates, s^2 the residual variance per sample, tau the
residual's integrated autocorrelation time (samples are not independent when
the residual is coloured), propagated to the physical parameters with the
Jacobian of the mapping; for the zoom search the curvature of the cost;
for bits the cost step to the neighbouring bit.

Excitation: before fitting, the prediction at every grid point is compared
with the nominal one; when no point of the plausible range moves the
prediction by 25 noise units (sum of squares, a 5 sigma change), the
recording cannot excite the effect and it is not fitted (``not_excited``).
"""
from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import scipy.optimize

from gmrt_common.axis_params import AxisParams
from gmrt_common.params import ParamError

from .effects import Candidate, Quantization
from .objective import Objective
from .replay import Prediction, Replayer

__all__ = ['FitResult', 'fit_candidate', 'probe_candidate', 'predict', 'corr_time', 'EXCITE_MIN']

#: least change of the prediction (sum of (delta / sigma)^2) that counts as excited
EXCITE_MIN = 25.0
FD_STEP = 2e-3          # forward-difference step in normalised coordinates


@dataclasses.dataclass
class FitResult:
    name: str
    status: str                    # 'fitted', 'screened' (coarse grid only), 'probed', 'not_applicable', 'not_excited'
    reason: str = ''
    k: int = 0
    values: dict = dataclasses.field(default_factory=dict)     # internal
    params: dict = dataclasses.field(default_factory=dict)     # physical
    sd: dict = dataclasses.field(default_factory=dict)         # physical, 1 sigma
    units: dict = dataclasses.field(default_factory=dict)
    p_fit: AxisParams | None = None
    pred: Prediction | None = None
    rho: dict | None = None
    cost_train: float = math.nan
    excitation: float = math.nan
    tau: float = 1.0
    identifiable: bool = True
    notes: list[str] = dataclasses.field(default_factory=list)
    grid: list = dataclasses.field(default_factory=list)       # (values, cost_train)
    primary: list = dataclasses.field(default_factory=list)    # physical parameters that carry the claim
    at_nominal: bool = False                                   # the fit found nothing better than the nominal model
    immaterial: str | None = None                              # why the fitted effect is too small to be a finding
    n_sims: int = 0
    seconds: float = 0.0
    key: str = ''                                              # family/form
    form: str = ''
    acts_at: str = ''
    implausible: str | None = None                             # why the fitted hardware cannot exist


def corr_time(rho: dict[str, np.ndarray], names, max_lag: int = 400) -> float:
    """Integrated autocorrelation time (samples) of the residuals, weighted by each signal's power."""
    num = den = 0.0
    for n in names:
        x = rho[n] - np.mean(rho[n])
        if x.size < 16:
            continue
        m = min(max_lag, x.size // 4)
        nfft = 1 << int(math.ceil(math.log2(2 * x.size)))
        F = np.fft.rfft(x, nfft)
        ac = np.fft.irfft(F * np.conj(F), nfft)[:m + 1]
        if ac[0] <= 0:
            continue
        ac = ac / ac[0]
        neg = np.flatnonzero(ac <= 0)
        stop = int(neg[0]) if neg.size else m + 1
        tau = 1.0 + 2.0 * float(np.sum(ac[1:stop]))
        w = float(np.sum(rho[n] ** 2))
        num += w * max(tau, 1.0)
        den += w
    return num / den if den > 0 else 1.0


class _Evaluator:
    """Simulate-and-compare with a memo (the optimiser revisits points)."""

    def __init__(self, cand: Candidate, p: AxisParams, rp: Replayer, obj: Objective, params):
        self.cand, self.p, self.rp, self.obj, self.params = cand, p, rp, obj, params
        self.memo: dict = {}
        self.n = 0

    def key(self, v: dict):
        return tuple(round(float(v[q.name]), 12) for q in self.params)

    def __call__(self, v: dict):
        k = self.key(v)
        hit = self.memo.get(k)
        if hit is not None:
            return hit
        full = dict(self.cand.nominal(self.p))
        full.update(v)
        full = {**full, **{q.name: full[q.name] for q in self.params}}
        try:
            q = self.cand.apply(self.p, full)
            extras = self.cand.inputs(self.p, full)
        except (ParamError, ValueError):
            out = (None, None, math.inf, None)
            self.memo[k] = out
            return out
        try:
            pred = predict(self.rp, self.cand, q, full, extras)
        except (ValueError, FloatingPointError, OverflowError, ZeroDivisionError):
            pred = None              # the model with these values diverges (an unstable loop): no fit there
        self.n += 1
        if pred is None or not all(np.all(np.isfinite(y)) for y in pred.analog.values()):
            out = (None, None, math.inf, None)
            self.memo[k] = out
            return out
        rho = self.obj.rho(pred)
        c = self.obj.cost(pred, 'train', rho)
        out = (pred, rho, c, q)
        self.memo[k] = out
        return out


def predict(rp: Replayer, cand: Candidate, q: AxisParams, values: dict, extras: dict | None = None) -> Prediction:
    """The replay of model `q` (the candidate applied) as the DAQ reads it (the candidate's `measure`)."""
    pred = rp.run(q, extras=extras or None)
    analog = cand.measure(pred.analog, values)
    if analog is pred.analog:
        return pred
    ys = cand.measure({n: y for n, (_, y) in pred.fine.items()}, values)
    fine = {n: (pred.fine[n][0], np.asarray(ys[n], dtype=np.float32)) for n in pred.fine}
    return dataclasses.replace(pred, analog=analog, fine=fine)


def _excitation(obj: Objective, a: Prediction, b: Prediction) -> float:
    """Sum over all samples of ((prediction a - prediction b) / sigma)^2."""
    tot = 0.0
    for n in obj.names:
        if n == 'encoder':
            d = (obj.encoder(a) - obj.encoder(b))
        elif n == 'demand':
            d = a.demand - b.demand
        else:
            d = a.analog[n] - b.analog[n]
        tot += float(np.sum((d / obj.sigma[n]) ** 2))
    return tot


def _start(cand: Candidate, p: AxisParams, rec) -> tuple[tuple, dict, FitResult]:
    params = cand.params_for(rec)
    res = FitResult(cand.name, 'fitted', k=len(params), units=cand.units())
    res.key, res.form, res.acts_at = cand.key, cand.form, cand.acts_at
    nominal_v = {q.name: cand.nominal(p)[q.name] for q in params}
    nominal_v = {q.name: (q.clip(v) if q.scale != 'int' else v) for q, v in zip(params, nominal_v.values())}
    return params, nominal_v, res


def probe_candidate(cand: Candidate, p: AxisParams, rp: Replayer, obj: Objective, nominal: Prediction,
                    progress=None, start: dict | None = None) -> FitResult:
    """The coarse grid of `cand` (status 'probed'), or why it cannot be fitted ('not_applicable',
    'not_excited'). The grid's costs (training blocks) let the pipeline refine only the forms
    that improve on the base model (``fit_candidate(..., probe=...)``)."""
    t0 = time.monotonic()
    rec = rp.rec
    why = cand.applicable(p, rec)
    if why:
        r = FitResult(cand.name, 'not_applicable', why, units=cand.units())
        r.key, r.form, r.acts_at = cand.key, cand.form, cand.acts_at
        return r
    params, nominal_v, res = _start(cand, p, rec)
    ev = _Evaluator(cand, p, rp, obj, params)
    tick = progress or (lambda frac: None)
    pts = [dict(g) for g in cand.grid(p)]
    if isinstance(cand, Quantization) and len(params) > 1:
        pts = [{**g, 'dac_bits': nominal_v['dac_bits']} for g in pts]
    if start is not None:                       # a joint refit starts where the stages left it
        pts = [dict(start)] + pts
    grid = []
    exc = 0.0
    for i, g in enumerate(pts):
        pred, rho, c, _ = ev(g)
        grid.append((g, c))
        if pred is not None:
            exc = max(exc, _excitation(obj, pred, nominal))
        tick((i + 1) / len(pts))
    res.grid = grid
    res.excitation = exc
    res.status = 'probed'
    if exc < EXCITE_MIN:
        res.status = 'not_excited'
        res.reason = (f'this recording cannot excite {cand.name} ({cand.form}): over its plausible range the '
                      f'prediction moves by {math.sqrt(exc):.2g} noise units (needs {cand.excites})')
        res.identifiable = False
    else:
        gv, gc = min(grid, key=lambda x: x[1])
        res.values = {k: float(v) for k, v in gv.items()}
        res.cost_train = gc
    res.n_sims, res.seconds = ev.n, time.monotonic() - t0
    return res


def fit_candidate(cand: Candidate, p: AxisParams, rp: Replayer, obj: Objective, nominal: Prediction,
                  progress=None, start: dict | None = None, probe: FitResult | None = None) -> FitResult:
    """Fit `cand` to the recording behind `rp` / `obj`; `p` is the (resolved) nominal parameter set and
    `nominal` its prediction (the model the candidate must beat); `start`: an extra starting point;
    `probe`: its coarse grid, already evaluated (:func:`probe_candidate`)."""
    t0 = time.monotonic()
    rec = rp.rec
    tick = progress or (lambda frac: None)
    given = probe is not None
    if probe is None:
        probe = probe_candidate(cand, p, rp, obj, nominal, lambda f: tick(0.5 * f), start)
    if probe.status in ('not_applicable', 'not_excited'):
        return probe
    params, nominal_v, res = _start(cand, p, rec)
    ev = _Evaluator(cand, p, rp, obj, params)
    grid = list(probe.grid)
    res.grid = grid
    res.excitation = probe.excitation
    n_probe = probe.n_sims
    c_nom = obj.cost(nominal, 'train')
    if cand.method == 'grid':
        best_v, best_c = _grid_search(cand, params, ev, grid, nominal_v)
    elif cand.method == 'zoom':
        best_v, best_c = _zoom_search(params[0], ev, grid, nominal_v, c_nom, tick, beam=getattr(cand, 'beam', 1))
    else:
        pz = getattr(cand, 'prezoom', None)
        if pz is not None:
            # a multi-resolution search along the main parameter first: its cost can have
            # plateaus (friction above the available torque: the motor never moves)
            q = next(q_ for q_ in params if q_.name == pz)
            rest = {q_.name: nominal_v[q_.name] if q_.name != pz else None for q_ in params}
            line = [({pz: g[pz]}, c) for g, c in grid if all(g.get(k, v) == v for k, v in rest.items() if k != pz)]

            class _Line:
                def __init__(self, ev):
                    self.ev = ev

                def __call__(self, v):
                    return ev({**{k: v_ for k, v_ in rest.items() if k != pz}, **v})

            zv, zc = _zoom_search(q, _Line(ev), line, {pz: nominal_v[pz]}, c_nom, lambda f: None, levels=3)
            grid = grid + [({**{k: v_ for k, v_ in rest.items() if k != pz}, **zv}, zc)]
        best_v, best_c = _ls_search(params, ev, grid, nominal_v, c_nom, tick)
    if best_c >= c_nom:
        # nothing beats the nominal model: the candidate reduces to it (with its values)
        raw = cand.nominal(p)
        best_v = {q_.name: raw[q_.name] for q_ in params}
        res.notes.append('no point of the search beats the nominal model on the training blocks')
        pred, rho, c, q = nominal, obj.rho(nominal), c_nom, p
        res.at_nominal = True
    else:
        pred, rho, c, q = ev(best_v)
    res.values = {k: float(v) for k, v in best_v.items()}
    res.p_fit, res.pred, res.rho, res.cost_train = q, pred, rho, c
    res.tau = corr_time(rho, [n for n in obj.names if n in rec.analog] or obj.names)
    res.params = cand.report(p, best_v)
    res.params.update(cand.report_run(p, best_v, pred))
    res.primary = cand.primary(p, best_v)
    res.immaterial = cand.material(p, best_v)
    res.implausible = None if res.at_nominal else cand.plausible(p, best_v)
    if res.at_nominal:
        res.sd = {name: math.nan for name in res.params}
    else:
        _uncertainty(cand, params, p, ev, res, obj)
    tick(1.0)
    res.n_sims, res.seconds = ev.n + n_probe, time.monotonic() - t0 + (probe.seconds if given else 0.0)
    return res


# ------------------------------------------------------------------ searches
def _grid_search(cand, params, ev, grid, nominal_v):
    best_v, best_c = None, math.inf
    for g, c in grid:
        if c < best_c:
            best_v, best_c = dict(g), c
    if len(params) > 1:                      # then the DAC bits, given the encoder's
        for b in range(int(params[1].lo), int(params[1].hi) + 1):
            v = {**best_v, 'dac_bits': b}
            _, _, c, _ = ev(v)
            if c < best_c:
                best_v, best_c = v, c
    return best_v, best_c


def _zoom_search(q, ev, grid, nominal_v, c_nom, tick, levels: int = 5, width: int = 3, beam: int = 1):
    """Multi-resolution search for rugged or piecewise-constant 1-D costs: around the best
    `beam` points so far, 2 x `width` new points at a third of the previous spacing, `levels`
    times (in log coordinates for log-scaled parameters)."""
    log = q.scale == 'log'

    def u(x):
        return math.log(x) if log else x

    def x_of(uu):
        return q.clip(math.exp(uu) if log else uu)

    pts = {float(g[q.name]): c for g, c in grid}
    if q.lo <= nominal_v[q.name] <= q.hi and (not log or nominal_v[q.name] > 0):
        pts.setdefault(float(nominal_v[q.name]), c_nom)
    xs = sorted(x for x in pts if (not log or x > 0))
    us = [u(x) for x in xs]
    spacing = float(np.median(np.diff(us))) if len(us) > 1 else 0.1
    floor = 0.5 * 5e-4 if not log else 1e-3        # below the simulator's step / 0.1 %
    for level in range(levels):
        spacing /= 3.0
        if spacing < floor:
            break
        ranked = sorted((x for x in pts if (not log or x > 0)), key=pts.get)
        centres = []
        for x in ranked:                       # the best points, at least two spacings apart
            if all(abs(u(x) - u(c)) > 2 * spacing for c in centres):
                centres.append(x)
            if len(centres) == beam:
                break
        for c in centres:
            for j in [*range(-width, 0), *range(1, width + 1)]:
                x = x_of(u(c) + j * spacing)
                if x not in pts:
                    pts[x] = ev({q.name: x})[2]
        tick(0.5 + 0.5 * (level + 1) / levels)
    best = min(pts, key=pts.get)
    return {q.name: float(best)}, float(pts[best])


def _ls_search(params, ev, grid, nominal_v, c_nom, tick):
    k = len(params)

    def to_z(v):
        return np.array([q.to_z(q.clip(v[q.name])) for q in params])

    def from_z(z):
        return {q.name: q.from_z(zi) for q, zi in zip(params, z)}

    def f(z):
        pred, rho, c, _ = ev(from_z(z))
        if pred is None:
            return np.full(ev.obj.n['train'], 1e6)
        return ev.obj.residuals(pred, 'train', rho)

    def jac(z):
        f0 = f(z)
        J = np.empty((f0.size, k))
        for i in range(k):
            zi = np.array(z, dtype=float)
            step = FD_STEP if zi[i] + FD_STEP <= 1.0 else -FD_STEP
            zi[i] += step
            J[:, i] = (f(zi) - f0) / step
        return J

    starts = sorted([(c, g) for g, c in grid] + [(c_nom, nominal_v)], key=lambda x: x[0])
    best_v, best_c = dict(starts[0][1]), starts[0][0]
    tried = 0
    z_first = None
    for c0, g in starts[:2]:
        z_here = to_z({**nominal_v, **g})
        if tried and (c0 > 1.5 * best_c + 50.0 or np.max(np.abs(z_here - z_first)) < 0.15):
            break                      # a second start only for a comparable, distant basin
        z_first = z_here if z_first is None else z_first
        z0 = np.clip(to_z({**nominal_v, **g}), 1e-6, 1 - 1e-6)
        try:
            r = scipy.optimize.least_squares(f, z0, jac=jac, bounds=(0.0, 1.0), method='trf',
                                             x_scale=1.0, max_nfev=6 + 2 * k, xtol=1e-3, ftol=1e-4)
        except (ValueError, np.linalg.LinAlgError):
            continue
        tried += 1
        v = from_z(r.x)
        c = ev(v)[2]
        if c < best_c:
            best_v, best_c = v, c
        tick(0.5 + 0.25 * tried)
    return best_v, best_c


# ------------------------------------------------------------------ uncertainty
def _uncertainty(cand, params, p, ev, res: FitResult, obj: Objective) -> None:
    n = obj.n['train']
    s2 = res.cost_train / max(n - res.k, 1)
    infl = s2 * res.tau
    v = res.values
    if cand.method == 'grid':
        # cost step to the neighbouring integers
        steps = []
        moved: set = set()
        for q in params:
            for d in (-1, 1):
                w = {**v, q.name: v[q.name] + d}
                if q.lo <= w[q.name] <= q.hi:
                    _, rho_w, c_w, _ = ev(w)
                    steps.append(c_w - res.cost_train)
                    if rho_w is not None and res.rho is not None:
                        moved |= set(obj.moved(rho_w, res.rho))
        if moved and len(moved) < len(obj.names):
            # the bit count moves some signals alone (an encoder outside the loop): the residual the
            # others carry (another effect's, left over) is not the noise of the step to the next count
            names = sorted(moved)
            n_m = sum(int(obj.mask[x]['train'].sum()) for x in names)
            c_m = sum(float(np.sum(res.rho[x][obj.mask[x]['train']] ** 2)) for x in names)
            # (at least the floor: a model-made encoder reading can match to the bit, a residual of 0)
            infl = max(c_m / max(n_m - res.k, 1), 1.0) * corr_time(res.rho, names)
        dmin = min(steps) if steps else math.inf
        res.sd = {name: 0.0 for name in res.params}
        res.notes.append(f'neighbouring bit counts cost {dmin / infl:.3g} noise units more')
        if dmin < 25.0 * infl:
            res.identifiable = False
            res.notes.append('the bit count is not determined by this recording (neighbours fit as well)')
        return
    if cand.method == 'zoom':
        q = params[0]
        x0 = v[q.name]
        d = 0.002 if q.scale != 'log' else 0.01 * x0
        lo_x, hi_x = max(x0 - d, q.lo), min(x0 + d, q.hi)
        c_lo = ev({q.name: lo_x})[2]
        c_hi = ev({q.name: hi_x})[2]
        if hi_x - x0 > 0 and x0 - lo_x > 0:
            curv = 2.0 * ((c_hi - res.cost_train) / (hi_x - x0) + (c_lo - res.cost_train) / (x0 - lo_x)) / (hi_x - lo_x)
        else:
            curv = 2.0 * (max(c_hi, c_lo) - res.cost_train) / d ** 2
        sd = math.sqrt(2.0 * infl / curv) if curv > 0 else math.inf
        res.sd = {q.name: sd}
        _judge(res, {q.name: sd}, {q.name: x0})
        return
    # least squares: Gauss-Newton covariance in normalised coordinates
    z = np.array([q.to_z(q.clip(v[q.name])) for q in params])
    f0 = obj.residuals(res.pred, 'train', res.rho)
    J = np.empty((f0.size, len(params)))
    for i, q in enumerate(params):
        zi = z.copy()
        step = FD_STEP if zi[i] + FD_STEP <= 1.0 else -FD_STEP
        zi[i] += step
        pred, rho, _, _ = ev({**v, q.name: q.from_z(zi[i])})
        J[:, i] = (obj.residuals(pred, 'train', rho) - f0) / step if pred is not None else 0.0
    JtJ = J.T @ J
    try:
        cov_z = infl * np.linalg.inv(JtJ)
    except np.linalg.LinAlgError:
        cov_z = np.full((len(params), len(params)), math.inf)
    if not np.all(np.isfinite(cov_z)) or np.any(np.diag(cov_z) < 0):
        dj = np.diag(JtJ)
        with np.errstate(divide='ignore', over='ignore'):
            cov_z = np.diag(np.where(dj > 1e-200, infl / np.maximum(dj, 1e-200), math.inf))
    # propagate to the physical parameters
    names = list(res.params)
    G = np.zeros((len(names), len(params)))
    for i, q in enumerate(params):
        dz = 1e-3 if z[i] + 1e-3 <= 1.0 else -1e-3
        w = {**v, q.name: q.from_z(z[i] + dz)}
        r2 = cand.report(p, w)
        if any(nm not in r2 for nm in names):      # read off the run: the fitted run's signals, held
            r2 = {**cand.report_run(p, w, res.pred), **r2}
        G[:, i] = [(r2.get(nm, res.params[nm]) - res.params[nm]) / dz for nm in names]
    # an undetermined internal parameter must not contaminate a determined physical one
    # (0 x inf): give it a huge finite variance instead
    cov_z = np.where(np.isfinite(cov_z), cov_z, 0.0) + np.diag(np.where(np.isfinite(np.diag(cov_z)), 0.0, 1e200))
    with np.errstate(invalid='ignore', over='ignore'):
        cov = G @ cov_z @ G.T
        cov = np.where(np.abs(cov) > 1e150, np.inf, cov)
    sd = {nm: float(math.sqrt(cov[i, i])) if np.isfinite(cov[i, i]) and cov[i, i] >= 0 else math.inf
          for i, nm in enumerate(names)}
    res.sd = sd
    _judge(res, sd, res.params)
    # a parameter pinned at a bound of its range is not determined
    for q, zi in zip(params, z):
        if zi <= 1e-3 or zi >= 1 - 1e-3:
            if not (q.scale == 'lin' and q.lo == 0.0 and zi <= 1e-3):   # a zero excess (e.g. stiction = T_c) is a value
                res.notes.append(f'{q.name} ended at the bound of its range')
                if q.name in res.primary or len(params) == 1:
                    res.identifiable = False


def _judge(res: FitResult, sd: dict, vals: dict) -> None:
    """Note poorly determined parameters; the candidate is unidentifiable when a primary one is."""
    bad = []
    for nm, s in sd.items():
        x = vals.get(nm)
        if x is None:
            continue
        if not math.isfinite(s) or (abs(x) > 0 and s > 0.5 * abs(x)):
            bad.append(nm)
    if bad:
        res.notes.append(f"poorly determined from this recording: {', '.join(bad)} "
                         f"(1-sigma uncertainty above half the value)")
        if set(bad) & set(res.primary):
            res.identifiable = False
