"""gmrt_sweep: many seeded runs of one function, on Dask distributed or serially, to Parquet.

A sweep is ``fn(spec, seed) -> dict`` over a list of :class:`Case` (see
:mod:`gmrt_sweep.cases`); :func:`run_sweep` runs it on an :class:`Engine` (an embedded
Dask LocalCluster by default, an existing cluster by address, or serially), streams one
row per finished case to a folder of Parquet files, and resumes an interrupted sweep
where it stopped. Results are bit-identical whatever the worker count. Details:
docs/sweep.md.
"""
from gmrt_sweep.cases import Case, Sweep, SweepError, resolve, run_seed
from gmrt_sweep.cli import add_engine_arguments, engine_from_args
from gmrt_sweep.engine import Engine, Interrupted, SweepResult, run_sweep
from gmrt_sweep.store import META_COLUMNS, read_results

__all__ = ['Case', 'Sweep', 'SweepError', 'Engine', 'SweepResult', 'Interrupted', 'run_sweep', 'read_results',
           'run_seed', 'resolve', 'META_COLUMNS', 'add_engine_arguments', 'engine_from_args']
