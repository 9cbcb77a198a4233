"""The drive of the node graph, ROS-free: counter-torque card, MCC current PI, SCR amplifier, armature.

The current loop closes at ~333 Hz, far above any rate a ROS graph exchanges
at, so the drive owns everything electrical: the card (lead/lag, velocity
loop), the MCC PI with the amplifier saturation, the current-command clamp,
and the armature circuit. Per exchange interval it takes

* the measured tacho (V) - the velocity feedback, and the back-EMF speed
  (omega_m = tacho / k_tacho) - held over the interval, or extrapolated
  linearly from the last two samples (``tacho_mode='linear'``);
* the velocity-loop input per step h: the applied DAC demand (held from tick
  to tick) plus the test input, limited (effects.speed_saturation) and
  delayed (effects.delay) exactly as in :class:`gmrt_sim.batch.Simulator`;

and returns the armature current for each step h (its mean over the step,
from an integrator state reset every interval), which the plant integrates.
The sub-system is built from the same blocks as the monolithic
:func:`gmrt_sim.analog.analog_system` and stepped by the same kernel.

Safe stop (:mod:`gmrt_velocity_loop.safe_stop`): :meth:`DriveCore.safe_stop` ramps the
velocity-loop input to zero at ``safe_stop_rate`` (V/s) and latches there until
:meth:`DriveCore.reset_safe_stop` (the operator's reset).
"""
from __future__ import annotations

import math

import control as ct
import numpy as np

from gmrt_common.axis_params import AxisParams
from gmrt_common.discrete import discretize
from gmrt_common.kernel import Config, advance
from gmrt_plant.motor import armature_block
from gmrt_velocity_loop.current_loop import v_cmd_limit  # the one rule (module-level import: no cycle)
from gmrt_velocity_loop.current_loop import mcc_block, v5_limit
from gmrt_velocity_loop.safe_stop import SafeStop
from gmrt_velocity_loop.velocity_loop import ct_card_block

__all__ = ['DriveCore', 'drive_system', 'INPUTS', 'OUTPUTS', 'STATES']

#: inputs: velocity-loop input (V), tacho feedback (V), back-EMF speed (rad/s), current-command hold (V)
INPUTS = ('V_d', 'V_tacho', 'omega_m', 'V_cmd_hold')
OUTPUTS = ('I_a', 'q', 'V_cmd', 'V_cmd_free', 'E_a', 'dv5_free')
#: the drive's states in the order of `initial_state`
STATES = ('I_a', 'v5', 'v6', 'w', 'z')


def drive_system(p: AxisParams, clamped: bool = False, saturated: bool = False) -> ct.StateSpace:
    """The drive sub-system of one mode: card + MCC + armature + a current integrator q (A s)."""
    if p.sim.motors != 'equivalent':
        raise NotImplementedError("the node graph runs sim.motors: equivalent; the 'pair' topology is "
                                  "available in the batch simulator only")
    card = ct_card_block(p.velocity_loop, clamped=clamped)
    mcc = mcc_block(p.current_loop, saturated=saturated)
    arm = armature_block(p.motor)
    integ = ct.ss([[0.0]], [[1.0]], [[1.0]], [[0.0]], states=['q'], inputs=['I_a'], outputs=['q'],
                  name='charge')
    return ct.interconnect([card, mcc, arm, integ], inplist=list(INPUTS), inputs=list(INPUTS),
                           outlist=list(OUTPUTS), outputs=list(OUTPUTS), check_unused=False, name='drive')


