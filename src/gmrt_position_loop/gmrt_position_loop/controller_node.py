"""A controller node of the graph: the servo computer's position loop, or (gmrt_lqg) the LQG.

    ros2 run gmrt_position_loop position_loop --ros-args --params-file config/azimuth.yaml

Subscribes plant/encoder (gmrt_msgs/Measurement at the base ticks),
command/reference, drive/applied_demand and, for the LQG, drive/state (the
estimator reads the card's lag state z). Publishes <name>/demand
(gmrt_msgs/Demand) at its own tick rate (position loop: 1/position_loop.T =
10 Hz; LQG: lqg.rate) and <name>/status.

Every tick it computes a demand whether it drives the loop or not: when
drive/applied_demand says another controller drove the last tick, the
controller is first reset from that demand (``reset_from``), so a swap to it
is bumpless (:class:`gmrt_common.graph.ControllerHost`).

Lockstep: tick t is computed once the encoder sample and reference stamped t,
the applied demand of the previous base tick and (LQG) the drive state at t are
in. Real time: on the encoder sample, with the latest of the others.
"""
from __future__ import annotations

from gmrt_common.startup import quiet_interrupt

quiet_interrupt('position_loop')   # Ctrl-C while the imports below load: one line, no traceback

import math
import time

from gmrt_common.graph import TOPICS, ControllerHost, controller_meas, controller_period, demand_topic, seconds
from gmrt_common.graph import InputGuard
from gmrt_common.ros_node import (LOCKSTEP_QOS, REALTIME_SUB_QOS, GraphNode, graph_rates_param, run_node, spin_hot,
                                  stamp, stamp_ns)
from gmrt_msgs.msg import AppliedDemand, Demand, DriveState, Measurement, Reference, Status

__all__ = ['ControllerNode', 'main']


