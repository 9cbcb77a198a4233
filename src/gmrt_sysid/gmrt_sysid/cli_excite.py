"""``gmrt excite prbs|sweep|multisine --amplitude V --band LO HI ... --out SCENARIO.yaml``.

Writes a graph scenario (``gmrt up SCENARIO.yaml --record BAG``) whose
command source plays the designed test input at the velocity-loop test
point with the DAC at 0 V (controller none), after checking the design's
peak current and speed on the linear model of --config.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

import yaml

__all__ = ['main', 'MAX_DESIGN_S']

#: the longest design checked on the linear model (s): an hour of test signal (the check simulates all of it)
MAX_DESIGN_S = 3600.0


def _check_numbers(args) -> None:
    """Every numeric option finite and in range before anything is designed (InputError: one line)."""
    from gmrt_common.cli_numbers import number
    number('--amplitude', args.amplitude, gt=0, unit='V', note='the test signal\'s size; multisine: rms')
    lo, hi = args.band
    number('--band LO', lo, gt=0, lt=250, unit='Hz')
    number('--band HI', hi, gt=lo, le=250, unit='Hz',
           note='above LO; the test input and a 500 Hz DAQ carry up to 250 Hz')
    number('--length', args.length, gt=0, le=MAX_DESIGN_S, unit='s', note='the sweep from LO to HI')
    number('--period', args.period, gt=0, le=MAX_DESIGN_S, unit='s', note='the multisine period')
    number('--periods', args.periods, ge=1, integer=True)
    number('--offset', args.offset, unit='V', note='0: none')


def main(argv: list[str] | None = None) -> int:
    from . import excite
    ap = argparse.ArgumentParser(prog='gmrt excite', description=excite.__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('signal', choices=('prbs', 'sweep', 'multisine'))
    ap.add_argument('--amplitude', type=float, required=True, help='V at the test input (multisine: rms)')
    ap.add_argument('--band', type=float, nargs=2, metavar=('LO', 'HI'), default=(0.2, 20.0), help='Hz')
    ap.add_argument('--length', type=float, default=60.0, help='sweep: seconds from LO to HI')
    ap.add_argument('--period', type=float, default=20.0, help='multisine: period (s)')
    ap.add_argument('--periods', type=int, default=None, help='PRBS / multisine periods')
    ap.add_argument('--offset', type=float, default=1.5,
                    help='V held under the test signal so the motor never reverses (0: none; default 1.5 V = 300 rpm)')
    ap.add_argument('--config', default='config/azimuth.yaml', help='axis parameter set (limits, the model)')
    ap.add_argument('--out', required=True, help='scenario YAML to write')
    ap.add_argument('--force', action='store_true', help='write even beyond the limits')
    args = ap.parse_args(argv)
    _check_numbers(args)
    from gmrt_common.params import ParamError, load_params
    try:
        p = load_params(args.config)
    except ParamError as exc:
        print(f'gmrt excite: {exc}', file=sys.stderr)
        return 2
    lo, hi = args.band
    try:
        if args.signal == 'prbs':
            d = excite.prbs(args.amplitude, lo, hi, args.offset, periods=args.periods or 2)
        elif args.signal == 'sweep':
            d = excite.sweep(args.amplitude, lo, hi, args.length, args.offset)
        else:
            d = excite.multisine(args.amplitude, lo, hi, args.period, offset=args.offset, periods=args.periods or 4)
    except excite.ExcitationError as exc:
        print(f'gmrt excite: {exc}', file=sys.stderr)
        return 2
    if d.duration > MAX_DESIGN_S:
        print(f'gmrt excite: the design lasts {d.duration:.0f} s, more than the {MAX_DESIGN_S:g} s checked on the '
              f'linear model; give fewer --periods or a shorter --period / --length', file=sys.stderr)
        return 2
    peaks = excite.peak_response(p, d)
    bad = excite.check_limits(p, d, peaks)
    if bad and not args.force:
        print('gmrt excite: design refused: ' + '; '.join(bad) + ' (--force writes it anyway)', file=sys.stderr)
        return 2
    out = Path(args.out)
    rate = 200.0                        # graph.exchange_rate: the plant node ends on its grid (5 ms)
    duration = math.ceil(round(d.duration * rate, 6)) / rate
    params_rel = os.path.relpath(Path(args.config).resolve(), out.resolve().parent)
    scen = {'name': f'excite_{d.kind}',
            'description': f'{d.kind} at the velocity-loop test input, DAC at 0 V: ' + '; '.join(d.notes),
            'params': params_rel, 'duration': duration, 'initial': 'rest', 'controller': 'none',
            'reference': {'kind': 'hold', 'position': 0.0}, 'test_input': d.spec, 'wind': None,
            'graph': {'mode': 'lockstep', 'exchange_rate': rate, 'tacho_mode': 'linear',
                      'nodes': ['plant', 'drive', 'position_loop', 'lqg', 'command_source']}}
    text = (f'# gmrt excite {" ".join(argv if argv is not None else sys.argv[1:])}\n'
            f'# analysis start: {d.analysis_start:g} s (offset settled); linear-model peaks: '
            f"{peaks['peak_current_A']:.1f} A, {peaks['peak_speed_rad_s']:.1f} rad/s, motor speed "
            f"{peaks['min_speed_rad_s']:.1f} .. {peaks['max_speed_rad_s']:.1f} rad/s after the start\n"
            + yaml.safe_dump(scen, sort_keys=False, default_flow_style=None, width=100))
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f'.{out.name}.tmp')
    tmp.write_text(text)
    os.replace(tmp, out)
    for n in d.notes:
        print(n)
    print(f"peaks on the linear model: {peaks['peak_current_A']:.1f} A, {peaks['peak_speed_rad_s']:.1f} rad/s; "
          f"motor speed after {d.analysis_start:g} s: {peaks['min_speed_rad_s']:.1f} .. "
          f"{peaks['max_speed_rad_s']:.1f} rad/s" + (' (never reverses)' if peaks['min_speed_rad_s'] > 0 else
                                                     ' (REVERSES: friction and backlash will show)'))
    for b in bad:
        print(f'WARNING {b}')
    print(f'wrote {out}; run it with: gmrt up {out} --fast --record BAG')
    return 0
