"""Concealed effects: each family (the doctor's effect name) in several physical forms.

A :class:`Form` knows where in the chain it acts, which tests show it, how to draw
a magnitude (:meth:`Form.draw`, JSON-able params), how to put it into the truth
(:meth:`Form.apply` on the axis vector, the servo computer's settings or the DAQ),
and how to report it **in the doctor's terms, measured on the truth itself**
(:meth:`Form.physical`: the closed current-loop bandwidth of the truth's own loop, the
mean sliding friction at the motor, the current at which a limit acted, ...).

Ranges (a servo engineer would call each a real finding):

=========================  ===========================================================
coulomb_friction           total sliding friction at the motor 2-5 x the seed's 1.165 N m
backlash                   20-200 arcsec at the bull gear (another mesh referred to it)
current_loop_bandwidth     5-50 Hz closed loop (log-uniform); the PI-resistor form 24-60 Hz
current_saturation         limits 40-70 A (configured 80 A); foldback 55-80 A at rest
quantization               encoder 13-15 bits (17 configured); DAC 8-10 bits (12)
delay                      20-150 ms outside the velocity loop, 10-50 ms inside it
inertia, stiffness         J_uc / J_c / J_m, K_ad / K_gp / K_mg off by 20-50 % (either sign)
motor_resistance           R_m off by 20-50 %; hot and heating (effective +15-45 %); brush drop 3-8 V
torque_constant            K_t (or K_t and K_b) off by 20-50 %; saturating (I_sat 35-55 A: -25..-65 % at 80 A)
tacho_gain                 5-20 % (either sign); tacho_offset 20-80 mV; current_sense_gain 5-20 %
out_of_library             a 3-4 Hz structural mode, torque ripple, pinion eccentricity,
                           an amplifier dead zone, an unrecorded disturbance torque
=========================  ===========================================================
"""
from __future__ import annotations

import dataclasses
import math
from typing import Callable

import numpy as np

from .layout import Y

__all__ = ['Form', 'Setup', 'FORMS_BY_KEY', 'FAMILIES', 'FORMS', 'OUT_OF_LIBRARY', 'VELOCITY_TESTS',
           'POSITION_TESTS', 'ALL_TESTS', 'form', 'ARCSEC']

ARCSEC = math.pi / 180.0 / 3600.0
T_SEED = 1.165                       # N m, Table 2.2
VELOCITY_TESTS = ('velocity_step', 'log_sweep', 'prbs', 'staircase', 'composite')
POSITION_TESTS = ('position_step', 'position_ramp', 'tracking_gusts')
ALL_TESTS = VELOCITY_TESTS + POSITION_TESTS
#: tests with large currents (steps to near full current)
BIG_CURRENT_TESTS = ('velocity_step', 'prbs', 'staircase', 'composite')   # a position step stays under 30 A
#: tests with current-loop content (fast edges or a sweep to 20 Hz)
FAST_TESTS = ('velocity_step', 'log_sweep', 'prbs', 'staircase', 'composite')


@dataclasses.dataclass
class Setup:
    """What an effect may change besides the axis: the DAQ channels and the wind's recording."""

    daq_gain: dict = dataclasses.field(default_factory=dict)
    daq_offset: dict = dataclasses.field(default_factory=dict)
    wind_recorded: bool = True
    disturbance: dict | None = None       # an unrecorded wind on the dish (out of library)


@dataclasses.dataclass(frozen=True)
class Form:
    family: str
    name: str
    where: str                                        # where in the chain it acts
    tests: tuple[str, ...]
    draw: Callable                                    # rng -> params
    apply: Callable                                   # (axis, params, setup) -> None
    describe: Callable                                # params -> str
    physical: Callable                                # (nominal axis, truth axis, params, run) -> dict
    doctor: bool = False                              # the doctor's own parametrisation

    @property
    def key(self) -> str:
        return f'{self.family}/{self.name}'


def _u(rng, lo, hi):
    return float(rng.uniform(lo, hi))


def _logu(rng, lo, hi):
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


def _signed(rng, lo, hi):
    return float(rng.choice([-1.0, 1.0]) * rng.uniform(lo, hi))


def _sliding_mean(run, threshold=0.5):
    """Mean |friction torque| at the motor over the samples where it slides (N m)."""
    w = run.y[:, Y.omega_m]
    tf = np.abs(run.y[:, Y.tau_fm])
    m = np.abs(w) > threshold
    return float(np.mean(tf[m])) if m.any() else float('nan')


FORMS_LIST: list[Form] = []


def _add(**kw) -> None:
    FORMS_LIST.append(Form(**kw))


# ----------------------------------------------------------------------- coulomb_friction
def _fric_phys(nominal, ax, prm, run):
    referred = ax['Tc_c'] / ax.ratio
    out = {'T_c': _sliding_mean(run) + referred, 'T_s': max(ax['Ts_m'], ax['Tc_m']) + ax['Ts_c'] / ax.ratio}
    if ax['B_fx'] > 0:
        out['B_extra'] = ax['B_fx']
    return out


def _draw_coulomb(rng):
    tc = T_SEED * _u(rng, 2.0, 5.0)
    return {'T_c': tc, 'T_s': tc * _u(rng, 1.0, 1.3)}


def _apply_coulomb(ax, p, s):
    ax['Tc_m'], ax['Ts_m'] = p['T_c'], p['T_s']


_add(family='coulomb_friction', name='coulomb', doctor=True, tests=ALL_TESTS,
     where='motor shaft: Coulomb T_c with stiction T_s (the doctor\'s form)',
     draw=_draw_coulomb, apply=_apply_coulomb,
     describe=lambda p: f"Coulomb friction {p['T_c']:.2f} N m, stiction {p['T_s']:.2f} N m at the motor",
     physical=_fric_phys)