class ControllerNode(GraphNode):
    def __init__(self, name: str, factory, needs_drive_state: bool = False, **kwargs):
        super().__init__(name, **kwargs)
        self.rates, _ = graph_rates_param(self)
        self.p = self.axis   # the current-loop effects do not concern this node
        self.period = controller_period(self.p, name)
        self.cmd0 = self.node_param('initial_command', 0.0, 'steady demand of the initial state (tracking start)',
                                    'V', -100.0, 100.0)
        self.initial_reset = self.node_param('initial_reset', False,
                                             'preset the controller from initial_command at the first tick')
        self.host = ControllerHost(name, factory(self.p), self.p.position_loop.dac_range)
        self.needs_drive_state = needs_drive_state
        lim = self.p.limits
        span = max(abs(lim.travel_min), abs(lim.travel_max)) + 1.0
        tmax = 2.0 * self.p.motor.k_tacho * self.p.limits.speed_max
        self.enc_guard = InputGuard(TOPICS['encoder'], -span, span, 'rad')
        self.tacho_guard = InputGuard(TOPICS['encoder'] + ' tacho', -tmax, tmax, 'V')
        self.ref_guard = InputGuard(TOPICS['reference'], -span, span, 'rad')
        self.applied_guard = InputGuard(TOPICS['applied'], -1e3, 1e3, 'V')
        self.z_guard = InputGuard(TOPICS['drive_state'], -1e6, 1e6, 'V')
        self.input_guards = [self.enc_guard, self.tacho_guard, self.ref_guard, self.applied_guard, self.z_guard]
        self.pub = self.create_publisher(Demand, demand_topic(name), LOCKSTEP_QOS)
        self.make_status(Status, f'{name}/status')
        self.enc: dict[int, tuple] = {}
        self.ref: dict[int, float] = {}
        self.applied: dict[int, tuple[str, float]] = {}
        self.dstate: dict[int, tuple[float, float]] = {}
        self.last = {'enc': (0.0, 0.0, 0.0), 'ref': 0.0, 'applied': None, 'dstate': (0.0, 0.0)}
        self.last_seen: dict[str, float] = {}
        self.silent_inputs: set[str] = set()
        self.next_tick = 0
        self.t_start = time.monotonic()
        qos = LOCKSTEP_QOS if self.mode == 'lockstep' else REALTIME_SUB_QOS
        self.create_subscription(Measurement, TOPICS['encoder'], self.on_encoder, qos)
        self.create_subscription(Reference, TOPICS['reference'], self.on_reference, qos)
        self.create_subscription(AppliedDemand, TOPICS['applied'], self.on_applied, qos)
        if needs_drive_state:
            self.create_subscription(DriveState, TOPICS['drive_state'], self.on_dstate, qos)
        if self.mode == 'lockstep':
            self.create_timer(0.1, self.try_tick)

    # -------------------------------------------------------------- inputs
    def _seen(self, what: str) -> None:
        self.last_seen[what] = time.monotonic()
        self.silent_inputs.discard(what)

    def on_encoder(self, m: Measurement) -> None:
        t = stamp_ns(m.header.stamp)
        if t % self.period:
            return
        self._seen('enc')
        if self.enc_guard.check(m.encoder_angle) and self.tacho_guard.check(m.tacho_a):
            self.last['enc'] = (m.encoder_angle, m.tacho_a, m.current_a + m.current_b)
        self.enc[t] = self.last['enc']
        self.tick(t) if self.mode == 'realtime' else self.try_tick()

    def on_reference(self, m: Reference) -> None:
        t = stamp_ns(m.header.stamp)
        self._seen('ref')
        if self.ref_guard.check(m.position):
            self.last['ref'] = m.position
        self.ref[t] = self.last['ref']
        if self.mode == 'lockstep':
            self.try_tick()

    def on_applied(self, m: AppliedDemand) -> None:
        t = stamp_ns(m.header.stamp)
        self._seen('applied')
        if self.applied_guard.check(m.demand):
            self.last['applied'] = (m.controller, m.demand)
        self.applied[t] = self.last['applied']
        if self.mode == 'lockstep':
            self.try_tick()

    def on_dstate(self, m: DriveState) -> None:
        t = stamp_ns(m.header.stamp)
        if t % self.period:
            return
        self._seen('dstate')
        if self.z_guard.check(m.z, m.w):
            self.last['dstate'] = (m.z, m.w)
        self.dstate[t] = self.last['dstate']
        if self.mode == 'lockstep':
            self.try_tick()

    def _ready(self, what: str, buf: dict, key: int) -> bool:
        if key in buf:
            return True
        if what in self.silent_inputs:
            return True
        now = time.monotonic()
        seen = self.last_seen.get(what)
        limit = self.input_timeout if seen is not None else self.startup_timeout
        if now - (seen or self.t_start) > limit:
            self.silent_inputs.add(what)
            self.get_logger().warning(f'{what} silent: holding its last value')
            return True
        return False

    # ---------------------------------------------------------------- ticks
    def try_tick(self) -> None:
        while True:
            t = self.next_tick * self.period
            if t not in self.enc:
                return
            prev = t - self.rates.tick
            if not self._ready('ref', self.ref, t):
                return
            if t > 0 and not self._ready('applied', self.applied, prev):
                return
            if self.needs_drive_state and not self._ready('dstate', self.dstate, t):
                return
            self.tick(t)

    def tick(self, t: int) -> None:
        enc = self.enc.pop(t, self.last['enc'])
        ref = self.ref.pop(t, self.last['ref'])
        if self.mode == 'lockstep':
            applied = self.applied.pop(t - self.rates.tick, self.last['applied']) if t > 0 else None
        else:
            applied = self.last['applied']
        z, w = self.dstate.pop(t, self.last['dstate']) if self.needs_drive_state else (math.nan, math.nan)
        for buf in (self.enc, self.ref, self.applied, self.dstate):
            for old in [k for k in buf if k < t - self.rates.tick]:
                del buf[old]
        meas = controller_meas(enc[0], enc[1], enc[2], z, w)
        ts = seconds(t)
        if t == 0 and self.initial_reset:
            self.host.initialise(ts, ref, meas, self.cmd0)
        u = self.host.tick(ts, ref, meas, applied)
        m = Demand()
        m.header.stamp = stamp(t)
        m.header.frame_id = self.axis.axis
        m.tick = t // self.rates.tick
        m.demand = u
        m.controller = self.host.name
        m.active = self.host.active
        self.pub.publish(m)
        self.cycles += 1
        self.next_tick = t // self.period + 1
        self.publish_status(t)


def main(args=None) -> int:
    from gmrt_common.graph import make_controller
    return run_node(lambda: ControllerNode('position_loop', lambda p: make_controller('position_loop', p)), args,
                    spin=spin_hot)


if __name__ == '__main__':
    raise SystemExit(main())
