"""The LQG controller node: the discrete LQG tracker of :mod:`gmrt_lqg.controller` in the graph.

    ros2 run gmrt_lqg lqg --ros-args --params-file config/azimuth.yaml

Same topics and tick logic as the position-loop node
(:mod:`gmrt_position_loop.controller_node`), at lqg.rate, and it also reads
drive/state (the estimator measures the card's lag state z, x9). It publishes
lqg/demand every tick; the drive uses it when its parameter `controller` is lqg.
"""
from __future__ import annotations

from gmrt_common.startup import quiet_interrupt

quiet_interrupt('lqg')   # Ctrl-C while the imports below load: one line, no traceback

from gmrt_common.graph import make_controller
from gmrt_common.ros_node import run_node, spin_hot
from gmrt_position_loop.controller_node import ControllerNode

__all__ = ['main']


def main(args=None) -> int:
    return run_node(lambda: ControllerNode('lqg', lambda p: make_controller('lqg', p), needs_drive_state=True),
                    args, spin=spin_hot)


if __name__ == '__main__':
    raise SystemExit(main())
