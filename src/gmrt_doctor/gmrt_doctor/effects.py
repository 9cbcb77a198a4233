"""The candidate library: physics the nominal model may leave out, each a
parameterised extension of the model.

A :class:`Candidate` has free parameters with bounds, a coarse grid of
starting points (the costs of several are multimodal or piecewise constant:
delay, backlash, quantization bits), and ``apply(p, values) -> AxisParams``.
Fits run in the candidates' *internal* coordinates (for example the current
loop's forward gain, which is cheap to apply); :meth:`Candidate.report` turns
them into the physical parameters the user reads (the closed current-loop
bandwidth in Hz), and :meth:`Candidate.changes` into the config keys written
to model.yaml.

Structural effects switch a kernel or simulator setting on (``effects:`` in
the config); parameter deviations change a physical value (``mechanics:``,
``motor:``).
"""
from __future__ import annotations

import dataclasses
import functools
import math
from typing import Callable

import numpy as np

from gmrt_common.axis_params import AxisParams
from gmrt_common.params import replace
from gmrt_position_loop.quantizers import encoder_lsb
from gmrt_velocity_loop.bandwidth import current_loop_bandwidth
from gmrt_velocity_loop.current_loop import v_cmd_limit
from gmrt_velocity_loop.current_loop import dc_gain

from .recording import Recording

__all__ = ['Param', 'Candidate', 'library', 'CANDIDATES', 'ARCSEC']

ARCSEC = math.pi / 180.0 / 3600.0


@dataclasses.dataclass(frozen=True)
class Param:
    """A free parameter in internal coordinates."""

    name: str
    lo: float
    hi: float
    scale: str = 'log'            # 'log', 'lin' or 'int'
    unit: str = ''

    def to_z(self, v: float) -> float:
        """Value -> normalised coordinate in [0, 1]."""
        if self.scale == 'log':
            return (math.log(v) - math.log(self.lo)) / (math.log(self.hi) - math.log(self.lo))
        return (v - self.lo) / (self.hi - self.lo)

    def from_z(self, z: float) -> float:
        z = min(max(float(z), 0.0), 1.0)
        if self.scale == 'log':
            return math.exp(math.log(self.lo) + z * (math.log(self.hi) - math.log(self.lo)))
        v = self.lo + z * (self.hi - self.lo)
        return float(round(v)) if self.scale == 'int' else v

    def clip(self, v: float) -> float:
        return min(max(v, self.lo), self.hi)


@dataclasses.dataclass
class Candidate:
    """One candidate effect. Subclasses fill in the physics."""

    name: str = ''
    doc: str = ''
    excites: str = ''                 # what a recording needs for this effect to show
    params: tuple[Param, ...] = ()
    #: how the fit searches: 'ls' (grid then bounded least squares), 'zoom' (grid then a
    #: multi-resolution 1-D search: rugged or piecewise-constant costs), 'grid' (integers)
    method: str = 'ls'

    # -- to be provided -------------------------------------------------
    def applicable(self, p: AxisParams, rec: Recording) -> str | None:
        """None, or why the candidate makes no sense for this recording and model."""
        return None

    def nominal(self, p: AxisParams) -> dict:
        """Internal values that reproduce the nominal model (the effect as the config has it)."""
        raise NotImplementedError

    def grid(self, p: AxisParams) -> list[dict]:
        """Coarse starting points, in internal values."""
        raise NotImplementedError

    def apply(self, p: AxisParams, values: dict) -> AxisParams:
        raise NotImplementedError

    def report(self, p: AxisParams, values: dict) -> dict:
        """Physical parameters (name -> value) for the user."""
        return dict(values)

    def units(self) -> dict:
        return {q.name: q.unit for q in self.params}

    def changes(self, p_config: AxisParams, p_fit: AxisParams, values: dict) -> dict:
        """Dotted config keys -> values for model.yaml (applied to the user's config)."""
        raise NotImplementedError

    def magnitude(self, p: AxisParams, values: dict) -> float:
        """The effect's size, one number (the bench compares it with the truth's)."""
        raise NotImplementedError

    def primary(self, p: AxisParams, values: dict) -> list[str]:
        """The physical parameters that carry the claim (they must be well determined)."""
        return [next(iter(self.report(p, values)))]

    def material(self, p: AxisParams, values: dict) -> str | None:
        """None when the fitted effect is large enough to be physics the model left out; else why not
        (see MATERIAL in docs/doctor.md: a 1 % change of a loop gain is not a finding)."""
        return None

    @property
    def k(self) -> int:
        return len(self.params)


