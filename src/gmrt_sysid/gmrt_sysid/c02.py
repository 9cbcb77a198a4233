"""``gmrt sysid c02 [--check CONFIG] [--out DIR] [--json]``: parameter sets that explain the seed's measurements.

The seed's measured figures (Table 2.5, section 2.3.2), which the nominal
Table 2.4 model does not reproduce:

==========================  =========  ==================================================
current-loop bandwidth      10 Hz      amplifier manual (Fig 2.21), Table 2.5
velocity-loop bandwidth     3.24 Hz    measured on C02 azimuth, Table 2.5
anti-resonance              ~1.0 Hz    sine sweep (Fig 2.18: C00; Fig 2.22: C02), 2.3.2
resonance                   ~1.2 Hz    the same sweeps
==========================  =========  ==================================================

The figures are computed as the chapter-2 report defines them, on the
linear model: current loop -3 dB (V_cmd -> I_a), velocity loop highest -3 dB
roll-off (V_d -> tacho), anti-resonance the deepest dip of |V_tacho / V_d|
in 0.5-3 Hz, resonance the lightly damped closed-loop pole pair in 0.3-3 Hz.

Four numbers; the parameters that move them (log sensitivities, printed):
forward_gain (or R_m: the current loop sees only their ratio), K_t (or the
tacho constant, the card's gains, J_m: the velocity loop sees K_t over the
reflected inertia), K_ad and J_uc (the dip at sqrt(K_ad / J_uc), the pole
above it by the ratio of J_uc to the load inertia, mostly the motor's
J_m N^2 N_s^2 = 2.3e7 kg m^2 reflected). The solve: forward_gain from the
10 Hz (the project's bandwidth effect), then (K_t, J_uc, K_ad) by least
squares on the other three in log coordinates.
"""
from __future__ import annotations

import argparse
import json
import math
import re
import sys
from pathlib import Path

import numpy as np
import scipy.optimize

from gmrt_common.params import load_params, replace

__all__ = ['TARGETS', 'figures', 'solve', 'sensitivity', 'write_c02', 'main']

TARGETS = {'current_loop_bandwidth_hz': 10.0, 'velocity_loop_bandwidth_hz': 3.24,
           'antiresonance_hz': 1.0, 'resonance_hz': 1.2}
FREE = ('motor.K_t', 'mechanics.J_uc', 'mechanics.K_ad')
PROBE = ('current_loop.forward_gain', 'motor.R_m', 'motor.K_t', 'motor.J_m', 'mechanics.J_uc', 'mechanics.K_ad',
         'mechanics.J_c', 'mechanics.K_gp', 'velocity_loop.C5', 'motor.k_tacho')


def _get(p, key):
    g, leaf = key.split('.')
    return float(getattr(getattr(p, g), leaf))


def figures(p) -> dict:
    """The four figures of the linear model of `p` (see the module doc)."""
    from gmrt_analysis.freqresp import modal_pairs
    from gmrt_analysis.loops import current_loop, velocity_loop
    from gmrt_sim.analog import analog_system
    from gmrt_velocity_loop.bandwidth import effective
    pe = effective(p)
    cur = current_loop(pe, np.geomspace(0.5, 3000, 900))
    f = np.geomspace(0.05, 30.0, 3000)
    vel = velocity_loop(pe, f)
    m = np.abs(vel.closed)
    sel = (f >= 0.5) & (f <= 3.0)
    i = int(np.argmin(m[sel]))
    sys = analog_system(pe)
    poles = modal_pairs(np.linalg.eigvals(sys.A), 0.3, 3.0)
    light = [q for q in poles if q[1] < 0.5]
    return {'current_loop_bandwidth_hz': float(cur.bandwidth_hz), 'velocity_loop_bandwidth_hz': float(vel.bandwidth_hz),
            'antiresonance_hz': float(f[sel][i]), 'resonance_hz': float(light[0][0]) if light else float('nan'),
            'resonance_damping': float(light[0][1]) if light else float('nan')}


