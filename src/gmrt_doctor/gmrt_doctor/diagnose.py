"""The doctor's pipeline: recording + model -> located mismatch, effects found, what remains, a verdict.

1. Replay the recording's inputs through the nominal model; estimate the
   nuisances (noise floors, the DAQ's channel skews and edges, the dish's
   start inside its first encoder count); locate the mismatch.
2. Fit every form of every family on the training blocks, score them on the
   held-out blocks against the nominal model, and pick one (:mod:`.score`).
3. Forward selection: with the effects found so far in the model, fit the
   other families on top; add the best while it is claimable and explains a
   material share more (the held-out stopping rule); then refit all the
   effects found jointly.
4. The open set: the final model's residual against the floor, channel by
   channel. The verdict is

   * ``none``: the nominal model's residual is at its noise floor in every
     channel, and no candidate is confirmed beyond what a null recording
     shows (a *small* effect, within every floor but at z >= Z_STRONG on
     the held-out blocks, is named, with ``remainder.small``);
   * ``unexplained``: there is a mismatch, and no effect of the library
     explains enough of it (less than EXPLAINED_MIN of the excess residual);
     what remains is described (where, in which band and regime);
   * otherwise the family of the first effect found; ``effects`` lists every
     effect with its share, and ``remainder`` what is left above the floor.
"""
from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from gmrt_common.axis_params import AxisParams

from .dac import describe as describe_dac, read_dac
from .effects import Candidate, DacResolution, library
from .fit import FitResult, fit_candidate, probe_candidate
from .locate import above_floor, locate, mains_lines, noise_floors
from .objective import Objective, Split
from .recording import Recording, RecordingError
from .replay import Prediction, Replayer, SimCache, resolve
from .score import Z_STRONG, Hypothesis, pick, score_fits
from .stack import Joint

__all__ = ['Diagnosis', 'Effect', 'diagnose', 'EXPLAINED_MIN', 'NEXT_SHARE', 'SIGNAL_SHARE']

#: least share of the nominal model's excess held-out residual the effects must explain for a verdict
EXPLAINED_MIN = 0.5
#: least share of the *remaining* excess held-out residual an added effect must explain (forward
#: selection, which goes on only while a signal stands above its noise floor: a second effect that is
#: small beside a large first one is still a finding when it explains what is left)
NEXT_SHARE = 0.1
#: least share of one signal's remaining excess held-out residual that an added effect moving that
#: signal alone must explain, when it explains less than NEXT_SHARE of all that remains (a large
#: mismatch of another form left in the other channels hides it there)
SIGNAL_SHARE = 0.3
#: forward selection goes on while a signal's mean squared residual (in noise variances) stands above
#: this level (plus 5 sqrt(2/n)): below a mismatch's 1.5, so that a second effect left at 1.2-1.5 times
#: the noise variance behind a first one is still looked for (seed 2 case 6: J_c +30 % behind a 62 ms
#: delay, V_cmd at 1.50); the analog channels of the independent bench's null recordings sit at <= 1.11.
#: A family that moves one signal alone is still tried and judged there only above a mismatch (1.5)
CONTINUE_LEVEL = 1.2
#: least fall of the nominal model's training cost (noise units: twice a log-likelihood) that reads
#: the recorded wind samples as samples of a continuous torque rather than held ones
WIND_MARGIN = 10.0
#: families carried into the next round of forward selection (by their gain in the first round)
NEXT_FAMILIES = 6
#: families that act on one signal alone, tried in every round of forward selection while that signal
#: is above its floor (bench seed 1 case 39: a 15-bit truncating encoder beside a Stribeck friction; the
#: encoder was all that remained, and quantization, which lowered nothing in the first round, was not tried)
_SIGNAL_FAMILIES = {'encoder': ('quantization',)}
#: forms refined after the coarse grids (the rest are screened out): at most, and at least this
#: share of the best grid improvement
REFINE_MAX = 8
REFINE_SHARE = 0.1


