"""Drive the model with a recording's inputs and predict what was measured.

Velocity-loop tests: the recorded test input (V) drives the card with the DAC
held at 0 (``controller='none'``); position-loop tests: the recorded
reference (rad, at the 10 Hz ticks) drives the classical position loop. The
test input is replayed from its spec (the function generator's settings) when
the recording carries one that agrees with the recorded samples, from the
samples otherwise (zero-order hold for piecewise-constant signals, PCHIP for
smooth ones).

A position-loop recording that carries its applied demand (``drive/applied_demand``)
is replayed with that demand as the input (``demand replay``): the plant is
what is under diagnosis, and the recorded demand is what drove it. Whatever
the controller was (the classical loop, the LQG, an outside one, a swap
between them recorded in ``drive/applied_demand.controller``, a safe stop),
its own implementation then never enters the comparison: a closed-loop replay
through the project's G2 would compare two controllers as well as two plants,
and the encoder's count sequence in a quantized loop amplifies any small
difference into a different demand history. Without a recorded demand the
classical loop is closed on the recorded reference.

:class:`SimCache` keeps one simulator per parameter set and shares the analog
model (8 modes, expm) between parameter sets that differ only in effects the
kernel takes as settings (friction, backlash, clamps, delay, quantization):
that is what makes thousands of fits affordable.
"""
from __future__ import annotations

import collections
import dataclasses
import math

import numpy as np

from gmrt_common.axis_params import AxisParams
from gmrt_common.params import replace
from gmrt_common.quantizers import encoder_lsb
from gmrt_common.discrete import discretize
from gmrt_sim.analog import AnalogModel, structure
from gmrt_sim.batch import Scenario, Simulator
from gmrt_velocity_loop.bandwidth import effective
from gmrt_velocity_loop.current_loop import v_cmd_limit

from .recording import ANALOG, Recording
from .signals import SampledInput, TickReference, input_from_spec

__all__ = ['SimCache', 'Prediction', 'Replayer', 'resolve']


def resolve(p: AxisParams) -> AxisParams:
    """`p` with the current-loop bandwidth effect resolved into current_loop.forward_gain (and switched off).

    Candidates are fitted on the resolved set, so that changing another parameter
    does not silently re-solve the loop gain.
    """
    if p.effects.current_loop_bandwidth.enabled:
        p = replace(effective(p), {'effects.current_loop_bandwidth.enabled': False})
    return p


#: settings that only the kernel reads (clamp levels, the rail): they never change the analog model
_KERNEL_ONLY = {'current_loop': ('E_max',), 'velocity_loop': ('V_cmd_max',)}


def _model_key(p: AxisParams):
    """What decides the analog model: the blocks' parameters (not the kernel's clamp levels) and
    the places of the effects that change its structure."""
    groups = []
    for grp in ('motor', 'current_loop', 'velocity_loop', 'mechanics', 'sim'):
        g = getattr(p, grp)
        drop = _KERNEL_ONLY.get(grp)
        if drop:
            g = dataclasses.replace(g, **{k: 0.0 for k in drop})
        groups.append(g)
    shape = structure(p)     # (inner limit, armature limiter, torque saturation, loop delay, brush drop)
    _, armature, kt, _, brush = shape
    # the values of the effects that enter the mode matrices (affine: see _EFFECT_AFFINE)
    bd = p.effects.brush_drop
    groups.append((p.effects.current_saturation.armature_gain if armature else None,
                   p.effects.torque_saturation.slope if kt else None,
                   bd.V_b / bd.I_knee if brush else None,
                   p.effects.backlash.at))        # which stiffness the gap mode removes
    return tuple(groups) + shape