def _with(p, x: np.ndarray, keys=FREE):
    return replace(p, {k: _get(p, k) * math.exp(float(v)) for k, v in zip(keys, x)})


def nominal_dip(p) -> float:
    return figures(p)['antiresonance_hz']


def solve(p0, targets=TARGETS):
    """(p, figures): the current loop at the target bandwidth, then (K_t, J_uc, K_ad) on the other three."""
    p = replace(p0, {'effects.current_loop_bandwidth.enabled': True,
                     'effects.current_loop_bandwidth.bandwidth_hz': float(targets['current_loop_bandwidth_hz'])})
    names = ('velocity_loop_bandwidth_hz', 'antiresonance_hz', 'resonance_hz')

    def r(x):
        fg = figures(_with(p, x))
        return np.array([math.log(fg[n] / targets[n]) for n in names])

    # start where the dip alone points: J_uc up by (1.2 / 1.0)^(1 / 0.47) (its log sensitivity)
    x0 = np.array([0.0, math.log(nominal_dip(p) / targets['antiresonance_hz']) / 0.47, 0.0])
    sol = scipy.optimize.least_squares(r, x0, diff_step=1e-3, xtol=1e-8, ftol=1e-10, max_nfev=80,
                                       bounds=(-1.5, 1.5))
    q = _with(p, sol.x)
    return q, figures(q)


def sensitivity(p, keys=PROBE) -> tuple[np.ndarray, list[str], list[str]]:
    """d ln(figure) / d ln(parameter) at p, by central differences (3 % steps)."""
    names = list(TARGETS)
    S = np.zeros((len(names), len(keys)))
    for j, k in enumerate(keys):
        v = _get(p, k)
        if k == 'current_loop.forward_gain':
            p = replace(p, {'effects.current_loop_bandwidth.enabled': False})
        hi, lo = figures(replace(p, {k: v * 1.03})), figures(replace(p, {k: v / 1.03}))
        S[:, j] = [(math.log(hi[n]) - math.log(lo[n])) / (2 * math.log(1.03)) for n in names]
    return S, names, list(keys)


