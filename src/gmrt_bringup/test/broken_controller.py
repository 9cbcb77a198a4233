"""A deliberately broken copy of examples/outside_controller/g2_controller.py, for `gmrt conform`'s tests.

    python broken_controller.py --fault FAULTS [--name mine] [--at S]

FAULTS, comma-separated:
  offgrid     every 7th tick it also publishes a demand stamped 7 ms after the tick
  nan         every 11th tick its answer is NaN
  nan-after   every answer from --at S (default 5) of sim time on is NaN (it answers every tick: never silent)
  early       every 13th tick it also publishes a demand for the next tick, before its encoder sample exists
  late-start  it sleeps 60 s before it starts
  die         it exits (os._exit(1)) at 5 s of sim time
  bogus-name  it fills every Demand's `controller` field with 'bogus' instead of its name
"""
import argparse
import importlib.util
import math
import os
import sys
import time
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parents[3] / 'examples' / 'outside_controller' / 'g2_controller.py'


def load_example():
    spec = importlib.util.spec_from_file_location('g2_controller', EXAMPLE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument('--fault', required=True)
    ap.add_argument('--name', default='mine')
    ap.add_argument('--at', type=float, default=5.0, help='nan-after: from this sim time (s) on')
    args, ros_args = ap.parse_known_args()
    faults = set(args.fault.split(','))
    if 'late-start' in faults:
        time.sleep(60.0)
    g2 = load_example()
    import rclpy

    class Broken(g2.G2Controller):
        def __init__(self, *a):
            super().__init__(*a)
            real = self.pub.publish

            def publish(d):
                t = d.header.stamp.sec * 1_000_000_000 + d.header.stamp.nanosec
                k = t // g2.T_NS
                if 'die' in faults and t >= 5_000_000_000:
                    os._exit(1)
                if 'bogus-name' in faults:
                    d.controller = 'bogus'
                if 'nan' in faults and k % 11 == 5:
                    d.demand = math.nan
                if 'nan-after' in faults and t >= round(args.at * 1e9):
                    d.demand = math.nan
                real(d)
                if 'early' in faults and k % 13 == 4:
                    ahead = type(d)()
                    ahead.header.stamp.sec, ahead.header.stamp.nanosec = divmod(t + g2.T_NS, 1_000_000_000)
                    ahead.demand, ahead.controller, ahead.tick = d.demand, d.controller, d.tick + 2
                    real(ahead)
                if 'offgrid' in faults and k % 7 == 3:
                    bad = type(d)()
                    bad.header.stamp.sec, bad.header.stamp.nanosec = divmod(t + 7_000_000, 1_000_000_000)
                    bad.demand, bad.controller, bad.tick = d.demand, d.controller, d.tick
                    real(bad)
            self.pub.publish = publish

    rclpy.init(args=ros_args)
    node = Broken(args.name, None)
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