#: parameters whose every entry in the continuous mode matrices is affine in the
#: parameter ('lin') or in its reciprocal ('inv') (checked numerically before use)
AFFINE = {'motor.R_m': 'lin', 'motor.K_t': 'lin', 'mechanics.J_uc': 'inv', 'mechanics.J_c': 'inv',
          'mechanics.K_ad': 'lin', 'mechanics.K_gp': 'lin', 'current_loop.forward_gain': 'lin',
          'motor.L_a': 'inv', 'motor.J_m': 'inv', 'motor.K_b': 'lin', 'motor.B_m': 'lin',
          'mechanics.K_mg': 'lin', 'motor.k_tacho': 'lin', 'current_loop.R_shunt': 'lin',
          'current_loop.amp_lag': 'inv', 'current_loop.R22': 'inv'}
_GROUPS = ('motor', 'current_loop', 'velocity_loop', 'mechanics', 'sim')
#: effect values in the mode matrices, affine too (the armature limiter's gain, the torque saturation's
#: slope), and the pairs whose product enters them (a model moving both is built in full)
_EFFECT_AFFINE = ('effects.current_saturation.armature_gain', 'effects.torque_saturation.slope',
                  'effects.brush_drop.V_b')
AFFINE.update({k: 'lin' for k in _EFFECT_AFFINE})
AFFINE['effects.brush_drop.I_knee'] = 'inv'       # the brushes' resistance below the knee is V_b / I_knee
_CROSS = ({'motor.K_t', 'effects.torque_saturation.slope'}, {'effects.brush_drop.V_b', 'effects.brush_drop.I_knee'})


def _get(p: AxisParams, key: str) -> float:
    obj = p
    for leaf in key.split('.'):
        obj = getattr(obj, leaf)
    return float(obj)


def _tf(kind: str, v: float) -> float:
    return 1.0 / v if kind == 'inv' else v


class _Family:
    """A base analog model and its exact directional derivatives along :data:`AFFINE`
    parameters: the analog model of a parameter deviation then costs an affine
    combination of the continuous mode matrices and one expm per mode, instead
    of python-control's interconnection of every block in every mode."""

    def __init__(self, model0: AnalogModel):
        self.m0 = model0
        self.p0 = model0.p
        self.h = model0.h
        self.dirs: dict = {}
        self.shape = _model_key(self.p0)[-5:]

    def _value(self, p: AxisParams, key: str) -> float:
        return _get(p, key)

    def direction(self, key: str):
        if key in self.dirs:
            return self.dirs[key]
        kind = AFFINE[key]
        v0 = self._value(self.p0, key)
        pts = (v0 * 1.05, v0 * 1.12) if v0 != 0.0 else (0.05, 0.12)
        try:
            m1 = AnalogModel.build(replace(self.p0, {key: pts[0]}), self.h)
            m2 = AnalogModel.build(replace(self.p0, {key: pts[1]}), self.h)
        except ValueError:
            self.dirs[key] = None
            return None
        u0, u1, u2 = _tf(kind, v0), _tf(kind, pts[0]), _tf(kind, pts[1])
        d, ok = [], True
        for name in 'ABCD':
            a, b, c = getattr(self.m0, name), getattr(m1, name), getattr(m2, name)
            if a.shape != b.shape or a.shape != c.shape:
                ok = False
                break
            dd = (b - a) / (u1 - u0)
            scale = np.maximum(np.maximum(np.abs(a), np.abs(b)), np.abs(c))
            if np.any(np.abs(a + (u2 - u0) * dd - c) > 1e-7 * scale + 1e-12 * (np.max(np.abs(c)) + 1e-300)):
                ok = False
                break
            d.append(dd)
        self.dirs[key] = tuple(d) if ok else None
        return self.dirs[key]

    def model(self, p: AxisParams) -> AnalogModel | None:
        """The analog model of `p`, or None when `p` is not an affine neighbour of the base."""
        if p.sim != self.p0.sim or _model_key(p)[-5:] != self.shape:
            return None
        if (p.current_loop.amp_lag > 0.0) != (self.p0.current_loop.amp_lag > 0.0):
            return None                       # the amplifier lag adds a state
        changes = {}
        for grp in _GROUPS[:-1]:
            a, b = getattr(self.p0, grp), getattr(p, grp)
            if a == b:
                continue
            for f in dataclasses.fields(a):
                va, vb = getattr(a, f.name), getattr(b, f.name)
                if va != vb:
                    key = f'{grp}.{f.name}'
                    if f.name in _KERNEL_ONLY.get(grp, ()):
                        continue
                    if key not in AFFINE:
                        return None
                    changes[key] = (va, vb)
        _, arm, kt, _, brush = self.shape
        for key, on in zip(_EFFECT_AFFINE + ('effects.brush_drop.I_knee',), (arm, kt, brush, brush)):
            va, vb = _get(self.p0, key), _get(p, key)
            if on and va != vb:
                changes[key] = (va, vb)
        if any(pair <= set(changes) for pair in _CROSS):
            return None
        M = [getattr(self.m0, name).copy() for name in 'ABCD']
        for key, (va, vb) in changes.items():
            d = self.direction(key)
            if d is None:
                return None
            kind = AFFINE[key]
            du = _tf(kind, vb) - _tf(kind, va)
            for i in range(4):
                M[i] += du * d[i]
        A, B, C, D = (np.ascontiguousarray(x) for x in M)
        Phi = np.empty_like(self.m0.Phi)
        Gam = np.empty_like(self.m0.Gam)
        for m in range(A.shape[0]):
            Phi[m], Gam[m] = discretize(A[m], B[m], self.h)
        return dataclasses.replace(self.m0, p=p, A=A, B=B, C=C, D=D, Phi=Phi, Gam=Gam)


