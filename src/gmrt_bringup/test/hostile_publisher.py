"""A hostile publisher beside a graph (issue 10 item 3): floods the graph's input topics with messages
every node must reject - NaN, Inf, 1e300, wrong array lengths, a wrong dt, stamps that do not match their
step, stale and future stamps, off-grid demand stamps, a wrong `controller` field - and counts them.

It follows the plant's encoder samples to know the sim time, so that its stale and future stamps are
never the tick the graph is at, however far this publisher falls behind (a message with a valid stamp
and a valid value is indistinguishable from the real publisher's, and is not part of the flood).

    python hostile_publisher.py RATE COUNT_FILE     (ROS_DOMAIN_ID names the graph's domain)

Publishes about RATE messages/s in all until SIGINT/SIGTERM, then writes {topic: sent} to COUNT_FILE.
"""
import itertools
import math
import signal
import sys
import time

import rclpy
from rclpy.node import Node

from gmrt_common.ros_node import LOCKSTEP_QOS, stamp, stamp_ns
from gmrt_msgs.msg import Demand, DriveCurrent, Measurement, WindTorque

H_NS = 500_000            # sim.h (0.5 ms)
EXCHANGE_NS = 5_000_000   # exchange period (5 ms)
N_SUB = EXCHANGE_NS // H_NS
WIND_NS = 50_000_000      # wind sample period (20 Hz)
BAD = (math.nan, math.inf, -math.inf, 1e300)


def main() -> int:
    rate, count_file = float(sys.argv[1]), sys.argv[2]
    rclpy.init()
    node = Node('hostile')
    pubs = {'drive/current': node.create_publisher(DriveCurrent, 'drive/current', LOCKSTEP_QOS),
            'plant/measurement': node.create_publisher(Measurement, 'plant/measurement', LOCKSTEP_QOS),
            'position_loop/demand': node.create_publisher(Demand, 'position_loop/demand', LOCKSTEP_QOS),
            'wind/torque': node.create_publisher(WindTorque, 'wind/torque', LOCKSTEP_QOS)}
    sent = {t: 0 for t in pubs}
    now = [0]                                   # sim time (ns) of the newest encoder sample

    def on_encoder(m):
        now[0] = max(now[0], stamp_ns(m.header.stamp))
    node.create_subscription(Measurement, 'plant/encoder', on_encoder, LOCKSTEP_QOS)
    stop = [False]

    def on_signal(*_):
        stop[0] = True
    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)

    def away(i: int) -> int:
        """A stamp on the exchange grid one second before the graph's present tick (as this publisher last
        saw it: the graph can only be further on) or 100 s after it (further than this publisher can lag
        behind; in the run's first two seconds always after: a stamp clamped to 0 could be the present one)."""
        ahead = i % 2 or now[0] < 2_000_000_000
        return (now[0] + (100_000_000_000 if ahead else -1_000_000_000)) // EXCHANGE_NS * EXCHANGE_NS

    def current(i):
        m = DriveCurrent()
        k = now[0] // EXCHANGE_NS
        kind = i % 5
        if kind == 0:                              # non-finite or absurd samples at the present step
            m.step, m.current = k, [BAD[i % 4]] * N_SUB
        elif kind == 1:                            # wrong array length
            m.step, m.current = k, [0.0] * (N_SUB + 1 + i % 7)
        elif kind == 2:                            # wrong dt
            m.step, m.current = k, [0.0] * N_SUB
        elif kind == 3:                            # stamp not step x exchange period
            m.step, m.current = k, [0.0] * N_SUB
        else:                                      # stale or future step, a plausible waveform
            m.step, m.current = away(i) // EXCHANGE_NS, [1.0] * N_SUB
        m.dt = 1e-3 if kind == 2 else H_NS / 1e9
        m.header.stamp = stamp(m.step * EXCHANGE_NS + (1_000_000 if kind == 3 else 0))
        return m

    def measurement(i):
        m = Measurement()
        k = now[0] // EXCHANGE_NS
        kind = i % 3
        m.step = k if kind < 2 else away(i) // EXCHANGE_NS
        m.tacho_a = BAD[i % 4] if kind == 0 else 1.0
        m.encoder_angle = BAD[i % 4]
        m.header.stamp = stamp(m.step * EXCHANGE_NS + (2_000_000 if kind == 1 else 0))
        return m

    def demand(i):
        m = Demand()
        kind = i % 4
        t = now[0]
        m.controller = 'bogus' if kind == 0 else 'position_loop'
        if kind == 0:                              # the present tick, someone else's name
            m.demand = 1.0
        elif kind == 1:                            # off grid
            t, m.demand = t + 7_000_000, 1.0
        else:                                      # stale or early, bad or plausible values
            t, m.demand = away(i) // 100_000_000 * 100_000_000, (BAD[i % 4] if kind == 2 else 2.0)
        m.header.stamp = stamp(t)
        m.tick = t // 50_000_000
        return m

    def wind(i):
        m = WindTorque()
        kind = i % 2
        idx = now[0] // WIND_NS
        m.index = idx + 1 if kind == 0 else idx + 100_000           # a bad torque, or far in the future
        m.torque = BAD[i % 4] if kind == 0 else 10.0
        m.duration = WIND_NS / 1e9
        m.speed = 10.0
        m.header.stamp = stamp(m.index * WIND_NS)
        return m

    makers = {'drive/current': current, 'plant/measurement': measurement, 'position_loop/demand': demand,
              'wind/torque': wind}
    period = 1.0 / rate
    t_next = time.monotonic()
    for i in itertools.count():
        if stop[0]:
            break
        rclpy.spin_once(node, timeout_sec=0)
        topic = list(pubs)[i % len(pubs)]
        pubs[topic].publish(makers[topic](i // len(pubs)))
        sent[topic] += 1
        t_next += period
        delay = t_next - time.monotonic()
        if delay > 0:
            time.sleep(delay)
    with open(count_file, 'w') as f:
        f.write(repr(sent))
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
