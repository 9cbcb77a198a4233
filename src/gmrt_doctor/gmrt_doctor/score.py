"""Score the fitted candidates on held-out data, rank them, and decide.

Significance. On the held-out blocks (see :mod:`.objective`) a candidate moves
the prediction by delta = rho_nominal - rho_candidate (in noise units) and
changes the cost by S = sum(rho_nominal^2 - rho_candidate^2) = 2 sum(rho_nominal
delta) - sum(delta^2). If the nominal model is right, rho_nominal is noise
that the fit never saw (the candidate was fitted on the training blocks), so
sum(rho_nominal delta) has mean 0 and variance tau sum(delta^2 sigma_rho^2)
(tau the noise's correlation time in samples). The score test

    z = sum_s sum(rho_nominal delta) / sqrt(tau sum_s s_s^2 sum(delta^2))

is standard normal under that null hypothesis; s_s^2, the mean square of the
candidate's own held-out residual on signal s (at least 1), stands for the
noise variance in noise-floor units (about 1; larger, hence conservative,
when the floor was underestimated or the candidate leaves a mismatch
unexplained). A candidate *beats the nominal model by a
significant margin* when both

* z rejects at a family-wise level ALPHA = 1 %, Bonferroni-corrected over the
  candidates fitted (z > 3.09 for ten), and
* the held-out cost falls by at least MIN_GAIN = 2 %: a practical margin,
  so that a sliver of systematic error (a replay a fraction of a sample off,
  a noise floor slightly mis-estimated) is not sold as physics.

The paired t statistic over held-out blocks of the per-block cost drop is
reported too (it does not assume a noise model, but it is weak when the
mismatch sits in a few blocks, as saturation does).

Distinguishability: the verdict is compared with every other significant
candidate by a one-sided Wilcoxon signed-rank test over the held-out blocks'
costs (robust to a mismatch concentrated in a few blocks); candidates it does
not beat at 1 % are listed as indistinguishable from it on this recording.

Nothing is claimed unless the mismatch was located first: at least one
signal of the nominal model must stand above its noise floor
(:mod:`.locate`); a candidate that "explains" differences below the floor
(for a noise-free recording, the replay's own fidelity) is not a finding.

Nor is an effect claimed whose fitted size is immaterial (a loop gain 1 %
off, a delay of a millisecond): each candidate has a materiality threshold
(:meth:`.effects.Candidate.material`; 5 % for parameter deviations, 15 % for
the current-loop gain, 10 % for friction, 5 ms, 5 arcsec, 5 % below the
current limit, a different bit count), far below the effects worth a
servo engineer's attention, far above what the replay's own fidelity can fake.

Score (higher is better): the held-out relative gain minus a BIC-like
complexity penalty, ``1 - J_after/J_before - k ln(N_eff)/N_eff`` with N_eff
the held-out samples divided by the residual correlation time. The verdict
is the best-scoring candidate when it is significant and identifiable,
otherwise ``none``.

NRMSE (reported): residual rms over the recorded signal's rms deviation from
its mean, over the signals where the mismatch was located (all signals when
none was), every channel whitened by its noise floor so that it counts by its
information, as in the fit (:func:`nrmse`); per-signal NRMSEs are in the
report.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy import stats

from .fit import FitResult
from .objective import Objective
from .replay import Prediction

__all__ = ['Hypothesis', 'rank', 'nrmse', 'ALPHA', 'MIN_GAIN']

ALPHA = 0.01
MIN_GAIN = 0.02


@dataclasses.dataclass
class Hypothesis:
    effect: str
    status: str
    params: dict
    sd: dict
    units: dict
    k: int
    nrmse_before: float
    nrmse_after: float
    heldout_nrmse_before: float
    heldout_nrmse_after: float
    score: float
    gain: float
    t_stat: float
    z: float
    p_value: float
    significant: bool
    identifiable: bool
    notes: list
    fit: FitResult | None = None
    indistinguishable: list = dataclasses.field(default_factory=list)

    def as_json(self) -> dict:
        return {'effect': self.effect, 'params': self.params, 'nrmse_before': self.nrmse_before,
                'nrmse_after': self.nrmse_after, 'heldout_nrmse_before': self.heldout_nrmse_before,
                'heldout_nrmse_after': self.heldout_nrmse_after, 'score': self.score,
                'uncertainty': self.sd, 'units': self.units, 'k': self.k, 'status': self.status,
                'heldout_gain': self.gain, 'z': self.z, 'p_value': self.p_value, 'block_t': self.t_stat,
                'significant': self.significant, 'identifiable': self.identifiable, 'notes': self.notes,
                'indistinguishable_from': self.indistinguishable}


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


def rank(fits: list[FitResult], nominal: Prediction, obj: Objective, located: dict) -> tuple[list[Hypothesis], str]:
    """Hypotheses best first, and the verdict (an effect name or 'none')."""
    rho0 = obj.rho(nominal)
    names = located.get('mismatched_signals') or obj.names
    b0 = obj.block_costs(nominal, rho0)
    J0 = float(b0.sum())
    nb = b0.size
    fitted = [f for f in fits if f.status == 'fitted']
    m = max(len(fitted), 1)
    hyps = []
    for f in fits:
        base = dict(effect=f.name, status=f.status, params=f.params, sd=f.sd, units=f.units, k=f.k,
                    nrmse_before=nrmse(obj, rho0, names, 'train'),
                    heldout_nrmse_before=nrmse(obj, rho0, names, 'heldout'), fit=f,
                    notes=([f.reason] if f.reason else []) + list(f.notes))
        if f.status != 'fitted':
            hyps.append(Hypothesis(**base, nrmse_after=math.nan, heldout_nrmse_after=math.nan, score=-math.inf,
                                   gain=0.0, t_stat=math.nan, z=math.nan, p_value=1.0, significant=False,
                                   identifiable=False))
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
        n_eff = obj.n['heldout'] / max(f.tau, 1.0)
        score = gain - f.k * math.log(n_eff) / n_eff
        sig = (pval < ALPHA / m) and gain >= MIN_GAIN
        notes = base.pop('notes')
        if not sig:
            notes.append(f'does not beat the nominal model significantly (held-out gain {100 * gain:.2f} %, '
                         f'z = {z:.3g}, p = {pval:.2g}; needs p < {ALPHA / m:.2g} and a gain >= {100 * MIN_GAIN:.0f} %)')
        hyps.append(Hypothesis(**base, nrmse_after=nrmse(obj, f.rho, names, 'train'),
                               heldout_nrmse_after=nrmse(obj, f.rho, names, 'heldout'), score=score, gain=gain,
                               t_stat=t, z=z, p_value=pval, significant=sig, identifiable=f.identifiable,
                               notes=notes))
    hyps.sort(key=lambda h: (-h.score if math.isfinite(h.score) else math.inf, h.effect))
    verdict = 'none'
    located_any = bool(located.get('mismatched_signals'))
    if hyps and hyps[0].status == 'fitted' and hyps[0].significant:
        if not located_any:
            hyps[0].notes.append('not claimed: no signal of the nominal model stands above its noise floor, '
                                 'so there is no mismatch to explain')
        elif hyps[0].fit.immaterial:
            hyps[0].notes.append(f'not claimed: the fitted effect is too small to be physics the model left out '
                                 f'({hyps[0].fit.immaterial})')
        elif hyps[0].identifiable:
            verdict = hyps[0].effect
        else:
            hyps[0].notes.append('best fit, but not claimed: its parameters are not determined by this recording')
    # can the winner be told apart from the significant runners-up? (Wilcoxon signed-rank over
    # the held-out blocks: robust to a mismatch concentrated in a few blocks)
    if verdict != 'none':
        a = hyps[0].fit
        ca = obj.block_costs(a.pred, a.rho)
        for h in hyps[1:]:
            if h.status != 'fitted' or not h.significant:
                continue
            D = obj.block_costs(h.fit.pred, h.fit.rho) - ca
            D = D[np.abs(D) > 1e-9 * (np.abs(ca) + 1.0)]
            pval = float(stats.wilcoxon(D, alternative='greater').pvalue) if D.size >= 10 else 1.0
            if pval >= ALPHA:
                hyps[0].indistinguishable.append(h.effect)
                hyps[0].notes.append(f'not distinguishable from {h.effect} on this recording '
                                     f'(held-out blocks, Wilcoxon p = {pval:.2g})')
            elif h is hyps[1]:
                hyps[0].notes.append(f'beats the runner-up {h.effect} on held-out data (Wilcoxon p = {pval:.2g})')
    return hyps, verdict