def _structure(p: AxisParams):
    """Models of one structure share a family (same states, inputs and modes)."""
    return _model_key(p)[-5:] + (p.current_loop.amp_lag > 0.0, p.sim, p.effects.backlash.at)


class SimCache:
    """Simulators by parameter set, sharing analog models between sets with the same physics.

    The first parameter set requested is the base: deviations from it along
    :data:`AFFINE` parameters get their analog model from :class:`_Family`;
    anything else is built by :class:`gmrt_sim.batch.Simulator` itself.
    """

    def __init__(self, maxsize: int = 48, fast: bool = True):
        self.maxsize = maxsize
        self.fast = fast
        self._models: collections.OrderedDict = collections.OrderedDict()
        self._sims: collections.OrderedDict = collections.OrderedDict()
        self._families: dict = {}
        self.builds = 0
        self.fast_builds = 0
        self.runs = 0

    def get(self, p: AxisParams) -> Simulator:
        sim = self._sims.get(p)
        if sim is not None:
            self._sims.move_to_end(p)
            return sim
        pe = effective(p)
        key = _model_key(pe)
        base = self._models.get(key)
        if base is None:
            model = None
            fam = self._families.get(_structure(pe))
            if self.fast and fam is not None:
                model = fam.model(pe)
            if model is None:
                sim = Simulator(p)
                self.builds += 1
                if self.fast and fam is None:
                    self._families[_structure(pe)] = _Family(sim.model)
            else:
                sim = Simulator(p, model=model)
                self.fast_builds += 1
            self._models[key] = sim
            if len(self._models) > self.maxsize:
                self._models.popitem(last=False)
        else:
            self._models.move_to_end(key)
            # same analog model, other kernel settings (friction, limits, backlash, quantization)
            sim = Simulator(p, model=base.model)
        self._sims[p] = sim
        if len(self._sims) > 4 * self.maxsize:
            self._sims.popitem(last=False)
        return sim


class _Memo:
    """A test signal evaluated once for the simulator's (always identical) time grid."""

    def __init__(self, f):
        self.f = f
        self._key = None
        self._val = None
        self.steps: dict = {}            # the input's change on the cmd A path, by delay (Replayer._input_step)
        for attr in ('rate', 'start'):
            if hasattr(f, attr):
                setattr(self, attr, getattr(f, attr))

    def __call__(self, t):
        if np.ndim(t) == 0:
            return self.f(t)
        t = np.asarray(t)
        key = (t.shape, float(t[0]), float(t[-1])) if t.size else (t.shape,)
        if key != self._key:
            self._key, self._val = key, np.asarray(self.f(t), dtype=float) * np.ones(t.shape)
        return self._val


