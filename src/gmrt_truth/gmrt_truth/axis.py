"""The truth's physical parameter set: the values of a params file (config/azimuth.yaml) as a
named vector (:data:`gmrt_truth.layout.PARAMS`), with every effect at its neutral value.

Only the *values* come from the project (``gmrt_common.params.load_params``); the
equations that use them are this package's own (:mod:`gmrt_truth.plant`).
"""
from __future__ import annotations

import math

import numpy as np

from .layout import N_PARAMS, P

__all__ = ['Axis', 'load_axis', 'ENCODER_BITS', 'DAC_BITS']

ENCODER_BITS = 17       # section 2.2.1
DAC_BITS = 12           # section 2.2.1


class Axis:
    """A parameter vector ``v`` plus the digital (servo-computer) settings, with named access.

    ``axis['K_t']`` reads, ``axis['K_t'] = 0.4`` writes; ``copy()`` before changing a shared one.
    """

    def __init__(self, v: np.ndarray, digital: dict):
        self.v = np.asarray(v, dtype=float)
        self.digital = dict(digital)

    def __getitem__(self, name: str) -> float:
        return float(self.v[P[name]])

    def __setitem__(self, name: str, value: float) -> None:
        self.v[P[name]] = float(value)

    def copy(self) -> 'Axis':
        return Axis(self.v.copy(), self.digital)

    # derived quantities of the printed circuit (used by effects and measurements)
    @property
    def dc_gain(self) -> float:
        """Closed current-loop DC gain I_a / V_cmd (A/V): the PI integrator balances its two inputs."""
        return self['k_ref'] * self['R24'] / (self['R23'] * self['R_shunt'])

    @property
    def v5_rail(self) -> float:
        """PI capacitor voltage (V) at which the amplifier reaches E_max (its input rail, 12 V x 1/forward_gain)."""
        return self['E_max'] / (self['K_amp'] * self['forward_gain'])

    @property
    def ratio(self) -> float:
        """Motor radians per dish radian (N N_s)."""
        return self['N'] * self['N_s']


def load_axis(config_path: str) -> Axis:
    """The nominal axis of a params file: every value of the project's model, effects neutral.

    The current-command clamp is the lower of the card's op-amp rail and the configured
    current limit (effects.current_saturation.I_max) over the loop's DC gain.
    """
    from gmrt_common.params import load_params
    p = load_params(config_path)
    if p.sim.load != 'antenna':
        raise ValueError(f'{config_path}: sim.load is {p.sim.load!r}; the truth simulates the antenna only')
    v = np.zeros(N_PARAMS)
    ax = Axis(v, {})
    m, cl, vl, me, e = p.motor, p.current_loop, p.velocity_loop, p.mechanics, p.effects
    for k in ('R_m', 'L_a', 'K_b', 'K_t', 'J_m', 'B_m', 'k_tacho'):
        ax[k] = getattr(m, k)
    ax['C5i'] = cl.C5
    for k in ('R22', 'C6', 'R23', 'R24', 'k_ref', 'R_shunt', 'K_amp', 'forward_gain', 'E_max'):
        ax[k] = getattr(cl, k)
    for k in ('R1', 'R2', 'R3', 'R4', 'C4', 'R25', 'R26', 'R27', 'R28', 'R66'):
        ax[k] = getattr(vl, k)
    ax['C5v'] = vl.C5
    ax['P1'] = vl.reference_pot
    ax['tacho_b'] = 1.0 if vl.tacho_b_connected else 0.0
    for k in ('J_g', 'J_c', 'J_uc', 'B_g', 'B_c', 'B_uc', 'K_mg', 'K_gp', 'K_ad', 'N', 'N_s'):
        ax[k] = getattr(me, k)
    ax['V_d_max'] = e.speed_saturation.V_max if e.speed_saturation.enabled else 1e9
    clamp = vl.V_cmd_max
    if e.current_saturation.enabled:
        clamp = min(clamp, e.current_saturation.I_max / ax.dc_gain)
    ax['V_clamp'] = clamp
    if e.coulomb_friction.enabled:
        ax['Tc_m'] = e.coulomb_friction.T_c
        ax['Ts_m'] = max(e.coulomb_friction.T_s, e.coulomb_friction.T_c)
    # neutral effect settings
    ax['bl_gp_kr'] = ax['bl_mg_kr'] = 1.0
    ax['soft_knee'] = 1.0
    ax['kt_p'] = 4.0
    ax['J_x'] = ax['J_y'] = 1.0
    if e.backlash.enabled and e.backlash.width > 0:
        ax['bl_gp_half'] = 0.5 * e.backlash.width
    if e.delay.enabled and e.delay.seconds > 0:
        raise ValueError(f'{config_path}: effects.delay is on; the truth takes a nominal config without a delay')
    if e.current_loop_bandwidth.enabled:
        raise ValueError(f'{config_path}: effects.current_loop_bandwidth is on; the truth takes the calibrated loop')
    pl = p.position_loop
    q = e.quantization
    ax.digital = {
        'T': pl.T, 'G21': pl.G21, 'T21': pl.T21, 'T22': pl.T22, 'T23': pl.T23,
        'error_scale': pl.error_scale, 'dac_range': pl.dac_range,
        'dac_bits': q.dac_bits if q.enabled else 0,            # 0: no quantization
        'encoder_bits': q.encoder_bits if q.enabled else 0,
        'encoder_rounding': False, 'encoder_offset': 0.0,     # truncating, index at zero
        'compute_delay': 0.0,                                  # s, DAC update after the encoder read
        'demand_delay': 0.0,                                   # s, whole velocity demand (DAC + test input)
        'test_delay': 0.0,                                     # s, test input only
    }
    return ax


def rad_per_count(bits: int) -> float:
    return 2.0 * math.pi / (1 << bits)
