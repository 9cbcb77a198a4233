"""The candidate library: physics the nominal model may leave out, by family and form.

A *family* is what the verdict names (``current_saturation``: the drive
limits the current); a *form* is how and where in the chain it acts
(``command``: the counter-torque card's output is clamped; ``current_loop``:
the MCC card limits its current reference, cmd A stays free;
``amplifier_voltage``: the SCR amplifier's rail). A recording of an antenna
shows an effect in whatever form the hardware has, so every family carries
the forms an antenna shows, each a parameterised extension of the model:

* ``apply(p, values) -> AxisParams``: the model with the effect;
* ``measure(pred, values)``: what the DAQ then reads (a sensor-channel
  scale or offset acts on the recording only, not on the loop);
* ``inputs(p, values)``: extra inputs to the replay (a tacho offset inside
  the loop is a constant demand offset).

Fits run in the forms' *internal* coordinates (the current loop's forward
gain, a factor on a configured value); :meth:`Candidate.report` turns them
into the physical parameters the user reads (the closed current-loop
bandwidth in Hz), :meth:`Candidate.changes` into the config keys written to
model.yaml, :meth:`Candidate.plausible` says whether the fitted hardware
can exist (a current loop of 2 Hz cannot: it would be slower than the
velocity loop it serves).
"""
from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np

from gmrt_common.axis_params import AxisParams
from gmrt_common.params import replace
from gmrt_common.quantizers import encoder_lsb
from gmrt_velocity_loop.bandwidth import current_loop_bandwidth
from gmrt_velocity_loop.current_loop import dc_gain, v_cmd_limit
from gmrt_velocity_loop.velocity_loop import coefficients

from .recording import Recording

__all__ = ['Param', 'Candidate', 'library', 'FAMILIES', 'CANDIDATES', 'FORMS', 'ARCSEC', 'by_key']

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
    """One form of one family. Subclasses fill in the physics."""

    family: str = ''
    form: str = ''
    acts_at: str = ''                 # where in the chain it acts
    doc: str = ''
    excites: str = ''                 # what a recording needs for this effect to show
    params: tuple[Param, ...] = ()
    #: how the fit searches: 'ls' (grid then bounded least squares), 'zoom' (grid then a
    #: multi-resolution 1-D search: rugged or piecewise-constant costs), 'grid' (integers)
    method: str = 'ls'
    #: the form only changes what the DAQ reads (the loop runs the nominal model)
    measurement_only: bool = False
    #: None: claimable as a *small* effect (within every noise floor, confirmed at z >= Z_STRONG);
    #: else why not (its signature within the noise is shared with physics outside the library)
    no_small_claim: str | None = None

    # -- identity -------------------------------------------------------
    @property
    def name(self) -> str:
        """The family: what a verdict names."""
        return self.family

    @property
    def key(self) -> str:
        """family/form: unique in the library."""
        return f'{self.family}/{self.form}'

    # -- to be provided -------------------------------------------------
    def applicable(self, p: AxisParams, rec: Recording) -> str | None:
        """None, or why the candidate makes no sense for this recording and model."""
        return None

    def params_for(self, rec: Recording) -> tuple[Param, ...]:
        return self.params

    def nominal(self, p: AxisParams) -> dict:
        """Internal values that reproduce the nominal model (the effect as the config has it)."""
        raise NotImplementedError

    def grid(self, p: AxisParams) -> list[dict]:
        """Coarse starting points, in internal values."""
        raise NotImplementedError

    def apply(self, p: AxisParams, values: dict) -> AxisParams:
        return p

    def inputs(self, p: AxisParams, values: dict) -> dict:
        """Extra replay inputs: {'demand_offset': V} (added to the velocity demand)."""
        return {}

    def measure(self, analog: dict, values: dict) -> dict:
        """What the DAQ reads of the model's analog outputs (signal -> array)."""
        return analog

    def report(self, p: AxisParams, values: dict) -> dict:
        """Physical parameters (name -> value) for the user."""
        return dict(values)

    def report_run(self, p: AxisParams, values: dict, pred) -> dict:
        """Physical parameters read off the fitted model's run (e.g. the level a foldback limit acted at)."""
        return {}

    def units(self) -> dict:
        return {q.name: q.unit for q in self.params}

    def changes(self, p_config: AxisParams, p_fit: AxisParams, values: dict) -> dict:
        """Dotted config keys -> values for model.yaml (applied to the user's config)."""
        return {}

    def magnitude(self, p: AxisParams, values: dict) -> float:
        """The effect's size, one number (the model-truth bench compares it with the truth's)."""
        raise NotImplementedError

    def primary(self, p: AxisParams, values: dict) -> list[str]:
        """The physical parameters that carry the claim (they must be well determined)."""
        return [next(iter(self.report(p, values)))]

    def material(self, p: AxisParams, values: dict) -> str | None:
        """None when the fitted effect is large enough to be physics the model left out; else why not
        (docs/doctor.md "Materiality": a 1 % change of a loop gain is not a finding)."""
        return None

    def plausible(self, p: AxisParams, values: dict) -> str | None:
        """None when hardware with the fitted values can exist; else why not (it is flagged, not claimed)."""
        return None

    @property
    def k(self) -> int:
        return len(self.params)

    def describe(self) -> str:
        return f'{self.family} ({self.form}: {self.doc}; acts at {self.acts_at})'


def _value(p: AxisParams, key: str) -> float:
    grp, leaf = key.split('.')
    return float(getattr(getattr(p, grp), leaf))


def _factor_material(f: float, tol: float) -> str | None:
    return f'within {100 * tol:.0f} % of the configured value' if abs(f - 1.0) < tol else None


# ================================================================ coulomb_friction
class _Friction(Candidate):
    family_doc = 'motor friction'

    def nominal(self, p):
        f = p.effects.coulomb_friction
        if not f.enabled:
            return {'T_c': 0.05, 'dT_s': 0.0, 'w_s': 1.0, 'B_m': 1.0}
        return {'T_c': max(f.T_c, 0.05), 'dT_s': max(f.T_s - f.T_c, 0.0), 'w_s': f.w_s if f.w_s > 0 else 1.0,
                'B_m': 1.0}

    def _friction(self, p, v, w_s=None):
        ch = {'effects.coulomb_friction.enabled': True,
              'effects.coulomb_friction.T_c': float(v['T_c']),
              'effects.coulomb_friction.T_s': float(v['T_c'] + v.get('dT_s', 0.0))}
        if w_s is not None:
            ch['effects.coulomb_friction.w_s'] = float(w_s)
        return ch

    def material(self, p, v):
        n = self.nominal(p)
        if abs(v['T_c'] - n['T_c']) < max(0.1 * n['T_c'], 0.1) and abs(v.get('dT_s', 0.0) - n['dT_s']) \
                < max(0.1 * n['T_c'], 0.1) and abs(v.get('B_m', 1.0) - 1.0) < 0.25:
            return 'friction within 10 % of the configured value'
        return None

    def plausible(self, p, v):
        T_max = p.motor.K_t * 80.0
        if v['T_c'] + v.get('dT_s', 0.0) > 0.6 * T_max:
            return (f'friction of {v["T_c"] + v.get("dT_s", 0.0):.3g} N m is above 60 % of the motor torque '
                    f'at the current limit ({T_max:.3g} N m): the drive could barely move')
        return None

    def magnitude(self, p, v):
        return float(v['T_c'])


