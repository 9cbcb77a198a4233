"""The node graph's shared, ROS-free protocol pieces: time base, rates, input guards, controller host.

Everything the nodes and the in-process graph runner must compute identically
lives here or in the cores (:mod:`gmrt_plant.plant_core`,
:mod:`gmrt_velocity_loop.drive_core`, :mod:`gmrt_plant.wind`), so that the ROS
graph and :mod:`gmrt_sim.graph_runner` give bit-identical numbers.

Time is counted in integer nanoseconds of sim time; seconds are derived as
``ns / 1e9`` (one rule, :func:`seconds`).
"""
from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any, Callable

import numpy as np

__all__ = ['NS', 'seconds', 'to_ns', 'Rates', 'InputGuard', 'ControllerHost', 'HoldController',
           'test_chunk', 'CONTROLLER_NONE', 'controller_period', 'base_tick', 'swap_grid', 'make_controller',
           'controller_meas', 'reference_at', 'TOPICS', 'demand_topic', 'offer']

NS = 1_000_000_000
CONTROLLER_NONE = 'none'


def seconds(ns: int) -> float:
    """Sim time in seconds of an integer nanosecond count (the one conversion rule)."""
    return ns / 1e9


def to_ns(t: float) -> int:
    return int(round(t * 1e9))


def controller_period(p: Any, name: str) -> int:
    """Tick period (ns) of a controller: position_loop.T, 1/lqg.rate, else position_loop.T (external)."""
    if name == 'lqg' and hasattr(p, 'lqg'):
        return to_ns(1.0 / p.lqg.rate)
    return to_ns(p.position_loop.T)


def base_tick(periods) -> int:
    """The finest grid on which every controller ticks (gcd of the periods, ns)."""
    return functools.reduce(math.gcd, [int(x) for x in periods])


def swap_grid(periods) -> int:
    """The grid on which every controller ticks together (lcm of the periods, ns): swaps happen there."""
    return functools.reduce(lambda a, b: a * b // math.gcd(a, b), [int(x) for x in periods])


def make_controller(name: str, p: Any) -> Any:
    """The controller object behind a name, found through :mod:`gmrt_common.controllers` (entry points:
    position_loop, lqg); a name nothing provides (a controller outside the project, speaking the topics)
    gets a :class:`HoldController` stand-in."""
    from gmrt_common import controllers
    try:
        factory = controllers.factory(name)
    except controllers.ControllerNotFound:
        return HoldController(p)
    return factory(p)


def controller_meas(encoder_angle: float, tacho: float, current: float, z: float, w: float) -> dict:
    """What a controller may measure at a tick (the batch simulator's dict)."""
    return {'encoder': encoder_angle, 'tacho': tacho, 'I_a': current, 'z': z, 'w': w}


@dataclasses.dataclass(frozen=True)
class Rates:
    """The graph's time grid (all integer nanoseconds), validated against each other.

    h: internal step of the analog parts (sim.h); exchange: plant<->drive interval;
    tick: base controller grid (gcd of the controller periods); state: full-state publication period;
    wind: wind-sample hold time; clock: /clock publication period.
    """

    h: int
    exchange: int
    tick: int
    state: int
    wind: int
    clock: int

    @classmethod
    def from_hz(cls, h: float, exchange_rate: float, tick_ns: int, state_rate: float = 100.0,
                wind_rate: float = 20.0, clock_rate: float = 100.0) -> 'Rates':
        for name, v in (('exchange_rate', exchange_rate), ('state_rate', state_rate), ('wind_rate', wind_rate),
                        ('clock_rate', clock_rate)):
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f'{name} must be a positive number of Hz, got {v!r}')
        r = cls(h=to_ns(h), exchange=to_ns(1.0 / exchange_rate), tick=int(tick_ns), state=to_ns(1.0 / state_rate),
                wind=to_ns(1.0 / wind_rate), clock=to_ns(1.0 / clock_rate))
        r.validate()
        return r

    def validate(self) -> None:
        def whole(a: int, b: int, what: str) -> None:
            if b <= 0 or a % b:
                raise ValueError(f'{what}: {a / 1e9:g} s is not a whole multiple of {b / 1e9:g} s')
        whole(self.exchange, self.h, 'exchange period (1/exchange_rate) vs sim.h')
        whole(self.tick, self.exchange, 'controller tick grid vs exchange period')
        whole(self.state, self.exchange, 'state period (1/state_rate) vs exchange period')
        whole(self.tick, self.state, 'controller tick grid vs state period (the drive state must exist at ticks)')
        whole(self.wind, self.h, 'wind period (1/wind_rate) vs sim.h')
        whole(self.clock, self.exchange, 'clock period (1/clock_rate) vs exchange period')

    @property
    def n_sub(self) -> int:
        """Steps h per exchange interval."""
        return self.exchange // self.h

    @property
    def per_tick(self) -> int:
        """Exchange intervals per controller tick."""
        return self.tick // self.exchange

    @property
    def steps_per_tick(self) -> int:
        return self.tick // self.h

    def is_tick(self, k: int) -> bool:
        return (k * self.exchange) % self.tick == 0

    def is_state(self, k: int) -> bool:
        return (k * self.exchange) % self.state == 0

    def is_clock(self, k: int) -> bool:
        return (k * self.exchange) % self.clock == 0


def test_chunk(source: Callable, start_ns: int, h_ns: int, n: int) -> np.ndarray:
    """Samples of a test-input source (V) at t = start + i h, i < n: one chunk (node and runner alike)."""
    t = (start_ns + np.arange(n, dtype=np.int64) * h_ns) / 1e9
    return np.ascontiguousarray(np.asarray(source(t), dtype=float) * np.ones(n))


