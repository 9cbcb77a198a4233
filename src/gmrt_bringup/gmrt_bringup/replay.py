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
import math
import sys
from pathlib import Path

import numpy as np
from gmrt_common import yamlio

__all__ = ['main', 'recorded_inputs', 'compare_results', 'SIGNALS', 'replay']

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


def recorded_inputs(bag: dict, rates) -> dict:
    """Open-loop inputs and controller swaps of a bag, in the runner's `inputs` form."""
    out: dict = {}
    ref = bag.get('command/reference')
    if ref is not None:
        out['reference'] = {int(round(t * 1e9)): float(v) for t, v in zip(ref['t'], ref['position'])}
    ti = bag.get('command/test_input')
    if ti is not None:
        out['test_input'] = {int(round(t * 1e9)): np.asarray(s, float) for t, s in zip(ti['t'], ti['samples'])}
    w = bag.get('wind/torque')
    if w is not None:
        out['wind'] = {int(i): float(v) for i, v in zip(w['index'], w['torque'])}
    ad = bag.get('drive/applied_demand')
    if ad is not None and len(ad['t']):
        sw, stops, prev = [], {}, ad['controller'][0]
        for t, c in zip(ad['t'], ad['controller']):
            t_ns = int(round(t * 1e9))
            if c == 'safe_stop' and prev != 'safe_stop':
                stops[t_ns] = 'stop'
            elif c != 'safe_stop' and prev == 'safe_stop':
                stops[t_ns] = 'reset'
            if c != prev and c != 'safe_stop':
                sw.append((float(t), str(c)))
            prev = c
        out['switches'] = tuple(sw)
        out['safe_stops'] = stops
        first = next((str(c) for c in ad['controller'] if c != 'safe_stop'), None)
        out['initial_controller'] = str(ad['controller'][0]) if ad['controller'][0] != 'safe_stop' else first
    # every controller's recorded demand: replay feeds those it cannot run (an outside controller) open-loop
    out['demands'] = {t.rsplit('/', 1)[0]: {int(round(tt * 1e9)): float(v) for tt, v in zip(d['t'], d['demand'])}
                      for t, d in bag.items() if t.endswith('/demand') and 'demand' in d}
    return out


def _as_float(a) -> np.ndarray | None:
    try:
        return np.asarray(a, dtype=float)
    except (TypeError, ValueError):
        return None


def compare_results(a: dict, b: dict, signals=SIGNALS) -> list[dict]:
    """Per-signal differences of two {topic: {field: array}} results, on the times they share."""
    rows = []
    for topic, field, unit in signals:
        if topic not in a or topic not in b or field not in a[topic] or field not in b[topic]:
            continue
        ta, tb = np.asarray(a[topic]['t']), np.asarray(b[topic]['t'])
        common, ia, ib = np.intersect1d(np.round(ta * 1e9).astype(np.int64), np.round(tb * 1e9).astype(np.int64),
                                        return_indices=True)
        if not common.size:
            continue
        va, vb = _as_float(a[topic][field]), _as_float(b[topic][field])
        if va is None or vb is None:
            continue
        va, vb = va[ia], vb[ib]
        d = (vb - va).reshape(len(common), -1)
        absd = np.abs(d).max(axis=1)
        nz = np.nonzero(absd > 0)[0]
        scale = float(np.sqrt(np.mean(va**2)))
        rows.append({'topic': topic, 'field': field, 'unit': unit, 'n': int(common.size),
                     'max_abs': float(absd.max()), 'rms': float(np.sqrt(np.mean(d**2))),
                     'rms_a': scale, 'rel_rms': float(np.sqrt(np.mean(d**2)) / scale) if scale > 0 else 0.0,
                     'identical': bool(nz.size == 0),
                     'first_diff_t': float(common[nz[0]] / 1e9) if nz.size else None})
    return rows