class CoulombStiction(_Friction):
    def __init__(self):
        super().__init__('coulomb_friction', 'stiction', 'motor shaft',
                         'Coulomb friction T_c with stiction T_s >= T_c (Karnopp)',
                         'motion at the motor and velocity reversals; stiction needs the motor to stick',
                         (Param('T_c', 0.05, 40.0, 'log', 'N m'), Param('dT_s', 0.0, 20.0, 'lin', 'N m')))
        self.prezoom = 'T_c'

    def grid(self, p):
        return [{'T_c': v, 'dT_s': 0.0} for v in (0.6, 1.2, 2.4, 3.6, 4.8, 6.0, 8.0, 12.0)]

    def apply(self, p, v):
        return replace(p, self._friction(p, v, w_s=0.0))

    def report(self, p, v):
        return {'T_c': float(v['T_c']), 'T_s': float(v['T_c'] + v['dT_s'])}

    def units(self):
        return {'T_c': 'N m', 'T_s': 'N m'}

    def changes(self, pc, pf, v):
        r = self.report(pc, v)
        return {'effects.coulomb_friction.enabled': True, 'effects.coulomb_friction.T_c': r['T_c'],
                'effects.coulomb_friction.T_s': r['T_s'], 'effects.coulomb_friction.w_s': 0.0}


class CoulombViscous(_Friction):
    def __init__(self):
        super().__init__('coulomb_friction', 'viscous', 'motor shaft',
                         'Coulomb friction T_c plus more viscous friction B_m than configured',
                         'motion at several speeds (reversals for T_c, speed for B_m)',
                         (Param('T_c', 0.05, 40.0, 'log', 'N m'), Param('B_m', 0.5, 40.0, 'log', '1 (x configured)')))
        self.prezoom = 'T_c'

    def grid(self, p):
        return [{'T_c': t, 'B_m': b} for t in (1.2, 2.4, 4.8, 8.0) for b in (1.0, 4.0)]

    def apply(self, p, v):
        ch = self._friction(p, {'T_c': v['T_c'], 'dT_s': 0.0}, w_s=0.0)
        ch['motor.B_m'] = float(p.motor.B_m * v['B_m'])
        return replace(p, ch)

    def report(self, p, v):
        return {'T_c': float(v['T_c']), 'B_m': float(p.motor.B_m * v['B_m'])}

    def units(self):
        return {'T_c': 'N m', 'B_m': 'N m/(rad/s)'}

    def primary(self, p, v):
        return ['T_c']

    def changes(self, pc, pf, v):
        return {'effects.coulomb_friction.enabled': True, 'effects.coulomb_friction.T_c': float(v['T_c']),
                'effects.coulomb_friction.T_s': float(v['T_c']), 'effects.coulomb_friction.w_s': 0.0,
                'motor.B_m': float(pc.motor.B_m * v['B_m'])}


class Stribeck(_Friction):
    def __init__(self):
        super().__init__('coulomb_friction', 'stribeck', 'motor shaft',
                         'Stribeck friction: T_s at rest falling to T_c above the Stribeck speed w_s',
                         'motion through low speeds (reversals, slow sines)',
                         (Param('T_c', 0.05, 40.0, 'log', 'N m'), Param('dT_s', 0.0, 20.0, 'lin', 'N m'),
                          Param('w_s', 0.2, 100.0, 'log', 'rad/s')))
        self.prezoom = 'T_c'

    def grid(self, p):
        return [{'T_c': t, 'dT_s': d, 'w_s': 5.0} for t in (1.2, 2.4, 4.8) for d in (0.0, 2.0)]

    def apply(self, p, v):
        return replace(p, self._friction(p, v, w_s=v['w_s']))

    def report(self, p, v):
        return {'T_c': float(v['T_c']), 'T_s': float(v['T_c'] + v['dT_s']), 'w_s': float(v['w_s'])}

    def units(self):
        return {'T_c': 'N m', 'T_s': 'N m', 'w_s': 'rad/s'}

    def primary(self, p, v):
        return ['T_c']

    def changes(self, pc, pf, v):
        r = self.report(pc, v)
        return {'effects.coulomb_friction.enabled': True, 'effects.coulomb_friction.T_c': r['T_c'],
                'effects.coulomb_friction.T_s': r['T_s'], 'effects.coulomb_friction.w_s': r['w_s']}


# ================================================================ backlash
class Backlash(Candidate):
    """A dead band in the drive chain at `at`: the pinion / bull-gear mesh (across K_gp) or the gearbox
    (between the motor and the pinion, across K_mg). Its width is referred to the bull gear in both; a
    gearbox dead band leaves the pinion's inertia J_g on the load side and K_mg's twist in the gap."""

    WHERE = {'mesh': ('pinion / bull-gear mesh', 'dead band in the mesh (width at the bull gear)'),
             'gearbox': ('gearbox (motor to pinion)', 'dead band in the gearbox (width referred to the bull gear)')}

    def __init__(self, at: str = 'mesh'):
        self.at = at
        super().__init__('backlash', at, *self.WHERE[at],
                         'drive-torque reversals (velocity reversals of the load, steps down and up)',
                         (Param('width', 2.0 * ARCSEC, 1000.0 * ARCSEC, 'log', 'rad'),), method='zoom')

    def applicable(self, p, rec):
        if p.sim.load != 'antenna':
            return 'the model has no antenna (sim.load = motor_only): there is no mesh'
        if self.at != 'mesh' and p.sim.motors == 'pair':
            return "the model's pair of motors (sim.motors = pair) has its dead bands in the two meshes only"
        return None

    def nominal(self, p):
        b = p.effects.backlash
        return {'width': b.width if b.enabled and b.at == self.at and b.width > 2.0 * ARCSEC else 0.0}

    def grid(self, p):
        return [{'width': 10.0 * 2.0 ** (i / 2.0) * ARCSEC} for i in range(12)]   # 10-450 arcsec

    def apply(self, p, v):
        w = float(v['width'])
        return replace(p, {'effects.backlash.enabled': w > 0.0, 'effects.backlash.width': w,
                           'effects.backlash.at': self.at})

    def report(self, p, v):
        return {'width': float(v['width']), 'width_arcsec': float(v['width']) / ARCSEC}

    def units(self):
        return {'width': 'rad', 'width_arcsec': 'arcsec'}

    def primary(self, p, v):
        return ['width']

    def changes(self, pc, pf, v):
        return {'effects.backlash.enabled': True, 'effects.backlash.width': float(v['width']),
                'effects.backlash.at': self.at}

    def magnitude(self, p, v):
        return float(v['width'])

    def material(self, p, v):
        if abs(v['width'] - self.nominal(p)['width']) < 5.0 * ARCSEC:
            return 'backlash within 5 arcsec of the configured value'
        return None

    def plausible(self, p, v):
        if v['width'] > 900.0 * ARCSEC:
            return f'a dead band of {v["width"] / ARCSEC:.0f} arcsec (a quarter degree) at the bull gear'
        return None


