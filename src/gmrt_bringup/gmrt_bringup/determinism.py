"""`gmrt bench determinism [--runs 20] [--scenario F] [--duration S] [--load N] [--json F]`.

Runs one scenario N times as an unpaced lockstep graph (`gmrt up --fast
--record`, each run on a ROS domain of its own), re-simulates every bag with
`gmrt replay` and compares every bag with the first one, field by field. The
check of issue 10: twenty unpaced runs, all re-simulating bit-identically,
all bags equal. ``--load N`` runs N busy loops beside it (the machine loaded,
as a shared CI machine is). Exit 1 if any run differs.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

__all__ = ['main', 'data_topics', 'bags_equal', 'busy_loops']

ROOT = Path(os.environ.get('GMRT_ROOT', Path(__file__).resolve().parents[3]))


def data_topics(bag: dict) -> dict:
    """The data of a bag: every topic but the statuses, events and /clock (wall-clock dependent or
    bookkeeping)."""
    return {t: d for t, d in bag.items() if not t.endswith('/status') and t not in ('/clock', 'events')}


def bags_equal(a: dict, b: dict) -> list[str]:
    """Topics (or topic.field) where two read bags differ; [] if they are equal field by field."""
    out = []
    for t in sorted(set(a) | set(b)):
        if t not in a or t not in b:
            out.append(t)
            continue
        x, y = a[t], b[t]
        for f in sorted(set(x) | set(y)):
            if f not in x or f not in y or len(x[f]) != len(y[f]):
                out.append(f'{t}.{f}')
            elif x[f].dtype == object or y[f].dtype == object:
                if [np.asarray(v).tolist() for v in x[f]] != [np.asarray(v).tolist() for v in y[f]]:
                    out.append(f'{t}.{f}')
            elif not np.array_equal(x[f], y[f]):
                out.append(f'{t}.{f}')
    return out


def busy_loops(n: int) -> list[subprocess.Popen]:
    """`n` processes that each keep one core busy (ended by the caller)."""
    return [subprocess.Popen([sys.executable, '-c', 'while True: pass']) for _ in range(n)]


#: the most runs one call makes (each is a graph of processes and a bag)
MAX_RUNS = 1000
#: the most busy loops (each a process keeping a core busy)
MAX_LOAD = 64


def _check(args) -> None:
    """The numbers and the scenario, as `gmrt up` would load them, before any run (InputError: one line)."""
    from gmrt_common.cli_numbers import number
    from gmrt_sim.graph_scenario import MAX_DURATION, ScenarioError, load_scenario
    number('--runs', args.runs, ge=1, le=MAX_RUNS, integer=True)
    number('--load', args.load, ge=0, le=MAX_LOAD, integer=True, note='busy loops beside the runs, one core each')
    number('--duration', args.duration, gt=0, le=MAX_DURATION, unit='s of sim time')
    sc = load_scenario(args.scenario)           # ScenarioError (an InputError): the scenario's own line
    if args.duration is not None:
        sc = sc.with_(duration=float(args.duration))
    if sc.duration_problem():
        raise ScenarioError(f'--duration: {sc.duration_problem()}' if args.duration is not None
                            else f'{args.scenario}: {sc.duration_problem()}')


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='gmrt bench determinism', description=__doc__.split('\n\n')[0])
    ap.add_argument('--runs', type=int, default=20, help='number of runs (default 20)')
    ap.add_argument('--scenario', default=str(ROOT / 'config' / 'scenarios' / 'velocity_step.yaml'))
    ap.add_argument('--duration', type=float, help='override the scenario duration (s of sim time)')
    ap.add_argument('--load', type=int, default=0, metavar='N', help='busy loops beside the runs (default 0)')
    ap.add_argument('--out', help='keep the bags here (default: a temporary directory, removed)')
    ap.add_argument('--json', metavar='FILE', help='write the results as JSON')
    args = ap.parse_args(argv)
    _check(args)
    from gmrt_bringup.bag import read_bag
    from gmrt_bringup.replay import replay
    from gmrt_common.progress import Progress
    tmp = None if args.out else tempfile.TemporaryDirectory(prefix='gmrt-determinism-')
    out = Path(args.out or tmp.name)
    out.mkdir(parents=True, exist_ok=True)
    load = busy_loops(args.load)
    rows, first = [], None
    interrupted = False
    t0 = time.monotonic()
    try:
        with Progress('determinism', total=args.runs) as bar:
            for i in range(args.runs):
                bag = out / f'run{i + 1:02d}'
                cmd = [sys.executable, '-m', 'gmrt_analysis.cli', 'up', args.scenario, '--fast', '--record', str(bag),
                       '--run-dir', str(out / f'logs{i + 1:02d}')]
                if args.duration is not None:
                    cmd += ['--duration', repr(float(args.duration))]
                w0 = time.monotonic()
                res = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
                wall = time.monotonic() - w0
                row = {'run': i + 1, 'exit': res.returncode, 'wall_s': round(wall, 1)}
                if bag.exists():
                    _, _, diff, _ = replay(bag)
                    row['resimulates'] = all(r['identical'] for r in diff)
                    row['differing_signals'] = [f"{r['topic']}.{r['field']}" for r in diff if not r['identical']]
                    data = data_topics(read_bag(bag))
                    if first is None:
                        first = data
                    row['differs_from_run_1'] = bags_equal(first, data)
                else:
                    row.update(resimulates=False, differing_signals=['no bag'], differs_from_run_1=['no bag'])
                    row['stderr'] = res.stderr[-2000:]
                rows.append(row)
                bar.update(i + 1, f'run {i + 1}')
    except KeyboardInterrupt:
        print(f'gmrt bench determinism: interrupted after {len(rows)} of {args.runs} runs', file=sys.stderr)
        interrupted = True
    finally:
        for p in load:
            p.kill()
            p.wait()
        if tmp is not None:
            tmp.cleanup()
    total = time.monotonic() - t0
    load_avg = os.getloadavg()[0] if hasattr(os, 'getloadavg') else float('nan')
    print(f'{"run":>4s} {"exit":>5s} {"wall s":>7s}  re-simulates  equal to run 1')
    for r in rows:
        eq = 'yes' if not r['differs_from_run_1'] else 'no: ' + ', '.join(r['differs_from_run_1'][:4])
        rs = 'yes' if r['resimulates'] else 'no: ' + ', '.join(r['differing_signals'][:4])
        print(f'{r["run"]:4d} {r["exit"]:5d} {r["wall_s"]:7.1f}  {rs:12s}  {eq}')
    for r in rows:
        if 'stderr' in r:                         # a run that left no bag: why, in the run's own last line
            last = next((ln for ln in reversed(r['stderr'].splitlines()) if ln.strip()), '(no output)')
            print(f'run {r["run"]}: gmrt up exited {r["exit"]}: {last}')
    ok_sim = sum(r['resimulates'] for r in rows)
    ok_eq = sum(not r['differs_from_run_1'] for r in rows)
    ok_exit = sum(r['exit'] == 0 for r in rows)
    print(f'\n{ok_sim} of {len(rows)} runs re-simulate bit-identically; {ok_eq} of {len(rows)} bags equal to the '
          f'first; {ok_exit} of {len(rows)} exited 0 ({total:.0f} s, {args.load} busy loops beside, '
          f'load average {load_avg:.1f})')
    if args.json:
        Path(args.json).write_text(json.dumps({'scenario': args.scenario, 'load': args.load, 'runs': rows,
                                               'load_average': load_avg, 'seconds': total}, indent=2))
    if interrupted:
        return 130
    return 0 if ok_sim == ok_eq == ok_exit == len(rows) else 1


if __name__ == '__main__':
    sys.exit(main())
