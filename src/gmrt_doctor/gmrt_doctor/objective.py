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
"""
from __future__ import annotations

import math

import numpy as np

from gmrt_position_loop.quantizers import encoder_lsb

from .recording import Recording
from .replay import Prediction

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

    def __init__(self, rec: Recording, sigma: dict[str, float], split: Split):
        self.rec = rec
        self.split = split
        self.y = rec.measured()
        self.names = [n for n in self.y if n in sigma]
        self.sigma = {n: float(sigma[n]) for n in self.names}
        self.ids = {n: split.for_signal(n) for n in self.names}
        self.mask = {n: {'train': ~split.heldout(self.ids[n]), 'heldout': split.heldout(self.ids[n]),
                         'all': np.ones(self.ids[n].size, bool)} for n in self.names}
        ho = np.unique(np.concatenate([self.ids[n][self.mask[n]['heldout']] for n in self.names]))
        self.heldout_blocks = ho
        self.n = {part: sum(int(self.mask[n][part].sum()) for n in self.names) for part in ('train', 'heldout', 'all')}

    # --------------------------------------------------------- model encoder
    def encoder(self, pred: Prediction) -> np.ndarray | None:
        """The model's encoder readings, with the sub-count offset at t = 0 chosen on the training ticks."""
        if pred.encoder is None or 'encoder' not in self.names:
            return pred.encoder
        q = pred.params.effects.quantization
        if self.rec.loop != 'velocity' or not q.enabled:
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

    # --------------------------------------------------------- residuals
    def rho(self, pred: Prediction) -> dict[str, np.ndarray]:
        out = {}
        for n in self.names:
            if n == 'encoder':
                yh = self.encoder(pred)
            elif n == 'demand':
                yh = pred.demand
            else:
                yh = pred.analog[n]
            out[n] = (self.y[n] - yh) / self.sigma[n]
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

    def signal_costs(self, pred: Prediction, part: str = 'all', rho: dict | None = None) -> dict[str, float]:
        rho = self.rho(pred) if rho is None else rho
        return {n: float(np.sum(rho[n][self.mask[n][part]] ** 2)) for n in self.names}
