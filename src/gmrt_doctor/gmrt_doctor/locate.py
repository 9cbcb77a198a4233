"""Locate a mismatch: per signal, where the nominal model's residual stands above
the noise floor.

* noise floor: robust (MAD) scale of the residual's second difference
  divided by sqrt(6), so smooth model error does not count as noise, and at
  least the replay fidelity (0.5 % of the signal's rms deviation: a noise-free
  recording of the node graph differs from the batch simulator by that much);
  for the encoder and the DAC the quantization floor (one count over sqrt 6,
  the spread of the difference of two quantizers);
* time windows: running mean of (residual / floor)^2 over 0.2 s against
  1.5 + 5 sqrt(2/n) (n samples per window: five standard deviations of a
  mean of n chi-square(1) variables above a 1.5x power margin);
* frequency band: Welch spectrum of the residual against the white-noise
  density 2 sigma^2 / fs, bins 6 dB above it; and the ratio of the
  recording's and the model's frequency responses from the test input
  (H = S_uy / S_uu) where the input is coherent with the output;
* amplitude regime: saturation (the model at the current-command clamp or
  the amplifier rail), velocity reversals (0.15 s either side of a sign
  change of the motor speed), large signal (current above 30 % of the limit)
  and small signal; the residual power in each.
"""
from __future__ import annotations

import math

import numpy as np
from scipy import signal as sps

from gmrt_common.quantizers import encoder_lsb
from gmrt_velocity_loop.current_loop import v_cmd_limit
from gmrt_velocity_loop.current_loop import dc_gain

from . import mains
from .objective import Objective
from .recording import UNITS, Recording
from .replay import Prediction

__all__ = ['noise_floors', 'mains_lines', 'locate', 'regimes', 'summary_lines']

WINDOW_S = 0.2
#: a mismatch: a mean squared residual above this many noise variances (plus 5 sqrt(2/n))
MISMATCH_LEVEL = 1.5


def above_floor(mean_r2, n: int, level: float = MISMATCH_LEVEL):
    """Whether a mean of `n` squared residuals (noise variances; a float or an array of means) stands
    above `level`, beyond the chance of white noise (5 sqrt(2/n), the mean's spread)."""
    return mean_r2 > level + 5.0 * math.sqrt(2.0 / n)
REVERSAL_S = 0.15
#: replay fidelity: differences below this share of a signal's rms deviation are not called
#: a mismatch (a noise-free recording of the node graph, its loops split and exchanged every
#: 5 ms, differs from the batch simulator the doctor replays with by 0.04-1.2 % of the
#: signal's rms on the seed's scenarios; docs/doctor.md "Noise floor")
FIDELITY = 0.005


def _mad(x: np.ndarray) -> float:
    return 1.4826 * float(np.median(np.abs(x - np.median(x))))


def mains_lines(rec: Recording, nominal: Prediction) -> dict:
    """The mains pick-up of each analog channel, from the nominal model's residual (:mod:`.mains`)."""
    out = {}
    for name, y in rec.analog.items():
        m = mains.estimate(rec.times(name), y - nominal.analog[name])
        if m is not None:
            out[name] = m
    return out


def noise_floors(rec: Recording, nominal: Prediction, lines: dict | None = None) -> dict[str, float]:
    """Noise floor (1 sigma, signal units) of every measured signal (`lines`: mains pick-up, removed first)."""
    p = nominal.params
    out = {}
    for name, y in rec.analog.items():
        r = y - nominal.analog[name]
        if lines and name in lines:
            r = lines[name].remove(r, np.ones(r.size, bool))
        s = _mad(np.diff(r, 2)) / math.sqrt(6.0)
        dev = float(np.sqrt(np.mean((y - np.mean(y)) ** 2)))
        out[name] = max(s, FIDELITY * dev, 1e-12)
    q = p.effects.quantization
    if rec.encoder is not None:
        lsb = encoder_lsb(q.encoder_bits) if q.enabled else 0.0
        s = _mad(np.diff(rec.encoder - nominal.theta_tick, 2)) / math.sqrt(6.0) if not q.enabled else 0.0
        out['encoder'] = max(lsb / math.sqrt(6.0), s, 1e-9)
    if rec.demand is not None and rec.loop == 'position':
        lsb = 2.0 * p.position_loop.dac_range / (1 << q.dac_bits) if q.enabled else 0.0
        s = _mad(np.diff(rec.demand - nominal.demand, 2)) / math.sqrt(6.0)
        out['demand'] = max(lsb / math.sqrt(6.0), s, 1e-6)
    return out


