"""`gmrt rates [--duration S] [--depth N] [--json]`: each topic's rate in sim time, seen from outside.

An ordinary rclpy subscriber (single-threaded executor, reliable, KEEP_LAST
`depth`) to every topic of a running graph, as an outside tool would be. For a
topic whose messages carry a header the rate is (n - 1) / (last stamp - first
stamp) over the window, and the messages missing from the stamp grid are
counted as dropped; other topics (``/clock``) are timed by their own sim time.
Topics that are published in bursts ahead of ``/clock`` (command source, wind)
are timed by their stamps all the same, so every figure is in sim time.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time

from gmrt_bringup.bag import msg_class

__all__ = ['TopicRate', 'measure_rates', 'main']

_SKIP = ('/rosout', '/parameter_events')


@dataclasses.dataclass
class TopicRate:
    """What one subscriber saw of a topic: count, sim-time span (s), rate (Hz), dropped messages.

    The publisher's grid is the greatest common divisor of the gaps between the stamps received
    (integer ns), over the whole window: a subscriber that falls behind and sees only every second
    message for a while still counts those as dropped (a running minimum of the gaps counted none
    until it saw one single-period gap).
    """

    topic: str
    msgtype: str
    received: int = 0
    _gaps: dict = dataclasses.field(default_factory=dict)     # gap (ns) -> how often
    _first_ns: int | None = None                              # earliest and latest stamps (ns)
    _last_ns: int | None = None

    @property
    def first(self) -> float | None:
        """The earliest stamp received (s)."""
        return None if self._first_ns is None else self._first_ns * 1e-9

    @property
    def last(self) -> float | None:
        """The latest stamp received (s)."""
        return None if self._last_ns is None else self._last_ns * 1e-9

    @property
    def rate_hz(self) -> float:
        if self.received < 2 or self._last_ns <= self._first_ns:
            return float('nan')
        return (self.received - 1) / (self.last - self.first)

    @property
    def period_ns(self) -> int:
        """The stamp grid's period (ns); 0 before two stamps came."""
        return math.gcd(*self._gaps) if self._gaps else 0

    @property
    def dropped(self) -> int:
        """Messages missing from the stamp grid between the first and the last one received.

        Stamps off any grid (their gaps' divisor under a quarter of the smallest gap) are counted
        against the smallest gap, rounded."""
        p, m = self.period_ns, min(self._gaps, default=0)
        if not p:
            return 0
        if 4 * p < m:
            return sum(max(0, round(g / m) - 1) * n for g, n in self._gaps.items())
        return sum((g // p - 1) * n for g, n in self._gaps.items())

    def add(self, t: float, t_ns: int | None = None) -> None:
        """One message stamped `t` s (`t_ns`: the same stamp exactly, in ns)."""
        t_ns = int(round(t * 1e9)) if t_ns is None else int(t_ns)
        if self._last_ns is not None and t_ns > self._last_ns:
            gap = t_ns - self._last_ns
            self._gaps[gap] = self._gaps.get(gap, 0) + 1
        if self._last_ns is None or t_ns > self._last_ns:
            self._last_ns = t_ns
        if self._first_ns is None or t_ns < self._first_ns:
            self._first_ns = t_ns
        self.received += 1

    def as_dict(self) -> dict:
        return {'topic': self.topic, 'type': self.msgtype, 'received': self.received,
                'rate_hz': self.rate_hz, 'dropped': self.dropped,
                'span_s': (self.last - self.first) if self.received > 1 else 0.0}


def measure_rates(duration: float = 10.0, depth: int = 100, wait: float = 30.0,
                  topics: list[str] | None = None) -> dict[str, TopicRate]:
    """Subscribe to every topic seen within `wait` wall seconds and count for `duration` wall seconds."""
    import rclpy
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=int(depth), reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
    rclpy.init()
    node = rclpy.create_node('gmrt_rates')
    seen: dict[str, TopicRate] = {}
    try:
        t0 = time.monotonic()
        names: dict = {}
        stable_since = t0
        while time.monotonic() - t0 < wait:     # until the topic set has not changed for 2 s
            rclpy.spin_once(node, timeout_sec=0.2)
            now = {n: t for n, t in node.get_topic_names_and_types() if n not in _SKIP}
            if set(now) != set(names):
                names, stable_since = now, time.monotonic()
            if names and (topics is None or all(('/' + x.lstrip('/')) in names for x in topics)) \
                    and time.monotonic() - stable_since >= 2.0:
                break
        if not names:
            raise RuntimeError(f'no topics seen within {wait:g} s: is a graph running (gmrt up ...)?')
        want = None if topics is None else {x.lstrip('/') for x in topics}

        def subscribe_new() -> None:
            for name, types in sorted(node.get_topic_names_and_types()):
                if name in _SKIP or name in seen or (want is not None and name.lstrip('/') not in want):
                    continue
                try:
                    cls = msg_class(types[0])
                except (ImportError, AttributeError, ValueError):
                    continue
                rec = seen[name] = TopicRate(name, types[0])

                def cb(msg, rec=rec):
                    st = msg.header.stamp if hasattr(msg, 'header') else getattr(msg, 'clock', None)
                    if st is not None:
                        rec.add(st.sec + st.nanosec * 1e-9, st.sec * 1_000_000_000 + st.nanosec)
                node.create_subscription(cls, name, cb, qos)

        t1 = last_look = time.monotonic()
        subscribe_new()
        while time.monotonic() - t1 < duration:
            rclpy.spin_once(node, timeout_sec=0.05)
            if time.monotonic() - last_look > 0.5:      # discovery can take seconds on a loaded machine
                subscribe_new()
                last_look = time.monotonic()
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return seen


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='gmrt rates', description=__doc__.split('\n\n')[0])
    ap.add_argument('--duration', type=float, default=10.0, help='wall seconds to listen (default 10)')
    ap.add_argument('--depth', type=int, default=100, help='subscriber history depth (default 100)')
    ap.add_argument('--wait', type=float, default=30.0, help='wall seconds to wait for the graph (default 30)')
    ap.add_argument('--json', action='store_true', help='print JSON')
    ap.add_argument('topics', nargs='*', help='only these topics (default: all)')
    a = ap.parse_args(argv)
    from gmrt_common.cli_numbers import number
    number('--duration', a.duration, gt=0, le=86400, unit='s', note='wall seconds to listen')
    number('--depth', a.depth, ge=1, le=100000, integer=True, note='messages kept per topic')
    number('--wait', a.wait, ge=0, le=86400, unit='s', note='wall seconds to wait for the graph')
    try:
        seen = measure_rates(a.duration, a.depth, a.wait, a.topics or None)
    except RuntimeError as exc:
        print(f'gmrt rates: {exc}', file=sys.stderr)
        return 1
    if a.json:
        print(json.dumps([r.as_dict() for r in seen.values()], indent=2))
        return 0
    print(f'{"topic":30s} {"type":34s} {"rate (Hz, sim)":>14s} {"received":>9s} {"dropped":>8s}')
    for r in seen.values():
        print(f'{r.topic:30s} {r.msgtype:34s} {r.rate_hz:14.2f} {r.received:9d} {r.dropped:8d}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
