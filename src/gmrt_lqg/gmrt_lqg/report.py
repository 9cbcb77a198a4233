"""`gmrt report chapter3 --out DIR`: the seed's chapter 3 figures and the seed-vs-project numbers.

Figures (PNG, matplotlib Agg):

* lqr_current.png, lqr_position.png        Fig 3.2, 3.3 (config/seed/lqr.yaml)
* lqtr_current.png, lqtr_position.png,
  lqtr_velocity.png, lqtr_bode.png          Fig 3.5-3.8 (config/seed/lqtr.yaml)
* estimator_errors.png                     Fig 3.11 / Table 3.1 (third program's experiment)
* tracker_step.png                         Fig 3.12: the LQG tracker's position step (sampled
                                           controller on the linear analog model)

and chapter3.json with the reproduced gains, Table 3.1 and the LQR peak current.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path

import numpy as np

from gmrt_common.params import load_params

__all__ = ['report_chapter3', 'main', 'SEED']

ARCSEC = 180.0 / math.pi * 3600.0

#: the seed's printed numbers (eq 3.28, 3.55, 3.56, 3.68; section 3.3.2)
SEED = {
    'K': [0.0076, 0.0002, 0.0073, 0.0000, 0.5197, 0.2630, -2.6507, 1.4928, 0.0040, -18.9278],
    'K1': [-3.5547, -0.0799, -24.2686, -0.0199, 2.9418e4, -1.1340e3, -6.1705e4, -3.6515e3, -0.3729, 4.7306e3],
    'K2': [1.0000e5, 7.7503e3],
    # eq 3.68 as printed: column by column, three numbers to a line
    'Ke_printed': [1.07106288, -9797895.87647351, 0.00094548, 0.00663667, 0.00006471, 0.00046285,
                   0.00003749, 0.00055409, -178.73408017, 40.94071224, -31588.23520335, 0.06470993,
                   -26.20085944, -23.52758256, -2.20879454, -2.44347976, -2.57993737, -3.92371986,
                   0.90455371, 24.79576052, 147.65373854, -1787.34080173, 0.10998122, 0.43789868,
                   0.00904554, 0.02619027, 0.01008977, 0.03965760, -27726.46239188, 3133.51609506],
    'I_peak': 79.0,
}


def seed_Ke() -> np.ndarray:
    """Eq 3.68 as a 10x3 matrix (the printed sequence is Ke column-major)."""
    return np.asarray(SEED['Ke_printed']).reshape(3, 10).T


def _config(name: str) -> Path:
    root = Path(os.environ.get('GMRT_ROOT', Path(__file__).resolve().parents[3]))
    return root / 'config' / 'seed' / name


def chapter3_numbers(lqr_cfg=None, lqtr_cfg=None) -> dict:
    """The reproduced numbers (and the intermediate designs) of chapter 3."""
    from gmrt_lqg.estimator import estimator_design, estimator_errors
    from gmrt_lqg.lqr import lqr_design, lqr_response, program_x0
    from gmrt_lqg.tracker import tracker_design
    p1 = load_params(lqr_cfg or _config('lqr.yaml'))
    p2 = load_params(lqtr_cfg or _config('lqtr.yaml'))
    lq = lqr_design(p1)
    resp = lqr_response(lq, program_x0(lq.model, p1.lqg.lqr_offset))
    td = tracker_design(p2)
    ed = estimator_design(p2, td)
    err = estimator_errors(ed, p2.lqg.ramp_rate)
    e_end = np.abs(err['error'][-1])
    table = {s: float(e_end[i]) for i, s in enumerate(('theta_m', 'omega_m', 'theta_g', 'omega_g', 'theta_c',
                                                       'omega_c', 'theta_uc', 'omega_uc', 'z', 'w'))}
    return {'p_lqr': p1, 'p_lqtr': p2, 'lqr': lq, 'lqr_response': resp, 'tracker': td, 'estimator': ed,
            'estimator_errors': err,
            'json': {'K': lq.K[0].tolist(), 'K1': td.K1[0].tolist(), 'K2': td.K2[0].tolist(),
                     'Ke': ed.Ke.tolist(), 'I_peak_A': float(np.max(np.abs(resp['I_a']))),
                     'table_3_1': table,
                     'riccati_residual': {'LQR': lq.solution.residual, 'LQTR': td.solution.residual,
                                          'estimator': ed.solution.residual}}}


def _fig(title: str, xlabel: str, ylabel: str):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.set_title(title)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.4)
    return fig, ax


def _save(fig, out: Path, name: str) -> str:
    import matplotlib.pyplot as plt
    fig.tight_layout()
    path = out / name
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return str(path)


def report_chapter3(out_dir, config: str | None = None) -> dict:
    """Write chapter 3's figures and chapter3.json to `out_dir`; returns {'files': [...], 'numbers': {...}}.

    `config`: the parameter set of the sampled-controller step (default config/azimuth.yaml).
    """
    from gmrt_lqg.metrics import freqresp, frequency_grid
    from gmrt_lqg.tracker import tracker_closed_loop, tracker_response
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    r = chapter3_numbers()
    files = []
    # --- LQR, Fig 3.2-3.3
    lr = r['lqr_response']
    fig, ax = _fig('LQR: motor current (Fig 3.2), 0.4167 deg initial offset', 't (s)', 'motor current I_a (A)')
    ax.plot(lr['t'], lr['I_a'])
    ax.axhline(-80, color='r', ls='--', lw=0.8, label='80 A limit')
    ax.axhline(80, color='r', ls='--', lw=0.8)
    ax.legend()
    files.append(_save(fig, out, 'lqr_current.png'))
    fig, ax = _fig('LQR: dish position (Fig 3.3), regulated from 0.4167 deg to 0', 't (s)', 'dish position theta_c (deg)')
    ax.plot(lr['t'], np.degrees(lr['theta_c']))
    files.append(_save(fig, out, 'lqr_position.png'))
    # --- LQTR, Fig 3.5-3.8
    td, p2 = r['tracker'], r['p_lqtr']
    tr = tracker_response(td, p2.lqg.ramp_rate)
    import matplotlib.pyplot as plt

    def start_and_whole(title: str, y, ylabel: str, name: str, t_zoom: float = 2.0) -> None:
        """Everything happens in the first second of the 100 s run: the start zoomed, the whole run beside it."""
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.8), gridspec_kw={'width_ratios': [1.3, 1]})
        sel = tr['t'] <= t_zoom
        a1.plot(tr['t'][sel], y[sel])
        a1.set_title(f'{title}: the first {t_zoom:g} s', fontsize=10)
        a2.plot(tr['t'], y)
        a2.set_title(f'the whole {tr["t"][-1]:.0f} s run', fontsize=10)
        a1.set_ylabel(ylabel)
        for a in (a1, a2):
            a.set_xlabel('t (s)')
            a.grid(True, alpha=0.4)
        files.append(_save(fig, out, name))

    start_and_whole('LQTR: motor current (Fig 3.5), 15 arcsec/s ramp from rest', tr['I_a'],
                    'motor current I_a (A)', 'lqtr_current.png')
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.8))
    sel = tr['t'] <= 2.0
    a1.plot(tr['t'][sel], tr['theta_c'][sel] * ARCSEC, label='dish theta_c')
    a1.plot(tr['t'][sel], tr['theta_ref'][sel] * ARCSEC, '--', label='reference theta_ref (15 arcsec/s)')
    a1.set_title('LQTR: dish position (Fig 3.6): the first 2 s', fontsize=10)
    a1.set_ylabel('position (arcsec)')
    a1.legend(fontsize=8, loc='upper left')
    err = (tr['theta_ref'] - tr['theta_c']) * ARCSEC
    sel = tr['t'] <= 10.0
    late = np.abs(err[tr['t'] >= 5.0]).max() if np.any(tr['t'] >= 5.0) else float('nan')
    a2.plot(tr['t'][sel], err[sel], 'r', lw=0.9, label='error theta_ref - theta_c (+: dish behind)')
    a2.set_title(f'tracking error, first 10 s (after 5 s: |error| < {late:.1e} arcsec)', fontsize=10)
    a2.set_ylabel('theta_ref - theta_c (arcsec)')
    a2.legend(fontsize=8, loc='upper right')
    for a in (a1, a2):
        a.set_xlabel('t (s)')
        a.grid(True, alpha=0.4)
    files.append(_save(fig, out, 'lqtr_position.png'))
    start_and_whole('LQTR: dish velocity (Fig 3.7)', tr['omega_c'] * ARCSEC, 'dish speed omega_c (arcsec/s)',
                    'lqtr_velocity.png')
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    f = frequency_grid(None, 1e-2, 1e2, 800)
    A12, B12 = tracker_closed_loop(td)
    C12 = np.zeros((1, 12))
    C12[0, 4] = 1.0
    # the program's bode(ss(a, b, [0 0 0 0 1 0 ...], 1)): input added at the velocity demand
    H_prog = freqresp(A12, B12, C12, np.ones((1, 1)), f)[:, 0, 0]
    from gmrt_lqg.tracker import reference_tf
    H_ref = freqresp(*reference_tf(td.model, td.K1, td.K2), f)[:, 0, 0]
    for H, lab in ((H_prog, "program's bode: u -> theta_c + u (d = 1)"), (H_ref, 'theta_ref -> theta_c')):
        a1.semilogx(f, 20 * np.log10(np.abs(H)), label=lab)
        a2.semilogx(f, np.degrees(np.unwrap(np.angle(H))), label=lab)
    a1.axhline(-3, color='k', lw=0.6, ls=':')
    a1.set_title('LQTR: Bode (Fig 3.8)')
    a1.set_ylabel('magnitude (dB re 1)')
    a2.set_ylabel('phase (deg)')
    a2.set_xlabel('frequency (Hz)')
    a1.legend(fontsize=8)
    for a in (a1, a2):
        a.grid(True, which='both', alpha=0.4)
    files.append(_save(fig, out, 'lqtr_bode.png'))
    # --- estimator errors, Fig 3.11 / Table 3.1
    ee = r['estimator_errors']
    fig, ax = _fig('Tracker with estimator: |x - x_e| (third program, lsim ZOH at 0.1 s; Table 3.1)', 't (s)',
                   '|x - x_e| (rad, or V for z and w)')
    # theta_c and theta_uc differ by 0.6 %: drawn with markers and dashes so both show
    styles = {0: dict(), 2: dict(), 4: dict(lw=5, alpha=0.45), 6: dict(ls='--', marker='o', markevery=0.08, ms=4),
              8: dict(), 9: dict(ls='-.')}
    for i, lab in ((0, 'theta_m (rad)'), (2, 'theta_g (rad)'), (4, 'theta_c (rad)'), (6, 'theta_uc (rad)'),
                   (8, 'z = x9 (V)'), (9, 'w = x10 (V)')):
        end = abs(ee['error'][-1, i])
        ax.semilogy(ee['t'][1:], np.abs(ee['error'][1:, i]) + 1e-300, label=f'{lab}: {end:.4g} at the end',
                    **styles[i])
    ax.legend(fontsize=7, loc='lower right')
    files.append(_save(fig, out, 'estimator_errors.png'))
    # --- tracker step, Fig 3.12: the sampled LQG on the linear analog model
    from gmrt_lqg.analysis import analog_plant, closed_loop_matrices, design_plant
    from gmrt_lqg.discrete import discrete_design
    pa = load_params(config) if config else load_params(_config('lqtr.yaml').parents[1] / 'azimuth.yaml')
    fig, ax = _fig(f'LQG tracker: position step (Fig 3.12), sampled at {pa.lqg.rate:g} Hz, linear, unit step',
                   't (s)', 'theta_c / step')
    for integral in (False, True):
        d = discrete_design(pa, integral=integral)
        for plant, ls in ((design_plant(d), '-'), (analog_plant(pa), '--')):
            Acl, Bv, _, Ccl, _ = closed_loop_matrices(d, plant)
            n = int(10.0 / d.T)
            x = np.zeros(Acl.shape[0])
            y = np.empty(n)
            for k in range(n):
                y[k] = Ccl[1] @ x
                x = Acl @ x + Bv[:, 0]
            ax.step(np.arange(n) * d.T, y, ls, where='post',
                    label=f"{'LQG + integral' if integral else 'LQG'} on the {plant.name.split(' (')[0]}")
    ax.legend(fontsize=8)
    files.append(_save(fig, out, 'tracker_step.png'))
    js = r['json']
    (out / 'chapter3.json').write_text(json.dumps(js, indent=1))
    files.append(str(out / 'chapter3.json'))
    return {'files': files, 'numbers': js}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='gmrt report chapter3', description="reproduce the seed's chapter 3")
    ap.add_argument('--out', default='out/chapter3', help='output directory')
    ap.add_argument('--config', default=None, help='parameter set of the sampled LQG step (default azimuth)')
    a = ap.parse_args(argv)
    res = report_chapter3(a.out, a.config)
    n = res['numbers']
    print(f"LQR peak motor current: {n['I_peak_A']:.1f} A (seed: about 79 A, limit 80 A)")
    for f in res['files']:
        print(f'wrote {f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
