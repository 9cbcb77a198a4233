"""``gmrt reduce --config CONFIG --order N [--rate HZ] [--json]``: model reduction of the eq 3.16 design model.

The design model (10 states; input the velocity demand R in V; outputs the
dish position theta_c in arcsec and the motor speed omega_m in rad/s, the
two the LQG measures) is split into its rigid-body integrator and a stable
part; the stable part is balanced and truncated (square-root method) so that
the whole has N states. Printed (and in --json): the Hankel singular values
(``hsv``), ``error_bound`` = 2 x the sum of the discarded ones, ``hinf_error``
= ||G - G_r||_inf (dense grid + refinement) which must not exceed it; the
same for the model sampled at --rate (zero-order hold; discrete Gramians);
python-control / slycot's ``hsvd`` and ``balred`` beside the own
implementation (their traps: ``hsvd`` refuses a discrete system,
``balred`` on a discrete system reduces it as if it were continuous); and
an LQG designed on the reduced and on the full model, both run on the full
model (``lqg``).
"""
from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np
import scipy.linalg as sla

__all__ = ['main', 'reduce_design_model']


def _err_system(sp_full, red, nu):
    Ae = sla.block_diag(sp_full.As, red.A[nu:, nu:])
    Be = np.vstack([sp_full.Bs, red.B[nu:]])
    Ce = np.hstack([sp_full.Cs, -red.C[:, nu:]])
    return Ae, Be, Ce, np.zeros((Ce.shape[0], Be.shape[1]))


def reduce_design_model(p, order: int, rate: float | None = None, lqg: bool = True) -> dict:
    import control as ct
    from gmrt_lqg.design_model import design_ss
    from .balanced import balanced_truncation, freqresp, hinf_norm, hsv, split
    from .lqg_reduced import ARCSEC, design, evaluate
    s = design_ss(p)
    A, B = np.asarray(s.A), np.asarray(s.B)
    C = np.vstack([s.C[1] * ARCSEC, s.C[0]])
    D = np.zeros((2, 1))
    out: dict = {'order_full': A.shape[0], 'order': order, 'outputs': ['theta_c (arcsec)', 'omega_m (rad/s)'],
                 'input': 'R (V)'}
    sp = split(A, B, C, D)
    red = balanced_truncation(A, B, C, D, order)
    e, w_pk = hinf_norm(*_err_system(sp, red, red.n_unstable))
    w_chk = np.geomspace(1e-2, 1e3, 50)
    unst = float(np.max(np.abs(freqresp(sp.Au, sp.Bu, sp.Cu, np.zeros_like(D), w_chk)
                               - freqresp(red.A[:red.n_unstable, :red.n_unstable], red.B[:red.n_unstable],
                                          red.C[:, :red.n_unstable], np.zeros_like(D), w_chk))))
    out['continuous'] = {'hsv': red.hsv.tolist(), 'n_unstable_kept': red.n_unstable, 'error_bound': red.error_bound,
                         'hinf_error': e, 'hinf_error_at_hz': w_pk / (2 * math.pi), 'bound_holds': bool(e <= red.error_bound * (1 + 1e-9)),
                         'unstable_part_difference': unst}
    out['hsv'], out['error_bound'], out['hinf_error'] = red.hsv.tolist(), red.error_bound, e
    # python-control with slycot on the stable part
    sst = ct.ss(sp.As, sp.Bs, sp.Cs, D)
    ref = {'hsvd': np.asarray(ct.hsvd(sst)).tolist()}
    ref['hsv_rel_diff_significant'] = float(np.max(np.abs(np.asarray(ref['hsvd'][:order]) / red.hsv[:order] - 1)))
    rb = ct.balred(sst, order - red.n_unstable, method='truncate')
    e_ct, _ = hinf_norm(sla.block_diag(sp.As, rb.A), np.vstack([sp.Bs, rb.B]), np.hstack([sp.Cs, -rb.C]), rb.D * 0 - rb.D)
    ref['balred_hinf_error'] = e_ct
    out['python_control'] = ref
    if rate:
        T = 1.0 / rate
        Phi = sla.expm(np.block([[A, B], [np.zeros((1, A.shape[0] + 1))]]) * T)
        Ad, Bd = Phi[:-1, :-1], Phi[:-1, -1:]
        spd = split(Ad, Bd, C, D, dt=T)
        redd = balanced_truncation(Ad, Bd, C, D, order, dt=T)
        ed, wd = hinf_norm(*_err_system(spd, redd, redd.n_unstable), dt=T)
        disc = {'rate_hz': rate, 'hsv': redd.hsv.tolist(), 'error_bound': redd.error_bound, 'hinf_error': ed,
                'bound_holds': bool(ed <= redd.error_bound * (1 + 1e-9)), 'n_unstable_kept': redd.n_unstable}
        sd = ct.ss(spd.As, spd.Bs, spd.Cs, D, T)
        try:
            ct.hsvd(sd)
            disc['python_control_hsvd'] = 'accepted'
        except Exception as exc:  # noqa: BLE001 - the trap itself is what is reported
            disc['python_control_hsvd'] = f'refused: {type(exc).__name__}: {exc}'
        import warnings
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter('always')
            rbd = ct.balred(sd, order - redd.n_unstable, method='truncate')
        disc['python_control_balred_order'] = int(rbd.nstates)
        disc['python_control_balred_warnings'] = [' '.join(str(w.message).split()) for w in caught]
        # balred reduces the discrete matrices with continuous Gramians: its model, read as discrete
        try:
            e_bd, _ = hinf_norm(sla.block_diag(spd.As, rbd.A), np.vstack([spd.Bs, rbd.B]),
                                np.hstack([spd.Cs, -rbd.C]), -rbd.D, dt=T)
        except np.linalg.LinAlgError:
            e_bd = math.inf
        disc['python_control_balred_hinf_error'] = e_bd
        disc['python_control_balred_hsv_used'] = hsv(spd.As, spd.Bs, spd.Cs, None).tolist()
        disc['hsv_continuous_gramians_of_discrete_matrices'] = disc['python_control_balred_hsv_used']
        out['discrete'] = disc
    if lqg:
        full_c = design(A, B, C)
        red_c = design(red.A, red.B, red.C)
        out['lqg'] = {'designed_on_full': evaluate(full_c, A, B, C),
                      f'designed_on_reduced_{order}': evaluate(red_c, A, B, C),
                      'reduced_on_reduced': evaluate(red_c, red.A, red.B, red.C)}
    return out