@dataclasses.dataclass
class Effect:
    """One effect in the final model."""

    hypothesis: Hypothesis            # as it was picked (its round's fit)
    candidate: Candidate
    values: dict                      # internal values, after the joint refit
    params: dict                      # physical values, after the joint refit
    sd: dict
    share: float                      # share of the nominal model's excess it explains (in selection order)

    @property
    def units(self) -> dict:
        return self.hypothesis.units

    @property
    def explains(self) -> str:
        """How much of the mismatch it explains, in words (of one signal, when it was judged on it)."""
        ev = self.hypothesis.one_signal or {}
        if ev.get('picked'):
            return (f'explains {100 * ev["share"]:.0f} % of what remained in {ev["signal"]} '
                    f'({100 * self.share:.1f} % of the whole mismatch)')
        return f'explains {100 * self.share:.0f} % of the mismatch'

    def as_json(self) -> dict:
        h = self.hypothesis
        return {'effect': h.effect, 'form': h.form, 'acts_at': h.acts_at, 'params': self.params,
                'uncertainty': self.sd, 'units': h.units, 'explained_share': self.share,
                'alternative_forms': h.alternative_forms, 'indistinguishable_from': h.indistinguishable,
                'judged_on': (h.one_signal or {}).get('signal') if (h.one_signal or {}).get('picked') else None,
                'description': self.candidate.doc}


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
    effects: list[Effect] = dataclasses.field(default_factory=list)
    final: FitResult | None = None            # the model with every effect found
    remainder: dict = dataclasses.field(default_factory=dict)
    nuisance: dict = dataclasses.field(default_factory=dict)
    rounds: list = dataclasses.field(default_factory=list)

    @property
    def best(self) -> Hypothesis | None:
        return self.effects[0].hypothesis if self.effects else None

    @property
    def confident(self) -> bool:
        """An effect named, and nothing material left above the floor."""
        return bool(self.effects) and self.verdict not in ('none', 'unexplained') and \
            not self.remainder.get('mismatched_signals')

    def as_json(self) -> dict:
        best = self.best
        return {'verdict': self.verdict,
                'effects': [e.as_json() for e in self.effects],
                'explained_share': self.remainder.get('explained_share', 0.0 if self.verdict != 'none' else 1.0),
                'remainder': self.remainder,
                'located': self.located,
                'hypotheses': [h.as_json() for h in self.hypotheses],
                'rounds': self.rounds,
                'indistinguishable_from': list(best.indistinguishable) if best is not None else [],
                'nuisance': self.nuisance,
                'replay': self.notes, 'seconds': self.seconds, 'simulations': self.n_sims}


def _check_compatible(rec: Recording, p: AxisParams) -> None:
    if rec.kind == 'motor_velocity_step' and p.sim.load != 'motor_only':
        raise RecordingError('the recording is a motor-only velocity step (no antenna) but the model has '
                             "sim.load = antenna; use a motor-test config such as config/seed/motor_test.yaml")


class _Work:
    """What the fits of one round share (inherited by forked workers, never pickled)."""

    def __init__(self, p, rp, obj, base):
        self.p, self.rp, self.obj, self.base = p, rp, obj, base


