"""`gmrt compare BAG_A BAG_B [--out DIR]`: overlay two recorded runs as plots and numbers.

For each key signal (dish angle and its error to the reference, motor speed,
armature current, current command, applied demand, wind torque) the two runs
are plotted over each other on their own time axes, with their difference on
the samples they share; the numbers (per-signal RMS of each run, max and RMS
difference, first differing time) go to the terminal and to compare.json.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

__all__ = ['main', 'PLOTS']

PLOTS = (
    ('plant/state', 'theta_c', 'dish angle theta_c', 'rad'),
    ('plant/state', 'omega_m', 'motor speed omega_m', 'rad/s'),
    ('plant/state', 'current', 'armature current', 'A'),
    ('drive/state', 'v_cmd', 'current command', 'V'),
    ('drive/applied_demand', 'demand', 'applied demand', 'V'),
    ('plant/state', 'tau_wind', 'wind torque', 'N m'),
)


def _pointing_error(res: dict):
    """(t, theta_c - theta_ref) on the reference ticks, if the run has a reference."""
    ref, st = res.get('command/reference'), res.get('plant/state')
    if ref is None or st is None:
        return None
    t = np.asarray(ref['t'])
    th = np.interp(t, st['t'], st['theta_c'])
    return t, th - np.asarray(ref['position'], float)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='gmrt compare', description=__doc__.split('\n\n')[0],
                                 epilog='exit status: 0 compared, 1 a safety interlock tripped in either run, '
                                        '2 a bag or --out is unusable')
    ap.add_argument('bag_a', help='bag directory written by `gmrt up --record` (or its .mcap / .db3 file)')
    ap.add_argument('bag_b', help='the other bag')
    ap.add_argument('--out', default='out/compare', help='directory for compare.png and compare.json '
                    '(default out/compare)')
    args = ap.parse_args(argv)
    from gmrt_bringup.bag import BagError, read_bag
    from gmrt_bringup.bag_inputs import has_trip, safety_lines
    from gmrt_bringup.replay import SIGNALS, compare_results, format_rows
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    out = Path(args.out)
    try:
        a, b = read_bag(args.bag_a), read_bag(args.bag_b)
        if out.exists() and not out.is_dir():
            raise BagError(f'--out {out}: is a file; give a directory for compare.png and compare.json')
        out.mkdir(parents=True, exist_ok=True)
        if not os.access(out, os.W_OK):
            raise BagError(f'--out {out}: not writable; give another directory')
    except (BagError, OSError) as exc:
        print(f'gmrt compare: {exc}' if isinstance(exc, BagError) else
              f'gmrt compare: --out {out}: cannot create it ({exc.strerror})', file=sys.stderr)
        return 2
    rows = compare_results(a, b, SIGNALS)
    if not rows:
        print(f'gmrt compare: {args.bag_a} and {args.bag_b} share no signal at common times '
              f'(topics A: {", ".join(sorted(a)) or "none"}; B: {", ".join(sorted(b)) or "none"})', file=sys.stderr)
        return 2
    for name, res in (('a', a), ('b', b)):
        pe = _pointing_error(res)
        if pe is not None:
            res.setdefault('_derived', {})['pointing_error_rms'] = float(np.sqrt(np.mean(pe[1] ** 2)))
    print(f'A = {args.bag_a}\nB = {args.bag_b}')
    print(format_rows(rows))
    for key in ('pointing_error_rms',):
        va, vb = a.get('_derived', {}).get(key), b.get('_derived', {}).get(key)
        if va is not None and vb is not None:
            print(f'pointing error RMS (theta_c - theta_ref): A {va:.4g} rad ({va * 206264.8:.3g} arcsec), '
                  f'B {vb:.4g} rad ({vb * 206264.8:.3g} arcsec)')
    safety = safety_lines(a, 'A') + safety_lines(b, 'B')
    for line in safety:
        print(f'safety: {line}')
    panels = [p for p in PLOTS if p[0] in a and p[0] in b] + [('_err', '', 'pointing error theta_c - theta_ref', 'rad')]
    fig, axes = plt.subplots(len(panels), 2, figsize=(13, 2.3 * len(panels)), squeeze=False,
                             gridspec_kw={'width_ratios': [3, 1.4]})
    for row, (topic, field, title, unit) in zip(axes, panels):
        if topic == '_err':
            pa, pb = _pointing_error(a), _pointing_error(b)
            if pa is None or pb is None:
                row[0].set_visible(False)
                row[1].set_visible(False)
                continue
            (ta, va), (tb, vb) = pa, pb
        else:
            ta, va = a[topic]['t'], np.asarray(a[topic][field], float)
            tb, vb = b[topic]['t'], np.asarray(b[topic][field], float)
        row[0].plot(ta, va, label='A', lw=1.0)
        row[0].plot(tb, vb, label='B', lw=1.0, ls='--')
        row[0].set_ylabel(unit)
        row[0].set_title(title, fontsize=9)
        row[0].legend(fontsize=7, loc='upper right')
        common, ia, ib = np.intersect1d(np.round(np.asarray(ta) * 1e9).astype(np.int64),
                                        np.round(np.asarray(tb) * 1e9).astype(np.int64), return_indices=True)
        if common.size:
            row[1].plot(common / 1e9, vb[ib] - va[ia], lw=0.8, color='C3')
        row[1].set_title('B - A', fontsize=9)
    for ax in axes[-1]:
        ax.set_xlabel('sim time (s)')
    fig.tight_layout()
    fig.savefig(out / 'compare.png', dpi=110)
    (out / 'compare.json').write_text(json.dumps({'a': args.bag_a, 'b': args.bag_b, 'signals': rows,
                                                  'safety': safety,
                                                  'derived': {'a': a.get('_derived', {}),
                                                              'b': b.get('_derived', {})}}, indent=2))
    print(f'plots: {out / "compare.png"}; numbers: {out / "compare.json"}')
    return 1 if has_trip(a) or has_trip(b) else 0


if __name__ == '__main__':
    sys.exit(main())
