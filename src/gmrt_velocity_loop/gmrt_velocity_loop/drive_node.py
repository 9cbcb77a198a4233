"""The drive node: counter-torque card (velocity loop), MCC current PI, SCR amplifier and armature.

    ros2 run gmrt_velocity_loop drive --ros-args --params-file config/azimuth.yaml
    ros2 param set /drive controller lqg

Subscribes plant/measurement (tacho), <controller>/demand for every name in
`controllers` (gmrt_msgs/Demand) and command/test_input. Publishes drive/current
(the armature current waveform of each exchange interval), drive/state (state
rate and every base tick), drive/applied_demand (every base tick) and
drive/status.

Parameter `controller` (position_loop, lqg, none, or any name in `controllers`)
selects whose demand drives the velocity loop; a change takes effect at the
next tick of the swap grid (the 10 Hz position-loop grid), bumplessly (the
inactive controllers track drive/applied_demand). An invalid value is refused
by the parameter callback with the reason; the graph carries on untouched.

Lockstep: interval k is computed once measurement k, (at ticks) the active
controller's demand for the tick and the tick's test-input chunk are in. An
input silent for `input_timeout` wall seconds is dropped: the demand ramps to
zero (safe stop) until it comes back. Real time: interval k is computed when
measurement k arrives, with the latest inputs; a demand older than
`input_timeout` sim seconds triggers the safe stop.
"""
from __future__ import annotations

from gmrt_common.startup import quiet_interrupt

quiet_interrupt('drive')   # Ctrl-C while the imports below load: one line, no traceback

import gc
import time

import numpy as np
from rcl_interfaces.msg import SetParametersResult

from gmrt_common.graph import TOPICS, demand_topic
from gmrt_common.ros_node import (LOCKSTEP_QOS, ConfigError, GraphNode, float_array, graph_rates_param, run_node,
                                  spin_hot, stamp, stamp_ns)
