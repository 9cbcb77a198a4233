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
from gmrt_common.graph import InputGuard, offer
from gmrt_common.ros_node import (LOCKSTEP_QOS, LOCKSTEP_SUB_QOS, REALTIME_SUB_QOS, GraphNode, graph_rates_param, run_node, spin_hot,
                                  stamp, stamp_ns)
from gmrt_msgs.msg import Event, AppliedDemand, Demand, DriveState, Measurement, Reference, Status
from gmrt_msgs.srv import EndpointMatches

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
        self.make_status(Status, f'{name}/status', Event, EndpointMatches)
        self.enc: dict[int, tuple] = {}
        self.ref: dict[int, float] = {}
        self.applied: dict[int, tuple[str, float]] = {}
        self.dstate: dict[int, tuple[float, float]] = {}
        self.last = {'enc': (0.0, 0.0, 0.0), 'ref': 0.0, 'applied': None, 'dstate': (0.0, 0.0)}
        self.topic_of = {'enc': TOPICS['encoder'], 'ref': TOPICS['reference'], 'applied': TOPICS['applied'],
                         'dstate': TOPICS['drive_state']}
        #: how often each input's publisher publishes (ns): the span of its history
        self.spacing = {'enc': self.rates.tick, 'ref': self.rates.tick, 'applied': self.rates.tick,
                        'dstate': self.rates.state}
        self.next_tick = 0
        self.lost: tuple[int, int, set[str]] | None = None   # (first tick ns, ticks skipped, topics)
        self.t_start = time.monotonic()
        qos = LOCKSTEP_SUB_QOS if self.mode == 'lockstep' else REALTIME_SUB_QOS
        self.create_subscription(Measurement, TOPICS['encoder'], self.on_encoder, qos)
        self.create_subscription(Reference, TOPICS['reference'], self.on_reference, qos)
        self.create_subscription(AppliedDemand, TOPICS['applied'], self.on_applied, qos)
        if needs_drive_state:
            self.create_subscription(DriveState, TOPICS['drive_state'], self.on_dstate, qos)
        if self.mode == 'lockstep':
            self.create_timer(0.1, self.try_tick)

    # -------------------------------------------------------------- inputs
    def _store(self, buf: dict, t: int, value, ok: bool, guard, first: int) -> None:
        """Lockstep: a valid input joins its stamp-keyed buffer (stale, duplicate and bad ones are counted and
        dropped: they never displace the real one); real time: the latest valid value is used, a bad one held."""
        if self.mode == 'lockstep':
            if ok:
                offer(buf, t, value, guard, first)
        else:
            buf[t] = value

    def on_encoder(self, m: Measurement) -> None:
        t = stamp_ns(m.header.stamp)
        if t % self.period:
            return                       # a base tick that is not one of this controller's
        ok = self.enc_guard.check(m.encoder_angle) and self.tacho_guard.check(m.tacho_a)
        if ok:
            self.last['enc'] = (m.encoder_angle, m.tacho_a, m.current_a + m.current_b)
        self._store(self.enc, t, self.last['enc'], ok, self.enc_guard, self.next_tick * self.period)
        self.tick(t) if self.mode == 'realtime' else self.try_tick()

    def on_reference(self, m: Reference) -> None:
        t = stamp_ns(m.header.stamp)
        if t % self.period and self.mode == 'lockstep':
            return                       # a base tick that is not one of this controller's
        ok = self.ref_guard.check(m.position)
        if ok:
            self.last['ref'] = m.position
        self._store(self.ref, t, self.last['ref'], ok, self.ref_guard, self.next_tick * self.period)
        if self.mode == 'lockstep':
            self.try_tick()

    def on_applied(self, m: AppliedDemand) -> None:
        t = stamp_ns(m.header.stamp)
        if (t + self.rates.tick) % self.period and self.mode == 'lockstep':
            return                       # lockstep: only the tick before each of this controller's ticks counts
        ok = self.applied_guard.check(m.demand)
        if ok:
            self.last['applied'] = (m.controller, m.demand)
        self._store(self.applied, t, self.last['applied'], ok, self.applied_guard,
                    self.next_tick * self.period - self.rates.tick)
        if self.mode == 'lockstep':
            self.try_tick()

    def on_dstate(self, m: DriveState) -> None:
        t = stamp_ns(m.header.stamp)
        if t % self.period:
            return
        ok = self.z_guard.check(m.z, m.w)
        if ok:
            self.last['dstate'] = (m.z, m.w)
        self._store(self.dstate, t, self.last['dstate'], ok, self.z_guard, self.next_tick * self.period)
        if self.mode == 'lockstep':
            self.try_tick()

    def _ready(self, what: str, buf: dict, key: int) -> bool:
        """Lockstep: is the input stamped `key` in? A controller never substitutes a missing input (that
        would make the run depend on the machine's timing): it waits, and reports what it waits for; the
        drive meets a controller that stops answering with its safe stop."""
        if key in buf:
            return True
        self.wait_for(f'{self.topic_of[what]} at {key / 1e9:.4f} s')
        return False

    # ---------------------------------------------------------------- ticks
    def try_tick(self) -> None:
        while True:
            t = self.next_tick * self.period
            needs = [('enc', self.enc, t), ('ref', self.ref, t)]
            if t > 0:
                needs.append(('applied', self.applied, t - self.rates.tick))
            if self.needs_drive_state:
                needs.append(('dstate', self.dstate, t))
            lost = [what for what, buf, key in needs if key not in buf and buf
                    and max(buf) - key >= LOCKSTEP_QOS.depth * self.spacing[what]]
            if lost:
                self._skip_lost(t, lost)
                continue
            if not all(self._ready(what, buf, key) for what, buf, key in needs):
                return
            self.wait_for('')
            if self.lost is not None:
                self._report_lost(t)
            self.tick(t)

    def _skip_lost(self, t: int, lost: list[str]) -> None:
        """Lockstep: an input of tick t is gone for good - a message of its topic stamped at least
        LOCKSTEP_QOS.depth publication periods later is in, so its one publisher has published that many
        since and no longer holds it (KEEP_LAST history): it fell out while this node was stopped or
        starved. (A merely later message proves nothing: a reader matched late gets the history after
        live messages.) Waiting would stall this controller for ever; it skips the tick (its answer
        could only be stale: the drive has gone on without it, in its safe stop or with another
        controller)."""
        first, skipped, topics = self.lost or (t, 0, set())
        self.lost = (first, skipped + 1, topics | {self.topic_of[w] for w in lost})
        self.next_tick += 1
        keep = self.next_tick * self.period - self.rates.tick
        for buf in (self.enc, self.ref, self.applied, self.dstate):
            for old in [k for k in buf if k < keep]:
                del buf[old]

    def _report_lost(self, t: int) -> None:
        first, skipped, topics = self.lost
        self.lost = None
        self.emit('inputs_lost', 'fault', ', '.join(sorted(topics)),
                  f'{", ".join(sorted(topics))} lost from {first / 1e9:.3f} s (out of the publishers\' history of '
                  f'{LOCKSTEP_QOS.depth} messages while this node was stopped or starved): {skipped} ticks skipped, '
                  f'resumed at {t / 1e9:.3f} s', t)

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
