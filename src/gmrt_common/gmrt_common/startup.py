"""A node executable's first lines: Ctrl-C and SIGTERM end it quietly, and are never lost.

A node spends seconds importing numpy, scipy, python-control and numba before
rclpy installs its signal handlers. A Ctrl-C in that window ended it with a
KeyboardInterrupt traceback, and on a loaded machine one was, rarely, lost
altogether: the node went on to start and spin (the test suite's SIGINT 0.2 s
into the imports). Asynchronous handlers chained between Python, rclpy and the
native libraries leave such windows.

:func:`quiet_interrupt`, called first thing in a node module, therefore blocks
SIGINT and SIGTERM in the main thread (and so in every thread started after it)
and takes them synchronously in a thread of its own (``sigwait``):

- before the node is up (:func:`mark_started` not yet called): one line,
  ``[node] interrupted while starting``, exit status 130 (SIGINT), or the
  default end by SIGTERM (status -15);
- once it is up: a KeyboardInterrupt in the main thread (``interrupt_main``) and
  the ROS context shut down (which wakes a waiting executor), so the node's spin
  ends and :func:`gmrt_common.ros_node.run_node` exits 0;
- a second signal while it stops: exit 130 at once.

Only the executable itself is guarded (``sys.argv[0]`` is the node's name): a
process that imports a node module (a test, the `gmrt` command) keeps its own
signal handling.
"""
from __future__ import annotations

import _thread
import os
import signal
import sys
import threading

__all__ = ['mark_started', 'quiet_interrupt', 'stop_requested']

_STOP = (signal.SIGINT, signal.SIGTERM)
_state = {'signum': None, 'started': False, 'name': 'node'}


def stop_requested() -> int | None:
    """The signal (SIGINT, SIGTERM) that asked this node to stop, if one came; None otherwise."""
    return _state['signum']


def mark_started() -> None:
    """rclpy is initialised: from now on a stop signal ends the node's spin (exit 0)."""
    _state['started'] = True


def _take_signals() -> None:
    name = _state['name']
    signum = signal.sigwait(_STOP)
    _state['signum'] = signum
    if not _state['started']:
        if signum == signal.SIGINT:
            print(f'[{name}] interrupted while starting', file=sys.stderr, flush=True)
            os._exit(130)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, [signal.SIGTERM])   # this thread only: die of it
        os.kill(os.getpid(), signal.SIGTERM)
        os._exit(128 + signal.SIGTERM)            # (reached only if a handler took it meanwhile)
    _thread.interrupt_main(signal.SIGINT)         # the main thread's code unwinds as on a Ctrl-C
    rclpy = sys.modules.get('rclpy')
    if rclpy is not None:
        try:
            rclpy.try_shutdown()                  # and a spin blocked in a wait set wakes up
        except Exception:   # noqa: BLE001 - already shut down, or shutting down in the main thread
            pass
    signal.sigwait(_STOP)
    print(f'[{name}] {signal.Signals(signum).name} again while stopping: exiting now', file=sys.stderr, flush=True)
    os._exit(130)


def _guard_signals(name: str) -> None:
    if threading.current_thread() is not threading.main_thread() or os.path.basename(sys.argv[0]) != name:
        return
    _state['name'] = name
    signal.pthread_sigmask(signal.SIG_BLOCK, _STOP)
    threading.Thread(target=_take_signals, name='gmrt-stop-signals', daemon=True).start()


def quiet_interrupt(name: str) -> None:
    """An uncaught KeyboardInterrupt (Ctrl-C before the node runs) prints one line and exits 130.

    For a node executable (any `name` but the `gmrt` and `ros2` commands, which stop their own work
    on Ctrl-C), SIGINT and SIGTERM are also taken synchronously, so that none is lost (module text).
    """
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
    if name not in ('gmrt', 'ros2'):
        _guard_signals(name)
