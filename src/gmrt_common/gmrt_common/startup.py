"""A node executable's first lines: Ctrl-C while it is still loading ends it quietly.

A node spends seconds importing numpy, scipy, python-control and numba before
rclpy installs its signal handlers; a Ctrl-C in that window would end it with a
KeyboardInterrupt traceback. :func:`quiet_interrupt` (called first thing in a
node module) makes that one line and exit status 130, as a shell reports Ctrl-C.
Once the node runs, :func:`gmrt_common.ros_node.run_node` handles Ctrl-C and SIGTERM.
"""
from __future__ import annotations

import os
import sys

__all__ = ['quiet_interrupt']


def quiet_interrupt(name: str) -> None:
    """An uncaught KeyboardInterrupt (Ctrl-C before the node runs) prints one line and exits 130."""
    previous = sys.excepthook
    if getattr(previous, 'gmrt_node', None):
        return                        # the executable's own module installed it first

    def hook(kind, value, tb):
        if issubclass(kind, KeyboardInterrupt):
            print(f'[{name}] interrupted while starting' if name not in ('gmrt', 'ros2') else f'{name}: interrupted',
                  file=sys.stderr, flush=True)
            os._exit(130)
        previous(kind, value, tb)

    hook.gmrt_node = name
    sys.excepthook = hook
