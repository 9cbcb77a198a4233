"""The plant of the node graph, ROS-free: mechanics, motor friction, backlash and the hardware limits.

Input per exchange interval: the armature current waveform (A, one sample per
internal step h, from the drive) and the wind torque (N m, per step). The
current becomes motor torque through K_t; the mechanics (four inertias, or
the bare motor shaft for the section 2.2 test) are discretised exactly at h
per backlash mode and stepped by the one kernel, :func:`gmrt_common.kernel.advance`,
with the implicit stick-slip friction of the motor.

Hardware limits (what the real axis enforces):

* current: each applied sample is clamped to +-``current_limit`` (80 A for the
  equivalent motor, 2 x 40 A);
* overspeed: |omega_m| > overspeed_factor x limits.speed_max trips the drive (the
  2000 rpm of limits.speed_max itself is what a full 10 V demand asks for, and the
  velocity-demand limit keeps it there; the trip sits above it, at 110 % by default);
* final limit switches: the axis angle beyond limits.travel_min / travel_max
  (azimuth +-270 deg, elevation 15..110 deg) while moving outward trips it.

A trip is latched: the drive current is cut and the brake holds the axis (all
speeds set to zero and the state held) until :meth:`PlantCore.reset_interlocks`.

Measurements are those of the hardware: tacho A/B (V), motor currents A/B (A),
the absolute encoder (counts, rad), the interlock bits.
"""
from __future__ import annotations

import dataclasses
import math

import control as ct
import numpy as np

from gmrt_common.axis_params import AxisParams
from gmrt_common.discrete import discretize
from gmrt_common.kernel import Config, advance
from gmrt_plant.mechanics import STATES, backlash_stiffness, mechanics_block, motor_only_block
from gmrt_common.quantizers import encoder_lsb
from gmrt_plant.interlocks import (INTERLOCK_CURRENT_LIMIT, INTERLOCK_FINAL_LIMIT_HIGH,
                                   INTERLOCK_FINAL_LIMIT_LOW, INTERLOCK_INPUT_FAULT, INTERLOCK_OVERSPEED)
from gmrt_plant.interlocks import LATCHED as _LATCHED

__all__ = ['PlantCore', 'PlantMeasurement', 'INPUTS', 'OUTPUTS', 'plant_system', 'rest_state',
           'INTERLOCK_OVERSPEED', 'INTERLOCK_FINAL_LIMIT_LOW', 'INTERLOCK_FINAL_LIMIT_HIGH',
           'INTERLOCK_CURRENT_LIMIT', 'INTERLOCK_INPUT_FAULT']


#: inputs of the plant sub-system: armature current (A), friction, wind, backlash offset (N m)
INPUTS = ('I_a', 'tau_f', 'tau_w', 'tau_bl')
#: outputs: the mechanics states, the mesh twist, the friction torque actually applied
OUTPUTS = STATES + ('delta_mesh', 'tau_f')


def plant_system(p: AxisParams, gap: bool = False) -> ct.StateSpace:
    """The plant sub-system of one backlash mode, from the same blocks as :func:`gmrt_sim.analog.analog_system`."""
    if p.sim.motors != 'equivalent':
        raise NotImplementedError("the node graph runs sim.motors: equivalent; the 'pair' topology is "
                                  "available in the batch simulator only")
    if p.sim.load == 'antenna':
        mech = mechanics_block(p.mechanics, p.motor, engaged=not gap, backlash_at=p.effects.backlash.at)
    else:
        mo = motor_only_block(p.motor)
        mech = ct.ss(mo.A, mo.B, np.vstack([mo.C, np.zeros((1, 2))]), np.zeros((3, 4)),
                     states=['theta_m', 'omega_m'], inputs=list(mo.input_labels),
                     outputs=['theta_m', 'omega_m', 'delta_mesh'], name='mechanics')
    kt = ct.ss([], [], [], [[p.motor.K_t]], inputs=['I_a'], outputs=['tau_m'], name='torque_constant')
    # the friction torque passes through to an output (what the kernel chose, for the record)
    fr = ct.ss([], [], [], [[1.0]], inputs=['tau_f'], outputs=['tau_f_out'], name='friction_out')
    outs = [s for s in mech.output_labels]
    return ct.interconnect([mech, kt, fr], inplist=list(INPUTS), inputs=list(INPUTS),
                           outlist=outs + ['tau_f_out'], outputs=outs + ['tau_f'],
                           check_unused=False, name='plant')


