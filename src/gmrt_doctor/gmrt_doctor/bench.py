"""``gmrt doctor-bench --cases N --seed S [--truth independent|model] [--json]``: the doctor on
recordings with concealed effects.

``--truth independent`` (the default) draws its cases from :mod:`gmrt_truth`,
a simulator of its own (its own equations in physical variables, its own
integration, every effect in several physical forms other than the doctor's,
its own test signals, DAQ noise, mains, channel skew and sample conventions,
its own bag writer): the doctor recognises physics in a recording it did not
make, or it does not. The mix: 70 % single effects stratified over family x
form, 10 % null, 10 % two effects of different families, 10 % effects outside
the library. Figures (``--json`` keys):

* ``top1_accuracy``: single effects, the verdict names the truth's family;
* ``null_none_rate``: null cases answered ``none``;
* ``median_param_error``: the truth's physical parameter (measured on the
  truth itself, e.g. its closed current loop's bandwidth) against the
  reported one, over the right single verdicts;
* ``two_effect_both_rate``: both families among the effects found;
* ``out_of_library_honest_rate``: an effect outside the library not named as
  a library effect (``unexplained``, or ``none`` when it is too small to see);
* ``by_form``: accuracy per family and form; ``median_seconds``: per diagnosis;
* ``top1_or_indistinguishable``, ``two_effect_both_or_indistinguishable``: the
  same, also counting a truth family the doctor reported it cannot tell an
  effect found from on that recording (``indistinguishable_from``: an in-loop
  current sense and K_t on a ramp), never in place of the strict rates.

The independent-truth cases run on the sweep engine (gmrt_sweep, :mod:`.bench_sweep`): an
embedded Dask LocalCluster by default (``--jobs N`` or ``--workers N`` workers, one per core
otherwise), an existing cluster with ``--scheduler ADDRESS``, or ``--engine serial``; the rows
are the same whatever the engine and worker count (bar the seconds).

``--truth model`` is the earlier bench, named for what it is: the truth is
the fitting model itself with one effect in the candidate's own
parametrisation (:mod:`.truth`). It proves the search, not the diagnosis.

Model-truth figures (``--json`` keys in brackets):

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
import fcntl
import json
import math
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

__all__ = ['run_case', 'run_bench', 'summarize', 'param_error', 'main', 'BenchBusy']


class BenchBusy(RuntimeError):
    """Another doctor-bench writes to the --keep directory."""


def claim_dir(workdir: Path) -> int:
    """Hold `workdir` (an flock on DIR/.bench.lock for the process's life): two benches on one --keep DIR
    would each remake the other's half-written cases and write each other's rows. Returns the lock's fd."""
    path = Path(workdir) / '.bench.lock'
    fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        try:
            pid = path.read_text().strip() or '?'
        except OSError:
            pid = '?'
        raise BenchBusy(f'{workdir} is in use by another gmrt doctor-bench (pid {pid}); wait for it to finish '
                        f'or give another --keep DIR') from None
    os.ftruncate(fd, 0)
    os.write(fd, f'{os.getpid()}\n'.encode())
    return fd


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
    try:
        return _param_error(truth, prm, e, p_nominal)
    except KeyError:          # the family's best form is not the truth's parametrisation
        return 1.0


def _param_error(truth, prm, e, p_nominal) -> float:
    from gmrt_common.params import replace
    from gmrt_velocity_loop.bandwidth import effective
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


# ------------------------------------------------------------------ the independent truth
#: the truth's physical parameter -> the doctor's reported one (relative error), by family
_PHYSICAL = {'coulomb_friction': 'T_c', 'backlash': 'width', 'current_loop_bandwidth': 'bandwidth_hz',
             'current_saturation': 'I_max', 'delay': 'seconds'}


def independent_param_error(truth_effect: dict, found: dict, p_nominal) -> float | None:
    """Relative error of the doctor's physical parameter against the truth's (docs/doctor.md "The bench")."""
    phys = truth_effect.get('physical') or {}
    prm = found.get('params') or {}
    fam = truth_effect['family']
    if 'parameter' in phys and 'deviation' in phys:            # a parameter off its configured value
        key = phys['parameter']
        dev = float(phys['deviation'])
        if key in prm and dev:
            grp = {'J_uc': 'mechanics', 'J_c': 'mechanics', 'K_ad': 'mechanics', 'K_gp': 'mechanics',
                   'K_mg': 'mechanics'}.get(key, 'motor')
            nominal = float(getattr(getattr(p_nominal, grp), key))
            return abs((prm[key] / nominal - 1.0) - dev) / abs(dev)
        return 1.0 if dev else None                            # the doctor moved another parameter
    if fam in _PHYSICAL and _PHYSICAL[fam] in phys and _PHYSICAL[fam] in prm:
        k = _PHYSICAL[fam]
        return abs(prm[k] - phys[k]) / abs(phys[k]) if phys[k] else None
    if fam == 'quantization' and 'encoder_bits' in phys and 'encoder_bits' in prm:
        return abs(2.0 ** -prm['encoder_bits'] - 2.0 ** -phys['encoder_bits']) / 2.0 ** -phys['encoder_bits']
    if 'gain' in phys and 'gain' in prm:
        dev = phys['gain'] - 1.0
        return abs((prm['gain'] - 1.0) - dev) / abs(dev) if dev else None
    if 'offset_V' in phys and 'offset' in prm:
        return abs(prm['offset'] - phys['offset_V']) / abs(phys['offset_V']) if phys['offset_V'] else None
    return None


def run_case_independent(i: int, case_json: str, config: str, workdir: str, keep: bool = False,
                         doctor_jobs: int = 1) -> dict:
    """One independent-truth case: simulate with gmrt_truth, write its bag, diagnose the file (with
    `doctor_jobs` worker processes, as ``gmrt doctor --jobs``)."""
    import gmrt_truth
    from gmrt_common.params import load_params
    from .bagio import read_recording
    from .diagnose import diagnose
    from .effects import FAMILIES
    from .threads import single_threaded_blas
    single_threaded_blas()
    p = load_params(config)
    case = gmrt_truth.Case.from_json(case_json)
    bag = Path(workdir) / f'case{i:03d}'
    truth = gmrt_truth.simulate_case(case, config, str(bag), visibility=True)
    t0 = time.monotonic()
    rec = read_recording(bag, motor_only=p.sim.load == 'motor_only')
    d = diagnose(rec, p, jobs=doctor_jobs)
    seconds = time.monotonic() - t0
    js = d.as_json()
    found = js['effects']
    fams = [e['effect'] for e in found]
    tf = [e['family'] for e in truth['effects']]
    row = {'case': i, 'category': truth['category'], 'truth': [f"{e['family']}/{e['form']}" for e in truth['effects']]
           + [f"out_of_library/{e['form']}" for e in truth.get('out_of_library', [])],
           'truth_describe': '; '.join(e['description'] for e in truth['effects'] + truth.get('out_of_library', [])),
           'test': truth.get('test_kind'), 'verdict': d.verdict, 'found': [f"{e['effect']}/{e['form']}" for e in found],
           'explained_share': js.get('explained_share'), 'seconds': seconds, 'simulations': d.n_sims,
           'doctor_jobs': doctor_jobs, 'truth_seconds': truth.get('seconds'),
           # each effect's signature in the recording (oracle snr, best channel; gmrt_truth.visibility)
           'visibility': {v['effect']: round(v['best_snr'], 2) for v in truth.get('visibility', [])}}
    row['visible'] = all(v['visible'] for v in truth.get('visibility', []))
    # families the doctor said it cannot tell its effects from (on this recording)
    row['indistinguishable'] = sorted({f for e in found for f in e.get('indistinguishable_from', [])} - set(fams))
    row['found_indistinguishable'] = [list(e.get('indistinguishable_from', [])) for e in found]
    cat = truth['category']
    if cat == 'single':
        row['right'] = d.verdict == tf[0]
        row['right_or_indistinguishable'] = row['right'] or (
            bool(found) and d.verdict == found[0]['effect'] and tf[0] in found[0].get('indistinguishable_from', []))
        if row['right']:
            row['param_error'] = independent_param_error(truth['effects'][0], found[0], p)
            row['params'] = found[0]['params']
            row['physical'] = truth['effects'][0].get('physical')
    elif cat == 'none':
        row['right'] = d.verdict == 'none'
    elif cat == 'two':
        row['right'] = set(tf) <= set(fams)
        row['one_of_two'] = bool(set(tf) & set(fams))
        row['right_or_indistinguishable'] = _matched(tf, found)
    else:
        row['right'] = d.verdict not in FAMILIES
    if not keep:
        shutil.rmtree(bag, ignore_errors=True)
    return row


def _matched(truth_families: list[str], found: list[dict]) -> bool:
    """Each truth family matched to an effect found of its own, one to one: the same family, or one that
    effect was reported indistinguishable from."""
    import itertools
    def fits(fam, e):
        return e['effect'] == fam or fam in e.get('indistinguishable_from', [])
    return any(all(fits(f, e) for f, e in zip(truth_families, pick))
               for pick in itertools.permutations(found, len(truth_families)))


def _rate_told(rows: list[dict]) -> float | None:
    return float(np.mean([r.get('right_or_indistinguishable', r['right']) for r in rows])) if rows else None


def summarize_independent(rows: list[dict]) -> dict:
    def rate(rs):
        return float(np.mean([r['right'] for r in rs])) if rs else None
    by_cat = {c: [r for r in rows if r['category'] == c] for c in ('single', 'none', 'two', 'out_of_library')}
    errs = [r['param_error'] for r in by_cat['single'] if r.get('param_error') is not None]
    by_form: dict = {}
    for r in by_cat['single']:
        fam, form = r['truth'][0].split('/')
        e = by_form.setdefault(fam, {}).setdefault(form, {'cases': 0, 'right': 0})
        e['cases'] += 1
        e['right'] += int(r['right'])
    for fam in by_form.values():
        for e in fam.values():
            e['accuracy'] = e['right'] / e['cases']
    confusion: dict = {}
    for r in by_cat['single']:
        fam = r['truth'][0].split('/')[0]
        confusion.setdefault(fam, {}).setdefault(r['verdict'], 0)
        confusion[fam][r['verdict']] += 1
    secs = [r['seconds'] for r in rows]
    return {
        'truth': 'independent', 'cases': len(rows),
        'top1_accuracy': rate(by_cat['single']), 'null_none_rate': rate(by_cat['none']),
        # over the single effects with a signature (rows made before it was recorded count as visible)
        'top1_visible': rate([r for r in by_cat['single'] if r.get('visible', True)]),
        'invisible': [r['case'] for r in rows if not r.get('visible', True)],
        'median_param_error': float(np.median(errs)) if errs else None,
        'param_within_5pct': float(np.mean(np.asarray(errs) <= 0.05)) if errs else None,
        'two_effect_both_rate': rate(by_cat['two']),
        # counted right too where the truth's family is one the doctor reported it cannot be told from
        # (rows made before that was recorded count as they were scored)
        'top1_or_indistinguishable': _rate_told(by_cat['single']),
        'two_effect_both_or_indistinguishable': _rate_told(by_cat['two']),
        'two_effect_one_rate': float(np.mean([r['one_of_two'] for r in by_cat['two']])) if by_cat['two'] else None,
        'out_of_library_honest_rate': rate(by_cat['out_of_library']),
        'out_of_library_unexplained_rate': float(np.mean([r['verdict'] == 'unexplained'
                                                          for r in by_cat['out_of_library']]))
        if by_cat['out_of_library'] else None,
        'by_form': by_form, 'confusion': confusion,
        'median_seconds': float(np.median(secs)) if secs else None,
        'max_seconds': float(np.max(secs)) if secs else None,
        # the processes each diagnosis had (gmrt doctor --jobs): the seconds are wall time with those
        'doctor_jobs': sorted({int(r.get('doctor_jobs', 1)) for r in rows}),
        'rows': rows,
    }


def parse_only(text: str, cases: int) -> list[int]:
    """'3,5,10-12' -> [3, 5, 10, 11, 12]: case numbers of the plan (0 .. cases - 1)."""
    out = []
    for part in text.split(','):
        part = part.strip()
        lo, _, hi = part.partition('-')
        try:
            a, b = int(lo), int(hi) if hi else int(lo)
        except ValueError:
            raise ValueError(f"--only {text!r}: {part!r} is not a case number or a range a-b "
                             f"(e.g. --only 3,5,10-12)") from None
        if not 0 <= a <= b < cases:
            raise ValueError(f'--only {text!r}: {part!r} is outside the plan (cases 0 to {cases - 1} of --cases {cases})')
        out += range(a, b + 1)
    return sorted(set(out))


def run_bench_independent(cases: int, seed: int, config: str, jobs: int = 1, keep: str | None = None,
                          progress=True, only: list[int] | None = None, doctor_jobs: int = 1,
                          engine=None) -> dict:
    """The bench of `cases` cases drawn with `seed`, each a case of the sweep engine (gmrt_sweep, see
    :mod:`.bench_sweep`) on `engine` (default: serial for `jobs` 1, else an embedded Dask LocalCluster of
    `jobs` workers; the command line gives it: ``--jobs 1`` alone is serial too), each diagnosed with `doctor_jobs` processes; `only`: diagnose those case numbers of
    the plan alone (the figures are then over those cases); `progress`: show the engine's bar."""
    import gmrt_truth
    from gmrt_sweep import Engine, Interrupted, run_sweep
    from .bench_sweep import SWEEP_DIR, bench_sweep, decode, harvest, kept_rows, parse_rows
    if engine is None:
        engine = Engine('serial') if jobs <= 1 else Engine('dask', workers=jobs)
    plan = gmrt_truth.draw_bench(cases, seed)
    workdir = keep or tempfile.mkdtemp(prefix='doctor-bench-')
    Path(workdir).mkdir(parents=True, exist_ok=True)
    lock = claim_dir(Path(workdir))
    # with --keep, every finished case is kept (DIR/sweep/ while the sweep runs, DIR/rows.jsonl after) and a
    # bench started again on the same DIR, cases and seed goes on from there (a long bench on a shared
    # machine is interrupted)
    try:
        if keep is not None:
            harvest(Path(workdir))              # the rows an interrupted sweep saved
            rows = kept_rows(Path(workdir), len(plan), seed)
        else:
            rows = []
        if only is not None:
            rows = [r for r in rows if r['case'] in set(only)]
        done = {r['case'] for r in rows}
        todo = [i for i in range(len(plan)) if i not in done and (only is None or i in only)]
        for i in todo:                  # a case the interruption left half-written is made again
            shutil.rmtree(Path(workdir) / f'case{i:03d}', ignore_errors=True)
        if todo:
            sweep = bench_sweep(plan, todo, seed, config, workdir, keep is not None, doctor_jobs)
            try:
                res = run_sweep(sweep, Path(workdir) / SWEEP_DIR, engine, progress=bool(progress),
                                label='doctor-bench', flush_seconds=0.0)   # a case is minutes: keep each at once
            except Interrupted:
                if keep is None:
                    raise Interrupted('interrupted: the cases diagnosed are not kept (no --keep DIR); give '
                                      '--keep DIR to resume a bench') from None
                harvest(Path(workdir))
                want = done | set(todo)
                n = sum(r['case'] in want for r in kept_rows(Path(workdir), len(plan), seed))
                raise Interrupted(f'interrupted: {n} of {len(want)} cases kept in {Path(workdir) / "rows.jsonl"}; '
                                  f'run the same command again to resume') from None
            finally:
                if keep is not None:
                    harvest(Path(workdir))
            if keep is not None:
                rows = kept_rows(Path(workdir), len(plan), seed)
                rows = [r for r in rows if r['case'] in done or r['case'] in set(todo)]
            else:
                rows += parse_rows(decode(res.table), len(plan), seed)
    finally:
        if keep is None:
            shutil.rmtree(workdir, ignore_errors=True)
        os.close(lock)
    rows.sort(key=lambda r: r['case'])
    return summarize_independent(rows)


def _star_independent(a):
    """A case, or the row of its failure: an exception in a case (a StopIteration above all, which a
    pool's result iterator would take for its own end and stop the bench early, silently) counts as a
    wrong answer and is printed, and the bench goes on."""
    try:
        return run_case_independent(*a)
    except Exception as exc:         # noqa: BLE001 - one case's failure is the bench's finding
        import traceback
        case = json.loads(a[1])
        where = traceback.extract_tb(exc.__traceback__)[-1]
        print(f'doctor-bench: case {a[0]} failed: {type(exc).__name__}: {exc} '
              f'({Path(where.filename).name}:{where.lineno})', file=sys.stderr)
        row = {'case': a[0], 'category': case['category'],
               'truth': [f"{e['family']}/{e['form']}" for e in case.get('effects', [])],
               'truth_describe': '', 'test': case.get('test', {}).get('kind'), 'verdict': 'error',
               'found': [], 'explained_share': None, 'seconds': 0.0, 'simulations': 0, 'truth_seconds': None,
               'right': False, 'error': f'{type(exc).__name__}: {exc}'}
        if case['category'] == 'two':
            row['one_of_two'] = False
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
        # the processes each diagnosis had (gmrt doctor --jobs): the seconds are wall time with those
        'doctor_jobs': sorted({int(r.get('doctor_jobs', 1)) for r in rows}),
        'rows': rows,
    }


