"""Run BLAS single-threaded: the doctor's matrices are tiny (13 states), and on a
shared two-core machine OpenBLAS worker threads only spin (measured: a
diagnosis takes 1.7x longer with the default two threads)."""
from __future__ import annotations

import ctypes

__all__ = ['single_threaded_blas']

_NAMES = ('scipy_openblas_set_num_threads64_', 'scipy_openblas_set_num_threads',
          'openblas_set_num_threads64_', 'openblas_set_num_threads')


def single_threaded_blas() -> int:
    """Set every loaded OpenBLAS to one thread; returns how many libraries were set."""
    try:
        with open('/proc/self/maps') as fh:
            libs = {line.split()[-1] for line in fh if 'openblas' in line.lower() and line.rstrip().endswith('.so')}
    except OSError:
        return 0
    done = 0
    for path in sorted(libs):
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for name in _NAMES:
            fn = getattr(lib, name, None)
            if fn is not None:
                fn(ctypes.c_int(1))
                done += 1
                break
    return done