def rest_state(p: AxisParams, theta0: float = 0.0) -> np.ndarray:
    """Plant state at rest with the axis at theta0 (rad): every angle on the rigid motion."""
    if p.sim.load == 'antenna':
        n, ns = p.mechanics.N, p.mechanics.N_s
        x = np.zeros(8)
        x[0], x[2], x[4], x[6] = theta0 * n * ns, theta0 * ns, theta0, theta0
        return x
    return np.array([theta0, 0.0])


@dataclasses.dataclass(frozen=True)
class PlantMeasurement:
    """One sample of what the hardware measures (the Measurement message)."""

    step: int
    tacho_a: float
    tacho_b: float
    current_a: float
    current_b: float
    encoder_counts: int
    encoder_angle: float
    interlock: int


class PlantCore:
    """Plant stepping by exchange intervals of `n_sub` steps of h."""

    def __init__(self, p: AxisParams, n_sub: int, current_limit: float = 80.0,
                 initial_state: np.ndarray | None = None, theta0: float = 0.0, overspeed_factor: float = 1.1):
        self.p = p
        self.overspeed = float(overspeed_factor) * p.limits.speed_max
        self.h = p.sim.h
        self.n_sub = int(n_sub)
        self.current_limit = float(current_limit)
        gap_modes = p.effects.backlash.enabled and p.effects.backlash.width > 0 and p.sim.load == 'antenna'
        systems = [plant_system(p, gap=False)] + ([plant_system(p, gap=True)] if gap_modes else [])
        self.states = tuple(s.split('_', 1)[1] if s.startswith('mechanics_') else s
                            for s in systems[0].state_labels)
        self.outputs = tuple(systems[0].output_labels)
        mats = [(s.C, s.D) + discretize(s.A, s.B, self.h) for s in systems]
        self.C, self.D, self.Phi, self.Gam = (np.ascontiguousarray(np.stack(z)) for z in zip(*mats))
        self.A0 = systems[0].A
        cfg = Config()
        e = p.effects
        self.i_omega = self.states.index('omega_m')
        self.i_theta = self.states.index('theta_c' if p.sim.load == 'antenna' else 'theta_m')
        self.o_tau_f = self.outputs.index('tau_f')
        self.o_delta = self.outputs.index('delta_mesh')
        if e.coulomb_friction.enabled and (e.coulomb_friction.T_c > 0 or e.coulomb_friction.T_s > 0):
            cfg.friction(e.coulomb_friction.T_c, e.coulomb_friction.T_s, self.i_omega, INPUTS.index('tau_f'),
                         e.coulomb_friction.w_s)
        if gap_modes:
            cfg.backlash(e.backlash.width, backlash_stiffness(p.mechanics, e.backlash.at), self.o_delta,
                         INPUTS.index('tau_bl'))
        self.cfg = cfg
        self.speed_idx = [i for i, s in enumerate(self.states) if s.startswith('omega')]
        q = p.effects.quantization
        self.quantize = q.enabled
        self.encoder_bits = q.encoder_bits
        self.lsb = encoder_lsb(q.encoder_bits)
        self.k_tacho = p.motor.k_tacho
        self.two_motors = p.sim.load == 'antenna'
        self.tacho_b_on = self.two_motors
        # buffers
        self.u = np.zeros((self.n_sub, len(INPUTS)))
        self.y = np.zeros((1, len(self.outputs)))
        self.xr = np.zeros((1, len(self.states)))
        self.modes = np.zeros(self.n_sub, dtype=np.int64)
        x0 = rest_state(p, theta0) if initial_state is None or len(initial_state) == 0 else initial_state
        self.x = np.array(x0, dtype=float)
        if self.x.shape != (len(self.states),):
            raise ValueError(f'initial_state: expected {len(self.states)} values ({", ".join(self.states)}), '
                             f'got {self.x.size}')
        self.k = 0
        self.interlock = 0
        self.last_current = 0.0
        self.last_wind = 0.0
        self.last_y = (self.C[0] @ self.x).copy()
        self.last_y[self.o_tau_f] = 0.0
        # load the compiled kernel now, not in the first (real-time) interval
        advance(self.x.copy(), self.u.copy(), self.Phi, self.Gam, self.C, self.D, self.cfg.cfg, self.cfg.idx,
                self.y.copy(), self.xr.copy(), self.n_sub, self.modes.copy(), self.cfg.fb.copy(), self.cfg.fbpos.copy())

    # ------------------------------------------------------------------ step
    def advance(self, current: np.ndarray, wind: np.ndarray | float = 0.0, input_fault: bool = False) -> None:
        """Advance one exchange interval with the drive's current waveform (A per step) and wind (N m per step)."""
        cur = np.asarray(current, dtype=float)
        if cur.shape != (self.n_sub,):
            raise ValueError(f'current waveform: expected {self.n_sub} samples, got {cur.size}')
        flags = self.interlock & _LATCHED
        u = self.u
        if flags:
            u[:, 0] = 0.0                    # drive cut
        else:
            np.clip(cur, -self.current_limit, self.current_limit, out=u[:, 0])
            if np.any(np.abs(cur) > self.current_limit):
                flags |= INTERLOCK_CURRENT_LIMIT
        u[:, 2] = wind
        if input_fault:
            flags |= INTERLOCK_INPUT_FAULT
        if flags & _LATCHED:
            self.y[0] = self.C[0] @ self.x    # brake holds the axis: state frozen
            self.y[0, self.o_tau_f] = 0.0
        else:
            advance(self.x, u, self.Phi, self.Gam, self.C, self.D, self.cfg.cfg, self.cfg.idx,
                    self.y, self.xr, self.n_sub, self.modes, self.cfg.fb, self.cfg.fbpos)
        self.last_current = float(u[-1, 0])
        self.last_wind = float(u[-1, 2])
        self.last_y = self.y[0].copy()
        self.k += 1
        self.interlock = flags | self._check_limits()

    def _check_limits(self) -> int:
        if self.interlock & _LATCHED:
            return self.interlock & _LATCHED
        lim = self.p.limits
        x = self.x
        trip = 0
        if abs(x[self.i_omega]) > self.overspeed:
            trip |= INTERLOCK_OVERSPEED
        th = x[self.i_theta]
        w = x[self.i_omega]
        if th >= lim.travel_max and w > 0.0:
            trip |= INTERLOCK_FINAL_LIMIT_HIGH
        elif th <= lim.travel_min and w < 0.0:
            trip |= INTERLOCK_FINAL_LIMIT_LOW
        if trip:
            x[self.speed_idx] = 0.0           # the brake stops the axis
        return trip

    def reset_interlocks(self) -> None:
        """Clear latched trips (the operator's reset); the final limits re-trip on outward motion."""
        self.interlock = 0

    # ----------------------------------------------------------- measurement
    def measure(self) -> PlantMeasurement:
        x = self.x
        tacho = self.k_tacho * float(x[self.i_omega])
        th = float(x[self.i_theta])
        counts = math.floor(th / self.lsb)
        angle = counts * self.lsb if self.quantize else th
        i = self.last_current
        if self.two_motors:
            ia, ib, tb = 0.5 * i, 0.5 * i, tacho
        else:
            ia, ib, tb = i, 0.0, 0.0
        return PlantMeasurement(self.k, tacho, tb, ia, ib, int(counts), angle, self.interlock)

    def state_dict(self) -> dict:
        """The full state for plant/state (names of the PlantState message)."""
        d = {s: float(v) for s, v in zip(self.states, self.x)}
        for s in STATES:
            d.setdefault(s, 0.0)
        if not self.two_motors:
            d['theta_c'] = float(self.x[self.i_theta])
            d['omega_c'] = float(self.x[self.i_omega])
        d['current'] = self.last_current
        d['tau_friction'] = float(self.last_y[self.o_tau_f])
        d['tau_wind'] = self.last_wind
        d['delta_mesh'] = float(self.last_y[self.o_delta])
        half = 0.5 * self.p.effects.backlash.width
        d['in_gap'] = bool(self.p.effects.backlash.enabled and abs(d['delta_mesh']) < half)
        d['interlock'] = int(self.interlock)
        return d


