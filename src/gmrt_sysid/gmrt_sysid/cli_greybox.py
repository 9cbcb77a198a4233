"""``gmrt sysid greybox RECORDING --model CONFIG --out PARAMS.yaml [--params J_uc,K_ad,...] [--json]``.

Fits the antenna's physical parameters (gmrt_sysid.greybox) and writes the
antenna's params file: CONFIG with the fitted values, each changed key
carrying its value, 1 sigma and the recording in its comment. Prints the
table with uncertainties, the correlations above 0.5, MATLAB's compare fit %
and the resid whiteness test.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

__all__ = ['main']


def main(argv: list[str] | None = None) -> int:
    from .greybox import DEFAULT, PARAMS
    ap = argparse.ArgumentParser(prog='gmrt sysid greybox', description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('recording', help='bag directory, or DAQ text file (with --map)')
    ap.add_argument('--model', required=True, help='params file to start from (the nominal antenna)')
    ap.add_argument('--out', default=None, help="the antenna's params file to write")
    ap.add_argument('--params', default=','.join(DEFAULT), help=f"comma-separated, from {', '.join(PARAMS)}")
    ap.add_argument('--map', default=None)
    ap.add_argument('--rate', type=float, default=None)
    ap.add_argument('--iterations', type=int, default=30,
                    help='least-squares evaluations per start (each k+1 simulations, about 1 s each)')
    ap.add_argument('--restarts', type=int, default=2, help='further starts along the least determined axis')
    ap.add_argument('--json', action='store_true')
    args = ap.parse_args(argv)
    from gmrt_common.cli_numbers import number
    number('--rate', args.rate, gt=0, le=1e6, unit='Hz', note='the DAQ sample rate')
    number('--iterations', args.iterations, ge=1, le=10000, integer=True, note='least-squares evaluations per start')
    number('--restarts', args.restarts, ge=0, le=100, integer=True)
    from gmrt_common.params import ParamError, load_params, write_params
    from gmrt_common.progress import Progress
    from gmrt_doctor.recording import RecordingError
    from .cli_daq import load_recording
    from .greybox import estimate
    names = [n.strip() for n in args.params.split(',') if n.strip()]
    try:
        p = load_params(args.model)
        rec = load_recording(args.recording, daq_map=args.map, rate=args.rate)
        with Progress('greybox') as bar:
            res = estimate(rec, p, names, max_nfev=args.iterations, restarts=args.restarts, progress=bar)
    except (ParamError, RecordingError, ValueError) as exc:
        print(f'gmrt sysid greybox: {exc}', file=sys.stderr)
        return 2
    if args.out:
        comments = {PARAMS[n][0]: f'{PARAMS[n][1]}, GREY-BOX FIT {res.values[n]:.6g} +- {res.sd[n]:.2g} (1 sigma) '
                                  f'from {args.recording}; configured {res.configured[n]:.6g}' for n in names}
        write_params(res.p_fit, args.out, header=f'Antenna params fitted by gmrt sysid greybox from {args.recording}\n'
                     f'(starting from {args.model}); fit %: ' +
                     ', '.join(f'{k} {v:.1f}' for k, v in res.fit_pct.items()), comments=comments)
    if args.json:
        print(json.dumps(res.as_json(), indent=2, default=float))
        return 0
    print(f"{'param':14s} {'configured':>12s} {'fitted':>12s} {'1 sigma':>10s} {'change':>8s}")
    for n in names:
        v, c, s = res.values[n], res.configured[n], res.sd[n]
        print(f'{n:14s} {c:12.5g} {v:12.5g} {s:10.2g} {100 * (v / c - 1):+7.1f} %')
    if res.bandwidth_hz is not None:
        print(f'current-loop bandwidth with the fitted gain: {res.bandwidth_hz:.1f} Hz')
    k = len(names)
    pairs = [(names[i], names[j], res.corr[i, j]) for i in range(k) for j in range(i + 1, k) if abs(res.corr[i, j]) > 0.5]
    if pairs:
        print('correlations above 0.5: ' + ', '.join(f'{a}/{b} {c:+.2f}' for a, b, c in pairs))
    for lab, ax in (('best', res.axes[0]), ('least', res.axes[-1])) if k > 1 else ():
        comb = ' '.join(f'{c:+.2f} ln {n}' for n, c in ax['combination'].items())
        print(f"{lab} determined combination: {comb}: 1 sigma {100 * ax['sd_log']:.3g} %")
    if len(res.starts) > 1:
        print('starts: ' + '; '.join(f"cost {s['cost']:.6g} after {s['evaluations']} evaluations, "
                                     f"{s['sigmas_from_best']:.2g} sigma from the best" for s in res.starts))
    print('fit % (MATLAB compare, held-out blocks): ' + ', '.join(
        f'{s} {res.fit_pct[s]:.1f} (nominal {res.fit_pct_nominal[s]:.1f})' for s in res.fit_pct))
    for s, w in res.resid.items():
        line = (f"resid {s}: autocorrelation {w['autocorr_outside']}/25 lags outside the 99 % band "
                f"(max {w['autocorr_max']:.3f}, band {w['band_99']:.3f})")
        if 'crosscorr_outside' in w:
            line += f"; cross-correlation with the input {w['crosscorr_outside']}/51 outside"
        print(line + (' : white' if w['white'] else ''))
    for n in res.notes:
        print(f'note: {n}')
    print(f'{res.runs} simulations; cost {res.cost_nominal:.4g} -> {res.cost:.4g}')
    if args.out:
        print(f'wrote {args.out}')
    return 0