def run_bench(cases: int, seed: int, config: str, test: str = 'composite', jobs: int = 1,
              keep: str | None = None, progress=None) -> dict:
    rng = np.random.default_rng(seed)
    seq = _sequence(cases, rng)
    workdir = keep or tempfile.mkdtemp(prefix='doctor-bench-')
    Path(workdir).mkdir(parents=True, exist_ok=True)
    lock = claim_dir(Path(workdir))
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
        os.close(lock)
    rows.sort(key=lambda r: r['case'])
    return summarize(rows)


def _jobs(s: dict) -> str:
    """'2 processes' (or '1-2 processes' for a bench resumed with another --doctor-jobs)."""
    j = s.get('doctor_jobs') or [1]
    n = f'{j[0]}' if len(j) == 1 else f'{j[0]}-{j[-1]}'
    return f"{n} process{'es' if j[-1] > 1 else ''}"


def _print_independent(s: dict, stream=sys.stdout) -> None:
    from gmrt_truth.visibility import VISIBLE_SNR
    def pct(x):
        return 'n/a' if x is None else f'{100 * x:.1f} %'
    print(f"doctor-bench (independent truth): {s['cases']} cases", file=stream)
    print('by family and form (single effects: right / cases)', file=stream)
    for fam, forms in s['by_form'].items():
        cells = ', '.join(f"{f} {e['right']}/{e['cases']}" for f, e in forms.items())
        print(f'  {fam:24s} {cells}', file=stream)
    print('single effects, family -> verdicts:', file=stream)
    for fam, v in s['confusion'].items():
        print(f"  {fam:24s} " + ', '.join(f'{k} {n}' for k, n in sorted(v.items(), key=lambda x: -x[1])), file=stream)
    print(f"top-1 accuracy (single effects, all forms): {pct(s['top1_accuracy'])}", file=stream)
    print(f"  over the visible ones (signature snr >= {VISIBLE_SNR:g}): {pct(s['top1_visible'])}; "
          f"invisible cases: {', '.join(map(str, s['invisible'])) or 'none'}", file=stream)
    print(f"  or a family the doctor said it cannot tell its verdict from: {pct(s.get('top1_or_indistinguishable'))}",
          file=stream)
    print(f"null cases answered none:                  {pct(s['null_none_rate'])}", file=stream)
    print(f"median parameter error (right verdicts):   {pct(s['median_param_error'])}"
          f"  ({pct(s['param_within_5pct'])} within 5 %)", file=stream)
    print(f"two effects, both found:                   {pct(s['two_effect_both_rate'])} "
          f"(one of them: {pct(s['two_effect_one_rate'])}; both, or one told indistinguishable from an effect "
          f"found: {pct(s.get('two_effect_both_or_indistinguishable'))})", file=stream)
    print(f"out of library, not named as a library effect: {pct(s['out_of_library_honest_rate'])} "
          f"(unexplained: {pct(s['out_of_library_unexplained_rate'])})", file=stream)
    print(f"diagnosis time: median {s['median_seconds']:.1f} s, max {s['max_seconds']:.1f} s "
          f"({_jobs(s)} per diagnosis)", file=stream)
    for r in s['rows']:
        if not r['right']:
            print(f"  case {r['case']} [{r['category']}, {r['test']}]: {r['truth_describe'] or 'nothing'} -> "
                  f"{r['verdict']} (found {', '.join(r['found']) or 'nothing'}){_snr(r)}", file=stream)


