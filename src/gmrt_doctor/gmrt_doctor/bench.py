"""``gmrt doctor-bench --cases N --seed S [--json]``: the doctor on recordings with concealed effects.

Each case draws an effect type (a stratified random order over the ten
candidates and ``none``) and a magnitude (:mod:`.truth`), simulates the
truth on the bench's test, measures it with noise (:func:`.truth.synthesize`),
writes the recording to a bag in a scratch directory, and diagnoses *the
file* with the nominal config: the truth never leaves this module.

Figures (``--json`` keys in brackets):

* confusion matrix truth x verdict [confusion];
* top-1 accuracy over the cases with an effect [top1_accuracy];
* share of the null cases answered ``none`` [null_none_rate];
* median relative error of the winning effect's magnitude when the verdict is
  right [median_param_error] (and the share within 20 %);
* median held-out NRMSE after / before over the cases with an effect, the
  verdict's hypothesis (1.0 when the verdict is ``none``) [median_heldout_ratio].
"""
from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

__all__ = ['run_case', 'run_bench', 'summarize', 'param_error', 'main']


def _sequence(n: int, rng: np.random.Generator) -> list[str]:
    from .truth import EFFECT_KINDS
    out: list[str] = []
    while len(out) < n:
        out += [str(k) for k in rng.permutation(EFFECT_KINDS)]
    return out[:n]


def param_error(truth, hyp: dict, p_nominal) -> float:
    """Relative error of the fitted magnitude against the truth's (see docs/doctor.md)."""
    from gmrt_common.params import replace
    from gmrt_velocity_loop.bandwidth import effective
    prm = hyp['params']
    e = truth.effect
    if e == 'coulomb_friction':
        return abs(prm['T_c'] - truth.magnitude) / truth.magnitude
    if e == 'backlash':
        return abs(prm['width'] - truth.magnitude) / truth.magnitude
    if e == 'current_loop_bandwidth':
        g_true = effective(replace(p_nominal, truth.changes)).current_loop.forward_gain
        return abs(prm['forward_gain'] - g_true) / g_true
    if e == 'current_saturation':
        return abs(prm['I_max'] - truth.magnitude) / truth.magnitude
    if e == 'quantization':
        lsb = 2.0 * math.pi / (1 << int(prm['encoder_bits']))
        return abs(lsb - truth.magnitude) / truth.magnitude
    if e == 'delay':
        return abs(prm['seconds'] - truth.magnitude) / truth.magnitude
    # parameter deviations: error of the fitted deviation of the parameter the truth moved
    grp, leaf = truth.key.split('.')
    nominal = getattr(getattr(p_nominal, grp), leaf)
    fitted_dev = prm[leaf] / nominal - 1.0
    return abs(fitted_dev - truth.magnitude) / abs(truth.magnitude)


