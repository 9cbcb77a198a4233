"""What a sweep is: a run function and the cases it is called on.

A sweep is a pure function ``fn(spec, seed) -> dict`` of one case's spec (a flat
mapping of scalars) and its ``numpy.random.SeedSequence``, returning a flat mapping
of scalars (float, int, bool, str) and 1-D float arrays. The function is named as
``'module:function'`` so that any worker (a local process or a remote machine with
the project installed) can import it.

Case i's seed is ``SeedSequence(sweep.seed, spawn_key=case.seed_key)`` with
``seed_key = (i,)`` by default, which is exactly ``SeedSequence(sweep.seed).spawn(n)[i]``;
cases that name the same ``seed_key`` draw the same random numbers (common random
numbers, e.g. one gust realisation shared by the controllers it compares). Results
therefore depend on the case and the root seed only, never on which worker ran it
or in what order.
"""
from __future__ import annotations

import dataclasses
import hashlib
import importlib
import json
import math
from typing import Any, Callable, Mapping

import numpy as np

__all__ = ['SweepError', 'Case', 'Sweep', 'resolve', 'run_seed', 'SCALAR_TYPES']

#: types a spec value may have
SCALAR_TYPES = (bool, int, float, str)


class SweepError(RuntimeError):
    """A sweep that cannot start or go on; the message is one line naming what and the fix."""


@dataclasses.dataclass(frozen=True)
class Case:
    """One run of a sweep.

    key: unique name of the run (what resume recognises);
    spec: flat mapping of scalars handed to the run function and stored as columns;
    seed_key: spawn path of the run's SeedSequence below the root (default: (index,));
    group: cases of one group are sent to a worker together (a shared, cached set-up);
    cost: relative cost (any unit, e.g. simulated seconds), used to size the tasks.
    """

    key: str
    spec: Mapping[str, Any]
    seed_key: tuple[int, ...] | None = None
    group: str = ''
    cost: float = 1.0


def _check_spec(case: Case) -> None:
    for name, v in case.spec.items():
        if not isinstance(name, str) or not name or name.startswith('_'):
            raise SweepError(f'case {case.key!r}: spec field {name!r} must be a non-empty name not starting with "_"')
        if isinstance(v, np.generic):
            v = v.item()
        if not isinstance(v, SCALAR_TYPES):
            raise SweepError(f'case {case.key!r}: spec field {name!r} is {type(v).__name__}; '
                             f'a spec holds scalars (bool, int, float, str) only')
        if isinstance(v, float) and not math.isfinite(v):
            raise SweepError(f'case {case.key!r}: spec field {name!r} is {v}; give a finite number')


def resolve(fn: str) -> Callable[[dict, np.random.SeedSequence], dict]:
    """The run function named ``'module:function'``."""
    mod, sep, name = fn.partition(':')
    if not sep or not mod or not name:
        raise SweepError(f"run function {fn!r}: name it 'module:function'")
    try:
        obj = importlib.import_module(mod)
    except ImportError as exc:
        raise SweepError(f'run function {fn!r}: cannot import {mod} ({exc})') from None
    for part in name.split('.'):
        obj = getattr(obj, part, None)
        if obj is None:
            raise SweepError(f'run function {fn!r}: {mod} has no {name}')
    if not callable(obj):
        raise SweepError(f'run function {fn!r} is not callable')
    return obj


def run_seed(root: int, seed_key: tuple[int, ...]) -> np.random.SeedSequence:
    """The SeedSequence of a run: ``SeedSequence(root, spawn_key=seed_key)``."""
    return np.random.SeedSequence(root, spawn_key=tuple(seed_key))


@dataclasses.dataclass(frozen=True)
class Sweep:
    """A named set of cases of one run function under one root seed."""

    name: str
    fn: str
    cases: tuple[Case, ...]
    seed: int = 0

    def __post_init__(self):
        object.__setattr__(self, 'cases', tuple(self.cases))

    def seed_key(self, index: int) -> tuple[int, ...]:
        sk = self.cases[index].seed_key
        return (index,) if sk is None else tuple(int(k) for k in sk)

    def validate(self) -> None:
        """Refuse a sweep that could not run to the end; every message names the case and field."""
        if not isinstance(self.seed, (int, np.integer)) or isinstance(self.seed, bool) or self.seed < 0:
            raise SweepError(f'sweep {self.name!r}: the root seed must be an integer >= 0, got {self.seed!r}')
        if not self.cases:
            raise SweepError(f'sweep {self.name!r} has no cases')
        resolve(self.fn)
        seen: set[str] = set()
        for c in self.cases:
            if not isinstance(c.key, str) or not c.key:
                raise SweepError(f'sweep {self.name!r}: every case needs a non-empty string key, got {c.key!r}')
            if c.key in seen:
                raise SweepError(f'sweep {self.name!r}: two cases have the key {c.key!r}; keys must be unique')
            seen.add(c.key)
            _check_spec(c)
            if c.seed_key is not None and (not c.seed_key or any(
                    not isinstance(k, (int, np.integer)) or isinstance(k, bool) or k < 0 for k in c.seed_key)):
                raise SweepError(f'case {c.key!r}: seed_key must be a tuple of integers >= 0, got {c.seed_key!r}')
            if not (isinstance(c.cost, (int, float)) and math.isfinite(c.cost) and c.cost > 0):
                raise SweepError(f'case {c.key!r}: cost must be a positive number, got {c.cost!r}')

    def fingerprint(self) -> str:
        """sha256 of everything that fixes the results: function, root seed, keys, specs, seed keys."""
        h = hashlib.sha256()
        h.update(json.dumps([self.fn, int(self.seed)]).encode())
        for i, c in enumerate(self.cases):
            spec = {k: (v.item() if isinstance(v, np.generic) else v) for k, v in sorted(c.spec.items())}
            h.update(json.dumps([c.key, spec, list(self.seed_key(i))], sort_keys=True).encode())
        return h.hexdigest()
