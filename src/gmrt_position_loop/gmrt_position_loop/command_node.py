"""The command source node: the pointing reference and the velocity-loop test input.

    ros2 run gmrt_position_loop command_source --ros-args --params-file config/azimuth.yaml \
        -p reference:='{kind: ramp}' -p test_input:='{kind: log_sweep, amplitude: 1.0, f0: 0.1, fT: 10.0, T: 100.0}'

Publishes command/reference (gmrt_msgs/Reference, the reference theta_ref (rad)
at every base controller tick) and command/test_input (gmrt_msgs/TestInput, one
chunk of samples at sim.h per base tick: step, ramp, sidereal track, velocity
step, log sine sweep (eq 2.21-2.22), single sines, PRBS; see
:func:`gmrt_position_loop.commands.from_spec`). Open-loop: it publishes
`lookahead` seconds ahead of the sim time (from /clock and, in lockstep, from the
transient-local plant/encoder samples, which a late reader gets too), so it never holds the lockstep up.
"""
from __future__ import annotations

from gmrt_common.startup import quiet_interrupt

quiet_interrupt('command_source')   # Ctrl-C while the imports below load: one line, no traceback

import yaml

from gmrt_common import yamlio
from rosgraph_msgs.msg import Clock

from gmrt_common.graph import TOPICS, reference_at, test_chunk
from gmrt_common.ros_node import (CLOCK_SUB_QOS, LOCKSTEP_QOS, LOCKSTEP_SUB_QOS, ConfigError, GraphNode, float_array, graph_rates_param,
                                  run_node, spin_hot, stamp, stamp_ns)
from gmrt_msgs.msg import Event, Measurement, Reference, Status, TestInput
from gmrt_msgs.srv import EndpointMatches
from gmrt_position_loop.commands import from_spec

__all__ = ['CommandNode', 'main']


def _spec(node: GraphNode, name: str, doc: str):
    text = node.node_param(name, '{kind: zero}', doc)
    try:
        spec = yamlio.safe_load(text) if text.strip() else None
        return from_spec(spec), spec
    except (ValueError, yaml.YAMLError) as exc:
        raise ConfigError(f"parameter '{name}': {exc}") from None


class CommandNode(GraphNode):
    def __init__(self, **kwargs):
        super().__init__('command_source', **kwargs)
        self.rates, _ = graph_rates_param(self)
        self.ref_src, _ = _spec(self, 'reference', 'pointing reference, a command spec (YAML mapping, rad)')
        self.test_src, _ = _spec(self, 'test_input', 'velocity-loop test input, a command spec (YAML mapping, V)')
        self.lookahead = self.node_param('lookahead', 1.0, 'publish this far ahead of /clock', 's', 0.0, 60.0)
        self.duration = self.node_param('duration', 0.0, 'last tick before this sim time (0: run on)', 's', 0.0, 1e9)
        self.pub_ref = self.create_publisher(Reference, TOPICS['reference'], LOCKSTEP_QOS)
        self.pub_test = self.create_publisher(TestInput, TOPICS['test_input'], LOCKSTEP_QOS)
        self.make_status(Status, TOPICS['command_status'], Event, EndpointMatches)
        self.next = 0
        self.create_subscription(Clock, '/clock', self.on_clock, CLOCK_SUB_QOS)
        if self.mode == 'lockstep':
            # /clock is volatile: ticks published before this reader matched are lost, and a plant waiting
            # for a chunk publishes no more of them; the encoder samples (transient-local) reach a late
            # reader too, so the lockstep graph never waits on a clock tick that this node missed
            self.create_subscription(Measurement, TOPICS['encoder'], self.on_encoder, LOCKSTEP_SUB_QOS)
        self.publish_until(0)

    def on_clock(self, msg: Clock) -> None:
        self.publish_until(stamp_ns(msg.clock))

    def on_encoder(self, msg: Measurement) -> None:
        self.publish_until(stamp_ns(msg.header.stamp))

    def publish_until(self, now_ns: int) -> None:
        r = self.rates
        end = now_ns + int(self.lookahead * 1e9)
        stop = int(round(self.duration * 1e9)) if self.duration > 0 else None
        while self.next * r.tick <= end and (stop is None or self.next * r.tick < stop):
            t = self.next * r.tick
            ref = Reference()
            ref.header.stamp = stamp(t)
            ref.header.frame_id = self.axis.axis
            ref.tick = self.next
            ref.position = reference_at(self.ref_src, t)
            self.pub_ref.publish(ref)
            ti = TestInput()
            ti.header.stamp = ref.header.stamp
            ti.header.frame_id = self.axis.axis
            ti.tick = self.next
            ti.dt = self.axis.sim.h
            ti.samples = float_array(test_chunk(self.test_src, t, r.h, r.steps_per_tick))
            self.pub_test.publish(ti)
            self.next += 1
            self.cycles += 1
        self.publish_status(now_ns)


def main(args=None) -> int:
    return run_node(CommandNode, args, spin=spin_hot)


if __name__ == '__main__':
    raise SystemExit(main())