def diagnose(rec: Recording, config: AxisParams, progress=None,
             candidates: list[Candidate] | None = None, jobs: int = 1, max_effects: int = 3) -> Diagnosis:
    """Run the doctor on a validated recording with the user's parameter set `config`.

    `progress(fraction, note)` is called along the way; `jobs` > 1 fits the
    candidates in that many forked worker processes; `max_effects` bounds the
    forward selection (1: the single best effect only).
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
    split = Split(rec)

    def against_nominal():
        """The nominal replay, the mains lines and noise floors of its residual, the objective."""
        pred = rp.run(p)
        ln = mains_lines(rec, pred)
        sg = noise_floors(rec, pred, ln)
        ob = Objective(rec, sg, split, ln)
        edges = _weigh(ob, rp, p, pred)
        glitches.clear()
        glitches.update(ob.mask_glitches(pred))
        return pred, ln, sg, ob, edges

    glitches: dict = {}

    nominal, lines, sigma, obj, edges = against_nominal()
    if _wind_samples(rp, p, obj, nominal) != 'held':
        nominal, lines, sigma, obj, edges = against_nominal()
    convention = _sample_convention(rp, p, obj, nominal)
    if any(v == 'averaged' for v in convention.values()):
        nominal, lines, sigma, obj, edges = against_nominal()
    if rec.loop == 'position':
        rp.fit_theta0(p, lambda pred: obj.cost(pred, 'train'))
        nominal, lines, sigma, obj, edges = against_nominal()
    nuisance = {'noise_floor': sigma, 'edge_samples': edges, 'sample_convention': dict(rp.convention),
                'mains': {n: {'f_hz': m.f, 'harmonics': list(m.harmonics)} for n, m in lines.items()}}
    if glitches:
        nuisance['glitches_s'] = dict(glitches)
        notes.append('DAQ glitches not compared (one sample off its neighbours by more than '
                     f'{Objective.GLITCH:g} noise floors, the model smooth there): '
                     + '; '.join(f'{n} at {", ".join(f"{x:.4g}" for x in ts[:5])} s'
                                 + (f' and {len(ts) - 5} more' if len(ts) > 5 else '') for n, ts in glitches.items()))
    if rec.wind is not None:
        nuisance['wind_samples'] = rp.wind_samples
    if rec.loop == 'position':
        nuisance['theta0_rad'] = rp.theta0
    located, plot = locate(rec, nominal, sigma, obj)
    tick(0.05, 'located')
    cands = library() if candidates is None else candidates
    excess0 = max(obj.cost(nominal, 'heldout') - obj.n['heldout'], 1e-9)
    share_budget = 0.55 if max_effects > 1 else 0.9

    # ---- round 1: every form against the nominal model
    fits = _fit_all(cands, _Work(p, rp, obj, nominal), jobs,
                    lambda f, note: tick(0.05 + share_budget * f, note))
    hyps, chosen = pick(score_fits(fits, nominal, obj, located, excess0), obj)
    rounds = [{'base': 'nominal', 'picked': chosen.key if chosen else None,
               'ranking': [h.key for h in hyps if h.status == 'fitted'][:8], 'scores': _scores(hyps)}]
    located_any = bool(located.get('mismatched_signals'))
    found: list[tuple[Candidate, dict, Hypothesis]] = []
    if chosen is not None and not located_any:
        why_not = _cand(cands, chosen).no_small_claim
        if chosen.z >= Z_STRONG and why_not:
            chosen.notes.append(f'not claimed as a small effect (z = {chosen.z:.3g}): {why_not}; it needs a '
                                f'signal above its noise floor')
            chosen = None
        elif chosen.z >= Z_STRONG:
            chosen.notes.append(f'small: every signal of the nominal model is within its noise floor, but the '
                                f'held-out blocks confirm it far beyond what a null recording shows '
                                f'(z = {chosen.z:.3g} >= {Z_STRONG:g})')
        else:
            chosen.notes.append('not claimed: no signal of the nominal model stands above its noise floor, '
                                f'so there is no mismatch to explain (a small effect needs z >= {Z_STRONG:g}; '
                                f'z = {chosen.z:.3g})')
            chosen = None
    if chosen is not None:
        found.append((_cand(cands, chosen), dict(chosen.fit.values), chosen))
    current = chosen.fit if chosen is not None else None

    # ---- forward selection: the families carried on are those that fitted (significant or not), then
    # those whose coarse grid lowered the training cost at all (a second effect is often screened out in
    # the first round, beside a first one that dominates), best first
    c_nom = obj.cost(nominal, 'train')
    lowered: dict[str, float] = {}
    for f in fits:
        if f.status in ('fitted', 'screened') and math.isfinite(f.cost_train) and f.cost_train < c_nom:
            lowered[f.name] = max(lowered.get(f.name, 0.0), c_nom - f.cost_train)
    order = [h.effect for h in hyps if h.status == 'fitted' and (h.significant or h.gain >= 0.01)]
    order += sorted((fam for fam in lowered if fam not in order), key=lambda fam: -lowered[fam])
    while found and len(found) < max_effects:
        left, _ = locate(rec, current.pred, sigma, obj)
        still = _above(left, CONTINUE_LEVEL)
        if not still:
            rounds[-1]['stopped'] = (f'every signal is within {CONTINUE_LEVEL:g} times its noise variance with '
                                     f'the effects found so far')
            break
        have = {c.family for c, _, _ in found}
        nxt = [f for f in dict.fromkeys(order) if f not in have][:NEXT_FAMILIES]
        # a DAQ channel's own error (an offset, a scale) needs no simulation: it is tried in every round,
        # whatever its place in the first (there, beside a large first effect, it lowered nothing: bench
        # seed 1 case 43, a -26 mV tacho channel offset under a 151 arcsec backlash)
        # a family that acts on a signal still above its floor alone is tried too (the encoder's count)
        nxt += [f for n in left['mismatched_signals'] for f in _SIGNAL_FAMILIES.get(n, ()) if f not in have]
        stacked = [Joint([c for c, _, _ in found] + [c2], [v for _, v, _ in found] + [{}],
                         [False] * len(found) + [True], rec)
                   for c2 in cands if c2.family not in have and (c2.family in nxt or c2.measurement_only)]
        if not stacked:
            break
        frac0 = 0.05 + share_budget + 0.3 * (len(found) - 1) / max(max_effects - 1, 1)
        fits_k = _fit_all(stacked, _Work(p, rp, obj, current.pred), jobs,
                          lambda f, note: tick(frac0 + 0.3 / max(max_effects - 1, 1) * f, note))
        for f, s in zip(fits_k, stacked):          # a stacked fit is judged as its new member
            f.name, f.form, f.acts_at = s.members[-1].family, s.members[-1].form, s.members[-1].acts_at
            f.key = s.members[-1].key
        hk, ck = pick(score_fits(fits_k, current.pred, obj, located, excess0), obj, exclude=have)
        rounds.append({'base': '+'.join(c.key for c, _, _ in found), 'picked': ck.key if ck else None,
                       'ranking': [h.key for h in hk if h.status == 'fitted'][:8], 'scores': _scores(hk)})
        remaining = max(obj.cost(current.pred, 'heldout') - obj.n['heldout'], 1e-9)
        more = ck.share * excess0 / remaining if ck is not None else 0.0
        rounds[-1]['share_of_remaining'] = more
        if ck is None or more < NEXT_SHARE:
            alone = _one_signal_pick(hk, left['mismatched_signals'], have)
            if alone is not None:
                ev = alone.one_signal
                ev['picked'] = True
                alone.notes.append(f'it moves {ev["signal"]} alone, and is judged there: it explains '
                                   f'{100 * ev["share"]:.0f} % of what remained of that signal\'s mismatch on the '
                                   f'held-out blocks (z = {ev["z"]:.3g}); {100 * alone.share * excess0 / remaining:.2g} '
                                   f'% of all that remained, the rest in other signals')
                rounds[-1]['picked'] = alone.key
                rounds[-1]['judged_on'] = ev['signal']
                ck, more = alone, ev['share']
        if ck is None or more < NEXT_SHARE:
            if ck is not None:
                rounds[-1]['stopped'] = (f'{ck.key} explains {100 * more:.1f} % of what remains '
                                         f'(needs {100 * NEXT_SHARE:.0f} %)')
            break
        s = next((s for s in stacked if s.members[-1].key == ck.key), None)
        if s is None:        # the pick is not one of this round's new members (never expected): stop here
            rounds[-1]['stopped'] = f'{ck.key} is not among the stacked candidates of this round'
            break
        vals = s.member_values(ck.fit.values)
        found = [(c, v, h) for (c, _, h), v in zip(found, vals[:-1])] + [(s.members[-1], vals[-1], ck)]
        current = ck.fit

    # ---- joint refit of every effect found
    final = current
    if len(found) > 1:
        tick(0.93, 'joint refit')
        joint = Joint([c for c, _, _ in found], [v for _, v, _ in found], [True] * len(found), rec)
        start = {f'{i}.{k}': x for i, (_, v, _) in enumerate(found) for k, x in v.items()}
        jf = fit_candidate(joint, p, rp, obj, nominal, start=start)
        if jf.status == 'fitted' and jf.cost_train < current.cost_train:
            final = jf
            vals = joint.member_values(jf.values)
            found = [(c, v, h) for (c, _, h), v in zip(found, vals)]
    effects = _effects(found, final, p)
    skews: dict = {}
    obj.rho(final.pred if final is not None else nominal, skews)
    nuisance['skew_s'] = skews
    tick(0.97, 'what remains')
    verdict, remainder = _verdict(rec, obj, nominal, final, effects, located, excess0)
    verdict = _read_dac(rec, p, verdict, effects, remainder)
    tick(1.0, 'done')
    return Diagnosis(verdict=verdict, located=located, hypotheses=hyps, recording=rec, config=config,
                     nominal=nominal, sigma=sigma, objective=obj, plot=plot, notes=notes + list(rp.notes),
                     seconds=time.monotonic() - t0, n_sims=cache.runs + _REMOTE_SIMS.pop('n', 0),
                     effects=effects, final=final, remainder=remainder, nuisance=nuisance, rounds=rounds)


def _above(located: dict, level: float) -> list[str]:
    """The signals whose mean squared residual stands above `level` noise variances (plus 5 sqrt(2/n))."""
    return [n for n, s in located['signals'].items() if above_floor(s['excess'] ** 2, s['samples'], level)]


def _one_signal_pick(hyps: list[Hypothesis], mismatched: list[str], have: set) -> Hypothesis | None:
    """A candidate of a forward-selection round that moves one still-mismatched signal alone and
    explains at least SIGNAL_SHARE of that signal's excess, significantly there (the best such), or None."""
    best = None
    for h in hyps:
        ev = h.one_signal
        if (h.status != 'fitted' or h.effect in have or ev is None or ev['signal'] not in mismatched
                or not ev['significant'] or ev['share'] < SIGNAL_SHARE
                or not (h.identifiable and h.material and h.plausible)):
            continue
        if best is None or ev['share'] > best.one_signal['share']:
            best = h
    return best