def _draw_stribeck(rng):
    tc = T_SEED * _u(rng, 2.0, 4.5)
    return {'T_c': tc, 'T_s': tc * _u(rng, 1.3, 2.0), 'w_s': _logu(rng, 0.5, 5.0)}


def _apply_stribeck(ax, p, s):
    ax['Tc_m'], ax['Ts_m'], ax['w_s'] = p['T_c'], p['T_s'], p['w_s']


_add(family='coulomb_friction', name='stribeck', tests=ALL_TESTS,
     where='motor shaft: Stribeck law T_c + (T_s - T_c) exp(-(w/w_s)^2), stick-slip at T_s',
     draw=_draw_stribeck, apply=_apply_stribeck,
     describe=lambda p: (f"Stribeck friction at the motor: {p['T_c']:.2f} N m sliding, {p['T_s']:.2f} N m "
                         f"at rest, Stribeck speed {p['w_s']:.2f} rad/s"),
     physical=_fric_phys)


def _draw_cv(rng):
    return {'T_c': T_SEED * _u(rng, 1.7, 4.0), 'B_extra': _logu(rng, 0.03, 0.12)}


def _apply_cv(ax, p, s):
    ax['Tc_m'] = ax['Ts_m'] = p['T_c']
    ax['B_fx'] = p['B_extra']


_add(family='coulomb_friction', name='coulomb_viscous', tests=ALL_TESTS,
     where='motor shaft: Coulomb T_c plus an extra viscous term B_extra w (worn gearbox, cold grease)',
     draw=_draw_cv, apply=_apply_cv,
     describe=lambda p: (f"Coulomb {p['T_c']:.2f} N m plus viscous {p['B_extra']:.3f} N m/(rad/s) at the motor "
                         f"({p['B_extra'] * 31.4:.1f} N m extra at 300 rpm)"),
     physical=_fric_phys)


def _draw_posdep(rng):
    on_dish = bool(rng.random() < 0.4)
    return {'T_c': T_SEED * _u(rng, 2.0, 5.0), 'amplitude': _u(rng, 0.2, 0.5),
            'on': 'dish' if on_dish else 'motor',
            'cycles_per_rad': (2 * math.pi / _u(rng, 0.5e-3, 2e-3)) if on_dish else float(rng.choice([1.0, 2.0])),
            'phase': _u(rng, 0.0, 2 * math.pi)}


def _apply_posdep(ax, p, s):
    ax['Tc_m'] = ax['Ts_m'] = p['T_c']
    ax['fp_a'], ax['fp_k'], ax['fp_phi'] = p['amplitude'], p['cycles_per_rad'], p['phase']
    ax['fp_dish'] = 1.0 if p['on'] == 'dish' else 0.0


_add(family='coulomb_friction', name='position_dependent', tests=ALL_TESTS,
     where='motor shaft: Coulomb level T_c (1 + a sin(k theta + phi)), periodic in the motor or the dish angle',
     draw=_draw_posdep, apply=_apply_posdep,
     describe=lambda p: (f"position-dependent Coulomb friction {p['T_c']:.2f} N m +-{100 * p['amplitude']:.0f} %, "
                         + (f"{p['cycles_per_rad']:.0f} cycles per motor radian" if p['on'] == 'motor' else
                            f"period {2 * math.pi / p['cycles_per_rad'] * 1e3:.2f} mrad of dish angle")),
     physical=_fric_phys)


def _draw_load(rng):
    extra = T_SEED * _u(rng, 1.0, 4.0)        # referred to the motor, on top of the motor's own
    return {'T_load_referred': extra, 'stiction_ratio': _u(rng, 1.0, 1.2)}


def _apply_load(ax, p, s):
    ax['Tc_c'] = p['T_load_referred'] * ax.ratio
    ax['Ts_c'] = ax['Tc_c'] * p['stiction_ratio']


_add(family='coulomb_friction', name='load_bearing', tests=ALL_TESTS,
     where='azimuth bearing: Coulomb friction with stiction on the dish (J_c), on top of the motor\'s own',
     draw=_draw_load, apply=_apply_load,
     describe=lambda p: (f"bearing friction on the dish, {p['T_load_referred']:.2f} N m referred to the motor "
                         f"(x N N_s at the dish), stiction x{p['stiction_ratio']:.2f}"),
     physical=_fric_phys)


# ----------------------------------------------------------------------- backlash
def _draw_bl(rng, softer=False, damping=False):
    p = {'width_arcsec': _u(rng, 20.0, 200.0)}
    if softer:
        p['contact_stiffness_ratio'] = _u(rng, 0.2, 0.6)
    if damping:
        p['contact_damping_ratio'] = _u(rng, 0.05, 0.25)
    return p


def _apply_bl_gp(ax, p, s):
    ax['bl_gp_half'] = 0.5 * p['width_arcsec'] * ARCSEC
    ax['bl_gp_kr'] = p.get('contact_stiffness_ratio', 1.0)
    k = ax['K_gp'] * ax['bl_gp_kr']
    z = p.get('contact_damping_ratio', 0.0)
    m_eff = ax['J_g'] * ax['N_s'] ** 2          # pinion inertia referred to the bull gear
    ax['bl_gp_C'] = 2.0 * z * math.sqrt(k * m_eff)


def _apply_bl_mg(ax, p, s):
    ax['bl_mg_half'] = 0.5 * p['width_arcsec'] * ARCSEC * ax['N_s']   # at the pinion shaft
    ax['bl_mg_kr'] = p.get('contact_stiffness_ratio', 1.0)
    k = ax['K_mg'] * ax['bl_mg_kr']
    z = p.get('contact_damping_ratio', 0.0)
    m_eff = ax['J_m'] * ax['N'] ** 2              # motor inertia referred to the gearbox output
    ax['bl_mg_C'] = 2.0 * z * math.sqrt(k * m_eff)


