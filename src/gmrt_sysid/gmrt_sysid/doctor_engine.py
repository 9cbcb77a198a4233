"""The one adapter to the doctor's fitting engine (src/gmrt_doctor): replay, noise floors, residuals.

Everything gmrt_sysid needs from the doctor's engine goes through
:class:`Engine`, so that the engine can be re-pointed in one place. Used:

* ``gmrt_doctor.replay.resolve``: the current-loop bandwidth effect folded into the loop gain;
* ``gmrt_doctor.replay.SimCache(fast=False)`` and ``Replayer(rec, p, cache).run(p)``: the
  recording's inputs through the nonlinear closed loop for any parameter set. The cache's
  fast path is NOT used: it adds each parameter's derivative taken at the base set, which is
  exact for one parameter at a time but drops the cross terms when several move together
  (A[omega_uc, theta_c] = K_ad / J_uc: with J_uc x1.3 and K_ad x0.75 that entry comes out
  0.52 instead of 0.58 of nominal; the truth then costs 12.7e6 against 2.6e4 exactly, and
  a joint fit converges on the wrong model). Every parameter set is built in full (about
  1 s per simulation on a loaded machine instead of 0.2 s);
* ``gmrt_doctor.locate.noise_floors(rec, prediction)``: each signal's noise floor;
* ``gmrt_doctor.objective.Split(rec)`` and ``Objective(rec, sigma, split)`` with
  ``.rho(pred)``, ``.residuals(pred, part, rho)``, ``.names``, ``.y``, ``.mask``:
  noise-weighted residuals on interleaved training / held-out blocks;
* ``gmrt_doctor.fit.corr_time(rho, names)``: the residual's integrated autocorrelation time.
"""
from __future__ import annotations

import numpy as np

from gmrt_common.axis_params import AxisParams
from gmrt_doctor.fit import corr_time
from gmrt_doctor.locate import noise_floors
from gmrt_doctor.objective import Objective, Split
from gmrt_doctor.recording import Recording
from gmrt_doctor.replay import Replayer, SimCache, resolve

__all__ = ['Engine']


class Engine:
    """Replays one recording through parameter sets and weighs the residuals by the noise floors."""

    def __init__(self, rec: Recording, p: AxisParams, exact: bool = True):
        rec.validate()
        self.rec = rec
        self.p0 = resolve(p)
        self.cache = SimCache(fast=not exact)
        self.rp = Replayer(rec, self.p0, self.cache)
        self.nominal = self.rp.run(self.p0)
        self.sigma = noise_floors(rec, self.nominal)
        self.obj = Objective(rec, self.sigma, Split(rec))
        if rec.loop == 'position':
            self.rp.fit_theta0(self.p0, lambda pred: self.obj.cost(pred, 'train'))
            self.nominal = self.rp.run(self.p0)

    @property
    def names(self) -> list[str]:
        return list(self.obj.names)

    @property
    def runs(self) -> int:
        return self.cache.runs

    def predict(self, q: AxisParams):
        return self.rp.run(q)

    def rho(self, pred) -> dict[str, np.ndarray]:
        """Noise-weighted residuals (recorded - model) / floor, per signal, every sample."""
        return self.obj.rho(pred)

    def residuals(self, pred, part: str = 'train', rho=None) -> np.ndarray:
        return self.obj.residuals(pred, part, rho)

    def recorded(self, name: str) -> np.ndarray:
        return self.obj.y[name]

    def mask(self, name: str, part: str) -> np.ndarray:
        return self.obj.mask[name][part]

    def corr_time(self, rho) -> float:
        names = [n for n in self.names if n in self.rec.analog] or self.names
        return corr_time(rho, names)