# ================================================================ current_loop_bandwidth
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


class _CurrentLoop(Candidate):
    """The closed current loop slower than the calibrated one; reported as its -3 dB bandwidth (Hz)."""

    #: the current loop cannot be slower than this and still serve a 2.7 Hz velocity loop
    MIN_HZ = 4.0

    def report(self, p, v):
        out = {'bandwidth_hz': current_loop_bandwidth(self.apply(p, v))}
        out.update(self._internal(p, v))
        return out

    def _internal(self, p, v):
        return dict(v)

    def plausible(self, p, v):
        bw = current_loop_bandwidth(self.apply(p, v))
        if bw < self.MIN_HZ:
            return (f'a closed current loop of {bw:.2g} Hz would be slower than the 2.7 Hz velocity loop it '
                    f'serves: no MCC card is tuned so')
        return None

    def magnitude(self, p, v):
        return current_loop_bandwidth(self.apply(p, v))


class CurrentLoopGain(_CurrentLoop):
    def __init__(self):
        super().__init__('current_loop_bandwidth', 'pi_gain', 'MCC PI (loop gain)',
                         'the MCC PI\'s loop gain below the calibrated one',
                         'current-command content near and above the velocity-loop bandwidth (steps, sweeps, PRBS)',
                         (Param('forward_gain', 2e-3, 5e3, 'log', '1'),))

    def nominal(self, p):
        return {'forward_gain': p.current_loop.forward_gain}

    def grid(self, p):
        return [{'forward_gain': gain_for_bandwidth(p, bw)} for bw in (3.0, 5.0, 8.0, 13.0, 20.0, 33.0, 55.0, 100.0)]

    def apply(self, p, v):
        return replace(p, {'current_loop.forward_gain': float(v['forward_gain'])})

    def units(self):
        return {'bandwidth_hz': 'Hz', 'forward_gain': '1'}

    def primary(self, p, v):
        # the -3 dB bandwidth of this loop is ill-conditioned between about 10 and 140 Hz:
        # the loop gain is what a recording determines
        return ['forward_gain']

    def changes(self, pc, pf, v):
        return {'current_loop.forward_gain': float(v['forward_gain'])}

    def material(self, p, v):
        if abs(math.log(v['forward_gain'] / p.current_loop.forward_gain)) < math.log(1.15):
            return 'current-loop gain within 15 % of the configured one'
        return None


class PiResistor(_CurrentLoop):
    """The MCC PI's proportional resistor R22 (eq 2.4) off its Table 2.3 value: the PI's proportional gain
    moves and its integral gain does not, unlike a loop-gain factor that scales both."""

    def __init__(self):
        super().__init__('current_loop_bandwidth', 'pi_resistor', 'MCC PI (proportional resistor R22)',
                         'the MCC PI\'s proportional resistor R22 off its Table 2.3 value (a lower PI gain)',
                         'current-command content near and above the velocity-loop bandwidth (steps, sweeps, PRBS)',
                         (Param('R22', 0.03, 3.0, 'log', '1 (x configured)'),))

    def nominal(self, p):
        return {'R22': 1.0}

    def grid(self, p):
        return [{'R22': f} for f in (0.08, 0.15, 0.25, 0.4, 0.6, 0.8, 1.3, 2.0)]

    def apply(self, p, v):
        return replace(p, {'current_loop.R22': float(p.current_loop.R22 * v['R22'])})

    def _internal(self, p, v):
        return {'R22': float(p.current_loop.R22 * v['R22']), 'R22_factor': float(v['R22'])}

    def units(self):
        return {'bandwidth_hz': 'Hz', 'R22': 'ohm', 'R22_factor': '1 (x configured)'}

    def primary(self, p, v):
        return ['R22']

    def changes(self, pc, pf, v):
        return {'current_loop.R22': float(pc.current_loop.R22 * v['R22'])}

    def material(self, p, v):
        if abs(math.log(v['R22'])) < math.log(1.15):
            return 'R22 within 15 % of its Table 2.3 value'
        return None


class Inductance(_CurrentLoop):
    def __init__(self):
        super().__init__('current_loop_bandwidth', 'inductance', 'armature circuit',
                         'armature inductance L_a above the calibrated value (the loop slowed by its own plant)',
                         'current-command content near and above the velocity-loop bandwidth',
                         (Param('L_a', 0.8, 300.0, 'log', '1 (x configured)'),))

    def nominal(self, p):
        return {'L_a': 1.0}

    def grid(self, p):
        return [{'L_a': f} for f in (2.0, 4.0, 8.0, 16.0, 32.0, 64.0, 128.0)]

    def apply(self, p, v):
        return replace(p, {'motor.L_a': float(p.motor.L_a * v['L_a'])})

    def _internal(self, p, v):
        return {'L_a': float(p.motor.L_a * v['L_a'])}

    def units(self):
        return {'bandwidth_hz': 'Hz', 'L_a': 'H'}

    def primary(self, p, v):
        return ['L_a']

    def changes(self, pc, pf, v):
        return {'motor.L_a': float(pc.motor.L_a * v['L_a'])}

    def material(self, p, v):
        return 'armature inductance within 30 % of the calibrated value' if v['L_a'] < 1.3 else None


class AmplifierLag(_CurrentLoop):
    def __init__(self):
        super().__init__('current_loop_bandwidth', 'amplifier_lag', 'SCR amplifier',
                         'a first-order lag in the SCR amplifier (firing delay, filter) instead of an ideal gain',
                         'current-command content near and above the velocity-loop bandwidth',
                         (Param('amp_lag', 2e-4, 0.2, 'log', 's'),))

    def nominal(self, p):
        return {'amp_lag': max(p.current_loop.amp_lag, 2e-4)}

    def grid(self, p):
        return [{'amp_lag': s} for s in (0.001, 0.002, 0.004, 0.008, 0.016, 0.032, 0.064)]

    def apply(self, p, v):
        return replace(p, {'current_loop.amp_lag': float(v['amp_lag'])})

    def _internal(self, p, v):
        return {'amp_lag': float(v['amp_lag'])}

    def units(self):
        return {'bandwidth_hz': 'Hz', 'amp_lag': 's'}

    def primary(self, p, v):
        return ['amp_lag']

    def changes(self, pc, pf, v):
        return {'current_loop.amp_lag': float(v['amp_lag'])}

    def material(self, p, v):
        return 'an amplifier lag under 1 ms' if v['amp_lag'] < 1e-3 else None


