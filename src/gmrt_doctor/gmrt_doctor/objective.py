"""Residuals of a prediction against a recording, weighted by the noise floors,
on interleaved training and held-out blocks.

Every measured signal s contributes rho = (y_recorded - y_model) / sigma_s
per sample (sigma_s its noise floor, :func:`.locate.noise_floors`), so the
cost sum(rho^2) is the log-likelihood of white Gaussian noise up to a
constant, and about one per sample when the model is right.

The recording's time is cut into short blocks (duration / 240, 0.25 s for a
60 s test); every third block is held out. A fit sees only the training
blocks; the held-out blocks score it. Short blocks put part of every event
of the test (a step, a reversal, a stretch of the sweep) on both sides.

The encoder's sub-count offset at t = 0 is unknown (the first reading only
says which count the dish was in): for velocity-loop tests, where the
encoder is not in a loop, it is a nuisance parameter chosen for every
prediction alike (on the training ticks), so that no candidate gains by it.

The DAQ's own facts are nuisances too, estimated rather than assumed:

* **channel skew**: each analog channel may be sampled a fraction of a
  sample away from the instants the replay assumes (a multiplexed DAQ, a
  test input read at the start or the end of its sample). Every prediction
  is compared after shifting each channel by the time (within one sample
  period) that fits it best on the training blocks;
* **mains pick-up**: a line at 50 (or 60) Hz and its harmonics, found in the
  nominal residual (:mod:`.mains`), is projected out of every residual;
* **edges**: where the model's signal jumps within one sample (cmd A at a
  step of the test input or at a DAC update), which side of the jump a
  sample shows depends on where inside the sample period the edge fell:
  those samples carry that uncertainty (jump^2 / 4 added to their variance),
  for every candidate alike.
"""
from __future__ import annotations

import math

import numpy as np

from gmrt_common.quantizers import encoder_lsb

from .recording import Recording
from .replay import Prediction
from .shift import Lattice, Shifted, lattice

__all__ = ['Split', 'Objective']

N_BLOCKS = 240
EVERY = 3


class Split:
    """Interleaved training / held-out blocks on both time bases."""

    def __init__(self, rec: Recording, n_blocks: int = N_BLOCKS, every: int = EVERY):
        self.block = max(rec.duration / n_blocks, 0.05)
        self.every = every

        self.rec = rec

    def heldout(self, ids: np.ndarray) -> np.ndarray:
        return ids % self.every == 1

    def for_signal(self, name: str) -> np.ndarray:
        """Block index of every sample of a signal."""
        return np.floor(np.asarray(self.rec.times(name)) / self.block).astype(int)