class InputGuard:
    """Validation of one input: finite and in range, else rejected, counted, last good value held."""

    def __init__(self, name: str, lo: float = -math.inf, hi: float = math.inf, unit: str = ''):
        self.name, self.lo, self.hi, self.unit = name, lo, hi, unit
        self.rejected = 0
        self.last_reason = ''
        self.fault = False          # set on a rejection, cleared by the status publisher

    def accepts(self, *values: float) -> bool:
        """True if every value is acceptable (nothing counted)."""
        return not any(self._reason(v) for v in values)

    def check(self, *values: float) -> bool:
        """True if every value is acceptable; otherwise count and remember why."""
        for v in values:
            reason = self._reason(v)
            if reason:
                self.reject(reason)
                return False
        return True

    def check_array(self, arr: np.ndarray) -> bool:
        arr = np.asarray(arr, dtype=float)
        if arr.size and not np.all(np.isfinite(arr)):
            self.reject(f'{self.name}: non-finite sample')
            return False
        if arr.size and (arr.min() < self.lo or arr.max() > self.hi):
            self.reject(f'{self.name}: sample outside [{self.lo:g}, {self.hi:g}] {self.unit}')
            return False
        return True

    def _reason(self, v: float) -> str:
        try:
            v = float(v)
        except (TypeError, ValueError):
            return f'{self.name}: not a number ({v!r})'
        if math.isnan(v):
            return f'{self.name}: NaN'
        if math.isinf(v):
            return f'{self.name}: Inf'
        if v < self.lo or v > self.hi:
            return f'{self.name}: {v:g} outside [{self.lo:g}, {self.hi:g}] {self.unit}'
        return ''

    def reject(self, reason: str) -> None:
        self.rejected += 1
        self.last_reason = reason
        self.fault = True

    def reason(self, v: float) -> str:
        """Why `v` would be rejected ('' if it is acceptable); nothing counted."""
        return self._reason(v)


def offer(buf: dict, key: int, value: Any, guard: InputGuard, first: int, last: int | None = None,
          fmt: Callable[[int], str] = lambda k: f'{k / 1e9:.4f} s') -> bool:
    """Put a validated input into its stamp-keyed buffer unless its key breaks the rules.

    Rules (each rejection counted by `guard` with its reason): a key below `first` (its step or
    tick is past: stale) or above `last` (no sender could have it yet: early), or one already in
    `buf` (duplicate: the first accepted message stands). A rejected message leaves `buf` untouched,
    so it can never displace an accepted one. True if stored."""
    why = ''
    if key < first:
        why = f'stale stamp {fmt(key)} (the node is at {fmt(first)})'
    elif last is not None and key > last:
        why = f'early stamp {fmt(key)} (nothing can be later than {fmt(last)} yet)'
    elif key in buf:
        why = f'duplicate stamp {fmt(key)} (the first accepted message stands)'
    if why:
        guard.reject(f'{guard.name}: {why}')
        return False
    buf[key] = value
    return True


class HoldController:
    """Stand-in controller: holds the last command it was handed (bumpless by construction)."""

    name = 'hold'

    def __init__(self, *_args, **_kwargs):
        self.u = 0.0

    def step(self, t: float, theta_ref: float, meas: dict) -> float:
        return self.u

    def reset_from(self, t: float, theta_ref: float, meas: dict, last_command: float) -> None:
        self.u = float(last_command)


class ControllerHost:
    """One controller's tick logic in the graph, ROS-free: bumpless tracking of the applied demand.

    Every tick the host is told which controller drove the velocity loop on the
    previous tick and with what demand. While another one drives it, the host's
    controller is reset from that demand (``reset_from``), so that when the drive
    selects it (at any tick) it starts from the present state and the last
    command. The output is limited to the DAC range.
    """

    def __init__(self, name: str, controller: Any, u_max: float):
        self.name = name
        self.controller = controller
        self.u_max = float(u_max)
        self.active = False

    def initialise(self, t: float, theta_ref: float, meas: dict, last_command: float) -> None:
        """Steady start (scenario initial 'tracking'): preset from the demand that holds the motion."""
        if hasattr(self.controller, 'reset_from'):
            self.controller.reset_from(t, theta_ref, meas, last_command)

    def tick(self, t: float, theta_ref: float, meas: dict,
             applied_prev: tuple[str, float] | None) -> float:
        """One tick. `applied_prev` = (controller name, demand V) applied on the previous tick, or None."""
        if applied_prev is not None:
            who, value = applied_prev
            self.active = who == self.name
            if not self.active and hasattr(self.controller, 'reset_from'):
                self.controller.reset_from(t, theta_ref, meas, float(value))
        u = float(self.controller.step(t, theta_ref, meas))
        if not math.isfinite(u):
            return u   # the drive rejects it and holds the last good demand
        return min(max(u, -self.u_max), self.u_max)


def reference_at(source: Callable, t_ns: int) -> float:
    """The pointing reference (rad) of a command source at tick time t_ns (node and runner alike)."""
    return float(np.asarray(source(seconds(t_ns)), dtype=float))


#: topic names of the graph (relative: a namespace puts an axis under /az, /el, ...)
TOPICS = {
    'measurement': 'plant/measurement',
    'encoder': 'plant/encoder',
    'plant_state': 'plant/state',
    'plant_status': 'plant/status',
    'current': 'drive/current',
    'drive_state': 'drive/state',
    'applied': 'drive/applied_demand',
    'drive_status': 'drive/status',
    'reference': 'command/reference',
    'test_input': 'command/test_input',
    'command_status': 'command/status',
    'wind': 'wind/torque',
    'wind_status': 'wind/status',
}


def demand_topic(controller: str) -> str:
    return f'{controller}/demand'
