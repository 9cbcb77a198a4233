"""Results on disk: a folder of Parquet files written as runs finish, and resumed from.

Layout of a sweep folder::

    sweep.json              name, run function, root seed, number of cases, fingerprint
    part-<n>-<uuid>.parquet rows as they arrived (each file written under a temporary
                            name and renamed, so a file is either whole or absent)
    results.parquet         all rows sorted by case index, written when the sweep completes
                            (the parts are then removed)

One row per case: ``_index`` (int64, the case's position), ``_key`` (string), the spec
fields, the result fields (float64, int64, bool, string, or list<float64> for arrays),
``_seed`` (the run's SeedSequence as 'root/spawn,key'), ``_run_s`` (float64, seconds
inside the run function) and ``_worker`` (string). Only the last two depend on where and
when the case ran.

An interrupted sweep loses at most the rows not yet flushed (every `flush_rows` rows or
`flush_seconds`); starting the same sweep on the same folder runs only the missing cases.
A folder made by a different sweep (another fingerprint) is refused, never mixed.
"""
from __future__ import annotations

import json
import os
import time
import uuid
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from gmrt_sweep.cases import Sweep, SweepError
from gmrt_sweep.tasks import Row

__all__ = ['Store', 'read_results', 'META_COLUMNS', 'MANIFEST', 'RESULTS']

MANIFEST = 'sweep.json'
RESULTS = 'results.parquet'
#: columns the engine adds to every row
META_COLUMNS = ('_index', '_key', '_seed', '_run_s', '_worker')
_VERSION = 1


def _arrow_type(v, where: str) -> pa.DataType:
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, bool):
        return pa.bool_()
    if isinstance(v, int):
        return pa.int64()
    if isinstance(v, float):
        return pa.float64()
    if isinstance(v, str):
        return pa.string()
    a = np.asarray(v)
    if a.ndim == 1 and (a.dtype.kind in 'fiu' or a.size == 0):
        return pa.list_(pa.float64())
    raise SweepError(f'{where}: a result holds scalars (float, int, bool, str) or 1-D number arrays; '
                     f'got {type(v).__name__}' + (f' of shape {a.shape}' if a.ndim else ''))


def _value(v, t: pa.DataType):
    if isinstance(v, np.generic):
        v = v.item()
    if pa.types.is_list(t):
        return np.asarray(v, dtype=float).tolist()
    if pa.types.is_float64(t):
        return float(v)
    return v


def read_results(folder: str | os.PathLike) -> pa.Table:
    """Every row saved in a sweep folder (complete or not), sorted by case index."""
    folder = Path(folder)
    files = ([folder / RESULTS] if (folder / RESULTS).exists() else []) + sorted(folder.glob('part-*.parquet'))
    tables = []
    for f in files:
        try:
            tables.append(pq.read_table(f))
        except (OSError, pa.ArrowException) as exc:
            raise SweepError(f'{f}: not a readable Parquet file ({exc}); delete it to run its cases again') from None
    if not tables:
        return pa.table({'_index': pa.array([], pa.int64()), '_key': pa.array([], pa.string())})
    t = pa.concat_tables(tables, promote_options='permissive')
    return t.sort_by('_index')