class Objective:
    """Noise-weighted residuals of predictions against one recording."""

    #: channel skew searched: +-MAX_SKEW sample periods of the channel, at least MIN_SKEW_S, at most MAX_SKEW_S
    MAX_SKEW = 1.5
    MIN_SKEW_S = 0.004
    MAX_SKEW_S = 0.008

    def __init__(self, rec: Recording, sigma: dict[str, float], split: Split, lines: dict | None = None):
        self.rec = rec
        #: mains pick-up per analog channel (:mod:`.mains`), projected out of every residual
        self.lines = dict(lines or {})
        self.split = split
        self.y = rec.measured()
        self.names = [n for n in self.y if n in sigma]
        self.sigma = {n: float(sigma[n]) for n in self.names}
        #: per-sample weights 1 / sigma_eff (edges carry their timing uncertainty), see set_edges
        self.w = {n: np.full(self.y[n].size, 1.0 / self.sigma[n]) for n in self.names}
        self.skew_on = True
        self._lattices: dict = {}
        self._w2: dict = {}
        self.t = {n: np.asarray(rec.times(n), dtype=float) for n in self.names}
        self.ids = {n: split.for_signal(n) for n in self.names}
        # a sample stamped at (or before) t = 0 is the state before the test began (a graph bag's
        # first measurement precedes the drive's first current): it is not compared
        live = {n: self.t[n] > 1e-9 for n in self.names}
        if rec.loop == 'velocity' and rec.test_input is not None and rec.test_input.size:
            # the last samples may read the input after its last recorded sample (a channel read a
            # little later than the generator's): the model cannot know it there
            t_end = float(rec.times('test_input')[-1]) - self.MAX_SKEW_S
            live = {n: v & (self.t[n] <= t_end) if n not in ('encoder', 'demand') else v for n, v in live.items()}
        self.mask = {n: {'train': ~split.heldout(self.ids[n]) & live[n], 'heldout': split.heldout(self.ids[n]) & live[n],
                         'all': live[n]} for n in self.names}
        self._count()

    def _count(self) -> None:
        """The held-out blocks and the sample counts per part, from the masks (after any change to them)."""
        self.heldout_blocks = np.unique(np.concatenate([self.ids[n][self.mask[n]['heldout']] for n in self.names]))
        self.n = {part: sum(int(self.mask[n][part].sum()) for n in self.names) for part in ('train', 'heldout', 'all')}

    # --------------------------------------------------------- DAQ glitches
    #: a sample whose residual stands this many noise floors off its neighbours' (which agree with each
    #: other to GLITCH / 5), where the recording jumps there and back and the model runs smooth, is a
    #: glitch of the DAQ, not of the servo
    GLITCH = 25.0

    def mask_glitches(self, pred: Prediction) -> dict[str, list[float]]:
        """Take the isolated one-sample glitches of the analog channels out of every comparison (a
        spike, a partial last sample of an averaging converter: the servo's signals pass analog
        filters and inertias, none jumps for one sample and back); returns their times per channel."""
        rho = self.rho(pred)
        out = {}
        g = self.GLITCH
        for n in self.names:
            if n in ('encoder', 'demand') or rho[n].size < 5:
                continue
            s = self.sigma[n]
            r = rho[n] / self.w[n]                     # the residual in signal units
            y = self.y[n]
            yh, _ = self.align(n, pred.analog[n], pred.fine.get(n))
            d2 = np.zeros(y.size)
            d2[1:-1] = np.abs(yh[:-2] - 2.0 * yh[1:-1] + yh[2:])
            calm = np.convolve(d2 < g / 5.0 * s, np.ones(3), mode='same') == 3    # the model smooth around
            bad = np.zeros(y.size, bool)
            up, down = y[1:-1] - y[:-2], y[1:-1] - y[2:]
            bad[1:-1] = ((np.abs(r[1:-1] - 0.5 * (r[:-2] + r[2:])) > g * s)
                         & (np.abs(r[:-2] - r[2:]) < g / 5.0 * s)
                         & (up * down > 0) & (np.minimum(np.abs(up), np.abs(down)) > 0.5 * g * s))
            # the first and last samples have one neighbour: the two next to them must agree
            for i, j, k in ((0, 1, 2), (y.size - 1, y.size - 2, y.size - 3)):
                bad[i] = abs(r[i] - r[j]) > g * s and abs(r[j] - r[k]) < g / 5.0 * s
            calm[[0, -1]] = d2[[1, -2]] < g / 5.0 * s
            bad &= calm & self.mask[n]['all']
            bad &= np.convolve(bad.astype(int), np.ones(5, int), mode='same') == 1    # alone within 2 samples
            if bad.any():
                out[n] = [float(x) for x in self.t[n][bad]]
                for part in self.mask[n]:
                    self.mask[n][part] = self.mask[n][part] & ~bad
        if out:
            self._w2.clear()
            self._count()
        return out

    # --------------------------------------------------------- model encoder
    def encoder(self, pred: Prediction) -> np.ndarray | None:
        """The model's encoder readings, with the sub-count offset at t = 0 chosen on the training ticks
        (whenever the encoder is not inside the replayed loop: velocity-loop tests, and position-loop
        tests replayed from their recorded demand); the count is that of the prediction's own encoder,
        so a coarser encoder is searched across its own, coarser count."""
        if pred.encoder is None or 'encoder' not in self.names:
            return pred.encoder
        q = pred.params.effects.quantization
        in_loop = self.rec.loop == 'position' and not self.rec.meta.get('demand_replay')
        if in_loop or not q.enabled:
            return pred.encoder
        lsb = encoder_lsb(q.encoder_bits)
        y = self.y['encoder']
        m = self.mask['encoder']['train']
        d = pred.theta_tick - pred.theta_tick[0]
        base = math.floor(y[0] / lsb + 1e-6) * lsb     # the count the first reading is in
        best, best_c = pred.encoder, math.inf
        for phi in np.linspace(0.0125, 0.9875, 40):
            enc = np.floor((base + phi * lsb + d) / lsb) * lsb
            c = float(np.sum((y[m] - enc[m]) ** 2))
            if c < best_c:
                best, best_c = enc, c
        return best

    # --------------------------------------------------------- DAQ nuisances
    def add_step_timing(self, spread: dict[str, np.ndarray]) -> None:
        """Widen the variance of the samples that depend on where, between two DAQ samples, a step
        of the recorded input fell (`spread`: the reading's change over that period, from
        Replayer.input_step_spread): the step is anywhere in the period, the model puts it at its
        end, so the model's error there has mean square spread^2 / 3."""
        for n, d in spread.items():
            if n in self.w and d.shape == self.w[n].shape:
                self.w[n] = 1.0 / np.sqrt(1.0 / self.w[n] ** 2 + d ** 2 / 3.0)

    def set_edges(self, pred: Prediction) -> dict[str, int]:
        """Mark the samples next to isolated jumps of the model's analog signals (from `pred`, the
        nominal prediction); returns the number of marked samples per signal."""
        out = {}
        for n in self.names:
            if n in ('encoder', 'demand'):
                continue
            yh = pred.analog[n]
            d = np.abs(np.diff(yh))
            if d.size < 3:
                continue
            nb = 0.5 * (np.r_[d[1:], 0.0] + np.r_[0.0, d[:-1]])
            jump = np.flatnonzero((d > 6.0 * self.sigma[n]) & (d > 3.0 * nb))
            var = np.full(yh.size, self.sigma[n] ** 2)
            for k in jump:                       # samples k (before) and k + 1 (after the jump)
                var[k] += d[k] ** 2 / 4.0
                var[k + 1] += d[k] ** 2 / 4.0
            self.w[n] = 1.0 / np.sqrt(var)
            out[n] = int(2 * jump.size)
        return out

    def align(self, name: str, yh: np.ndarray, fine: tuple | None = None) -> tuple[np.ndarray, float]:
        """The prediction of one analog channel shifted by the skew (s) that fits the recording best on
        the training blocks: (shifted prediction, skew). The skew is searched over +-MAX_SKEW sample
        periods (at least +-MIN_SKEW_S): a multiplexed DAQ reads its channels up to a period apart,
        and the generator's own channel may be read a little early or late on top."""
        t = self.t[name]
        if not self.skew_on or t.size < 8:
            return yh, 0.0
        dt = float(t[1] - t[0])
        dmax = min(max(self.MAX_SKEW * dt, self.MIN_SKEW_S), self.MAX_SKEW_S)
        tf, yf = fine if fine is not None else (t, yh)
        yf = np.asarray(yf, dtype=float)
        lat = self._lattice(name, tf)
        if lat is not None:
            # the channel's instants on the fine grid: every shift is two strided slices (:mod:`.shift`),
            # over all the samples, the held-out ones weighted 0
            sh = Shifted(lat, yf, dmax)
            d = _skew_search(sh.at, sh.slope_at, self.y[name], self._w2_train(name), dt, dmax)
            return sh.at(d), d
        m = self.mask[name]['train']
        tm = t[m]
        dyf = np.gradient(yf, tf)
        d = _skew_search(lambda d: np.interp(tm + d, tf, yf), lambda d: np.interp(tm + d, tf, dyf),
                         self.y[name][m], self.w[name][m] ** 2, dt, dmax)
        return np.interp(t + d, tf, yf), d

    def _lattice(self, name: str, tf: np.ndarray) -> Lattice | None:
        tf = np.asarray(tf)
        key = (name, tf.size, float(tf[0]), float(tf[-1])) if tf.size else None
        if key not in self._lattices:
            self._lattices[key] = lattice(self.t[name], tf) if key is not None else None
        return self._lattices[key]

    def _w2_train(self, name: str) -> np.ndarray:
        """The squared weights of a channel's training samples, 0 elsewhere (kept while its weights are)."""
        w = self.w[name]
        hit = self._w2.get(name)
        if hit is None or hit[0] is not w:
            hit = (w, np.where(self.mask[name]['train'], w ** 2, 0.0))
            self._w2[name] = hit
        return hit[1]

    # --------------------------------------------------------- residuals
    def rho(self, pred: Prediction, skews: dict | None = None) -> dict[str, np.ndarray]:
        out = {}
        for n in self.names:
            if n == 'encoder':
                yh = self.encoder(pred)
            elif n == 'demand':
                yh = pred.demand
            else:
                yh, d = self.align(n, pred.analog[n], pred.fine.get(n))
                if skews is not None:
                    skews[n] = d
            r = self.y[n] - yh
            if n in self.lines:
                r = self.lines[n].remove(r, self.mask[n]['train'], self.w[n])
            out[n] = r * self.w[n]
        return out

    def residuals(self, pred: Prediction, part: str = 'train', rho: dict | None = None) -> np.ndarray:
        rho = self.rho(pred) if rho is None else rho
        return np.concatenate([rho[n][self.mask[n][part]] for n in self.names])

    def cost(self, pred: Prediction, part: str = 'train', rho: dict | None = None) -> float:
        r = self.residuals(pred, part, rho)
        return float(r @ r)

    def block_costs(self, pred: Prediction, rho: dict | None = None) -> np.ndarray:
        """Sum of rho^2 over every held-out block (all signals together)."""
        rho = self.rho(pred) if rho is None else rho
        out = np.zeros(self.heldout_blocks.size)
        for n in self.names:
            m = self.mask[n]['heldout']
            pos = np.searchsorted(self.heldout_blocks, self.ids[n][m])
            np.add.at(out, pos, rho[n][m] ** 2)
        return out

    def moved(self, rho_a: dict, rho_b: dict) -> list[str]:
        """The signals whose residual differs between two predictions on the samples compared (beyond
        1e-9 noise units): a candidate that moves one signal alone leaves every other one to the bit."""
        return [n for n in self.names
                if np.any(np.abs((rho_a[n] - rho_b[n])[self.mask[n]['all']]) > 1e-9)]

    def signal_costs(self, pred: Prediction, part: str = 'all', rho: dict | None = None) -> dict[str, float]:
        rho = self.rho(pred) if rho is None else rho
        return {n: float(np.sum(rho[n][self.mask[n][part]] ** 2)) for n in self.names}


def _skew_search(at, slope, y: np.ndarray, w2: np.ndarray, dt: float, dmax: float) -> float:
    """The shift d in [-dmax, dmax] (s) minimising sum w2 (y - at(d))^2: a 17-point grid, then
    Gauss-Newton (slope(d): d at(d) / dd) within the best point's cell."""
    def cost(d):
        r = y - at(d)
        return float(np.dot(w2, r * r))

    ds = np.linspace(-dmax, dmax, 17)
    cs = np.array([cost(d) for d in ds])
    k = int(np.argmin(cs))
    d, c_best = float(ds[k]), float(cs[k])
    step = float(ds[1] - ds[0])
    lo, hi = max(d - step, -dmax), min(d + step, dmax)
    for _ in range(3):
        g = slope(d)
        den = float(np.dot(w2, g * g))
        if den <= 0.0:
            break
        d_new = min(max(d + float(np.dot(w2, (y - at(d)) * g)) / den, lo), hi)
        if abs(d_new - d) < 1e-3 * dt:
            break
        c_new = cost(d_new)
        if c_new > c_best:
            break
        d, c_best = d_new, c_new
    return d