# ---------------------------------------------------------------- structural effects
class CoulombFriction(Candidate):
    def __init__(self):
        super().__init__(
            'coulomb_friction',
            'motor Coulomb friction T_c with stiction T_s >= T_c (Karnopp, in the kernel)',
            'motion at the motor and velocity reversals; stiction needs the motor to stick',
            (Param('T_c', 0.05, 40.0, 'log', 'N m'), Param('dT_s', 0.0, 20.0, 'lin', 'N m')))
        self.prezoom = 'T_c'

    def nominal(self, p):
        f = p.effects.coulomb_friction
        if not f.enabled:
            return {'T_c': 0.05, 'dT_s': 0.0}
        return {'T_c': max(f.T_c, 0.05), 'dT_s': max(f.T_s - f.T_c, 0.0)}

    def grid(self, p):
        return [{'T_c': v, 'dT_s': 0.0} for v in (0.6, 1.2, 2.4, 3.6, 4.8, 6.0, 8.0, 12.0)]

    def apply(self, p, v):
        return replace(p, {'effects.coulomb_friction.enabled': True,
                           'effects.coulomb_friction.T_c': float(v['T_c']),
                           'effects.coulomb_friction.T_s': float(v['T_c'] + v['dT_s'])})

    def report(self, p, v):
        return {'T_c': float(v['T_c']), 'T_s': float(v['T_c'] + v['dT_s'])}

    def units(self):
        return {'T_c': 'N m', 'T_s': 'N m'}

    def changes(self, pc, pf, v):
        r = self.report(pc, v)
        return {'effects.coulomb_friction.enabled': True, 'effects.coulomb_friction.T_c': r['T_c'],
                'effects.coulomb_friction.T_s': r['T_s']}

    def magnitude(self, p, v):
        return float(v['T_c'])

    def material(self, p, v):
        n = self.nominal(p)
        if abs(v['T_c'] - n['T_c']) < max(0.1 * n['T_c'], 0.1) and abs(v['dT_s'] - n['dT_s']) < max(0.1 * n['T_c'], 0.1):
            return 'friction within 10 % of the configured value'
        return None


class Backlash(Candidate):
    def __init__(self):
        super().__init__(
            'backlash', 'dead band in the pinion / bull-gear mesh (width at the bull gear)',
            'mesh-torque reversals (velocity reversals of the load, steps down and up)',
            (Param('width', 2.0 * ARCSEC, 1000.0 * ARCSEC, 'log', 'rad'),), method='zoom')

    def applicable(self, p, rec):
        if p.sim.load != 'antenna':
            return 'the model has no antenna (sim.load = motor_only): there is no mesh'
        return None

    def nominal(self, p):
        b = p.effects.backlash
        return {'width': b.width if b.enabled and b.width > 2.0 * ARCSEC else 0.0}

    def grid(self, p):
        return [{'width': 10.0 * 2.0 ** (i / 2.0) * ARCSEC} for i in range(12)]   # 10-450 arcsec

    def apply(self, p, v):
        w = float(v['width'])
        return replace(p, {'effects.backlash.enabled': w > 0.0, 'effects.backlash.width': w})

    def changes(self, pc, pf, v):
        return {'effects.backlash.enabled': True, 'effects.backlash.width': float(v['width'])}

    def magnitude(self, p, v):
        return float(v['width'])

    def material(self, p, v):
        if abs(v['width'] - self.nominal(p)['width']) < 5.0 * ARCSEC:
            return 'backlash within 5 arcsec of the configured value'
        return None


