"""``gmrt sysid frf RECORDING [--model CONFIG] --out DIR``: frequency response from the test input.

RECORDING is a bag, or a DAQ text file with ``--map`` (and ``--rate``). For
each measured signal (tacho, current, cmd A): H1 and H2, coherence and the
H1 confidence band, plotted over the model's linear response when --model is
given, with the largest deviation from the model where the coherence exceeds
0.9 (``frf.json``). ``--method auto`` averages a sweep over neighbouring bins
of the whole record and anything else by Welch segments (see gmrt_sysid.frf).

``gmrt sysid frf --seed-program FOLDER --dt DT --input-col I --output-col O
--header H`` runs the seed's Appendix A program on a folder of single-sine
files, beside the project's estimate of the same files (gmrt_sysid.appendix_a).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

__all__ = ['main', 'analyse']


def _spec_kinds(spec) -> list[dict]:
    if not isinstance(spec, dict):
        return []
    if spec.get('kind') == 'sum':
        return [q for part in spec.get('parts', []) for q in _spec_kinds(part)]
    return [spec]


def analysis_window(rec) -> tuple[float, str]:
    """(start time s, method) from the recording's test-input spec: after an offset settles; sweeps smoothed."""
    parts = _spec_kinds(rec.meta.get('test_input_spec'))
    kinds = [q.get('kind') for q in parts]
    method = 'smoothed' if 'log_sweep' in kinds else 'welch'
    start = 0.0
    dyn = [q for q in parts if q.get('kind') in ('log_sweep', 'prbs', 'multisine', 'sine')]
    if any(k in ('ramp_step', 'velocity_step') for k in kinds) and dyn:
        start = max(0.0, min(float(q.get('t0', 0.0)) for q in dyn) - 0.5)
    return start, method


def spec_band(rec) -> tuple[float, float] | None:
    """The band (Hz) the recorded test signal was designed to excite, from its spec."""
    for q in _spec_kinds(rec.meta.get('test_input_spec')):
        k = q.get('kind')
        if k == 'log_sweep':
            return float(q['f0']), float(q['fT'])
        if k == 'prbs':
            tb, n = float(q['bit_time']), int(q.get('order', 9))
            return 1.0 / (((1 << n) - 1) * tb), 0.44 / tb
        if k == 'multisine':
            return float(min(q['frequencies'])), float(max(q['frequencies']))
    return None


def analyse(rec, p=None, method: str = 'auto', segment_s: float | None = None, bins: int = 5,
            window: str = 'hann', start: float | None = None, level: float = 0.95, coh_min: float = 0.9,
            band: tuple[float, float] | None = None, input_hold: float = 0.0) -> dict:
    """Per output signal: the estimate and (with a model) its deviation from the model."""
    from .frf import estimate
    from .model_response import model_frf
    if rec.test_input is None:
        raise ValueError('the recording has no test input: a frequency response needs the input')
    s_auto, m_auto = analysis_window(rec)
    start = s_auto if start is None else start
    method = m_auto if method == 'auto' else method
    t = rec.times('test_input')
    out = {'method': method, 'start_s': start, 'signals': {}}
    for name in ('V_tacho', 'I_a', 'V_cmd'):
        if name not in rec.analog:
            continue
        ty = rec.times(name)
        y = rec.analog[name] if (ty.size == t.size and np.allclose(ty, t)) else np.interp(t, ty, rec.analog[name])
        m = t >= start
        fs = 1.0 / float(np.median(np.diff(t)))
        if not m.any():
            raise ValueError(f'--start {start:g} s is after the recording ends ({t[-1]:g} s); give an earlier '
                             f'--start or leave it out (from the test spec)')
        if segment_s is not None and method == 'welch' and round(segment_s * fs) > m.sum():
            raise ValueError(f'--segment {segment_s:g} s is longer than the {m.sum() / fs:g} s analysed (from '
                             f'{start:g} s); give at most that, or leave it out (default 20 s, at most 1/8 of it)')
        F = estimate(rec.test_input[m], y[m], fs, method=method, segment_s=segment_s, bins=bins, window=window)
        lo, hi, ph = F.band(level)
        # only where the test signal puts power (30 dB below its peak): elsewhere a coherence estimate of
        # a few averages exceeds 0.9 by chance ((1 - 0.9)^(n_d - 1) per bin)
        keep = (F.f > 0) & (F.Suu >= 1e-3 * np.max(F.Suu[1:]))
        b = band if band is not None else spec_band(rec)
        if b is not None:
            keep &= (F.f >= b[0]) & (F.f <= b[1])
        if not keep.any():
            where = f'--band {b[0]:g} {b[1]:g} Hz' if band is not None else f'the test spec\'s band {b[0]:g}-{b[1]:g} Hz'
            raise ValueError(f'{name}: no frequency of the estimate ({F.f[1]:g}-{F.f[-1]:g} Hz) with test-signal power '
                             f'lies in {where}; give a --band where the test signal puts power')
        d = {'frf': F, 'keep': keep, 'band': (lo, hi, ph)}
        if p is not None:
            Hm = model_frf(p, F.f, (name,), input_hold)[name]
            d['model'] = Hm
            sel = keep & (F.coherence > coh_min)
            if sel.any():
                dg = 20 * np.log10(np.abs(F.H1[sel]) / np.abs(Hm[sel]))
                dp = np.degrees(np.angle(F.H1[sel] / Hm[sel]))
                i, j = int(np.argmax(np.abs(dg))), int(np.argmax(np.abs(dp)))
                d['deviation'] = {'coherence_min': coh_min, 'n_freq': int(sel.sum()),
                                  'f_range_hz': [float(F.f[sel][0]), float(F.f[sel][-1])],
                                  'max_gain_db': float(dg[i]), 'at_hz': float(F.f[sel][i]),
                                  'max_phase_deg': float(dp[j]), 'phase_at_hz': float(F.f[sel][j])}
        out['signals'][name] = d
    return out


