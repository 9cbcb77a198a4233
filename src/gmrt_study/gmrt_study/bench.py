"""`gmrt bench sweep`: the sweep engine's speed on this machine: LocalCluster, serial, and no engine.

The workload is the wind study's own run (gmrt_study.runs:run_case): the nominal antenna
tracking at sidereal rate in 20 km/h gusts of the record model, `--duration` simulated seconds
per run, the three controllers in turn, `--runs` runs. The same sweep runs once on an embedded
Dask LocalCluster (one single-threaded worker process per core, or `--workers`; forked from this
process when that is safe, see gmrt_sweep.forking) and then once in this process (``--engine
serial``), each into its own folder; the two result tables must be identical (the results do not
depend on the worker count). The cluster goes first so that its workers start as a command's
would: the run function imported, no run yet (after the serial leg they would inherit its warm
caches). A third leg, with no engine, measures what the machine itself allows: as many plain
processes as the cluster had workers (started with the workers' environment: one BLAS thread),
each given its share of the same runs (every n-th run of each controller), told to start
together once each has imported the run function, and timed from there.

Printed: runs_per_minute of each leg (the machine's: the sum of each process's own rate) and
s_per_run, the mean seconds inside one run (a run slower two at a time is the machine's loss);
speedup (cluster over serial); machine_speedup (the plain processes over serial: this VM's
ceiling for this workload, every engine cost left out); engine_efficiency = speedup /
machine_speedup (what the engine keeps of that ceiling); overhead_fraction (1 - time inside the
run function / (workers x wall time): start-up, imports, scheduling, result transfer, Parquet
streaming and the idle tail); the cluster's start-up time and how its workers started; and the
load average around each measurement (the machine is shared: quote it with the numbers).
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

__all__ = ['main', 'bench_sweep', 'bench_cases', 'machine_leg']

#: the environment of a spawned Dask worker that matters for speed (distributed's nanny.pre-spawn-environ)
WORKER_ENV = {'OMP_NUM_THREADS': '1', 'MKL_NUM_THREADS': '1', 'OPENBLAS_NUM_THREADS': '1'}


def bench_cases(n: int, duration: float):
    from gmrt_study.cli import build_parser, settings_from_args
    from gmrt_study.wind_study import GUST_STREAM, _base, _nominal_fields, conditions
    from gmrt_sweep import Case
    a = build_parser().parse_args(['--out', '-', '--antennas', '0', '--duration', str(duration)])
    st = settings_from_args(a)
    cond = conditions(st)[0]
    ant = _nominal_fields(st)
    cases = []
    per = [n // 3 + (1 if k < n % 3 else 0) for k in range(3)]      # grouped by controller: big tasks
    for c, m in zip(st.controllers, per):
        for g in range(m):
            spec = dict(_base(st, ant, c, cond), part='bench', condition=cond.name, speed_kmh=20.0, gust=g)
            cases.append(Case(f'bench/{c}/{g}', spec, seed_key=(GUST_STREAM, g), group=c,
                              cost=duration * (1.0 if c == 'classical' else 1.6)))
    return cases


def _load():
    return [round(x, 2) for x in os.getloadavg()]


def _steal() -> float:
    """vCPU steal jiffies so far (from /proc/stat), or nan."""
    try:
        with open('/proc/stat') as f:
            parts = f.readline().split()
        return float(parts[8])
    except (OSError, IndexError, ValueError):
        return float('nan')


def machine_leg(runs: int, duration: float, seed: int, processes: int) -> dict:
    """The bench's runs on `processes` plain processes side by side, no engine: this machine's ceiling.

    Process p runs every `processes`-th case of each controller (the same mix in each), from the
    moment all of them have imported the run function; each reports its own wall time and the
    seconds inside the run function. runs_per_minute is the sum of the processes' own rates (a
    process that ends first does not count the other's tail against the machine).
    """
    from gmrt_sweep import SweepError
    by_group: dict[str, list[int]] = {}
    for i, c in enumerate(bench_cases(runs, duration)):
        by_group.setdefault(c.group, []).append(i)
    shares = [[i for idx in by_group.values() for i in idx[p::processes]] for p in range(processes)]
    env = dict(os.environ, **WORKER_ENV)
    code = 'from gmrt_study.bench import _machine_child; _machine_child()'
    procs = [subprocess.Popen([sys.executable, '-c', code], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                              env=env, text=True) for _ in range(processes)]
    try:
        for p, share in zip(procs, shares):
            p.stdin.write(json.dumps({'runs': runs, 'duration': duration, 'seed': seed, 'indices': share}) + '\n')
            p.stdin.flush()
        for p in procs:                                  # each has imported the run function and built its runs
            if p.stdout.readline().strip() != 'ready':
                raise SweepError('the machine leg: a plain process did not start (its error is above)')
        for p in procs:
            p.stdin.write('go\n')
            p.stdin.flush()
        done = []
        for p in procs:
            line = p.stdout.readline()
            if not line:
                raise SweepError('the machine leg: a plain process died while running (its error is above)')
            done.append(json.loads(line))
        for p in procs:
            p.wait(timeout=60)
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
    for d in done:
        if d['error']:
            raise SweepError(f'the machine leg: run {d["error"]}')
    return {'processes': processes, 'wall_s': max(d['wall_s'] for d in done),
            'run_s': sum(d['run_s'] for d in done),
            'runs_per_minute': sum(60.0 * d['n'] / d['wall_s'] for d in done),
            's_per_run': sum(d['run_s'] for d in done) / sum(d['n'] for d in done),
            's_per_run_each': [d['run_s'] / d['n'] for d in done], 'env': WORKER_ENV}


def _machine_child() -> None:
    """One process of :func:`machine_leg` (reads its share on stdin, says ready, runs on 'go')."""
    try:
        _machine_child_run()
    except KeyboardInterrupt:          # Ctrl-C reaches the whole group: the bench says it, once
        sys.exit(130)


def _machine_child_run() -> None:
    from gmrt_sweep import Sweep, resolve
    from gmrt_sweep.tasks import Item, run_task
    job = json.loads(sys.stdin.readline())
    sweep = Sweep('bench sweep', 'gmrt_study.runs:run_case', bench_cases(job['runs'], job['duration']), job['seed'])
    items = [Item(i, sweep.cases[i].key, dict(sweep.cases[i].spec), sweep.seed_key(i), sweep.cases[i].cost)
             for i in job['indices']]
    resolve(sweep.fn)
    print('ready', flush=True)
    if sys.stdin.readline().strip() != 'go':        # the bench stopped before the start
        return
    t0 = time.perf_counter()
    res = run_task(sweep.fn, sweep.seed, items)
    wall = time.perf_counter() - t0
    err = next((f'{r.key}: {r.error}' for r in res.rows if r.error), '')
    print(json.dumps({'wall_s': wall, 'run_s': sum(r.run_s for r in res.rows), 'n': len(res.rows), 'error': err}),
          flush=True)


def bench_sweep(runs: int = 400, duration: float = 300.0, workers: int | None = None, seed: int = 0,
                progress: bool = True) -> dict:
    from gmrt_sweep import Engine, Sweep, run_sweep
    from gmrt_sweep.executors import cpu_count
    from gmrt_sweep.forking import blas_threads
    sweep = Sweep('bench sweep', 'gmrt_study.runs:run_case', bench_cases(runs, duration), seed)
    out = {'runs': runs, 'simulated_s_per_run': duration, 'cpus': cpu_count()}
    ticks = os.sysconf('SC_CLK_TCK') if hasattr(os, 'sysconf') else 100
    legs = {}
    # the cluster first: its workers fork from this process as a command's would, having imported the run
    # function but run nothing (after the serial leg they would inherit its warm caches: designs, numba)
    with tempfile.TemporaryDirectory(prefix='gmrt-bench-sweep-') as tmp:
        tables = {}
        for name, eng in (('local_cluster', Engine('dask', workers=workers)), ('serial', Engine('serial'))):
            load0, st0 = _load(), _steal()
            r = run_sweep(sweep, Path(tmp) / name, eng, progress=progress, label=f'bench sweep ({name})')
            legs[name] = {'workers': r.workers, 'wall_s': r.wall_s, 'run_s': r.run_s,
                          's_per_run': r.run_s / max(1, r.ran), 'runs_per_minute': r.runs_per_minute,
                          'overhead_fraction': r.overhead_fraction,
                          'startup_s': r.startup_s, 'teardown_s': r.teardown_s,
                          'loadavg_before': load0, 'loadavg_after': _load(),
                          'steal_s': (_steal() - st0) / ticks}
            if name == 'local_cluster':
                legs[name]['start_method'] = r.start_method
            else:
                legs[name]['blas_threads'] = max(blas_threads().values(), default=0)
            tables[name] = r.table.drop_columns(['_run_s', '_worker'])
        out['identical'] = tables['serial'].equals(tables['local_cluster'])
    load0, st0 = _load(), _steal()
    m = machine_leg(runs, duration, seed, legs['local_cluster']['workers'])
    legs['machine'] = dict(m, loadavg_before=load0, loadavg_after=_load(), steal_s=(_steal() - st0) / ticks)
    out['engines'] = {k: legs[k] for k in ('serial', 'local_cluster', 'machine')}
    out['order'] = list(legs)
    s, c = legs['serial'], legs['local_cluster']
    out['runs_per_minute'] = {'serial': s['runs_per_minute'], 'local_cluster': c['runs_per_minute'],
                              'machine': m['runs_per_minute']}
    out['speedup'] = c['runs_per_minute'] / s['runs_per_minute']
    out['machine_speedup'] = m['runs_per_minute'] / s['runs_per_minute']
    out['engine_efficiency'] = out['speedup'] / out['machine_speedup']
    out['overhead_fraction'] = c['overhead_fraction']
    out['targets'] = {'speedup': '>= 1.8 on 2 cores', 'overhead_fraction': '<= 0.05'}
    return out


def main(argv=None) -> int:
    from gmrt_sweep import Interrupted, SweepError
    ap = argparse.ArgumentParser(prog='gmrt bench sweep', description=__doc__.split('\n')[0])
    ap.add_argument('--runs', type=int, default=400, help='runs in the sweep (default 400)')
    ap.add_argument('--duration', type=float, default=300.0, help='simulated seconds per run (default 300)')
    ap.add_argument('--workers', type=int, default=None, help='LocalCluster workers (default: one per core)')
    ap.add_argument('--json', action='store_true', help='print the result as JSON')
    a = ap.parse_args(argv)
    from gmrt_common.cli_numbers import number
    from gmrt_study.cli import MAX_RUN_S
    number('--runs', a.runs, ge=1, le=100000, integer=True)
    number('--duration', a.duration, gt=30, le=MAX_RUN_S, unit='s', note='simulated seconds per run, past the '
           '30 s warm-up')
    number('--workers', a.workers, ge=1, le=256, integer=True, note='LocalCluster worker processes')
    try:
        res = bench_sweep(a.runs, a.duration, a.workers)
    except (Interrupted, KeyboardInterrupt):      # its folders are temporary: nothing to resume
        print('gmrt bench sweep: interrupted; the bench keeps nothing (run it again from the start)', file=sys.stderr)
        return 130
    except SweepError as exc:
        print(f'gmrt bench sweep: {exc}', file=sys.stderr)
        return 1
    if a.json:
        print(json.dumps(res, indent=1))
    else:
        s, c, m = res['engines']['serial'], res['engines']['local_cluster'], res['engines']['machine']
        print(f'{res["runs"]} runs of {res["simulated_s_per_run"]:g} s (wind study, 20 km/h):')
        print(f'  serial:        {s["runs_per_minute"]:.1f} runs/min, wall {s["wall_s"]:.1f} s, load {s["loadavg_before"]}')
        print(f'  LocalCluster:  {c["runs_per_minute"]:.1f} runs/min on {c["workers"]} workers, wall {c["wall_s"]:.1f} s, '
              f'overhead {100 * c["overhead_fraction"]:.1f} %, workers {c["start_method"] or "remote"}, '
              f'load {c["loadavg_before"]}')
        print(f'  no engine:     {m["runs_per_minute"]:.1f} runs/min on {m["processes"]} plain processes, '
              f'wall {m["wall_s"]:.1f} s, load {m["loadavg_before"]}')
        print(f'  speed-up {res["speedup"]:.2f}x (target >= 1.8) of the machine\'s {res["machine_speedup"]:.2f}x '
              f'(engine efficiency {100 * res["engine_efficiency"]:.0f} %), results identical: {res["identical"]}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