@functools.lru_cache(maxsize=16)
def _bandwidth_table(p: AxisParams) -> tuple[np.ndarray, np.ndarray]:
    """(log forward_gain, log bandwidth Hz) over the gain's range, for starting points and inversion."""
    lg = np.linspace(math.log(2e-3), math.log(5e3), 15)
    lb = np.array([math.log(current_loop_bandwidth(replace(p, {'current_loop.forward_gain': float(math.exp(g))})))
                   for g in lg])
    return lg, lb


def gain_for_bandwidth(p: AxisParams, bw: float) -> float:
    lg, lb = _bandwidth_table(p)
    order = np.argsort(lb)
    return float(math.exp(np.interp(math.log(bw), lb[order], lg[order])))


class CurrentLoopBandwidth(Candidate):
    def __init__(self):
        super().__init__(
            'current_loop_bandwidth',
            'closed current-loop bandwidth (the MCC / SCR amplifier slower than the calibrated 333 Hz)',
            'current-command content near and above the velocity-loop bandwidth (steps, sweeps above 3 Hz, PRBS)',
            (Param('forward_gain', 2e-3, 5e3, 'log', '1'),))

    def nominal(self, p):
        return {'forward_gain': p.current_loop.forward_gain}

    def grid(self, p):
        return [{'forward_gain': gain_for_bandwidth(p, bw)} for bw in (3.0, 5.0, 8.0, 13.0, 20.0, 33.0, 55.0, 100.0)]

    def apply(self, p, v):
        return replace(p, {'current_loop.forward_gain': float(v['forward_gain'])})

    def report(self, p, v):
        return {'bandwidth_hz': current_loop_bandwidth(self.apply(p, v)), 'forward_gain': float(v['forward_gain'])}

    def units(self):
        return {'bandwidth_hz': 'Hz', 'forward_gain': '1'}

    def primary(self, p, v):
        # the -3 dB bandwidth of this loop is ill-conditioned between about 10 and 140 Hz
        # (the magnitude lies within 0.3 dB of -3 dB over that range): the loop gain is
        # what a recording determines
        return ['forward_gain']

    def changes(self, pc, pf, v):
        return {'effects.current_loop_bandwidth.enabled': True,
                'effects.current_loop_bandwidth.bandwidth_hz': float(self.report(pf, v)['bandwidth_hz'])}

    def magnitude(self, p, v):
        return float(v['forward_gain'])

    def material(self, p, v):
        if abs(math.log(v['forward_gain'] / p.current_loop.forward_gain)) < math.log(1.15):
            return 'current-loop gain within 15 % of the configured one'
        return None


class CurrentSaturation(Candidate):
    def __init__(self):
        super().__init__(
            'current_saturation', 'current limit of the drive below the configured one',
            'currents near the limit (large velocity steps or fast reversals)',
            (Param('I_max', 5.0, 150.0, 'log', 'A'),))

    def nominal(self, p):
        cs = p.effects.current_saturation
        return {'I_max': cs.I_max if cs.enabled else 150.0}

    def grid(self, p):
        return [{'I_max': v} for v in (15.0, 25.0, 35.0, 45.0, 55.0, 65.0, 75.0)]

    def apply(self, p, v):
        return replace(p, {'effects.current_saturation.enabled': True,
                           'effects.current_saturation.I_max': float(v['I_max'])})

    def changes(self, pc, pf, v):
        return {'effects.current_saturation.enabled': True, 'effects.current_saturation.I_max': float(v['I_max'])}

    def magnitude(self, p, v):
        return float(v['I_max'])

    def material(self, p, v):
        cs = p.effects.current_saturation
        lim = min(cs.I_max if cs.enabled else math.inf, self.ceiling(p))
        if v['I_max'] > 0.95 * lim:
            return f'the fitted limit is within 5 % of (or above) the configured {lim:.1f} A'
        return None

    def ceiling(self, p: AxisParams) -> float:
        """Current above which the limit cannot act (the op-amp rail clamps first)."""
        return p.velocity_loop.V_cmd_max * dc_gain(p.current_loop)


