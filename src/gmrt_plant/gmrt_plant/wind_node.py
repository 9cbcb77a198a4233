"""The wind node: Davenport-spectrum gust torque on the dish (:mod:`gmrt_plant.wind`).

    ros2 run gmrt_plant wind --ros-args --params-file config/azimuth.yaml -p mean_speed:=10.0

Publishes wind/torque (gmrt_msgs/WindTorque) at wind_rate, each sample held for
1/wind_rate; deterministic from `seed`. Open-loop: it publishes `lookahead`
seconds ahead of the sim time (/clock and, in lockstep, plant/encoder).
"""
from __future__ import annotations

from gmrt_common.startup import quiet_interrupt

quiet_interrupt('wind')   # Ctrl-C while the imports below load: one line, no traceback

from rosgraph_msgs.msg import Clock

from gmrt_common.graph import TOPICS, seconds
from gmrt_common.ros_node import (CLOCK_SUB_QOS, LOCKSTEP_QOS, LOCKSTEP_SUB_QOS, GraphNode, graph_rates_param, run_node, spin_hot, stamp,
                                  stamp_ns)
from gmrt_msgs.msg import Event, Measurement, Status, WindTorque
from gmrt_msgs.srv import EndpointMatches
from gmrt_plant.wind import WindCore

__all__ = ['WindNode', 'main']


class WindNode(GraphNode):
    def __init__(self, **kwargs):
        super().__init__('wind', **kwargs)
        self.rates, _ = graph_rates_param(self)
        v = self.node_param('mean_speed', 10.0, 'mean wind speed at the dish', 'm/s', 0.0, 100.0)
        ti = self.node_param('turbulence', 0.15, 'turbulence intensity sigma_v / V_mean', '1', 0.0, 2.0)
        k = self.node_param('torque_coefficient', 1000.0, 'torque = k (V + v)|V + v| about the axis '
                            '(assumption; fit it to the antenna)', 'N m/(m/s)^2', -1e7, 1e7)
        seed = self.node_param('seed', 1, 'gust generator seed', '1', 0, 2**31 - 1)
        self.lookahead = self.node_param('lookahead', 1.0, 'publish this far ahead of /clock', 's', 0.0, 60.0)
        self.duration = self.node_param('duration', 0.0, 'last sample before this sim time (0: run on)', 's', 0.0,
                                        1e9)
        self.core = WindCore(v, ti, k, seed, seconds(self.rates.wind))
        self.pub = self.create_publisher(WindTorque, TOPICS['wind'], LOCKSTEP_QOS)
        self.make_status(Status, TOPICS['wind_status'], Event, EndpointMatches)
        self.create_subscription(Clock, '/clock', lambda m: self.publish_until(stamp_ns(m.clock)), CLOCK_SUB_QOS)
        if self.mode == 'lockstep':      # as the command source: a late reader of /clock misses ticks
            self.create_subscription(Measurement, TOPICS['encoder'],
                                     lambda m: self.publish_until(stamp_ns(m.header.stamp)), LOCKSTEP_SUB_QOS)
        self.publish_until(0)

    def publish_until(self, now_ns: int) -> None:
        r = self.rates
        end = now_ns + int(self.lookahead * 1e9)
        stop = int(round(self.duration * 1e9)) if self.duration > 0 else None
        while self.core.index * r.wind <= end and (stop is None or self.core.index * r.wind < stop):
            i = self.core.index
            torque, speed = self.core.sample()
            m = WindTorque()
            m.header.stamp = stamp(i * r.wind)
            m.header.frame_id = self.axis.axis
            m.index = i
            m.duration = seconds(r.wind)
            m.torque = torque
            m.speed = speed
            self.pub.publish(m)
            self.cycles += 1
        self.publish_status(now_ns)


def main(args=None) -> int:
    return run_node(WindNode, args, spin=spin_hot)


if __name__ == '__main__':
    raise SystemExit(main())