def format_rows(rows: list[dict]) -> str:
    lines = [f'{"signal":34s} {"n":>7s} {"max |diff|":>12s} {"rms diff":>12s} {"rel rms":>9s}  first diff',
             '-' * 90]
    for r in rows:
        name = f'{r["topic"]}.{r["field"]} ({r["unit"]})'
        first = 'identical' if r['identical'] else f'{r["first_diff_t"]:.4f} s'
        lines.append(f'{name:34s} {r["n"]:7d} {r["max_abs"]:12.4g} {r["rms"]:12.4g} {r["rel_rms"]:9.2e}  {first}')
    return '\n'.join(lines)


def replay(bag_path: str | Path, against: str | None = None) -> tuple[dict, dict, list[dict], object]:
    """(recorded, re-simulated, rows, scenario) of a bag."""
    from gmrt_bringup.bag import bag_custom_data, read_bag
    from gmrt_common.params import load_params, params_from_flat
    from gmrt_velocity_loop.bandwidth import effective
    from gmrt_sim.graph_runner import GraphRunner, graph_rates
    from gmrt_sim.graph_scenario import scenario_from_dict
    custom = bag_custom_data(bag_path)
    if 'scenario' not in custom or 'params' not in custom:
        raise ValueError(f'{bag_path}: no scenario / params in the custom data: not a gmrt up bag')
    sdict = yamlio.safe_load(custom['scenario'])
    params = load_params(against) if against else params_from_flat(yamlio.safe_load(custom['params']),
                                                                    source=f'{bag_path} custom data')
    sdict = dict(sdict)
    sdict['overrides'] = {} if not against else sdict.get('overrides', {})
    status = yamlio.safe_load(custom.get('status', '{}')) or {}
    sim_time = status.get('sim_time')
    if sim_time and sim_time < sdict['duration']:
        sdict['duration'] = float(sim_time)    # the recording was interrupted: replay what it has
    sc = scenario_from_dict(sdict, source=f'{bag_path} scenario', params=params)
    rec = read_bag(bag_path)
    rates = graph_rates(effective(sc.params), sc)
    inputs = recorded_inputs(rec, rates)
    if 'initial_controller' in inputs:
        sc = sc.with_(controller=inputs['initial_controller'] if inputs['initial_controller'] != 'safe_stop'
                      else sc.controller)
    runnable = {c for c in ('position_loop', 'lqg') if sc.has(c)}
    fed = sorted(c for c in inputs.get('demands', {}) if c not in runnable)
    inputs['fed'] = fed
    sim = GraphRunner(sc, inputs=inputs).run()
    rows = compare_results(rec, sim)
    for r in rows:
        r['fed'] = r['topic'].rsplit('/', 1)[0] in fed and r['topic'].endswith('/demand')
    return rec, sim, rows, sc


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='gmrt replay', description=__doc__.split('\n\n')[0])
    ap.add_argument('bag')
    ap.add_argument('--against', metavar='CONFIG', help='drive the recorded inputs through this parameter file')
    ap.add_argument('--json', metavar='FILE', help='also write the differences as JSON')
    args = ap.parse_args(argv)
    try:
        rec, sim, rows, sc = replay(args.bag, args.against)
    except (ValueError, FileNotFoundError) as exc:
        print(f'gmrt replay: {exc}', file=sys.stderr)
        return 2
    what = f'against {args.against}' if args.against else 'with its own parameter set'
    print(f'replay of {args.bag} ({sc.name}, {sc.duration:g} s) {what}:')
    fed = sorted({r['topic'].rsplit('/', 1)[0] for r in rows if r.get('fed')})
    if fed:
        print(f'  {", ".join(fed)}: not a controller gmrt replay can run; its recorded demand is fed to the drive '
              f'open-loop (the plant and drive are re-simulated, the controller is not)')
    print(format_rows(rows))
    same = all(r['identical'] for r in rows)
    print('\nre-simulation is bit-identical to the recording' if same else
          f'\n{sum(not r["identical"] for r in rows)} of {len(rows)} signals differ')
    if args.json:
        Path(args.json).write_text(json.dumps({'bag': str(args.bag), 'against': args.against, 'signals': rows},
                                              indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