# ================================================================ current_saturation
class _CurrentLimit(Candidate):
    def nominal(self, p):
        cs = p.effects.current_saturation
        return {'I_max': cs.I_max if cs.enabled else 150.0}

    def grid(self, p):
        return [{'I_max': v} for v in (15.0, 25.0, 35.0, 45.0, 55.0, 65.0, 75.0)]

    def report(self, p, v):
        return {'I_max': float(v['I_max'])}

    def units(self):
        return {'I_max': 'A'}

    def magnitude(self, p, v):
        return float(v['I_max'])

    def ceiling(self, p: AxisParams) -> float:
        """Current above which the limit cannot act (the op-amp rail clamps first)."""
        return p.velocity_loop.V_cmd_max * dc_gain(p.current_loop)

    def material(self, p, v):
        cs = p.effects.current_saturation
        lim = min(cs.I_max if cs.enabled else math.inf, self.ceiling(p))
        if v['I_max'] > 0.95 * lim:
            return f'the fitted limit is within 5 % of (or above) the configured {lim:.1f} A'
        return None

    def plausible(self, p, v):
        if v['I_max'] < 8.0:
            return f'a current limit of {v["I_max"]:.3g} A would not hold the antenna against friction and wind'
        return None


class CommandClamp(_CurrentLimit):
    def __init__(self):
        super().__init__('current_saturation', 'command', "counter-torque card output (cmd A)",
                         'the current command clamped below the configured limit (cmd A flat at the limit)',
                         'currents near the limit (large velocity steps or fast reversals)',
                         (Param('I_max', 5.0, 150.0, 'log', 'A'),))

    def apply(self, p, v):
        return replace(p, {'effects.current_saturation.enabled': True, 'effects.current_saturation.at': 'command',
                           'effects.current_saturation.I_max': float(v['I_max'])})

    def changes(self, pc, pf, v):
        return {'effects.current_saturation.enabled': True, 'effects.current_saturation.at': 'command',
                'effects.current_saturation.I_max': float(v['I_max'])}


def _run_current(pred) -> np.ndarray | None:
    """|I_a| (A) of a fitted run at the recording's instants, or None when the run has none."""
    a = pred.aux if pred is not None else {}
    return np.abs(a['I_a']) if 'I_a' in a else None


def _keep_command_clamp(p: AxisParams, keys: dict) -> dict:
    """`keys` (a limit moved off the card's output) plus the card's clamp as `p` has it: a limit found
    inside the MCC card or in the amplifier comes on top of the configured current-command clamp (cmd A
    still stops at min(rail, I_max / DC gain) of the config), it does not replace it."""
    return {**keys, 'velocity_loop.V_cmd_max': float(v_cmd_limit(p))}


class InnerLimit(_CurrentLimit):
    soft = False

    def __init__(self, form='current_loop', doc='the MCC card limits its current reference: the current '
                 'flattens, cmd A does not', params=(Param('I_max', 5.0, 150.0, 'log', 'A'),)):
        super().__init__('current_saturation', form, 'MCC card (current reference)', doc,
                         'currents near the limit (large velocity steps or fast reversals)', params)

    def _keys(self, v):
        return {'effects.current_saturation.enabled': True, 'effects.current_saturation.at': 'current_loop',
                'effects.current_saturation.I_max': float(v['I_max']),
                'effects.current_saturation.foldback': float(v.get('slope', 0.0)),
                'effects.current_saturation.floor': 0.0, 'effects.current_saturation.soft': self.soft}

    def apply(self, p, v):
        return replace(p, _keep_command_clamp(p, self._keys(v)))

    def changes(self, pc, pf, v):
        return _keep_command_clamp(pc, self._keys(v))

    def _level(self, v, omega):
        return np.maximum(v['I_max'] - v.get('slope', 0.0) * np.abs(omega), 0.0)

    def report_run(self, p, v, pred):
        """The limit where it acted in the fitted run (mean level; a soft limit: the highest current it let
        through), as a recording shows it."""
        a = pred.aux if pred is not None else {}
        if 'V_cmd' not in a or 'omega_m' not in a:
            return {}
        i_cmd = np.abs(a['V_cmd']) * dc_gain(p.current_loop)
        lev = self._level(v, a['omega_m'])
        if self.soft:
            on = i_cmd > 0.25 * lev
            return {'I_max': float(np.max(lev[on] * np.tanh(i_cmd[on] / lev[on])))} if on.any() else {}
        on = i_cmd >= lev
        return {'I_max': float(np.mean(lev[on]))} if on.any() else {}


class Foldback(InnerLimit):
    def __init__(self):
        super().__init__('foldback', 'a current limit that falls with motor speed (I_0 at rest, less by `slope` '
                         'per rad/s), inside the MCC card',
                         (Param('I_max', 5.0, 150.0, 'log', 'A'), Param('slope', 0.0, 2.0, 'lin', 'A/(rad/s)')))

    def nominal(self, p):
        return {**super().nominal(p), 'slope': p.effects.current_saturation.foldback}

    def grid(self, p):
        return [{'I_max': i, 'slope': s} for i in (45.0, 60.0, 75.0) for s in (0.15, 0.4)]

    def report(self, p, v):
        return {'I_max': float(v['I_max']), 'I_0': float(v['I_max']), 'slope': float(v['slope'])}

    def units(self):
        return {'I_max': 'A (where it acted)', 'I_0': 'A (at rest)', 'slope': 'A/(rad/s)'}

    def primary(self, p, v):
        return ['I_0']

    def material(self, p, v):
        cs = p.effects.current_saturation
        lim = min(cs.I_max if cs.enabled else math.inf, self.ceiling(p))
        if v['slope'] < 0.05 and v['I_max'] > 0.95 * lim:
            return f'the fitted limit falls by under 0.05 A per rad/s and starts at the configured {lim:.1f} A'
        return None


class SoftLimit(InnerLimit):
    soft = True

    def __init__(self):
        super().__init__('soft', 'a soft current limit inside the MCC card: linear up to a knee k = knee I_max, '
                         'then k + (I_max - k) tanh((I - k) / (I_max - k)) (knee 0: I_max tanh(I / I_max))',
                         params=(Param('I_max', 5.0, 150.0, 'log', 'A'), Param('knee', 0.0, 0.9, 'lin', '')))

    def nominal(self, p):
        cs = p.effects.current_saturation
        return {**super().nominal(p), 'knee': cs.soft_knee if cs.enabled and cs.soft else 0.0}

    def grid(self, p):
        return [{'I_max': v, 'knee': k} for v in (25.0, 40.0, 55.0, 70.0, 85.0) for k in (0.0, 0.5, 0.75)]

    def _keys(self, v):
        return {**super()._keys(v), 'effects.current_saturation.soft_knee': float(v.get('knee', 0.0))}

    @staticmethod
    def held(i, lim, knee):
        """The current the limit lets through for a demanded current i (A), level lim, knee share."""
        k = knee * lim
        a = np.abs(i)
        return np.where(a > k, k + (lim - k) * np.tanh((a - k) / (lim - k)), a)

    def report_run(self, p, v, pred):
        """The highest current the soft limit let through in the fitted run (what a recording shows)."""
        a = pred.aux if pred is not None else {}
        if 'V_cmd' not in a:
            return {}
        i_cmd = np.abs(a['V_cmd']) * dc_gain(p.current_loop)
        knee = float(v.get('knee', 0.0))
        on = i_cmd > (knee if knee > 0.0 else 0.25) * v['I_max']
        return {'I_max': float(np.max(self.held(i_cmd[on], v['I_max'], knee)))} if on.any() else {}

    def report(self, p, v):
        return {'I_max': float(v['I_max']), 'I_asymptote': float(v['I_max']),
                'I_knee': float(v.get('knee', 0.0) * v['I_max'])}

    def units(self):
        return {'I_max': 'A (highest current let through)', 'I_asymptote': 'A', 'I_knee': 'A (linear below)',
                'knee': 'share of I_asymptote'}

    def primary(self, p, v):
        return ['I_asymptote']

    def material(self, p, v):
        cs = p.effects.current_saturation
        lim = min(cs.I_max if cs.enabled else math.inf, self.ceiling(p))
        if float(self.held(lim, v['I_max'], float(v.get('knee', 0.0)))) > 0.92 * lim:
            return (f'a soft limit towards {v["I_max"]:.0f} A bends the current by under 8 % at the '
                    f'configured {lim:.0f} A')
        return None


