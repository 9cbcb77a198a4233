"""How the embedded LocalCluster starts its workers: forked from this process, or spawned.

A spawned worker is a fresh interpreter: it imports distributed and numpy to start, then, at its
first task, the run function's module (for the wind study, scipy.signal and control: about 1.6 s
on this machine), before it runs anything. A forked worker is a copy of this process, which has
imported all of that once (the executor imports the run functions' modules before the fork).
Two things must hold for a fork to be safe and as fast:

- nothing in this process runs threads a copy cannot carry on: ROS 2 (rclpy: DDS threads,
  an rcl context) and OpenMP / MKL runtimes are not fork-safe, and a fork off Linux is not
  what the project is tested on; any of these and the cluster spawns as before;
- each worker's BLAS runs one thread. A spawned worker gets ``OPENBLAS_NUM_THREADS=1`` from
  distributed's ``nanny.pre-spawn-environ`` before numpy loads; a forked one inherits the
  parent's OpenBLAS, already sized to every core (two workers of two BLAS threads on two
  cores: each run 40 % slower). At the fork (:func:`workers_forked`, an ``os.register_at_fork``
  hook armed only while the cluster starts) the child sets every OpenBLAS loaded to one thread
  through OpenBLAS's own ``*openblas_set_num_threads*`` (numpy, scipy and slycot each bundle
  one; found with ctypes in the parent), and puts the signals the parent handles in Python back
  to the defaults a spawned worker starts with.

``GMRT_SWEEP_START=spawn`` (or ``fork``) overrides the choice; so does a
``distributed.worker.multiprocessing-method`` the user configured other than ``spawn``.
"""
from __future__ import annotations

import contextlib
import ctypes
import importlib
import os
import sys

__all__ = ['requested_start', 'choose_start', 'import_run_modules', 'workers_forked', 'pin_blas', 'blas_threads']

#: modules whose threads or handles do not survive a fork
FORK_UNSAFE_MODULES = ('rclpy', 'rosbag2_py')
#: shared libraries (substrings of the name) whose thread pools do not survive a fork, or that
#: :func:`pin_blas` cannot size
FORK_UNSAFE_LIBS = ('libgomp', 'libiomp', 'libomp', 'libtbb', 'mkl_', 'libblis')

# the setter's name: [scipy_]openblas_set_num_threads[64_] (scipy-openblas renames its symbols)
_SETTERS = ('scipy_openblas_set_num_threads64_', 'scipy_openblas_set_num_threads', 'openblas_set_num_threads64_',
            'openblas_set_num_threads')
_GETTERS = ('scipy_openblas_get_num_threads64_', 'scipy_openblas_get_num_threads', 'openblas_get_num_threads64_',
            'openblas_get_num_threads')


def requested_start(start: str = 'auto') -> str:
    """`start` ('auto', 'fork' or 'spawn'), unless ``GMRT_SWEEP_START`` says otherwise."""
    from gmrt_sweep.cases import SweepError
    start = os.environ.get('GMRT_SWEEP_START') or start
    if start not in ('auto', 'fork', 'spawn'):
        raise SweepError(f"the workers' start method (GMRT_SWEEP_START or Engine.start) must be 'auto', 'fork' "
                         f"or 'spawn', got {start!r}")
    return start


def choose_start(requested: str = 'auto') -> tuple[str, str]:
    """The start method for the embedded cluster's workers, and why: ('fork' | 'spawn' | ..., reason).

    requested: 'auto' (fork when safe, see the module), 'fork' (fork even where auto would not,
    except off Linux), 'spawn'.
    """
    import dask
    configured = dask.config.get('distributed.worker.multiprocessing-method', 'spawn')
    if requested == 'spawn':
        return 'spawn', 'asked for'
    if configured != 'spawn':
        return configured, 'distributed.worker.multiprocessing-method is set'
    if not sys.platform.startswith('linux'):
        return 'spawn', f'fork is used on Linux only (this is {sys.platform})'
    if requested == 'fork':
        return 'fork', 'asked for'
    loaded = [m for m in FORK_UNSAFE_MODULES if m in sys.modules]
    if loaded:
        return 'spawn', f'{loaded[0]} is loaded (its threads do not survive a fork)'
    libs = [p for p in _loaded_libs() if any(k in os.path.basename(p) for k in FORK_UNSAFE_LIBS)]
    if libs:
        return 'spawn', f'{os.path.basename(libs[0])} is loaded (its thread pool does not survive a fork)'
    return 'fork', 'safe'