def _scores(hyps: list[Hypothesis], n: int = 6) -> list[dict]:
    """A round's best candidates as the report lists them: held-out gain, share of the nominal model's
    excess they explain, and whether they could be claimed (or why they were not fitted)."""
    out = []
    for h in hyps:
        if len(out) >= n:
            break
        if h.status == 'fitted':
            out.append({'key': h.key, 'heldout_gain': h.gain, 'share': h.share, 'z': h.z,
                        'significant': h.significant, 'claimable': h.claimable,
                        **({'one_signal': h.one_signal} if h.one_signal else {}),
                        **({} if h.claimable else {'why_not': h.notes[-1:]})})
    screened = [h.key for h in hyps if h.status != 'fitted']
    if screened:
        out.append({'not_fitted': screened})
    return out


def _weigh(obj: Objective, rp: Replayer, p: AxisParams, nominal: Prediction) -> dict[str, int]:
    """Per-sample weights of the objective: the noise floor, widened next to the model's jumps and
    where a step of the recorded input fell somewhere between two DAQ samples."""
    edges = obj.set_edges(nominal)
    spread = rp.input_step_spread(p)
    if spread:
        # the spread sits where the model puts the steps; the channel is compared after its skew
        # shift, found here with the steps widened at the model's own place first
        obj.add_step_timing(spread)
        for _ in range(2):
            skews: dict = {}
            obj.rho(nominal, skews)
            obj.set_edges(nominal)
            obj.add_step_timing({n: np.interp(obj.t[n] + skews.get(n, 0.0), obj.t[n], d)
                                 for n, d in spread.items() if n in obj.t})
    return edges