def run_case(i: int, effect: str, seed: int, config: str, test: str, workdir: str, keep: bool = False) -> dict:
    """One bench case: draw, simulate, write, diagnose from the file. Returns a JSON-ready row."""
    from gmrt_common.params import load_params, replace
    from .bagio import read_recording, write_recording
    from .diagnose import diagnose
    from .threads import single_threaded_blas
    from .truth import draw_truth, synthesize
    single_threaded_blas()
    p = load_params(config)
    rng = np.random.default_rng([seed, i])
    truth = draw_truth(p, effect, rng)
    p_truth = replace(p, truth.changes) if truth.changes else p
    rec = synthesize(p_truth, test, rng)
    path = Path(workdir) / f'case{i:03d}'
    write_recording(rec, path, description=f'doctor-bench case {i}')
    del rec, p_truth                     # the doctor gets the file and the nominal config only
    t0 = time.monotonic()
    rec2 = read_recording(path, motor_only=p.sim.load == 'motor_only')
    d = diagnose(rec2, p)
    seconds = time.monotonic() - t0
    js = d.as_json()
    hyp = next((h for h in js['hypotheses'] if h['effect'] == d.verdict), None)
    row = {'case': i, 'truth': truth.effect, 'truth_describe': truth.describe, 'verdict': d.verdict,
           'seconds': seconds, 'simulations': d.n_sims,
           'ranking': [h['effect'] for h in js['hypotheses']][:3]}
    if truth.effect != 'none':
        if hyp is not None:
            row['heldout_ratio'] = hyp['heldout_nrmse_after'] / hyp['heldout_nrmse_before'] \
                if hyp['heldout_nrmse_before'] > 0 else 1.0
        else:
            row['heldout_ratio'] = 1.0
        if d.verdict == truth.effect:
            row['param_error'] = param_error(truth, hyp, p)
            row['params'] = hyp['params']
        # how the true effect fared, whatever the verdict
        th = next((h for h in js['hypotheses'] if h['effect'] == truth.effect), None)
        if th is not None:
            row['truth_rank'] = [h['effect'] for h in js['hypotheses']].index(truth.effect) + 1
            row['truth_significant'] = th['significant']
    if not keep:
        shutil.rmtree(path, ignore_errors=True)
    return row


def summarize(rows: list[dict]) -> dict:
    from .truth import EFFECT_KINDS
    labels = list(EFFECT_KINDS)
    conf = {t: {v: 0 for v in labels} for t in labels}
    for r in rows:
        conf[r['truth']][r['verdict']] += 1
    eff = [r for r in rows if r['truth'] != 'none']
    null = [r for r in rows if r['truth'] == 'none']
    errs = [r['param_error'] for r in eff if 'param_error' in r]
    ratios = [r['heldout_ratio'] for r in eff]
    secs = [r['seconds'] for r in rows]
    return {
        'cases': len(rows),
        'confusion': {t: {v: n for v, n in row.items() if n} for t, row in conf.items() if any(row.values())},
        'top1_accuracy': float(np.mean([r['verdict'] == r['truth'] for r in eff])) if eff else None,
        'null_none_rate': float(np.mean([r['verdict'] == 'none' for r in null])) if null else None,
        'median_param_error': float(np.median(errs)) if errs else None,
        'param_within_20pct': float(np.mean(np.asarray(errs) <= 0.2)) if errs else None,
        'median_heldout_ratio': float(np.median(ratios)) if ratios else None,
        'overall_accuracy': float(np.mean([r['verdict'] == r['truth'] for r in rows])) if rows else None,
        'median_seconds': float(np.median(secs)) if secs else None,
        'max_seconds': float(np.max(secs)) if secs else None,
        'rows': rows,
    }


def run_bench(cases: int, seed: int, config: str, test: str = 'composite', jobs: int = 1,
              keep: str | None = None, progress=None) -> dict:
    rng = np.random.default_rng(seed)
    seq = _sequence(cases, rng)
    workdir = keep or tempfile.mkdtemp(prefix='doctor-bench-')
    Path(workdir).mkdir(parents=True, exist_ok=True)
    rows = []
    tick = progress or (lambda done, note='': None)
    try:
        if jobs > 1:
            import multiprocessing as mp
            ctx = mp.get_context('spawn')
            with ctx.Pool(jobs) as pool:
                futs = [pool.apply_async(run_case, (i, e, seed, config, test, workdir, keep is not None))
                        for i, e in enumerate(seq)]
                for f in futs:
                    rows.append(f.get())
                    tick(len(rows), rows[-1]['truth'])
        else:
            for i, e in enumerate(seq):
                rows.append(run_case(i, e, seed, config, test, workdir, keep is not None))
                tick(len(rows), rows[-1]['truth'])
    finally:
        if keep is None:
            shutil.rmtree(workdir, ignore_errors=True)
    rows.sort(key=lambda r: r['case'])
    return summarize(rows)


