"""From the sweeps' tables to summary.json: statistics per controller and speed, the k v^2 fit,
the GMRT specification, the LQG/classical ratios against the published ones, the fleet.

Populations: the summary's main table is the nominal antenna in the main condition over
all gust seeds (``controllers``); ``conditions`` repeats it for the other conditions;
``fleet`` has every antenna, each over the first `fleet_seeds` seeds, also scaled to the
nominal's full seed set through its ratio to the nominal in the same gusts (common random
numbers: ratio x nominal rms).
"""
from __future__ import annotations

import math

import numpy as np
import pyarrow as pa
import scipy.optimize

from gmrt_study.stats import pooled_percentile, pooled_rms

__all__ = ['SPEC_ARCSEC', 'SPEC_SPEED_KMH', 'PUBLISHED_RATIOS', 'columns', 'population', 'fit_k', 'summarize',
           'spec_speed']

SPEC_ARCSEC = 60.0          # GMRT: tracking and pointing accuracy 1 arcmin for wind below 20 km/h
SPEC_SPEED_KMH = 20.0
#: servo error relative to PI in both loops (Large Millimeter Telescope studies, IPN PR 42-154, 2003)
PUBLISHED_RATIOS = {'PI rate loop + LQG position loop': 0.5, 'LQG rate loop + PID position loop': 0.1,
                    'LQG in both loops': 1 / 250}
#: GBT wind pointing term sigma = 0.16 S^2 arcsec (S in m/s), in arcsec per (km/h)^2
GBT_K = 0.16 / 3.6 ** 2


def columns(t: pa.Table) -> dict[str, np.ndarray]:
    """The table as numpy columns (list columns as 2-D arrays)."""
    out = {}
    for name in t.column_names:
        col = t.column(name)
        if pa.types.is_list(col.type):
            out[name] = np.array(col.to_pylist(), dtype=float) if t.num_rows else np.zeros((0, 0))
        else:
            out[name] = np.asarray(col.to_pylist())
    return out


def population(c: dict, sel: np.ndarray) -> dict:
    """Statistics of the runs selected by `sel` (a boolean mask on the runs table)."""
    n = int(sel.sum())
    if n == 0:
        return {'n_runs': 0}
    ms = c['ms_arcsec2'][sel]
    rms_runs = np.sqrt(ms)
    rms = pooled_rms(ms)
    se = float(np.std(ms, ddof=1) / math.sqrt(n) / (2 * rms)) if n > 1 and rms > 0 else 0.0
    return {'rms_arcsec': rms, 'p99_arcsec': pooled_percentile(c['hist'][sel], 99.0),
            'peak_arcsec': float(c['peak_arcsec'][sel].max()), 'mean_arcsec': float(c['mean_arcsec'][sel].mean()),
            'rms_se_arcsec': se, 'rms_band_arcsec': [float(np.percentile(rms_runs, 10)), float(np.percentile(rms_runs, 90))],
            'rms_min_max_arcsec': [float(rms_runs.min()), float(rms_runs.max())],
            'median_run_rms_arcsec': float(np.median(rms_runs)),
            'median_run_peak_arcsec': float(np.median(c['peak_arcsec'][sel])),
            'rms_encoder_arcsec': pooled_rms(c['rms_encoder_arcsec'][sel] ** 2),
            'current_limited_fraction': float(c['current_limited_fraction'][sel].mean()),
            'max_current_A': float(c['max_current_A'][sel].max()), 'n_runs': n}


