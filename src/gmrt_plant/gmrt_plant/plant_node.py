"""The plant node: mechanics, motor friction, backlash and hardware limits of one axis.

    ros2 run gmrt_plant plant --ros-args --params-file config/azimuth.yaml

Subscribes drive/current (gmrt_msgs/DriveCurrent, one waveform per exchange
interval) and wind/torque (gmrt_msgs/WindTorque). Publishes plant/measurement
(exchange rate), plant/encoder (every base controller tick), plant/state (state
rate), plant/status and /clock.

Lockstep (mode: lockstep): the plant publishes measurement k, waits for the
drive's waveform for interval k (and the wind samples it covers), integrates,
publishes measurement k + 1. Real time (mode: realtime): it integrates interval
k at wall time t0 + (k + 1) x exchange period with whatever waveform has
arrived; a waveform that has not is a deadline miss (the last current is held).
The physics is :class:`gmrt_plant.plant_core.PlantLogic`.
"""
from __future__ import annotations

from gmrt_common.startup import quiet_interrupt

quiet_interrupt('plant')   # Ctrl-C while the imports below load: one line, no traceback

import gc
import math
import time

import rclpy
from rcl_interfaces.msg import SetParametersResult
from rosgraph_msgs.msg import Clock

from gmrt_common.graph import TOPICS, offer
from gmrt_common.ros_node import (CLOCK_QOS, LOCKSTEP_QOS, LOCKSTEP_SUB_QOS, PROGRESS_QOS, ConfigError, GraphNode, HotSpinner, graph_rates_param,
                                  run_node, spin_hot, stamp, stamp_ns)
from gmrt_msgs.msg import Event, DriveCurrent, Measurement, PlantState, Status, WindTorque
from gmrt_msgs.srv import EndpointMatches
from gmrt_plant.interlocks import LATCHED, describe
from gmrt_plant.plant_core import INTERLOCK_CURRENT_LIMIT, PlantLogic


__all__ = ['PlantNode', 'main']


