"""The frequency view: wind-torque-to-pointing-error response from the linear model and from
simulation, and the error spectrum under gusts.

``run_frequency`` (a gmrt_sweep run function, one case per controller):

* **transfer function**: a multisine torque (lines on the FFT grid of one period, random
  phases from the seed, log-spaced from 1/period to 4 Hz; each line's amplitude chosen to
  move the dish by `tf_error_arcsec` through the linear model, less above 0.5 Hz, and at
  most `tf_line_torque_Nm` (twice that below 0.02 Hz) so that the drive stays well inside
  its current limit), held over the controller's period, while the antenna tracks at the
  spec's fastest rate (150 arcsec/s). The same run with the torque reversed is subtracted:
  what the torque does not drive (the encoder's quantization tones at multiples of the
  count rate, aliased by the sampling) cancels. After `tf_settle_s`, the error and torque
  over `tf_periods` whole periods give H = E / W line by line. Lines standing 20 dB above
  the error spectrum between the lines are compared with the linear response
  (``tf_max_dev_db``); with quantization switched off the two agree to 0.00 dB, so what is
  left is the encoder's 9.9 arcsec step (and Coulomb friction where the motor reverses,
  ``tf_motor_reversed_fraction``).
* **error spectrum**: one long run in gusts at `spectrum_speed_kmh` (sidereal tracking),
  Welch PSD of the error against the linear prediction |H|^2 S_tau (+ the mean error);
  the first 600 s of error and torque are returned as a trace.
"""
from __future__ import annotations

import math
import warnings

import numpy as np
import scipy.signal

from gmrt_study.gusts import GustModel
from gmrt_study.linear import ARCSEC, design_of, wind_loop
from gmrt_study.runs import RECORD_DT, HeldSeries, _params, simulator_for, tracking_run

__all__ = ['run_frequency', 'multisine_lines', 'FASTEST_RATE', 'SIDEREAL_RATE']

SIDEREAL_RATE = 15.0      # arcsec/s, the seed's tracking rate
FASTEST_RATE = 150.0      # arcsec/s: 150 arcmin/min, the spec's fastest azimuth tracking rate
_F_MAX = 4.0              # Hz, highest line (below both controllers' Nyquist frequencies)
_F_SLOW = 0.5             # Hz, above it a line moves the dish less (amplitude ~ 1/f)
_SNR_DB = 20.0
_F_LOW = 0.02             # Hz, below it a line may have 2 x the torque (the dish hardly moves)


def multisine_lines(period: float, T: float, n: int = 40) -> np.ndarray:
    """FFT-bin indices of the multisine (log-spaced, unique) for a period of `period` s."""
    kmax = int(min(_F_MAX, 0.45 / T) * period)
    return np.unique(np.round(np.logspace(0, math.log10(kmax), n)).astype(int))


def _loop(spec: dict):
    _, p = simulator_for(spec)
    c = spec['controller']
    base = p if spec['design'] == 'antenna' else _params(spec['design_config'], '[]', float(spec['h_s']))
    return wind_loop(p, c, design_of(base, c))


