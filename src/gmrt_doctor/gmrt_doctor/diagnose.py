"""The doctor's pipeline: recording + model -> located mismatch, ranked hypotheses, verdict."""
from __future__ import annotations

import dataclasses
import time

from gmrt_common.axis_params import AxisParams

from .effects import Candidate, library
from .fit import FitResult, fit_candidate
from .locate import locate, noise_floors
from .objective import Objective, Split
from .recording import Recording, RecordingError
from .replay import Prediction, Replayer, SimCache, resolve
from .score import Hypothesis, rank

__all__ = ['Diagnosis', 'diagnose']


@dataclasses.dataclass
class Diagnosis:
    verdict: str
    located: dict
    hypotheses: list[Hypothesis]
    recording: Recording
    config: AxisParams               # the user's parameter set, as loaded
    nominal: Prediction
    sigma: dict
    objective: Objective
    plot: dict
    notes: list[str]
    seconds: float
    n_sims: int

    @property
    def best(self) -> Hypothesis | None:
        for h in self.hypotheses:
            if h.effect == self.verdict:
                return h
        return None

    def as_json(self) -> dict:
        best = self.best
        return {'verdict': self.verdict, 'located': self.located,
                'hypotheses': [h.as_json() for h in self.hypotheses],
                'indistinguishable_from': list(best.indistinguishable) if best is not None else [],
                'replay': self.notes, 'seconds': self.seconds, 'simulations': self.n_sims}


def _check_compatible(rec: Recording, p: AxisParams) -> None:
    if rec.kind == 'motor_velocity_step' and p.sim.load != 'motor_only':
        raise RecordingError('the recording is a motor-only velocity step (no antenna) but the model has '
                             "sim.load = antenna; use a motor-test config such as config/seed/motor_test.yaml")


def diagnose(rec: Recording, config: AxisParams, progress=None,
             candidates: list[Candidate] | None = None, jobs: int = 1) -> Diagnosis:
    """Run the doctor on a validated recording with the user's parameter set `config`.

    `progress(fraction, note)` is called along the way; `jobs` > 1 fits the
    candidates in that many forked worker processes.
    """
    t0 = time.monotonic()
    tick = progress or (lambda frac, note='': None)
    rec.validate()
    _check_compatible(rec, config)
    notes = []
    if config.sim.load == 'motor_only' and rec.encoder is not None:
        # the bench motor has no axis encoder: the model's "encoder" would read the motor shaft
        rec = dataclasses.replace(rec, encoder=None)
        notes.append('encoder readings ignored: the model is the motor alone (sim.load = motor_only), '
                     'which has no axis encoder')
    p = resolve(config)
    cache = SimCache()
    rp = Replayer(rec, p, cache)
    tick(0.0, 'replaying the nominal model')
    nominal = rp.run(p)
    sigma = noise_floors(rec, nominal)
    split = Split(rec)
    obj = Objective(rec, sigma, split)
    if rec.loop == 'position':
        rp.fit_theta0(p, lambda pred: obj.cost(pred, 'train'))
        nominal = rp.run(p)
        sigma = noise_floors(rec, nominal)
        obj = Objective(rec, sigma, split)
    located, plot = locate(rec, nominal, sigma, obj)
    tick(0.05, 'located')
    cands = library() if candidates is None else candidates
    fits: list[FitResult] = []
    if jobs > 1 and len(cands) > 1 and _can_fork():
        fits = _fit_parallel(cands, p, rp, obj, nominal, jobs, tick)
    else:
        share = 0.9 / max(len(cands), 1)
        for i, c in enumerate(cands):
            base = 0.05 + i * share

            def sub(frac, base=base, name=c.name):
                tick(base + share * min(max(frac, 0.0), 1.0), name)

            fits.append(fit_candidate(c, p, rp, obj, nominal, progress=sub))
    tick(0.95, 'scoring')
    hyps, verdict = rank(fits, nominal, obj, located)
    tick(1.0, 'done')
    n_sims = cache.runs + sum(f.n_sims for f in fits if getattr(f, '_remote', False))
    return Diagnosis(verdict=verdict, located=located, hypotheses=hyps, recording=rec, config=config,
                     nominal=nominal, sigma=sigma, objective=obj, plot=plot, notes=notes + list(rp.notes),
                     seconds=time.monotonic() - t0, n_sims=n_sims)


# ------------------------------------------------------------------ parallel fits
#: the work of one diagnosis, inherited by forked workers (never pickled)
_WORK: dict = {}
#: rough relative cost per candidate, to hand the longest out first
_COST = {'inertia': 5, 'stiffness': 5, 'coulomb_friction': 4, 'backlash': 4, 'delay': 3, 'motor_resistance': 3,
         'torque_constant': 3, 'current_loop_bandwidth': 3, 'current_saturation': 2, 'quantization': 2}


def _can_fork() -> bool:
    import multiprocessing as mp
    return 'fork' in mp.get_all_start_methods()


def _fit_one(i: int):
    from .threads import single_threaded_blas
    single_threaded_blas()
    w = _WORK
    c = w['cands'][i]
    f = fit_candidate(c, w['p'], w['rp'], w['obj'], w['nominal'])
    f._remote = True
    return i, f


def _fit_parallel(cands, p, rp, obj, nominal, jobs, tick):
    import multiprocessing as mp
    _WORK.update(cands=cands, p=p, rp=rp, obj=obj, nominal=nominal)
    order = sorted(range(len(cands)), key=lambda i: -_COST.get(cands[i].name, 1))
    out: list = [None] * len(cands)
    try:
        with mp.get_context('fork').Pool(min(jobs, len(cands))) as pool:
            for k, (i, f) in enumerate(pool.imap_unordered(_fit_one, order)):
                out[i] = f
                tick(0.05 + 0.9 * (k + 1) / len(cands), f.name)
    finally:
        _WORK.clear()
    return out
