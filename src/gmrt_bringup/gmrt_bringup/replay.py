"""`gmrt replay BAG [--against CONFIG]`: re-simulate a recorded run and report per-signal differences.

The bag's custom data says how it was made (scenario, full parameter set).
Replay drives the in-process graph runner (:mod:`gmrt_sim.graph_runner`, the
same cores as the nodes) with the bag's recorded open-loop inputs - reference,
test-input chunks, wind-torque samples - and the controller swaps it saw in
drive/applied_demand, then compares every recorded signal with the
re-simulation. With the same parameter set a lockstep bag replays exactly
(difference 0); ``--against CONFIG`` runs the same inputs through another
parameter file and shows what that changes.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from gmrt_bringup.bag_inputs import recorded_inputs

__all__ = ['main', 'recorded_inputs', 'compare_results', 'SIGNALS', 'replay', 'not_recorded', 'key_figures']

#: (topic, field, unit) compared by replay and compare
SIGNALS = (
    ('plant/state', 'theta_c', 'rad'), ('plant/state', 'omega_c', 'rad/s'), ('plant/state', 'omega_m', 'rad/s'),
    ('plant/state', 'current', 'A'), ('plant/state', 'tau_friction', 'N m'), ('plant/state', 'tau_wind', 'N m'),
    ('plant/measurement', 'tacho_a', 'V'), ('plant/measurement', 'encoder_angle', 'rad'),
    ('plant/encoder', 'encoder_counts', 'count'),
    ('drive/state', 'v_cmd', 'V'), ('drive/state', 'e_a', 'V'), ('drive/state', 'i_a', 'A'), ('drive/state', 'z', 'V'),
    ('drive/applied_demand', 'demand', 'V'),
    ('position_loop/demand', 'demand', 'V'), ('lqg/demand', 'demand', 'V'),
    ('drive/current', 'current', 'A'),
)


def _as_float(a) -> tuple[np.ndarray | None, np.ndarray]:
    """(values as floats, mask of the rows that have them): ragged or non-numeric rows (a hostile or broken
    message) are masked out instead of failing the whole signal."""
    try:
        v = np.asarray(a, dtype=float)
        return v, np.ones(len(v), bool)
    except (TypeError, ValueError):
        pass
    rows = []
    for x in a:
        try:
            rows.append(np.asarray(x, dtype=float))
        except (TypeError, ValueError):
            rows.append(None)
    shapes = [r.shape for r in rows if r is not None]
    if not shapes:
        return None, np.zeros(len(rows), bool)
    common = max(set(shapes), key=shapes.count)
    ok = np.array([r is not None and r.shape == common for r in rows])
    out = np.full((len(rows),) + common, np.nan)
    for i, r in enumerate(rows):
        if ok[i]:
            out[i] = r
    return out, ok


def _gap(x, y) -> float:
    """The largest |x - y| of two messages' values (inf where either is not finite)."""
    with np.errstate(invalid='ignore', over='ignore'):
        e = float(np.max(np.abs(np.asarray(x, float) - np.asarray(y, float)), initial=0.0))
    return e if np.isfinite(e) else np.inf


def _closest(ta_ns: np.ndarray, va: np.ndarray, common: np.ndarray, vb: np.ndarray) -> np.ndarray:
    """Indices into `a` for the stamps `common`: of several messages of `a` with one stamp (someone else
    published on the topic too), the one closest to `b`'s value there (the graph's own when it is among them)."""
    where = {int(t): k for k, t in enumerate(common)}
    best: dict[int, tuple[float, int]] = {}
    for i, t in enumerate(ta_ns):
        k = where.get(int(t))
        if k is None:
            continue
        err = _gap(va[i], vb[k])
        if k not in best or err < best[k][0]:
            best[k] = (err, i)
    return np.array([best[k][1] for k in range(common.size)], dtype=np.int64)


