"""``gmrt sysid era|n4sid RECORDING [--model CONFIG] [--out DIR] [--json]``: state-space models and modal tables.

The test input and the three measured outputs, decimated to --fs (default
50 Hz: the modes below 20 Hz; the decimation filter's band edge at 20-25 Hz
gives spurious modes there, which are not reported). Uncertainties (1 sigma)
are the spread of the same method on 4 contiguous quarters of the record,
over sqrt(4). ERA is checked against python-control's
``eigensys_realization`` on the same Markov parameters, N4SID against the
``nfoursid`` package on the same data (same order and block rows).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

__all__ = ['era_main', 'n4sid_main', 'identify']

BLOCKS = 4


def _mode_rows(ms):
    return [m.as_json() for m in ms]


def identify(rec, method: str = 'era', fs: float = 50.0, order: int | None = None, f_max: float = 20.0,
             block_rows: int = 20, p=None, compare: bool = True) -> dict:
    """Model, modal table with spread, comparisons; a dict (JSON-able) and the diagram."""
    from . import era as E
    from .iddata import from_recording
    from .modal import match, model_modes, modes, with_spread
    d = from_recording(rec, fs=fs)
    out: dict = {'method': method, 'fs_hz': fs, 'outputs': d.names, 'samples': d.n}
    mk = E.markov(d)
    r, s, n_auto = E.choose_size(mk, 20, f_max)
    n = order or n_auto
    diagram = E.stabilisation(mk, max(20, n), r, s, f_max)
    if method == 'era':
        m = E.era(mk, order=n, r=r, s=s)
        out.update(hankel={'block_rows': r, 'columns': s, 'markov_significant': mk.significant_length},
                   order=n, singular_values=m.sv[:30].tolist(), noise_sv=m.noise_sv)
        row = next(x for x in diagram if x['order'] == n) if any(x['order'] == n for x in diagram) else None
        keep = [q for q in (row['modes'] if row else []) if q['run'] >= 3]
        full = [mm for mm in m.modes(f_max) if any(abs(mm.freq_hz - q['freq_hz']) < 1e-9 for q in keep)] if row else m.modes(f_max)
        per = [E.era(E.markov(b, taps=min(mk.h.shape[0], b.n // 5)), order=n, r=r, s=s).modes(f_max)
               for b in d.blocks(BLOCKS)]
        if compare:
            import control as ct
            sysd, _ = ct.eigensys_realization(mk.h.T[:, None, :], r=n, m=r, n=s, dt=d.dt)
            ev_ct = np.sort_complex(np.linalg.eigvals(sysd.A))
            ev_own = np.sort_complex(np.linalg.eigvals(m.A))
            out['python_control'] = {'max_eig_diff': float(np.max(np.abs(ev_ct - ev_own))),
                                     'modes': _mode_rows(modes(sysd.A, d.dt, f_max))}
    else:
        from .n4sid import n4sid
        m = n4sid(d, order=n, block_rows=block_rows)
        out.update(order=n, block_rows=block_rows, singular_values=m.sv[:30].tolist())
        full = m.modes(f_max)
        per = [n4sid(b, order=n, block_rows=block_rows).modes(f_max) for b in d.blocks(BLOCKS)]
        if compare:
            import pandas as pd
            from nfoursid.nfoursid import NFourSID
            df = pd.DataFrame({'u': d.u, **{f'y{k}': d.y[:, k] for k in range(d.y.shape[1])}})
            nf = NFourSID(df, output_columns=[f'y{k}' for k in range(d.y.shape[1])], input_columns=['u'],
                          num_block_rows=block_rows)
            nf.subspace_identification()
            ss, _ = nf.system_identification(rank=n)
            nm = modes(ss.a, d.dt, f_max)
            pairs = [(a, b) for a, b in zip(full, match(full, nm)) if b is not None]
            out['nfoursid'] = {'modes': _mode_rows(nm),
                               'max_freq_rel_diff': max((abs(b.freq_hz / a.freq_hz - 1) for a, b in pairs), default=None)}
    table = with_spread(full, per)
    out['modes'] = _mode_rows(table)
    if p is not None:
        mm = model_modes(p, f_max)
        out['model_modes'] = _mode_rows(mm)
        cmp = []
        for a, b in zip(mm, match(mm, table, tol=0.1)):
            cmp.append({'model_hz': a.freq_hz, 'model_damping': a.damping,
                        'identified_hz': None if b is None else b.freq_hz,
                        'identified_damping': None if b is None else b.damping,
                        'freq_error': None if b is None else b.freq_hz / a.freq_hz - 1,
                        'damping_error': None if b is None else b.damping / a.damping - 1})
        out['against_model'] = cmp
    return out, diagram, mk


def _plot(res: dict, diagram: list, mk, rec, path: Path) -> None:
    from gmrt_analysis import plots
    from .frf import estimate
    plt = plots.plt
    fig, ax = plt.subplots(figsize=(8, 5.5))
    for row in diagram:
        for q in row['modes']:
            st = q['run'] >= 3
            ax.plot(q['freq_hz'], row['order'], 'o' if st else 'x', color='C0' if st else '0.6', ms=5 if st else 4,
                    mfc='C0' if st else 'none')
    ax.plot([], [], 'o', color='C0', label='stable over 3 orders (f 1 %, damping 5 %)')
    ax.plot([], [], 'x', color='0.6', label='not stable (noise)')
    for m in res.get('model_modes', []):
        ax.axvline(m['freq_hz'], color='k', ls=':', lw=0.8)
    if res.get('model_modes'):
        ax.plot([], [], 'k:', label='model modes')
    ax.axhline(res['order'], color='C3', lw=0.6, ls='--', label=f"chosen order {res['order']}")
    ax.set_xscale('log')
    ax.set_xlabel('frequency (Hz)')
    ax.set_ylabel('model order')
    t = rec.times('test_input')
    F = estimate(rec.test_input[t >= res.get('start', 0)], rec.analog['V_tacho'][t >= res.get('start', 0)],
                 1.0 / rec.dt, segment_s=10.0) if 'V_tacho' in rec.analog else None
    if F is not None:
        a2 = ax.twinx()
        sel = (F.f > 0.1) & (F.f < res['fs_hz'] / 2)
        a2.semilogx(F.f[sel], 20 * np.log10(np.abs(F.H1[sel])), color='C1', lw=0.8, alpha=0.7)
        a2.set_ylabel('|tacho / test input| (dB), Welch H1', color='C1')
    hk = res.get('hankel')
    ax.set_title(f"{res['method'].upper()} stabilisation diagram"
                 + (f" (Hankel {hk['block_rows']} x {hk['columns']} blocks, from the data)" if hk else ''), fontsize=10)
    ax.grid(True, which='both', alpha=0.3)
    ax.legend(fontsize=7, loc='upper left')
    plots.save(fig, path)


def _main(argv, method: str) -> int:
    ap = argparse.ArgumentParser(prog=f'gmrt sysid {method}', description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('recording', help='bag directory, or DAQ text file (with --map)')
    ap.add_argument('--model', default=None, help="params file: compare with the model's closed-loop modes")
    ap.add_argument('--map', default=None)
    ap.add_argument('--rate', type=float, default=None)
    ap.add_argument('--fs', type=float, default=50.0, help='identification sample rate (Hz)')
    ap.add_argument('--order', type=int, default=None, help='model order (default: from the stabilisation diagram)')
    ap.add_argument('--block-rows', type=int, default=20, help='N4SID block rows')
    ap.add_argument('--out', default=None, help='directory for the stabilisation diagram and modes.json')
    ap.add_argument('--json', action='store_true')
    args = ap.parse_args(argv)
    from gmrt_common.cli_numbers import number
    number('--rate', args.rate, gt=0, le=1e6, unit='Hz', note='the DAQ sample rate')
    number('--fs', args.fs, gt=0, le=1e5, unit='Hz', note='the identification sample rate, the recording\'s '
           'decimated by a whole factor')
    number('--order', args.order, ge=1, integer=True, note='the model order')
    number('--block-rows', args.block_rows, ge=2, integer=True, note='the N4SID block rows')
    from gmrt_common.params import ParamError, load_params
    from gmrt_doctor.recording import RecordingError
    from .cli_daq import load_recording
    try:
        p = load_params(args.model) if args.model else None
        rec = load_recording(args.recording, daq_map=args.map, rate=args.rate)
        res, diagram, mk = identify(rec, method, args.fs, args.order, block_rows=args.block_rows, p=p)
    except (ParamError, RecordingError, ValueError, np.linalg.LinAlgError) as exc:
        print(f'gmrt sysid {method}: {exc}', file=sys.stderr)
        return 2
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        _plot(res, diagram, mk, rec, out / f'{method}_stabilisation.png')
        (out / f'{method}.json').write_text(json.dumps({**res, 'stabilisation': diagram}, indent=1))
    if args.json:
        print(json.dumps(res, indent=2))
        return 0
    print(f"{method.upper()}: order {res['order']}" + (f", Hankel {res['hankel']['block_rows']} x "
                                                      f"{res['hankel']['columns']} block rows x columns" if 'hankel' in res else ''))
    print(f"{'f (Hz)':>9s} {'+-':>7s} {'damping':>8s} {'+-':>7s}")
    for m in res['modes']:
        fsd = m['freq_sd'] if m['freq_sd'] is not None else math.nan
        zsd = m['damping_sd'] if m['damping_sd'] is not None else math.nan
        print(f"{m['freq_hz']:9.4f} {fsd:7.4f} {m['damping']:8.4f} {zsd:7.4f}")
    for c in res.get('against_model', []):
        if c['identified_hz'] is None:
            print(f"model mode {c['model_hz']:.3f} Hz (damping {c['model_damping']:.3f}): not identified")
        else:
            print(f"model mode {c['model_hz']:.3f} Hz (damping {c['model_damping']:.3f}): identified "
                  f"{c['identified_hz']:.3f} Hz ({100 * c['freq_error']:+.2f} %), damping {c['identified_damping']:.3f} "
                  f"({100 * c['damping_error']:+.1f} %)")
    if 'python_control' in res:
        print(f"python-control eigensys_realization on the same Markov parameters: eigenvalues agree to "
              f"{res['python_control']['max_eig_diff']:.2e}")
    if 'nfoursid' in res and res['nfoursid']['max_freq_rel_diff'] is not None:
        print(f"nfoursid (same order, block rows): modal frequencies agree to "
              f"{100 * res['nfoursid']['max_freq_rel_diff']:.2f} %")
    return 0


def era_main(argv: list[str] | None = None) -> int:
    return _main(argv, 'era')


def n4sid_main(argv: list[str] | None = None) -> int:
    return _main(argv, 'n4sid')
