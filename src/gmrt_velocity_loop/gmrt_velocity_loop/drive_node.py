"""The drive node: counter-torque card (velocity loop), MCC current PI, SCR amplifier and armature.

    ros2 run gmrt_velocity_loop drive --ros-args --params-file config/azimuth.yaml
    ros2 param set /drive controller lqg
    ros2 param set /drive reset_safe_stop true

Subscribes plant/measurement (tacho), <controller>/demand for every name in
`controllers` (gmrt_msgs/Demand) and command/test_input. Publishes drive/current
(the armature current waveform of each exchange interval), drive/state (state
rate and every base tick), drive/applied_demand (every base tick; in real time
also when a late answer is applied), drive/status and /events.

Parameter `controller` (position_loop, lqg, none, or any name in `controllers`)
selects whose demand drives the velocity loop; a change takes effect at the
next tick of the swap grid (the 10 Hz position-loop grid), bumplessly (the
inactive controllers track drive/applied_demand). An invalid value is refused
by the parameter callback with the reason; the graph carries on untouched.

Demands are validated on arrival (:mod:`gmrt_velocity_loop.demand_inbox`: the
stamp rules and the value range); a rejected message never answers a tick.

Lockstep: interval k is computed once measurement k, (at ticks) the active
controller's answer for the tick and the tick's test-input chunk are in - the
inputs stamped with that step, never an older or newer one. An input silent for
`input_timeout` wall seconds is lost: the safe stop ramps the demand to zero
and latches (:mod:`gmrt_velocity_loop.safe_stop`) until `reset_safe_stop`.
Real time: interval k is computed when measurement k arrives, with the latest
inputs; a controller's answer is due within one exchange interval (wall clock)
of the drive's start of its tick, and is applied from the next interval after
it arrives; one that arrives later (its `lateness` beyond the deadline: exactly
`AppliedDemand.late`) is applied when it comes and counted as a deadline miss,
as is one that comes after its tick is over; a demand older than
`input_timeout` sim seconds triggers the safe stop.
Both modes: a controller that answers but gives no valid demand (NaN, Inf,
beyond the DAC range) for more than `input_timeout` seconds of sim time is lost
the same way (:class:`gmrt_velocity_loop.drive_core.DriveLogic`).
"""
from __future__ import annotations

from gmrt_common.startup import quiet_interrupt

quiet_interrupt('drive')   # Ctrl-C while the imports below load: one line, no traceback

import gc
import time

import numpy as np
from rcl_interfaces.msg import SetParametersResult

from gmrt_common.graph import TOPICS, demand_topic, offer
from gmrt_common.ros_node import (LOCKSTEP_QOS, LOCKSTEP_SUB_QOS, ConfigError, GraphNode, float_array, graph_rates_param, run_node,
                                  spin_hot, stamp, stamp_ns)
from gmrt_msgs.msg import Event, AppliedDemand, Demand, DriveCurrent, DriveState, Measurement, Status, TestInput
from gmrt_msgs.srv import EndpointMatches
from gmrt_velocity_loop.bandwidth import effective
from gmrt_velocity_loop.demand_inbox import DemandInbox
from gmrt_velocity_loop.drive_core import DriveLogic

__all__ = ['DriveNode', 'main']