class DriveCore:
    """Drive stepping by exchange intervals of `n_sub` steps of h."""

    def __init__(self, p: AxisParams, n_sub: int, tacho_mode: str = 'hold',
                 initial_state: np.ndarray | None = None, safe_stop_rate: float = 2.0):
        if tacho_mode not in ('hold', 'linear'):
            raise ValueError(f"tacho_mode must be 'hold' or 'linear', got {tacho_mode!r}")
        e = p.effects
        if e.current_saturation.enabled and e.current_saturation.at != 'command':
            raise ValueError(f"effects.current_saturation.at = {e.current_saturation.at!r}: the graph's drive "
                             "clamps the current command only (at: command); the batch simulator and the doctor "
                             "model the other places")
        if e.current_saturation.enabled and (e.current_saturation.foldback > 0.0 or e.current_saturation.soft):
            raise ValueError("effects.current_saturation: the graph's drive has a hard, constant current limit "
                             "(foldback: 0, soft: false); the batch simulator and the doctor model the other shapes")
        if e.torque_saturation.enabled and e.torque_saturation.slope < 1.0:
            raise ValueError("effects.torque_saturation.enabled: the graph's drive has a constant torque constant; "
                             "the batch simulator and the doctor model its saturation (set enabled: false)")
        if e.brush_drop.enabled and e.brush_drop.V_b > 0.0:
            raise ValueError("effects.brush_drop.enabled: the graph's drive has no brush drop in its armature "
                             "circuit; the batch simulator and the doctor model it (set enabled: false)")
        if e.delay.enabled and e.delay.at != 'demand':
            raise ValueError(f"effects.delay.at = {e.delay.at!r}: the graph's drive delays the velocity demand only "
                             "(at: demand); the batch simulator and the doctor model the other places")
        self.p = p
        self.h = p.sim.h
        self.n_sub = int(n_sub)
        self.tacho_mode = tacho_mode
        self.safe_stop_rate = float(safe_stop_rate)
        mats, labels = [], None
        for m in range(4):
            s = drive_system(p, clamped=bool(m & 1), saturated=bool(m & 2))
            labels = labels or tuple(s.state_labels)
            mats.append((s.C, s.D) + discretize(s.A, s.B, self.h))
        self.C, self.D, self.Phi, self.Gam = (np.ascontiguousarray(np.stack(z)) for z in zip(*mats))
        self.state_labels = labels
        self.ix = {'I_a': labels.index('armature_I_a'), 'v5': labels.index('mcc_v5'),
                   'v6': labels.index('mcc_v6'), 'w': labels.index('ct_card_w'),
                   'z': labels.index('ct_card_z'), 'q': labels.index('charge_q')}
        cfg = Config()
        cfg.clamp(v_cmd_limit(p), OUTPUTS.index('V_cmd_free'), INPUTS.index('V_cmd_hold'))
        cfg.saturation(v5_limit(p.current_loop), self.ix['v5'], OUTPUTS.index('dv5_free'))
        self.cfg = cfg
        self.k_tacho = p.motor.k_tacho
        ss = p.effects.speed_saturation
        self.v_limit = ss.V_max if ss.enabled else math.inf
        dl = p.effects.delay
        self.d_steps = int(round(dl.seconds / self.h)) if dl.enabled else 0
        self.hist = np.zeros(self.d_steps + self.n_sub)   # velocity-loop input history (delay line)
        self.x = np.zeros(len(labels))
        if initial_state is not None and len(initial_state):
            init = np.asarray(initial_state, dtype=float)
            if init.shape != (len(STATES),):
                raise ValueError(f'initial_state: expected {len(STATES)} values ({", ".join(STATES)}), got {init.size}')
            for name, v in zip(STATES, init):
                self.x[self.ix[name]] = v
        self.u = np.zeros((self.n_sub, len(INPUTS)))
        self.y = np.zeros((self.n_sub, len(OUTPUTS)))
        self.xr = np.zeros((self.n_sub, len(labels)))
        self.modes = np.zeros(self.n_sub, dtype=np.int64)
        self.frac = (np.arange(self.n_sub) + 0.5) / self.n_sub
        self.prev_tacho: float | None = None
        self.stop = SafeStop(self.safe_stop_rate, self.h)
        self.k = 0
        self.last_input = 0.0
        self.last_mode = 0
        self.last_y = self.C[0] @ self.x
        # load the compiled kernel now, not in the first (real-time) interval
        advance(self.x.copy(), self.u.copy(), self.Phi, self.Gam, self.C, self.D, self.cfg.cfg, self.cfg.idx,
                self.y.copy(), self.xr.copy(), 1, self.modes.copy(), self.cfg.fb.copy(), self.cfg.fbpos.copy())

    # ------------------------------------------------------------ safe stop
    @property
    def stopping(self) -> bool:
        """True from the safe stop's entry until its reset (ramping or latched at 0 V)."""
        return self.stop.active

    @property
    def stop_level(self) -> float:
        return self.stop.level

    def safe_stop(self, reason: str = '', t_ns: int | None = None) -> bool:
        """Start ramping the velocity-loop input to zero from its present value (True if newly entered)."""
        return self.stop.enter(self.last_input, reason, t_ns)

    def reset_safe_stop(self) -> bool:
        """The operator's reset: the applied demand drives the loop again (True if it was stopped)."""
        return self.stop.reset()

    # ------------------------------------------------------------------ step
    def step(self, tacho: float, demand: float, test: np.ndarray | float = 0.0) -> np.ndarray:
        """One exchange interval: tacho (V) measured at its start, DAC demand (V), test input per step (V).

        Returns the armature current (A) per step h: the mean of I_a over each step.
        """
        n = self.n_sub
        u = self.u
        if self.stop.active:
            total = self.stop.ramp(n)
        else:
            total = demand + np.asarray(test, dtype=float) * np.ones(n)
            np.clip(total, -self.v_limit, self.v_limit, out=total)
        hist = self.hist
        if self.d_steps:
            hist[:-n] = hist[n:]
            hist[-n:] = total
            u[:, 0] = hist[:n]
        else:
            u[:, 0] = total
        if self.tacho_mode == 'linear' and self.prev_tacho is not None:
            tach = tacho + (tacho - self.prev_tacho) * self.frac
            u[:, 1] = tach
            u[:, 2] = tach / self.k_tacho
        else:
            u[:, 1] = tacho
            u[:, 2] = tacho / self.k_tacho
        self.prev_tacho = tacho
        x = self.x
        x[self.ix['q']] = 0.0
        advance(x, u, self.Phi, self.Gam, self.C, self.D, self.cfg.cfg, self.cfg.idx, self.y, self.xr, 1,
                self.modes, self.cfg.fb, self.cfg.fbpos)
        q = self.y[:, OUTPUTS.index('q')]
        cur = np.empty(n)
        cur[0] = q[0]
        cur[1:] = np.diff(q)
        cur /= self.h
        self.last_input = float(u[-1, 0])
        self.last_mode = int(self.modes[-1])
        self.last_y = self.y[-1].copy()
        self.k += 1
        return cur

    # ------------------------------------------------------------------ state
    def state(self, name: str) -> float:
        return float(self.x[self.ix[name]])

    def state_dict(self) -> dict:
        """The DriveState message fields."""
        y = self.last_y
        return {'demand': self.last_input, 'v_cmd': float(y[OUTPUTS.index('V_cmd')]),
                'e_a': float(y[OUTPUTS.index('E_a')]), 'i_a': self.state('I_a'), 'v5': self.state('v5'),
                'v6': self.state('v6'), 'w': self.state('w'), 'z': self.state('z'),
                'clamped': bool(self.last_mode & 1), 'saturated': bool(self.last_mode & 2),
                'safe_stop': self.stopping}


