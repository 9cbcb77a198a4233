"""The three closed loops as linear sampled systems with the wind torque as an input.

Each controller closed around the linear analog model of an antenna (gmrt_lqg.analysis:
the full card + MCC + armature + mechanics, no friction, no quantization), sampled at the
controller's own period with the wind torque held over a period:

* classical: G2 at position_loop.T (10 Hz), gmrt_lqg.analysis.classical_loop;
* LQG / LQG + integral: the sampled LQG at lqg.rate (20 Hz), designed on `design` (the
  nominal antenna by default: one controller for the fleet), gmrt_lqg.analysis.

From them: the wind-torque-to-pointing-error response (arcsec per N m, error = theta_ref -
theta_c), the margins at the DAC output, the bandwidth, and the error a gust spectrum
predicts: mean H(1) E[tau] and rms from the integral of |H|^2 S_tau.
"""
from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np

from gmrt_common.axis_params import AxisParams
from gmrt_common.params import replace
from gmrt_lqg.analysis import analog_plant, classical_loop, closed_loop_matrices, sampled_loop
from gmrt_lqg.discrete import DiscreteDesign, discrete_design
from gmrt_lqg.metrics import Margins, freqresp

__all__ = ['CONTROLLERS', 'ARCSEC', 'controller_params', 'design_of', 'WindLoop', 'wind_loop', 'Prediction',
           'predict']

CONTROLLERS = ('classical', 'LQG', 'LQG + integral')
ARCSEC = 180.0 / math.pi * 3600.0


def controller_params(p: AxisParams, controller: str) -> AxisParams:
    """The parameter set a controller runs with (LQG: integral action on/off, its own tick)."""
    if controller == 'classical':
        return p
    if controller not in CONTROLLERS:
        raise ValueError(f'controller must be one of {", ".join(CONTROLLERS)}, got {controller!r}')
    return replace(p, {'lqg.integral_action': controller == 'LQG + integral', 'position_loop.T': 1.0 / p.lqg.rate},
                   source=f'{controller} controller')


@functools.lru_cache(maxsize=16)
def _design(p: AxisParams) -> DiscreteDesign:
    return discrete_design(p)


def design_of(p: AxisParams, controller: str) -> DiscreteDesign | None:
    """The sampled LQG design for `controller` from parameter set `p` (None for classical)."""
    return None if controller == 'classical' else _design(controller_params(p, controller))


@dataclasses.dataclass(frozen=True)
class WindLoop:
    """One controller closed around one antenna: error response to wind torque, margins, bandwidth."""

    controller: str
    T: float
    A: np.ndarray
    Bw: np.ndarray
    Ce: np.ndarray               # error row, rad
    margins: Margins
    bandwidth_hz: float
    spectral_radius: float

    @property
    def stable(self) -> bool:
        return self.spectral_radius < 1.0

    def tf(self, f_hz: np.ndarray) -> np.ndarray:
        """Wind torque (N m, held over T) -> pointing error (arcsec), complex, at `f_hz`."""
        return freqresp(self.A, self.Bw, self.Ce, np.zeros((1, 1)), np.asarray(f_hz, float), self.T)[:, 0, 0] * ARCSEC

    def dc_gain(self) -> float:
        """Steady error per N m of constant torque (arcsec/(N m))."""
        n = self.A.shape[0]
        return float((self.Ce @ np.linalg.solve(np.eye(n) - self.A, self.Bw))[0, 0]) * ARCSEC


def wind_loop(p: AxisParams, controller: str, design: DiscreteDesign | None = None,
              n_freq: int = 800) -> WindLoop:
    """The linear sampled loop of `controller` on antenna `p` (LQG designed on `design`, default `p`);
    margins and bandwidth searched on `n_freq` log-spaced frequencies."""
    plant = analog_plant(p)
    if controller == 'classical':
        cl = classical_loop(p, plant)
        Ce = -cl.C[:1]
        ev = np.linalg.eigvals(cl.A)
        return WindLoop(controller, cl.T, cl.A, cl.B[:, 1:2], Ce, cl.margins(n_freq), cl.bandwidth_hz(n_freq),
                        float(np.max(np.abs(ev))))
    d = design if design is not None else design_of(p, controller)
    Acl, _, Bw, Ccl, _ = closed_loop_matrices(d, plant)
    sl = sampled_loop(d, plant, n_freq)
    return WindLoop(controller, d.T, Acl, Bw, -Ccl[1:2], sl.margins, sl.bandwidth_hz, sl.spectral_radius)


@dataclasses.dataclass(frozen=True)
class Prediction:
    """Linear prediction of the pointing error in a gust model at one speed (arcsec)."""

    mean: float
    gust_rms: float

    @property
    def rms(self) -> float:
        return math.hypot(self.mean, self.gust_rms)


def predict(loop: WindLoop, model, speeds_kmh, n: int = 2000) -> list[Prediction]:
    """For each speed: mean error H(1) E[tau] and gust rms sqrt(int |H|^2 S_tau df) of `loop` in
    `model` (gmrt_study.gusts), |H| evaluated once on `n` log-spaced frequencies up to Nyquist."""
    f = np.logspace(-7, math.log10(0.5 / loop.T * (1 - 1e-9)), n)
    H2 = np.abs(loop.tf(f)) ** 2
    dc = loop.dc_gain()
    out = []
    for v in speeds_kmh:
        if v <= 0:
            out.append(Prediction(0.0, 0.0))
            continue
        var = float(np.trapezoid(H2 * model.torque_psd(f, v) * f, np.log(f)))
        out.append(Prediction(dc * model.mean_torque(v), math.sqrt(max(var, 0.0))))
    return out


def run_margins(spec: dict, seed) -> dict:
    """gmrt_sweep run function: margins, bandwidth and the predicted wind error of one controller on
    one antenna (spec: the wind-study case fields, `speeds_kmh` as 'v1,v2,...')."""
    import warnings
    from gmrt_study.fleet import anti_resonance_hz
    from gmrt_study.gusts import GustModel
    from gmrt_study.runs import _params, simulator_for
    warnings.simplefilter('ignore')
    _, p = simulator_for(spec)
    c = spec['controller']
    base = p if spec['design'] == 'antenna' else _params(spec['design_config'], '[]', float(spec['h_s']))
    loop = wind_loop(p, c, design_of(base, c))
    model = GustModel(spec['wind_model'], float(spec['turbulence']), float(spec['length_m']),
                      float(spec['torque_coefficient']))
    speeds = [float(v) for v in str(spec['speeds_kmh']).split(',')]
    pr = predict(loop, model, speeds)
    m = loop.margins
    return {'phase_margin_deg': m.phase_margin_deg, 'gain_margin_db': m.gain_margin_db,
            'gain_margin_low_db': m.gain_margin_low_db, 'vector_margin': m.vector_margin,
            'delay_margin_s': m.delay_margin_s, 'crossover_hz': m.gain_crossover_hz,
            'bandwidth_hz': loop.bandwidth_hz, 'spectral_radius': loop.spectral_radius, 'stable': loop.stable,
            'dc_gain_arcsec_per_kNm': loop.dc_gain() * 1e3, 'anti_resonance_hz': anti_resonance_hz(p),
            'pred_mean_arcsec': np.array([x.mean for x in pr]), 'pred_gust_rms_arcsec': np.array([x.gust_rms for x in pr]),
            'pred_rms_arcsec': np.array([x.rms for x in pr])}