class DriveNode(GraphNode):
    def __init__(self, **kwargs):
        super().__init__('drive', **kwargs)
        self.rates, self.periods = graph_rates_param(self)
        self.p = effective(self.axis)
        controller = self.node_param('controller', 'position_loop',
                                     'whose demand drives the velocity loop (position_loop, lqg, none, ...)',
                                     read_only=False)
        tacho_mode = self.node_param('tacho_mode', 'linear', 'tacho over an exchange interval: hold or linear '
                                     'extrapolation from the last two samples', choices=('hold', 'linear'))
        init = self.node_param('initial_state', [0.0], 'initial I_a (A), v5, v6, w, z (V); [0.0]: all zero')
        cmd0 = self.node_param('initial_command', 0.0, 'demand applied before the first tick', 'V', -100.0, 100.0)
        rate = self.node_param('safe_stop_rate', 2.0, 'ramp rate of the demand to zero on a safe stop', 'V/s',
                               1e-3, 1e4)
        times = self.node_param('switch_times', [-1.0], 'scheduled controller swaps: sim times ([-1.0]: none)', 's')
        to = self.node_param('switch_to', [''], 'scheduled controller swaps: controller names')
        self.test_input = self.node_param('use_test_input', True, 'wait for / use command/test_input chunks')
        self.node_param('reset_safe_stop', False, 'set true to leave a safe stop (operator reset): the active '
                        'controller drives again from the next tick', read_only=False)
        schedule = tuple((t, c) for t, c in zip(times, to) if t >= 0 and c)
        try:
            self.logic = DriveLogic(self.p, self.rates, self.periods, controller, tacho_mode,
                                    init if len(init) > 1 else None, cmd0, rate, schedule, self.test_input,
                                    input_timeout=self.input_timeout)
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
        lg = self.logic
        self.inbox = {c: DemandInbox(c, period, lg.demand_guards[c]) for c, period in self.periods.items()}
        self.input_guards = [lg.tacho_guard, *lg.demand_guards.values(), lg.test_guard]
        self.frame = self.axis.axis
        self.pub_cur = self.create_publisher(DriveCurrent, TOPICS['current'], LOCKSTEP_QOS)
        self.pub_state = self.create_publisher(DriveState, TOPICS['drive_state'], LOCKSTEP_QOS)
        self.pub_applied = self.create_publisher(AppliedDemand, TOPICS['applied'], LOCKSTEP_QOS)
        self.make_status(Status, TOPICS['drive_status'], Event, EndpointMatches)
        self.meas: dict[int, float] = {}
        self.last_seen: dict[str, float] = {}
        self.latest_demand: dict[str, tuple[int, float]] = {}
        self.chunks: dict[int, object] = {}
        self.k = 0
        self.tick_open = -1          # base tick whose demand has been applied
        self.wait_since: float | None = None
        self.t_start = time.monotonic()
        self.rt_tick_wall: dict[int, float] = {}       # real time: wall time at which each tick began
        self.rt_applied = -1                           # real time: newest tick whose answer is applied
        self.rt_pending: tuple[int, float, float] | None = None   # (tick ns, demand, wall time it came)
        self.late = {'count': 0, 'reported': 0, 'at': -1}
        self.hot = [self.create_subscription(Measurement, TOPICS['measurement'], self.on_measurement, LOCKSTEP_SUB_QOS)]
        for c in self.periods:
            self.hot.append(self.create_subscription(Demand, demand_topic(c), lambda m, c=c: self.on_demand(c, m),
                                                     LOCKSTEP_SUB_QOS))
        if self.test_input:
            self.hot.append(self.create_subscription(TestInput, TOPICS['test_input'], self.on_test, LOCKSTEP_SUB_QOS))
        self.add_on_set_parameters_callback(self.on_params)
        if self.mode == 'lockstep':
            self.create_timer(0.05, self.try_step)       # re-checks the input timeouts while waiting
        else:
            self.get_logger().info(f'real-time mode: {self.realtime_setup()}')
            gc.disable()                                  # collected every 250 intervals, between them
        self.publish_state(0, 0)

    # ---------------------------------------------------------- parameters
    def on_params(self, params) -> SetParametersResult:
        for prm in params:
            if prm.name == 'controller':
                ok, reason = self.logic.request(prm.value)
                if not ok:
                    return SetParametersResult(successful=False, reason=reason)
                self.get_logger().info(f'controller -> {prm.value} at the next tick of the swap grid')
            elif prm.name == 'reset_safe_stop' and prm.value:
                if self.logic.reset_safe_stop():
                    now = time.monotonic()
                    for name in list(self.last_seen):
                        self.last_seen[name] = now       # the silence clock starts again
                    self.wait_since = None
                    self.silent = False
                self._drain_events()
        return SetParametersResult(successful=True)

    # -------------------------------------------------------------- inputs
    def on_measurement(self, msg: Measurement) -> None:
        """Measurement `step`, validated on arrival: stale, early (lockstep), duplicate, mis-stamped or
        out-of-range samples are counted and dropped, never taking the place of the plant's own."""
        k = int(msg.step)
        g = self.logic.tacho_guard
        if self.mode == 'realtime' and k < self.k:
            return
        if stamp_ns(msg.header.stamp) != k * self.rates.exchange:
            g.reject(f'plant/measurement step {k}: stamp {stamp_ns(msg.header.stamp) / 1e9:.4f} s is not step x '
                     f'{self.rates.exchange / 1e9:g} s')
        elif g.check(msg.tacho_a):
            offer(self.meas, k, msg.tacho_a, g, self.k, self.k if self.mode == 'lockstep' else None,
                  fmt=lambda i: f'step {i}')
        if g.fault:
            self.publish_status(self.now_ns)
        if self.mode == 'lockstep':
            self.try_step()
        else:
            self.step_realtime()

    def on_demand(self, name: str, msg: Demand) -> None:
        t_ns = stamp_ns(msg.header.stamp)
        r = self.rates
        lg = self.logic
        # the drive's present time: no answer can be for a later tick than the newest measurement's
        now_ns = (max(self.k, max(self.meas, default=-1)) + (1 if self.mode == 'realtime' else 0)) * r.exchange
        done_ns = self.tick_open if self.mode == 'lockstep' else max(self.tick_open - 1, self.rt_applied)
        inbox = self.inbox[name]
        if not inbox.offer(t_ns, msg.demand, msg.controller, now_ns, done_ns, count_stale=name == lg.active and self.mode == 'lockstep'
                           and not lg.silent):   # in a safe stop nothing waits for it: late, not wrong
            if self.mode == 'realtime' and name == lg.active and t_ns <= done_ns and t_ns % inbox.period == 0:
                self._count_late(t_ns, None)      # its tick is over: a deadline missed for good
            self.publish_status(self.now_ns)
            return
        self.last_seen[name] = time.monotonic()
        self.latest_demand[name] = (t_ns, msg.demand)
        if self.mode == 'lockstep':
            self.try_step()
        elif name == lg.active and t_ns == self.tick_open and t_ns > self.rt_applied:
            self.rt_pending = (t_ns, msg.demand, time.monotonic())

    def on_test(self, msg: TestInput) -> None:
        """A test-input chunk, validated on arrival (the first valid chunk of a tick stands)."""
        t_ns = stamp_ns(msg.header.stamp)
        lg, r = self.logic, self.rates
        g = lg.test_guard
        if t_ns % r.tick:
            g.reject(f'command/test_input: off-grid stamp {t_ns / 1e9:.6f} s (one chunk per base tick, '
                     f'{r.tick / 1e9:g} s)')
        elif len(msg.samples) != r.steps_per_tick or abs(msg.dt - self.p.sim.h) > 1e-12:
            g.reject(f'command/test_input at {t_ns / 1e9:.4f} s: {len(msg.samples)} samples at dt {msg.dt} s, '
                     f'expected {r.steps_per_tick} at sim.h {self.p.sim.h} s')
        elif g.check_array(msg.samples):
            if offer(self.chunks, t_ns, msg.samples, g, max(self.tick_open + 1, 0) if self.mode == 'lockstep' else 0):
                self.last_seen['test_input'] = time.monotonic()
        if g.fault:
            self.publish_status(self.now_ns)
        if self.mode == 'lockstep':
            self.try_step()

    def _is_silent(self, name: str, topic: str) -> bool:
        """Lockstep: has `name` been silent past its timeout while we wait for it?"""
        now = time.monotonic()
        seen = self.last_seen.get(name)
        limit = self.input_timeout if seen is not None else self.startup_timeout
        ref = max(seen or self.t_start, self.wait_since or now)
        if now - ref > limit:
            what = 'never came' if seen is None else f'silent for {now - ref:.1f} s'
            self.logic.enter_safe_stop(f'{topic} {what} (waiting for its tick {self.k * self.rates.exchange / 1e9:.3f} s'
                                       f'): the demand ramps to zero at {self.logic.core.safe_stop_rate:g} V/s and '
                                       f'stays (ros2 param set /drive reset_safe_stop true)',
                                       self.k * self.rates.exchange, topic)
            return True
        return False

    # ------------------------------------------------------------ lockstep
    def try_step(self) -> None:
        lg, r = self.logic, self.rates
        while self.k in self.meas:
            t_ns = self.k * r.exchange
            if t_ns % r.tick == 0 and self.tick_open != t_ns:
                chunk = None
                if self.test_input and not lg.silent:
                    chunk = self.chunks.get(t_ns)
                    if chunk is None and not self._is_silent('test_input', 'command/test_input'):
                        return self._waiting(f'command/test_input at {t_ns / 1e9:.4f} s')
                active = lg.controller_for_tick(t_ns)
                demand = None
                if lg.needs_demand(t_ns) and not lg.silent:
                    inbox = self.inbox[active]
                    if not inbox.has(t_ns):
                        if not self._is_silent(active, inbox.topic):
                            return self._waiting(f'{inbox.topic} at {t_ns / 1e9:.4f} s')
                    else:
                        demand = inbox.take(t_ns)
                if self.test_input:
                    self.chunks.pop(t_ns, None)
                    lg.put_test_chunk(chunk if chunk is not None else np.zeros(r.steps_per_tick))
                self.open_tick(t_ns, demand)
            self.wait_since = None
            self.wait_for('')
            self.compute_interval()
        if self.k not in self.meas:
            self._waiting(f'plant/measurement at {self.k * r.exchange / 1e9:.4f} s', start=False)

    def _waiting(self, what: str, start: bool = True) -> None:
        if start and self.wait_since is None:
            self.wait_since = time.monotonic()
        self.wait_for(what)
        self._drain_events()

    def _drain_events(self) -> None:
        lg = self.logic
        while lg.events:
            kind, severity, topic, reason = lg.events.pop(0)
            self.emit(kind, severity, topic, reason, self.k * self.rates.exchange)
        self.silent = lg.silent

    def _count_late(self, t_ns: int, lateness: float | None) -> None:
        """Real time: a demand past its deadline; one late_demand event per second of sim time."""
        self.deadline_misses += 1
        self.late['count'] += 1
        if lateness is not None:
            self.max_lateness = max(self.max_lateness, lateness)
        now = self.k * self.rates.exchange
        if self.late['reported'] == 0 or now - self.late['at'] >= 1_000_000_000:
            n = self.late['count'] - self.late['reported']
            self.late.update(reported=self.late['count'], at=now)
            self.emit('late_demand', 'info', f'{self.logic.active}/demand',
                      f'{self.logic.active}/demand for tick {t_ns / 1e9:.3f} s came '
                      + (f'{lateness * 1e3:.1f} ms after its tick' if lateness is not None else 'after its tick was over')
                      + f' (deadline: one exchange interval, {self.rates.exchange / 1e6:g} ms); '
                      f'{self.late["count"]} late so far', now, count=n)

    def open_tick(self, t_ns: int, demand, silent: bool = False, held: bool = False) -> None:
        lg = self.logic
        value, who, fault = lg.begin_tick(t_ns, demand, silent, counted=True, held=held)
        self.tick_open = t_ns
        for inbox in self.inbox.values():
            inbox.drop_until(t_ns)
        self._drain_events()
        self.publish_applied(t_ns, t_ns, value, who, fault)

    def publish_applied(self, stamp_at: int, tick_ns: int, value: float, who: str, fault: bool,
                        lateness: float = 0.0, late: bool = False) -> None:
        lg = self.logic
        m = AppliedDemand()
        m.header.stamp = stamp(stamp_at)
        m.header.frame_id = self.frame
        m.tick = tick_ns // self.rates.tick
        m.demand = value
        m.controller = who
        m.safe_stop = lg.silent
        m.fault = fault
        m.rejected = lg.rejected_demands
        m.lateness = float(lateness)
        m.late = bool(late)
        self.pub_applied.publish(m)

    def compute_interval(self) -> None:
        lg, r = self.logic, self.rates
        k = self.k
        if self.mode == 'realtime' and k % 250 == 0:
            gc.collect(0)
        tacho = self.meas.pop(k)
        cur = lg.interval(k, tacho)
        self.k = k + 1
        self.cycles += 1
        m = DriveCurrent()
        m.header.stamp = stamp(k * r.exchange)
        m.header.frame_id = self.frame
        m.step = k
        m.dt = self.p.sim.h
        m.current = float_array(cur)
        self.pub_cur.publish(m)
        if r.is_state(k + 1):
            self.publish_state(k + 1, (k + 1) * r.exchange)
        self.publish_status(k * r.exchange)

    def publish_state(self, k: int, t_ns: int) -> None:
        d = self.logic.core.state_dict()
        m = DriveState()
        m.header.stamp = stamp(t_ns)
        m.header.frame_id = self.frame
        m.step = k
        for f in ('demand', 'v_cmd', 'e_a', 'i_a', 'v5', 'v6', 'w', 'z'):
            setattr(m, f, d[f])
        m.clamped, m.saturated, m.safe_stop = d['clamped'], d['saturated'], d['safe_stop']
        self.pub_state.publish(m)

    # ----------------------------------------------------------- real time
    def step_realtime(self) -> None:
        """Compute at once with the latest inputs; the controller's answer for a tick is applied from the
        interval after it arrives (due: the next interval; later: a deadline miss, counted and reported)."""
        lg, r = self.logic, self.rates
        for k in sorted(self.meas):
            if k < self.k:
                del self.meas[k]
        if not self.meas:
            return
        self.k = max(self.meas)
        for old in [i for i in self.meas if i != self.k]:
            del self.meas[old]
        t_ns = self.k * r.exchange
        if self.rt_pending is not None:          # an answer that came since the last interval
            tick_ns, value, came = self.rt_pending
            self.rt_pending = None
            if not lg.silent and lg.active != lg.none:
                # lateness: wall s from the drive's start of the tick's interval to the answer's arrival; the
                # deadline is one exchange interval, and `late` says exactly that (AppliedDemand.msg)
                lateness = came - self.rt_tick_wall.get(tick_ns, came)
                late = lateness > r.exchange / 1e9
                if late:
                    self._count_late(tick_ns, lateness)
                else:
                    self.max_lateness = max(self.max_lateness, lateness)
                lg.apply_late(value, tick_ns)
                self.rt_applied = tick_ns
                self.publish_applied(t_ns, tick_ns, lg.applied, lg.applied_by, False, lateness, late)
        if t_ns % r.tick == 0 and self.tick_open != t_ns:
            self.rt_tick_wall[t_ns] = time.monotonic()
            for old in [t for t in self.rt_tick_wall if t < t_ns - 10 * r.tick]:
                del self.rt_tick_wall[old]
            chunk = self.chunks.pop(t_ns, None)
            if self.test_input:
                lg.put_test_chunk(chunk if chunk is not None else np.zeros(r.steps_per_tick))
            for old in [t for t in self.chunks if t < t_ns]:
                del self.chunks[old]
            active = lg.controller_for_tick(t_ns)
            last = self.latest_demand.get(active)
            timeout = self.input_timeout * 1e9
            silent = active != lg.none and (last is None and t_ns > timeout or last is not None and
                                            t_ns - last[0] > timeout)
            demand, held = None, False
            if lg.needs_demand(t_ns) and not silent:
                answer = self.inbox[active].take(t_ns)
                if answer is not None:           # it came before its tick: applied now, on time
                    demand = answer
                    self.rt_applied = t_ns
                else:
                    held = True                  # not in yet: hold (applied when it comes)
            if silent and not lg.silent:
                what = 'never came' if last is None else f'silent for {(t_ns - last[0]) / 1e9:.1f} s of sim time'
                lg.enter_safe_stop(f'{active}/demand {what}: the demand ramps to zero at '
                                   f'{lg.core.safe_stop_rate:g} V/s and stays (ros2 param set /drive '
                                   f'reset_safe_stop true)', t_ns, f'{active}/demand')
            self.open_tick(t_ns, demand, held=held)
        self.compute_interval()


def main(args=None) -> int:
    return run_node(DriveNode, args,
                    spin=lambda node: spin_hot(node, node.hot, 0.2 if node.mode == 'realtime' else 0.02))


if __name__ == '__main__':
    raise SystemExit(main())