def _wind_samples(rp: Replayer, p: AxisParams, obj: Objective, nominal: Prediction) -> str:
    """Whether the recorded wind samples were held (the graph's plant holds its wind node's samples)
    or are readings of a continuous torque (an anemometer's, a strain gauge's): the one that replays
    the nominal model better on the training blocks (held unless the cost falls by WIND_MARGIN noise
    units and 0.1 %: a binary nuisance, decided even beside a large mismatch). Held samples of a continuous
    gust lag it by half a period and add a staircase the loop answers: on a null recording of
    tracking in gusts that reads as a mismatch in cmd A (bench seed 1 case 0: 1.6 times its floor)."""
    if rp.rec.wind is None:
        return rp.wind_samples
    held = obj.cost(nominal, 'train')
    rp.set_wind_samples('sampled')
    sampled = obj.cost(rp.run(p), 'train')
    if not sampled < held - max(WIND_MARGIN, 1e-3 * held):
        rp.set_wind_samples('held')
    if rp.wind_samples == 'sampled':
        rp.notes.append(f'wind samples read as samples of a continuous torque (replayed through them), not held: '
                        f'the nominal model\'s training cost {held:.4g} -> {sampled:.4g}')
    return rp.wind_samples


def _sample_convention(rp: Replayer, p: AxisParams, obj: Objective, nominal: Prediction) -> dict:
    """Per analog channel, whether the DAQ read it at its instant or averaged over its sample period:
    the one that replays the nominal model better on the training blocks (by at least 2 %)."""
    if not rp.rec.analog:
        return {}
    inst = obj.signal_costs(nominal, 'train')
    rp.set_convention({n: 'averaged' for n in rp.rec.analog})
    avg = obj.signal_costs(rp.run(p), 'train')
    choice = {n: 'averaged' if avg.get(n, math.inf) < 0.98 * inst.get(n, math.inf) else 'instantaneous'
              for n in rp.rec.analog}
    rp.set_convention(choice)
    return choice


