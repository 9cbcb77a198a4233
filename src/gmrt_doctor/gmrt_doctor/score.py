"""Score fitted candidates on held-out data against a base model, rank them, and pick one.

Every candidate was fitted on the training blocks (:mod:`.objective`); it is
judged on the held-out blocks against the *base* model (the nominal model in
the first round, the model with the effects found so far in the next).

Held-out evidence. A candidate moves the prediction by delta = rho_base -
rho_candidate (noise units) and its held-out gain is ``1 - J_cand / J_base``.
If the base model were right, rho_base would be noise the fit never saw, and
the score statistic

    z = sum(rho_base delta) / sqrt(tau sum_s s_s^2 sum(delta^2))

would be standard normal (tau the residual's correlation time in samples,
s_s^2 >= 1 the candidate's own held-out mean square on signal s: larger,
hence conservative, when the floor is underestimated or a mismatch is left
over). A candidate is **significant** when either

* z rejects at ALPHA = 1 % family-wise (Bonferroni over the families fitted)
  and the held-out gain is at least MIN_GAIN = 2 %, or
* the held-out gain is large, at least BIG_GAIN = 20 %, and z >= Z_BIG =
  2.33 (one-sided 1 %). A large held-out improvement is evidence by itself:
  the conservative s_s^2 makes z small exactly when much is left to
  explain, and on null recordings no candidate gains more than a few %
  (docs/doctor.md "Calibration"), or
* z >= Z_STRONG = 10 whatever the gain: a small effect (an armature
  resistance 35 % off behind the current loop moves every signal by less
  than its noise floor, a 3 % held-out gain) that the held-out blocks still
  confirm far beyond anything a null recording shows (the largest z of a
  material candidate over the independent bench's 11 nulls was 6.3).

A significant candidate is **claimable** when it is also identifiable (its
primary parameters are determined), material (large enough to be physics
the model left out) and plausible (hardware with the fitted values can
exist).

Ranking is by held-out gain, never by a penalty that could let a markedly
worse fit win: a candidate with fewer parameters takes the lead only when its
held-out gain is within TIE of the leader's and a Wilcoxon signed-rank test
over the held-out blocks cannot tell the two apart. The pick is the first
claimable candidate in that order whose gain is at least RUNNER_UP x the
leader's: a leader that cannot be claimed (too small, undetermined,
implausible) does not hide a sizeable runner-up, and a runner-up that
explains much less than the leader is not sold in its place.

Forms of one family are ranked together; the family's best form represents
it, and forms the held-out blocks cannot tell apart from it are listed as
``alternative_forms``. Families the pick cannot be told apart from are
listed as ``indistinguishable_from``.

NRMSE (reported): residual rms over the recorded signal's rms deviation from
its mean, over the signals where the mismatch was located (all signals when
none was), every channel whitened by its noise floor so that it counts by its
information, as in the fit (:func:`nrmse`).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy import stats

from .fit import FitResult, corr_time
from .objective import Objective
from .replay import Prediction

__all__ = ['Hypothesis', 'score_fits', 'pick', 'nrmse', 'signal_nrmse', 'distinguishable',
           'ALPHA', 'MIN_GAIN', 'BIG_GAIN', 'Z_BIG', 'Z_STRONG', 'RUNNER_UP', 'TIE', 'IN_LOOP_SENSORS']

ALPHA = 0.01
MIN_GAIN = 0.02
BIG_GAIN = 0.20
Z_BIG = 2.33
Z_STRONG = 10.0
RUNNER_UP = 0.5
TIE = 0.01
#: sensor errors inside a loop that a change of the plant mimics: the MCC's current loop regulates the
#: sensed current, so the motor carries 1/gain of what it was asked and the DAQ reads the sensed one. On a
#: recording that does not excite the current loop's own dynamics (a ramp, tracking in gusts) that is a
#: change of K_t (bench seed 1 case 82: a K_t 27 % low and a current sense 36 % high fit the held-out
#: blocks to 1e-5, Wilcoxon p = 0.19): the motor's change, the one the seed reports in the field (2.3.3:
#: old motors' K_t moves with servicing), is named and the sensor listed as indistinguishable
IN_LOOP_SENSORS = frozenset({'current_sense_gain/loop'})
#: the sensor families (a plant change is any other): never promoted by that rule
SENSOR_FAMILIES = frozenset({'current_sense_gain', 'tacho_gain', 'tacho_offset'})


@dataclasses.dataclass
class Hypothesis:
    effect: str                      # the family
    form: str
    acts_at: str
    status: str
    params: dict
    sd: dict
    units: dict
    k: int
    nrmse_before: float
    nrmse_after: float
    heldout_nrmse_before: float
    heldout_nrmse_after: float
    score: float                     # the held-out gain (1 - J_after / J_before)
    gain: float
    t_stat: float
    z: float
    p_value: float
    significant: bool
    identifiable: bool
    notes: list
    fit: FitResult | None = None
    indistinguishable: list = dataclasses.field(default_factory=list)
    alternative_forms: list = dataclasses.field(default_factory=list)
    material: bool = True
    plausible: bool = True
    share: float = 0.0               # share of the base model's excess residual it explains
    #: a candidate that moves one signal alone, judged on that signal's held-out samples
    #: ({'signal', 'gain', 'z', 'share', 'significant'}; None when it moves several)
    one_signal: dict | None = None

    @property
    def key(self) -> str:
        return f'{self.effect}/{self.form}'

    @property
    def claimable(self) -> bool:
        return (self.status == 'fitted' and self.significant and self.identifiable and self.material
                and self.plausible)

    def as_json(self) -> dict:
        return {'effect': self.effect, 'form': self.form, 'acts_at': self.acts_at, 'params': self.params,
                'nrmse_before': self.nrmse_before,
                'nrmse_after': self.nrmse_after, 'heldout_nrmse_before': self.heldout_nrmse_before,
                'heldout_nrmse_after': self.heldout_nrmse_after, 'score': self.score,
                'uncertainty': self.sd, 'units': self.units, 'k': self.k, 'status': self.status,
                'heldout_gain': self.gain, 'explained_share': self.share, 'z': self.z, 'p_value': self.p_value,
                'block_t': self.t_stat, 'significant': self.significant, 'identifiable': self.identifiable,
                'material': self.material, 'plausible': self.plausible, 'claimable': self.claimable,
                'notes': self.notes, 'indistinguishable_from': self.indistinguishable,
                'alternative_forms': self.alternative_forms, 'one_signal': self.one_signal}


def nrmse(obj: Objective, rho: dict, names, part: str) -> float:
    """Multichannel NRMSE on `part` of the samples of the signals `names`: residual rms over
    the recorded signal's rms deviation from its mean, every channel in units of its noise
    floor (channels count by their information, as in the fit)."""
    num = den = 0.0
    for n in names:
        m = obj.mask[n][part]
        if not m.any():
            continue
        y = obj.y[n]
        num += float(np.sum(rho[n][m] ** 2))
        den += float(np.sum(((y[m] - np.mean(y)) / obj.sigma[n]) ** 2))
    return float(math.sqrt(num / den)) if den > 0 else math.nan


def signal_nrmse(obj: Objective, rho: dict, part: str = 'all') -> dict[str, float]:
    """Per signal: residual rms / standard deviation of the recorded signal."""
    out = {}
    for n in obj.names:
        m = obj.mask[n][part]
        sd = float(np.std(obj.y[n])) or 1.0
        out[n] = float(np.sqrt(np.mean((rho[n][m] * obj.sigma[n]) ** 2))) / sd if m.any() else math.nan
    return out


def distinguishable(obj: Objective, better: FitResult, worse: FitResult) -> float:
    """One-sided Wilcoxon p-value that `better` fits the held-out blocks better than `worse`."""
    ca = obj.block_costs(better.pred, better.rho)
    D = obj.block_costs(worse.pred, worse.rho) - ca
    D = D[np.abs(D) > 1e-9 * (np.abs(ca) + 1.0)]
    return float(stats.wilcoxon(D, alternative='greater').pvalue) if D.size >= 10 else 1.0


def score_fits(fits: list[FitResult], base: Prediction, obj: Objective, located: dict,
               excess0: float | None = None) -> list[Hypothesis]:
    """One Hypothesis per fit, judged on held-out data against the base prediction."""
    rho0 = obj.rho(base)
    names = located.get('mismatched_signals') or obj.names
    b0 = obj.block_costs(base, rho0)
    J0 = float(b0.sum())
    nb = b0.size
    if excess0 is None:
        excess0 = max(J0 - obj.n['heldout'], 1e-9)
    families = {f.name for f in fits if f.status == 'fitted'}
    m = max(len(families), 1)
    hyps = []
    for f in fits:
        base_kw = dict(effect=f.name, form=f.form, acts_at=f.acts_at, status=f.status, params=f.params, sd=f.sd,
                       units=f.units, k=f.k, nrmse_before=nrmse(obj, rho0, names, 'train'),
                       heldout_nrmse_before=nrmse(obj, rho0, names, 'heldout'), fit=f,
                       notes=([f.reason] if f.reason else []) + list(f.notes))
        if f.status != 'fitted':
            hyps.append(Hypothesis(**base_kw, nrmse_after=math.nan, heldout_nrmse_after=math.nan,
                                   score=-math.inf, gain=0.0, t_stat=math.nan, z=math.nan, p_value=1.0,
                                   significant=False, identifiable=False))
            continue
        b1 = obj.block_costs(f.pred, f.rho)
        D = b0 - b1
        gain = 1.0 - float(b1.sum()) / J0 if J0 > 0 else 0.0
        sdD = float(np.std(D, ddof=1)) if nb > 1 else 0.0
        t = float(np.mean(D) / (sdD / math.sqrt(nb))) if sdD > 0 else 0.0
        num = var = 0.0
        for n in obj.names:
            msk = obj.mask[n]['heldout']
            r0 = rho0[n][msk]
            d = r0 - f.rho[n][msk]
            num += float(r0 @ d)
            var += max(float(np.mean(f.rho[n][msk] ** 2)), 1.0) * float(d @ d)
        if var > 0:
            z = num / math.sqrt(max(f.tau, 1.0) * var)
            pval = float(stats.norm.sf(z))
        else:
            z, pval = 0.0, 1.0
        sig = _significant(pval, gain, z, m)
        notes = base_kw.pop('notes')
        if not sig:
            notes.append(f'does not beat the base model significantly (held-out gain {100 * gain:.2f} %, '
                         f'z = {z:.3g}, p = {pval:.2g}; needs p < {ALPHA / m:.2g} and a gain >= '
                         f'{100 * MIN_GAIN:.0f} %, or a gain >= {100 * BIG_GAIN:.0f} % with z >= {Z_BIG}, '
                         f'or z >= {Z_STRONG:g})')
        if f.immaterial:
            notes.append(f'too small to be a finding: {f.immaterial}')
        if f.implausible:
            notes.append(f'flagged, not a finding: the fitted hardware cannot be: {f.implausible}')
        if not f.identifiable:
            notes.append('its parameters are not determined by this recording')
        hyps.append(Hypothesis(**base_kw, nrmse_after=nrmse(obj, f.rho, names, 'train'),
                               heldout_nrmse_after=nrmse(obj, f.rho, names, 'heldout'), score=gain, gain=gain,
                               t_stat=t, z=z, p_value=pval, significant=sig, identifiable=f.identifiable,
                               notes=notes, material=f.immaterial is None, plausible=f.implausible is None,
                               share=(J0 - float(b1.sum())) / excess0,
                               one_signal=_one_signal(obj, rho0, f, m)))
    return hyps


def _significant(pval: float, gain: float, z: float, m: int) -> bool:
    """The significance rule (module docstring), `m` the families fitted (Bonferroni)."""
    return bool(((pval < ALPHA / m) and gain >= MIN_GAIN) or (gain >= BIG_GAIN and z >= Z_BIG) or z >= Z_STRONG)


def _one_signal(obj: Objective, rho0: dict, f: FitResult, m: int) -> dict | None:
    """The held-out evidence of a candidate that moves one signal alone (an encoder's count, a DAQ
    channel's scale or offset), on that signal: its gain, z and share of that signal's excess, and
    whether that is significant by the same rules as over all signals. Beside a large mismatch left
    in other channels (a first effect of another form than the library's) such a candidate's share of
    the whole is tiny however well it explains its own signal (bench seed 2 case 108: a 15-bit encoder
    took the encoder's excess down by 70 % and 0.4 % of the whole)."""
    moved = obj.moved(rho0, f.rho)
    if len(moved) != 1:
        return None
    n = moved[0]
    msk = obj.mask[n]['heldout']
    r0, r1 = rho0[n][msk], f.rho[n][msk]
    J0, J1 = float(r0 @ r0), float(r1 @ r1)
    excess = J0 - r0.size
    if r0.size < 10 or excess <= 0.05 * J0:        # nothing above the floor there on the held-out blocks
        return None
    d = r0 - r1
    var = max(float(np.mean(r1 ** 2)), 1.0) * float(d @ d)
    # the correlation time of this signal's own residual (an encoder's staircase is slower than the
    # analog channels' the fit's tau is measured on)
    tau = corr_time({n: f.rho[n][obj.mask[n]['all']]}, [n])
    z = float(r0 @ d) / math.sqrt(max(tau, 1.0) * var) if var > 0 else 0.0
    gain = 1.0 - J1 / J0
    pval = float(stats.norm.sf(z))
    sig = _significant(pval, gain, z, m)
    return {'signal': n, 'gain': gain, 'z': z, 'tau': tau, 'share': min(max((J0 - J1) / excess, 0.0), 1.0),
            'significant': sig}


def _order(hyps: list[Hypothesis]) -> list[Hypothesis]:
    return sorted(hyps, key=lambda h: (-h.gain if h.status == 'fitted' else math.inf, h.k, h.key))


def pick(hyps: list[Hypothesis], obj: Objective, exclude: set | None = None) -> tuple[list[Hypothesis], Hypothesis | None]:
    """Family representatives best first (then the other forms and the unfitted), and the pick (or None).

    `exclude`: families already in the model (forward selection)."""
    exclude = exclude or set()
    fitted = [h for h in hyps if h.status == 'fitted' and h.effect not in exclude]
    best_of: dict[str, Hypothesis] = {}
    for h in _order(fitted):
        best_of.setdefault(h.effect, h)
    # other forms of a family: listed when the held-out blocks cannot tell them from the best one
    for fam, b in best_of.items():
        for h in fitted:
            if h.effect == fam and h is not b and h.significant:
                pv = distinguishable(obj, b.fit, h.fit)
                if pv >= ALPHA:
                    b.alternative_forms.append(h.form)
                    b.notes.append(f'the form {h.form!r} ({h.acts_at}) fits the held-out data as well '
                                   f'(Wilcoxon p = {pv:.2g}): this recording cannot tell the two apart')
    reps = _order(list(best_of.values()))
    # parsimony: a simpler family within TIE of the leader that the blocks cannot tell apart leads; with
    # as many parameters, a change of the plant leads a sensor error inside a loop (IN_LOOP_SENSORS)
    if len(reps) > 1 and reps[0].claimable:
        lead = reps[0]
        close = [h for h in reps[1:] if h.claimable and h.gain >= lead.gain - TIE]
        # fewer parameters first; then, with as many, a plant change before an in-loop sensor
        simpler = [h for h in close if h.k < lead.k]
        plainer = [h for h in close if h.k == lead.k and h.effect not in SENSOR_FAMILIES] \
            if lead.key in IN_LOOP_SENSORS else []
        for h, why in [(h, 'simpler') for h in simpler] + [(h, 'plainer') for h in plainer]:
            if distinguishable(obj, lead.fit, h.fit) >= ALPHA:
                h.notes.append(f'preferred to {lead.effect} ({lead.k} parameters): as good on held-out data '
                               f'with {h.k}' if why == 'simpler' else
                               f'preferred to {lead.key}, which fits the held-out data as well: a sensor error '
                               f'inside a loop changes both what the loop regulates and what the DAQ reads, and '
                               f'this recording shows nothing that only the sensor would explain')
                reps.remove(h)
                reps.insert(0, h)
                break
    chosen = None
    if reps:
        lead = reps[0]
        for h in reps:
            if h.claimable and h.gain >= RUNNER_UP * lead.gain:
                chosen = h
                break
        if chosen is not None and chosen is not lead:
            chosen.notes.append(f'named although {lead.effect} fits the held-out data better '
                                f'({100 * lead.gain:.1f} % against {100 * chosen.gain:.1f} %): '
                                f'{lead.effect} is not a finding ({"; ".join(lead.notes[-1:])})')
    if chosen is not None:
        for h in reps:
            if h is chosen or not h.significant:
                continue
            pv = distinguishable(obj, chosen.fit, h.fit)
            if pv >= ALPHA:
                chosen.indistinguishable.append(h.effect)
                chosen.notes.append(f'not distinguishable from {h.effect} ({h.form}) on this recording '
                                    f'(held-out blocks, Wilcoxon p = {pv:.2g})')
            elif h is reps[1] or (reps[0] is not chosen and h is reps[0]):
                chosen.notes.append(f'beats {h.effect} on held-out data (Wilcoxon p = {pv:.2g})')
    rest = [h for h in hyps if h not in reps]
    rest = _order([h for h in rest if h.status == 'fitted']) + [h for h in rest if h.status != 'fitted']
    return reps + rest, chosen