class PlantLogic:
    """What the plant node does per exchange interval, ROS-free (the node and the in-process runner share it).

    Holds the core, validates the drive's current waveform and the wind samples
    (NaN, Inf, out of range: rejected, counted, the last good value held) and
    maps wind samples onto the steps of each interval.
    """

    def __init__(self, p: AxisParams, rates, current_limit: float = 80.0, initial_state=None,
                 theta0: float = 0.0, wind_expected: bool = False, current_reject: float | None = None,
                 wind_torque_max: float = 1e8, overspeed_factor: float = 1.1):
        from gmrt_common.graph import InputGuard
        self.rates = rates
        self.core = PlantCore(p, rates.n_sub, current_limit, initial_state, theta0, overspeed_factor)
        reject = 10.0 * current_limit if current_reject is None else current_reject
        self.current_guard = InputGuard('drive/current', -reject, reject, 'A')
        self.wind_guard = InputGuard('wind/torque', -wind_torque_max, wind_torque_max, 'N m')
        self.wind_expected = wind_expected
        self.wind: dict[int, float] = {}
        self.wind_last_good = 0.0
        self.hold = np.zeros(rates.n_sub)
        self.steps = np.arange(rates.n_sub, dtype=np.int64) * rates.h

    @property
    def k(self) -> int:
        return self.core.k

    # ------------------------------------------------------------------ wind
    def wind_index_needed(self, k: int) -> int:
        """Index of the last wind sample interval k needs."""
        r = self.rates
        return ((k + 1) * r.exchange - r.h) // r.wind

    def put_wind(self, index: int, torque: float) -> None:
        if self.wind_guard.check(torque):
            self.wind_last_good = float(torque)
        self.wind[index] = self.wind_last_good

    def first_wind_index_needed(self) -> int:
        """Index of the first wind sample the next interval (k) still needs: older ones are stale."""
        return (self.k * self.rates.exchange) // self.rates.wind

    def has_wind_for(self, k: int) -> bool:
        return not self.wind_expected or self.wind_index_needed(k) in self.wind

    def wind_steps(self, k: int) -> np.ndarray | float:
        if not self.wind_expected:
            return 0.0
        r = self.rates
        idx = (k * r.exchange + self.steps) // r.wind
        out = np.array([self.wind.get(int(i), self.wind_last_good) for i in idx])
        first = int(idx[0])
        for old in [i for i in self.wind if i < first]:
            del self.wind[old]
        return out

    # --------------------------------------------------------------- advance
    def advance(self, current, missing: bool = False) -> None:
        """Advance interval k = self.k with the drive's waveform.

        None: rejected (fault) or, with `missing`, not arrived in time (real time): the last good
        current is held."""
        fault = False
        if current is None:
            fault = not missing
        else:
            cur = np.asarray(current, dtype=float)
            if cur.shape != (self.rates.n_sub,):
                self.current_guard.reject(f'drive/current: {cur.size} samples, expected {self.rates.n_sub}')
                fault = True
            elif not self.current_guard.check_array(cur):
                fault = True
            else:
                self.hold[:] = cur[-1]
                self.core.advance(cur, self.wind_steps(self.k))
                return
        self.core.advance(self.hold.copy(), self.wind_steps(self.k), input_fault=fault)