def _bl_phys(nominal, ax, prm, run):
    out = {'width': prm['width_arcsec'] * ARCSEC, 'width_arcsec': prm['width_arcsec']}
    if ax['bl_gp_half'] > 0:
        out['contact_stiffness'] = ax['K_gp'] * ax['bl_gp_kr']
        out['contact_damping'] = ax['bl_gp_C']
    else:
        out['width_at_gearbox_output'] = 2 * ax['bl_mg_half']
        out['contact_stiffness'] = ax['K_mg'] * ax['bl_mg_kr']
        out['contact_damping'] = ax['bl_mg_C']
    return out


BACKLASH_TESTS = VELOCITY_TESTS + ('position_step', 'tracking_gusts')
_add(family='backlash', name='bull_gear', doctor=True, tests=BACKLASH_TESTS,
     where='pinion / bull-gear mesh: dead band with contact stiffness K_gp (the doctor\'s form)',
     draw=_draw_bl, apply=_apply_bl_gp,
     describe=lambda p: f"backlash {p['width_arcsec']:.0f} arcsec in the pinion / bull-gear mesh",
     physical=_bl_phys)
_add(family='backlash', name='bull_gear_contact', tests=BACKLASH_TESTS,
     where='pinion / bull-gear mesh: dead band, softer tooth contact (0.2-0.6 K_gp) with contact damping',
     draw=lambda rng: _draw_bl(rng, softer=True, damping=True), apply=_apply_bl_gp,
     describe=lambda p: (f"backlash {p['width_arcsec']:.0f} arcsec at the bull gear, contact stiffness "
                         f"{p['contact_stiffness_ratio']:.2f} K_gp, damping ratio {p['contact_damping_ratio']:.2f}"),
     physical=_bl_phys)
_add(family='backlash', name='gearbox', tests=BACKLASH_TESTS,
     where='gearbox (motor to pinion, K_mg): dead band with contact damping; width referred to the bull gear',
     draw=lambda rng: _draw_bl(rng, damping=True), apply=_apply_bl_mg,
     describe=lambda p: (f"backlash in the gearbox, {p['width_arcsec']:.0f} arcsec referred to the bull gear "
                         f"({p['width_arcsec'] * 12.6:.0f} arcsec at the pinion shaft)"),
     physical=_bl_phys)


# ----------------------------------------------------------------------- current_loop_bandwidth
def _bw_target(rng):
    return {'bandwidth_target_hz': _logu(rng, 5.0, 50.0)}


def _solve(ax, key, target, lo, hi, scale='rel'):
    """Solve parameter `key` (a factor on its nominal value, or absolute) for the target bandwidth."""
    from scipy.optimize import brentq
    from .measure import current_loop_bandwidth
    base = ax[key]

    def setv(v):
        q = ax.copy()
        q[key] = base * v if scale == 'rel' else v
        return q

    def err(lv):
        return math.log(current_loop_bandwidth(setv(math.exp(lv)))) - math.log(target)

    lv = brentq(err, math.log(lo), math.log(hi), xtol=1e-5)
    return math.exp(lv)


def _apply_bw(key, lo, hi, scale, label):
    def apply(ax, p, s):
        if label not in p:       # solved once and kept in the params (deterministic)
            p[label] = _solve(ax, key, p['bandwidth_target_hz'], lo, hi, scale)
        ax[key] = ax[key] * p[label] if scale == 'rel' else p[label]
    return apply


def _bw_phys(nominal, ax, prm, run):
    from .measure import current_loop_bandwidth, phase_45_frequency
    return {'bandwidth_hz': current_loop_bandwidth(ax), 'f_minus45deg_hz': phase_45_frequency(ax),
            'nominal_bandwidth_hz': current_loop_bandwidth(nominal)}


_add(family='current_loop_bandwidth', name='inductance', tests=FAST_TESTS,
     where='armature: higher inductance L_a (eq 2.1) slows the closed current loop',
     draw=_bw_target, apply=_apply_bw('L_a', 1.0, 1000.0, 'rel', 'L_a_factor'),
     describe=lambda p: (f"armature inductance x{p.get('L_a_factor', float('nan')):.1f}: closed current loop "
                         f"{p['bandwidth_target_hz']:.1f} Hz"),
     physical=_bw_phys)
_add(family='current_loop_bandwidth', name='amplifier_lag', tests=FAST_TESTS,
     where='SCR amplifier: a first-order lag tau_amp between the PI output and the armature voltage',
     draw=_bw_target, apply=_apply_bw('tau_amp', 1e-4, 2.0, 'abs', 'tau_amp_s'),
     describe=lambda p: (f"amplifier lag {1e3 * p.get('tau_amp_s', float('nan')):.0f} ms: closed current loop "
                         f"{p['bandwidth_target_hz']:.1f} Hz"),
     physical=_bw_phys)


def _draw_r22(rng):
    return {'R22_factor': _u(rng, 0.15, 0.5)}


def _apply_r22(ax, p, s):
    ax['R22'] = ax['R22'] * p['R22_factor']


_add(family='current_loop_bandwidth', name='pi_resistor', tests=FAST_TESTS,
     where='MCC PI: the proportional resistor R22 lower (a lower PI gain; eq 2.4)',
     draw=_draw_r22, apply=_apply_r22,
     describe=lambda p: f"MCC PI resistor R22 x{p['R22_factor']:.2f} (lower proportional gain)",
     physical=_bw_phys)