def _print(s: dict, stream=sys.stdout) -> None:
    from .truth import EFFECT_KINDS
    labels = [k for k in EFFECT_KINDS]
    short = {k: k[:6] for k in labels}
    short.update({'current_loop_bandwidth': 'clbw', 'current_saturation': 'isat', 'coulomb_friction': 'fric',
                  'quantization': 'quant', 'motor_resistance': 'R_m', 'torque_constant': 'K_t',
                  'stiffness': 'stiff', 'inertia': 'inert', 'backlash': 'blash', 'delay': 'delay', 'none': 'none'})
    print(f"doctor-bench: {s['cases']} cases", file=stream)
    print('confusion (rows: truth, columns: verdict)', file=stream)
    print(f"{'':24s}" + ''.join(f'{short[v]:>7s}' for v in labels), file=stream)
    for t in labels:
        row = s['confusion'].get(t)
        if not row:
            continue
        print(f'{t:24s}' + ''.join(f"{row.get(v, 0) or '.':>7}" for v in labels), file=stream)

    def pct(x):
        return 'n/a' if x is None else f'{100 * x:.1f} %'
    print(f"top-1 accuracy (cases with an effect): {pct(s['top1_accuracy'])}", file=stream)
    print(f"null cases answered none:              {pct(s['null_none_rate'])}", file=stream)
    print(f"median parameter error (right verdict): {pct(s['median_param_error'])}"
          f"  ({pct(s['param_within_20pct'])} within 20 %)", file=stream)
    print(f"median held-out NRMSE after/before:    "
          f"{'n/a' if s['median_heldout_ratio'] is None else format(s['median_heldout_ratio'], '.3f')}", file=stream)
    print(f"diagnosis time: median {s['median_seconds']:.1f} s, max {s['max_seconds']:.1f} s", file=stream)
    wrong = [r for r in s['rows'] if r['verdict'] != r['truth']]
    for r in wrong:
        print(f"  case {r['case']}: {r['truth_describe']} -> {r['verdict']} (ranking {', '.join(r['ranking'])})",
              file=stream)


def main(argv: list[str] | None = None) -> int:
    from gmrt_common.params import ParamError, load_params
    from gmrt_common.progress import Progress
    from .signals import TESTS
    from .threads import single_threaded_blas
    ap = argparse.ArgumentParser(prog='gmrt doctor-bench', description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--cases', type=int, default=44, help='number of cases (default 44: four of each kind)')
    ap.add_argument('--seed', type=int, default=0, help='random seed (default 0)')
    ap.add_argument('--json', action='store_true', help='print the figures as JSON')
    ap.add_argument('--config', default=None, help='nominal parameter file (default config/azimuth.yaml)')
    ap.add_argument('--test', default='composite', choices=sorted(TESTS), help="the test recorded (default composite)")
    ap.add_argument('--jobs', type=int, default=1, help='cases diagnosed in parallel (default 1)')
    ap.add_argument('--keep', default=None, metavar='DIR', help='keep the recordings in DIR')
    args = ap.parse_args(argv)
    if args.cases < 1:
        ap.error('--cases must be at least 1')
    config = args.config or str(Path(os.environ.get('GMRT_ROOT', os.getcwd())) / 'config' / 'azimuth.yaml')
    try:
        load_params(config)
    except ParamError as exc:
        print(f'gmrt doctor-bench: {exc}', file=sys.stderr)
        return 2
    single_threaded_blas()
    with Progress('doctor-bench', total=args.cases) as bar:
        s = run_bench(args.cases, args.seed, config, args.test, args.jobs, args.keep,
                      progress=lambda done, note='': bar.update(done, note))
    if args.json:
        out = {k: v for k, v in s.items() if k != 'rows'}
        out['cases_detail'] = s['rows']
        print(json.dumps(out, indent=2, default=float))
    else:
        _print(s)
    return 0


if __name__ == '__main__':
    sys.exit(main())
