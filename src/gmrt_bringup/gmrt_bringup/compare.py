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
    ('plant/state', 'theta_c', 'dish angle theta_c', 'rad'),   # drawn in deg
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


def _label(which: str, path: str, run: dict) -> str:
    """'A: out/step (position_loop)': the bag and the controller that drove it."""
    ad = run.get('drive/applied_demand')
    who = sorted({str(c) for c in ad['controller']}) if ad is not None and len(ad['t']) else []
    return f'{which}: {path}' + (f' ({", ".join(who)})' if who else '')


def _plot(a: dict, b: dict, la: str, lb: str, path: Path, plt) -> None:
    """Each key signal of both runs over each other, their difference beside; interlock trips marked."""
    from gmrt_plant.interlocks import LATCHED
    panels = [p for p in PLOTS if p[0] in a and p[0] in b]
    # a signal that is zero in both runs (no wind) says nothing: left out
    panels = [p for p in panels if np.any(np.asarray(a[p[0]][p[1]], float)) or np.any(np.asarray(b[p[0]][p[1]], float))]
    pa, pb = _pointing_error(a), _pointing_error(b)
    if pa is not None and pb is not None:
        panels.append(('_err', '', 'pointing error theta_c - theta_ref (+: dish ahead)', 'arcsec'))
    fig, axes = plt.subplots(len(panels), 2, figsize=(13, 2.3 * len(panels) + 0.6), squeeze=False, sharex='col',
                             gridspec_kw={'width_ratios': [3, 1.4]})
    trips = []
    for run, color in ((a, 'C0'), (b, 'C1')):
        st = run.get('plant/state')
        if st is not None and 'interlock' in st:
            on = np.nonzero(np.asarray(st['interlock'], np.int64) & LATCHED)[0]
            if on.size:
                trips.append((float(st['t'][on[0]]), color))
    for row, (topic, field, title, unit) in zip(axes, panels):
        scale = 1.0
        if topic == '_err':
            (ta, va), (tb, vb) = pa, pb
            scale = 180.0 / np.pi * 3600.0
        else:
            ta, va = a[topic]['t'], np.asarray(a[topic][field], float)
            tb, vb = b[topic]['t'], np.asarray(b[topic][field], float)
            if unit == 'rad':
                scale, unit = 180.0 / np.pi, 'deg'
        row[0].plot(ta, scale * va, label=la, lw=1.0)
        row[0].plot(tb, scale * vb, label=lb, lw=1.0, ls='--')
        row[0].set_ylabel(unit)
        row[0].set_title(title, fontsize=9)
        common, ia, ib = np.intersect1d(np.round(np.asarray(ta) * 1e9).astype(np.int64),
                                        np.round(np.asarray(tb) * 1e9).astype(np.int64), return_indices=True)
        if common.size:
            row[1].plot(common / 1e9, scale * (vb[ib] - va[ia]), lw=0.8, color='C3')
        row[1].set_title(f'B - A ({unit})', fontsize=9)
        for t_trip, color in trips:
            for ax in row:
                ax.axvline(t_trip, color=color, lw=1.0, ls=':')
        for ax in row:
            ax.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=7, loc='best')
    if trips:
        axes[0, 0].set_title(axes[0, 0].get_title() + '   (dotted: interlock trip)', fontsize=9)
    for ax in axes[-1]:
        ax.set_xlabel('sim time (s)')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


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
    from gmrt_bringup.replay import SIGNALS, compare_results, format_figures, format_rows, key_figures, row_notes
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
    figs = {'A': key_figures(a), 'B': key_figures(b)}
    print(f'A = {args.bag_a}\nB = {args.bag_b}')
    print(format_rows(rows))
    for n in row_notes(rows):
        print(f'note: {n}')
    table = format_figures(figs)
    if table:
        print('\n' + table)
    safety = safety_lines(a, 'A') + safety_lines(b, 'B')
    for line in safety:
        print(f'safety: {line}')
    _plot(a, b, _label('A', args.bag_a, a), _label('B', args.bag_b, b), out / 'compare.png', plt)
    (out / 'compare.json').write_text(json.dumps({'a': args.bag_a, 'b': args.bag_b, 'signals': rows,
                                                  'safety': safety, 'figures': figs}, indent=2))
    print(f'plots: {out / "compare.png"}; numbers: {out / "compare.json"}')
    return 1 if has_trip(a) or has_trip(b) else 0


if __name__ == '__main__':
    sys.exit(main())
