"""Run a sweep to its folder: plan tasks, run them on an engine, stream rows to Parquet.

    from gmrt_sweep import Case, Engine, Sweep, run_sweep
    sweep = Sweep('wind', 'gmrt_study.runs:run_case', cases, seed=0)
    res = run_sweep(sweep, 'out/wind/runs', Engine('dask'))     # or Engine('serial')
    res.table                                                     # pyarrow.Table, one row per case

An interrupted sweep (Ctrl-C, SIGTERM) keeps every row flushed so far and raises
:class:`Interrupted`; calling :func:`run_sweep` again with the same sweep and folder runs
only the cases that are missing.
"""
from __future__ import annotations

import contextlib
import dataclasses
import os
import time

import pyarrow as pa

from gmrt_common.progress import Progress
from gmrt_sweep.cases import Sweep, SweepError
from gmrt_sweep.executors import DaskExecutor, SerialExecutor, cpu_count
from gmrt_sweep.store import Store
from gmrt_sweep.tasks import plan_tasks

__all__ = ['Engine', 'SweepResult', 'Interrupted', 'run_sweep']


class Interrupted(SweepError):
    """The sweep was stopped; the rows finished before are saved."""


@dataclasses.dataclass(frozen=True)
class Engine:
    """Where a sweep runs.

    kind: 'dask' (default: an embedded LocalCluster of `workers` processes, default one per
    core, or the running cluster at `scheduler`) or 'serial' (in this process).
    tasks_per_worker: how finely the work is cut (more: better balance, more scheduling).
    start: how the embedded cluster's workers start: 'auto' (forked from this process when that
    is safe, else spawned: :mod:`gmrt_sweep.forking`), 'fork' or 'spawn'.
    """

    kind: str = 'dask'
    workers: int | None = None
    scheduler: str | None = None
    connect_timeout: float = 10.0
    tasks_per_worker: int = 12
    start: str = 'auto'

    def open(self, *fns: str):
        """The started executor, as a context manager: ``with engine.open(s.fn) as ex: run_sweep(s, d, ex)``.

        fns: the run functions ('module:function') of the sweeps it will run; their modules are
        imported here before an embedded cluster forks its workers (else each worker imports
        them at its first task).
        """
        return self.executor(*fns)

    def executor(self, *fns: str):
        if self.kind == 'serial':
            if self.scheduler:
                raise SweepError('--scheduler needs --engine dask (the serial engine runs in this process)')
            ex = SerialExecutor()
        elif self.kind == 'dask':
            ex = DaskExecutor(self.workers, self.scheduler, self.connect_timeout, self.start, fns)
        else:
            raise SweepError(f"engine must be 'dask' or 'serial', got {self.kind!r}")
        ex.tasks_per_worker = self.tasks_per_worker
        return ex


@dataclasses.dataclass
class SweepResult:
    """What a sweep did: the table of every case, and how the time went.

    wall_s: seconds from start (engine start-up included) to the last row saved (stopping the
    engine afterwards is `teardown_s`);
    run_s: seconds inside the run function, summed over the cases run now;
    overhead_fraction: 1 - run_s / (workers x wall_s), the share of the workers' time not
    spent inside runs (start-up, imports, scheduling, transfers, the idle tail);
    start_method: how an embedded cluster's workers started ('fork' or 'spawn'), '' otherwise.
    """

    table: pa.Table
    ran: int
    resumed: int
    workers: int
    wall_s: float
    run_s: float
    engine: str
    address: str
    startup_s: float = 0.0
    teardown_s: float = 0.0
    start_method: str = ''

    @property
    def overhead_fraction(self) -> float:
        if self.ran == 0 or self.wall_s <= 0:
            return float('nan')
        return 1.0 - self.run_s / (self.workers * self.wall_s)

    @property
    def runs_per_minute(self) -> float:
        return 60.0 * self.ran / self.wall_s if self.wall_s > 0 else float('nan')


def run_sweep(sweep: Sweep, folder: str | os.PathLike, engine=Engine(), progress: bool = True,
              label: str | None = None, flush_seconds: float = 5.0) -> SweepResult:
    """Run the cases of `sweep` not yet in `folder`; return every row (old and new).

    `engine`: an :class:`Engine` (started and stopped here), or an executor already open from
    ``with engine.open() as ex:`` (several sweeps on one cluster, started once).
    """
    t0 = time.perf_counter()
    sweep.validate()
    store = Store(folder, sweep, flush_seconds=flush_seconds)
    done = store.done()
    todo = [i for i, c in enumerate(sweep.cases) if c.key not in done]
    resumed = len(sweep.cases) - len(todo)
    run_s, ran = 0.0, 0
    label = label or sweep.name
    owned = isinstance(engine, Engine)
    ex = engine.executor(sweep.fn) if owned else engine
    if not todo:
        return SweepResult(store.finalize(), 0, resumed, 0, time.perf_counter() - t0, 0.0, ex.kind, '')
    workers = 1
    try:
        with (ex if owned else contextlib.nullcontext(ex)):
            workers = ex.workers
            tasks = plan_tasks(sweep, todo, workers if ex.kind == 'dask' else cpu_count(),
                               getattr(ex, 'tasks_per_worker', 12))
            bar = Progress(label, total=len(sweep.cases), force=progress and _tty_or_forced())
            bar.enabled = bar.enabled and progress
            with bar:
                bar.update(resumed, _note(resumed, len(sweep.cases), ex))
                for res in ex.run(sweep.fn, sweep.seed, tasks):
                    failed = [r for r in res.rows if r.error is not None]
                    good = [r for r in res.rows if r.error is None]
                    store.add(good, res.worker)
                    ran += len(good)
                    run_s += sum(r.run_s for r in good)
                    if failed:
                        r = failed[0]
                        ex.cancel()
                        store.flush()
                        raise SweepError(f'run {r.key!r} failed: {r.error} ({resumed + ran} of '
                                         f'{len(sweep.cases)} runs saved in {store.folder})')
                    bar.update(resumed + ran, _note(resumed + ran, len(sweep.cases), ex))
                store.flush()
                t_done = time.perf_counter()
                if resumed + ran < len(sweep.cases):       # tasks cancelled (another sweep on the cluster stopped)
                    raise KeyboardInterrupt
    except KeyboardInterrupt:
        ex.cancel()
        store.flush()
        raise Interrupted(f'interrupted: {resumed + ran} of {len(sweep.cases)} runs saved in {store.folder}; '
                          f'run the same command again to resume') from None
    except SweepError:
        store.flush()
        raise
    teardown = time.perf_counter() - t_done
    table = store.finalize()
    return SweepResult(table, ran, resumed, workers, t_done - t0, run_s, ex.kind, getattr(ex, 'address', ''),
                       getattr(ex, 'startup_s', 0.0), teardown, getattr(ex, 'start_method', ''))


def _note(done: int, total: int, ex) -> str:
    return f'{done}/{total} runs, {ex.workers} worker{"s" if ex.workers != 1 else ""}'


def _tty_or_forced() -> bool:
    return os.environ.get('GMRT_PROGRESS') == '1'
