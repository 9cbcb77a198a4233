"""Tasks: consecutive cases of one group, sized so that scheduling costs nothing next to them.

A task is what a worker receives: the run function's name, the root seed and a list of
cases. It runs them in order in one process (so a set-up the run function caches, such
as a controller design per antenna, is paid once per task at most) and returns one row
per case with the time spent inside the run function. A run that raises stops its task;
the error comes back as text with the case's key.
"""
from __future__ import annotations

import dataclasses
import os
import socket
import time
from typing import Any

from gmrt_sweep.cases import Sweep, resolve, run_seed

__all__ = ['Item', 'Row', 'TaskResult', 'plan_tasks', 'run_task', 'task_cost']


@dataclasses.dataclass(frozen=True)
class Item:
    """One case as a task carries it."""

    index: int
    key: str
    spec: dict
    seed_key: tuple[int, ...]
    cost: float = 1.0


@dataclasses.dataclass
class Row:
    """One finished case: its result mapping (None when it failed), seconds inside the run function."""

    index: int
    key: str
    result: dict | None
    run_s: float
    error: str | None = None
    worker: str = ''


@dataclasses.dataclass
class TaskResult:
    rows: list[Row]
    worker: str
    wall_s: float


def plan_tasks(sweep: Sweep, todo: list[int], workers: int, tasks_per_worker: int = 12,
               max_cost: float | None = None) -> list[list[Item]]:
    """Split the cases `todo` (indices) into tasks.

    Cases stay in sweep order; a task holds cases of one group only, and at most
    `max_cost` of cost (default: the total over ``workers x tasks_per_worker``, so every
    worker gets about `tasks_per_worker` tasks and the last ones finish close together).
    Tasks are returned largest first (the longest go out first, the short ones fill the end).
    """
    if not todo:
        return []
    cases = sweep.cases
    total = sum(cases[i].cost for i in todo)
    cap = max_cost if max_cost is not None else total / max(1, workers * tasks_per_worker)
    tasks: list[list[Item]] = []
    cur: list[Item] = []
    cur_cost, cur_group = 0.0, None
    for i in todo:
        c = cases[i]
        if cur and (c.group != cur_group or cur_cost + c.cost > cap * (1 + 1e-9)):
            tasks.append(cur)
            cur, cur_cost = [], 0.0
        cur.append(Item(i, c.key, dict(c.spec), sweep.seed_key(i), float(c.cost)))
        cur_cost += c.cost
        cur_group = c.group
    tasks.append(cur)
    tasks.sort(key=lambda t: -task_cost(t))
    return tasks


def task_cost(items: list[Item]) -> float:
    return sum(it.cost for it in items)


def run_task(fn: str, root: int, items: list[Item]) -> TaskResult:
    """Run the cases of one task (on a worker or in-process) and time each run."""
    t0 = time.perf_counter()
    func = resolve(fn)
    rows: list[Row] = []
    for it in items:
        seed = run_seed(root, it.seed_key)
        ts = time.perf_counter()
        try:
            res: Any = func(dict(it.spec), seed)
        except Exception as exc:       # noqa: BLE001 - reported with the case key, the sweep stops
            rows.append(Row(it.index, it.key, None, time.perf_counter() - ts,
                            f'{type(exc).__name__}: {exc}'))
            break
        rows.append(Row(it.index, it.key, res, time.perf_counter() - ts))
    return TaskResult(rows, f'{socket.gethostname()}:{os.getpid()}', time.perf_counter() - t0)