def _table(res: dict) -> str:
    keys = [('controller_order', 'controller states', '{:d}'), ('stable', 'stable on the full model', '{}'),
            ('overshoot_pct', 'step overshoot (%)', '{:.2f}'), ('settling_s', 'settling, 2 % (s)', '{:.2f}'),
            ('steady_error_pct', 'steady error (% of step)', '{:+.3f}'),
            ('peak_demand_V_per_arcmin', 'peak demand (V per arcmin step)', '{:.3f}'),
            ('bandwidth_hz', 'bandwidth -3 dB (Hz)', '{:.3f}'), ('phase_margin_deg', 'phase margin (deg)', '{:.1f}'),
            ('gain_margin_db', 'gain margin (dB)', '{:.1f}'), ('vector_margin', 'vector margin min|1+L|', '{:.3f}'),
            ('slowest_pole', 'slowest closed-loop pole (1/s)', '{:.3f}')]
    cols = list(res['lqg'])
    lines = [f"| metric | {' | '.join(c.replace('_', ' ') for c in cols)} |", '|---' * (len(cols) + 1) + '|']
    for k, lab, fmt in keys:
        vals = []
        for c in cols:
            v = res['lqg'][c].get(k)
            vals.append('-' if v is None else (fmt.format(v) if not isinstance(v, float) or math.isfinite(v) else 'inf'))
        lines.append(f"| {lab} | {' | '.join(vals)} |")
    return '\n'.join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='gmrt reduce', description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--config', required=True)
    ap.add_argument('--order', type=int, default=6)
    ap.add_argument('--rate', type=float, default=None, help='also the model sampled at this rate (Hz; default lqg.rate)')
    ap.add_argument('--no-lqg', action='store_true')
    ap.add_argument('--json', action='store_true')
    args = ap.parse_args(argv)
    from gmrt_common.cli_numbers import number
    number('--rate', args.rate, gt=0, le=1e5, unit='Hz', note='the sampled model\'s rate; default lqg.rate')
    from gmrt_common.params import ParamError, load_params
    try:
        p = load_params(args.config)
    except ParamError as exc:
        print(f'gmrt reduce: {exc}', file=sys.stderr)
        return 2
    if not 1 <= args.order <= 10:
        print(f'gmrt reduce: --order {args.order}: between 1 and the model order 10', file=sys.stderr)
        return 2
    try:
        res = reduce_design_model(p, args.order, args.rate or p.lqg.rate, lqg=not args.no_lqg)
    except ValueError as exc:
        print(f'gmrt reduce: {exc}', file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(res, indent=2, default=lambda o: None))
        return 0
    c = res['continuous']
    print(f"design model {res['order_full']} states -> {res['order']} ({c['n_unstable_kept']} integrator kept out)")
    print('Hankel singular values (stable part): ' + ' '.join(f'{v:.4g}' for v in c['hsv']))
    print(f"continuous: H-inf error {c['hinf_error']:.4g} <= bound {c['error_bound']:.4g}: {c['bound_holds']}")
    pc = res['python_control']
    print(f"slycot hsvd agrees to {pc['hsv_rel_diff_significant']:.1e} (kept values); slycot balred H-inf error "
          f"{pc['balred_hinf_error']:.4g}")
    if 'discrete' in res:
        d = res['discrete']
        print(f"discrete at {d['rate_hz']:g} Hz: H-inf error {d['hinf_error']:.4g} <= bound {d['error_bound']:.4g}: "
              f"{d['bound_holds']}\n  python-control hsvd: {d['python_control_hsvd']}\n  python-control balred "
              f"(continuous Gramians on discrete matrices): returns {d['python_control_balred_order']} states, not "
              f"{res['order'] - d['n_unstable_kept']}; H-inf error {d['python_control_balred_hinf_error']:.4g}"
              + ''.join(f"\n    slycot: {w}" for w in d['python_control_balred_warnings']))
    if 'lqg' in res:
        print(_table(res))
    return 0