def _snr(r: dict) -> str:
    """' [signature snr ...]' of a row's effects (rows made before it was recorded: '')."""
    v = r.get('visibility')
    if not v:
        return ''
    return ' [signature snr ' + ', '.join(f'{x:.3g}' for x in v.values()) + ']'


def markdown_independent(s: dict) -> str:
    """The README's tables of an independent-truth bench: the figures against their targets, accuracy
    by family and form, and every miss."""
    from gmrt_truth.visibility import VISIBLE_SNR
    def cnt(cat, visible_only=False):
        rs = [r for r in s['rows'] if r['category'] == cat and (r.get('visible', True) or not visible_only)]
        return f"{sum(r['right'] for r in rs)} of {len(rs)}"

    def num(x, fmt='.2f'):
        return 'n/a' if x is None else format(x, fmt)
    two = [r for r in s['rows'] if r['category'] == 'two']
    one = sum(bool(r.get('one_of_two')) for r in two)
    within = num(None if s['param_within_5pct'] is None else 100 * s['param_within_5pct'], '.0f')
    out = ['| key | target | measured |', '|---|---|---|',
           f"| `top1_accuracy` (single effects, all forms) | >= 0.95 | **{num(s['top1_accuracy'])}** ({cnt('single')}) |",
           f"| (top-1 over the visible ones, signature snr >= {VISIBLE_SNR:g}) | | {num(s['top1_visible'])} "
           f"({cnt('single', visible_only=True)}; invisible: {', '.join(map(str, s['invisible'])) or 'none'}) |",
           f"| (top-1, or the truth's family among those the doctor said it cannot tell its verdict from) | | "
           f"{num(s.get('top1_or_indistinguishable'))} |",
           f"| `null_none_rate` | >= 0.95 | **{num(s['null_none_rate'])}** ({cnt('none')}) |",
           f"| `median_param_error` (truth's physical parameter, measured on the truth) | <= 0.05 | "
           f"**{num(s['median_param_error'], '.4f')}** ({within} % of right verdicts within 5 %) |",
           f"| `two_effect_both_rate` | >= 0.8 | **{num(s['two_effect_both_rate'])}** ({cnt('two')}; one of the "
           f"two found in {one} of {len(two)}) |",
           f"| (both, or one of them among those the doctor said it cannot tell an effect found from) | | "
           f"{num(s.get('two_effect_both_or_indistinguishable'))} |",
           f"| `out_of_library_honest_rate` | >= 0.8 | **{num(s['out_of_library_honest_rate'])}** "
           f"({cnt('out_of_library')}) |",
           f"| `median_seconds` | <= 60 | **{num(s['median_seconds'], '.0f')}** (max {num(s['max_seconds'], '.0f')}; "
           f"{_jobs(s)} per diagnosis) |",
           '',
           'By family and form (single effects, right / cases):', '', '| family | forms |', '|---|---|']
    for fam, forms in sorted(s['by_form'].items()):
        out.append(f"| {fam} | " + ', '.join(f"{f} {e['right']}/{e['cases']}" for f, e in sorted(forms.items())) + ' |')
    misses = [r for r in s['rows'] if not r['right']]
    out += ['', 'The misses: ' + ('; '.join(
        f"case {r['case']} ({r['test']}): {', '.join(r['truth']) or 'null'} -> `{r['verdict']}`"
        + (f" (found {', '.join(r['found'])})" if r['found'] else '') + _snr(r) for r in misses) or 'none') + '.']
    return '\n'.join(out) + '\n'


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
    ap.add_argument('--cases', type=int, default=44, help='number of cases (default 44)')
    ap.add_argument('--truth', default='independent', choices=('independent', 'model'),
                    help='who makes the recordings: gmrt_truth, a simulator of its own (default), or the '
                         'fitting model itself with the candidates\' own parametrisations (model)')
    ap.add_argument('--seed', type=int, default=0, help='random seed (default 0)')
    ap.add_argument('--json', action='store_true', help='print the figures as JSON')
    ap.add_argument('--markdown', action='store_true',
                    help="--truth independent: print the README's tables (figures, by form, misses); with "
                         '--keep on a finished bench it only reads the rows')
    ap.add_argument('--config', default=None, help='nominal parameter file (default config/azimuth.yaml)')
    ap.add_argument('--test', default='composite', choices=sorted(TESTS),
                    help="--truth model: the test recorded (default composite); the independent truth draws its own")
    ap.add_argument('--jobs', type=int, default=None,
                    help='cases diagnosed in parallel: --truth independent: the Dask workers, as --workers '
                         '(default one per core; 1: one case at a time in this process, no cluster); --truth '
                         'model: pool processes (default 1)')
    ap.add_argument('--doctor-jobs', type=int, default=None, metavar='N',
                    help='--truth independent: processes per diagnosis, as gmrt doctor --jobs (default 1 on the '
                         'Dask engine, whose workers cannot start processes; the cores with --engine serial); '
                         'median_seconds is wall time with them')
    ap.add_argument('--keep', default=None, metavar='DIR', help='keep the recordings (and each case\'s result, '
                    'DIR/rows.jsonl; DIR/sweep/ while the sweep runs) in DIR; run again with the same DIR, '
                    '--cases and --seed to go on after an interruption')
    ap.add_argument('--partial', action='store_true',
                    help='--truth independent, with --keep: the figures over the cases DIR already holds '
                         '(a bench interrupted, or still running), diagnosing none')
    ap.add_argument('--only', default=None, metavar='LIST',
                    help='--truth independent: diagnose only these cases of the plan, e.g. 3,5,10-12 (the '
                         'plan is the same as the whole bench\'s: --cases and --seed draw it)')
    from gmrt_sweep import add_engine_arguments
    add_engine_arguments(ap)
    args = ap.parse_args(argv)
    if args.cases < 1:
        ap.error('--cases must be at least 1')
    if args.jobs is not None and args.jobs < 1:
        ap.error('--jobs must be at least 1')
    if args.doctor_jobs is not None and args.doctor_jobs < 1:
        ap.error('--doctor-jobs must be at least 1')
    engine = None
    if args.truth == 'independent' and not args.partial:
        try:
            engine = _engine(args)
        except ValueError as exc:
            print(f'gmrt doctor-bench: {exc}', file=sys.stderr)
            return 2
    doctor_jobs = args.doctor_jobs or (max(1, os.cpu_count() or 1) if engine is not None and engine.kind == 'serial'
                                       else 1)
    only = None
    if args.only is not None:
        if args.truth != 'independent':
            ap.error('--only picks cases of the independent truth\'s plan (--truth independent)')
        try:
            only = parse_only(args.only, args.cases)
        except ValueError as exc:
            ap.error(str(exc))
    config = args.config or str(Path(os.environ.get('GMRT_ROOT', os.getcwd())) / 'config' / 'azimuth.yaml')
    try:
        load_params(config)
    except ParamError as exc:
        print(f'gmrt doctor-bench: {exc}', file=sys.stderr)
        return 2
    single_threaded_blas()
    if args.truth == 'independent':
        try:
            import gmrt_truth  # noqa: F401
        except ImportError:
            print('gmrt doctor-bench: --truth independent needs the gmrt_truth package (run make build)',
                  file=sys.stderr)
            return 2
    if args.keep is not None and not args.partial:
        try:
            Path(args.keep).mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            print(f'gmrt doctor-bench: --keep {args.keep}: cannot make the directory ({exc.strerror or exc}); '
                  f'give a directory you can write', file=sys.stderr)
            return 2
    if args.partial:
        if args.truth != 'independent' or args.keep is None:
            ap.error('--partial reads the rows of an independent-truth bench kept with --keep DIR')
        from .bench_sweep import LOG, SWEEP_DIR, kept_rows
        log = Path(args.keep) / LOG
        if not log.exists() and not (Path(args.keep) / SWEEP_DIR).is_dir():
            print(f'gmrt doctor-bench: {log} does not exist: no bench was kept in {args.keep}', file=sys.stderr)
            return 2
        from gmrt_sweep import SweepError
        try:
            rows = kept_rows(Path(args.keep), args.cases, args.seed)
        except SweepError as exc:
            print(f'gmrt doctor-bench: {exc}', file=sys.stderr)
            return 2
        rows = [r for r in rows if only is None or r['case'] in set(only)]
        if not rows:
            print(f'gmrt doctor-bench: {log} holds no case of --cases {args.cases} --seed {args.seed}', file=sys.stderr)
            return 2
        s = summarize_independent(rows)
        _show(s, args)
        return 0
    from gmrt_sweep import Interrupted, SweepError
    import signal

    def _term(signum, frame):
        raise KeyboardInterrupt
    old = signal.signal(signal.SIGTERM, _term)
    try:
        if args.truth == 'independent':
            s = run_bench_independent(args.cases, args.seed, config, keep=args.keep, only=only,
                                      doctor_jobs=doctor_jobs, engine=engine)
        else:
            with Progress('doctor-bench', total=args.cases) as bar:
                s = run_bench(args.cases, args.seed, config, args.test, args.jobs or 1, args.keep,
                              progress=lambda done, note='': bar.update(done, note))
    except BenchBusy as exc:
        print(f'gmrt doctor-bench: {exc}', file=sys.stderr)
        return 2
    except Interrupted as exc:
        print(f'gmrt doctor-bench: {exc}', file=sys.stderr)
        return 130
    except SweepError as exc:
        print(f'gmrt doctor-bench: {exc}', file=sys.stderr)
        return 1
    finally:
        signal.signal(signal.SIGTERM, old)
    _show(s, args)
    return 0