_add(family='current_loop_bandwidth', name='forward_gain', doctor=True, tests=FAST_TESTS,
     where='the loop-gain factor at the PI output lower (the doctor\'s form; its -3 dB point runs continuously '
           'to 17 Hz, then jumps to 140 Hz at half the gain, so the target is drawn in 5-16 Hz)',
     draw=lambda rng: {'bandwidth_target_hz': _logu(rng, 5.0, 16.0)},
     apply=_apply_bw('forward_gain', 1e-3, 1.0, 'rel', 'forward_gain_factor'),
     describe=lambda p: (f"current-loop gain x{p.get('forward_gain_factor', float('nan')):.3f}: closed loop "
                         f"{p['bandwidth_target_hz']:.1f} Hz"),
     physical=_bw_phys)


# ----------------------------------------------------------------------- current_saturation
def _limit_active(ax, run):
    """(mask of limiting samples, limit in A at each of them) for the form in `ax`."""
    y = run.y
    dcg = ax.dc_gain
    kind = ax['lim_kind']
    if kind == 1.0:
        m = np.abs(y[:, Y.I_a]) > ax['I_lim']
        return m, np.full(m.sum(), ax['I_lim'])
    if kind in (2.0, 3.0):
        m = np.abs(y[:, Y.V_mcc]) < np.abs(y[:, Y.V_cmd]) - 1e-9
        return m, dcg * np.abs(y[m, Y.V_mcc])
    m = np.abs(y[:, Y.V_cmd]) >= ax['V_clamp'] - 1e-9
    return m, np.full(m.sum(), ax['V_clamp'] * dcg)


def _sat_phys(nominal, ax, prm, run):
    m, lim = _limit_active(ax, run)
    dt = float(run.t[1] - run.t[0])
    kind = ax['lim_kind']
    if kind == 2.0:        # soft: the highest current the command reached while limited
        i_max = float(lim.max()) if lim.size else ax['I_lim']
    elif kind == 1.0 and m.any():     # the armature limiter: the current it held (threshold + its droop)
        i_max = float(np.mean(np.abs(run.y[m, Y.I_a])))
    elif lim.size:
        i_max = float(np.mean(lim))
    else:
        i_max = ax['I_lim'] if kind else ax['V_clamp'] * ax.dc_gain
    out = {'I_max': i_max, 'active_s': float(m.sum() * dt), 'I_peak': float(np.max(np.abs(run.y[:, Y.I_a])))}
    if kind:
        out['I_threshold'] = ax['I_lim']
    return out


def _draw_ilim(rng):
    return {'I_max': _u(rng, 40.0, 70.0)}


def _apply_clamp(ax, p, s):
    ax['V_clamp'] = min(ax['V_clamp'], p['I_max'] / ax.dc_gain)


_add(family='current_saturation', name='command_clamp', doctor=True, tests=BIG_CURRENT_TESTS,
     where='hard clamp of the current command at the card output (the doctor\'s form; cmd A shows it)',
     draw=_draw_ilim, apply=_apply_clamp,
     describe=lambda p: f"current-command clamp at {p['I_max']:.1f} A", physical=_sat_phys)


def _apply_limiter(kind, keys):
    """Apply an MCC-side limiter of `kind` (1 armature, 2 soft, 3 foldback): params -> axis entries."""
    def apply(ax, p, s):
        ax['lim_kind'] = kind
        for pk, ak in keys.items():
            ax[ak] = p[pk]
    return apply


_add(family='current_saturation', name='armature_limit', tests=BIG_CURRENT_TESTS,
     where='the amplifier\'s own fast current limiter on the armature current (E_a cut back above I_max)',
     draw=lambda rng: {'I_max': _u(rng, 40.0, 70.0), 'limiter_gain': _u(rng, 10.0, 25.0)},
     apply=_apply_limiter(1.0, {'I_max': 'I_lim', 'limiter_gain': 'G_lim'}),
     describe=lambda p: f"armature-current limiter at {p['I_max']:.1f} A ({p['limiter_gain']:.0f} V/A)",
     physical=_sat_phys)
_add(family='current_saturation', name='soft_limit', tests=BIG_CURRENT_TESTS,
     where='soft (tanh above a knee) limit of the current command at the MCC input (cmd A does not show it)',
     draw=lambda rng: {'I_asymptote': _u(rng, 45.0, 75.0), 'knee': _u(rng, 0.6, 0.85)},
     apply=_apply_limiter(2.0, {'I_asymptote': 'I_lim', 'knee': 'soft_knee'}),
     describe=lambda p: (f"soft current limit: linear to {p['knee'] * p['I_asymptote']:.0f} A, tanh towards "
                         f"{p['I_asymptote']:.0f} A"),
     physical=_sat_phys)
_add(family='current_saturation', name='foldback', tests=BIG_CURRENT_TESTS,
     where='speed-dependent current limit at the MCC input: max(floor, I_0 - slope |w_m|)',
     draw=lambda rng: {'I_0': _u(rng, 55.0, 80.0), 'slope': _u(rng, 0.2, 0.5), 'floor': _u(rng, 25.0, 35.0)},
     apply=_apply_limiter(3.0, {'I_0': 'I_lim', 'slope': 'fold_k', 'floor': 'fold_floor'}),
     describe=lambda p: (f"foldback current limit {p['I_0']:.0f} A at rest, -{p['slope']:.2f} A per rad/s of motor "
                         f"speed, floor {p['floor']:.0f} A"),
     physical=_sat_phys)


# ----------------------------------------------------------------------- quantization
def _draw_enc(rng):
    return {'encoder_bits': int(rng.integers(13, 16))}


def _draw_enc_round(rng):
    return {'encoder_bits': int(rng.integers(13, 16)), 'index_offset_counts': _u(rng, -0.5, 0.5)}


