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
    ap.add_argument('recording', help='bag directory (rosbag2, MCAP or sqlite3)')
    ap.add_argument('--model', required=True, help='parameter file of the model (ROS 2 params YAML)')
    ap.add_argument('--out', required=True, help='output directory')
    ap.add_argument('--test', default=None, help='test kind, when the bag does not say '
                    '(motor_velocity_step, velocity_step, log_sweep, sine, prbs, composite, position_step, position_ramp)')
    ap.add_argument('--only', default=None, help='comma-separated families or family/form to try (default: all)')
    ap.add_argument('--max-effects', type=int, default=3, help='effects found at most (forward selection; default 3)')
    ap.add_argument('--jobs', type=int, default=None, help='candidate fits in parallel (default: the cores, at most 2)')
    ap.add_argument('--quiet', action='store_true', help='print the verdict only')
    args = ap.parse_args(argv)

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
    from .effects import FAMILIES, library
    from .locate import summary_lines
    from .recording import RecordingError
    from .report import write_outputs
    cands = None
    if args.only:
        want = [c.strip() for c in args.only.split(',') if c.strip()]
        keys = {c.key for c in library()}
        bad = [c for c in want if c not in FAMILIES and c not in keys]
        if bad:
            print(f"gmrt doctor: unknown candidate(s) {', '.join(bad)}; choose families from {', '.join(FAMILIES)} "
                  f"or family/form from {', '.join(sorted(keys))}", file=sys.stderr)
            return 2
        cands = [c for c in library() if c.family in want or c.key in want]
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


def _params(params: dict, sd: dict) -> str:
    return ', '.join(f'{k}={v:.4g}' + (f'+-{sd[k]:.2g}' if isinstance(sd.get(k), float)
                                      and math.isfinite(sd[k]) and sd[k] > 0 else '')
                     for k, v in params.items())


if __name__ == '__main__':
    sys.exit(main())