def _engine(args):
    """The sweep engine of the options; --jobs N is the Dask workers (as --workers N). ValueError: one line."""
    from gmrt_sweep import SweepError, engine_from_args
    if args.jobs == 1 and args.scheduler is None and args.workers is None:
        args.engine = 'serial'          # one case at a time: in this process, as before the engine (no cluster)
    if args.jobs is not None:
        if args.engine == 'serial' and args.jobs > 1:
            raise ValueError(f'--jobs {args.jobs} diagnoses cases in parallel on the Dask engine; --engine serial '
                             f'runs them one after another (drop one of the two)')
        if args.scheduler is not None:
            raise ValueError('--jobs sets the workers of the embedded cluster; with --scheduler the cluster has '
                             'the workers it has (drop --jobs)')
        if args.workers is not None and args.workers != args.jobs:
            raise ValueError(f'--jobs {args.jobs} and --workers {args.workers} both set the Dask workers; give one')
        if args.engine == 'dask':
            args.workers = args.jobs
    if args.doctor_jobs is not None and args.doctor_jobs > 1 and args.engine == 'dask':
        raise ValueError(f'--doctor-jobs {args.doctor_jobs}: a Dask worker cannot start processes of its own; the '
                         f'workers diagnose cases in parallel (--jobs / --workers), or use --engine serial')
    try:
        return engine_from_args(args)
    except SweepError as exc:
        raise ValueError(str(exc)) from None


def _show(s: dict, args) -> None:
    if args.markdown and args.truth == 'independent':
        print(markdown_independent(s), end='')
    elif args.json:
        out = {k: v for k, v in s.items() if k != 'rows'}
        out['cases_detail'] = s['rows']
        print(json.dumps(out, indent=2, default=float))
    elif args.truth == 'independent':
        _print_independent(s)
    else:
        _print(s)


if __name__ == '__main__':
    sys.exit(main())