def _cand(cands: list[Candidate], h: Hypothesis) -> Candidate:
    return next(c for c in cands if c.key == h.key)


def _effects(found, final: FitResult | None, p: AxisParams) -> list[Effect]:
    out = []
    q = p
    for i, (c, v, h) in enumerate(found):
        params = c.report(q, v)
        params.update(c.report_run(q, v, final.pred if final is not None else None))
        sd = dict(h.sd)
        if final is not None and final.sd and len(found) > 1:
            sd = {k.split('.', 1)[1]: x for k, x in final.sd.items() if k.startswith(f'{i}.')} or sd
        # (a small effect, below every floor, has a base excess of ~0 to share out: it explains all there is)
        out.append(Effect(hypothesis=h, candidate=c, values=v, params=params, sd=sd, share=min(h.share, 1.0)))
        q = c.apply(q, v)
    return out


def _verdict(rec, obj: Objective, nominal: Prediction, final: FitResult | None, effects, located, excess0):
    """The verdict and what remains above the floor after the effects found."""
    located_any = bool(located.get('mismatched_signals'))
    if not located_any:
        if effects:       # a small effect, claimed on its held-out evidence alone (Z_STRONG)
            h = effects[0].hypothesis
            return h.effect, {'explained_share': 1.0, 'mismatched_signals': [], 'small': True,
                              'note': f'every signal of the nominal model is within its noise floor, and '
                                      f'{h.key} is confirmed on the held-out blocks at z = {h.z:.3g}; its '
                                      f'uncertainties are statistical only: at this size the model\'s own '
                                      f'small errors can move it by more (on the independent bench the fitted change was off by 1-55 % '
                                      f'of the true one)'}
        return 'none', {'explained_share': 1.0, 'mismatched_signals': [],
                        'note': 'every signal of the nominal model is at its noise floor'}
    pred = final.pred if final is not None else nominal
    J = obj.cost(pred, 'heldout')
    share = 0.0 if final is None else max(0.0, min(1.0, (obj.cost(nominal, 'heldout') - J) / excess0))
    rem, _ = locate(rec, pred, obj.sigma, obj)
    remainder = {'explained_share': share, 'mismatched_signals': rem['mismatched_signals'],
                 'signals': {n: {k: s[k] for k in ('excess', 'nrmse', 'mismatch')} for n, s in rem['signals'].items()},
                 'windows': rem['windows'][:5], 'bands': {n: b[:3] for n, b in rem['bands'].items() if b},
                 'regime': (rem.get('regimes') or {}).get('dominant')}
    if not effects:
        remainder['note'] = ('no effect of the library explains the mismatch: it is outside the model\'s '
                             'physics as the library knows it')
        return 'unexplained', remainder
    if share < EXPLAINED_MIN:
        remainder['note'] = (f'the effects found explain only {100 * share:.0f} % of the mismatch '
                             f'(a verdict needs {100 * EXPLAINED_MIN:.0f} %): the rest is outside the library')
        return 'unexplained', remainder
    if rem['mismatched_signals']:
        remainder['note'] = (f'{100 * share:.0f} % of the mismatch explained; '
                             f'{", ".join(rem["mismatched_signals"])} still above the noise floor')
    return effects[0].hypothesis.effect, remainder


