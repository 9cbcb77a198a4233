"""`gmrt design lqr|lqtr|estimator|lqg|lqi --config FILE [--json]`.

Prints the gains (seed sign conventions: LQR u = -K x; tracker u = K1 x + K2 v;
LQI u = K1 x + Ki xi + K2 v; estimator xe' = (A + Ke C) xe + B u - Ke y), the
closed-loop poles, bandwidth, stability margins and the Riccati residuals with
every solver's verdict. `lqg` is chapter 3's tracker + estimator (continuous, as
the third program) and, under `discrete`, the sampled controller at lqg.rate with
its margins on the design model and on the project's analog model.

JSON keys: K, K1, K2, Ke (10 rows of 3, row = state), Ki, poles ([re, im] pairs,
1/s), riccati_residual (the largest componentwise residual of the design's
Riccati equations), riccati (per equation: residual, solver, every route),
bandwidth_hz, margins, discrete (lqg only).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys

import numpy as np

from gmrt_common.params import ParamError, load_params
from gmrt_lqg.checks import DesignError
from gmrt_lqg.design_model import STATES
from gmrt_lqg.riccati import RiccatiError, RiccatiSolution

__all__ = ['main', 'design']

KINDS = ('lqr', 'lqtr', 'estimator', 'lqg', 'lqi')


def _poles(ev) -> list:
    ev = np.sort_complex(np.asarray(ev))
    return [[float(z.real), float(z.imag)] for z in ev]


def _riccati(sol: RiccatiSolution) -> dict:
    return {'residual': sol.residual, 'solver': sol.solver, 'spread': sol.spread,
            'routes': [{'solver': c.solver, 'residual': None if not np.isfinite(c.residual) else c.residual,
                        'residual_normwise': None if not np.isfinite(c.residual_norm) else c.residual_norm,
                        'stabilising': c.stabilising, 'trusted': c.trusted, 'agrees': c.agrees,
                        'error': c.error} for c in sol.candidates]}


def _margins(m) -> dict:
    d = dataclasses.asdict(m)
    return {k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in d.items()}


def design(kind: str, p) -> dict:
    """Run one design; returns the JSON-ready result."""
    out: dict = {'design': kind}
    if kind == 'lqr':
        from gmrt_lqg.lqr import lqr_design
        d = lqr_design(p)
        out.update(K=d.K[0].tolist(), poles=_poles(d.poles), bandwidth_hz=d.bandwidth_hz,
                   margins=_margins(d.margins), riccati={'LQR': _riccati(d.solution)})
    elif kind == 'lqtr':
        from gmrt_lqg.tracker import tracker_design
        d = tracker_design(p)
        out.update(K1=d.K1[0].tolist(), K2=d.K2[0].tolist(), poles=_poles(d.poles), bandwidth_hz=d.bandwidth_hz,
                   margins=_margins(d.margins), riccati={'LQTR': _riccati(d.solution)},
                   sylvester_residual=d.sylvester_residual)
    elif kind == 'estimator':
        from gmrt_lqg.estimator import estimator_design
        e = estimator_design(p)
        out.update(K1=e.tracker.K1[0].tolist(), K2=e.tracker.K2[0].tolist(), Ke=e.Ke.tolist(),
                   poles=_poles(e.error_poles), design_poles=_poles(e.design_poles),
                   estimator_model=e.model_name,
                   riccati={'LQTR': _riccati(e.tracker.solution), 'estimator': _riccati(e.solution)})
    elif kind == 'lqi':
        from gmrt_lqg.lqi import lqi_design
        d = lqi_design(p)
        out.update(K1=d.K1[0].tolist(), Ki=float(d.Ki[0, 0]), K2=d.K2[0].tolist(),
                   K=d.K1[0].tolist() + [float(d.Ki[0, 0])], poles=_poles(d.poles), bandwidth_hz=d.bandwidth_hz,
                   margins=_margins(d.margins), riccati={'LQI': _riccati(d.solution)},
                   sylvester_residual=d.sylvester_residual)
    elif kind == 'lqg':
        from gmrt_lqg.analysis import analog_plant, design_plant, sampled_loop
        from gmrt_lqg.discrete import discrete_design
        from gmrt_lqg.estimator import estimator_design
        e = estimator_design(p)
        d = discrete_design(p)
        on_model = sampled_loop(d, design_plant(d))
        on_analog = sampled_loop(d, analog_plant(p))
        # chapter 3's LQG (continuous): tracker poles and estimator error poles (separation)
        out.update(K1=e.tracker.K1[0].tolist(), K2=e.tracker.K2[0].tolist(), Ke=e.Ke.tolist(),
                   poles=_poles(np.concatenate([e.tracker.poles, e.error_poles])),
                   bandwidth_hz=e.tracker.bandwidth_hz, margins=_margins(e.tracker.margins))
        out['discrete'] = {
            'rate_hz': d.rate, 'integral': d.integral, 'u_max': d.u_max,
            'K1': d.K1[0].tolist(), 'Ki': float(d.Ki[0, 0]), 'K2': d.K2[0].tolist(),
            'M': d.M.tolist(), 'M_form': 'current estimator: x^ = x- + M (y - C x-)',
            'poles_z': _poles(on_model.poles), 'spectral_radius': on_model.spectral_radius,
            'bandwidth_hz': on_model.bandwidth_hz, 'margins': _margins(on_model.margins),
            'analog_model': {'stable': on_analog.stable, 'spectral_radius': on_analog.spectral_radius,
                             'bandwidth_hz': on_analog.bandwidth_hz, 'margins': _margins(on_analog.margins)}}
        out['riccati'] = {'LQTR': _riccati(e.tracker.solution), 'estimator': _riccati(e.solution),
                          'discrete regulator': _riccati(d.regulator), 'discrete estimator': _riccati(d.filter)}
    else:
        raise ValueError(f'unknown design {kind!r}; choose one of {", ".join(KINDS)}')
    out['riccati_residual'] = max(r['residual'] for r in out['riccati'].values())
    return out


def _vec(name: str, v, labels=STATES) -> str:
    v = list(v)
    lab = labels if len(v) == len(labels) else [f'{i + 1}' for i in range(len(v))]
    return f'{name} = [' + '  '.join(f'{x:.5g}' for x in v) + ']' + (
        '\n    (' + ', '.join(lab) + ')' if len(v) == len(labels) else '')


def _text(r: dict) -> str:
    lines = [f"design: {r['design']}"]
    for k in ('K', 'K1'):
        if k in r and not (k == 'K' and r['design'] == 'lqi'):
            lines.append(_vec(k, r[k]))
    if 'Ki' in r:
        lines.append(f"Ki = {r['Ki']:.5g}")
    if 'K2' in r:
        lines.append(_vec('K2', r['K2'], ('theta_ref', 'omega_ref')))
    if 'Ke' in r:
        lines.append('Ke (rows: states; columns: omega_m, theta_c, z)')
        for s, row in zip(STATES, r['Ke']):
            lines.append(f'  {s:<9}' + ''.join(f'{x:>16.8g}' for x in row))
    lines.append('closed-loop poles, s (1/s):' if r['design'] != 'estimator' else
                 'estimator error poles eig(A + Ke C), s (1/s):')
    for re_, im in r['poles']:
        f = math.hypot(re_, im) / (2 * math.pi)
        lines.append(f'  {re_:+.5g} {im:+.5g}j   ({f:.4g} Hz)')
    if 'bandwidth_hz' in r:
        lines.append(f"bandwidth (theta_ref -> theta_c, -3 dB): {r['bandwidth_hz']:.3g} Hz")
    if 'margins' in r:
        lines.append('margins at the plant input (state feedback): ' + _margin_text(r['margins']))
    if 'discrete' in r:
        d = r['discrete']
        lines.append(f"sampled LQG at {d['rate_hz']:g} Hz, integral action {'on' if d['integral'] else 'off'}, "
                     f"output limit +-{d['u_max']:g} V")
        lines.append('  ' + _vec('K1', d['K1']).replace('\n', '\n  '))
        lines.append(f"  Ki = {d['Ki']:.5g}")
        lines.append('  ' + _vec('K2', d['K2'], ('theta_ref', 'omega_ref')))
        lines.append('  M (current-estimator gain; rows: states; columns: omega_m, theta_c, z)')
        for s_, row in zip(STATES, d['M']):
            lines.append(f'    {s_:<9}' + ''.join(f'{x:>16.8g}' for x in row))
        lines.append(f"  on the design model: spectral radius {d['spectral_radius']:.6f}, bandwidth "
                     f"{d['bandwidth_hz']:.3g} Hz, margins " + _margin_text(d['margins']))
        a = d['analog_model']
        lines.append(f"  on the analog model: {'stable' if a['stable'] else 'UNSTABLE'} (spectral radius "
                     f"{a['spectral_radius']:.6f}), bandwidth {a['bandwidth_hz']:.3g} Hz, margins "
                     + _margin_text(a['margins']))
    lines.append(f"Riccati residual (componentwise, largest): {r['riccati_residual']:.2e}")
    for eq, info in r['riccati'].items():
        lines.append(f"  {eq}: accepted {info['solver']} (residual {info['residual']:.2e}, spread {info['spread']:.1e})")
        for c in info['routes']:
            if c['error']:
                lines.append(f"    {c['solver']:<24} failed: {c['error']}")
            else:
                tag = 'trusted' if c['trusted'] and c['agrees'] else ('trusted, disagrees' if c['trusted'] else 'rejected')
                lines.append(f"    {c['solver']:<24} residual {c['residual']:.2e} (normwise {c['residual_normwise']:.2e}), {tag}")
    if 'sylvester_residual' in r:
        lines.append(f"  P12 (Sylvester) residual: {r['sylvester_residual']:.2e}")
    return '\n'.join(lines)


def _margin_text(m: dict) -> str:
    up = 'inf' if m['gain_margin_db'] is None else f"+{m['gain_margin_db']:.1f} dB"
    lo = '-inf' if m['gain_margin_low_db'] is None else f"{m['gain_margin_low_db']:.1f} dB"
    pm = 'n/a' if m['phase_margin_deg'] is None else f"{m['phase_margin_deg']:.1f} deg"
    fc = '' if m['gain_crossover_hz'] is None else f" at {m['gain_crossover_hz']:.3g} Hz"
    dm = 'inf' if m['delay_margin_s'] is None else f"{m['delay_margin_s'] * 1e3:.0f} ms"
    return f"gain {up} / {lo}, phase {pm}{fc}, vector margin {m['vector_margin']:.2f}, delay margin {dm}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='gmrt design', description='design an optimal controller on the eq 3.16 model')
    ap.add_argument('kind', choices=KINDS)
    ap.add_argument('--config', required=True, help='parameter file, e.g. config/seed/lqtr.yaml')
    ap.add_argument('--json', action='store_true', help='print JSON')
    a = ap.parse_args(argv)
    try:
        p = load_params(a.config)
        r = design(a.kind, p)
    except (ParamError, DesignError, RiccatiError) as exc:
        print(f'gmrt design {a.kind}: {exc}', file=sys.stderr)
        return 2
    print(json.dumps(r, indent=1) if a.json else _text(r))
    return 0


if __name__ == '__main__':
    sys.exit(main())