class Quantization(Candidate):
    """Encoder (and, in position-loop tests, DAC) resolution coarser than configured."""

    def __init__(self):
        super().__init__(
            'quantization', 'absolute-encoder resolution (and the DAC in position-loop tests)',
            'dish motion of several counts with the encoder recorded',
            (Param('encoder_bits', 8, 20, 'int', 'bit'),), method='grid')

    def applicable(self, p, rec):
        if rec.encoder is None:
            return 'the recording has no encoder readings'
        return None

    def params_for(self, rec: Recording) -> tuple[Param, ...]:
        if rec.loop == 'position' and rec.demand is not None:
            return (Param('encoder_bits', 8, 20, 'int', 'bit'), Param('dac_bits', 6, 16, 'int', 'bit'))
        return self.params

    def nominal(self, p):
        q = p.effects.quantization
        return {'encoder_bits': q.encoder_bits, 'dac_bits': q.dac_bits}

    def grid(self, p):
        return [{'encoder_bits': b} for b in range(8, 21)]

    def apply(self, p, v):
        ch = {'effects.quantization.enabled': True,
              'effects.quantization.encoder_bits': int(v['encoder_bits'])}
        if 'dac_bits' in v:
            ch['effects.quantization.dac_bits'] = int(v['dac_bits'])
        return replace(p, ch)

    def report(self, p, v):
        out = {'encoder_bits': int(v['encoder_bits']),
               'encoder_lsb_arcsec': encoder_lsb(int(v['encoder_bits'])) / ARCSEC}
        if 'dac_bits' in v:
            out['dac_bits'] = int(v['dac_bits'])
        return out

    def units(self):
        return {'encoder_bits': 'bit', 'encoder_lsb_arcsec': 'arcsec', 'dac_bits': 'bit'}

    def changes(self, pc, pf, v):
        ch = {'effects.quantization.enabled': True, 'effects.quantization.encoder_bits': int(v['encoder_bits'])}
        if 'dac_bits' in v:
            ch['effects.quantization.dac_bits'] = int(v['dac_bits'])
        return ch

    def magnitude(self, p, v):
        return encoder_lsb(int(v['encoder_bits']))

    def material(self, p, v):
        n = self.nominal(p)
        if int(v['encoder_bits']) == n['encoder_bits'] and int(v.get('dac_bits', n['dac_bits'])) == n['dac_bits']:
            return 'the configured resolution'
        return None


class Delay(Candidate):
    def __init__(self):
        super().__init__(
            'delay', 'transport delay on the velocity demand (servo computer, DAC, cabling)',
            'any change of the demand or test input', (Param('seconds', 0.0, 0.5, 'lin', 's'),),
            method='zoom')

    def nominal(self, p):
        d = p.effects.delay
        return {'seconds': d.seconds if d.enabled else 0.0}

    def grid(self, p):
        return [{'seconds': s} for s in (0.005, 0.01, 0.02, 0.035, 0.05, 0.075, 0.1, 0.13, 0.16, 0.2, 0.25, 0.32, 0.4)]

    def apply(self, p, v):
        s = float(v['seconds'])
        return replace(p, {'effects.delay.enabled': s > 0.0, 'effects.delay.seconds': s})

    def changes(self, pc, pf, v):
        return {'effects.delay.enabled': True, 'effects.delay.seconds': float(v['seconds'])}

    def magnitude(self, p, v):
        return float(v['seconds'])

    def material(self, p, v):
        if abs(v['seconds'] - self.nominal(p)['seconds']) < 0.005:
            return 'delay within 5 ms of the configured one'
        return None


