"""``gmrt doctor RECORDING --model CONFIG --out DIR``: locate, explain and model a mismatch.

RECORDING is a bag of one of the seed's tests (motor-only or antenna velocity
step, log sine sweep, single-sine test, PRBS, position step or ramp, or the
bench's composite test) in the node graph's layout. The recorded inputs drive
the model CONFIG; the doctor prints where the model and the recording
differ, fits every form of every family of effects, ranks them on held-out
data, adds effects while they explain more (forward selection), says what
remains unexplained, and writes DIR/diagnosis.json, DIR/model.yaml and
DIR/report.html (see docs/doctor.md).

Verdicts: an effect family (the first effect found; every effect is in
diagnosis.json "effects"), "none" (every signal at its noise floor) or
"unexplained" (a mismatch the library does not explain).

Exit status: 0 diagnosed (whatever the verdict), 2 bad input (the config does
not parse, the recording lacks what its test needs, has gaps, time running
backwards or NaNs).

A fleet: ``gmrt doctor DIR --fleet --model CONFIG|MODELS --out OUT`` diagnoses
every recording in DIR (one sub-folder, a bag, per antenna, named for it),
each a case of the sweep engine (a Dask LocalCluster by default, --scheduler,
--engine serial; one process per diagnosis, the workers in parallel), with
CONFIG for all or MODELS/<antenna>.yaml each; it writes OUT/<antenna>/ as
above, OUT/fleet.json, OUT/fleet.md and prints the table (antenna, verdict,
effects and their parameters, explained share, seconds). A recording the
doctor refuses is its antenna's row; the others are diagnosed. The same
command again resumes an interrupted fleet. Exit status: 0 every antenna
diagnosed, 1 some refused (their rows say why), 2 bad input (nothing done),
130 interrupted.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

__all__ = ['main']


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='gmrt doctor', description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('recording', help='bag directory (rosbag2, MCAP or sqlite3); with --fleet a folder of them, '
                    'one per antenna')
    ap.add_argument('--model', required=True, help='parameter file of the model (ROS 2 params YAML); with --fleet '
                    'also a folder of <antenna>.yaml, one per recording')
    ap.add_argument('--fleet', action='store_true',
                    help='RECORDING is a folder of recordings, one per antenna: each diagnosed on the sweep engine '
                         '(see the engine options), OUT/<antenna>/, OUT/fleet.json, OUT/fleet.md')
    ap.add_argument('--out', required=True, help='output directory')
    ap.add_argument('--test', default=None, help='test kind, when the bag does not say '
                    '(motor_velocity_step, velocity_step, log_sweep, sine, prbs, composite, position_step, position_ramp)')
    ap.add_argument('--only', default=None, help='comma-separated families or family/form to try (default: all)')
    ap.add_argument('--max-effects', type=int, default=3, help='effects found at most (forward selection; default 3)')
    ap.add_argument('--jobs', type=int, default=None, help='candidate fits in parallel (default: the cores, at most 2; '
                    'with --fleet 1, and only 1 on the Dask engine, whose workers cannot start processes)')
    ap.add_argument('--quiet', action='store_true', help='print the verdict only')
    from gmrt_sweep import add_engine_arguments
    add_engine_arguments(ap)
    args = ap.parse_args(argv)
    if args.fleet:
        return fleet_main(args)
    if (args.engine, args.scheduler, args.workers, args.connect_timeout) != ('dask', None, None, 10.0):
        print('gmrt doctor: --engine, --scheduler, --workers and --connect-timeout go with --fleet (a folder of '
              'recordings); one recording is diagnosed in this process', file=sys.stderr)
        return 2

    # the model first: a config that does not parse is refused before any work
    from gmrt_common.params import ParamError, load_params
    try:
        p = load_params(args.model)
    except ParamError as exc:
        print(f'gmrt doctor: model config refused: {exc}', file=sys.stderr)
        return 2
    from .threads import single_threaded_blas
    single_threaded_blas()
    from gmrt_common.progress import Progress
    from .bagio import read_recording
    from .diagnose import diagnose
    from .locate import summary_lines
    from .recording import RecordingError
    from .report import write_outputs
    try:
        cands = candidates(args.only)
    except ValueError as exc:
        print(f'gmrt doctor: {exc}', file=sys.stderr)
        return 2
    if args.max_effects < 1:
        print('gmrt doctor: --max-effects must be at least 1', file=sys.stderr)
        return 2
    import os
    jobs = args.jobs if args.jobs is not None else max(1, min(2, os.cpu_count() or 1))
    try:
        rec = read_recording(args.recording, kind=args.test, motor_only=p.sim.load == 'motor_only')
    except RecordingError as exc:
        print(f'gmrt doctor: {exc}', file=sys.stderr)
        return 2
    try:
        with Progress('doctor', total=1.0) as bar:
            d = diagnose(rec, p, progress=lambda f, note='': bar.update(f, note), candidates=cands, jobs=jobs,
                         max_effects=args.max_effects)
    except RecordingError as exc:
        print(f'gmrt doctor: {exc}', file=sys.stderr)
        return 2
    files = write_outputs(d, args.out, args.model, args.recording)
    if not args.quiet:
        print(f'recording: {args.recording} ({rec.kind} test, {rec.duration:.1f} s)')
        print('located:')
        print('\n'.join(summary_lines(d.located)))
        print('hypotheses against the nominal model (best form of each family first):')
        for h in d.hypotheses:
            if h.status != 'fitted':
                print(f'  {h.key:40s} {h.status.replace("_", " ")}: {h.notes[0] if h.notes else ""}')
                continue
            flag = ('claimable' if h.claimable else 'significant' if h.significant else 'not significant') + \
                   ('' if h.identifiable else ', unidentifiable') + ('' if h.plausible else ', implausible') + \
                   ('' if h.material else ', immaterial')
            print(f'  {h.key:40s} held-out gain {100 * h.gain:6.2f} %  NRMSE {h.heldout_nrmse_before:.4g} -> '
                  f'{h.heldout_nrmse_after:.4g}  ({flag})  {_params(h.params, h.sd)}')
        for e in d.effects:
            what = ('read off the recording' if e.hypothesis.status == 'read' else
                    f'held-out gain {100 * e.hypothesis.gain:.1f} %, z = {e.hypothesis.z:.3g}'
                    if d.remainder.get('small') else e.explains)
            print(f'effect: {e.hypothesis.effect} ({e.hypothesis.form}, at {e.hypothesis.acts_at}): '
                  f'{_params(e.params, e.sd)}; {what}')
        if d.remainder.get('note'):
            print(f"remainder: {d.remainder['note']}")
    small = ' (small: within the noise floor of every signal)' if d.remainder.get('small') else ''
    print(f'verdict: {d.verdict}{small}  ({d.seconds:.1f} s, {d.n_sims} simulations)')
    if not args.quiet:
        print(f"wrote {files['diagnosis']}, {files['model']}, {files['report']}")
    return 0


def fleet_main(args) -> int:
    """``gmrt doctor DIR --fleet``: see :mod:`.fleet`."""
    import json
    import os
    import signal
    import time
    from gmrt_sweep import Engine, Interrupted, SweepError, engine_from_args, run_sweep
    from . import fleet
    prog = 'gmrt doctor'
    out = Path(args.out)
    try:
        recs = fleet.recordings(args.recording)
        models = fleet.antenna_models(args.model, recs)
        candidates(args.only)
        if args.max_effects < 1:
            raise ValueError('--max-effects must be at least 1')
        jobs = 1 if args.jobs is None else args.jobs
        if jobs < 1:
            raise ValueError('--jobs must be at least 1')
        engine = engine_from_args(args)
        if jobs > 1 and engine.kind == 'dask':
            raise ValueError(f'--jobs {jobs}: a Dask worker cannot start processes of its own; the workers diagnose '
                             f'the antennas in parallel (--workers), or use --engine serial')
        if out.exists() and not out.is_dir():
            raise ValueError(f'--out {out}: a file is there; give a folder')
        src, dst = Path(args.recording).resolve(), out.resolve()
        if dst == src or src in dst.parents or dst in src.parents:
            raise ValueError(f'--out {out}: the fleet\'s outputs would go '
                             + ('into the folder of recordings' if dst == src or src in dst.parents
                                else 'around the folder of recordings')
                             + f' ({args.recording}), over or among the recordings; give a folder outside it')
        if args.test is not None:
            from .recording import TEST_KINDS
            if args.test not in TEST_KINDS:
                raise ValueError(f"--test {args.test!r}: not a test kind; choose from {', '.join(TEST_KINDS)}")
    except (ValueError, SweepError) as exc:
        print(f'{prog}: {exc}', file=sys.stderr)
        return 2
    sweep = fleet.fleet_sweep(recs, models, out, args.test, args.only, args.max_effects, jobs)

    def _term(signum, frame):
        raise KeyboardInterrupt
    old = signal.signal(signal.SIGTERM, _term)
    t0 = time.perf_counter()
    try:
        fleet.clean(out, sweep)
        if fleet.complete(out, sweep):
            engine = Engine('serial')           # every antenna saved: nothing to start a cluster for
        with engine.open() as ex:
            res = run_sweep(sweep, out / fleet.SWEEP_DIR, ex, label='doctor fleet',   # OUT made once the engine is up
                            flush_seconds=0.0)                         # an antenna is minutes: keep each at once
            workers = ex.workers
    except Interrupted as exc:
        print(f'{prog}: {exc}', file=sys.stderr)
        return 130
    except KeyboardInterrupt:                   # while the cluster starts, before the sweep runs
        print(f'{prog}: interrupted before the fleet ran; nothing diagnosed yet', file=sys.stderr)
        return 130
    except SweepError as exc:
        print(f'{prog}: {exc}', file=sys.stderr)
        return 1
    finally:
        signal.signal(signal.SIGTERM, old)
    s = fleet.summary(res.table, recs, models, out, args.recording, args.model)
    s['timing'] = {'wall_s': time.perf_counter() - t0, 'engine': engine.kind, 'workers': workers,
                   'ran': res.ran, 'resumed': res.resumed, 'loadavg': [round(x, 2) for x in os.getloadavg()]}
    for name, text in (('fleet.json', json.dumps(s, indent=1, allow_nan=False) + '\n'),
                       ('fleet.md', fleet.markdown(s))):
        tmp = out / f'.{name}.tmp'
        tmp.write_text(text)
        os.replace(tmp, out / name)
    if not args.quiet:
        print(fleet.table(s))
    for a in s['antennas']:
        if a['error']:
            print(f"{prog}: {a['antenna']}: {a['error']}", file=sys.stderr)
    t = s['timing']
    print(f"fleet: {len(s['antennas'])} antennas, {s['diagnosed']} diagnosed, {s['refused']} refused "
          f"({res.ran} now, {res.resumed} resumed; {t['wall_s']:.0f} s, {workers} {engine.kind} "
          f"worker{'s' if workers != 1 else ''}); wrote {out / 'fleet.json'}, {out / 'fleet.md'}")
    return 1 if s['refused'] else 0


def candidates(only: str | None):
    """The candidates --only names (families, or family/form), None for the whole library; ValueError
    naming the unknown ones."""
    from .effects import FAMILIES, library
    if not only:
        return None
    want = [c.strip() for c in only.split(',') if c.strip()]
    keys = {c.key for c in library()}
    bad = [c for c in want if c not in FAMILIES and c not in keys]
    if bad:
        raise ValueError(f"unknown candidate(s) {', '.join(bad)}; choose families from {', '.join(FAMILIES)} "
                         f"or family/form from {', '.join(sorted(keys))}")
    return [c for c in library() if c.family in want or c.key in want]


def _params(params: dict, sd: dict) -> str:
    return ', '.join(f'{k}={v:.4g}' + (f'+-{sd[k]:.2g}' if isinstance(sd.get(k), float)
                                      and math.isfinite(sd[k]) and sd[k] > 0 else '')
                     for k, v in params.items())


if __name__ == '__main__':
    sys.exit(main())