def _closest_pairs(ta, va, tb, vb, common, ia, ib):
    """Second publishers on both sides: at each shared stamp, the pair of messages (one per run) that
    differ least."""
    def groups(t):
        g: dict[int, list[int]] = {}
        for i, x in enumerate(t):
            g.setdefault(int(x), []).append(i)
        return g
    ga, gb = groups(ta), groups(tb)
    ia, ib = ia.copy(), ib.copy()
    for k, t in enumerate(common):
        xa, xb = ga[int(t)], gb[int(t)]
        if len(xa) == 1 and len(xb) == 1:
            continue
        _, ia[k], ib[k] = min((_gap(va[i], vb[j]), i, j) for i in xa for j in xb)
    return ia, ib


def compare_results(a: dict, b: dict, signals=SIGNALS) -> list[dict]:
    """Per-signal differences of two {topic: {field: array}} results, on the times they share.

    NaN equals NaN (both sides); a NaN on one side is a difference. Rows of the wrong shape (a message
    of another length) are left out and counted in 'malformed'; of several messages with one stamp (a second
    publisher on the topic) the one closest to the other run's is compared and the others counted in
    'duplicates'.
    """
    rows = []
    for topic, field, unit in signals:
        if topic not in a or topic not in b or field not in a[topic] or field not in b[topic]:
            continue
        va, oka = _as_float(a[topic][field])
        vb, okb = _as_float(b[topic][field])
        if va is None or vb is None:
            continue
        ta, tb = np.round(np.asarray(a[topic]['t']) * 1e9).astype(np.int64), \
            np.round(np.asarray(b[topic]['t']) * 1e9).astype(np.int64)
        dup = int(ta.size - np.unique(ta).size + tb.size - np.unique(tb).size)
        malformed = int((~oka).sum() + (~okb).sum())
        ta = np.where(oka, ta, -1)           # a malformed row matches nothing
        tb = np.where(okb, tb, -2)
        common, ia, ib = np.intersect1d(ta, tb, return_indices=True)
        keep = common >= 0
        common, ia, ib = common[keep], ia[keep], ib[keep]
        if not common.size or va.shape[1:] != vb.shape[1:]:
            continue
        # of several messages with one stamp on either side (a second publisher), the one closest to the
        # other run's is compared: the graph's own when it is among them
        dup_a, dup_b = ta.size - np.unique(ta).size, tb.size - np.unique(tb).size
        if dup_a and dup_b:
            ia, ib = _closest_pairs(ta, va, tb, vb, common, ia, ib)
        elif dup_a:
            ia = _closest(ta, va, common, vb[ib])
        elif dup_b:
            ib = _closest(tb, vb, common, va[ia])
        va, vb = va[ia], vb[ib]
        with np.errstate(over='ignore', invalid='ignore'):      # 1e300 against a number is a difference
            d = (vb - va).reshape(len(common), -1)
            both_nan = (np.isnan(va) & np.isnan(vb)).reshape(len(common), -1)
            d = np.where(both_nan, 0.0, d)
            absd = np.where(np.isnan(d), np.inf, np.abs(d)).max(axis=1)
            nz = np.nonzero(absd > 0)[0]
            finite = np.isfinite(d)
            rms = float(np.sqrt(np.mean(d[finite] ** 2))) if finite.any() else 0.0
            scale = float(np.sqrt(np.nanmean(va ** 2))) if np.isfinite(va).any() else 0.0
        rows.append({'topic': topic, 'field': field, 'unit': unit, 'n': int(common.size),
                     'max_abs': float(absd.max()), 'rms': rms,
                     'rms_a': scale, 'rel_rms': rms / scale if scale > 0 else 0.0,
                     'identical': bool(nz.size == 0),
                     'first_diff_t': float(common[nz[0]] / 1e9) if nz.size else None,
                     'duplicates': dup, 'malformed': malformed})
    return rows


def row_notes(rows: list[dict]) -> list[str]:
    """What a comparison left out: duplicate stamps and malformed messages, per signal."""
    out = []
    for r in rows:
        if r.get('duplicates') or r.get('malformed'):
            what = [f'{r["duplicates"]} message(s) sharing a stamp with another (the closest one compared)'
                    if r.get('duplicates') else '', f'{r["malformed"]} malformed message(s) left out'
                    if r.get('malformed') else '']
            out.append(f'{r["topic"]}.{r["field"]}: ' + '; '.join(w for w in what if w))
    return out