def _plot(name: str, d: dict, path: Path, title: str) -> None:
    from gmrt_analysis import plots
    plt = plots.plt
    F, keep = d['frf'], d['keep']
    lo, hi, ph = d['band']
    f = F.f[keep]
    fig, (am, ap, ac) = plt.subplots(3, 1, sharex=True, figsize=(8, 8), gridspec_kw={'height_ratios': [3, 3, 1.4]})
    mag = 20 * np.log10(np.abs(F.H1[keep]))
    phase = np.degrees(np.angle(F.H1[keep]))
    good = F.coherence[keep] > 0.9
    am.fill_between(f, lo[keep], hi[keep], color='C0', alpha=0.2, lw=0, label='H1 95 % band')
    am.plot(f, mag, color='C0', lw=0.9, label='H1 = S_uy / S_uu')
    am.plot(f, 20 * np.log10(np.abs(F.H2[keep])), color='C1', lw=0.6, alpha=0.7, label='H2 = S_yy / S_yu')
    ap.fill_between(f, phase - ph[keep], phase + ph[keep], color='C0', alpha=0.2, lw=0)
    ap.plot(f, phase, '.', color='C0', ms=2, label='H1')
    if 'model' in d:
        Hm = d['model'][keep]
        am.plot(f, 20 * np.log10(np.abs(Hm)), 'k--', lw=1.0, label='model (linear)')
        ap.plot(f, np.degrees(np.angle(Hm)), 'k--', lw=1.0, label='model')
        dv = d.get('deviation')
        if dv:
            am.set_title(f"{title}\nwhere coherence > 0.9: max gain deviation {dv['max_gain_db']:+.2f} dB at "
                         f"{dv['at_hz']:.2f} Hz, phase {dv['max_phase_deg']:+.2f} deg at {dv['phase_at_hz']:.2f} Hz",
                         fontsize=9)
    if not am.get_title():
        am.set_title(title, fontsize=9)
    unit = {'V_tacho': 'V/V', 'I_a': 'A/V', 'V_cmd': 'V/V'}[name]
    am.set_ylabel(f'|{name} / test input| (dB re 1 {unit})')
    ap.set_ylabel('phase (deg)')
    ap.set_ylim(-200, 200)
    ap.set_yticks([-180, -90, 0, 90, 180])
    ac.semilogx(f, F.coherence[keep], color='C2', lw=0.8)
    ac.axhline(0.9, color='k', ls=':', lw=0.8)
    ac.set_ylabel('coherence')
    ac.set_ylim(0, 1.05)
    ac.set_xlabel('frequency (Hz)')
    for a in (am, ap, ac):
        a.set_xscale('log')
        a.grid(True, which='both', alpha=0.3)
    lo_m = np.nanpercentile(mag[good], 1) if good.any() else np.nanmin(mag)
    hi_m = np.nanmax(mag[good]) if good.any() else np.nanmax(mag)
    am.set_ylim(lo_m - 15, hi_m + 10)
    am.legend(fontsize=7, loc='lower left')
    plots.save(fig, path)