@dataclasses.dataclass
class Prediction:
    """What the model predicts for a recording's measured outputs (on the recording's time bases)."""

    analog: dict[str, np.ndarray]        # at rec.t
    encoder: np.ndarray | None           # rad at rec.t_tick (as the model's encoder reads it)
    theta_tick: np.ndarray | None        # rad at rec.t_tick, unquantized dish position
    demand: np.ndarray | None            # V at rec.t_tick
    aux: dict[str, np.ndarray]           # omega_m, E_a, V_cmd_free at rec.t (for the regimes)
    params: AxisParams
    #: per analog channel, (t, y) at every simulator step as the DAQ reads it (float32): the
    #: objective shifts a channel by its skew on this grid, not between the channel's own samples
    #: (a 28 Hz sweep on a 100 Hz channel, shifted 1 ms between samples, reads 11 % high)
    fine: dict = dataclasses.field(default_factory=dict)

    def measured_like(self, names) -> dict[str, np.ndarray]:
        out = {}
        for n in names:
            if n in self.analog:
                out[n] = self.analog[n]
            elif n == 'encoder':
                out[n] = self.encoder
            elif n == 'demand':
                out[n] = self.demand
        return out


class RecordedDemand:
    """A controller that outputs the recorded applied demand (V) at its ticks (demand replay)."""

    def __init__(self, t_tick: np.ndarray, demand: np.ndarray, T: float):
        self.t = np.asarray(t_tick, dtype=float)
        self.u = np.asarray(demand, dtype=float)
        self.T = T

    def step(self, t, theta_ref, meas):
        i = int(np.searchsorted(self.t, t + 1e-9, side='right')) - 1
        return float(self.u[min(max(i, 0), self.u.size - 1)]) if i >= 0 else 0.0


class _Advanced:
    """f(t + dt): a test signal evaluated half a simulator step ahead (see Replayer)."""

    def __init__(self, f, dt: float):
        self.f, self.dt = f, dt
        for attr in ('rate', 'start'):
            if hasattr(f, attr):
                setattr(self, attr, getattr(f, attr))

    def __call__(self, t):
        return self.f(np.asarray(t, dtype=float) + self.dt)


class _Offset:
    """A test signal plus a constant (a tacho offset inside the loop acts as a demand offset)."""

    def __init__(self, f, offset: float):
        self.f, self.offset = f, offset
        for attr in ('rate', 'start'):
            if hasattr(f, attr):
                setattr(self, attr, getattr(f, attr))

    def __call__(self, t):
        return np.asarray(self.f(t), dtype=float) + self.offset


#: how far (s) the recorded test input may be read from the generator's own instant when it is checked
#: against its spec (channel skew of a multiplexed DAQ, half a period of an averaging one)
SPEC_SKEW_S = 0.008