def format_rows(rows: list[dict]) -> str:
    lines = [f'{"signal":38s} {"n":>7s} {"max |diff|":>12s} {"rms diff":>12s} {"rel rms":>9s}  first diff',
             '-' * 94]
    for r in rows:
        name = f'{r["topic"]}.{r["field"]} ({r["unit"]})'
        first = 'identical' if r['identical'] else f'{r["first_diff_t"]:.4f} s'
        lines.append(f'{name:38s} {r["n"]:7d} {r["max_abs"]:12.4g} {r["rms"]:12.4g} {r["rel_rms"]:9.2e}  {first}')
    return '\n'.join(lines)


def replay(bag_path: str | Path, against: str | None = None, notes: list | None = None
           ) -> tuple[dict, dict, list[dict], object]:
    """(recorded, re-simulated, rows, scenario) of a bag. `notes` collects what the user should know
    (recorded messages left out, a start outside the travel). Raises BagError, ParamError, ScenarioError."""
    from gmrt_bringup.bag import BagError, bag_custom_data, read_bag, resolve_bag
    from gmrt_bringup.bag_inputs import Skipped, bag_scenario, missing_inputs
    from gmrt_velocity_loop.bandwidth import effective
    from gmrt_sim.graph_runner import GraphRunner, graph_rates
    notes = notes if notes is not None else []
    bag_path = resolve_bag(bag_path)
    sc, _ = bag_scenario(bag_path, bag_custom_data(bag_path), against)
    if against and sc.travel_problem(against):
        notes.append(sc.travel_problem(against))
    if against and sc.speed_problem(against):
        notes.append(sc.speed_problem(against))
    rec = read_bag(bag_path)
    lacking = missing_inputs(sc, rec)
    if lacking:
        raise BagError(f'{bag_path}: lacks {", ".join(lacking)}: replay drives the model with the recorded inputs '
                       f'and controller swaps; record with `gmrt up --record` (it records every topic)')
    rates = graph_rates(effective(sc.params), sc)
    skipped = Skipped()
    inputs = recorded_inputs(rec, rates, skipped)
    notes += skipped.lines()
    if inputs.get('initial_controller'):
        sc = sc.with_(controller=inputs['initial_controller'])
    runnable = {c for c in ('position_loop', 'lqg') if sc.has(c)}
    fed = sorted(c for c, d in inputs.get('demands', {}).items() if c not in runnable and d)
    for c in fed:
        notes.append(f'{c}: not a controller gmrt replay can run; its recorded demand ({c}/demand) is fed to the '
                     f'drive open-loop (the plant and drive are re-simulated, the controller is not)')
    sim = GraphRunner(sc, inputs=inputs).run()
    return rec, sim, compare_results(rec, sim), sc


ARCSEC_PER_RAD = 180.0 / np.pi * 3600.0


def key_figures(run: dict, t_end: float | None = None) -> dict:
    """What a servo engineer asks of a run: pointing error theta_c - theta_ref (RMS and peak, arcsec, on the
    reference ticks) and the peak armature current (A); up to `t_end` (s) when given (a cut-off recording
    against its full re-simulation: over the time both have)."""
    out = {}
    ref, st = run.get('command/reference'), run.get('plant/state')
    if st is not None and t_end is not None and len(st['t']):
        keep = np.asarray(st['t'], float) <= t_end + 1e-9
        st = {k: np.asarray(v)[keep] for k, v in st.items()}
    if ref is not None and st is not None and len(ref['t']) and len(st['t']):
        t = np.asarray(ref['t'], float)
        inside = (t >= st['t'][0]) & (t <= st['t'][-1])
        e = (np.interp(t[inside], st['t'], np.asarray(st['theta_c'], float))
             - np.asarray(ref['position'], float)[inside]) * ARCSEC_PER_RAD
        e = e[np.isfinite(e)]
        if e.size:
            out['pointing_error_rms_arcsec'] = float(np.sqrt(np.mean(e ** 2)))
            out['pointing_error_peak_arcsec'] = float(np.abs(e).max())
    if st is not None and len(st['t']):
        out['peak_current_A'] = float(np.nanmax(np.abs(np.asarray(st['current'], float))))
    return out