class ArmatureLimit(_CurrentLimit):
    """The SCR amplifier's own fast limiter on the armature current: above I_max its output voltage is cut
    back by G (V/A) per ampere of excess, so the current settles a little above I_max (I_max + its droop);
    neither cmd A nor the MCC card's reference shows it, and the PI winds up behind it.

    Fitted as I_max and the droop E_max / G (A: the excess current at the full amplifier voltage): the
    current a recording shows is about I_max + droop (1 - E/E_max), a straight valley in these two where
    (I_max, G) makes a curved one."""

    def __init__(self):
        super().__init__('current_saturation', 'armature', 'SCR amplifier (armature current)',
                         "the amplifier's own limiter on the armature current: E_a cut back by G per ampere "
                         'above I_max (the current holds near I_max + its droop; cmd A does not show it)',
                         'currents near the limit (large velocity steps or fast reversals)',
                         (Param('I_max', 5.0, 150.0, 'log', 'A'), Param('droop', 0.2, 60.0, 'lin', 'A')))

    def nominal(self, p):
        cs = p.effects.current_saturation
        g = cs.armature_gain if cs.armature_gain > 0 else 20.0
        return {**super().nominal(p), 'droop': p.current_loop.E_max / g}

    def grid(self, p):
        return [{'I_max': i, 'droop': d} for i in (30.0, 40.0, 50.0, 60.0, 70.0) for d in (2.0, 6.0, 15.0)]

    def _keys(self, p, v):
        return {'effects.current_saturation.enabled': True, 'effects.current_saturation.at': 'armature',
                'effects.current_saturation.I_max': float(v['I_max']),
                'effects.current_saturation.armature_gain': float(p.current_loop.E_max / v['droop']),
                'effects.current_saturation.foldback': 0.0, 'effects.current_saturation.floor': 0.0,
                'effects.current_saturation.soft': False}

    def apply(self, p, v):
        return replace(p, _keep_command_clamp(p, self._keys(p, v)))

    def changes(self, pc, pf, v):
        return _keep_command_clamp(pc, self._keys(pc, v))

    def report(self, p, v):
        return {'I_max': float(v['I_max'] + v['droop']), 'I_threshold': float(v['I_max']),
                'armature_gain': float(p.current_loop.E_max / v['droop']), 'droop': float(v['droop'])}

    def units(self):
        return {'I_max': 'A (where it held the current)', 'I_threshold': 'A', 'armature_gain': 'V/A',
                'droop': 'A (excess at the full amplifier voltage)'}

    def primary(self, p, v):
        return ['I_threshold']

    def report_run(self, p, v, pred):
        """The current the limiter held (threshold + droop) in the fitted run, as a recording shows it."""
        i = _run_current(pred)
        if i is None:
            return {}
        on = i > v['I_max']
        return {'I_max': float(np.mean(i[on]))} if on.any() else {}


class AmplifierVoltage(_CurrentLimit):
    """The SCR amplifier's voltage rail below 150 V: the current it can push falls with the back EMF
    (a speed foldback): I <= (E_max - K_b w) / R_m."""

    def __init__(self):
        super().__init__('current_saturation', 'amplifier_voltage', 'SCR amplifier output',
                         'the amplifier voltage rail E_max below the configured one (the current available '
                         'falls with speed: a foldback)',
                         'large currents at speed (accelerations, reversals from speed)',
                         (Param('E_max', 10.0, 150.0, 'log', 'V'),))

    def nominal(self, p):
        return {'E_max': p.current_loop.E_max}

    def grid(self, p):
        return [{'E_max': v} for v in (30.0, 45.0, 60.0, 75.0, 90.0, 105.0, 120.0, 135.0)]

    def apply(self, p, v):
        return replace(p, {'current_loop.E_max': float(v['E_max'])})

    def report(self, p, v):
        # the current it allows at rest, where a foldback limit is usually specified
        return {'I_max': float(v['E_max'] / p.motor.R_m), 'E_max': float(v['E_max'])}

    def units(self):
        return {'I_max': 'A (at rest)', 'E_max': 'V'}

    def primary(self, p, v):
        return ['E_max']

    def changes(self, pc, pf, v):
        return {'current_loop.E_max': float(v['E_max'])}

    def magnitude(self, p, v):
        return float(v['E_max'] / p.motor.R_m)

    def material(self, p, v):
        return 'amplifier rail within 5 % of the configured one' if v['E_max'] > 0.95 * p.current_loop.E_max \
            else None

    def plausible(self, p, v):
        if v['E_max'] < 15.0:
            return f'an amplifier rail of {v["E_max"]:.3g} V could not turn the motor at speed'
        return None


# ================================================================ quantization
class Quantization(Candidate):
    """Encoder (and, in position-loop tests, DAC) resolution coarser than configured."""

    def __init__(self):
        super().__init__('quantization', 'encoder', 'absolute encoder (and the DAC)',
                         'absolute-encoder resolution (and the DAC in position-loop tests) coarser than configured',
                         'dish motion of several counts with the encoder recorded',
                         (Param('encoder_bits', 8, 20, 'int', 'bit'),), method='grid')

    def applicable(self, p, rec):
        if rec.encoder is None:
            return 'the recording has no encoder readings'
        return None

    def params_for(self, rec: Recording) -> tuple[Param, ...]:
        if rec.loop == 'position' and rec.demand is not None and not rec.meta.get('demand_replay'):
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


