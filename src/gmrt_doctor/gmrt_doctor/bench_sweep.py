"""The independent-truth bench on the sweep engine (gmrt_sweep): one sweep case per bench case.

A case's spec is its entry of the plan (``gmrt_truth.cases.Case`` as JSON, drawn by
``gmrt_truth.draw_bench`` from the bench's --seed) and where to write its bag. The run
function (:func:`run_case`) simulates it with gmrt_truth, diagnoses the file and returns
the bench's row (:func:`gmrt_doctor.bench.run_case_independent`) as one JSON string,
``row_json``: its truth lists, visibility and params do not fit the engine's flat scalar
columns. ``verdict``, ``right`` and ``seconds`` (s) are copied beside it to look at. The
sweep's root seed is the bench's --seed, but no run draws from its SeedSequence: the plan
is seeded already. A case that raises is a row of verdict ``error`` (the bench goes on).

Kept benches (``--keep DIR``): ``DIR/rows.jsonl`` stays the bench's record, one row a line
with the bench's seed and number of cases (what the earlier code wrote, read the same way).
The sweep streams to ``DIR/sweep/`` (Parquet); whether it completes or is interrupted, its
rows are then moved to rows.jsonl and the folder removed (:func:`harvest`), so a rerun goes
on from rows.jsonl whatever else changed (--only, --doctor-jobs, the engine), and a DIR made
before the engine (rows.jsonl only) resumes as it did.
"""
from __future__ import annotations

import json
import shutil
from pathlib import Path

__all__ = ['run_case', 'bench_sweep', 'kept_rows', 'harvest', 'decode', 'parse_rows', 'SWEEP_DIR', 'LOG']

#: the sweep's folder inside the bench's DIR
SWEEP_DIR = 'sweep'
#: the kept bench's rows, one JSON object a line
LOG = 'rows.jsonl'


def _plain(o):
    return o.item() if hasattr(o, 'item') else str(o)


def run_case(spec: dict, seed) -> dict:
    """One bench case (the sweep's run function); `seed` is unused (the plan is seeded)."""
    from .bench import _star_independent
    row = _star_independent((spec['case'], spec['case_json'], spec['config'], spec['workdir'], spec['keep'],
                             spec['doctor_jobs']))
    line = json.dumps({'seed': spec['bench_seed'], 'n': spec['bench_cases'], **row}, default=_plain)
    return {'row_json': line, 'verdict': str(row['verdict']), 'right': bool(row['right']),
            'seconds': float(row['seconds'])}


def bench_sweep(plan: list, todo: list[int], seed: int, config: str, workdir: str, keep: bool, doctor_jobs: int):
    """The sweep of the plan's cases `todo` (indices), paths made absolute (a remote worker sees the same
    files); the cost of a case is its test's duration (s)."""
    from gmrt_sweep import Case, Sweep
    cases = []
    for i in todo:
        c = plan[i]
        key = f'case{i:03d}'
        spec = {'case': i, 'category': c.category, 'case_json': c.to_json(), 'config': str(Path(config).resolve()),
                'workdir': str(Path(workdir).resolve()), 'keep': bool(keep), 'doctor_jobs': int(doctor_jobs),
                'bench_seed': int(seed), 'bench_cases': len(plan)}
        cases.append(Case(key, spec, group=key, cost=float(c.test.get('duration', 60.0))))
    return Sweep('doctor-bench', 'gmrt_doctor.bench_sweep:run_case', cases, seed=int(seed))


def decode(table) -> list[str]:
    """The JSON rows of a sweep table (as rows.jsonl lines)."""
    return [str(s) for s in table.column('row_json').to_pylist()] if 'row_json' in table.column_names else []


def _sweep_lines(workdir: Path) -> list[str]:
    from gmrt_sweep import read_results
    folder = Path(workdir) / SWEEP_DIR
    return decode(read_results(folder)) if folder.is_dir() else []


def parse_rows(lines, plan_n: int, seed: int) -> list[dict]:
    """The rows of the bench (`plan_n` cases, `seed`) among JSON lines, the last of each case, sorted."""
    out = {}
    for line in lines:
        try:
            r = json.loads(line)
        except ValueError:
            continue                     # a line cut off by an interruption
        if r.pop('seed', None) == seed and r.pop('n', None) == plan_n and 0 <= r.get('case', -1) < plan_n:
            out[r['case']] = r
    return [out[k] for k in sorted(out)]


def kept_rows(workdir: Path, plan_n: int, seed: int) -> list[dict]:
    """The rows of the bench (`plan_n` cases, `seed`) kept in `workdir`: rows.jsonl, and the rows a sweep
    still running (or interrupted) saved in DIR/sweep/, sorted by case; read only."""
    log = Path(workdir) / LOG
    lines = log.read_text().splitlines() if log.exists() else []
    return parse_rows(lines + _sweep_lines(workdir), plan_n, seed)


def harvest(workdir: Path) -> int:
    """Move the rows saved in DIR/sweep/ to DIR/rows.jsonl (those not there yet), then remove DIR/sweep/.
    Returns the number of rows added."""
    workdir = Path(workdir)
    folder = workdir / SWEEP_DIR
    if not folder.is_dir():
        return 0
    log = workdir / LOG
    have = set()
    if log.exists():
        for line in log.read_text().splitlines():
            try:
                r = json.loads(line)
            except ValueError:
                continue
            have.add((r.get('seed'), r.get('n'), r.get('case')))
    new = []
    for line in _sweep_lines(workdir):
        r = json.loads(line)
        if (r.get('seed'), r.get('n'), r.get('case')) not in have:
            new.append(line)
    if new:
        cut = log.exists() and log.stat().st_size and not log.read_bytes().endswith(b'\n')
        with open(log, 'a') as fh:
            fh.write(('\n' if cut else '') + ''.join(line + '\n' for line in new))
            fh.flush()
    shutil.rmtree(folder, ignore_errors=True)
    return len(new)