def _windows(t: np.ndarray, r2: np.ndarray, name: str, min_n: int) -> list[dict]:
    if t.size < 4:
        return []
    dt = float(np.median(np.diff(t)))
    n = max(min_n, int(round(WINDOW_S / dt)))
    n = min(n, t.size)
    mean = np.convolve(r2, np.ones(n) / n, mode='same')
    flag = above_floor(mean, n)
    out = []
    if not flag.any():
        return out
    edges = np.flatnonzero(np.diff(np.r_[0, flag.astype(int), 0]))
    starts, ends = edges[::2], edges[1::2]
    # merge windows closer than one window length
    merged = []
    for s, e in zip(starts, ends):
        if merged and s - merged[-1][1] < n:
            merged[-1][1] = e
        else:
            merged.append([s, e])
    total = float(np.sum(np.maximum(r2 - 1.0, 0.0))) + 1e-300
    for s, e in merged:
        seg = slice(max(s - n // 2, 0), min(e + n // 2, t.size))
        out.append({'signal': name, 't0': float(t[s]), 't1': float(t[e - 1]),
                    'peak_excess': float(math.sqrt(np.max(mean[s:e]))),
                    'energy_share': float(np.sum(np.maximum(r2[seg] - 1.0, 0.0)) / total)})
    return out


def _bands(r: np.ndarray, sigma: float, fs: float) -> tuple[list[dict], dict]:
    n = r.size
    nper = int(min(4096, max(64, 2 ** int(math.log2(max(n // 8, 64))))))
    f, P = sps.welch(r, fs=fs, nperseg=nper)
    floor = 2.0 * sigma ** 2 / fs
    ratio = P / floor
    flag = ratio > 4.0
    flag[0] = flag[0] and n > 0
    bands = []
    excess = np.maximum(P - floor, 0.0)
    total = float(np.sum(excess)) + 1e-300
    if flag.any():
        edges = np.flatnonzero(np.diff(np.r_[0, flag.astype(int), 0]))
        for s, e in zip(edges[::2], edges[1::2]):
            share = float(np.sum(excess[s:e]) / total)
            if share < 0.02:
                continue
            k = s + int(np.argmax(P[s:e]))
            bands.append({'f_lo': float(f[s]), 'f_hi': float(f[e - 1]), 'f_peak': float(f[k]),
                          'peak_db_above_noise': float(10 * np.log10(ratio[k])), 'power_share': share})
        bands.sort(key=lambda b: -b['power_share'])
    return bands[:6], {'f': f, 'psd': P, 'floor': floor}


def _freq_response(rec: Recording, nominal: Prediction, name: str) -> dict | None:
    if rec.loop != 'velocity' or rec.test_input is None or name not in rec.analog:
        return None
    tu, ty = rec.times('test_input'), rec.times(name)
    fs = 1.0 / float(np.median(np.diff(ty)))
    u = rec.test_input if tu is ty else np.interp(ty, tu, rec.test_input)
    u = u - np.mean(u)
    nper = int(min(2 ** 13, max(256, 2 ** int(math.log2(max(ty.size // 8, 256))))))
    f, Suu = sps.welch(u, fs=fs, nperseg=nper)
    _, Suy = sps.csd(u, rec.analog[name], fs=fs, nperseg=nper)
    _, Sum = sps.csd(u, nominal.analog[name], fs=fs, nperseg=nper)
    _, coh = sps.coherence(u, rec.analog[name], fs=fs, nperseg=nper)
    ok = (coh > 0.9) & (Suu > 1e-4 * Suu.max()) & (f > 0)
    if ok.sum() < 3:
        return {'signal': name, 'f': [], 'ratio_db': [], 'phase_deg': [], 'band': None}
    ratio = Suy[ok] / np.where(np.abs(Sum[ok]) > 0, Sum[ok], 1e-300)
    db = 20 * np.log10(np.abs(ratio))
    ph = np.degrees(np.angle(ratio))
    dev = (np.abs(db) > 1.0) | (np.abs(ph) > 5.0)
    fo = f[ok]
    band = None
    if dev.any():
        band = [float(fo[dev].min()), float(fo[dev].max())]
    k = int(np.argmax(np.abs(db)))
    return {'signal': name, 'f': fo.tolist(), 'ratio_db': db.tolist(), 'phase_deg': ph.tolist(),
            'band': band, 'max_abs_db': float(abs(db[k])), 'at_hz': float(fo[k]),
            'max_abs_phase_deg': float(np.max(np.abs(ph)))}


def regimes(rec: Recording, nominal: Prediction) -> dict[str, np.ndarray]:
    """Boolean masks over rec.t: 'saturation', 'reversal', 'large', 'small' (disjoint, in that priority)."""
    if rec.t is None:
        return {}
    a = nominal.aux
    p = nominal.params
    lim = v_cmd_limit(p)
    sat = (np.abs(a['V_cmd_free']) > lim * (1 + 1e-6)) | (np.abs(a['E_a']) >= 0.995 * p.current_loop.E_max)
    w = a['omega_m']
    s = np.sign(w)
    cross = np.flatnonzero((s[1:] * s[:-1] < 0) & (np.abs(np.diff(w)) < 0.5 * np.max(np.abs(w)) + 1e-12))
    rev = np.zeros(rec.t.size, bool)
    n = int(round(REVERSAL_S / rec.dt))
    for c in cross:
        rev[max(c - n, 0):c + n + 1] = True
    I_lim = lim * dc_gain(p.current_loop)
    I = np.abs(nominal.analog.get('I_a', a['V_cmd'] * dc_gain(p.current_loop)))
    large = I > 0.3 * I_lim
    out = {'saturation': sat}
    out['reversal'] = rev & ~sat
    out['large'] = large & ~sat & ~rev
    out['small'] = ~large & ~sat & ~rev
    return out


def locate(rec: Recording, nominal: Prediction, sigma: dict[str, float], obj: Objective) -> dict:
    """Where the nominal model's residual stands above the noise floor (JSON-ready dict) plus plot data."""
    rho = obj.rho(nominal)
    y = rec.measured()
    sig = {}
    windows = []
    bands = {}
    spectra = {}
    for name in obj.names:
        live = obj.mask[name]['all']
        r2 = rho[name][live] ** 2
        resid = rho[name][live] * sigma[name]
        excess = float(math.sqrt(np.mean(r2)))
        std = float(np.std(y[name])) or 1.0
        sig[name] = {'unit': UNITS.get(name, ''), 'noise_floor': sigma[name],
                     'rms_residual': float(np.sqrt(np.mean(resid ** 2))),
                     'excess': excess, 'nrmse': float(np.sqrt(np.mean(resid ** 2)) / std), 'samples': int(r2.size),
                     'mismatch': bool(above_floor(float(np.mean(r2)), r2.size))}
        t = rec.times(name)[live]
        windows += _windows(t, r2, name, 10 if name in ('encoder', 'demand') else 5)
        fs = 1.0 / float(np.median(np.diff(t)))
        b, spec = _bands(resid, sigma[name], fs)
        bands[name] = b
        spectra[name] = spec
    windows.sort(key=lambda w: -w['energy_share'] * sig[w['signal']]['excess'])
    fr = {n: _freq_response(rec, nominal, n) for n in rec.analog}
    fr = {n: v for n, v in fr.items() if v is not None}
    reg = {}
    masks = regimes(rec, nominal)

    def on(name, m):
        """A regime mask (over rec.t) on a signal's own time base, over the samples compared (not the
        state before the test, not a DAQ glitch left out of every comparison)."""
        tt = rec.times(name)
        mm = m if tt is rec.t else m[np.clip(np.searchsorted(rec.t, tt), 0, rec.t.size - 1)]
        return mm & obj.mask[name]['all'] if name in obj.mask else mm

    if masks:
        for rname, m in masks.items():
            entry = {'time_share': float(np.mean(m))}
            for name in rec.analog:
                mm = on(name, m) if name in rho else np.zeros(0, bool)
                entry[name] = float(np.mean(rho[name][mm] ** 2)) if mm.any() else None
            reg[rname] = entry
        # the regime that holds the most excess residual power per unit time
        score = {}
        for rname, m in masks.items():
            if not m.any():
                continue
            vals = [np.mean(rho[n][on(n, m)] ** 2) / max(np.mean(rho[n][obj.mask[n]['all']] ** 2), 1e-12)
                    for n in rec.analog if n in sig and sig[n]['mismatch'] and on(n, m).any()]
            score[rname] = float(np.mean(vals)) if vals else 0.0
        dominant = max(score, key=score.get) if score and max(score.values()) > 1.2 else None
        reg['dominant'] = dominant
    mismatched = [n for n in obj.names if sig[n]['mismatch']]
    located = {'signals': sig, 'mismatched_signals': mismatched, 'windows': windows[:10],
               'bands': bands, 'frequency_response': {n: {k: v for k, v in d.items() if k not in ('f', 'ratio_db', 'phase_deg')}
                                                      for n, d in fr.items()},
               'regimes': reg}
    plot = {'spectra': spectra, 'freq_response': fr, 'regime_masks': masks, 'rho': rho}
    return located, plot


def summary_lines(located: dict) -> list[str]:
    """The located mismatch in a few lines of text."""
    lines = []
    mism = located['mismatched_signals']
    if not mism:
        lines.append('no signal stands above its noise floor: the nominal model explains the recording')
    for n, s in located['signals'].items():
        flag = 'MISMATCH' if s['mismatch'] else 'ok'
        lines.append(f"  {n:8s} noise floor {s['noise_floor']:.3g} {s['unit']}, residual rms "
                     f"{s['rms_residual']:.3g} {s['unit']} ({s['excess']:.2f}x the floor)  {flag}")
    for w in located['windows'][:5]:
        lines.append(f"  window {w['signal']:8s} {w['t0']:7.2f}-{w['t1']:7.2f} s  peak {w['peak_excess']:.1f}x floor, "
                     f"{100 * w['energy_share']:.0f} % of its excess")
    for n in mism:
        for b in located['bands'].get(n, [])[:2]:
            lines.append(f"  band   {n:8s} {b['f_lo']:.3g}-{b['f_hi']:.3g} Hz (peak {b['f_peak']:.3g} Hz, "
                         f"{b['peak_db_above_noise']:.0f} dB above noise, {100 * b['power_share']:.0f} % of the excess)")
    for n, d in located['frequency_response'].items():
        if d.get('band'):
            lines.append(f"  H_rec/H_model {n}: differs over {d['band'][0]:.3g}-{d['band'][1]:.3g} Hz "
                         f"(up to {d['max_abs_db']:.1f} dB at {d['at_hz']:.3g} Hz, {d['max_abs_phase_deg']:.0f} deg)")
    reg = located.get('regimes') or {}
    if reg.get('dominant'):
        lines.append(f"  regime: the residual concentrates in '{reg['dominant']}' "
                     f"({100 * reg[reg['dominant']]['time_share']:.0f} % of the time)")
    return lines