class DacResolution(Candidate):
    """The DAC's resolution read off the recorded applied demand (:mod:`.dac`), not fitted: a demand replay
    is driven by the coarse values themselves. Not in :func:`library`: the doctor reads it as a fact of the
    recording."""

    def __init__(self):
        super().__init__('quantization', 'dac', "servo computer's DAC (read off the recorded demand)",
                         'a DAC coarser than configured: the applied demand sits on a coarser lattice',
                         'a recorded applied demand with several distinct levels',
                         (Param('dac_bits', 4, 16, 'int', 'bit'),), method='grid')

    def nominal(self, p):
        return {'dac_bits': p.effects.quantization.dac_bits}

    def grid(self, p):
        return []

    def report(self, p, v):
        return {'dac_bits': int(v['dac_bits']), 'lsb_V': float(v['lsb_V']), 'levels': int(v['levels'])}

    def units(self):
        return {'dac_bits': 'bit', 'lsb_V': 'V', 'levels': 'distinct levels recorded'}

    def changes(self, pc, pf, v):
        return {'effects.quantization.enabled': True, 'effects.quantization.dac_bits': int(v['dac_bits'])}

    def magnitude(self, p, v):
        return float(v['lsb_V'])


# ================================================================ delay
class _Delay(Candidate):
    at = 'demand'

    def __init__(self, form, acts_at, doc):
        super().__init__('delay', form, acts_at, doc, 'any change of the demand or test input',
                         (Param('seconds', 0.0, 0.5, 'lin', 's'),), method='zoom')

    def nominal(self, p):
        d = p.effects.delay
        return {'seconds': d.seconds if d.enabled and d.at == self.at else 0.0}

    def grid(self, p):
        return [{'seconds': s} for s in (0.005, 0.01, 0.02, 0.035, 0.05, 0.075, 0.1, 0.13, 0.16, 0.2, 0.25, 0.32, 0.4)]

    def apply(self, p, v):
        s = float(v['seconds'])
        return replace(p, {'effects.delay.enabled': s > 0.0, 'effects.delay.seconds': s, 'effects.delay.at': self.at})

    def changes(self, pc, pf, v):
        return {'effects.delay.enabled': True, 'effects.delay.seconds': float(v['seconds']),
                'effects.delay.at': self.at}

    def magnitude(self, p, v):
        return float(v['seconds'])

    def material(self, p, v):
        if abs(v['seconds'] - self.nominal(p)['seconds']) < 0.005:
            return 'delay within 5 ms of the configured one'
        return None

    def plausible(self, p, v):
        if v['seconds'] > 0.3:
            return f'a delay of {1000 * v["seconds"]:.0f} ms: three servo-computer periods'
        return None


class DemandDelay(_Delay):
    at = 'demand'

    def __init__(self):
        super().__init__('demand', 'velocity demand (servo computer, DAC, cabling)',
                         'transport delay on the velocity demand')


class TachoDelay(_Delay):
    at = 'tacho'

    def __init__(self):
        super().__init__('tacho', 'tacho feedback into the card', 'transport delay in the tacho feedback')

    def applicable(self, p, rec):
        return 'the pair model has no delay inside the loop' if p.sim.motors == 'pair' else None


class CommandDelay(_Delay):
    at = 'current_command'

    def __init__(self):
        super().__init__('current_command', 'card output to the MCC card',
                         'transport delay on the current command')

    def applicable(self, p, rec):
        return 'the pair model has no delay inside the loop' if p.sim.motors == 'pair' else None


# ================================================================ parameter deviations
class Deviation(Candidate):
    """One or more physical parameters scaled from their configured values."""

    keys: tuple[str, ...] = ()

    def __init__(self, family, form, acts_at, doc, excites, keys, lo=0.25, hi=4.0, units=(), together=False):
        self.keys = tuple(keys)
        self.together = together        # one factor on every key (a flux change moves K_t and K_b)
        names = ['factor'] if together else [k.split('.')[-1] for k in self.keys]
        params = tuple(Param(n, lo, hi, 'log', '1 (x configured)') for n in names)
        super().__init__(family, form, acts_at, doc, excites, params)
        self._units = dict(zip([k.split('.')[-1] for k in self.keys], units))

    def _f(self, v, key):
        return v['factor'] if self.together else v[key.split('.')[-1]]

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
        return replace(p, {k: float(_value(p, k) * self._f(v, k)) for k in self.keys})

    def report(self, p, v):
        return {k.split('.')[-1]: float(_value(p, k) * self._f(v, k)) for k in self.keys}

    def units(self):
        return dict(self._units)

    def changes(self, pc, pf, v):
        return {k: float(_value(pc, k) * self._f(v, k)) for k in self.keys}

    def magnitude(self, p, v):
        """Relative deviation of the parameter that moved most (signed: +0.2 = 20 % above)."""
        devs = [v[q.name] - 1.0 for q in self.params]
        return float(devs[int(np.argmax(np.abs(devs)))])

    def primary(self, p, v):
        if self.together:
            return [self.keys[0].split('.')[-1]]
        devs = [abs(math.log(v[q.name])) for q in self.params]
        return [self.params[int(np.argmax(devs))].name]

    def material(self, p, v):
        return 'within 5 % of the configured value' if max(abs(v[q.name] - 1.0) for q in self.params) < 0.05 \
            else None

    def plausible(self, p, v):
        f = max((v[q.name] for q in self.params), key=lambda x: abs(math.log(x)))
        if not 1.0 / 3.0 <= f <= 3.0:
            return f'a factor of {f:.3g} on a measured value: beyond what wear, temperature or a mis-set card explain'
        return None


def _antenna_only(p):
    return 'the model has no antenna (sim.load = motor_only)' if p.sim.load != 'antenna' else None


class LoadInertia(Deviation):
    def __init__(self):
        super().__init__('inertia', 'load', 'dish and quadripod',
                         'controlled (J_c) and/or uncontrolled (J_uc) inertia off their Table 2.4 values',
                         'the 1-1.2 Hz anti-resonance/resonance and accelerations of the load',
                         ('mechanics.J_uc', 'mechanics.J_c'), units=('kg m^2', 'kg m^2'))

    def applicable(self, p, rec):
        return _antenna_only(p)


class MotorInertia(Deviation):
    def __init__(self):
        super().__init__('inertia', 'motor', 'motor and gearbox', 'motor + gearbox inertia J_m off its Table 2.4 value',
                         'accelerations of the motor (steps, reversals, the sweep above the resonance)',
                         ('motor.J_m',), units=('kg m^2',))


class StructureStiffness(Deviation):
    def __init__(self):
        super().__init__('stiffness', 'structure', 'slew ring and quadripod',
                         'quadripod (K_ad) and/or slew-ring (K_gp) stiffness off their Table 2.4 values',
                         'the structural modes (sweeps through 1-5 Hz, steps)',
                         ('mechanics.K_ad', 'mechanics.K_gp'), units=('N m/rad', 'N m/rad'))

    def applicable(self, p, rec):
        return _antenna_only(p)


class GearboxStiffness(Deviation):
    def __init__(self):
        super().__init__('stiffness', 'gearbox', 'motor-to-pinion gear train',
                         'motor-to-pinion spring K_mg off its Table 2.4 value',
                         'the upper structural modes (sweeps above 5 Hz, steps)', ('mechanics.K_mg',),
                         units=('N m/rad',))

    def applicable(self, p, rec):
        return _antenna_only(p)