def _apply_enc(ax, p, s):
    ax.digital['encoder_bits'] = p['encoder_bits']
    if 'index_offset_counts' in p:
        ax.digital['encoder_rounding'] = True
        ax.digital['encoder_offset'] = p['index_offset_counts']


def _enc_phys(nominal, ax, prm, run):
    b = prm['encoder_bits']
    out = {'encoder_bits': b, 'lsb': 2 * math.pi / (1 << b)}
    if 'index_offset_counts' in prm:
        out['index_offset_counts'] = prm['index_offset_counts']
        out['rounding'] = True
    return out


_add(family='quantization', name='encoder_truncating', doctor=True, tests=ALL_TESTS,
     where='a coarser absolute encoder, truncating (the doctor\'s form)',
     draw=_draw_enc, apply=_apply_enc,
     describe=lambda p: f"{p['encoder_bits']}-bit encoder (truncating)", physical=_enc_phys)
_add(family='quantization', name='encoder_rounding', tests=ALL_TESTS,
     where='a coarser encoder that rounds, its index off by a fraction of a count',
     draw=_draw_enc_round, apply=_apply_enc,
     describe=lambda p: (f"{p['encoder_bits']}-bit encoder, rounding, index offset "
                         f"{p['index_offset_counts']:+.2f} count"), physical=_enc_phys)


def _apply_dac(ax, p, s):
    ax.digital['dac_bits'] = p['dac_bits']


_add(family='quantization', name='dac_coarse', tests=POSITION_TESTS,
     where='a coarser DAC at the servo computer\'s output (position-loop tests)',
     draw=lambda rng: {'dac_bits': int(rng.integers(8, 11))}, apply=_apply_dac,
     describe=lambda p: f"{p['dac_bits']}-bit DAC (12 configured)",
     physical=lambda n, ax, p, r: {'dac_bits': p['dac_bits'], 'dac_lsb_V': 20.0 / (1 << p['dac_bits'])})


# ----------------------------------------------------------------------- delay
def _delay_phys(nominal, ax, prm, run):
    return {'seconds': prm['seconds']}


def _apply_delay(key, digital):
    def apply(ax, p, s):
        if digital:
            ax.digital[key] = p['seconds']
        else:
            ax[key] = p['seconds']
    return apply


# (name, where, tests, range s, the setting, in the servo computer's settings?, label); inside the velocity
# loop 10-50 ms (above ~60 ms the loop goes unstable), outside it 20-150 ms. A steady track shows no delay.
DELAY_TESTS = VELOCITY_TESTS + ('position_step',)
for _name, _where, _tests, _rng, _key, _dig, _label in (
        ('velocity_demand', 'transport delay of the whole velocity demand (DAC + test input) into the card '
         '(the doctor\'s form)', DELAY_TESTS, (0.02, 0.15), 'demand_delay', True, 'velocity-demand delay'),
        ('test_input', 'the test-input path only (the generator\'s signal reaches the card late; its recording '
         'does not)', VELOCITY_TESTS, (0.02, 0.15), 'test_delay', True, 'test-input path delay'),
        ('tacho_feedback', 'the tacho feedback to the card (inside the velocity loop; the recorded tacho is not '
         'delayed)', DELAY_TESTS, (0.01, 0.05), 'd_tacho', False, 'tacho-feedback delay'),
        ('current_command', 'the current command from the card to the MCC (inside the velocity loop; cmd A is '
         'recorded before it)', DELAY_TESTS, (0.01, 0.05), 'd_cmd', False, 'current-command delay'),
        ('computation', 'the servo computer: the DAC is written some time after the encoder is read',
         ('position_step',), (0.02, 0.09), 'compute_delay', True, 'position-loop computation delay')):
    _add(family='delay', name=_name, doctor=_name == 'velocity_demand', tests=_tests, where=_where,
         draw=(lambda lo, hi: lambda rng: {'seconds': _u(rng, lo, hi)})(*_rng), apply=_apply_delay(_key, _dig),
         describe=(lambda label: lambda p: f"{label} {1e3 * p['seconds']:.0f} ms")(_label), physical=_delay_phys)


# ----------------------------------------------------------------------- parameter deviations
def _dev_draw(rng):
    return {'factor': 1.0 + _signed(rng, 0.2, 0.5)}


def _dev_apply(key):
    def apply(ax, p, s):
        ax[key] = ax[key] * p['factor']
    return apply


def _dev_phys(key):
    def phys(nominal, ax, p, run):
        return {'parameter': key, 'deviation': p['factor'] - 1.0, 'value': ax[key], 'nominal': nominal[key]}
    return phys


DEV_TESTS = {'inertia': VELOCITY_TESTS + ('position_step',), 'stiffness': VELOCITY_TESTS,
             'motor_resistance': FAST_TESTS + ('position_step',), 'torque_constant': ALL_TESTS}
for fam, keys, doctor_keys, what in (
        ('inertia', ('J_uc', 'J_c', 'J_m'), ('J_uc', 'J_c'), {'J_uc': 'uncontrolled inertia (quadripod, feed)',
                                                             'J_c': 'controlled inertia (slew ring, yoke, dish)',
                                                             'J_m': 'motor + gearbox inertia'}),
        ('stiffness', ('K_ad', 'K_gp', 'K_mg'), ('K_ad', 'K_gp'), {'K_ad': 'quadripod stiffness',
                                                                  'K_gp': 'slew-ring (pinion / bull gear) stiffness',
                                                                  'K_mg': 'motor-to-pinion (gearbox) stiffness'}),
        ('motor_resistance', ('R_m',), ('R_m',), {'R_m': 'armature resistance (constant)'}),
        ('torque_constant', ('K_t',), ('K_t',), {'K_t': 'torque constant alone'})):
    for key in keys:
        _add(family=fam, name=key if fam in ('inertia', 'stiffness') else ('constant' if fam == 'motor_resistance'
                                                                            else 'K_t'),
             doctor=key in doctor_keys, tests=DEV_TESTS[fam], where=what[key], draw=_dev_draw, apply=_dev_apply(key),
             describe=(lambda k: lambda p: f"{k} x{p['factor']:.3f} ({100 * (p['factor'] - 1):+.0f} %)")(key),
             physical=_dev_phys(key))


