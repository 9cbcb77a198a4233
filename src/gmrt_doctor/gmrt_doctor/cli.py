"""``gmrt doctor RECORDING --model CONFIG --out DIR``: locate, explain and model a mismatch.

RECORDING is a bag of one of the seed's tests (motor-only or antenna velocity
step, log sine sweep, single-sine test, PRBS, position step or ramp, or the
bench's composite test) in the node graph's layout. The recorded inputs drive
the model CONFIG; the doctor prints where the model and the recording
differ, fits every candidate effect, ranks them on held-out data and writes
DIR/diagnosis.json, DIR/model.yaml and DIR/report.html (see docs/doctor.md).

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
    ap.add_argument('--only', default=None, help='comma-separated candidates to try (default: all)')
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
    from .effects import CANDIDATES, library
    from .locate import summary_lines
    from .recording import RecordingError
    from .report import write_outputs
    cands = None
    if args.only:
        want = [c.strip() for c in args.only.split(',') if c.strip()]
        bad = [c for c in want if c not in CANDIDATES]
        if bad:
            print(f"gmrt doctor: unknown candidate(s) {', '.join(bad)}; choose from {', '.join(CANDIDATES)}",
                  file=sys.stderr)
            return 2
        cands = [c for c in library() if c.name in want]
    try:
        rec = read_recording(args.recording, kind=args.test, motor_only=p.sim.load == 'motor_only')
    except RecordingError as exc:
        print(f'gmrt doctor: {exc}', file=sys.stderr)
        return 2
    try:
        with Progress('doctor', total=1.0) as bar:
            d = diagnose(rec, p, progress=lambda f, note='': bar.update(f, note), candidates=cands)
    except RecordingError as exc:
        print(f'gmrt doctor: {exc}', file=sys.stderr)
        return 2
    files = write_outputs(d, args.out, args.model, args.recording)
    if not args.quiet:
        print(f'recording: {args.recording} ({rec.kind} test, {rec.duration:.1f} s)')
        print('located:')
        print('\n'.join(summary_lines(d.located)))
        print('hypotheses (best first):')
        for h in d.hypotheses:
            if h.status != 'fitted':
                print(f'  {h.effect:24s} {h.status.replace("_", " ")}: {h.notes[0] if h.notes else ""}')
                continue
            prm = ', '.join(f'{k}={v:.4g}' + (f'+-{h.sd[k]:.2g}' if isinstance(h.sd.get(k), float)
                                              and math.isfinite(h.sd[k]) and h.sd[k] > 0 else '')
                            for k, v in h.params.items())
            flag = ('significant' if h.significant else 'not significant') + \
                   ('' if h.identifiable else ', unidentifiable')
            print(f'  {h.effect:24s} score {h.score:7.4f}  held-out NRMSE {h.heldout_nrmse_before:.4g} -> '
                  f'{h.heldout_nrmse_after:.4g}  ({flag})  {prm}')
    print(f'verdict: {d.verdict}  ({d.seconds:.1f} s, {d.n_sims} simulations)')
    if not args.quiet:
        print(f"wrote {files['diagnosis']}, {files['model']}, {files['report']}")
    return 0


if __name__ == '__main__':
    sys.exit(main())