def fit_k(speeds: list[float], rms: list[float], floor: float, exclude: set[float]) -> dict:
    """k in rms = sqrt(floor^2 + (k V^2)^2) (V in km/h), least squares in log rms over the windy
    speeds not in `exclude` (where the drive saturates); `floor`: the rms without wind."""
    pts = [(v, r) for v, r in zip(speeds, rms) if v > 0 and v not in exclude and r > 0 and math.isfinite(r)]
    if not pts:
        return {'k_arcsec_per_kmh2': float('nan'), 'speeds_kmh': [], 'floor_arcsec': floor}
    V = np.array([p[0] for p in pts])
    R = np.array([p[1] for p in pts])

    def resid(logk):
        return np.log(np.sqrt(floor ** 2 + (math.exp(logk) * V ** 2) ** 2)) - np.log(R)

    wind = np.sqrt(np.maximum(R ** 2 - floor ** 2, 1e-12 * R ** 2))
    k0 = float(np.exp(np.mean(np.log(wind / V ** 2))))
    res = scipy.optimize.least_squares(lambda q: resid(q[0]), [math.log(k0)])
    k = math.exp(res.x[0])
    rel = np.sqrt(floor ** 2 + (k * V ** 2) ** 2) / R - 1.0
    return {'k_arcsec_per_kmh2': k, 'floor_arcsec': floor, 'speeds_kmh': V.tolist(),
            'max_rel_residual': float(np.max(np.abs(rel)))}


def spec_speed(k: float, floor: float, limit: float = SPEC_ARCSEC) -> float:
    """Mean wind speed (km/h) at which the fitted rms reaches `limit` (inf if never, 0 if already)."""
    if not (k > 0) or not math.isfinite(k):
        return float('inf')
    if floor >= limit:
        return 0.0
    return math.sqrt(math.sqrt(limit ** 2 - floor ** 2) / k)


def _clean(x):
    """JSON-safe: numpy scalars to Python, non-finite floats to None."""
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, np.ndarray):
        return [_clean(v) for v in x.tolist()]
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def _skey(v: float) -> str:
    return f'{v:g}'


def _spec_speed_in(speeds) -> float:
    """The speed the ratios and the fleet ranking use: 20 km/h, or the nearest given."""
    windy = [v for v in speeds if v > 0] or list(speeds)
    return min(windy, key=lambda v: (abs(v - SPEC_SPEED_KMH), v))


