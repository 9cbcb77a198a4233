"""Concealed truths and synthetic recordings for the bench.

A truth is the nominal parameter set with one effect changed, its type and
magnitude drawn at random over realistic ranges (or nothing changed: a null
case). A recording is the truth simulated on a test and measured the way the
seed's DAQ would: white sensor noise of a randomly drawn level on every
analog channel, 50 Hz mains pick-up on the tacho, 16-bit conversion, the
encoder and the DAC quantized by the truth model itself.

Ranges (docs/doctor.md "The bench"):

==========================  ==============================================
coulomb_friction            T_c 2-5 x the seed's 1.165 N m, T_s = T_c x 1-1.3
backlash                    20-200 arcsec at the bull gear
current_loop_bandwidth      5-50 Hz (log-uniform; the manual says 10 Hz)
current_saturation          I_max 40-70 A (configured 80 A)
quantization                encoder 13-15 bits (configured 17)
delay                       20-150 ms on the velocity demand
inertia                     J_uc or J_c off by 20-50 % (either sign)
stiffness                   K_ad or K_gp off by 20-50 %
motor_resistance            R_m off by 20-50 %
torque_constant             K_t off by 20-50 %
==========================  ==============================================
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from gmrt_common.axis_params import AxisParams
from gmrt_common.params import replace
from gmrt_sim.batch import Scenario, Simulator

from .effects import ARCSEC, CANDIDATES
from .recording import Recording
from .signals import input_from_spec, test_spec

__all__ = ['Truth', 'draw_truth', 'synthesize', 'EFFECT_KINDS', 'NOISE', 'FS']

#: the effects this model-truth bench conceals (the original ten families, in the candidates' own forms)
EFFECT_KINDS = CANDIDATES[:10] + ('none',)
#: nominal noise levels (1 sigma) before the random factor; the DAQ's full scales
NOISE = {'V_tacho': 0.005, 'I_a': 0.3, 'V_cmd': 0.003, 'test_input': 0.001}
FULL_SCALE = {'V_tacho': 20.0, 'I_a': 200.0, 'V_cmd': 20.0, 'test_input': 20.0}
ADC_BITS = 16
FS = 500.0            # Hz, DAQ rate


@dataclasses.dataclass
class Truth:
    effect: str                     # one of EFFECT_KINDS
    changes: dict                   # dotted key -> value applied to the nominal set
    key: str | None                 # the key that carries the magnitude
    magnitude: float                # the effect's size in the doctor's terms (see effects.Candidate.magnitude)
    describe: str


def _factor(rng) -> float:
    return float(1.0 + rng.choice([-1.0, 1.0]) * rng.uniform(0.2, 0.5))


def draw_truth(p: AxisParams, effect: str, rng: np.random.Generator) -> Truth:
    """One concealed effect of kind `effect` with a random magnitude."""
    if effect == 'none':
        return Truth('none', {}, None, 0.0, 'no effect (the nominal model is the truth)')
    if effect == 'coulomb_friction':
        tc = 1.165 * rng.uniform(2.0, 5.0)
        ts = tc * rng.uniform(1.0, 1.3)
        return Truth(effect, {'effects.coulomb_friction.enabled': True, 'effects.coulomb_friction.T_c': tc,
                              'effects.coulomb_friction.T_s': ts}, 'effects.coulomb_friction.T_c', tc,
                     f'Coulomb friction T_c = {tc:.3g} N m, stiction T_s = {ts:.3g} N m')
    if effect == 'backlash':
        w = rng.uniform(20.0, 200.0) * ARCSEC
        return Truth(effect, {'effects.backlash.enabled': True, 'effects.backlash.width': w},
                     'effects.backlash.width', w, f'backlash {w / ARCSEC:.0f} arcsec')
    if effect == 'current_loop_bandwidth':
        bw = float(math.exp(rng.uniform(math.log(5.0), math.log(50.0))))
        return Truth(effect, {'effects.current_loop_bandwidth.enabled': True,
                              'effects.current_loop_bandwidth.bandwidth_hz': bw},
                     'effects.current_loop_bandwidth.bandwidth_hz', bw, f'current-loop bandwidth {bw:.3g} Hz')
    if effect == 'current_saturation':
        i = rng.uniform(40.0, 70.0)
        return Truth(effect, {'effects.current_saturation.enabled': True, 'effects.current_saturation.I_max': i},
                     'effects.current_saturation.I_max', i, f'current limit {i:.1f} A')
    if effect == 'quantization':
        b = int(rng.integers(13, 16))
        return Truth(effect, {'effects.quantization.enabled': True, 'effects.quantization.encoder_bits': b},
                     'effects.quantization.encoder_bits', 2.0 * math.pi / (1 << b), f'{b}-bit encoder')
    if effect == 'delay':
        d = rng.uniform(0.02, 0.15)
        return Truth(effect, {'effects.delay.enabled': True, 'effects.delay.seconds': d},
                     'effects.delay.seconds', d, f'delay {1000 * d:.0f} ms')
    keys = {'inertia': ('mechanics.J_uc', 'mechanics.J_c'), 'stiffness': ('mechanics.K_ad', 'mechanics.K_gp'),
            'motor_resistance': ('motor.R_m',), 'torque_constant': ('motor.K_t',)}
    if effect in keys:
        key = str(rng.choice(keys[effect]))
        f = _factor(rng)
        grp, leaf = key.split('.')
        v = getattr(getattr(p, grp), leaf) * f
        return Truth(effect, {key: v}, key, f - 1.0, f'{leaf} x {f:.3f} ({100 * (f - 1):+.0f} %)')
    raise ValueError(f'unknown effect {effect!r}; expected one of {", ".join(EFFECT_KINDS)}')


def _adc(x: np.ndarray, full_scale: float) -> np.ndarray:
    lsb = 2.0 * full_scale / (1 << ADC_BITS)
    return np.clip(np.round(x / lsb) * lsb, -full_scale, full_scale)


def synthesize(p_truth: AxisParams, test: str, rng: np.random.Generator, noise_scale: float | None = None,
               theta0: float | None = None, kind: str | None = None) -> Recording:
    """Simulate the truth on bench test `test` and measure it like the DAQ (see the module doc)."""
    loop, duration, spec = test_spec(test)
    f = input_from_spec(spec)
    if theta0 is None:
        theta0 = float(rng.uniform(-1.0, 1.0))
    rec_every = 1.0 / FS
    if loop == 'velocity':
        sc = Scenario(duration=duration, test_input=f, controller='none', record_every=rec_every, theta0=theta0)
    else:
        from gmrt_position_loop.commands import Ramp, Step
        if isinstance(f, Step):
            f = Step(f.amplitude, f.t0, start=theta0)
            spec = {**spec, 'start': theta0}
            initial = 'rest'
        else:
            f = Ramp(f.rate, f.t0, start=theta0)
            spec = {**spec, 'start': theta0}
            initial = 'tracking'
        sc = Scenario(duration=duration, reference=f, controller='position_loop', record_every=rec_every,
                      theta0=theta0, initial=initial)
    res = Simulator(p_truth).run(sc)
    t = res.t
    k = noise_scale if noise_scale is not None else float(math.exp(rng.uniform(math.log(0.5), math.log(2.0))))
    analog = {}
    for name in ('V_tacho', 'I_a', 'V_cmd'):
        y = res.signal(name) + k * NOISE[name] * rng.standard_normal(t.size)
        if name == 'V_tacho':      # mains pick-up
            y = y + rng.uniform(0.0, 1.0) * k * NOISE[name] * math.sqrt(2.0) * np.sin(
                2 * math.pi * 50.0 * t + rng.uniform(0, 2 * math.pi))
        analog[name] = _adc(y, FULL_SCALE[name])
    meta = {'source': f'gmrt doctor-bench synthetic recording ({test})', 'test': test}
    # the bench motor of the motor-only test has no axis encoder
    enc = res.encoder.copy() if p_truth.sim.load == 'antenna' else None
    rec = Recording(kind=kind or ('composite' if test == 'composite' else test), t=t, analog=analog,
                    t_tick=res.t_tick.copy(), encoder=enc, meta=meta)
    if loop == 'velocity':
        u = np.asarray(f(t), dtype=float) * np.ones(t.size)
        rec.test_input = _adc(u + k * NOISE['test_input'] * rng.standard_normal(t.size), FULL_SCALE['test_input'])
        meta['test_input_spec'] = spec
        meta['initial'] = 'rest'
    else:
        rec.theta_ref = res.theta_ref.copy()
        rec.demand = res.demand.copy()
        meta['reference_spec'] = spec
        meta['initial'] = initial
    return rec