def _seed_program(args) -> int:
    from .appendix_a import seed_program_files, sine_response
    from .daq import DaqError, read_table
    try:
        pts = seed_program_files(args.seed_program, args.dt, args.input_col, args.output_col, args.header)
    except DaqError as exc:
        print(f'gmrt sysid frf: {exc}', file=sys.stderr)
        return 2
    if not pts:
        print(f'gmrt sysid frf: no *.txt files in {args.seed_program}', file=sys.stderr)
        return 2
    rows = []
    print(f"{'file':24s} {'seed f':>8s} {'seed mag':>9s} {'seed ph':>8s} | {'f (Hz)':>8s} {'gain dB':>8s} {'phase':>8s}")
    for name, sp in pts:
        table = read_table(Path(args.seed_program) / name, 'tab', args.header)
        x = table.data
        t = np.arange(x.shape[0]) * args.dt
        sr = sine_response(t, x[:, args.input_col - 1], x[:, args.output_col - 1])
        rows.append({'file': name, 'seed': sp.__dict__, 'project': {k: v for k, v in sr.__dict__.items() if k != 'H'}})
        print(f'{name:24s} {sp.freq:8.4f} {sp.mag:9.3f} {sp.phase:8.1f} | {sr.freq:8.4f} {sr.gain_db:8.3f} {sr.phase_deg:8.1f}')
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / 'seed_program.json').write_text(json.dumps(rows, indent=2))
        from gmrt_analysis import plots
        fig, am, ap = plots.bode_axes("Single-sine tests: the seed's Appendix A program vs the project's estimate")
        fs = [r['seed']['freq'] for r in rows]
        am.plot(fs, [r['seed']['mag'] for r in rows], 'o', mfc='none', label="seed program: 10 ln(ratio), '-output'")
        am.plot([r['project']['freq'] for r in rows], [r['project']['gain_db'] for r in rows], 'k.',
                label='project: 20 log10, sine fit')
        ap.plot(fs, [r['seed']['phase'] for r in rows], 'o', mfc='none', label='seed program (unwrapped difference)')
        ap.plot([r['project']['freq'] for r in rows], [r['project']['phase_deg'] for r in rows], 'k.', label='project')
        am.legend(fontsize=8)
        ap.legend(fontsize=8)
        plots.save(fig, out / 'seed_program.png')
        print(f'wrote {out / "seed_program.json"} and {out / "seed_program.png"}')
    return 0


#: the longest sample-and-hold step of the model's test input (s): the servo computer's 0.1 s tick
MAX_INPUT_HOLD = 0.1


