"""The doctor's outputs: DIR/diagnosis.json, DIR/model.yaml, DIR/report.html.

All three are rendered in memory and written under temporary names, then
renamed into place together: a reader never sees a partial or mixed set.

* diagnosis.json: ``{"verdict": EFFECT, "none" or "unexplained", "effects":
  [{"effect", "form", "acts_at", "params", "uncertainty", "explained_share"},
  ...], "explained_share", "remainder": {...}, "located": {...},
  "hypotheses": [...], "nuisance": {...}}`` (docs/doctor.md "Outputs");
* model.yaml: the input config with every effect found switched on at its
  fitted values (:func:`gmrt_common.params.write_params`), every changed key
  commented with the fit; the config unchanged when no effect was found;
* report.html: self-contained (PNG figures inlined as base64): the located
  mismatch, the ranked hypotheses with fitted parameters and uncertainty,
  before/after overlays, residual spectra.
"""
from __future__ import annotations

import base64
import dataclasses
import html
import io
import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from gmrt_common.params import write_params, replace

from .diagnose import Diagnosis
from .effects import ARCSEC
from .locate import summary_lines
from .score import signal_nrmse

__all__ = ['write_outputs', 'render_html', 'model_changes', 'json_safe']


def json_safe(obj):
    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.ndarray):
        return json_safe(obj.tolist())
    return obj


def source_comments(path: str | os.PathLike) -> dict[str, str]:
    """End-of-line comments of a params file by dotted key (the sources of its values)."""
    import re
    try:
        text = Path(path).read_text()
    except OSError:
        return {}
    out: dict[str, str] = {}
    stack: list[tuple[int, str]] = []
    for line in text.splitlines():
        body = line.split('#', 1)[0] if line.lstrip().startswith('#') else line
        if not body.strip():
            continue
        m = re.match(r'^(\s*)([^\s:#][^:#]*?)\s*:(.*)$', line)
        if not m:
            continue
        indent, key, rest = len(m.group(1)), m.group(2).strip(), m.group(3)
        while stack and stack[-1][0] >= indent:
            stack.pop()
        c = re.search(r'\s#\s?(.*)$', rest)
        value = rest[:c.start()] if c else rest
        if not value.strip():
            stack.append((indent, key))
            continue
        keys = [k for _, k in stack if k not in ('/**', 'ros__parameters')] + [key]
        if c:
            out['.'.join(keys)] = c.group(1).strip()
    return out


def model_changes(d: Diagnosis) -> tuple[dict, dict]:
    """(dotted key -> value, dotted key -> comment) of every effect found, on the user's config.

    The doctor fits on the resolved config (a current-loop bandwidth effect turned into the loop
    gain it implies); when the user's config imposes a bandwidth and an effect changes the current
    loop, the resolved gain is written and the bandwidth effect switched off, so that the file
    reproduces what was fitted."""
    if not d.effects or d.verdict in ('none', 'unexplained'):
        return {}, {}     # partial effects of an unexplained mismatch are not written as the model
    src = Path(str(d.recording.meta.get('source', 'the recording'))).name
    ch: dict = {}
    comments: dict = {}
    for e in d.effects:
        h = e.hypothesis
        c = e.candidate.changes(d.config, None, e.values)
        sd = ', '.join(f'{k} = {_fmt(v)} +- {_fmt(e.sd.get(k))} {h.units.get(k, "")}'.strip()
                       for k, v in e.params.items())
        for k, v in c.items():
            ch[k] = v
            comments[k] = f'fitted by gmrt doctor ({h.effect}, form {h.form}) on {src}: {sd}'
            if k.endswith('.enabled') or k.endswith('.at'):
                comments[k] = (f'set by gmrt doctor: {h.effect} ({h.form}, at {h.acts_at}) {e.explains} '
                               f'in {src}')
            if h.status == 'read':
                comments[k] = (f'read by gmrt doctor off the recorded applied demand of {src}: '
                               f'{e.params.get("levels")} levels on a {e.params.get("dac_bits")}-bit lattice')

    cb = d.config.effects.current_loop_bandwidth
    if cb.enabled and any(k.startswith(('current_loop.', 'motor.L_a')) for k in ch):
        from .replay import resolve
        ch.setdefault('current_loop.forward_gain', resolve(d.config).current_loop.forward_gain)
        ch['effects.current_loop_bandwidth.enabled'] = False
        comments['effects.current_loop_bandwidth.enabled'] = ('switched off by gmrt doctor: the current loop '
                                                              'is now given by its fitted parts')
    return ch, comments