from gmrt_msgs.msg import AppliedDemand, Demand, DriveCurrent, DriveState, Measurement, Status, TestInput
from gmrt_velocity_loop.bandwidth import effective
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
        schedule = tuple((t, c) for t, c in zip(times, to) if t >= 0 and c)
        try:
            self.logic = DriveLogic(self.p, self.rates, self.periods, controller, tacho_mode,
                                    init if len(init) > 1 else None, cmd0, rate, schedule, self.test_input)
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
        lg = self.logic
        self.input_guards = [lg.tacho_guard, lg.demand_guard, lg.test_guard]
        self.frame = self.axis.axis
        self.pub_cur = self.create_publisher(DriveCurrent, TOPICS['current'], LOCKSTEP_QOS)
        self.pub_state = self.create_publisher(DriveState, TOPICS['drive_state'], LOCKSTEP_QOS)
        self.pub_applied = self.create_publisher(AppliedDemand, TOPICS['applied'], LOCKSTEP_QOS)
        self.make_status(Status, TOPICS['drive_status'])
        self.meas: dict[int, float] = {}
        self.demands: dict[str, dict[int, float]] = {c: {} for c in self.periods}
        self.last_seen: dict[str, float] = {}
        self.latest_demand: dict[str, tuple[int, float]] = {}
        self.silent_inputs: set[str] = set()
        self.chunks: dict[int, object] = {}
        self.k = 0
        self.tick_open = -1          # base tick whose demand has been applied
        self.wait_since: float | None = None
        self.t_start = time.monotonic()
        self.hot = [self.create_subscription(Measurement, TOPICS['measurement'], self.on_measurement, LOCKSTEP_QOS)]
        for c in self.periods:
            self.hot.append(self.create_subscription(Demand, demand_topic(c), lambda m, c=c: self.on_demand(c, m),
                                                     LOCKSTEP_QOS))
        if self.test_input:
            self.hot.append(self.create_subscription(TestInput, TOPICS['test_input'], self.on_test, LOCKSTEP_QOS))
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
        return SetParametersResult(successful=True)

    # -------------------------------------------------------------- inputs
    def on_measurement(self, msg: Measurement) -> None:
        self.meas[int(msg.step)] = msg.tacho_a
        if self.mode == 'lockstep':
            self.try_step()
        else:
            self.step_realtime()

    def on_demand(self, name: str, msg: Demand) -> None:
        t_ns = stamp_ns(msg.header.stamp)
        self.demands[name][t_ns] = msg.demand
        self.last_seen[name] = time.monotonic()
        self.latest_demand[name] = (t_ns, msg.demand)
        self.silent_inputs.discard(name)
        if self.mode == 'lockstep':
            self.try_step()

    def on_test(self, msg: TestInput) -> None:
        self.chunks[stamp_ns(msg.header.stamp)] = msg.samples
        self.last_seen['test_input'] = time.monotonic()
        self.silent_inputs.discard('test_input')
        if self.mode == 'lockstep':
            self.try_step()

    def _is_silent(self, name: str) -> bool:
        """Lockstep: has `name` been silent past its timeout while we wait for it?"""
        if name in self.silent_inputs:
            return True
        now = time.monotonic()
        seen = self.last_seen.get(name)
        limit = self.input_timeout if seen is not None else self.startup_timeout
        ref = max(seen or self.t_start, self.wait_since or now)
        if now - ref > limit:
            self.silent_inputs.add(name)
            self.get_logger().warning(f'{name} silent for {now - ref:.1f} s: '
                                      + ('safe stop (demand ramps to zero)' if name != 'test_input'
                                         else 'test input taken as 0 V'))
            return True
        return False

    # ------------------------------------------------------------ lockstep
    def try_step(self) -> None:
        lg, r = self.logic, self.rates
        while self.k in self.meas:
            t_ns = self.k * r.exchange
            if t_ns % r.tick == 0 and self.tick_open != t_ns:
                chunk = None
                if self.test_input:
                    chunk = self.chunks.get(t_ns)
                    if chunk is None and not self._is_silent('test_input'):
                        return self._waiting()
                active = lg.controller_for_tick(t_ns)
                demand, silent = None, False
                if lg.needs_demand(t_ns):
                    demand = self.demands[active].get(t_ns)
                    if demand is None:
                        if not self._is_silent(active):
                            return self._waiting()
                        silent = True
                if self.test_input:
                    self.chunks.pop(t_ns, None)
                    lg.put_test_chunk(chunk if chunk is not None else np.zeros(r.steps_per_tick))
                self.open_tick(t_ns, demand, silent)
            self.wait_since = None
            self.compute_interval()

    def _waiting(self) -> None:
        if self.wait_since is None:
            self.wait_since = time.monotonic()

    def open_tick(self, t_ns: int, demand, silent: bool) -> None:
        lg = self.logic
        value, who, fault = lg.begin_tick(t_ns, demand, silent)
        self.silent = lg.silent
        self.tick_open = t_ns
        for d in self.demands.values():
            for old in [t for t in d if t <= t_ns]:
                del d[old]
        m = AppliedDemand()
        m.header.stamp = stamp(t_ns)
        m.header.frame_id = self.frame
        m.tick = t_ns // self.rates.tick
        m.demand = value
        m.controller = who
        m.safe_stop = lg.silent
        m.fault = fault
        m.rejected = lg.demand_guard.rejected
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
        """Compute at once with the latest inputs (a late demand is applied from the next interval)."""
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
        if t_ns % r.tick == 0 and self.tick_open != t_ns:
            j0 = t_ns - t_ns % r.tick
            chunk = self.chunks.pop(j0, None)
            if self.test_input:
                lg.put_test_chunk(chunk if chunk is not None else np.zeros(r.steps_per_tick))
            for old in [t for t in self.chunks if t < t_ns]:
                del self.chunks[old]
            active = lg.controller_for_tick(t_ns)
            last = self.latest_demand.get(active)
            silent = active != lg.none and (last is None and t_ns > int(self.input_timeout * 1e9)
                                            or last is not None and t_ns - last[0] > self.input_timeout * 1e9)
            demand = last[1] if last is not None and lg.needs_demand(t_ns) else None
            if demand is None and not silent and lg.needs_demand(t_ns):
                demand = lg.applied       # not in yet: hold (applied when it comes)
            self.open_tick(t_ns, demand, silent)
            self.rt_used = last[0] if last is not None else -1
        else:
            active = lg.active
            last = self.latest_demand.get(active)
            if last is not None and last[0] > getattr(self, 'rt_used', -1) and not lg.silent:
                self.rt_used = last[0]
                lg.apply_late(last[1])
        self.compute_interval()


def main(args=None) -> int:
    return run_node(DriveNode, args,
                    spin=lambda node: spin_hot(node, node.hot, 0.2 if node.mode == 'realtime' else 0.02))


if __name__ == '__main__':
    raise SystemExit(main())