class Store:
    """The sweep folder of one sweep: manifest, streamed part files, resume."""

    def __init__(self, folder: str | os.PathLike, sweep: Sweep, flush_rows: int = 200,
                 flush_seconds: float = 5.0):
        self.folder = Path(folder)
        self.sweep = sweep
        self.flush_rows, self.flush_seconds = flush_rows, flush_seconds
        self._buf: list[Row] = []
        self._last_flush = time.monotonic()
        self._schema: pa.Schema | None = None
        self._parts = 0
        self._prepare()

    # ------------------------------------------------------------------ folder
    def _prepare(self) -> None:
        f, sw = self.folder, self.sweep
        if f.exists() and not f.is_dir():
            raise SweepError(f'{f} is a file; the sweep needs a folder there (give another --out)')
        try:
            f.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise SweepError(f'cannot create the sweep folder {f}: {exc.strerror}') from None
        man = {'version': _VERSION, 'name': sw.name, 'fn': sw.fn, 'seed': int(sw.seed),
               'cases': len(sw.cases), 'fingerprint': sw.fingerprint()}
        path = f / MANIFEST
        if path.exists():
            try:
                old = json.loads(path.read_text())
            except (OSError, ValueError) as exc:
                raise SweepError(f'{path}: unreadable sweep manifest ({exc}); remove the folder or give another '
                                 f'--out') from None
            if old.get('fingerprint') != man['fingerprint']:
                raise SweepError(f'{f} holds another sweep ({old.get("name")!r}, {old.get("cases")} cases, '
                                 f'different cases or seed); give another --out or remove it to start afresh')
        else:
            others = [p.name for p in f.iterdir() if not p.name.startswith('.')]
            if any(n.startswith('part-') or n == RESULTS for n in others):
                raise SweepError(f'{f} holds sweep results without a {MANIFEST}; give another --out')
            tmp = path.with_suffix('.json.tmp')
            tmp.write_text(json.dumps(man, indent=1) + '\n')
            os.replace(tmp, path)
        for p in f.glob('.*.tmp'):        # a write cut short by a kill
            p.unlink()

    def done(self) -> set[str]:
        """Keys of the cases already saved (what a resumed sweep skips)."""
        t = read_results(self.folder)
        if t.num_rows:
            self._schema = t.schema
            self._parts = len(list(self.folder.glob('part-*.parquet')))
        return set(t.column('_key').to_pylist())

    # ------------------------------------------------------------------ rows
    def add(self, rows: list[Row], worker: str) -> None:
        for r in rows:
            r.worker = worker
        self._buf.extend(rows)
        if len(self._buf) >= self.flush_rows or time.monotonic() - self._last_flush >= self.flush_seconds:
            self.flush()

    def _schema_for(self, row: Row) -> pa.Schema:
        spec = self.sweep.cases[row.index].spec
        clash = sorted(set(spec) & set(row.result))
        if clash:
            raise SweepError(f'run {row.key!r} returned {", ".join(clash)}, which the case spec already names; '
                             f'rename the result field')
        fields = [pa.field('_index', pa.int64()), pa.field('_key', pa.string())]
        for name, v in spec.items():
            fields.append(pa.field(name, _arrow_type(v, f'case {row.key!r} spec field {name!r}')))
        for name, v in row.result.items():
            if not isinstance(name, str) or not name or name.startswith('_'):
                raise SweepError(f'run {row.key!r} returned a field named {name!r}; use names not starting with "_"')
            fields.append(pa.field(name, _arrow_type(v, f'run {row.key!r} field {name!r}')))
        fields += [pa.field('_seed', pa.string()), pa.field('_run_s', pa.float64()), pa.field('_worker', pa.string())]
        return pa.schema(fields)

    def flush(self) -> None:
        """Write the buffered rows as one part file (atomically)."""
        self._last_flush = time.monotonic()
        if not self._buf:
            return
        rows, self._buf = self._buf, []
        if self._schema is None:
            self._schema = self._schema_for(rows[0])
        sch = self._schema
        names = [f.name for f in sch]
        cols: dict[str, list] = {n: [] for n in names}
        for r in rows:
            spec = self.sweep.cases[r.index].spec
            res = r.result
            user = set(names) - set(META_COLUMNS)
            got = set(spec) | set(res)
            if got != user:
                miss, extra = sorted(user - got), sorted(got - user)
                raise SweepError(f'run {r.key!r} returned different fields from the first run'
                                 + (f'; missing {", ".join(miss)}' if miss else '')
                                 + (f'; new {", ".join(extra)}' if extra else ''))
            sk = self.sweep.seed_key(r.index)
            meta = {'_index': r.index, '_key': r.key, '_seed': f'{self.sweep.seed}/{",".join(map(str, sk))}',
                    '_run_s': float(r.run_s), '_worker': r.worker}
            for f in sch:
                v = meta[f.name] if f.name in meta else (spec[f.name] if f.name in spec else res[f.name])
                try:
                    cols[f.name].append(_value(v, f.type))
                except (TypeError, ValueError):
                    raise SweepError(f'run {r.key!r} field {f.name!r}: {v!r} is not a {f.type}') from None
        try:
            table = pa.table({n: pa.array(cols[n], type=sch.field(n).type) for n in names}, schema=sch)
        except (pa.ArrowInvalid, pa.ArrowTypeError) as exc:
            raise SweepError(f'results of runs {rows[0].key!r}..{rows[-1].key!r} do not fit the first run\'s '
                             f'columns: {exc}') from None
        name = f'part-{self._parts:05d}-{uuid.uuid4().hex[:8]}.parquet'
        self._parts += 1
        tmp = self.folder / f'.{name}.tmp'
        pq.write_table(table, tmp)
        os.replace(tmp, self.folder / name)

    def finalize(self) -> pa.Table:
        """All rows in one sorted file; the parts go."""
        self.flush()
        t = read_results(self.folder)
        tmp = self.folder / f'.{RESULTS}.tmp'
        pq.write_table(t, tmp)
        os.replace(tmp, self.folder / RESULTS)
        for p in self.folder.glob('part-*.parquet'):
            p.unlink()
        return t