def _transfer(spec: dict, loop, rng: np.random.Generator) -> dict:
    T = loop.T
    P = float(spec['tf_period_s'])
    n_per = int(round(P / T))
    k = multisine_lines(P, T)
    f = k / P
    H_lin = loop.tf(f)
    amp_e = float(spec['tf_error_arcsec']) * np.minimum(1.0, _F_SLOW / f)
    cap = float(spec['tf_line_torque_Nm']) * np.where(f < _F_LOW, 2.0, 1.0)   # slow lines may push harder
    amp = np.minimum(amp_e / np.abs(H_lin), cap)                             # N m per line
    ph = rng.uniform(0, 2 * np.pi, k.size)
    settle, periods = float(spec['tf_settle_s']), int(spec['tf_periods'])
    n_settle = int(math.ceil(settle / P)) * n_per
    n_tot = n_settle + periods * n_per
    t = np.arange(n_tot + 2) * T
    tau = (amp[None, :] * np.cos(2 * np.pi * f[None, :] * t[:, None] + ph[None, :])).sum(axis=1)
    s = dict(spec, rate_arcsec_s=FASTEST_RATE)
    win = slice(n_settle, n_tot)
    E, rev = [], 0.0
    for sign in (1.0, -1.0):
        r, ref, _ = tracking_run(s, sign * tau, T, n_tot * T, record_every=T)
        # r.t[j] = (j + 1) T: the dish at tick i is r.t index i - 1
        th = np.concatenate([[np.nan], r.signal('theta_c')])[:n_tot]
        e = (ref(np.arange(n_tot) * T) - th) * ARCSEC
        E.append(np.fft.rfft(e[win]) / (periods * n_per))
        rev = max(rev, float(np.mean(r.signal('omega_m') <= 0)))
    # the difference of the two runs keeps what the torque drives and cancels what it does not
    # (the encoder's quantization tones at multiples of rate / count, aliased by the sampling)
    E = 0.5 * (E[0] - E[1])
    W = np.fft.rfft(tau[:n_tot][win]) / (periods * n_per)
    kk = k * periods
    H_sim = E[kk] / W[kk]
    # noise between the lines: the error spectrum in the bins that carry no line
    mask = np.ones(E.size, bool)
    mask[0] = False
    mask[kk] = False
    idx = np.flatnonzero(mask)
    noise = np.abs(E[idx])
    near = np.argsort(np.abs(np.log(idx[None, :] / kk[:, None])), axis=1)[:, :8]   # 8 nearest empty bins
    local = np.sqrt(np.mean(noise[near] ** 2, axis=1))
    snr_db = 20 * np.log10(np.abs(E[kk]) / np.maximum(local, 1e-300))
    dev_db = 20 * np.log10(np.abs(H_sim) / np.abs(H_lin))
    lin = snr_db >= _SNR_DB
    return {'tf_f_hz': f, 'tf_sim_re': H_sim.real, 'tf_sim_im': H_sim.imag, 'tf_lin_re': H_lin.real,
            'tf_lin_im': H_lin.imag, 'tf_snr_db': snr_db, 'tf_dev_db': dev_db,
            'tf_max_dev_db': float(np.max(np.abs(dev_db[lin]))) if lin.any() else float('nan'),
            'tf_linear_lines': int(lin.sum()), 'tf_motor_reversed_fraction': rev,
            'tf_peak_torque_kNm': float(np.abs(tau).max() / 1e3)}


def _spectrum(spec: dict, loop, seed) -> dict:
    model = GustModel(spec['wind_model'], float(spec['turbulence']), float(spec['length_m']),
                      float(spec['torque_coefficient']))
    V = float(spec['spectrum_speed_kmh'])
    dur, warm = float(spec['spectrum_duration_s']), float(spec['warmup_s'])
    dt = float(spec['wind_dt_s'])
    tau, _ = model.torque(V, seed, dt, int(math.ceil(dur / dt)) + 2)
    s = dict(spec, rate_arcsec_s=SIDEREAL_RATE)
    r, ref, _ = tracking_run(s, tau, dt, dur)
    sel = r.t > warm
    e = (ref(r.t) - r.signal('theta_c')) * ARCSEC
    fs = 1.0 / RECORD_DT
    nper = min(8192, int(sel.sum()) // 2)
    f, P = scipy.signal.welch(e[sel], fs=fs, nperseg=nper, detrend='constant')
    f, P = f[1:], P[1:]
    S = model.torque_psd(f, V)
    P_lin = np.abs(loop.tf(np.minimum(f, 0.5 / loop.T * (1 - 1e-9)))) ** 2 * S
    P_lin[f >= 0.5 / loop.T] = np.nan
    n_tr = int(min(600.0, dur) / RECORD_DT)
    tr_t = r.t[:n_tr]
    return {'psd_f_hz': f, 'psd_sim': P, 'psd_lin': P_lin, 'spectrum_mean_arcsec': float(e[sel].mean()),
            'spectrum_mean_lin_arcsec': float(loop.dc_gain() * model.mean_torque(V)),
            'spectrum_std_arcsec': float(e[sel].std()),
            'trace_t': tr_t, 'trace_error_arcsec': e[:n_tr],
            'trace_torque_kNm': HeldSeries(tau, dt)(tr_t - 0.5 * RECORD_DT) / 1e3}


def run_frequency(spec: dict, seed: np.random.SeedSequence) -> dict:
    """Transfer function and gust spectrum of one controller on one antenna (see the module docstring)."""
    warnings.simplefilter('ignore')
    loop = _loop(spec)
    a, b = seed.spawn(2)
    out = _transfer(spec, loop, np.random.default_rng(a))
    out.update(_spectrum(spec, loop, b))
    out['margins_phase_deg'] = loop.margins.phase_margin_deg
    return out
