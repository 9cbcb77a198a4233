"""Where tasks run: in this process (serial), or on Dask distributed workers.

Both give an iterator of finished tasks in the order they finish. The Dask executor
starts an embedded LocalCluster (one single-threaded worker process per core) unless
it is given the address of a running scheduler (``tcp://host:8786``), whose workers must
have the project installed (the run function is imported there by name). The embedded
cluster's workers are forked from this process, after it has imported the run functions'
modules, when that is safe, and spawned otherwise (see :mod:`gmrt_sweep.forking`).
"""
from __future__ import annotations

import contextlib
import logging
import os
import time
import uuid
from typing import Iterable, Iterator

from gmrt_sweep.cases import SweepError
from gmrt_sweep.tasks import Item, TaskResult, run_task, task_cost

__all__ = ['SerialExecutor', 'DaskExecutor', 'cpu_count']


def cpu_count() -> int:
    """Cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:      # pragma: no cover - not Linux
        return os.cpu_count() or 1


class SerialExecutor:
    """Every task in this process, one after the other (debugging, and the speed reference)."""

    kind = 'serial'

    def __init__(self):
        self.workers = 1
        self.address = 'in-process'
        self.startup_s = 0.0

    def __enter__(self) -> 'SerialExecutor':
        return self

    def __exit__(self, *exc) -> None:
        pass

    def run(self, fn: str, root: int, tasks: Iterable[list[Item]]) -> Iterator[TaskResult]:
        for t in tasks:
            yield run_task(fn, root, t)

    def cancel(self) -> None:
        pass


class DaskExecutor:
    """Tasks on Dask distributed: an embedded LocalCluster, or the cluster at `scheduler`."""

    kind = 'dask'

    def __init__(self, workers: int | None = None, scheduler: str | None = None, connect_timeout: float = 10.0,
                 start: str = 'auto', run_fns: Iterable[str] = ()):
        from gmrt_sweep.forking import requested_start
        start = requested_start(start)
        if workers is not None and workers < 1:
            raise SweepError(f'--workers must be >= 1, got {workers}')
        if scheduler is not None and workers is not None:
            raise SweepError('--workers sets the size of the embedded cluster; with --scheduler the cluster '
                             'has the workers it has (drop one of the two)')
        self.n_requested = workers
        self.scheduler = scheduler
        self.connect_timeout = connect_timeout
        self.start = start
        self.run_fns = tuple(run_fns)
        #: how the embedded cluster's workers started ('fork', 'spawn'; '' on a --scheduler cluster), and why
        self.start_method = ''
        self.start_reason = ''
        self.cluster = None
        self.client = None
        self.workers = 0
        self.address = ''
        self.startup_s = 0.0
        self._futures: list = []
        self._stack = contextlib.ExitStack()

    def __enter__(self) -> 'DaskExecutor':
        t0 = time.perf_counter()
        for name in ('distributed', 'tornado', 'asyncio'):
            self._stack.enter_context(_quiet(name))
        try:
            from distributed import Client, LocalCluster
        except ImportError as exc:      # pragma: no cover - a dependency of the project
            raise SweepError(f'the Dask engine needs dask[distributed] ({exc}); use --engine serial') from None
        try:
            if self.scheduler is None:
                self.cluster = self._local_cluster(LocalCluster, self.n_requested or cpu_count())
                self.client = Client(self.cluster, set_as_default=False)
            else:
                from gmrt_sweep.cli import check_address
                check_address(self.scheduler)
                self.client = Client(self.scheduler, timeout=self.connect_timeout, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            self.close()
            where = f'at {self.scheduler}' if self.scheduler else '(embedded LocalCluster)'
            msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise SweepError(f'no Dask scheduler answers {where}: {msg}; start one (`dask scheduler` and '
                             f'`dask worker ADDRESS`) or drop --scheduler to use the embedded cluster') from None
        info = self.client.scheduler_info()
        self.address = info.get('address', self.scheduler or '')
        self.workers = sum(w.get('nthreads', 1) for w in info.get('workers', {}).values())
        if self.workers == 0:
            try:
                self.client.wait_for_workers(1, timeout=self.connect_timeout)
            except (TimeoutError, OSError):
                self.close()
                raise SweepError(f'the Dask scheduler at {self.address} has no workers; start some '
                                 f'(`dask worker {self.address}`)') from None
            info = self.client.scheduler_info()
            self.workers = sum(w.get('nthreads', 1) for w in info.get('workers', {}).values())
        self.startup_s = time.perf_counter() - t0
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _local_cluster(self, LocalCluster, n: int):     # noqa: N803
        """The embedded cluster, its workers forked when that is safe (:mod:`gmrt_sweep.forking`)."""
        import dask
        from gmrt_sweep import forking
        method, why = forking.choose_start(self.start)
        if method == 'fork':
            forking.import_run_modules(self.run_fns)         # what each worker would import at its first task
            method, why = forking.choose_start(self.start)   # unless that import made a fork unsafe
        self.start_method, self.start_reason = method, why
        # the method only while the workers start (a worker the nanny restarts later is spawned); a forked
        # worker gets one BLAS thread and default signal handlers at the fork, as a spawned one has them
        with dask.config.set({'distributed.worker.multiprocessing-method': method}), \
                (forking.workers_forked() if method == 'fork' else contextlib.nullcontext()):
            # no dashboard; the scheduler's HTTP routes on any free local port (not 8787: another cluster's, warned)
            return LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                scheduler_kwargs={'dashboard': False, 'dashboard_address': '127.0.0.1:0'},
                                dashboard_address=None, silence_logs=logging.CRITICAL)

    def close(self) -> None:
        with _quiet('distributed'):
            if self.client is not None:
                with contextlib.suppress(Exception):
                    self.client.close(timeout=5)
            if self.cluster is not None:
                with contextlib.suppress(Exception):
                    self.cluster.close(timeout=10)
        self.client = self.cluster = None
        self._stack.close()

    def run(self, fn: str, root: int, tasks: Iterable[list[Item]]) -> Iterator[TaskResult]:
        from distributed import as_completed
        from distributed.client import FutureCancelledError
        try:
            from distributed.scheduler import KilledWorker
        except ImportError:             # pragma: no cover
            KilledWorker = RuntimeError     # noqa: N806
        tasks = list(tasks)
        tag = uuid.uuid4().hex[:12]
        # the largest tasks first, also across sweeps running at once on this client (priority: the
        # task's cost); keys are unique per call, so a sweep never meets another sweep's result
        futs = [self.client.submit(run_task, fn, root, t, pure=False, priority=int(1000 * task_cost(t)),
                                   key=f'gmrt-sweep-{tag}-{i}')
                for i, t in enumerate(tasks)]
        self._futures.extend(futs)
        for fut in as_completed(futs, loop=self.client.loop):
            try:
                yield fut.result()
            except KilledWorker as exc:
                raise SweepError(f'a Dask worker died while running a task ({exc}); the rows saved so far are '
                                 f'kept: run the same command again to resume') from None
            except FutureCancelledError:
                continue

    def cancel(self) -> None:
        if self.client is not None and self._futures:
            with contextlib.suppress(Exception):
                self.client.cancel(self._futures, force=True)


@contextlib.contextmanager
def _quiet(name: str):
    log = logging.getLogger(name)
    old = log.level
    log.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        log.setLevel(old)
