"""A :class:`Recording` -> DAQ text, as SignalExpress would write it (the import's inverse).

One row per analog sample: time (s), then the recorded channels; the
servo-computer signals (encoder, reference, DAC) are held from their tick,
as a DAQ channel wired to them would read them. Written atomically.
:func:`import_map` returns the ``--map`` that reads the file back.
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from gmrt_doctor.recording import Recording

__all__ = ['columns', 'write_daq', 'import_map']


def columns(rec: Recording) -> list[str]:
    """Signals written, in column order after time."""
    cols = [s for s in ('test_input',) if rec.test_input is not None]
    cols += [s for s in ('V_tacho', 'I_a', 'V_cmd') if s in rec.analog]
    cols += [s for s in ('encoder', 'theta_ref', 'demand') if getattr(rec, s) is not None]
    if rec.wind is not None:
        cols.append('wind')
    return cols


def _on(t_src: np.ndarray, x: np.ndarray, t: np.ndarray, hold: bool) -> np.ndarray:
    if t_src.size == t.size and np.allclose(t_src, t, atol=1e-9):
        return x
    if hold:
        i = np.clip(np.searchsorted(t_src, t + 1e-9, side='right') - 1, 0, x.size - 1)
        return x[i]
    return np.interp(t, t_src, x)


def write_daq(rec: Recording, path: str | os.PathLike, delimiter: str = '\t') -> Path:
    """Write `rec` as a DAQ text file with one header line of labels."""
    if rec.t is None:
        raise ValueError('the recording has no analog samples to write')
    t = rec.t
    cols = columns(rec)
    data = [t]
    for s in cols:
        if s == 'test_input':
            data.append(_on(rec.times('test_input'), rec.test_input, t, hold=False))
        elif s in rec.analog:
            data.append(_on(rec.times(s), rec.analog[s], t, hold=False))
        elif s == 'wind':
            data.append(_on(rec.t_wind, rec.wind, t, hold=True))
        else:
            data.append(_on(rec.t_tick, getattr(rec, s), t, hold=True))
    arr = np.column_stack(data)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f'.{path.name}.')
    try:
        with os.fdopen(fd, 'w') as fh:
            fh.write(f'# {rec.kind} recording; {rec.meta.get("source", "")}\n')
            fh.write(delimiter.join(['time'] + cols) + '\n')
            np.savetxt(fh, arr, fmt='%.10g', delimiter=delimiter)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def import_map(rec: Recording) -> str:
    """The ``--map`` that reads a file written by :func:`write_daq`."""
    return ','.join(f'{s}={i + 1}' for i, s in enumerate(['time'] + columns(rec)))