def summarize(st, runs: pa.Table, margins: pa.Table, freq: pa.Table | None) -> dict:
    """summary.json (see the module docstring); `st`: the study's Settings."""
    from gmrt_study.wind_study import NOMINAL, conditions
    c = columns(runs)
    m = columns(margins)
    speeds = list(st.speeds)
    v_ref = _spec_speed_in(speeds)
    out: dict = {'controllers': {}, 'conditions': {}, 'fleet': {}, 'spec': {}, 'ratio_speed_kmh': v_ref}
    conds = conditions(st)
    curve = c['part'] == 'curve'
    for cond in conds:
        block = {}
        for ctrl in st.controllers:
            per = {}
            for v in speeds:
                sel = curve & (c['condition'] == cond.name) & (c['controller'] == ctrl) & (c['speed_kmh'] == v)
                per[_skey(v)] = population(c, sel)
            block[ctrl] = per
        out['conditions'][cond.name] = {'wind_model': cond.wind, 'tracking': cond.tracking, 'controllers': block}
    main = out['conditions']['main']['controllers']
    # linear predictions of the nominal antenna
    lin = {}
    for ctrl in st.controllers:
        sel = (m['antenna'] == NOMINAL) & (m['controller'] == ctrl)
        i = int(np.flatnonzero(sel)[0])
        lin[ctrl] = {_skey(v): {'rms_arcsec': float(m['pred_rms_arcsec'][i][j]),
                                'mean_arcsec': float(m['pred_mean_arcsec'][i][j]),
                                'gust_rms_arcsec': float(m['pred_gust_rms_arcsec'][i][j])}
                     for j, v in enumerate(speeds)}
    for ctrl in st.controllers:
        per = {}
        for v in speeds:
            d = dict(main[ctrl][_skey(v)])
            d['linear_prediction'] = lin[ctrl][_skey(v)]
            per[_skey(v)] = d
        floor = per[_skey(0.0)]['rms_arcsec'] if 0.0 in speeds else 0.0
        sat = {v for v in speeds if per[_skey(v)].get('current_limited_fraction', 0.0) > 0.01}
        kf = fit_k(speeds, [per[_skey(v)]['rms_arcsec'] for v in speeds], floor, sat)
        out['controllers'][ctrl] = {'speeds': per, 'k_arcsec_per_kmh2': kf['k_arcsec_per_kmh2'], 'k_fit': kf,
                                    'drive_saturates_kmh': sorted(sat)}
        ok = per[_skey(v_ref)]
        out['spec'][ctrl] = {'speed_kmh': v_ref, 'rms_arcsec': ok['rms_arcsec'], 'p99_arcsec': ok['p99_arcsec'],
                             'peak_arcsec': ok['peak_arcsec'], 'limit_arcsec': SPEC_ARCSEC,
                             'meets_rms': ok['rms_arcsec'] <= SPEC_ARCSEC, 'meets_p99': ok['p99_arcsec'] <= SPEC_ARCSEC,
                             'meets_peak': ok['peak_arcsec'] <= SPEC_ARCSEC,
                             'rms_reaches_limit_at_kmh': spec_speed(kf['k_arcsec_per_kmh2'], kf['floor_arcsec'])}
    # ratios at the spec speed
    cl = main.get('classical', {}).get(_skey(v_ref))
    ratios = {}
    for ctrl in st.controllers:
        if ctrl == 'classical' or cl is None:
            continue
        x = main[ctrl][_skey(v_ref)]
        ratios[ctrl] = {k: x[k] / cl[k] if cl[k] else float('nan') for k in ('rms_arcsec', 'p99_arcsec', 'peak_arcsec')}
        for cond in conds[1:]:
            y = out['conditions'][cond.name]['controllers']
            ratios[ctrl][f'rms_arcsec ({cond.name})'] = (y[ctrl][_skey(v_ref)]['rms_arcsec']
                                                        / y['classical'][_skey(v_ref)]['rms_arcsec'])
    if 'LQG' in ratios:
        out['ratio_lqg_classical'] = ratios['LQG']['rms_arcsec']
    if 'LQG + integral' in ratios:
        out['ratio_lqg_integral_classical'] = ratios['LQG + integral']['rms_arcsec']
    out['ratios'] = {'speed_kmh': v_ref, 'measured': ratios, 'published': PUBLISHED_RATIOS}
    out['gbt_k_arcsec_per_kmh2'] = GBT_K
    out['fleet'] = _fleet(st, c, m, main, v_ref)
    out['bandwidth_hz'] = {ctrl: float(m['bandwidth_hz'][(m['antenna'] == NOMINAL) & (m['controller'] == ctrl)][0])
                           for ctrl in st.controllers}
    if freq is not None and freq.num_rows:
        f = columns(freq)
        out['frequency'] = {str(ctrl): {'tf_max_dev_db': float(f['tf_max_dev_db'][i]),
                                        'tf_linear_lines': int(f['tf_linear_lines'][i]),
                                        'tf_lines': int(len(f['tf_f_hz'][i])),
                                        'tf_linear_band_hz': _band(f['tf_f_hz'][i], f['tf_snr_db'][i]),
                                        'tf_motor_reversed_fraction': float(f['tf_motor_reversed_fraction'][i]),
                                        'spectrum_speed_kmh': st.spectrum_speed_kmh,
                                        'spectrum_std_arcsec': float(f['spectrum_std_arcsec'][i]),
                                        'spectrum_mean_arcsec': float(f['spectrum_mean_arcsec'][i]),
                                        'spectrum_mean_linear_arcsec': float(f['spectrum_mean_lin_arcsec'][i])}
                            for i, ctrl in enumerate(f['controller'])}
    return _clean(out)


def _band(f, snr) -> list[float]:
    f, snr = np.asarray(f), np.asarray(snr)
    ok = snr >= 20.0
    return [float(f[ok].min()), float(f[ok].max())] if ok.any() else []


