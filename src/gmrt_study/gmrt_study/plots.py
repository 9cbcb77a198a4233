"""The wind study's figures (PNG): what an observatory engineer would show.

* rms_vs_speed.png   rms pointing error vs mean wind speed per controller: the Monte-Carlo band
                     (10-90 % of the per-run rms over gust seeds), the k V^2 fit, the linear
                     prediction, the fleet's spread, the 1 arcmin specification; right: p99 and peak
* conditions.png     the nominal antenna under each condition (wind model, tracking rate)
* fleet.png          per-antenna rms at the spec wind per controller (worst named), vector margin
                     (unstable loops marked) and anti-resonance per antenna
* wind_tf.png        wind torque -> pointing error, linear model (lines) and simulation (markers)
* error_spectrum.png error PSD in gusts, simulated and linear
* error_trace.png    the error of the three controllers in the same gust, with the torque
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from gmrt_analysis.plots import plt, save
from gmrt_study.summary import SPEC_ARCSEC, SPEC_SPEED_KMH, columns

__all__ = ['write_figures', 'COLORS']

COLORS = {'classical': 'tab:red', 'LQG': 'tab:blue', 'LQG + integral': 'tab:green'}


def _speeds(per: dict) -> tuple[np.ndarray, list[str]]:
    keys = sorted(per, key=float)
    return np.array([float(k) for k in keys]), keys


def rms_vs_speed(summary: dict, path: Path) -> Path:
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12.5, 5.2))
    fleet = summary['fleet']['antennas']
    for ctrl, d in summary['controllers'].items():
        col = COLORS.get(ctrl, 'k')
        v, keys = _speeds(d['speeds'])
        rms = np.array([d['speeds'][k]['rms_arcsec'] for k in keys])
        band = np.array([d['speeds'][k]['rms_band_arcsec'] for k in keys])
        ax.fill_between(v, band[:, 0], band[:, 1], color=col, alpha=0.18, lw=0)
        ax.plot(v, rms, 'o-', color=col, label=f'{ctrl}: k = {d["k_arcsec_per_kmh2"]:.3g} "/(km/h)$^2$')
        vv = np.linspace(0, v.max(), 200)
        kf = d['k_fit']
        if kf['k_arcsec_per_kmh2']:
            ax.plot(vv, np.sqrt(kf['floor_arcsec'] ** 2 + (kf['k_arcsec_per_kmh2'] * vv ** 2) ** 2), ':', color=col, lw=1)
        lin = [d['speeds'][k]['linear_prediction']['rms_arcsec'] for k in keys]
        ax.plot(v, lin, 'x', color=col, ms=7, mew=1.5)
        if summary['fleet']['antennas_n']:
            lo = [min(a['controllers'][ctrl]['speeds'][k]['rms_scaled_arcsec'] for a in fleet) for k in keys]
            hi = [max(a['controllers'][ctrl]['speeds'][k]['rms_scaled_arcsec'] for a in fleet) for k in keys]
            ax.vlines(v + {'classical': -0.6, 'LQG': 0.0}.get(ctrl, 0.6), lo, hi, color=col, lw=3, alpha=0.55)
        p99 = [d['speeds'][k]['p99_arcsec'] for k in keys]
        pk = [d['speeds'][k]['peak_arcsec'] for k in keys]
        bx.plot(v, p99, 's-', color=col, label=f'{ctrl} p99')
        bx.plot(v, pk, '^--', color=col, alpha=0.7, label=f'{ctrl} peak')
    sat = sorted({v for d in summary['controllers'].values() for v in d['drive_saturates_kmh']})
    held = [d['speeds'][k]['peak_arcsec'] for d in summary['controllers'].values()
            for k in d['speeds'] if float(k) not in sat]
    top = 3.0 * max(held + [SPEC_ARCSEC])
    for a in (ax, bx):
        a.axhline(SPEC_ARCSEC, color='k', lw=1.2)
        a.axvline(SPEC_SPEED_KMH, color='k', lw=0.8, ls='--')
        a.text(0.5, SPEC_ARCSEC * 1.08, 'GMRT spec: 1 arcmin below 20 km/h', fontsize=8)
        a.set_yscale('log')
        a.set_xlabel('mean wind speed (km/h)')
        a.grid(True, which='both', alpha=0.3)
        if sat:
            lo = min(sat) - 0.5 * (min(sat) - max([float(k) for k in keys if float(k) < min(sat)] or [0]))
            a.axvspan(lo, max(sat) + 2, color='0.85', zorder=0)
            a.text(lo + 0.5, top / 1.6, 'drive at its current limit > 1 % of the time:\nthe wind drives the dish off '
                   '(values above the frame)', fontsize=7, va='top')
            a.set_ylim(top=top)
    st = summary['settings']
    ax.set_title(f'rms pointing error, nominal antenna, {st["main_wind"]} wind, sidereal tracking\n'
                 f'band: 10-90 % of {st["seeds"]} runs of {st["record_s"]:g} s; bar: {summary["fleet"]["antennas_n"]} '
                 f'antennas; x: linear model; dotted: fit', fontsize=9)
    ax.set_ylabel('rms pointing error (arcsec)')
    ax.legend(fontsize=8, loc='lower right')
    bx.set_title('99th percentile and peak |error| (pooled over the runs)', fontsize=9)
    bx.set_ylabel('|pointing error| (arcsec)')
    bx.legend(fontsize=7, ncol=2, loc='lower right')
    return save(fig, path)


def conditions_plot(summary: dict, path: Path) -> Path:
    conds = summary['conditions']
    fig, axes = plt.subplots(1, len(conds), figsize=(4.6 * len(conds), 4.4), sharey=True)
    axes = np.atleast_1d(axes)
    for a, (name, cd) in zip(axes, conds.items()):
        for ctrl, per in cd['controllers'].items():
            v, keys = _speeds(per)
            rms = [per[k]['rms_arcsec'] for k in keys]
            band = np.array([per[k]['rms_band_arcsec'] for k in keys])
            a.fill_between(v, band[:, 0], band[:, 1], color=COLORS.get(ctrl), alpha=0.18, lw=0)
            a.plot(v, rms, 'o-', color=COLORS.get(ctrl), label=ctrl)
        a.axhline(SPEC_ARCSEC, color='k', lw=1)
        a.set_yscale('log')
        a.grid(True, which='both', alpha=0.3)
        a.set_title(f'{name}: {cd["wind_model"]} wind, {cd["tracking"]} tracking', fontsize=9)
        a.set_xlabel('mean wind speed (km/h)')
    axes[0].set_ylabel('rms pointing error (arcsec)')
    axes[0].legend(fontsize=8)
    return save(fig, path)


def fleet_plot(summary: dict, path: Path) -> Path:
    fl = summary['fleet']
    ants = fl['antennas']
    v = f'{summary["ratio_speed_kmh"]:g}'
    names = [a['name'] for a in ants]
    ctrls = list(summary['controllers'])
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(max(9.0, 0.36 * len(ants) + 3), 7.5), sharex=True,
                                 gridspec_kw={'height_ratios': [3, 2]})
    x = np.arange(len(ants))
    w = 0.8 / len(ctrls)
    for j, ctrl in enumerate(ctrls):
        r = [a['controllers'][ctrl]['speeds'][v]['rms_scaled_arcsec'] for a in ants]
        ax.bar(x + (j - (len(ctrls) - 1) / 2) * w, r, w, color=COLORS.get(ctrl), label=ctrl)
        wr = fl['worst'][ctrl]
        i = names.index(wr['antenna'])
        ax.annotate(f'worst: {wr["antenna"]}', (x[i] + (j - (len(ctrls) - 1) / 2) * w, r[i]),
                    xytext=(0, 8), textcoords='offset points', ha='center', fontsize=7, color=COLORS.get(ctrl))
    ax.axhline(SPEC_ARCSEC, color='k', lw=1)
    ax.set_yscale('log')
    ax.set_ylabel(f'rms error at {v} km/h (arcsec)')
    ax.set_title(f'fleet ({fl["source"]}): rms pointing error per antenna at {v} km/h, '
                 f'{summary["settings"]["main_wind"]} wind (antenna/nominal ratio in the same {fl["seeds_per_antenna"]} '
                 f'gusts x nominal rms)', fontsize=9)
    ax.legend(fontsize=8, ncol=3)
    ax.grid(True, axis='y', which='both', alpha=0.3)
    for j, ctrl in enumerate(ctrls):
        st = np.array([a['controllers'][ctrl]['stable'] for a in ants])
        vm = np.array([a['controllers'][ctrl]['vector_margin'] if a['controllers'][ctrl]['stable'] else 0.0
                       for a in ants])
        bx.plot(x, vm, 'o-', color=COLORS.get(ctrl), ms=4, label=f'{ctrl}')
        if (~st).any():
            bx.plot(x[~st] + 0.1 * (j - 1), np.zeros((~st).sum()), 'X', color=COLORS.get(ctrl), ms=9,
                    label=f'{ctrl}: closed loop unstable ({(~st).sum()})')
    bx.set_ylabel('vector margin min|1 + L|')
    bx.set_ylim(-0.05, 1.0)
    bx.grid(True, alpha=0.3)
    b2 = bx.twinx()
    b2.plot(x, [a['anti_resonance_hz'] for a in ants], 'k^', ms=4, label='anti-resonance')
    b2.set_ylabel('anti-resonance (Hz)')
    bx.legend(fontsize=7, loc='upper left', ncol=3)
    b2.legend(fontsize=7, loc='upper right')
    bx.set_xticks(x)
    bx.set_xticklabels(names, rotation=90, fontsize=7)
    return save(fig, path)


def tf_plot(freq: dict, path: Path) -> Path:
    fig, (am, ap) = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    for i, ctrl in enumerate(freq['controller']):
        col = COLORS.get(str(ctrl))
        f = freq['tf_f_hz'][i]
        Hl = freq['tf_lin_re'][i] + 1j * freq['tf_lin_im'][i]
        Hs = freq['tf_sim_re'][i] + 1j * freq['tf_sim_im'][i]
        ok = freq['tf_snr_db'][i] >= 20.0
        am.loglog(f, np.abs(Hl) * 1e3, '-', color=col, label=f'{ctrl}: linear model')
        am.loglog(f[ok], np.abs(Hs[ok]) * 1e3, 'o', color=col, mfc='none', label=f'{ctrl}: simulation '
                  f'(max {freq["tf_max_dev_db"][i]:.2f} dB off)')
        if (~ok).any():
            am.loglog(f[~ok], np.abs(Hs[~ok]) * 1e3, '.', color=col, alpha=0.35)
        ap.semilogx(f, np.degrees(np.unwrap(np.angle(Hl))), '-', color=col)
        ap.semilogx(f[ok], np.degrees(np.unwrap(np.angle(Hl))[ok] + np.angle(Hs[ok] / Hl[ok])), 'o', color=col,
                    mfc='none')
    am.set_ylabel('|error / torque| (arcsec per kN m)')
    am.set_title('wind torque on the dish -> pointing error: linear sampled loop vs batch simulation\n'
                 '(multisine at 150"/s tracking, less the run with the torque reversed; open circles: lines 20 dB above '
                 'the quantization noise, '
                 'dots: below it)', fontsize=9)
    am.legend(fontsize=7, ncol=1, loc='lower center')
    ap.set_ylabel('phase (deg)')
    ap.set_xlabel('frequency (Hz)')
    for a in (am, ap):
        a.grid(True, which='both', alpha=0.3)
    return save(fig, path)


def spectrum_plot(freq: dict, speed: float, wind: str, path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(9, 5.2))
    for i, ctrl in enumerate(freq['controller']):
        col = COLORS.get(str(ctrl))
        f = freq['psd_f_hz'][i]
        ax.loglog(f, freq['psd_sim'][i], '-', color=col, lw=1.2,
                  label=f'{ctrl}: simulated (std {freq["spectrum_std_arcsec"][i]:.3g}")')
        ax.loglog(f, freq['psd_lin'][i], '--', color=col, lw=1.0, label=f'{ctrl}: linear |H|$^2$ S$_\\tau$')
    ax.set_xlabel('frequency (Hz)')
    ax.set_ylabel('pointing error PSD (arcsec$^2$/Hz)')
    ax.set_title(f'error spectrum in gusts: {speed:g} km/h, {wind} wind, sidereal tracking (Welch, 410 s segments)',
                 fontsize=9)
    ax.grid(True, which='both', alpha=0.3)
    ax.legend(fontsize=7)
    return save(fig, path)


def trace_plot(freq: dict, speed: float, wind: str, path: Path) -> Path:
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(11, 6.5), sharex=True, gridspec_kw={'height_ratios': [3, 1.4]})
    for i, ctrl in enumerate(freq['controller']):
        ax.plot(freq['trace_t'][i], freq['trace_error_arcsec'][i], color=COLORS.get(str(ctrl)), lw=0.8, label=str(ctrl))
    ax.axhline(SPEC_ARCSEC, color='k', lw=0.8, ls='--')
    ax.axhline(-SPEC_ARCSEC, color='k', lw=0.8, ls='--', label='+-1 arcmin')
    ax.set_ylabel('pointing error (arcsec)')
    ax.set_title(f'the same gust, three controllers: {speed:g} km/h mean, {wind} wind, sidereal tracking', fontsize=9)
    ax.legend(fontsize=8, ncol=4)
    ax.grid(True, alpha=0.3)
    bx.plot(freq['trace_t'][0], freq['trace_torque_kNm'][0], 'k', lw=0.8)
    bx.set_ylabel('wind torque (kN m)')
    bx.set_xlabel('time (s)')
    bx.grid(True, alpha=0.3)
    return save(fig, path)


def write_figures(summary: dict, freq_table, out: Path) -> list[Path]:
    out = Path(out)
    paths = [rms_vs_speed(summary, out / 'rms_vs_speed.png'), conditions_plot(summary, out / 'conditions.png')]
    if summary['fleet']['antennas_n']:
        paths.append(fleet_plot(summary, out / 'fleet.png'))
    if freq_table is not None and freq_table.num_rows:
        fq = columns(freq_table)
        wind = summary['settings']['main_wind']
        sp = summary['settings']['spectrum_speed_kmh']
        paths += [tf_plot(fq, out / 'wind_tf.png'), spectrum_plot(fq, sp, wind, out / 'error_spectrum.png'),
                  trace_plot(fq, sp, wind, out / 'error_trace.png')]
    return paths