def _check_numbers(args) -> None:
    """Every numeric option finite and in range before a recording is read (InputError: one line)."""
    from gmrt_common.cli_numbers import number
    number('--rate', args.rate, gt=0, le=1e6, unit='Hz', note='the DAQ sample rate')
    number('--segment', args.segment, gt=0, unit='s', note='the Welch segment')
    number('--bins', args.bins, ge=3, integer=True, note='odd: the bins averaged')
    if args.bins % 2 == 0:
        from gmrt_common.errors import InputError
        raise InputError(f'--bins must be an odd integer >= 3 (the bins averaged, centred), got {args.bins}')
    number('--start', args.start, ge=0, unit='s', note='analyse from this time of the recording')
    if args.band is not None:
        lo, hi = args.band
        number('--band LO', lo, ge=0, unit='Hz')
        number('--band HI', hi, gt=lo, le=1e6, unit='Hz', note='above LO')
    number('--input-hold', args.input_hold, ge=0, le=MAX_INPUT_HOLD, unit='s',
           note="the model's test input held over this step; 0.0005 for the batch simulator's recordings, 0: none")
    number('--dt', args.dt, gt=0, le=1e3, unit='s', note="the seed program's sample period")
    number('--input-col', args.input_col, ge=1, integer=True, note='1-based, as the seed program')
    number('--output-col', args.output_col, ge=1, integer=True, note='1-based, as the seed program')
    number('--header', args.header, ge=0, integer=True, note='header lines skipped')


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='gmrt sysid frf', description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('recording', nargs='?', help='bag directory, or DAQ text file (with --map)')
    ap.add_argument('--model', default=None, help='params file whose linear response is plotted beside')
    ap.add_argument('--out', default=None, help='output directory (frf.json, frf_<signal>.png)')
    ap.add_argument('--map', default=None, help='DAQ column map (see gmrt import daq)')
    ap.add_argument('--rate', type=float, default=None, help='DAQ sample rate (Hz) without a time column')
    ap.add_argument('--method', default='auto', choices=('auto', 'welch', 'smoothed'))
    ap.add_argument('--window', default='hann', help='Welch window: hann, hamming, blackman, boxcar, flattop, tukey')
    ap.add_argument('--segment', type=float, default=None, help='Welch segment (s; default 20 s, at most 1/8 record)')
    ap.add_argument('--bins', type=int, default=5, help='smoothed: bins averaged (odd)')
    ap.add_argument('--start', type=float, default=None, help='analyse from this time (s; default from the test spec)')
    ap.add_argument('--band', type=float, nargs=2, default=None, metavar=('LO', 'HI'), help='Hz range reported')
    ap.add_argument('--input-hold', type=float, default=0.0,
                    help="the model's test input held over this step (s): 0.0005 for the batch simulator's recordings")
    ap.add_argument('--json', action='store_true', help='print the summary as JSON')
    ap.add_argument('--seed-program', default=None, metavar='FOLDER', help="run the seed's Appendix A program")
    ap.add_argument('--dt', type=float, default=None)
    ap.add_argument('--input-col', type=int, default=None)
    ap.add_argument('--output-col', type=int, default=None)
    ap.add_argument('--header', type=int, default=0)
    args = ap.parse_args(argv)
    _check_numbers(args)
    if args.seed_program:
        if args.dt is None or args.input_col is None or args.output_col is None:
            print('gmrt sysid frf: --seed-program needs --dt, --input-col and --output-col (and --header)',
                  file=sys.stderr)
            return 2
        return _seed_program(args)
    if not args.recording:
        print('gmrt sysid frf: give a RECORDING (or --seed-program FOLDER)', file=sys.stderr)
        return 2
    from gmrt_common.params import ParamError, load_params
    from gmrt_doctor.recording import RecordingError
    from .cli_daq import load_recording
    try:
        p = load_params(args.model) if args.model else None
        rec = load_recording(args.recording, daq_map=args.map, rate=args.rate)
        res = analyse(rec, p, args.method, args.segment, args.bins, args.window, args.start,
                      band=tuple(args.band) if args.band else None, input_hold=args.input_hold)
    except (ParamError, RecordingError, ValueError) as exc:
        print(f'gmrt sysid frf: {exc}', file=sys.stderr)
        return 2
    summary = {'method': res['method'], 'start_s': res['start_s'], 'signals': {}}
    for name, d in res['signals'].items():
        F = d['frf']
        summary['signals'][name] = {'n_avg': F.n_avg, 'resolution_hz': float(F.f[1] - F.f[0]),
                                    'deviation': d.get('deviation')}
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        full = dict(summary)
        for name, d in res['signals'].items():
            F, keep = d['frf'], d['keep']
            lo, hi, ph = d['band']
            e = {'f_hz': F.f[keep].tolist(), 'H1_db': (20 * np.log10(np.abs(F.H1[keep]))).tolist(),
                 'H1_phase_deg': np.degrees(np.angle(F.H1[keep])).tolist(),
                 'H2_db': (20 * np.log10(np.abs(F.H2[keep]))).tolist(), 'coherence': F.coherence[keep].tolist(),
                 'band_lo_db': lo[keep].tolist(), 'band_hi_db': hi[keep].tolist(), 'band_phase_deg': ph[keep].tolist()}
            if 'model' in d:
                e['model_db'] = (20 * np.log10(np.abs(d['model'][keep]))).tolist()
                e['model_phase_deg'] = np.degrees(np.angle(d['model'][keep])).tolist()
            full['signals'][name] = {**summary['signals'][name], **{k: [None if not math.isfinite(v) else v for v in x]
                                                                   for k, x in e.items()}}
            _plot(name, d, out / f'frf_{name}.png', f'{name} / test input: {Path(args.recording).name} '
                  f'({F.window if res["method"] == "smoothed" else "Welch, " + F.window}, {F.n_avg:.1f} averages)')
        tmp = out / '.frf.json.tmp'
        tmp.write_text(json.dumps(full))
        tmp.replace(out / 'frf.json')
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        for name, s in summary['signals'].items():
            dv = s['deviation']
            line = f"{name}: {s['n_avg']:.1f} averages, resolution {s['resolution_hz']:.4f} Hz"
            if dv:
                line += (f"; vs model where coherence > 0.9 ({dv['f_range_hz'][0]:.2f}-{dv['f_range_hz'][1]:.2f} Hz): "
                         f"max gain {dv['max_gain_db']:+.2f} dB at {dv['at_hz']:.2f} Hz, max phase "
                         f"{dv['max_phase_deg']:+.2f} deg at {dv['phase_at_hz']:.2f} Hz")
            print(line)
        if args.out:
            print(f'wrote {args.out}/frf.json and frf_<signal>.png')
    return 0