def _draw_hardening(rng):
    return {'small_signal_ratio': _u(rng, 0.4, 0.7), 'd_h_urad': _u(rng, 20.0, 80.0)}


def _apply_hardening(ax, p, s):
    ax['bl_gp_kr'] = p['small_signal_ratio']
    ax['gp_dh'] = p['d_h_urad'] * 1e-6


def _hardening_phys(nominal, ax, p, run):
    d = run.y[:, Y.theta_g] / ax['N_s'] - run.y[:, Y.theta_c]
    tangent = p['small_signal_ratio'] * (1.0 + 3.0 * (d / ax['gp_dh']) ** 2)
    k = float(np.mean(tangent))
    return {'parameter': 'K_gp', 'deviation': k - 1.0, 'value': ax['K_gp'] * k,
            'nominal': nominal['K_gp'], 'deviation_small_signal': p['small_signal_ratio'] - 1.0,
            'note': 'deviation: the time-mean of the tangent mesh stiffness over the test, relative to K_gp'}


_add(family='stiffness', name='mesh_hardening', tests=VELOCITY_TESTS,
     where='pinion / bull-gear mesh stiffness rising with the transmitted torque (Hertzian contact): '
           'K (1 + 3 (d/d_h)^2) tangent, soft at small load',
     draw=_draw_hardening, apply=_apply_hardening,
     describe=lambda p: (f"mesh stiffness {p['small_signal_ratio']:.2f} K_gp at small load, hardening over "
                         f"{p['d_h_urad']:.0f} urad of mesh twist"),
     physical=_hardening_phys)


def _draw_thermal(rng):
    return {'start_rise': _u(rng, 0.12, 0.35), 'R_th': _u(rng, 0.05, 0.2), 'tau_th': _u(rng, 30.0, 120.0)}


def _apply_thermal(ax, p, s):
    alpha = 0.00393                                  # 1/K, copper
    ax['alpha_cu'], ax['R_th'], ax['tau_th'] = alpha, p['R_th'], p['tau_th']
    ax.digital['dT0'] = p['start_rise'] / alpha


def _thermal_phys(nominal, ax, p, run):
    I = run.y[:, Y.I_a]
    r = 1.0 + ax['alpha_cu'] * run.y[:, Y.dT]
    w = I * I
    eff = float(np.sum(r * w) / np.sum(w)) if np.sum(w) > 0 else float(r.mean())
    return {'parameter': 'R_m', 'deviation': eff - 1.0, 'value': ax['R_m'] * eff, 'nominal': nominal['R_m'],
            'deviation_start': float(r[0] - 1.0), 'deviation_end': float(r[-1] - 1.0),
            'note': 'deviation: the I^2-weighted mean of R(t) / R_m over the test (what a constant R_m would fit)'}


_add(family='motor_resistance', name='thermal', tests=FAST_TESTS + ('position_step',),
     where='armature resistance of a hot, heating winding: R_m (1 + alpha dT), dT from I^2 R with a thermal time '
           'constant',
     draw=_draw_thermal, apply=_apply_thermal,
     describe=lambda p: (f"hot winding: R_m +{100 * p['start_rise']:.0f} % at the start, heating "
                         f"{p['R_th']:.2f} K/W over {p['tau_th']:.0f} s"),
     physical=_thermal_phys)


def _draw_brush(rng):
    return {'V_brush': _u(rng, 3.0, 8.0), 'I_knee': _u(rng, 0.5, 2.0)}


def _apply_brush(ax, p, s):
    ax['V_brush'], ax['I_brush'] = p['V_brush'], p['I_knee']


def _brush_phys(nominal, ax, p, run):
    I = run.y[:, Y.I_a]
    v = ax['V_brush'] * np.tanh(I / ax['I_brush'])
    w = np.sum(I * I)
    dr = float(np.sum(v * I) / w) if w > 0 else 0.0      # least squares: the resistance that drops the same
    return {'parameter': 'R_m', 'deviation': dr / nominal['R_m'], 'value': nominal['R_m'] + dr,
            'nominal': nominal['R_m'], 'I_rms': float(np.sqrt(np.mean(I * I))),
            'note': 'deviation: the resistance a linear fit of the brush drop over this test gives, relative to R_m'}


_add(family='motor_resistance', name='brush_drop', tests=FAST_TESTS + ('position_step',),
     where='worn brushes / commutator film: a contact drop V_b tanh(I / I_knee) in the armature circuit, '
           'almost independent of the current (a resistance that looks larger at small currents)',
     draw=_draw_brush, apply=_apply_brush,
     describe=lambda p: f"brush contact drop {p['V_brush']:.1f} V (knee {p['I_knee']:.1f} A)",
     physical=_brush_phys)


def _apply_flux(ax, p, s):
    ax['K_t'] = ax['K_t'] * p['factor']
    ax['K_b'] = ax['K_b'] * p['factor']


_add(family='torque_constant', name='flux', tests=ALL_TESTS,
     where='field flux changed: K_t and the back-EMF constant K_b together',
     draw=_dev_draw, apply=_apply_flux,
     describe=lambda p: f"motor flux x{p['factor']:.3f}: K_t and K_b {100 * (p['factor'] - 1):+.0f} %",
     physical=lambda n, ax, p, r: {'parameter': 'K_t', 'deviation': p['factor'] - 1.0, 'value': ax['K_t'],
                                   'nominal': n['K_t'], 'K_b_deviation': p['factor'] - 1.0})