class MotorResistance(Deviation):
    def __init__(self):
        super().__init__('motor_resistance', 'constant', 'armature circuit',
                         'armature resistance R_m off its measured value (motors vary, seed 2.3.3)',
                         'large currents (the amplifier voltage limit) and the current-loop dynamics',
                         ('motor.R_m',), lo=0.2, hi=5.0, units=('ohm',))
        # on the amplifier rail the response is not smooth in R_m (docs/doctor.md "Limits"):
        # a multi-resolution search around the two best points, not gradients
        self.method = 'zoom'
        self.beam = 2


class BrushDrop(Candidate):
    """Carbon brushes on the commutator: a contact drop that hardly grows with the current, V_b above
    I_knee and a resistance V_b / I_knee below it (piecewise linear; a smooth contact curve is fitted by
    its plateau and its knee). The current loop's integrator supplies the drop at any steady current;
    what shows is each current reversal, where the loop has to swing 2 V_b through the knee, and the
    resistance a constant-R_m model would see, larger at small currents."""

    def __init__(self):
        super().__init__('motor_resistance', 'brush_drop', 'brush contacts (armature circuit)',
                         'a brush contact drop V_b min(|I| / I_knee, 1) against the armature current',
                         'current reversals (any test that changes the current\'s sign)',
                         (Param('V_b', 0.2, 20.0, 'log', 'V'), Param('I_knee', 0.1, 10.0, 'log', 'A')))
        self.no_small_claim = ('within the noise a brush drop\'s signature (a voltage loss at each current '
                               'reversal) is also an amplifier dead zone\'s or any other dead band\'s at zero')

    def nominal(self, p):
        bd = p.effects.brush_drop
        return {'V_b': bd.V_b if bd.enabled else 0.0, 'I_knee': bd.I_knee}

    def grid(self, p):
        return [{'V_b': v, 'I_knee': i} for v in (1.0, 2.5, 5.0, 9.0) for i in (0.4, 1.2, 3.5)]

    def _keys(self, v):
        return {'effects.brush_drop.enabled': float(v['V_b']) > 0.0, 'effects.brush_drop.V_b': float(v['V_b']),
                'effects.brush_drop.I_knee': float(v['I_knee'])}

    def apply(self, p, v):
        return replace(p, self._keys(v))

    def changes(self, pc, pf, v):
        return self._keys(v)

    def report(self, p, v):
        return {'V_b': float(v['V_b']), 'I_knee': float(v['I_knee']), 'R_b': float(v['V_b'] / v['I_knee'])}

    def report_run(self, p, v, pred):
        """The resistance a constant-R_m model would see over the fitted run: R_m plus the least-squares
        resistance of the drop, sum(V_br(I) I) / sum(I^2)."""
        i = _run_current(pred)
        if i is None or not np.sum(i * i) > 0:
            return {}
        drop = v['V_b'] * np.minimum(i / v['I_knee'], 1.0)
        return {'R_m': float(p.motor.R_m + np.sum(drop * i) / np.sum(i * i))}

    def units(self):
        return {'V_b': 'V', 'I_knee': 'A', 'R_b': 'ohm (below the knee)',
                'R_m': 'ohm (the constant resistance that drops the same over the test)'}

    def primary(self, p, v):
        return ['V_b']

    def magnitude(self, p, v):
        return float(v['V_b'])

    def material(self, p, v):
        if v['V_b'] < 0.5:
            return f'a brush drop of {v["V_b"]:.2f} V is within what a model of R_m alone absorbs'
        return None

    def plausible(self, p, v):
        if v['V_b'] > 15.0:
            return f'a brush drop of {v["V_b"]:.1f} V: contacts that bad arc and burn'
        return None


class TorqueConstant(Deviation):
    def __init__(self):
        super().__init__('torque_constant', 'torque', 'motor (torque per ampere)',
                         'torque constant K_t off (old, serviced motors: seed 2.3.3)',
                         'accelerations (current per unit acceleration) and the velocity-loop gain',
                         ('motor.K_t',), lo=0.25, hi=4.0, units=('N m/A',))


class Flux(Deviation):
    def __init__(self):
        super().__init__('torque_constant', 'flux', 'motor field (K_t and K_b together)',
                         'the motor\'s field weaker or stronger: K_t and the back-EMF constant K_b move together',
                         'accelerations and speed (back EMF at the amplifier)',
                         ('motor.K_t', 'motor.K_b'), lo=0.25, hi=4.0, units=('N m/A', 'V/(rad/s)'), together=True)


class TorqueSaturation(Candidate):
    """Magnetic saturation of the motor: above I_sat the torque rises by only `slope` K_t per ampere
    (piecewise linear; a smooth saturation curve is fitted by its knee and its slope over the currents
    the test reached). The current loop still regulates the current: I_a shows the extra current the
    velocity loop asks for, not a clamp."""

    def __init__(self):
        super().__init__('torque_constant', 'saturation', 'motor (torque per ampere at high current)',
                         'the torque constant falling above I_sat (magnetic saturation): slope K_t per ampere beyond',
                         'currents well above I_sat (large accelerations)',
                         (Param('I_sat', 5.0, 150.0, 'log', 'A'), Param('slope', 0.0, 1.0, 'lin', '')))

    def nominal(self, p):
        ts = p.effects.torque_saturation
        return {'I_sat': ts.I_sat, 'slope': ts.slope if ts.enabled else 1.0}

    def grid(self, p):
        return [{'I_sat': i, 'slope': s} for i in (25.0, 35.0, 45.0, 60.0) for s in (0.1, 0.4, 0.7)]

    def _keys(self, v):
        return {'effects.torque_saturation.enabled': True, 'effects.torque_saturation.I_sat': float(v['I_sat']),
                'effects.torque_saturation.slope': float(v['slope'])}

    def apply(self, p, v):
        return replace(p, self._keys(v))

    def changes(self, pc, pf, v):
        return self._keys(v)

    def report(self, p, v):
        return {'I_sat': float(v['I_sat']), 'slope': float(v['slope'])}

    def units(self):
        return {'I_sat': 'A', 'slope': 'share of K_t above I_sat', 'K_t': 'N m/A (I^2-weighted over the test)'}

    def primary(self, p, v):
        return ['I_sat']

    def report_run(self, p, v, pred):
        """The torque constant a constant-K_t model would see over the fitted run: K_t(I) I^2-weighted."""
        i = _run_current(pred)
        if i is None:
            return {}
        w = i * i
        if not np.sum(w) > 0:
            return {}
        f = np.where(i > v['I_sat'], (v['I_sat'] + v['slope'] * (i - v['I_sat'])) / np.maximum(i, 1e-12), 1.0)
        return {'K_t': float(p.motor.K_t * np.sum(f * w) / np.sum(w))}

    def magnitude(self, p, v):
        return float(1.0 - v['slope'])

    def material(self, p, v):
        if v['slope'] > 0.9:
            return 'the torque constant falls by under 10 % per ampere above I_sat'
        return None