def _fleet(st, c, m, main, v_ref) -> dict:
    from gmrt_study.fleet import SPREADS
    from gmrt_study.wind_study import NOMINAL
    fleet = c['part'] == 'fleet'
    ants = []
    names = [NOMINAL] + [a.name for a in st.fleet]
    values = {a.name: dict(a.values) for a in st.fleet}
    for name in names:
        entry = {'name': name}
        if name in values:
            entry['values'] = values[name]
        per_ctrl = {}
        for ctrl in st.controllers:
            sel_m = (m['antenna'] == name) & (m['controller'] == ctrl)
            i = int(np.flatnonzero(sel_m)[0])
            entry['anti_resonance_hz'] = float(m['anti_resonance_hz'][i])
            d = {'phase_margin_deg': float(m['phase_margin_deg'][i]), 'gain_margin_db': float(m['gain_margin_db'][i]),
                 'vector_margin': float(m['vector_margin'][i]), 'delay_margin_s': float(m['delay_margin_s'][i]),
                 'bandwidth_hz': float(m['bandwidth_hz'][i]), 'stable': bool(m['stable'][i]), 'speeds': {}}
            for j, v in enumerate(st.speeds):
                sel = fleet & (c['antenna'] == name) & (c['controller'] == ctrl) & (c['speed_kmh'] == v)
                gust = c['gust'][sel]
                ms = c['ms_arcsec2'][sel]
                nom = fleet & (c['antenna'] == NOMINAL) & (c['controller'] == ctrl) & (c['speed_kmh'] == v)
                nom_same = nom & np.isin(c['gust'], gust)
                ratio = math.sqrt(ms.mean() / c['ms_arcsec2'][nom_same].mean()) if ms.size and nom_same.any() else float('nan')
                d['speeds'][_skey(v)] = {'rms_arcsec': pooled_rms(ms), 'n_runs': int(ms.size),
                                         'ratio_to_nominal': ratio,
                                         'rms_scaled_arcsec': ratio * main[ctrl][_skey(v)]['rms_arcsec'],
                                         'peak_arcsec': float(c['peak_arcsec'][sel].max()) if ms.size else float('nan'),
                                         'linear_rms_arcsec': float(m['pred_rms_arcsec'][i][j])}
            per_ctrl[ctrl] = d
        entry['controllers'] = per_ctrl
        ants.append(entry)
    worst = {}
    for ctrl in (st.controllers if st.fleet else ()):
        members = [a for a in ants if a['name'] != NOMINAL] or ants
        by_rms = max(members, key=lambda a: a['controllers'][ctrl]['speeds'][_skey(v_ref)]['rms_scaled_arcsec'])
        by_pm = min(members, key=lambda a: a['controllers'][ctrl]['phase_margin_deg'])
        x = by_rms['controllers'][ctrl]['speeds'][_skey(v_ref)]
        pooled = fleet & (c['antenna'] != NOMINAL) & (c['controller'] == ctrl) & (c['speed_kmh'] == v_ref)
        worst[ctrl] = {'antenna': by_rms['name'], 'rms_arcsec': x['rms_scaled_arcsec'],
                       'ratio_to_nominal': x['ratio_to_nominal'], 'speed_kmh': v_ref,
                       'lowest_phase_margin_antenna': by_pm['name'],
                       'lowest_phase_margin_deg': by_pm['controllers'][ctrl]['phase_margin_deg'],
                       'all_stable': all(a['controllers'][ctrl]['stable'] for a in ants),
                       'fleet_rms_arcsec': pooled_rms(c['ms_arcsec2'][pooled]) if pooled.any() else float('nan'),
                       'fleet_p99_arcsec': pooled_percentile(c['hist'][pooled], 99.0) if pooled.any() else float('nan')}
    return {'source': st.fleet_source, 'antennas_n': len(st.fleet), 'seeds_per_antenna': st.fleet_seeds,
            'duration_s': st.fleet_duration_s,
            'spreads': [{'key': s.key, 'sd': s.sd, 'lognormal': s.lognormal, 'also': list(s.also), 'source': s.source}
                        for s in SPREADS],
            'worst': worst, 'antennas': ants}