def _draw_ktsat(rng):
    return {'I_sat': _u(rng, 35.0, 55.0), 'exponent': _u(rng, 2.0, 3.0)}


def _apply_ktsat(ax, p, s):
    ax['I_sat'], ax['kt_p'] = p['I_sat'], p['exponent']


def _ktsat_phys(nominal, ax, p, run):
    I = np.abs(run.y[:, Y.I_a])
    f = 1.0 / (1.0 + (I / ax['I_sat']) ** ax['kt_p']) ** (1.0 / ax['kt_p'])
    w = I * I
    eff = float(np.sum(f * w) / np.sum(w)) if np.sum(w) > 0 else 1.0
    ipk = float(I.max())
    return {'parameter': 'K_t', 'deviation': eff - 1.0, 'value': ax['K_t'] * eff, 'nominal': nominal['K_t'],
            'deviation_at_peak': float(1.0 / (1.0 + (ipk / ax['I_sat']) ** ax['kt_p']) ** (1.0 / ax['kt_p']) - 1.0),
            'I_peak': ipk,
            'note': 'deviation: the I^2-weighted mean of K_t(I) / K_t over the test (what a constant K_t would fit)'}


_add(family='torque_constant', name='saturation', tests=BIG_CURRENT_TESTS,
     where='magnetic saturation: K_t(I) = K_t / (1 + (|I| / I_sat)^p)^(1/p), falling at high current',
     draw=_draw_ktsat, apply=_apply_ktsat,
     describe=lambda p: f"torque constant saturating above ~{p['I_sat']:.0f} A (exponent {p['exponent']:.1f})",
     physical=_ktsat_phys)


# ----------------------------------------------------------------------- sensors
def _gain_draw(rng):
    return {'gain': 1.0 + _signed(rng, 0.05, 0.2)}


def _offset_draw(rng):
    return {'offset_V': _signed(rng, 0.02, 0.08)}


def _tacho_loop(ax, p, s):
    ax['gA_loop'] = p['gain'] - 1.0


def _daq(key, channel):
    def apply(ax, p, s):
        if key == 'gain':
            s.daq_gain[channel] = p['gain']
        else:
            s.daq_offset[channel] = p['offset_V']
    return apply


def _gain_phys(n, ax, p, r):
    return {'gain': p['gain'], 'deviation': p['gain'] - 1.0}


_add(family='tacho_gain', name='tacho', tests=ALL_TESTS,
     where='tacho A itself (its V per rad/s): the card sees it and so does the DAQ',
     draw=_gain_draw, apply=_tacho_loop,
     describe=lambda p: f"tacho A gain x{p['gain']:.3f} (in the loop and in the recording)", physical=_gain_phys)
_add(family='tacho_gain', name='daq_channel', tests=ALL_TESTS,
     where='the DAQ channel of tacho A only (the motion is nominal)',
     draw=_gain_draw, apply=_daq('gain', 'V_tacho'),
     describe=lambda p: f"tacho-A DAQ channel scale x{p['gain']:.3f}", physical=_gain_phys)


def _tacho_off(ax, p, s):
    ax['offA_loop'] = p['offset_V']


_add(family='tacho_offset', name='tacho', tests=ALL_TESTS,
     where='tacho A offset feeding the card (the loop drives the motor to cancel it)',
     draw=_offset_draw, apply=_tacho_off,
     describe=lambda p: f"tacho A offset {1e3 * p['offset_V']:+.0f} mV (in the loop)",
     physical=lambda n, ax, p, r: {'offset_V': p['offset_V']})
_add(family='tacho_offset', name='daq_channel', tests=ALL_TESTS,
     where='offset of the DAQ channel of tacho A only',
     draw=_offset_draw, apply=_daq('offset', 'V_tacho'),
     describe=lambda p: f"tacho-A DAQ channel offset {1e3 * p['offset_V']:+.0f} mV",
     physical=lambda n, ax, p, r: {'offset_V': p['offset_V']})


def _cs_loop(ax, p, s):
    ax['gcs_loop'] = p['gain'] - 1.0


_add(family='current_sense_gain', name='mcc_sense', tests=ALL_TESTS,
     where='the MCC\'s current sense (shunt amplifier): the PI regulates the sensed current, and the current pin '
           'the DAQ reads is the same sense',
     draw=_gain_draw, apply=_cs_loop,
     describe=lambda p: f"MCC current-sense gain x{p['gain']:.3f} (the loop regulates the sensed current)",
     physical=_gain_phys)
_add(family='current_sense_gain', name='daq_channel', tests=ALL_TESTS,
     where='the DAQ channel of the motor current only',
     draw=_gain_draw, apply=_daq('gain', 'I_a'),
     describe=lambda p: f"current DAQ channel scale x{p['gain']:.3f}", physical=_gain_phys)


# ----------------------------------------------------------------------- out of library
def _draw_mode(rng):
    return {'frequency_hz': _u(rng, 3.0, 4.0), 'mass_ratio': _u(rng, 0.3, 1.0), 'damping_ratio': _u(rng, 0.02, 0.05)}


def _apply_mode(ax, p, s):
    jy = p['mass_ratio'] * ax['J_c']
    ky = jy * (2 * math.pi * p['frequency_hz']) ** 2
    ax['J_y'], ax['K_y'], ax['B_y'] = jy, ky, 2 * p['damping_ratio'] * math.sqrt(ky * jy)


