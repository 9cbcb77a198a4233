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
        return {'verdict': self.verdict, 'located': self.located,
                'hypotheses': [h.as_json() for h in self.hypotheses],
                'replay': self.notes, 'seconds': self.seconds, 'simulations': self.n_sims}


def _check_compatible(rec: Recording, p: AxisParams) -> None:
    if rec.kind == 'motor_velocity_step' and p.sim.load != 'motor_only':
        raise RecordingError('the recording is a motor-only velocity step (no antenna) but the model has '
                             "sim.load = antenna; use a motor-test config such as config/seed/motor_test.yaml")


def diagnose(rec: Recording, config: AxisParams, progress=None,
             candidates: list[Candidate] | None = None) -> Diagnosis:
    """Run the doctor on a validated recording with the user's parameter set `config`.

    `progress(fraction, note)` is called along the way.
    """
    t0 = time.monotonic()
    tick = progress or (lambda frac, note='': None)
    rec.validate()
    _check_compatible(rec, config)
    p = resolve(config)
    cache = SimCache()
    rp = Replayer(rec, p, cache)
    tick(0.0, 'replaying the nominal model')
    nominal = rp.run(p)
    sigma = noise_floors(rec, nominal)
    split = Split(rec)
    obj = Objective(rec, sigma, split)
    located, plot = locate(rec, nominal, sigma, obj)
    tick(0.05, 'located')
    cands = library() if candidates is None else candidates
    fits: list[FitResult] = []
    share = 0.9 / max(len(cands), 1)
    for i, c in enumerate(cands):
        base = 0.05 + i * share

        def sub(frac, base=base, name=c.name):
            tick(base + share * min(max(frac, 0.0), 1.0), name)

        fits.append(fit_candidate(c, p, rp, obj, nominal, progress=sub))
    tick(0.95, 'scoring')
    hyps, verdict = rank(fits, nominal, obj, located)
    tick(1.0, 'done')
    return Diagnosis(verdict=verdict, located=located, hypotheses=hyps, recording=rec, config=config,
                     nominal=nominal, sigma=sigma, objective=obj, plot=plot, notes=list(rp.notes),
                     seconds=time.monotonic() - t0, n_sims=cache.runs)
