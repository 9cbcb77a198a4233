"""`gmrt bench sweep`: the sweep engine's speed on this machine, serial against the LocalCluster.

The workload is the wind study's own run (gmrt_study.runs:run_case): the nominal antenna
tracking at sidereal rate in 20 km/h gusts of the record model, `--duration` simulated seconds
per run, the three controllers in turn, `--runs` runs. The same sweep runs once in this
process (``--engine serial``) and once on an embedded Dask LocalCluster (one single-threaded
worker process per core, or `--workers`), each into its own folder; the two result tables
must be identical (the results do not depend on the worker count).

Printed: runs_per_minute of each, speedup (cluster over serial), overhead_fraction
(1 - time inside the run function / (workers x wall time): start-up, imports, scheduling,
result transfer, Parquet streaming and the idle tail), the cluster's start-up time, and the
load average around each measurement (the machine is shared: quote it with the numbers).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

__all__ = ['main', 'bench_sweep', 'bench_cases']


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


def bench_sweep(runs: int = 400, duration: float = 300.0, workers: int | None = None, seed: int = 0,
                progress: bool = True) -> dict:
    from gmrt_sweep import Engine, Sweep, run_sweep
    from gmrt_sweep.executors import cpu_count
    sweep = Sweep('bench sweep', 'gmrt_study.runs:run_case', bench_cases(runs, duration), seed)
    out = {'runs': runs, 'simulated_s_per_run': duration, 'cpus': cpu_count(), 'engines': {}}
    with tempfile.TemporaryDirectory(prefix='gmrt-bench-sweep-') as tmp:
        tables = {}
        for name, eng in (('serial', Engine('serial')), ('local_cluster', Engine('dask', workers=workers))):
            load0, st0 = _load(), _steal()
            r = run_sweep(sweep, Path(tmp) / name, eng, progress=progress, label=f'bench sweep ({name})')
            ticks = os.sysconf('SC_CLK_TCK') if hasattr(os, 'sysconf') else 100
            out['engines'][name] = {'workers': r.workers, 'wall_s': r.wall_s, 'run_s': r.run_s,
                                    'runs_per_minute': r.runs_per_minute,
                                    'overhead_fraction': r.overhead_fraction,
                                    'startup_s': r.startup_s, 'teardown_s': r.teardown_s,
                                    'loadavg_before': load0, 'loadavg_after': _load(),
                                    'steal_s': (_steal() - st0) / ticks}
            tables[name] = r.table.drop_columns(['_run_s', '_worker'])
        out['identical'] = tables['serial'].equals(tables['local_cluster'])
    s, c = out['engines']['serial'], out['engines']['local_cluster']
    out['runs_per_minute'] = {'serial': s['runs_per_minute'], 'local_cluster': c['runs_per_minute']}
    out['speedup'] = c['runs_per_minute'] / s['runs_per_minute']
    out['overhead_fraction'] = c['overhead_fraction']
    out['targets'] = {'speedup': '>= 1.8 on 2 cores', 'overhead_fraction': '<= 0.05'}
    return out


def main(argv=None) -> int:
    from gmrt_sweep import SweepError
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
    except SweepError as exc:
        print(f'gmrt bench sweep: {exc}', file=sys.stderr)
        return 1
    if a.json:
        print(json.dumps(res, indent=1))
    else:
        s, c = res['engines']['serial'], res['engines']['local_cluster']
        print(f'{res["runs"]} runs of {res["simulated_s_per_run"]:g} s (wind study, 20 km/h):')
        print(f'  serial:        {s["runs_per_minute"]:.1f} runs/min, wall {s["wall_s"]:.1f} s, load {s["loadavg_before"]}')
        print(f'  LocalCluster:  {c["runs_per_minute"]:.1f} runs/min on {c["workers"]} workers, wall {c["wall_s"]:.1f} s, '
              f'overhead {100 * c["overhead_fraction"]:.1f} %, load {c["loadavg_before"]}')
        print(f'  speed-up {res["speedup"]:.2f}x (target >= 1.8), results identical: {res["identical"]}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
