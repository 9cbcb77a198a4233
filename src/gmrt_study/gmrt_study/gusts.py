"""The two wind models of the study, as torque on the dish (gmrt_plant.wind underneath).

* ``davenport``: Gawronski's Davenport form with height and roughness: turbulence intensity
  sqrt(6 kappa), kappa = 1 / (2.5 ln(z / z0))^2 (14.7 % at z = 23.16 m, z0 = 0.03 m, the
  values the GMRT record was evaluated at), length scale L = 1200 m;
* ``record``: the gust spectrum fitted to the measured GMRT record: the record's turbulence
  intensity (1.09 / 3.15 = 34.6 %, taken as constant with speed) on the Davenport shape the
  record was fitted with.

Both: torque tau = k (V + v)|V + v| about the axis with k from the record's steady torque,
49 kN m at 3.15 m/s (k = 4938 N m/(m/s)^2), sampled and held every `dt`; the gust filter
starts in its stationary state, so a run has no wind transient.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from gmrt_plant.wind import DAVENPORT_LENGTH, GMRT_RECORD, WindCore, davenport_psd, turbulence_intensity

__all__ = ['GustModel', 'davenport_model', 'record_model', 'MODELS', 'KMH', 'model_by_name',
           'DEFAULT_HEIGHT', 'DEFAULT_ROUGHNESS']

KMH = 1.0 / 3.6                 # m/s per km/h
DEFAULT_HEIGHT = 23.16          # m, the height the GMRT record's Davenport spectrum was evaluated at
DEFAULT_ROUGHNESS = 0.03        # m, its roughness length
MODELS = ('record', 'davenport')


@dataclasses.dataclass(frozen=True)
class GustModel:
    """Gust level (turbulence intensity), length scale (m) and torque coefficient (N m/(m/s)^2)."""

    name: str
    turbulence: float
    length: float = DAVENPORT_LENGTH
    torque_coefficient: float = GMRT_RECORD.torque_coefficient

    def __post_init__(self):
        for f, lo in (('turbulence', 0.0), ('length', 1e-9), ('torque_coefficient', 0.0)):
            v = getattr(self, f)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= lo):
                raise ValueError(f'wind model {self.name}: {f} must be a finite number >= {lo:g}, got {v!r}')

    def torque(self, speed_kmh: float, seed: np.random.SeedSequence | int, dt: float, count: int
               ) -> tuple[np.ndarray, np.ndarray]:
        """(torque N m, wind speed m/s) for `count` samples held `dt` s each."""
        core = WindCore(speed_kmh * KMH, self.turbulence, self.torque_coefficient, seed, dt, self.length)
        return core.series(count)

    def mean_torque(self, speed_kmh: float) -> float:
        """E[k (V + v)^2] = k V^2 (1 + I^2) (N m)."""
        v = speed_kmh * KMH
        return self.torque_coefficient * v * v * (1.0 + self.turbulence ** 2)

    def torque_psd(self, f: np.ndarray, speed_kmh: float) -> np.ndarray:
        """One-sided PSD of the gust torque ((N m)^2/Hz), linearised: tau' = 2 k V v."""
        v = speed_kmh * KMH
        if v <= 0 or self.turbulence <= 0:
            return np.zeros_like(np.asarray(f, float))
        return (2 * self.torque_coefficient * v) ** 2 * davenport_psd(f, v, self.turbulence, self.length)

    def describe(self) -> dict:
        return {'name': self.name, 'turbulence': self.turbulence, 'length_m': self.length,
                'torque_coefficient_Nm_per_ms2': self.torque_coefficient}


def davenport_model(height: float = DEFAULT_HEIGHT, roughness: float = DEFAULT_ROUGHNESS,
                    turbulence: float | None = None, length: float = DAVENPORT_LENGTH,
                    torque_coefficient: float = GMRT_RECORD.torque_coefficient) -> GustModel:
    """Davenport with its parameters; `turbulence` overrides the height/roughness intensity."""
    ti = turbulence_intensity(height, roughness) if turbulence is None else turbulence
    return GustModel('davenport', ti, length, torque_coefficient)


def record_model(length: float = DAVENPORT_LENGTH,
                 torque_coefficient: float = GMRT_RECORD.torque_coefficient) -> GustModel:
    """The measured GMRT record's intensity on the Davenport shape."""
    return GustModel('record', GMRT_RECORD.turbulence, length, torque_coefficient)


def model_by_name(name: str, davenport: GustModel, record: GustModel) -> GustModel:
    return {'davenport': davenport, 'record': record}[name]