# ================================================================ sensors
class _SensorScale(Candidate):
    signal = ''

    def __init__(self, family, form, acts_at, doc):
        super().__init__(family, form, acts_at, doc, f'{self.signal} recorded with some amplitude',
                         (Param('gain', 0.5, 1.6, 'log', '1 (x nominal)'),))

    def nominal(self, p):
        return {'gain': 1.0}

    def grid(self, p):
        return [{'gain': g} for g in (0.7, 0.8, 0.9, 0.95, 1.05, 1.1, 1.25, 1.4)]

    def report(self, p, v):
        return {'gain': float(v['gain'])}

    def units(self):
        return {'gain': '1 (x nominal)'}

    def magnitude(self, p, v):
        return float(v['gain'] - 1.0)

    def material(self, p, v):
        return 'within 2 % of the nominal gain' if abs(v['gain'] - 1.0) < 0.02 else None

    def plausible(self, p, v):
        if not 0.6 <= v['gain'] <= 1.5:
            return f'a sensor gain {v["gain"]:.3g} x nominal'
        return None

    def applicable(self, p, rec):
        return None if self.signal in rec.analog else f'the recording has no {self.signal}'


class TachoChannel(_SensorScale):
    signal = 'V_tacho'

    def __init__(self):
        super().__init__('tacho_gain', 'channel', 'DAQ tacho channel (the recording only)',
                         'the recorded tacho voltage scaled (a DAQ gain or divider error): the loop is unaffected')
        self.measurement_only = True

    def measure(self, analog, v):
        return {**analog, 'V_tacho': analog['V_tacho'] * v['gain']}


class TachoLoop(_SensorScale):
    signal = 'V_tacho'

    def __init__(self):
        super().__init__('tacho_gain', 'loop', 'tachogenerator (feeds the card and the DAQ)',
                         'the tacho constant off: the velocity loop regulates a wrong speed and the DAQ reads it')

    def apply(self, p, v):
        return replace(p, {'motor.k_tacho': float(p.motor.k_tacho * v['gain'])})

    def changes(self, pc, pf, v):
        return {'motor.k_tacho': float(pc.motor.k_tacho * v['gain'])}


class _SensorOffset(Candidate):
    signal = 'V_tacho'

    def __init__(self, form, acts_at, doc):
        super().__init__('tacho_offset', form, acts_at, doc, 'any recording of the tacho',
                         (Param('offset', -1.0, 1.0, 'lin', 'V'),))

    def nominal(self, p):
        return {'offset': 0.0}

    def grid(self, p):
        return [{'offset': o} for o in (-0.2, -0.05, -0.02, 0.02, 0.05, 0.2)]

    def report(self, p, v):
        return {'offset': float(v['offset'])}

    def magnitude(self, p, v):
        return float(v['offset'])

    def material(self, p, v):
        return 'a tacho offset under 5 mV' if abs(v['offset']) < 0.005 else None

    def plausible(self, p, v):
        return f'a tacho offset of {v["offset"]:.3g} V' if abs(v['offset']) > 0.8 else None

    def applicable(self, p, rec):
        return None if 'V_tacho' in rec.analog else 'the recording has no V_tacho'


class TachoOffsetChannel(_SensorOffset):
    def __init__(self):
        super().__init__('channel', 'DAQ tacho channel (the recording only)',
                         'an offset on the recorded tacho voltage (DAQ input offset): the loop is unaffected')
        self.measurement_only = True

    def measure(self, analog, v):
        return {**analog, 'V_tacho': analog['V_tacho'] + v['offset']}


class TachoOffsetLoop(_SensorOffset):
    def __init__(self):
        super().__init__('loop', 'tachogenerator (feeds the card and the DAQ)',
                         'an offset in the tacho voltage: the velocity loop drives the motor to cancel it (creep)')

    def inputs(self, p, v):
        # the card sees the offset through tacho A's input and its lead network (DC gain
        # Z_w1 / P_w1): an equivalent demand offset at the reference input
        vl = p.velocity_loop
        c = coefficients(vl)
        g_ref = vl.reference_pot / vl.R26
        if g_ref <= 0:
            return {}
        return {'demand_offset': -(1.0 / vl.R25) * (c.Z_w1 / c.P_w1) * v['offset'] / g_ref}

    def measure(self, analog, v):
        return {**analog, 'V_tacho': analog['V_tacho'] + v['offset']}

    def changes(self, pc, pf, v):
        return {}


class CurrentChannel(_SensorScale):
    signal = 'I_a'

    def __init__(self):
        super().__init__('current_sense_gain', 'channel', 'DAQ current channel (the recording only)',
                         'the recorded current scaled (a DAQ gain or sense-amplifier error): the loop is unaffected')
        self.measurement_only = True

    def measure(self, analog, v):
        return {**analog, 'I_a': analog['I_a'] * v['gain']}


class CurrentSenseLoop(_SensorScale):
    signal = 'I_a'

    def __init__(self):
        super().__init__('current_sense_gain', 'loop', 'MCC current sense (feeds the PI and the DAQ)',
                         'the current sense off: the loop regulates the sensed current, the motor carries '
                         '1/gain times the commanded current, and the DAQ reads the sensed one')

    def apply(self, p, v):
        g = float(v['gain'])
        ch = {'current_loop.R_shunt': float(p.current_loop.R_shunt * g)}
        cs = p.effects.current_saturation
        if cs.enabled:   # the limit is set in volts of command: it stays where it was
            ch['effects.current_saturation.I_max'] = float(cs.I_max / g)
        return replace(p, ch)

    def measure(self, analog, v):
        return {**analog, 'I_a': analog['I_a'] * v['gain']}

    def changes(self, pc, pf, v):
        return {'current_loop.R_shunt': float(pc.current_loop.R_shunt * v['gain'])}


# ================================================================ the library
def library() -> list[Candidate]:
    """Every form of every family, in a fixed order."""
    return [CoulombStiction(), CoulombViscous(), Stribeck(), Backlash('mesh'), Backlash('gearbox'),
            CurrentLoopGain(), PiResistor(), Inductance(), AmplifierLag(),
            CommandClamp(), InnerLimit(), Foldback(), SoftLimit(), ArmatureLimit(), AmplifierVoltage(), Quantization(),
            DemandDelay(), TachoDelay(), CommandDelay(),
            LoadInertia(), MotorInertia(), StructureStiffness(), GearboxStiffness(),
            MotorResistance(), BrushDrop(), TorqueConstant(), Flux(), TorqueSaturation(),
            TachoChannel(), TachoLoop(), TachoOffsetChannel(), TachoOffsetLoop(), CurrentChannel(), CurrentSenseLoop()]


def by_key(key: str) -> Candidate:
    for c in library():
        if c.key == key:
            return c
    raise KeyError(key)


FAMILIES = tuple(dict.fromkeys(c.family for c in library()))
FORMS = {f: tuple(c.form for c in library() if c.family == f) for f in FAMILIES}
#: the families (what a verdict can name), kept under the old name for callers
CANDIDATES = FAMILIES