# ---------------------------------------------------------------- parameter deviations
class Deviation(Candidate):
    """One or more physical parameters scaled from their configured values."""

    keys: tuple[str, ...] = ()

    def __init__(self, name, doc, excites, keys, lo=0.25, hi=4.0, units=()):
        self.keys = tuple(keys)
        params = tuple(Param(k.split('.')[-1], lo, hi, 'log', '1 (x configured)') for k in self.keys)
        super().__init__(name, doc, excites, params)
        self._units = dict(zip([k.split('.')[-1] for k in self.keys], units))

    def _base(self, p, key):
        grp, leaf = key.split('.')
        return getattr(getattr(p, grp), leaf)

    def nominal(self, p):
        return {q.name: 1.0 for q in self.params}

    def grid(self, p):
        pts = []
        for q in self.params:
            for f in ((0.5, 0.67, 0.8, 0.9, 1.12, 1.25, 1.5, 2.0) if len(self.params) == 1 else
                      (0.55, 0.7, 0.85, 1.18, 1.4, 1.8)):
                v = self.nominal(p)
                v[q.name] = f
                pts.append(v)
        return pts

    def apply(self, p, v):
        return replace(p, {k: float(self._base(p, k) * v[k.split('.')[-1]]) for k in self.keys})

    def report(self, p, v):
        return {k.split('.')[-1]: float(self._base(p, k) * v[k.split('.')[-1]]) for k in self.keys}

    def units(self):
        return dict(self._units)

    def changes(self, pc, pf, v):
        return {k: float(self._base(pc, k) * v[k.split('.')[-1]]) for k in self.keys}

    def magnitude(self, p, v):
        """Relative deviation of the parameter that moved most (signed: +0.2 = 20 % above)."""
        devs = [v[q.name] - 1.0 for q in self.params]
        return float(devs[int(np.argmax(np.abs(devs)))])

    def primary(self, p, v):
        devs = [abs(math.log(v[q.name])) for q in self.params]
        return [self.params[int(np.argmax(devs))].name]

    def material(self, p, v):
        if max(abs(v[q.name] - 1.0) for q in self.params) < 0.05:
            return 'within 5 % of the configured value'
        return None


class Inertia(Deviation):
    def __init__(self):
        super().__init__('inertia', 'controlled (J_c) and/or uncontrolled (J_uc) inertia off their Table 2.4 values',
                         'the 1-1.2 Hz anti-resonance/resonance and accelerations of the load',
                         ('mechanics.J_uc', 'mechanics.J_c'), units=('kg m^2', 'kg m^2'))

    def applicable(self, p, rec):
        if p.sim.load != 'antenna':
            return 'the model has no antenna (sim.load = motor_only)'
        return None


class Stiffness(Deviation):
    def __init__(self):
        super().__init__('stiffness', 'quadripod (K_ad) and/or slew-ring (K_gp) stiffness off their Table 2.4 values',
                         'the structural modes (sweeps through 1-5 Hz, steps)',
                         ('mechanics.K_ad', 'mechanics.K_gp'), units=('N m/rad', 'N m/rad'))

    def applicable(self, p, rec):
        if p.sim.load != 'antenna':
            return 'the model has no antenna (sim.load = motor_only)'
        return None


class MotorResistance(Deviation):
    def __init__(self):
        super().__init__('motor_resistance', 'armature resistance R_m off its measured value (motors vary, seed 2.3.3)',
                         'large currents (the amplifier voltage limit) and the current-loop dynamics',
                         ('motor.R_m',), lo=0.2, hi=5.0, units=('ohm',))
        # on the amplifier rail the kernel's response is not continuous in R_m (docs/doctor.md,
        # "Limits"): a multi-resolution search around the two best points, not gradients
        self.method = 'zoom'
        self.beam = 2


class TorqueConstant(Deviation):
    def __init__(self):
        super().__init__('torque_constant', 'torque constant K_t off (old, serviced motors: seed 2.3.3)',
                         'accelerations (current per unit acceleration) and the velocity-loop gain',
                         ('motor.K_t',), lo=0.25, hi=4.0, units=('N m/A',))


def library() -> list[Candidate]:
    """Every candidate, in a fixed order."""
    return [CoulombFriction(), Backlash(), CurrentLoopBandwidth(), CurrentSaturation(), Quantization(),
            Delay(), Inertia(), Stiffness(), MotorResistance(), TorqueConstant()]


CANDIDATES = tuple(c.name for c in library())