def import_run_modules(fns) -> list[str]:
    """Import the module of each run function ('module:function') here, before the workers fork.

    A module that fails to import is left to the worker (which reports the error with the
    case's key, as without the fork); returns the modules imported.
    """
    done = []
    for fn in fns:
        mod = str(fn).partition(':')[0]
        if not mod or mod in done:
            continue
        try:
            importlib.import_module(mod)
        except Exception:       # noqa: BLE001 - the worker's import says what is wrong, per case
            continue
        done.append(mod)
    return done


def _loaded_libs() -> list[str]:
    """Paths of the shared libraries mapped in this process (Linux; [] elsewhere)."""
    try:
        with open('/proc/self/maps') as f:
            paths = {line.split()[-1] for line in f if '.so' in line}
    except OSError:
        return []
    return sorted(p for p in paths if p.startswith('/'))


def _openblas_libs():
    for path in _loaded_libs():
        if 'openblas' not in os.path.basename(path).lower():
            continue
        try:        # already loaded: RTLD_NOLOAD hands back that copy, never a second one
            yield path, ctypes.CDLL(path, mode=os.RTLD_NOLOAD | os.RTLD_LOCAL)
        except OSError:
            continue


def _call(lib, names, *args):
    for name in names:
        f = getattr(lib, name, None)
        if f is not None:
            return f(*args)
    return None


def blas_threads() -> dict[str, int]:
    """The thread count of every OpenBLAS loaded in this process, by library file name."""
    out = {}
    for path, lib in _openblas_libs():
        n = _call(lib, _GETTERS)
        if n is not None:
            out[os.path.basename(path)] = int(n)
    return out


def pin_blas(n: int = 1) -> dict[str, int]:
    """Set every OpenBLAS loaded in this process to `n` threads; returns :func:`blas_threads` after."""
    for _, lib in _openblas_libs():
        _call(lib, _SETTERS, ctypes.c_int(n))
    return blas_threads()


_FORKING = False          # True while the embedded cluster forks its workers (this process only)
_SETTERS_HELD: list = []  # the OpenBLAS thread setters, found here before the fork (no dlopen in the child)
_HOOKED = False


@contextlib.contextmanager
def workers_forked():
    """While the embedded cluster starts: each process forked from here starts as a spawned worker would.

    In the child, at the fork (before distributed's worker code runs): every OpenBLAS loaded here
    set to one thread, and the signals this process handles in Python back to Python's defaults
    (SIGINT: KeyboardInterrupt, which the worker's asyncio runner then takes over as in a spawned
    worker; others: the system's), so that e.g. a command that turns SIGTERM into KeyboardInterrupt
    does not pass that to its workers. Ignored signals stay ignored, as they would through spawn.
    """
    global _FORKING, _HOOKED
    _SETTERS_HELD[:] = [f for _, lib in _openblas_libs() for f in _found(lib, _SETTERS)]
    if not _HOOKED:
        os.register_at_fork(after_in_child=_after_fork_in_child)
        _HOOKED = True
    _FORKING = True
    try:
        yield
    finally:
        _FORKING = False


def _found(lib, names):
    for name in names:
        f = getattr(lib, name, None)
        if f is not None:
            return [f]
    return []


def _after_fork_in_child() -> None:
    global _FORKING
    if not _FORKING:
        return
    _FORKING = False
    import signal
    for f in _SETTERS_HELD:
        f(ctypes.c_int(1))
    for sig in signal.valid_signals():
        try:
            h = signal.getsignal(sig)
        except (OSError, ValueError):
            continue
        if callable(h) and h is not signal.default_int_handler:
            signal.signal(sig, signal.default_int_handler if sig == signal.SIGINT else signal.SIG_DFL)
