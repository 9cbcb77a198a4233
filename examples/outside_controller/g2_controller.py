#!/usr/bin/env python3
"""The seed's classical position loop G2 (eq 2.12-2.13, Table 2.1) as an outside controller: a small
rclpy node that speaks the graph's topic contract (docs/node_graph.md) and imports nothing of the
project but its message types (gmrt_msgs).

    python3 g2_controller.py [--name mine] [--initial-command V]

Every tick of its period T (100 ms) it waits for the three inputs of that tick - the encoder sample
stamped t (plant/encoder), the reference stamped t (command/reference) and the demand the drive applied
on the previous base tick (drive/applied_demand, stamped t - base tick) - then publishes
<name>/demand stamped t:

    e = degrees(theta_ref - theta_enc) x 1024          (scaled degrees)
    c = G2(e), bilinear at T                           (DAC counts)
    V = round(c) clamped to -2048..2047, x 10/2048     (V at the DAC output)

While another controller (or the drive's safe stop) drives the loop, G2 is reset so that its next
output is the applied demand (bumpless transfer, in and out, and after a reset of the safe stop).
Inputs that are not finite or not on its grid are ignored: a valid message of a tick is never
displaced by a bad one. ROS_DOMAIN_ID selects the graph (gmrt up prints it).
"""
from __future__ import annotations

import argparse
import math
import sys

import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from scipy.signal import bilinear

from gmrt_msgs.msg import AppliedDemand, Demand, Measurement, Reference

# Table 2.1 and section 2.2.1 of the seed
G21, T21, T22, T23 = 0.12, 4.2, 0.0, 0.4          # DAC count/(deg s), s, s, s
T = 0.1                                            # s: the servo computer's period
ERROR_SCALE = 1024.0                               # 1/deg
DAC_BITS, DAC_RANGE = 12, 10.0                     # bit, V

#: the graph's lockstep topics: publish reliable, transient-local, keep-last 100; read keep-all
PUB_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
SUB_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
T_NS = round(T * 1e9)


def ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class G2:
    """G21 (T21 s + 1)(T22 s + 1) / (s (T23 s + 1)), bilinear at T, direct form II transposed."""

    def __init__(self):
        num = [G21 * T21 * T22, G21 * (T21 + T22), G21]
        while num and num[0] == 0.0:
            num = num[1:]
        b, a = bilinear(num, [T23, 1.0, 0.0], fs=1.0 / T)
        self.b, self.a = [float(x / a[0]) for x in b], [float(x / a[0]) for x in a]
        self.s = [0.0] * (len(self.a) - 1)

    def reset(self, output: float, error: float) -> None:
        """The next output is `output` (counts) for input `error`, the integrator carrying it."""
        b, a = self.b, self.a
        self.s = [0.0] * len(self.s)
        if len(self.s) >= 2:
            self.s[1] = b[2] * error - a[2] * output
        self.s[0] = output - b[0] * error

    def step(self, e: float) -> float:
        b, a, s = self.b, self.a, self.s
        y = b[0] * e + s[0]
        for i in range(len(s) - 1):
            s[i] = b[i + 1] * e - a[i + 1] * y + s[i + 1]
        s[-1] = b[-1] * e - a[-1] * y
        return y


def dac(code: float) -> float:
    half = float(1 << (DAC_BITS - 1))
    return min(max(round(code), -half), half - 1.0) * DAC_RANGE / half


class G2Controller(Node):
    def __init__(self, name: str, initial_command: float | None):
        super().__init__(name)
        self.name_ = name
        self.g2 = G2()
        self.initial_command = initial_command
        self.base_ns: int | None = None        # the base tick, learnt from command/reference (stamp / tick)
        self.enc: dict[int, float] = {}
        self.ref: dict[int, float] = {}
        self.applied: dict[int, tuple[str, float]] = {}
        self.next_t = 0
        self.pub = self.create_publisher(Demand, f'{name}/demand', PUB_QOS)
        self.create_subscription(Measurement, 'plant/encoder', self.on_encoder, SUB_QOS)
        self.create_subscription(Reference, 'command/reference', self.on_reference, SUB_QOS)
        self.create_subscription(AppliedDemand, 'drive/applied_demand', self.on_applied, SUB_QOS)

    # inputs: the first finite message of a stamp stands; past stamps and off-grid ones are ignored
    def _keep(self, buf: dict, t: int, value, *check: float) -> None:
        if t >= self.next_t - (self.base_ns or 0) and t not in buf and all(math.isfinite(v) for v in check):
            buf[t] = value

    def on_encoder(self, m: Measurement) -> None:
        t = ns(m.header.stamp)
        if t % T_NS == 0:
            self._keep(self.enc, t, m.encoder_angle, m.encoder_angle)
            self.try_tick()

    def on_reference(self, m: Reference) -> None:
        t = ns(m.header.stamp)
        if self.base_ns is None and m.tick > 0:
            self.base_ns = t // m.tick
        if t % T_NS == 0:
            self._keep(self.ref, t, m.position, m.position)
            self.try_tick()

    def on_applied(self, m: AppliedDemand) -> None:
        t = ns(m.header.stamp)
        self._keep(self.applied, t, (m.controller, m.demand), m.demand)
        self.try_tick()

    def try_tick(self) -> None:
        while self.base_ns is not None:
            t = self.next_t
            prev = t - self.base_ns
            if t not in self.enc or t not in self.ref or (t > 0 and prev not in self.applied):
                return
            enc, ref = self.enc.pop(t), self.ref.pop(t)
            e = math.degrees(ref - enc) * ERROR_SCALE
            who, last = self.applied.pop(prev) if t > 0 else (None, self.initial_command)
            active = who == self.name_
            if t > 0 and not active or t == 0 and last is not None:
                # another controller (or the safe stop) drove the last tick: take over from its demand
                self.g2.reset(output=last * (1 << (DAC_BITS - 1)) / DAC_RANGE, error=e)
            u = dac(self.g2.step(e))
            d = Demand()
            d.header.stamp.sec, d.header.stamp.nanosec = divmod(t, 1_000_000_000)
            d.tick = t // self.base_ns
            d.demand = u
            d.controller = self.name_
            d.active = active
            self.pub.publish(d)
            self.next_t = t + T_NS
            for buf in (self.enc, self.ref, self.applied):
                for old in [k for k in buf if k < t]:
                    del buf[old]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--name', default='mine', help='controller name: it publishes <name>/demand (default mine)')
    ap.add_argument('--initial-command', type=float, default=None, metavar='V',
                    help='steady start (scenario initial: tracking): the demand that holds the motion, as the '
                         "drive's initial_command (default: start from rest)")
    args, ros_args = ap.parse_known_args(argv)
    rclpy.init(args=ros_args)
    node = G2Controller(args.name, args.initial_command)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
