"""The one adapter to the doctor's fitting engine (src/gmrt_doctor): replay, noise floors, residuals.

Everything gmrt_sysid needs from the doctor's engine goes through
:class:`Engine`, so that the engine can be re-pointed in one place. Used:

* ``gmrt_doctor.replay.resolve``: the current-loop bandwidth effect folded into the loop gain;
* ``gmrt_doctor.replay.SimCache`` and ``Replayer(rec, p, cache).run(p)``: the recording's
  inputs through the nonlinear closed loop for any parameter set (affine fast path for
  R_m, K_t, J_uc, J_c, K_ad, K_gp, forward_gain);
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

    def __init__(self, rec: Recording, p: AxisParams):
        rec.validate()
        self.rec = rec
        self.p0 = resolve(p)
        self.cache = SimCache()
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