class DriveLogic:
    """What the drive node does, ROS-free (the node and the in-process runner share it).

    Per base tick (the finest controller grid, :attr:`Rates.tick`): apply a
    pending or scheduled controller swap (only on the swap grid, where every
    controller ticks: the 10 Hz grid of the position loop), take the active
    controller's demand if it ticks now - validated: NaN, Inf or beyond the DAC
    range is rejected, counted and the last good demand held - and report which
    controller drives the loop. Per exchange interval: validate the tacho and
    step the core with the test-input chunk of the tick.

    A lost controller: when the active controller has given no valid demand
    for more than `input_timeout` seconds of sim time (it answers, but every
    answer is rejected: NaN from some instant on), it is treated like a silent
    one - the safe stop is entered (ramp, latch, a safety event). The clock
    counts from its last valid demand, from the tick it took over (a swap) or
    from its first tick after a reset; it is sim time, so the tick at which it
    happens is the same in every run (and in the in-process runner).

    `periods`: {controller name: tick period (ns)} of the controllers whose demand
    topics the drive listens to; ``none`` (the DAC held at 0 V, the seed's
    velocity-loop tests) is always allowed.
    """

    def __init__(self, p: AxisParams, rates, periods: dict[str, int], controller: str = 'position_loop',
                 tacho_mode: str = 'hold', initial_state=None, initial_command: float = 0.0,
                 safe_stop_rate: float = 2.0, schedule: tuple[tuple[float, str], ...] = (),
                 test_expected: bool = True, input_timeout: float = 5.0):
        from gmrt_common.graph import CONTROLLER_NONE, InputGuard, swap_grid
        self.rates = rates
        if not (math.isfinite(input_timeout) and input_timeout > 0):
            raise ValueError(f'input_timeout must be a positive number of seconds, got {input_timeout!r}')
        #: ns of sim time without a valid demand of the active controller after which it is lost
        self.input_timeout_ns = int(round(input_timeout * 1e9))
        #: sim time (ns) of the active controller's last valid demand, or since when it is judged (None: from
        #: its next tick on)
        self.valid_at: int | None = None
        self.core = DriveCore(p, rates.n_sub, tacho_mode, initial_state, safe_stop_rate)
        self.none = CONTROLLER_NONE
        self.periods = dict(periods)
        self.allowed = tuple(self.periods) + (CONTROLLER_NONE,)
        self.swap_grid = swap_grid(self.periods.values())
        ok, reason = self.check_controller(controller)
        if not ok:
            raise ValueError(reason)
        self.active = controller
        self.pending: str | None = None
        self.schedule = sorted((int(round(t * 1e9)), name) for t, name in schedule)
        for _, name in self.schedule:
            ok, reason = self.check_controller(name)
            if not ok:
                raise ValueError(f'controller schedule: {reason}')
        dac = p.position_loop.dac_range
        #: one guard per demand topic (the status lists rejections per topic)
        self.demand_guards = {c: InputGuard(f'{c}/demand', -dac, dac, 'V') for c in self.periods}
        self.test_guard = InputGuard('command/test_input', -dac, dac, 'V')
        tmax = 2.0 * p.motor.k_tacho * p.limits.speed_max
        self.tacho_guard = InputGuard('plant/measurement', -tmax, tmax, 'V')
        self.applied = float(initial_command)
        self.applied_by = controller
        self.applied_fault = False
        self.test_expected = test_expected
        self.chunk = np.zeros(rates.steps_per_tick)
        self.tacho = 0.0
        #: (kind, severity, topic, reason) of what happened since the node last drained it
        self.events: list[tuple[str, str, str, str]] = []

    # ------------------------------------------------------------- swapping
    def check_controller(self, name, running: bool = False) -> tuple[bool, str]:
        if not isinstance(name, str) or name not in self.allowed:
            return False, (f"controller must be one of {', '.join(self.allowed)}; got {name!r}"
                           + (' (the running graph is unchanged)' if running else ''))
        return True, ''

    def request(self, name: str) -> tuple[bool, str]:
        """A swap requested while running: refused with a reason, or taken at the next swap-grid tick."""
        ok, reason = self.check_controller(name, running=True)
        if ok:
            self.pending = name
        return ok, reason

    def controller_for_tick(self, t_ns: int) -> str:
        """The controller that drives from tick t_ns on (applies a pending or due scheduled swap)."""
        if t_ns % self.swap_grid == 0:
            before = self.active
            while self.schedule and self.schedule[0][0] <= t_ns:
                self.active = self.schedule.pop(0)[1]
            if self.pending is not None:
                self.active, self.pending = self.pending, None
            if self.active != before:
                self.valid_at = t_ns          # the new controller's clock starts at the swap
                self.events.append(('controller_swap', 'info', '', f'{before} -> {self.active} at '
                                                                   f'{t_ns / 1e9:.3f} s'))
        return self.active

    def needs_demand(self, t_ns: int) -> bool:
        """True if the active controller ticks at t_ns (the drive waits for its demand in lockstep)."""
        return self.active != self.none and t_ns % self.periods[self.active] == 0

    # ----------------------------------------------------------------- tick
    @property
    def silent(self) -> bool:
        """True while the safe stop is active (entered on a lost input, latched until reset)."""
        return self.core.stopping

    @property
    def demand_guard(self):
        """The guard of the active controller's demand topic (or of the first one with `none`)."""
        return self.demand_guards.get(self.active) or next(iter(self.demand_guards.values()))

    @property
    def rejected_demands(self) -> int:
        return sum(g.rejected for g in self.demand_guards.values())

    def enter_safe_stop(self, reason: str, t_ns: int | None = None, topic: str = '') -> bool:
        """A lost input: ramp the velocity-loop input to zero and latch (True if newly entered)."""
        if self.core.safe_stop(reason, t_ns):
            self.events.append(('safe_stop', 'safety', topic, reason))
            return True
        return False

    def reset_safe_stop(self) -> bool:
        """The operator's reset (drive parameter reset_safe_stop): the active controller drives again
        from the next tick, bumplessly (it tracked the ramp). True if a safe stop was active."""
        if self.core.reset_safe_stop():
            self.valid_at = None              # the clock starts again at the next tick
            self.events.append(('safe_stop_reset', 'info', '', 'safe stop reset by the operator: '
                                f'{self.active} drives from the next tick'))
            return True
        return False

    def begin_tick(self, t_ns: int, demand: float | None, silent: bool = False,
                   counted: bool = False, held: bool = False) -> tuple[float, str, bool]:
        """Apply the demand for base tick t_ns (after :meth:`controller_for_tick`).

        `demand`: the active controller's demand stamped t_ns if it ticks now (None: missing);
        `silent`: the input went silent past its timeout - the safe stop is entered (latched);
        `counted`: a bad `demand` was already counted as rejected (the node validates on arrival);
        `held`: real time: the answer is not in yet, the applied demand is held (not judged: it is applied
        when it comes, :meth:`apply_late`).
        A controller without a valid demand for more than `input_timeout` s of sim time is lost: the safe
        stop is entered at this tick.
        Returns (applied demand V, controller it came from, fault flag).
        """
        self.applied_fault = False
        if silent:
            self.enter_safe_stop(f'{self.active}/demand silent: the demand ramps to zero', t_ns,
                                 f'{self.active}/demand')
        if self.core.stopping:
            self.applied = self.core.stop_level
            self.applied_by = 'safe_stop'
            return self.applied, self.applied_by, False
        if self.active == self.none:
            self.applied = 0.0
        elif self.needs_demand(t_ns):
            if self.valid_at is None:
                self.valid_at = t_ns
            guard = self.demand_guards[self.active]
            ok = not held and demand is not None and (guard.accepts(demand) if counted else guard.check(demand))
            if ok:
                self.applied = float(demand)
                self.valid_at = t_ns
            elif not held:
                self.applied_fault = True     # hold the last good demand
                if demand is None:
                    guard.reject(f'{self.active}/demand: missing for tick {t_ns / 1e9:.3f} s')
            if t_ns - self.valid_at > self.input_timeout_ns and self._lost(t_ns, guard):
                self.applied = self.core.stop_level
                self.applied_by = 'safe_stop'
                return self.applied, self.applied_by, self.applied_fault
        self.applied_by = self.active
        return self.applied, self.applied_by, self.applied_fault

    def _lost(self, t_ns: int, guard) -> bool:
        """The active controller gave no valid demand for more than input_timeout: the safe stop."""
        topic = f'{self.active}/demand'
        last = guard.last_reason
        why = f'; the last rejection: {last}' if last else ''
        return self.enter_safe_stop(
            f'{topic}: no valid demand for {(t_ns - self.valid_at) / 1e9:g} s of sim time (input_timeout '
            f'{self.input_timeout_ns / 1e9:g} s; the last valid one at {self.valid_at / 1e9:.3f} s){why}: the '
            f'controller is lost; the demand ramps to zero at {self.core.safe_stop_rate:g} V/s and stays (ros2 '
            f'param set /drive reset_safe_stop true)', t_ns, topic)

    def apply_late(self, demand: float, tick_ns: int | None = None) -> bool:
        """Real time: the active controller's demand for tick `tick_ns` (validated on arrival) came after its
        tick began; apply it from now on. True if applied (a valid demand: the lost-controller clock restarts
        at its tick)."""
        if not self.core.stopping and self.demand_guard.accepts(demand):
            self.applied = float(demand)
            if tick_ns is not None:
                self.valid_at = max(self.valid_at or 0, int(tick_ns))
            return True
        return False

    def put_test_chunk(self, samples) -> None:
        """The test-input chunk of the present tick (held from the last good sample if rejected)."""
        arr = np.asarray(samples, dtype=float)
        if arr.shape != self.chunk.shape:
            self.test_guard.reject(f'command/test_input: {arr.size} samples, expected {self.chunk.size}')
            self.chunk = np.full(self.chunk.shape, self.chunk[-1])
        elif self.test_guard.check_array(arr):
            self.chunk = arr.copy()
        else:
            self.chunk = np.full(self.chunk.shape, self.chunk[-1])

    # ------------------------------------------------------------- interval
    def interval(self, k: int, tacho: float) -> np.ndarray:
        """Step interval k with the tacho measured at its start; returns the current waveform (A)."""
        if self.tacho_guard.check(tacho):
            self.tacho = float(tacho)
        r = self.rates
        i0 = (k % r.per_tick) * r.n_sub
        test = self.chunk[i0:i0 + r.n_sub] if self.test_expected else 0.0
        return self.core.step(self.tacho, self.applied, test)
