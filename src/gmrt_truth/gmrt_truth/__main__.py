"""Command line of the truth generator.

    python -m gmrt_truth --category single --family current_saturation --form foldback --seed 3 --out BAG
    python -m gmrt_truth figure --category single --family backlash --seed 3 --out case.png [--zoom 0 10]
    python -m gmrt_truth list

The first writes the case's bag and prints its truth (JSON) on stdout; ``figure``
plots the case's recorded signals against the nominal axis; ``list`` prints the
families and forms. Bad input is one line on stderr and exit status 2.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

__all__ = ['main']


def _default_config() -> str:
    root = os.environ.get('GMRT_ROOT')
    cands = [Path(root) / 'config' / 'azimuth.yaml'] if root else []
    cands.append(Path.cwd() / 'config' / 'azimuth.yaml')
    for c in cands:
        if c.exists():
            return str(c)
    return str(cands[-1])


def _case_args(ap: argparse.ArgumentParser) -> None:
    from .cases import CATEGORIES
    from .effects import ALL_TESTS
    ap.add_argument('--category', default='single', choices=CATEGORIES)
    ap.add_argument('--family', help='effect family (single cases); default: drawn')
    ap.add_argument('--form', help='form of the family (or of out_of_library); default: drawn')
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--test', choices=ALL_TESTS, help='force the test (default: drawn among those that show it)')
    ap.add_argument('--duration', type=float, help='shorten or lengthen the test (s)')
    ap.add_argument('--config', default=None, help='params file (default: config/azimuth.yaml)')


def _draw(a):
    from .cases import draw_case, draw_test
    from .effects import BIG_CURRENT_TESTS, form
    rng = np.random.default_rng(a.seed)
    case = draw_case(rng, a.category, a.family, a.form)
    if a.test:
        for e in case.effects:
            if a.test not in form(e['family'], e['form']).tests:
                raise ValueError(f"--test {a.test}: {e['family']}/{e['form']} does not show on that test; "
                                 f"its tests: {', '.join(form(e['family'], e['form']).tests)}")
        big = any(set(form(e['family'], e['form']).tests) <= set(BIG_CURRENT_TESTS) for e in case.effects)
        case.test = draw_test(rng, a.test, big_current=big)
    if a.duration:
        if not a.duration > 1.0:
            raise ValueError(f'--duration {a.duration}: give at least 1 s')
        case.test['duration'] = float(a.duration)
    return case


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    cmd = argv.pop(0) if argv and argv[0] in ('figure', 'list') else 'make'
    ap = argparse.ArgumentParser(prog=f'python -m gmrt_truth{"" if cmd == "make" else " " + cmd}',
                                 description=__doc__.split('\n\n')[0])
    if cmd == 'list':
        from .effects import FORMS, FORMS_LIST
        order = list(FORMS)
        for f in sorted(FORMS_LIST, key=lambda f: order.index(f.family)):
            print(f"{f.family:24s} {f.name:22s} {'(doctor form) ' if f.doctor else ''}{f.where}")
        return 0
    _case_args(ap)
    ap.add_argument('--out', required=True, help='bag directory to write (make) or PNG (figure)')
    if cmd == 'figure':
        ap.add_argument('--zoom', type=float, nargs=2, metavar=('T0', 'T1'), help='time window (s)')
    a = ap.parse_args(argv)
    config = a.config or _default_config()
    try:
        if not Path(config).exists():
            raise ValueError(f'{config}: no such params file (give --config)')
        case = _draw(a)
        if cmd == 'figure':
            from .figure import case_figure
            print(case_figure(case, config, a.out, tuple(a.zoom) if a.zoom else None))
            return 0
        from .simulate import simulate_case
        truth = simulate_case(case, config, a.out)
    except (ValueError, FileExistsError, OSError) as exc:     # a bad params file is a ValueError too
        print(f'gmrt_truth: {exc}', file=sys.stderr)
        return 2
    truth['case'] = json.loads(case.to_json())
    print(json.dumps(truth, indent=1))
    return 0


if __name__ == '__main__':
    sys.exit(main())