def write_c02(src: Path, dst: Path, p, fig: dict, nominal: dict, S, rows, cols) -> None:
    """azimuth.yaml with the C02 values and the reasoning in comments (every other line kept)."""
    text = src.read_text().splitlines()
    changes = {'K_t': ('motor', _get(p, 'motor.K_t')), 'J_uc': ('mechanics', _get(p, 'mechanics.J_uc')),
               'K_ad': ('mechanics', _get(p, 'mechanics.K_ad'))}
    base = load_params(src)
    why = {
        'K_t': f"N m/A, C02 FIT: velocity loop {fig['velocity_loop_bandwidth_hz']:.3f} Hz (measured 3.24, nominal "
               f"{nominal['velocity_loop_bandwidth_hz']:.2f}); x{_get(p, 'motor.K_t') / base.motor.K_t:.3f} of 0.5. "
               "Stands for the loop gain K_t k_tacho / (J_m N^2 N_s^2 + ...): a worn K_t, a tacho, pot or J_m off "
               "give the same figure",
        'J_uc': f"kg m^2, C02 FIT: with K_ad, the dip {fig['antiresonance_hz']:.3f} Hz (measured ~1.0) and the "
                f"pole {fig['resonance_hz']:.3f} Hz (measured ~1.2); x{_get(p, 'mechanics.J_uc') / base.mechanics.J_uc:.3f}"
                " of T2.4 (counterweights vary between antennas, seed 2.4)",
        'K_ad': f"N m/rad, C02 FIT: the dip sits near sqrt(K_ad / J_uc); x{_get(p, 'mechanics.K_ad') / base.mechanics.K_ad:.3f}"
                " of T2.4",
    }
    out, section = [], None
    for ln in text:
        m = re.match(r'^(\s{4})(\w+):\s*$', ln)
        if m:
            section = m.group(2)
        m2 = re.match(r'^(\s+)(\w+):\s*([^#]*?)\s*(#.*)?$', ln)
        if m2 and m2.group(2) in changes and changes[m2.group(2)][0] == section:
            out.append(f'{m2.group(1)}{m2.group(2)}: {changes[m2.group(2)][1]:.6g}  # {why[m2.group(2)]}')
            continue
        if section == 'current_loop_bandwidth' and m2 and m2.group(2) == 'enabled':
            out.append(f'{m2.group(1)}enabled: true    # C02: the amplifier manual\'s 10 Hz (T2.5 measured), '
                       'forward_gain re-solved for it; R_m / forward_gain cannot be told apart by this one number')
            continue
        out.append(ln)
    sens = ['# Sensitivities d ln(figure) / d ln(parameter) at this set (gmrt sysid c02):',
            '#   ' + ' '.join(f'{c.split(".")[-1]:>8s}' for c in cols)]
    for i, r in enumerate(rows):
        sens.append(f'#   ' + ' '.join(f'{v:8.3f}' for v in S[i]) + f'   {r}')
    hdr = ['# GMRT azimuth axis, antenna C02: the seed\'s measured figures (Table 2.5, section 2.3.2)',
           f"# reproduced: current loop {fig['current_loop_bandwidth_hz']:.2f} Hz (10), velocity loop "
           f"{fig['velocity_loop_bandwidth_hz']:.3f} Hz (3.24), anti-resonance {fig['antiresonance_hz']:.3f} Hz (~1.0),",
           f"# resonance {fig['resonance_hz']:.3f} Hz (~1.2). Written by `gmrt sysid c02 --write config/azimuth_c02.yaml`",
           '# from config/azimuth.yaml; only K_t, J_uc, K_ad and the current-loop bandwidth differ.',
           '# Four numbers cannot tell apart: R_m from forward_gain (the current loop), K_t from k_tacho, the card',
           '# gains and J_m (the velocity loop gain), J_c from J_m (the load inertia under the pole); J_uc and K_ad',
           '# are told apart only through the pole/dip ratio, i.e. through the assumed load inertia.',
           '# The anti-resonance was measured on C00 (Fig 2.18), the bandwidth on C02: one antenna is assumed.'] + sens
    body = [ln for ln in out if not ln.startswith('#')] if out and out[0].startswith('#') else out
    while body and body[0].startswith('#'):
        body = body[1:]
    dst.write_text('\n'.join(hdr + body) + '\n')