def _draw_mount(rng):
    return {'frequency_hz': _u(rng, 3.0, 4.0), 'frame_inertia': _u(rng, 0.3, 1.0), 'damping_ratio': _u(rng, 0.02, 0.04)}


def _apply_mount(ax, p, s):
    jx = p['frame_inertia']
    kx = jx * (2 * math.pi * p['frequency_hz']) ** 2
    ax['J_x'], ax['K_x'], ax['B_x'] = jx, kx, 2 * p['damping_ratio'] * math.sqrt(kx * jx)


def _draw_ripple(rng):
    return {'amplitude_Nm': _u(rng, 1.0, 3.0), 'cycles_per_rev': int(rng.integers(2, 7)), 'phase': _u(rng, 0, 6.283)}


def _apply_ripple(ax, p, s):
    ax['cog_a'], ax['cog_n'], ax['cog_phi'] = p['amplitude_Nm'], p['cycles_per_rev'], p['phase']


def _apply_ecc(ax, p, s):
    ax['ecc_a'], ax['ecc_phi'] = p['amplitude_arcsec'] * ARCSEC, p['phase']


def _apply_dz(ax, p, s):
    ax['E_dz'] = p['dead_zone_V']


def _draw_dist(rng):
    return {'mean_speed': _u(rng, 5.0, 12.0), 'turbulence': _u(rng, 0.1, 0.2), 'k_w': _u(rng, 600.0, 1500.0),
            'seed': int(rng.integers(1 << 30))}


def _apply_dist(ax, p, s):
    s.disturbance = dict(p)
    s.wind_recorded = False


OUT_OF_LIBRARY = 'out_of_library'
_add(family=OUT_OF_LIBRARY, name='structural_mode', tests=VELOCITY_TESTS,
     where='an unmodelled structural mode near 3-4 Hz: an appendage of the dish (feed legs, counterweight arm) '
           'on its own spring; below its frequency it moves with the dish',
     draw=_draw_mode, apply=_apply_mode,
     describe=lambda p: (f"structural mode {p['frequency_hz']:.2f} Hz: an appendage of {100 * p['mass_ratio']:.0f} % "
                         f"of J_c, damping {p['damping_ratio']:.3f}"),
     physical=lambda n, ax, p, r: dict(p))
_add(family=OUT_OF_LIBRARY, name='motor_mount_mode', tests=VELOCITY_TESTS,
     where='a 3-4 Hz mode of the motor frame on a resilient torque arm: the tacho (on the frame) and the back-EMF '
           'see the rotor speed relative to the frame, which takes the torque reaction',
     draw=_draw_mount, apply=_apply_mount,
     describe=lambda p: (f"motor-mount mode {p['frequency_hz']:.2f} Hz: frame {p['frame_inertia']:.2f} kg m^2, "
                         f"damping {p['damping_ratio']:.3f}"),
     physical=lambda n, ax, p, r: dict(p))
_add(family=OUT_OF_LIBRARY, name='torque_ripple', tests=VELOCITY_TESTS + ('position_step',),
     where='torque ripple / cogging periodic in the motor angle',
     draw=_draw_ripple, apply=_apply_ripple,
     describe=lambda p: f"torque ripple {p['amplitude_Nm']:.1f} N m, {p['cycles_per_rev']} per motor revolution",
     physical=lambda n, ax, p, r: dict(p))
_add(family=OUT_OF_LIBRARY, name='pinion_eccentricity', tests=VELOCITY_TESTS + POSITION_TESTS,
     where='an eccentric pinion: transmission error once per pinion revolution',
     draw=lambda rng: {'amplitude_arcsec': _u(rng, 20.0, 60.0), 'phase': _u(rng, 0, 6.283)}, apply=_apply_ecc,
     describe=lambda p: f"pinion eccentricity {p['amplitude_arcsec']:.0f} arcsec at the bull gear, once per pinion rev",
     physical=lambda n, ax, p, r: dict(p))
_add(family=OUT_OF_LIBRARY, name='amplifier_dead_zone', tests=VELOCITY_TESTS + ('position_step',),
     where='an SCR firing dead zone: the armature voltage is 0 for |E| below E_dz',
     draw=lambda rng: {'dead_zone_V': _u(rng, 3.0, 12.0)}, apply=_apply_dz,
     describe=lambda p: f"amplifier dead zone +-{p['dead_zone_V']:.1f} V",
     physical=lambda n, ax, p, r: dict(p))
_add(family=OUT_OF_LIBRARY, name='unrecorded_disturbance', tests=VELOCITY_TESTS + ('position_step', 'position_ramp'),
     where='wind gusts on the dish that the recording does not carry',
     draw=_draw_dist, apply=_apply_dist,
     describe=lambda p: f"unrecorded wind {p['mean_speed']:.1f} m/s, turbulence {p['turbulence']:.2f}",
     physical=lambda n, ax, p, r: {k: v for k, v in p.items() if k != 'seed'})

FORMS_BY_KEY = {f.key: f for f in FORMS_LIST}
#: the doctor's effect families (out of library excluded)
FAMILIES = tuple(dict.fromkeys(f.family for f in FORMS_LIST if f.family != OUT_OF_LIBRARY))
#: family -> its forms (out of library included under its own name)
FORMS = {fam: [f.name for f in FORMS_LIST if f.family == fam] for fam in dict.fromkeys(f.family for f in FORMS_LIST)}


def form(family: str, name: str) -> Form:
    try:
        return FORMS_BY_KEY[f'{family}/{name}']
    except KeyError:
        if family not in FORMS:
            raise ValueError(f'unknown effect family {family!r}; families: {", ".join(FORMS)}') from None
        raise ValueError(f'unknown form {name!r} of {family}; forms: {", ".join(FORMS[family])}') from None