def _fmt(v) -> str:
    if v is None:
        return 'n/a'
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if not math.isfinite(v):
        return 'inf'
    return f'{v:.4g}'


# ------------------------------------------------------------------ figures
def _png(fig) -> str:
    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format='png', dpi=90)
    from gmrt_analysis.plots import plt
    plt.close(fig)
    return base64.b64encode(buf.getvalue()).decode('ascii')


def _unit(name: str) -> str:
    from .recording import UNITS
    return UNITS.get(name, '1')


def _mismatch_start(windows: list[dict]) -> dict | None:
    """The located window where the mismatch starts: the earliest of those carrying a tenth or more of the
    strongest one's energy (a faint early flicker does not count)."""
    if not windows:
        return None
    top = max(w['energy_share'] for w in windows)
    return min((w for w in windows if w['energy_share'] >= 0.1 * top), key=lambda w: w['t0'])


def _symlog_ticks(ax, peak: float, linthresh: float = 3.0) -> None:
    """symlog y axis with a few plain-number ticks (0 and up to three decades, or 0, +-3, +-10 for a small peak):
    no overlapping labels."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullLocator
    ax.set_yscale('symlog', linthresh=linthresh)
    top = max(float(peak), linthresh * 1.5)
    decades = [10.0 ** k for k in range(1, int(math.floor(math.log10(top))) + 1)]
    pos = decades[-3:] if top >= 30 else [linthresh] + decades
    ticks = sorted({0.0, *pos, *(-v for v in pos)})
    ax.yaxis.set_major_locator(FixedLocator(ticks))
    ax.yaxis.set_minor_locator(NullLocator())
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f'{v:g}'))
    ax.tick_params(axis='y', labelsize=7)


def _plain_log_ticks(ax) -> None:
    """Log axes labelled at the decades only, as plain numbers on x (no crowded minor labels)."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter
    ax.xaxis.set_major_locator(LogLocator(base=10))
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f'{v:g}'))
    for axis in (ax.xaxis, ax.yaxis):
        axis.set_minor_formatter(NullFormatter())