def format_figures(figs: dict[str, dict]) -> str:
    """'pointing error RMS ...' lines, one per figure, a column per run."""
    names = {'pointing_error_rms_arcsec': 'pointing error theta_c - theta_ref, RMS (arcsec)',
             'pointing_error_peak_arcsec': 'pointing error, peak (arcsec)', 'peak_current_A': 'peak armature current (A)'}
    runs = list(figs)
    lines = [f'{"":50s}' + ''.join(f'{r:>16s}' for r in runs)]
    for key, label in names.items():
        if all(key in figs[r] for r in runs):
            lines.append(f'{label:50s}' + ''.join(f'{figs[r][key]:16.4g}' for r in runs))
    return '\n'.join(lines) if len(lines) > 1 else ''


def not_recorded(rec: dict, sim: dict, signals=SIGNALS) -> list[str]:
    """'topic.field' of the signals the re-simulation has and the recording lacks."""
    return [f'{t}.{f}' for t, f, _ in signals if t in sim and f in sim[t] and (t not in rec or f not in rec[t])]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='gmrt replay', description=__doc__.split('\n\n')[0],
                                 epilog='exit status: 0 identical (or --against ran), 1 signals differ with the '
                                        "bag's own set or a safety interlock tripped, 2 the bag or CONFIG is unusable")
    ap.add_argument('bag', help='bag directory written by `gmrt up --record` (or its .mcap / .db3 file)')
    ap.add_argument('--against', metavar='CONFIG', help='drive the recorded inputs through this parameter file')
    ap.add_argument('--json', metavar='FILE', help='also write the differences as JSON')
    args = ap.parse_args(argv)
    from gmrt_bringup.bag_inputs import has_trip, safety_lines
    notes: list[str] = []
    try:
        rec, sim, rows, sc = replay(args.bag, args.against, notes)
    except (ValueError, FileNotFoundError) as exc:     # BagError, ParamError, ScenarioError are ValueErrors
        print(f'gmrt replay: {exc}', file=sys.stderr)
        return 2
    what = f'against {args.against}' if args.against else 'with its own parameter set'
    print(f'replay of {args.bag} ({sc.name}, {sc.duration:g} s) {what}:')
    for n in notes:
        print(f'note: {n}')
    print(format_rows(rows))
    for n in row_notes(rows):
        print(f'note: {n}')
    lacking = not_recorded(rec, sim)
    if lacking:
        print(f'not in the bag (not compared): {", ".join(lacking)}')
    same = all(r['identical'] for r in rows) and bool(rows)
    n_diff = sum(not r['identical'] for r in rows)
    print('\nre-simulation is bit-identical to the recording' if same else
          f'\n{n_diff} of {len(rows)} signals differ' + ('' if args.against else
                                                        ": the bag does not re-simulate with its own set"))
    ends = [float(r['plant/state']['t'][-1]) for r in (rec, sim) if r.get('plant/state') is not None
            and len(r['plant/state']['t'])]
    t_end = min(ends) if len(ends) == 2 else None
    if t_end is not None and max(ends) - t_end > 1e-6:
        print(f'\nnote: the recording ends at {ends[0]:.3f} s, the re-simulation at {ends[1]:.3f} s: the figures '
              f'below are over the first {t_end:.3f} s of both')
    table = format_figures({'recording': key_figures(rec, t_end), 're-simulation': key_figures(sim, t_end)})
    if table:
        print('\n' + table)
    safety = safety_lines(rec, 'recording') + safety_lines(sim, 're-simulation')
    for line in safety:
        print(f'safety: {line}')
    if args.json:
        try:
            Path(args.json).write_text(json.dumps({'bag': str(args.bag), 'against': args.against, 'signals': rows,
                                                   'not_recorded': lacking, 'notes': notes, 'safety': safety},
                                                  indent=2))
        except OSError as exc:
            print(f'gmrt replay: cannot write --json {args.json} ({exc.strerror})', file=sys.stderr)
            return 2
    if has_trip(rec) or has_trip(sim):
        return 1
    return 0 if same or args.against else 1


if __name__ == '__main__':
    sys.exit(main())