def _plots(p_nom, p_c02, out: Path) -> list[Path]:
    from gmrt_analysis import plots
    from gmrt_analysis.chapter2 import SWEEP
    from gmrt_analysis.loops import velocity_loop
    from gmrt_analysis.sweep import sweep_gain
    from gmrt_sim.batch import Scenario, Simulator
    from gmrt_velocity_loop.bandwidth import effective
    plt = plots.plt
    files = []
    fig, am, ap = plots.bode_axes('Closed velocity loop (Fig 2.17): nominal Table 2.4 set vs the C02 set')
    for p, lab in ((p_nom, 'nominal (config/azimuth.yaml)'), (p_c02, 'C02 (config/azimuth_c02.yaml)')):
        v = velocity_loop(effective(p))
        plots.bode(am, ap, v.f, v.closed, f'{lab}: {v.bandwidth_hz:.2f} Hz', scale=v.dc_gain)
    am.axhline(-3, color='k', lw=0.6, ls=':')
    am.axvline(3.24, color='C3', ls=':', lw=0.8, label='C02 measured 3.24 Hz')
    am.set_ylim(-40, 15)
    am.legend(fontsize=8)
    files.append(plots.save(fig, out / 'c02_velocity_loop_bode.png'))
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for p, lab in ((p_nom, 'nominal'), (p_c02, 'C02')):
        res = Simulator(p).run(Scenario(duration=SWEEP.t0 + SWEEP.T + 1.0, test_input=SWEEP, controller='none',
                                        record_every=0.002))
        sg = sweep_gain(res.t, res.test_input, res.signal('V_tacho'), SWEEP)
        fd, _ = sg.dip(0.5, 3.0)
        ax.semilogx(sg.f, 20 * np.log10(sg.gain / sg.low_gain()), label=f'{lab}: dip at {fd:.2f} Hz')
    ax.axvline(1.0, color='C3', ls=':', lw=0.8, label='measured dip ~1.0 Hz')
    ax.axvline(1.2, color='C4', ls=':', lw=0.8, label='measured resonance ~1.2 Hz')
    ax.set_xlim(SWEEP.f0, SWEEP.fT)
    ax.set_ylim(-30, 10)
    ax.set_xlabel('frequency (Hz)')
    ax.set_ylabel('sweep gain (dB re low frequency)')
    ax.set_title('Simulated log sine sweep (Figs 2.18-2.19): nominal vs C02', fontsize=10)
    ax.grid(True, which='both', alpha=0.3)
    ax.legend(fontsize=8)
    files.append(plots.save(fig, out / 'c02_sine_sweep.png'))
    return files


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='gmrt sysid c02', description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--config', default='config/azimuth.yaml', help='the nominal set to start from')
    ap.add_argument('--check', default=None, help='a params file whose figures are checked against the targets')
    ap.add_argument('--write', default=None, help='write the solved set (with its reasoning) to this file')
    ap.add_argument('--out', default=None, help='directory for the nominal-vs-C02 chapter-2 figures')
    ap.add_argument('--json', action='store_true')
    args = ap.parse_args(argv)
    from gmrt_common.params import ParamError
    try:
        p0 = load_params(args.config)
        pc = load_params(args.check) if args.check else None
    except ParamError as exc:
        print(f'gmrt sysid c02: {exc}', file=sys.stderr)
        return 2
    nominal = figures(p0)
    if pc is None:
        pc, fig = solve(p0)
    else:
        fig = figures(pc)
    S, rows, cols = sensitivity(pc)
    err = {k: fig[k] / v - 1 for k, v in TARGETS.items()}
    res = {'targets': TARGETS, 'nominal': nominal, 'c02': fig, 'relative_error': err,
           'within_5pct': bool(all(abs(e) <= 0.05 for e in err.values())),
           'params': {k: _get(pc, k) for k in ('motor.K_t', 'mechanics.J_uc', 'mechanics.K_ad', 'motor.R_m')},
           'sensitivity': {'figures': rows, 'params': cols, 'matrix': S.round(4).tolist()}}
    sv = np.linalg.svd(S, compute_uv=False)
    res['sensitivity']['singular_values'] = sv.tolist()
    if args.write:
        write_c02(Path(args.config), Path(args.write), pc, fig, nominal, S, rows, cols)
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        res['files'] = [str(f) for f in _plots(p0, pc, out)]
    if args.json:
        print(json.dumps(res, indent=2))
        return 0
    print(f"{'figure':28s} {'measured':>9s} {'nominal':>9s} {'C02 set':>9s} {'error':>8s}")
    for k, v in TARGETS.items():
        print(f'{k:28s} {v:9.3f} {nominal[k]:9.3f} {fig[k]:9.3f} {100 * err[k]:+7.2f} %')
    print('parameters: ' + ', '.join(f'{k} = {v:.5g}' for k, v in res['params'].items()))
    print('log sensitivities (rows: figures; columns: ' + ', '.join(c.split('.')[-1] for c in cols) + ')')
    for i, r in enumerate(rows):
        print(f'  {r:28s} ' + ' '.join(f'{v:7.3f}' for v in S[i]))
    print(f"within 5 %: {res['within_5pct']}")
    if args.write:
        print(f'wrote {args.write}')
    return 0 if res['within_5pct'] else 1