def _read_dac(rec, p: AxisParams, verdict: str, effects: list, remainder: dict) -> str:
    """A DAC coarser than configured, read off the recorded applied demand (:mod:`.dac`): added to the
    effects (first when nothing else was found); the verdict it leaves."""
    q = p.effects.quantization
    if rec.loop != 'position' or not rec.meta.get('demand_replay') or not q.enabled:
        return verdict
    found = read_dac(rec.demand, p.position_loop.dac_range, q.dac_bits)
    if found is None:
        return verdict
    line = describe_dac(found)
    c = DacResolution()
    h = Hypothesis(effect=c.family, form=c.form, acts_at=c.acts_at,
                   status='read', params={k: found[k] for k in ('dac_bits', 'lsb_V', 'levels')},
                   sd={'dac_bits': 0.0}, units=c.units(), k=0, nrmse_before=math.nan,
                   nrmse_after=math.nan, heldout_nrmse_before=math.nan, heldout_nrmse_after=math.nan, score=0.0,
                   gain=0.0, t_stat=math.nan, z=math.inf, p_value=2.0 ** -found['evidence_bits'], significant=True,
                   identifiable=True, notes=[line])
    effects.append(Effect(hypothesis=h, candidate=c, values=dict(found), params=dict(h.params),
                          sd=dict(h.sd), share=0.0))
    remainder['read'] = line
    if verdict == 'none':
        remainder['note'] = 'every signal of the nominal model is at its noise floor; ' + line
        return 'quantization'
    return verdict


# ------------------------------------------------------------------ fitting many candidates
#: least improvement of the training cost (noise units) on the coarse grid worth refining
EXCITE_REFINE = 10.0
#: simulations run in forked workers (they are not in the parent's cache count)
_REMOTE_SIMS: dict = {}
#: the round's work, inherited by forked workers (never pickled)
_WORK: dict = {}
#: rough relative cost per family, to hand the longest out first
_COST = {'inertia': 5, 'stiffness': 5, 'coulomb_friction': 4, 'backlash': 4, 'delay': 3, 'motor_resistance': 3,
         'torque_constant': 3, 'current_loop_bandwidth': 4, 'current_saturation': 2, 'quantization': 2}


def _can_fork() -> bool:
    import multiprocessing as mp
    return 'fork' in mp.get_all_start_methods()


