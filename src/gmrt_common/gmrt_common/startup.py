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
- once it is up: the ROS context is shut down (which wakes a waiting executor)
  and, while the node spins (:func:`spinning`), a KeyboardInterrupt is raised in
  the main thread, so that :func:`gmrt_common.ros_node.run_node` exits 0;
- a second signal while it stops: at once, 130 (SIGINT) or -15 (SIGTERM).

Only the executable itself is guarded (``sys.argv[0]`` is the node's name, or the
node module runs as ``__main__``): a process that imports a node module (a test,
the `gmrt` command) keeps its own signal handling.
"""
from __future__ import annotations

import _thread
import contextlib
import os
import signal
import sys
import threading

__all__ = ['guarded', 'loading', 'mark_started', 'quiet_interrupt', 'spinning']

_STOP = (signal.SIGINT, signal.SIGTERM)
_state = {'guarded': False, 'started': False, 'spinning': False, 'name': 'node'}


def loading(pid: int, executable: str) -> bool:
    """True if process `pid` runs `executable` (a path fragment, e.g. 'lib/gmrt_plant/plant') and its
    python has started on the imports (numpy is in): the window a Ctrl-C at start-up lands in."""
    try:
        with open(f'/proc/{pid}/cmdline') as fh:
            if executable not in fh.read():
                return False
        with open(f'/proc/{pid}/maps') as fh:
            return '_multiarray_umath' in fh.read()
    except OSError:
        return False


def guarded() -> bool:
    """True if this process takes SIGINT/SIGTERM in its own thread (rclpy need not install handlers)."""
    return _state['guarded']


def mark_started() -> None:
    """rclpy is initialised: from now on a stop signal shuts its context down (exit 0)."""
    _state['started'] = True


@contextlib.contextmanager
def spinning():
    """The node is being built or spun: a stop signal also raises KeyboardInterrupt in the main thread."""
    _state['spinning'] = True
    try:
        yield
    finally:
        _state['spinning'] = False


def _say(text: str) -> None:
    try:                              # a closed stderr (`|& head`) must not cost the stop
        os.write(2, (text + '\n').encode())
    except OSError:
        pass


def _end_by(signum: int) -> None:
    """End the process as `signum` would: 130 for SIGINT, the default action (-15) for SIGTERM."""
    try:
        if signum == signal.SIGTERM:
            signal.pthread_sigmask(signal.SIG_UNBLOCK, [signal.SIGTERM])   # this thread only
            os.kill(os.getpid(), signal.SIGTERM)
    finally:
        os._exit(130 if signum == signal.SIGINT else 128 + signal.SIGTERM)


def _take_signals() -> None:
    signum = signal.SIGINT
    try:
        signum = signal.sigwait(_STOP)
        if not _state['started']:
            if signum == signal.SIGINT:
                _say(f"[{_state['name']}] interrupted while starting")
            _end_by(signum)
        rclpy = sys.modules.get('rclpy')
        if rclpy is not None:
            with contextlib.suppress(Exception):   # already shut down, or shutting down in the main thread
                rclpy.try_shutdown()      # a spin waiting in a wait set wakes up
        if _state['spinning']:
            _thread.interrupt_main(signal.SIGINT)   # the main thread's code unwinds as on a Ctrl-C
        signum = signal.sigwait(_STOP)
        _say(f"[{_state['name']}] {signal.Signals(signum).name} again while stopping: exiting now")
    finally:
        _end_by(signum)


def _guard_signals(name: str, as_main: bool) -> None:
    if threading.current_thread() is not threading.main_thread():
        return
    if not as_main and os.path.basename(sys.argv[0]) != name:
        return
    _state.update(name=name, guarded=True)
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
    as_main = sys._getframe(1).f_globals.get('__name__') == '__main__'

    def hook(kind, value, tb):
        if issubclass(kind, KeyboardInterrupt):
            if name in ('gmrt', 'ros2'):
                _say(f'{name}: interrupted')
            else:
                _say(f'[{name}] interrupted while ' + ('stopping' if _state['started'] else 'starting'))
            os._exit(130)
        previous(kind, value, tb)

    hook.gmrt_node = name
    sys.excepthook = hook
    if name not in ('gmrt', 'ros2'):
        _guard_signals(name, as_main)