def _figures(d: Diagnosis) -> dict[str, str]:
    from gmrt_analysis.plots import plt
    rec, obj = d.recording, d.objective
    figs = {}
    names = obj.names
    rho0 = d.plot['rho']
    best = _shown(d)
    # 1. residual / noise floor over time, flagged windows shaded
    fig, axes = plt.subplots(len(names), 1, figsize=(10, 2.2 * len(names) + 0.8), sharex=True, squeeze=False)
    for ax, n in zip(axes[:, 0], names):
        t = rec.times(n)
        ax.plot(t, rho0[n], lw=0.5, color='C3', label='nominal model')
        if best is not None and best.fit is not None and best.fit.rho is not None:
            ax.plot(t, best.fit.rho[n], lw=0.5, color='C0', alpha=0.8, label=f'with {best.effect}')
        ax.axhspan(-1, 1, color='0.85', zorder=0, label='noise floor (1 sigma)')
        for w in d.located['windows']:
            if w['signal'] == n:
                ax.axvspan(w['t0'], w['t1'], color='C1', alpha=0.15)
        ax.set_ylabel(f'{n}:\nresidual / floor', fontsize=8)
        _symlog_ticks(ax, np.abs(rho0[n]).max() if np.size(rho0[n]) else 1.0)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc='upper right', fontsize=7, ncol=3)
    axes[-1, 0].set_xlabel('time (s)')
    axes[0, 0].set_title('Residual / noise floor per signal (shaded: windows above the floor)', fontsize=10)
    figs['residual_time'] = _png(fig)
    # 2. residual spectra
    spec_names = [n for n in names if n in d.plot['spectra']]
    ncol = min(2, max(len(spec_names), 1))
    nrow = max(1, math.ceil(len(spec_names) / ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(5.2 * ncol, 3.4 * nrow), squeeze=False)
    for ax in axes.flat[len(spec_names):]:
        ax.set_visible(False)
    from scipy import signal as sps
    for ax, n in zip(axes.flat, spec_names):
        s = d.plot['spectra'][n]
        tiny = max(s['floor'], 1e-300) * 1e-6
        ax.loglog(s['f'][1:], np.maximum(s['psd'][1:], tiny), color='C3', lw=0.8, label='nominal')
        if best is not None and best.fit is not None and best.fit.rho is not None:
            r = best.fit.rho[n] * obj.sigma[n]
            t = rec.times(n)
            fs = 1.0 / float(np.median(np.diff(t)))
            nper = min(len(s['f']) * 2 - 2, r.size)
            f, P = sps.welch(r, fs=fs, nperseg=max(nper, 8))
            ax.loglog(f[1:], np.maximum(P[1:], tiny), color='C0', lw=0.8, label=f'with {best.effect}')
        ax.axhline(s['floor'], color='k', ls='--', lw=0.8, label='noise floor')
        ax.set_title(f'{n}: residual spectrum', fontsize=10)
        ax.set_xlabel('frequency (Hz)')
        ax.set_ylabel(f'residual PSD ({_unit(n)}^2/Hz)')
        _plain_log_ticks(ax)
        ax.grid(alpha=0.3, which='both')
        ax.legend(fontsize=7)
    figs['spectra'] = _png(fig)
    # 3. frequency-response ratio
    fr = {n: v for n, v in d.plot['freq_response'].items() if v and len(v.get('f', []))}
    if fr:
        fig, (am, ap) = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
        for n, v in fr.items():
            am.semilogx(v['f'], v['ratio_db'], '.', ms=3, label=n)
            ap.semilogx(v['f'], v['phase_deg'], '.', ms=3, label=n)
        am.axhspan(-1, 1, color='0.9')
        ap.axhspan(-5, 5, color='0.9')
        am.set_ylabel('|H_rec / H_model| (dB)')
        ap.set_ylabel('phase (deg)')
        ap.set_xlabel('frequency (Hz)')
        am.set_title('Ratio of the frequency responses from the test input (coherent bins only)')
        am.legend(fontsize=7)
        for a in (am, ap):
            a.grid(alpha=0.3, which='both')
        figs['freq_ratio'] = _png(fig)
    # 4. before/after overlays: the whole record and a zoom on the worst window
    if best is not None and best.fit is not None and best.fit.pred is not None:
        pb = best.fit.pred
        win = _mismatch_start(d.located['windows'])
        fig, axes = plt.subplots(len(names), 2, figsize=(11, 1.9 * len(names) + 0.6), squeeze=False,
                                 gridspec_kw={'width_ratios': [2, 1]})
        for i, n in enumerate(names):
            t = rec.times(n)
            y = obj.y[n]
            y0 = d.nominal.measured_like([n])[n] if n != 'encoder' else obj.encoder(d.nominal)
            y1 = pb.measured_like([n])[n] if n != 'encoder' else obj.encoder(pb)
            for j, ax in enumerate(axes[i]):
                if j == 1:
                    if win is not None:     # from a little before the mismatch starts, for up to 5 s
                        sel = (t >= win['t0'] - 1.0) & (t <= win['t0'] + min(max(win['t1'] - win['t0'], 2.0), 4.0))
                    else:
                        sel = t <= t[0] + 5.0
                    if sel.sum() < 3:
                        sel = np.ones(t.size, bool)
                else:
                    sel = np.ones(t.size, bool)
                k = 1.0 / ARCSEC if n == 'encoder' else 1.0      # the encoder in arcsec, as an engineer reads it
                ax.plot(t[sel], k * y[sel], color='k', lw=0.7, label='recording')
                ax.plot(t[sel], k * y0[sel], color='C3', lw=0.7, ls='--', label='nominal model')
                ax.plot(t[sel], k * y1[sel], color='C0', lw=0.7, label=f'with {best.effect}')
                ax.grid(alpha=0.3)
            axes[i, 0].set_ylabel(f"{n} ({'arcsec' if n == 'encoder' else _unit(n)})")
        axes[0, 0].legend(fontsize=7, ncol=3)
        axes[0, 0].set_title('Before / after: the whole recording')
        axes[0, 1].set_title(f"zoom where the mismatch starts ({win['signal']}, t = {win['t0']:.2f} s)"
                             if win is not None else 'zoom on the first 5 s', fontsize=9)
        if win is not None:
            for ax in axes[:, 0]:
                ax.axvline(win['t0'], color='C1', lw=0.8, ls=':')
        axes[-1, 0].set_xlabel('time (s)')
        axes[-1, 1].set_xlabel('time (s)')
        figs['overlay'] = _png(fig)
    # 5. amplitude regimes
    reg = {k: v for k, v in d.located.get('regimes', {}).items() if isinstance(v, dict)}
    if reg and rec.analog:
        fig, ax = plt.subplots(figsize=(7, 3))
        sig = list(rec.analog)
        x = np.arange(len(reg))
        for k, n in enumerate(sig):
            vals = [reg[r].get(n) or 0.0 for r in reg]
            ax.bar(x + 0.8 * k / len(sig) - 0.4, np.sqrt(vals), width=0.8 / len(sig), label=n)
        ax.set_xticks(x, [f"{r}\n{100 * reg[r]['time_share']:.0f} %" for r in reg])
        ax.axhline(1.0, color='k', lw=0.8, ls='--')
        ax.set_ylabel('residual rms / noise floor')
        ax.set_yscale('log')
        ax.set_title('Residual of the nominal model by amplitude regime (share of time)')
        ax.legend(fontsize=7)
        figs['regimes'] = _png(fig)
    return figs


def _shown(d: Diagnosis):
    """What the figures overlay on the nominal model: the model with every effect found, or the best fit."""
    import types
    if d.final is not None and d.effects:
        return types.SimpleNamespace(fit=d.final, effect=' + '.join(e.hypothesis.effect for e in d.effects))
    h = next((h for h in d.hypotheses if h.status == 'fitted' and h.fit is not None), None)
    return None if h is None else types.SimpleNamespace(fit=h.fit, effect=f'{h.effect} (best fit, not claimed)')


# ------------------------------------------------------------------ html
def _table(rows, head) -> str:
    h = ''.join(f'<th>{html.escape(str(c))}</th>' for c in head)
    body = ''.join('<tr>' + ''.join(f'<td>{c}</td>' for c in r) + '</tr>' for r in rows)
    return f'<table><tr>{h}</tr>{body}</table>'


def _param_text(h) -> str:
    parts = []
    for k, v in h.params.items():
        u = h.units.get(k, '')
        s = h.sd.get(k)
        txt = f'{k} = {_fmt(v)}'
        if s is not None and isinstance(s, float) and math.isfinite(s) and s > 0:
            txt += f' &plusmn; {_fmt(s)}'
        txt += f' {html.escape(u)}'
        if k == 'width':
            txt += f' ({v / ARCSEC:.1f} arcsec)'
        parts.append(txt)
    return '<br>'.join(parts)


def _verdict_box(d: Diagnosis) -> str:
    """The verdict, green only when effects were named and nothing material remains above the floor."""
    rem = d.remainder
    share = rem.get('explained_share', 0.0)
    if d.verdict == 'none':
        return ('<p class="v none">Verdict: <b>none</b>. Every signal of the nominal model is at its noise '
                'floor: there is nothing to explain.</p>')
    eff = ''.join(f'<li><b>{html.escape(e.hypothesis.effect)}</b> ({html.escape(e.hypothesis.form)}, at '
                  f'{html.escape(e.hypothesis.acts_at)}): {_param_text(e)}; ' +
                  (html.escape(e.hypothesis.notes[0]) if e.hypothesis.status == 'read' else
                   f'held-out gain {100 * e.hypothesis.gain:.1f} %, z = {e.hypothesis.z:.3g}' if rem.get('small')
                   else e.explains) + (f'; also fits as {", ".join(e.hypothesis.alternative_forms)}'
                                      if e.hypothesis.alternative_forms else '') +
                  (f'; not distinguishable from {", ".join(e.hypothesis.indistinguishable)}'
                   if e.hypothesis.indistinguishable else '') + '</li>' for e in d.effects)
    left = ''
    if rem.get('mismatched_signals'):
        w = rem.get('windows') or []
        bands = [f'{n} {b[0]["f_lo"]:.3g}-{b[0]["f_hi"]:.3g} Hz' for n, b in (rem.get('bands') or {}).items() if b]
        left = (f'<br>What remains above the floor: {", ".join(rem["mismatched_signals"])}'
                + (f'; strongest at {w[0]["signal"]} {w[0]["t0"]:.2f}-{w[0]["t1"]:.2f} s' if w else '')
                + (f'; bands {", ".join(bands[:3])}' if bands else '')
                + (f'; regime {rem["regime"]}' if rem.get('regime') else '') + '.')
    if d.verdict == 'unexplained':
        head = (f'<p class="v bad">Verdict: <b>unexplained</b>. {html.escape(rem.get("note", ""))}. '
                f'Explained: {100 * share:.0f} % of the mismatch.')
        return head + (f' Partial effects:<ul>{eff}</ul>' if eff else '') + left + '</p>'
    if rem.get('small'):
        return (f'<p class="v warn">Verdict: <b>{html.escape(d.verdict)}</b> (<b>small</b>): '
                f'{html.escape(rem.get("note", ""))}. Its effect on the recording is within the noise, so '
                f'check it on a recording that excites it more.<ul>{eff}</ul></p>')
    if all(e.hypothesis.status == 'read' for e in d.effects) and not rem.get('mismatched_signals'):
        return (f'<p class="v">Verdict: <b>{html.escape(d.verdict)}</b>, read off the recording (every signal '
                f'of the nominal model is at its noise floor):<ul>{eff}</ul></p>')
    cls = 'v' if d.confident else 'v warn'
    note = '' if d.confident else ' <b>(with a remainder: see below)</b>'
    return (f'<p class="{cls}">Verdict: <b>{html.escape(d.verdict)}</b>{note}. {100 * share:.0f} % of the '
            f'mismatch explained by:<ul>{eff}</ul>{left}</p>')


def render_html(d: Diagnosis, config_path: str, recording_path: str) -> str:
    figs = _figures(d)
    rec = d.recording
    loc = d.located
    verdict = d.verdict
    claim = _verdict_box(d)
    sig_rows = []
    nr0 = signal_nrmse(d.objective, d.plot['rho'])
    nr1 = signal_nrmse(d.objective, d.final.rho) if d.final is not None and d.effects else {}
    for n, s in loc['signals'].items():
        sig_rows.append([n, f"{s['noise_floor']:.3g} {s['unit']}", f"{s['rms_residual']:.3g} {s['unit']}",
                         f"{s['excess']:.2f}", f"{nr0.get(n, math.nan):.4g}",
                         f"{nr1[n]:.4g}" if n in nr1 else '&ndash;',
                         '<b>mismatch</b>' if s['mismatch'] else 'ok'])
    win_rows = [[w['signal'], f"{w['t0']:.2f}", f"{w['t1']:.2f}", f"{w['peak_excess']:.1f}",
                 f"{100 * w['energy_share']:.0f} %"] for w in loc['windows']]
    band_rows = []
    for n, bl in loc['bands'].items():
        for b in bl:
            band_rows.append([n, f"{b['f_lo']:.3g}", f"{b['f_hi']:.3g}", f"{b['f_peak']:.3g}",
                              f"{b['peak_db_above_noise']:.0f}", f"{100 * b['power_share']:.0f} %"])
    fr_rows = [[n, f"{v['band'][0]:.3g}&ndash;{v['band'][1]:.3g}" if v.get('band') else 'none',
                f"{v.get('max_abs_db', 0):.2f} dB at {v.get('at_hz', 0):.3g} Hz",
                f"{v.get('max_abs_phase_deg', 0):.1f}"]
               for n, v in loc['frequency_response'].items()]
    reg = {k: v for k, v in loc.get('regimes', {}).items() if isinstance(v, dict)}
    reg_rows = [[r, f"{100 * v['time_share']:.1f} %"] + [
        f"{math.sqrt(v[n]):.2f}" if v.get(n) is not None else '&ndash;' for n in rec.analog] for r, v in reg.items()]
    hyp_rows = []
    named = {e.hypothesis.key for e in d.effects}
    for i, h in enumerate(d.hypotheses):
        fitted = h.status == 'fitted'
        hyp_rows.append([
            i + 1, (f'<b>{h.effect}</b>' if h.key in named else h.effect) + f'<br><small>{html.escape(h.form)}: '
            f'{html.escape(h.acts_at)}</small>',
            h.status.replace('_', ' '), _param_text(h) if fitted else '&ndash;',
            f'{h.nrmse_before:.4g} &rarr; {h.nrmse_after:.4g}' if fitted else '&ndash;',
            f'{h.heldout_nrmse_before:.4g} &rarr; {h.heldout_nrmse_after:.4g}' if fitted else '&ndash;',
            f'{100 * h.gain:.2f} %' if fitted else '&ndash;',
            f'{h.z:.3g}' if fitted and math.isfinite(h.z) else '&ndash;',
            'yes' if h.significant else 'no', 'yes' if h.identifiable else '<b>no</b>',
            ('yes' if h.claimable else 'no') if fitted else '&ndash;',
            '<br>'.join(html.escape(n) for n in h.notes)])
    img = {k: f'<img src="data:image/png;base64,{v}">' for k, v in figs.items()}
    parts = [
        '<!DOCTYPE html><html><head><meta charset="utf-8"><title>gmrt doctor report</title><style>',
        'body{font-family:sans-serif;max-width:1250px;margin:1em auto;color:#222}'
        'table{border-collapse:collapse;margin:.5em 0;font-size:13px}td,th{border:1px solid #bbb;padding:3px 6px;'
        'vertical-align:top}th{background:#eee}.v{font-size:17px;padding:.5em;background:#e8f4e8;'
        'border-left:6px solid #3a3}.none{background:#eef0f4;border-left-color:#668}'
        '.warn{background:#fbf1dc;border-left-color:#d90}.bad{background:#f8e2e0;border-left-color:#c33}'
        'img{max-width:100%}code{background:#f4f4f4}',
        '</style></head><body>',
        '<h1>gmrt doctor: simulation vs recording</h1>',
        f'<p>Recording <code>{html.escape(str(recording_path))}</code> ({html.escape(rec.kind)} test, '
        f'{rec.duration:.1f} s, {rec.loop}-loop); model <code>{html.escape(str(config_path))}</code>. '
        f'{d.n_sims} simulations in {d.seconds:.1f} s.</p>',
        claim,
        '<h2>1. Where the model and the recording differ</h2>',
        '<p>The recorded inputs drive the nominal model; per signal the residual is compared with the '
        'noise floor (robust scale of the residual\'s second difference; for the encoder one count / &radic;6).</p>',
        _table(sig_rows, ['signal', 'noise floor', 'residual rms', 'x floor', 'NRMSE nominal',
                          'NRMSE fitted', '']),
        '<pre>' + html.escape('\n'.join(summary_lines(loc))) + '</pre>',
        img.get('residual_time', ''),
        '<h3>Time windows</h3>' + (_table(win_rows, ['signal', 'from (s)', 'to (s)', 'peak (x floor)',
                                                     'share of its excess']) if win_rows else '<p>none</p>'),
        '<h3>Frequency bands of the residual</h3>' + (_table(band_rows, ['signal', 'f lo (Hz)', 'f hi (Hz)',
                                                                           'peak (Hz)', 'dB above noise',
                                                                           'share of excess'])
                                                       if band_rows else '<p>none above the noise floor</p>'),
        img.get('spectra', ''),
        '<h3>Ratio of estimated frequency responses (recording / model)</h3>' +
        (_table(fr_rows, ['signal', 'band differing (>1 dB or >5 deg)', 'largest', 'largest phase (deg)'])
         if fr_rows else '<p>not available for this test (no test input)</p>'),
        img.get('freq_ratio', ''),
        '<h3>Amplitude regimes</h3>' + (_table(reg_rows, ['regime', 'time'] + [f'{n} rms/floor' for n in rec.analog])
                                        if reg_rows else '<p>no analog signals</p>') +
        (f"<p>The residual concentrates in <b>{loc['regimes']['dominant']}</b>.</p>"
         if loc.get('regimes', {}).get('dominant') else ''),
        img.get('regimes', ''),
        '<h2>2. Hypotheses, best first</h2>',
        '<p>Each candidate is fitted on the training blocks (two of every three 0.25 s blocks) with the full '
        'nonlinear closed loop, and scored on the held-out blocks. <i>Significant</i>: the score test rejects '
        '"the nominal model is right" at 1 % family-wise (Bonferroni over the candidates) and the held-out cost '
        'falls by at least 2 %. <i>Identifiable</i>: the parameters that carry the claim have a 1-sigma '
        'uncertainty below half their value and are not pinned at a bound. An effect this recording cannot '
        'excite is listed as <i>not excited</i> and never claimed.</p>',
        _table(hyp_rows, ['#', 'effect (form: where it acts)', 'status', 'fitted parameters (1 sigma)', 'NRMSE train',
                          'NRMSE held-out', 'held-out gain', 'z', 'significant', 'identifiable', 'claimable',
                          'notes']),
        '<h2>3. Before and after</h2>',
        img.get('overlay', '<p>no fitted hypothesis to show</p>'),
        '<h2>4. Replay</h2><ul>' + ''.join(f'<li>{html.escape(n)}</li>' for n in d.notes) + '</ul>',
        '<p>Method and statistics: <code>docs/doctor.md</code>.</p>',
        '</body></html>']
    return '\n'.join(parts)


# ------------------------------------------------------------------ writing
def _umask() -> int:
    m = os.umask(0)
    os.umask(m)
    return m


def write_outputs(d: Diagnosis, out_dir: str | os.PathLike, config_path: str, recording_path: str) -> dict:
    """Write diagnosis.json, model.yaml and report.html into `out_dir` (all or nothing)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    js = d.as_json()
    js['recording'] = str(recording_path)
    js['model_config'] = str(config_path)
    js['test_kind'] = d.recording.kind
    text_json = json.dumps(json_safe(js), indent=2) + '\n'
    page = render_html(d, config_path, recording_path)
    ch, comments = model_changes(d)
    temps = []
    try:
        fd, tj = tempfile.mkstemp(dir=out, prefix='.diagnosis.json.', suffix='.tmp')
        temps.append(tj)
        with os.fdopen(fd, 'w') as fh:
            fh.write(text_json)
        fd, th = tempfile.mkstemp(dir=out, prefix='.report.html.', suffix='.tmp')
        temps.append(th)
        with os.fdopen(fd, 'w') as fh:
            fh.write(page)
        # write_params is atomic itself; give it a temporary name so that all three land together
        ty = str(out / f'.model.yaml.{os.getpid()}.tmp')
        temps.append(ty)
        p_new = replace(d.config, ch, source='gmrt doctor') if ch else d.config
        if ch:
            header = (f'Written by gmrt doctor from {config_path} and {recording_path}.\n'
                      f'Verdict: {d.verdict}; effects: {", ".join(e.hypothesis.key for e in d.effects)}. '
                      f'Changed keys carry the fit in their comments; every other value '
                      f'and comment is the input config\'s.')
        else:
            header = (f'Written by gmrt doctor from {config_path} and {recording_path}.\n'
                      f'Verdict: {d.verdict}: no effect of the library explains the recording; the config is unchanged.')
        keep = source_comments(config_path)
        keep.update(comments)
        write_params(p_new, ty, header=header, comments=keep)
        mode = 0o666 & ~_umask()
        for t in (tj, th, ty):
            os.chmod(t, mode)
        os.replace(tj, out / 'diagnosis.json')
        os.replace(ty, out / 'model.yaml')
        os.replace(th, out / 'report.html')
        temps = []
    finally:
        for t in temps:
            if os.path.exists(t):
                os.unlink(t)
    return {'diagnosis': out / 'diagnosis.json', 'model': out / 'model.yaml', 'report': out / 'report.html'}