def _worker_signals() -> None:
    """In a forked worker: the default SIGTERM and SIGINT (the parent may have its own handlers, e.g.
    rclpy's, which would keep a worker alive through Pool.terminate and hang the parent in join)."""
    import signal
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _fit_one(i: int):
    from .threads import single_threaded_blas
    single_threaded_blas()
    w = _WORK['w']
    c = _WORK['cands'][i]
    pr = _WORK['probes'][i] if _WORK.get('probes') else None
    if _WORK['stage'] == 'probe':
        f = probe_candidate(c, w.p, w.rp, w.obj, w.base)
    else:
        f = fit_candidate(c, w.p, w.rp, w.obj, w.base, probe=pr)
    return i, f, w.rp.cache.runs


def _family_cost(c: Candidate) -> float:
    fam = c.members[-1].family if isinstance(c, Joint) else c.family
    meas = c.measurement_only
    return 0.2 if meas else _COST.get(fam, 2) * (1 + 0.3 * (c.k - 1))


def _map(stage: str, cands: list[Candidate], w: _Work, jobs: int, tick, probes=None) -> list[FitResult]:
    """Probe or fit every candidate (in `jobs` forked workers when there are several)."""
    if jobs > 1 and len(cands) > 1 and _can_fork():
        import multiprocessing as mp
        _WORK.update(cands=cands, w=w, stage=stage, probes=probes)
        order = sorted(range(len(cands)), key=lambda i: -_family_cost(cands[i]))
        out: list = [None] * len(cands)
        try:
            pool = mp.get_context('fork').Pool(min(jobs, len(cands)), initializer=_worker_signals)
            try:
                for k, (i, f, runs) in enumerate(pool.imap_unordered(_fit_one, order)):
                    out[i] = f
                    _REMOTE_SIMS['n'] = _REMOTE_SIMS.get('n', 0) + (f.n_sims if stage == 'probe' else
                                                                    f.n_sims - (probes[i].n_sims if probes else 0))
                    tick((k + 1) / len(cands), f.name)
                pool.close()                   # idle workers leave on their own
            except BaseException:
                pool.terminate()
                raise
            finally:
                pool.join()
        finally:
            _WORK.clear()
        return out
    out = []
    for i, c in enumerate(cands):
        def sub(frac, i=i, c=c):
            tick((i + min(max(frac, 0.0), 1.0)) / len(cands), c.family)
        if stage == 'probe':
            out.append(probe_candidate(c, w.p, w.rp, w.obj, w.base, progress=sub))
        else:
            out.append(fit_candidate(c, w.p, w.rp, w.obj, w.base, progress=sub, probe=probes[i] if probes else None))
    return out


def _fit_all(cands: list[Candidate], w: _Work, jobs: int, tick) -> list[FitResult]:
    """Coarse grids of every candidate, then the full fit of the promising ones; the others are
    reported as screened out (their best grid point, never claimed)."""
    probes = _map('probe', cands, w, jobs, lambda f, note: tick(0.4 * f, note))
    c_base = w.obj.cost(w.base, 'train')
    gains = [c_base - pr.cost_train if pr.status == 'probed' else -math.inf for pr in probes]
    best = max(gains) if gains else -math.inf
    ranked = sorted(range(len(cands)), key=lambda i: -gains[i])
    refine = [i for i in ranked[:REFINE_MAX]
              if gains[i] > 0.0 and gains[i] >= REFINE_SHARE * best and gains[i] >= EXCITE_REFINE]
    fitted = _map('fit', [cands[i] for i in refine], w, jobs, lambda f, note: tick(0.4 + 0.6 * f, note),
                  probes=[probes[i] for i in refine])
    out = list(probes)
    for i, f in zip(refine, fitted):
        out[i] = f
    for i, pr in enumerate(out):
        if pr.status == 'probed':
            pr.status = 'screened'
            pr.identifiable = False
            pr.reason = (f'screened out on its coarse grid: its best point lowers the training cost by '
                         f'{gains[i]:.4g} noise units ({100 * gains[i] / max(c_base, 1e-9):.2f} %); '
                         f'the forms refined lower it by at least {min([gains[j] for j in refine] or [best]):.4g}')
    return out