class PlantNode(GraphNode):
    def __init__(self, **kwargs):
        super().__init__('plant', **kwargs)
        self.rates, _ = graph_rates_param(self)
        self.p = self.axis   # the current-loop effects do not concern this node
        limit = self.node_param('current_limit', 80.0, 'hardware limit of the applied armature current', 'A',
                                0.1, 1e4)
        self.wind_input = self.node_param('use_wind', True, 'wait for / use wind/torque samples')
        overspeed = self.node_param('overspeed_factor', 1.1, 'the overspeed interlock trips above this factor '
                                    'x limits.speed_max', '1', 1.0, 3.0)
        init = self.node_param('initial_state', [0.0], 'initial mechanics state (rad, rad/s; [0.0]: rest at theta0)')
        theta0 = self.node_param('theta0', 0.0, 'axis angle at rest (used without initial_state)', 'rad', -10.0, 10.0)
        self.duration = self.node_param('duration', 0.0, 'stop after this much sim time (0: run on)', 's', 0.0, 1e9)
        self.autostart = self.node_param('autostart', True, 'start at once (false: wait for parameter start)')
        self.node_param('start', False, 'set true to start (with autostart false)', read_only=False)
        self.node_param('reset_interlocks', False, 'set true to clear latched trips (operator reset)',
                        read_only=False)
        try:
            self.logic = PlantLogic(self.p, self.rates, limit, init if len(init) > 1 else None, theta0,
                                    wind_expected=self.wind_input, overspeed_factor=overspeed)
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
        self.input_guards = [self.logic.current_guard, self.logic.wind_guard]
        self.frame = self.axis.axis
        self.n_end = (int(round(self.duration * 1e9)) // self.rates.exchange) if self.duration > 0 else None
        self.pub_meas = self.create_publisher(Measurement, TOPICS['measurement'], LOCKSTEP_QOS)
        self.pub_enc = self.create_publisher(Measurement, TOPICS['encoder'], LOCKSTEP_QOS)
        self.pub_state = self.create_publisher(PlantState, TOPICS['plant_state'], LOCKSTEP_QOS)
        self.pub_clock = self.create_publisher(Clock, '/clock', CLOCK_QOS)
        self.make_status(Status, TOPICS['plant_status'], Event, EndpointMatches)
        self.pending: dict[int, object] = {}
        #: wind samples further ahead than this are refused (the wind node publishes 1 s ahead; 60 s at most)
        self.wind_window = int(60 * 1_000_000_000 // self.rates.wind) + 1
        self.tripped = 0
        self.limit_hits, self.limit_reported, self.limit_count_reported = 0, -1, 0
        self.hot = [self.create_subscription(DriveCurrent, TOPICS['current'], self.on_current, LOCKSTEP_SUB_QOS)]
        if self.wind_input:
            self.hot.append(self.create_subscription(WindTorque, TOPICS['wind'], self.on_wind, LOCKSTEP_SUB_QOS))
        self.recorder_lag = self.node_param(
            'recorder_lag', 0.0, 'lockstep: wait while the recorder (topic recorder/progress) is more than this '
            'much sim time behind, so that it loses nothing (0: do not wait)', 's', 0.0, 60.0)
        self.recorded_ns = -1
        self.pace = self.node_param('pace', 0.0, 'lockstep: at most this many sim seconds per wall second '
                                    '(1: watch the run live; 0: as fast as the graph goes)', '1', 0.0, 1e6)
        self.wall0 = None
        if self.recorder_lag > 0:
            self.hot.append(self.create_subscription(Clock, 'recorder/progress', self.on_progress, PROGRESS_QOS))
        self.add_on_set_parameters_callback(self.on_params)
        self.started = False
        self.finished = False
        if self.mode == 'realtime':
            self.get_logger().info(f'real-time mode: {self.realtime_setup()}')
        if self.autostart:
            self.start()

    # ------------------------------------------------------------ control
    def on_params(self, params) -> SetParametersResult:
        for prm in params:
            if prm.name == 'start' and prm.value and not self.started:
                # start after the callback returns (publishing from inside it is allowed but keep it short)
                self.create_timer(0.0, self._start_once)
            elif prm.name == 'reset_interlocks' and prm.value:
                self.logic.core.reset_interlocks()
                self.check_interlock()
        return SetParametersResult(successful=True)

    def _start_once(self) -> None:
        if not self.started:
            self.start()

    def start(self) -> None:
        self.started = True
        self.publish_sample()
        if self.mode == 'lockstep':
            self.try_advance()

    # ---------------------------------------------------------- inputs
    def on_current(self, msg: DriveCurrent) -> None:
        """The drive's waveform for interval `step`, validated on arrival: a rejected message is counted
        and dropped (it never takes the place of the valid one); lockstep waits for a valid waveform."""
        k = int(msg.step)
        lg = self.logic
        g = lg.current_guard
        if k < lg.k and self.mode == 'realtime':
            return                      # came after its deadline: counted as a miss when it was due
        if abs(msg.dt - self.p.sim.h) > 1e-12:
            g.reject(f'drive/current step {k}: dt {msg.dt} s, expected sim.h {self.p.sim.h} s')
        elif len(msg.current) != self.rates.n_sub:
            g.reject(f'drive/current step {k}: {len(msg.current)} samples, expected {self.rates.n_sub}')
        elif stamp_ns(msg.header.stamp) != k * self.rates.exchange:
            g.reject(f'drive/current step {k}: stamp {stamp_ns(msg.header.stamp) / 1e9:.4f} s is not step x '
                     f'{self.rates.exchange / 1e9:g} s')
        elif g.check_array(msg.current):
            offer(self.pending, k, msg.current, g, lg.k, lg.k if self.mode == 'lockstep' else None,
                  fmt=lambda i: f'step {i}')
        self.publish_status(self.logic.k * self.rates.exchange) if g.fault else None
        if self.mode == 'lockstep' and self.started:
            self.try_advance()

    def on_progress(self, msg: Clock) -> None:
        self.recorded_ns = max(self.recorded_ns, stamp_ns(msg.clock))
        if self.mode == 'lockstep' and self.started:
            self.try_advance()

    def on_wind(self, msg: WindTorque) -> None:
        """A wind sample, validated on arrival (stale, far-future, duplicate or bad samples are counted and
        dropped; the first valid sample of an index stands)."""
        lg = self.logic
        i = int(msg.index)
        first = lg.first_wind_index_needed()
        if lg.wind_guard.check(msg.torque):
            offer(lg.wind, i, float(msg.torque), lg.wind_guard, first, first + self.wind_window,
                  fmt=lambda j: f'sample {j} ({j * self.rates.wind / 1e9:.2f} s)')
        if self.mode == 'lockstep' and self.started:
            self.try_advance()

    # ------------------------------------------------------------ stepping
    def try_advance(self) -> None:
        lg = self.logic
        lag = int(self.recorder_lag * 1e9)
        while not self.finished and lg.k in self.pending and lg.has_wind_for(lg.k):
            if lag and lg.k * self.rates.exchange - self.recorded_ns > lag:
                self.wait_for(f'recorder/progress at {(lg.k * self.rates.exchange - lag) / 1e9:.4f} s')
                return    # the recorder is behind: let it catch up (recorder/progress wakes us)
            cur = self.pending.pop(lg.k)
            lg.advance(None if cur is None else cur)
            self.cycles += 1
            self.check_interlock()
            if self.pace > 0:
                self._pace_wait(lg.k)
            self.publish_sample()
        if not self.finished:
            t = lg.k * self.rates.exchange
            self.wait_for(f'drive/current at {t / 1e9:.4f} s (step {lg.k})' if lg.k not in self.pending else
                          f'wind/torque sample {lg.wind_index_needed(lg.k)} for {t / 1e9:.4f} s')

    def check_interlock(self) -> None:
        """An interlock trip (or its reset) is an event: printed, recorded, and it fails the run."""
        raw = self.logic.core.interlock
        if raw & INTERLOCK_CURRENT_LIMIT:
            self.limit_hits += 1
            t = self.logic.k * self.rates.exchange
            if self.limit_hits == 1 or t - self.limit_reported >= 1_000_000_000:
                self.emit('limit', 'info', 'drive/current', f'current limit {self.logic.core.current_limit:g} A '
                          f'hit: the applied current is clamped ({self.limit_hits} intervals so far)', t,
                          count=self.limit_hits - self.limit_count_reported)
                self.limit_reported, self.limit_count_reported = t, self.limit_hits
        now = raw & LATCHED
        if now != self.tripped:
            new = now & ~self.tripped
            t = self.logic.k * self.rates.exchange
            if new:
                self.emit('interlock', 'safety', '', f'interlock tripped at {t / 1e9:.3f} s: '
                          f'{describe(new)} (latched: drive current cut, brake on; '
                          f'ros2 param set /plant reset_interlocks true)', t)
            elif not now:
                self.emit('interlock_reset', 'info', '', f'interlocks reset at {t / 1e9:.3f} s', t)
            self.tripped = now

    def _pace_wait(self, k: int) -> None:
        """Lockstep with `pace`: hold sample k until its sim time / pace has passed on the wall clock
        (a short sleep, at most one exchange period, in the plant's own callback)."""
        now = time.monotonic()
        if self.wall0 is None:
            self.wall0 = now - k * self.rates.exchange * 1e-9 / self.pace
        due = self.wall0 + k * self.rates.exchange * 1e-9 / self.pace
        if due > now:
            time.sleep(due - now)

    def publish_sample(self) -> None:
        """Publish sample k (state, encoder, clock, status; the measurement last).

        With a duration, the run covers [0, duration): the sample at t = duration only
        closes the record (state, clock, status) and asks nobody for more.
        """
        lg, r = self.logic, self.rates
        k = lg.k
        t_ns = k * r.exchange
        final = self.n_end is not None and k >= self.n_end
        m = lg.core.measure()
        msg = Measurement()
        msg.header.stamp = stamp(t_ns)
        msg.header.frame_id = self.frame
        msg.step = k
        msg.tacho_a, msg.tacho_b = m.tacho_a, m.tacho_b
        msg.current_a, msg.current_b = m.current_a, m.current_b
        msg.encoder_counts, msg.encoder_angle = m.encoder_counts, m.encoder_angle
        msg.interlock = m.interlock
        if not final:
            self.pub_meas.publish(msg)        # the drive's input first: it is on the critical path
        if r.is_state(k):
            s = lg.core.state_dict()
            st = PlantState()
            st.header.stamp = msg.header.stamp
            st.header.frame_id = self.frame
            st.step = k
            for f in ('theta_m', 'omega_m', 'theta_g', 'omega_g', 'theta_c', 'omega_c', 'theta_uc', 'omega_uc',
                      'current', 'tau_friction', 'tau_wind', 'delta_mesh'):
                setattr(st, f, s[f])
            st.in_gap = s['in_gap']
            st.interlock = s['interlock']
            self.pub_state.publish(st)
        if r.is_clock(k) or final:
            self.pub_clock.publish(Clock(clock=msg.header.stamp))
        if final:
            self.finished = True
            self.publish_status(t_ns, force=True)
            self.get_logger().info(f'run complete: {t_ns / 1e9:g} s of sim time')
            return
        if t_ns % r.tick == 0:
            self.pub_enc.publish(msg)
        self.publish_status(t_ns)

    def on_shutdown(self) -> None:
        self.publish_status(self.logic.k * self.rates.exchange, force=True)

    # ------------------------------------------------------------ real time
    def spin_realtime(self) -> None:
        """Pace on the wall clock: interval k is integrated at t0 + (k + 1) x exchange period.

        A deadline is missed when the drive's waveform for the interval has not
        arrived by then (the last current is held) or the plant itself runs more
        than one period late.
        """
        sp = HotSpinner(self, self.hot, service_period=0.2)
        self.miss_kind = {'missing': 0, 'late': 0}
        self.miss_by_second: dict[int, int] = {}
        while not self.started and rclpy.ok():
            sp.once(0.05)
        dt = self.rates.exchange / 1e9
        lg = self.logic
        # hand-shake: the wall clock starts when the drive has answered sample 0 (start-up is not a deadline)
        while rclpy.ok() and 0 not in self.pending:
            sp.once(0.05)
        gc.disable()                      # a collection pause is a missed deadline; collect when idle
        t0 = time.monotonic() - dt
        try:
            while rclpy.ok() and not self.finished:
                deadline = t0 + (lg.k + 1) * dt
                while True:
                    remaining = deadline - time.monotonic()
                    if remaining <= 0.0:
                        break
                    if remaining > 2e-4:
                        sp.once(remaining - 1e-4)
                    else:
                        time.sleep(remaining)
                late = time.monotonic() - deadline
                self.max_lateness = max(self.max_lateness, late)
                cur = self.pending.pop(lg.k, None)
                for old in [i for i in self.pending if i < lg.k]:
                    del self.pending[old]
                if cur is None or late > dt:
                    self.deadline_misses += 1
                    self.miss_kind['missing' if cur is None else 'late'] += 1
                    sec = int(lg.k * dt)
                    self.miss_by_second[sec] = self.miss_by_second.get(sec, 0) + 1
                lg.advance(cur, missing=cur is None)
                self.cycles += 1
                self.check_interlock()
                self.publish_sample()
                if lg.k % 250 == 0:
                    gc.collect(0)
        finally:
            gc.enable()
            sp.close()
            self.get_logger().info(f'real time: {self.deadline_misses} deadline misses in {self.cycles} cycles '
                                   f'(waveform missing {self.miss_kind["missing"]}, plant late {self.miss_kind["late"]}); '
                                   f'max lateness {self.max_lateness * 1e3:.2f} ms; misses by second of sim time: '
                                   f'{dict(sorted(self.miss_by_second.items()))}')


def _spin(node: PlantNode) -> None:
    if node.mode == 'realtime':
        node.spin_realtime()
    spin_hot(node, node.hot)


def main(args=None) -> int:
    return run_node(PlantNode, args, spin=_spin)


if __name__ == '__main__':
    raise SystemExit(main())