class Replayer:
    """Replays one recording through any parameter set."""

    #: recent runs kept (candidates that change only what the DAQ reads reuse the nominal run)
    MEMO = 6

    def __init__(self, rec: Recording, p: AxisParams, cache: SimCache | None = None):
        self.rec = rec
        self.p0 = p
        self.cache = cache or SimCache()
        self.notes: list[str] = []
        self._runs: collections.OrderedDict = collections.OrderedDict()
        T = p.position_loop.T
        h = p.sim.h
        ends = [float(rec.times(n)[-1]) for n in rec.analog] + ([float(rec.t[-1])] if rec.t is not None else [])
        if rec.t_tick is not None:
            ends.append(rec.t_tick[-1] + T)
        self.duration = math.ceil(max(ends) / T - 1e-6) * T
        # the model is recorded at every step h: a DAQ sample is read off it at its own instant, or
        # as the mean over its sample period when the DAQ averages (`convention`, a nuisance the
        # pipeline chooses per channel on the nominal model)
        self.record_every = h
        self.convention = {n: 'instantaneous' for n in rec.analog}
        self.test_input = self._test_input()
        # the simulator holds its input over each step of h: sampled at the step's middle, the held
        # input is centred on the continuous one (sampled at its start, the response lags h / 2)
        self._memo = _Memo(_Advanced(self.test_input, 0.5 * h)) if self.test_input is not None else None
        # a recorded wind torque (wind/torque) is a measured input: replayed held per sample (the
        # graph's plant holds each sample of its wind node), or through its samples when they are
        # readings of a continuous torque (:meth:`set_wind_samples`, a nuisance chosen on the nominal model)
        self.wind_samples = 'held'
        self._wind = _Memo(SampledInput(rec.t_wind, rec.wind, mode='zoh')) if rec.wind is not None else None
        if rec.wind is not None:
            self.notes.append(f'wind torque replayed from {rec.wind.size} recorded samples '
                              f'(rms {float(np.sqrt(np.mean(rec.wind ** 2))):.4g} N m)')
        self.reference = None
        self.replay_demand = None
        if rec.loop == 'position':
            self.reference = TickReference(rec.t_tick, rec.theta_ref)
            why = self._demand_replay_reason()
            if why:
                dt = float(np.median(np.diff(rec.t_tick)))
                Tc = round(dt / h) * h
                self.replay_demand = RecordedDemand(rec.t_tick, rec.demand, Tc)
                rec.meta['demand_replay'] = why
                self.notes.append(f'{why}: the recorded applied demand (drive/applied_demand, every '
                                  f'{1000 * Tc:.0f} ms) drives the model (demand replay), so the plant is '
                                  f'diagnosed, not the controller')
        self.initial = rec.meta.get('initial') or self._infer_initial()
        if self.initial not in ('rest', 'tracking'):
            self.initial = 'rest'
        self.theta0 = self._theta0(p)

    # ----------------------------------------------------------- the recording's own facts
    def _demand_replay_reason(self) -> str | None:
        rec = self.rec
        ctrls = rec.meta.get('controllers')            # per tick, from drive/applied_demand.controller
        if rec.demand is None:
            return None
        why = self._controller_facts(ctrls)
        return why or 'the recording carries its applied demand'

    def _controller_facts(self, ctrls) -> str | None:
        rec = self.rec
        if ctrls is not None and len(ctrls):
            names = list(dict.fromkeys(c for c in ctrls if c))
            if len(names) > 1:
                k = next(i for i, c in enumerate(ctrls) if c != ctrls[0])
                return (f'the controller was swapped during the recording ({" -> ".join(names)}, first at '
                        f't = {rec.t_tick[min(k, rec.t_tick.size - 1)]:.2f} s)')
            if names and names[0] not in ('position_loop',):
                return f'the demand came from the controller {names[0]!r}, not the classical position loop'
        if rec.meta.get('safe_stop_ticks'):
            return f'the drive went through a safe stop ({rec.meta["safe_stop_ticks"]} ticks)'
        return None

    def _infer_initial(self) -> str:
        """'tracking' when the recording starts in motion (a ramp under way), else 'rest'."""
        rec = self.rec
        if rec.loop != 'position' or rec.theta_ref is None or rec.theta_ref.size < 4:
            return 'rest'
        moving_ref = abs(rec.theta_ref[3] - rec.theta_ref[0]) > 1e-9
        if 'V_tacho' in rec.analog and rec.t is not None:
            n = max(int(0.05 / max(rec.dt, 1e-6)), 3)
            v0 = float(np.median(rec.analog['V_tacho'][:n]))
            noise = 1.4826 * float(np.median(np.abs(np.diff(rec.analog['V_tacho'][:200], 2)))) / math.sqrt(6) + 1e-6
            if abs(v0) > 6.0 * noise / math.sqrt(n) and moving_ref:
                self.notes.append(f'the recording starts in motion (tacho {v0:.3g} V at t = 0 while the reference '
                                  f'ramps): replayed from steady tracking')
                return 'tracking'
        return 'rest'

    # ----------------------------------------------------------- inputs
    def _test_input(self):
        rec = self.rec
        if rec.loop != 'velocity':
            return None
        spec = rec.meta.get('test_input_spec')
        if spec:
            try:
                f = input_from_spec(spec)
                ti = rec.times('test_input')
                u = np.asarray(f(ti), dtype=float) * np.ones(ti.size)
            except (ValueError, TypeError) as exc:
                self.notes.append(f'test-input spec ignored ({exc}); replaying the recorded samples')
            else:
                d = np.abs(u - rec.test_input)
                noise = 1.4826 * np.median(np.abs(np.diff(rec.test_input, 2))) / math.sqrt(6.0)
                # a DAQ reads the generator's channel up to a few ms early or late, and may average it
                # over its period: the spec may move by as much as it does within SPEC_SKEW_S of a sample
                near = [np.asarray(f(ti + s), dtype=float) * np.ones(ti.size)
                        for s in np.linspace(-SPEC_SKEW_S, SPEC_SKEW_S, 9)]
                spread = np.max(near, axis=0) - np.min(near, axis=0)
                tol = 6.0 * noise + 1e-3 * (np.max(np.abs(rec.test_input)) + 1e-9) + spread
                agree = float(np.mean(d <= tol))
                if agree >= 0.98:
                    self.notes.append(f'test input replayed from its spec ({spec.get("kind")}); '
                                      f'{100 * agree:.1f} % of the recorded samples agree with it')
                    return f
                self.notes.append(f'test-input spec disagrees with the recorded samples '
                                  f'(only {100 * agree:.1f} % agree); replaying the samples')
        s = SampledInput(rec.times('test_input'), rec.test_input)
        self.notes.append(f'test input replayed from the recorded samples ({s.mode})')
        return s

    def _theta0(self, p: AxisParams) -> float:
        rec = self.rec
        q = p.effects.quantization
        lsb = encoder_lsb(q.encoder_bits) if q.enabled else 0.0
        if rec.encoder is not None:
            return float(rec.encoder[0]) + 0.5 * lsb
        if rec.theta_ref is not None:
            return float(rec.theta_ref[0])
        return 0.0

    def fit_theta0(self, p: AxisParams, cost) -> float:
        """Position-loop tests: choose the dish's sub-count starting position.

        The encoder is in the loop, so where inside the first encoder count the dish
        starts decides the loop's whole sequence of counts (and DAC codes); the first
        reading only says which count. Candidates: the recorded reference at t = 0 when
        it lies in that count (a test that starts at rest on its reference), and 16
        evenly spaced positions in the count; the one that replays `p` best (cost(pred))
        is kept for every candidate effect alike."""
        rec = self.rec
        q = p.effects.quantization
        if rec.loop != 'position' or self.initial != 'rest' or rec.encoder is None or not q.enabled \
                or self.replay_demand is not None:     # replayed from its demand: the encoder is outside the loop
            return self.theta0
        lsb = encoder_lsb(q.encoder_bits)
        e0 = float(rec.encoder[0])
        cands = [e0 + (k + 0.5) * lsb / 16.0 for k in range(16)]
        if rec.theta_ref is not None and e0 - 1e-12 <= rec.theta_ref[0] < e0 + lsb:
            cands.insert(0, float(rec.theta_ref[0]))
        best, best_c = self.theta0, math.inf
        for th in cands:
            c = cost(self.run(p, theta0=th))
            if c < best_c:
                best, best_c = th, c
        self.theta0 = best
        self.notes.append(f'dish start chosen inside the first encoder count: {best:.9f} rad '
                          f'(count at {e0:.9f} rad, {len(cands)} candidates)')
        return best

    def scenario(self, extras: dict | None = None) -> Scenario:
        kw = dict(duration=self.duration, record_every=self.record_every, initial=self.initial,
                  theta0=self.theta0)
        if self.rec.wind is not None:
            kw['wind'] = self._wind
        off = float((extras or {}).get('demand_offset', 0.0))
        if self.rec.loop == 'velocity':
            f = self._memo if off == 0.0 else _Offset(self._memo, off)
            return Scenario(test_input=f, controller='none', **kw)
        if off != 0.0:
            kw['test_input'] = _Offset(lambda t: np.zeros(np.shape(t)), off)
        ctrl = self.replay_demand if self.replay_demand is not None else 'position_loop'
        return Scenario(reference=self.reference, controller=ctrl, **kw)

    # ----------------------------------------------------------- run
    def run(self, p: AxisParams, theta0: float | None = None, extras: dict | None = None) -> Prediction:
        key = (p, theta0 if theta0 is not None else self.theta0, tuple(sorted((extras or {}).items())))
        hit = self._runs.get(key)
        if hit is not None:
            self._runs.move_to_end(key)
            return hit
        pred = self._run(p, theta0, extras)
        self._runs[key] = pred
        if len(self._runs) > self.MEMO:
            self._runs.popitem(last=False)
        return pred

    def _run(self, p: AxisParams, theta0: float | None, extras: dict | None) -> Prediction:
        sim = self.cache.get(p)
        self.cache.runs += 1
        sc = self.scenario(extras)
        if theta0 is not None:
            sc.theta0 = theta0
        res = sim.run(sc)
        rec = self.rec
        analog, aux, fine = {}, {}, {}
        if rec.t is not None:
            for name in ANALOG:
                if name in rec.analog:
                    y = res.signal(name)
                    if name == 'V_cmd' and self.test_input is not None:
                        y = y + self._feedthrough(sim, res, res.t, sc)
                    yc = self.read(name, res.t, y)
                    analog[name] = np.interp(rec.times(name), res.t, yc)
                    fine[name] = (res.t, yc.astype(np.float32))
            idx = self._index(res.t, rec.t)
            for name in ('omega_m', 'E_a', 'V_cmd_free', 'V_cmd', 'I_a'):
                aux[name] = self._at(res.t, res.signal(name), rec.t, idx)
            aux['V_cmd_limit'] = np.full(rec.t.size, v_cmd_limit(sim.p))
            aux['E_max'] = np.full(rec.t.size, sim.p.current_loop.E_max)
        enc = theta = dem = None
        if rec.t_tick is not None:
            # the recording's ticks may be the graph's base ticks (20 Hz with the LQG node
            # in the graph), not only the position loop's 10 Hz: the encoder is read from
            # the dish angle at each recorded instant, the DAC output held from its tick
            th = res.signal('theta_c')
            theta = np.interp(rec.t_tick, np.r_[0.0, res.t], np.r_[sc.theta0, th])
            q = sim.p.effects.quantization
            enc = np.floor(theta / encoder_lsb(q.encoder_bits) + 1e-9) * encoder_lsb(q.encoder_bits) \
                if q.enabled else theta.copy()
            T = float(res.t_tick[1] - res.t_tick[0]) if res.t_tick.size > 1 else sim.T
            j = np.clip(np.floor(rec.t_tick / T + 1e-6).astype(int), 0, res.t_tick.size - 1)
            on_tick = np.abs(rec.t_tick - j * T) < 1e-6
            enc = np.where(on_tick, res.encoder[j], enc)
            dem = res.demand[j]
        return Prediction(analog=analog, encoder=enc, theta_tick=theta, demand=dem, aux=aux, params=p, fine=fine)

    def input_step_spread(self, p: AxisParams) -> dict[str, np.ndarray]:
        """Per analog channel, how much the model's reading moves when every step of a recorded
        piecewise-constant test input is placed a whole sample period earlier (the DAQ saw it
        between two samples, not where): zero away from the steps; {} when the input is not such."""
        f = self.test_input
        if not isinstance(f, SampledInput) or f.mode != 'zoh' or self.rec.t is None:
            return {}
        memo = self._memo
        try:
            self._memo = _Memo(_Advanced(f.with_lead(1.0), 0.5 * self.p0.sim.h))
            early = self._run(p, None, None)
        finally:
            self._memo = memo
        late = self.run(p)
        return {n: early.analog[n] - late.analog[n] for n in late.analog}

    def set_wind_samples(self, kind: str) -> None:
        """How the recorded wind samples stand for the torque on the dish: 'held' (each sample applied
        until the next, as the graph's plant applies its wind node's) or 'sampled' (readings of a
        continuous torque, replayed through a cubic spline of the samples)."""
        if self.rec.wind is None or kind == self.wind_samples:
            return
        if kind not in ('held', 'sampled'):
            raise ValueError(f"wind samples are 'held' or 'sampled', not {kind!r}")
        self.wind_samples = kind
        self._wind = _Memo(SampledInput(self.rec.t_wind, self.rec.wind, mode='zoh' if kind == 'held' else 'spline'))
        self._runs.clear()

    def set_convention(self, convention: dict) -> None:
        """How the DAQ read each channel ('instantaneous' or 'averaged' over its sample period)."""
        self.convention.update(convention)
        self._runs.clear()

    def read(self, name: str, t_sim: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The model's signal `y` at the simulator's rows as the DAQ would read channel `name` there
        (itself, or its mean over the DAQ period before each row)."""
        tt = self.rec.times(name)
        if self.convention.get(name) == 'averaged' and tt.size > 1:
            # an averaging ADC averages over its conversion period, the DAQ's base period, also on
            # a channel it keeps only every n-th sample of (cmd A)
            dt = self.rec.dt
            n = max(int(round(dt / (t_sim[1] - t_sim[0]))), 1)
            if n > 1:
                c = np.concatenate([[0.0], np.cumsum(y)])
                avg = np.empty_like(y)
                avg[n - 1:] = (c[n:] - c[:-n]) / n
                avg[:n - 1] = c[1:n] / np.arange(1, n)
                y = avg
        return y

    def _feedthrough(self, sim, res, t: np.ndarray, sc) -> np.ndarray:
        """cmd A has a direct path from the demand (the card's proportional gain): the simulator's output
        at the end of a step carries the input held over that step, half a step old; the correction puts
        the input of the sample's own instant on that path (zero while the command is clamped)."""
        m = sim.model
        kd = float(m.D[0][m.output_index('V_cmd'), m.input_index('V_d')])
        if kd == 0.0:
            return np.zeros(t.size)
        dl = sim.p.effects.delay
        d = round(dl.seconds / sim.h) * sim.h if dl.enabled and dl.at == 'demand' else 0.0
        du = self._input_step(sc.test_input, t, d, sim.h)
        free = np.interp(t, res.t, res.signal('V_cmd_free'))
        clamped = np.abs(free) > v_cmd_limit(sim.p) * (1.0 + 1e-9)
        return np.where(clamped, 0.0, kd * du)

    def _input_step(self, f, t: np.ndarray, d: float, h: float) -> np.ndarray:
        """The input's change over the half step before each instant of `t` (delayed by `d`): the same
        for every parameter set replayed with one input (kept by the input's memo), evaluated afresh
        for an offset input."""
        key = (d, h, t.size, float(t[0]), float(t[-1])) if t.size else None
        own = isinstance(f, _Memo) and key is not None      # the memo of one input keeps its own steps
        if own and key in f.steps:
            return f.steps[key]
        # f is the input advanced by h / 2 (see __init__); at an instant that is a step's own, the
        # reading is the input just before it (its left limit), as the simulator's is
        eps = 1e-6 * h
        du = np.asarray(f(t - d - 0.5 * h - eps), dtype=float) - np.asarray(f(t - d - h), dtype=float)
        if own:
            f.steps[key] = du
        return du

    @staticmethod
    def _index(t_sim: np.ndarray, t_rec: np.ndarray):
        """Row indices of t_rec in t_sim when every recorded instant is a simulator row, else None."""
        dt = t_sim[0]
        i = np.round(t_rec / dt).astype(int) - 1
        if i.min() < 0 or i.max() >= t_sim.size:
            return None
        if np.max(np.abs(t_sim[i] - t_rec)) > 1e-6 * dt:
            return None
        return i

    @staticmethod
    def _at(t_sim, y, t_rec, idx):
        if idx is not None:
            return y[idx]
        return np.interp(t_rec, t_sim, y)
