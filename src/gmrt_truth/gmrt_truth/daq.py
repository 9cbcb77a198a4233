"""The data acquisition: how the analog channels of a truth run are sampled and recorded.

Per channel: a sample instant t_i + skew (a multiplexed ADC scans its channels a
fraction of a sample apart, all stamped t_i), either the instantaneous value or the
mean over the sample period ending there (an integrating converter), a gain and an
offset of the channel itself (a DAQ-only sensor error), white noise, 50 Hz mains
pick-up, and a 16-bit conversion over the channel's full scale. The test-input
channel has its own small time offset (its cable, its trigger). cmd A (V_cmd) may
be logged at a fraction of the DAQ rate.

Channels: ``V_tacho`` (tacho A), ``V_tacho_b``, ``I_a`` (the MCC current-sense pins
of the two motors, each half of the equivalent motor's current), ``V_cmd``
(cmd A), ``test_input``.
"""
from __future__ import annotations

import math

import numpy as np

from .layout import Y

__all__ = ['CHANNELS', 'FULL_SCALE', 'NOMINAL_NOISE', 'sample']

CHANNELS = ('V_tacho', 'V_tacho_b', 'I_a', 'V_cmd', 'test_input')
#: +- full scale of each channel's converter
FULL_SCALE = {'V_tacho': 20.0, 'V_tacho_b': 20.0, 'I_a': 200.0, 'V_cmd': 20.0, 'test_input': 20.0}
#: 1 sigma white noise levels before the random factor
NOMINAL_NOISE = {'V_tacho': 0.005, 'V_tacho_b': 0.005, 'I_a': 0.3, 'V_cmd': 0.003, 'test_input': 0.001}
ADC_BITS = 16
_SOURCE = {'V_tacho': Y.V_tA, 'V_tacho_b': Y.V_tB, 'I_a': Y.I_sense, 'V_cmd': Y.V_cmd}


def _adc(x: np.ndarray, fs: float) -> np.ndarray:
    lsb = 2.0 * fs / (1 << ADC_BITS)
    return np.clip(np.round(x / lsb) * lsb, -fs, fs - lsb)


def _reader(t: np.ndarray, y: np.ndarray, convention: str, period: float):
    """f(times) -> the channel value at those instants (instantaneous) or its mean over the
    preceding period (averaged); before t[0] the signal holds its first value, after t[-1] its
    last (a channel read with skew past the run's end: held, not averaged with zeros, which made
    the last sample of an averaged channel read 42 % of its value, bench seed 1 case 103)."""
    if convention == 'instantaneous':
        return lambda tau: np.interp(tau, t, y)
    c = np.concatenate([[0.0], np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(t))])

    def integral(tau):
        tau = np.asarray(tau, dtype=float)
        before = np.minimum(tau - t[0], 0.0) * y[0]
        after = np.maximum(tau - t[-1], 0.0) * y[-1]
        return np.interp(tau, t, c) + before + after

    return lambda tau: (integral(tau) - integral(tau - period)) / period


def sample(run, daq: dict, duration: float, test_fn=None) -> dict:
    """Record `run` (a :class:`gmrt_truth.run.RunResult`) with the DAQ `daq` (see cases.draw_daq).

    Returns {'t': sample stamps, channel: samples, 't_V_cmd': stamps of V_cmd, 'theta_c': the
    dish angle at t (for the encoder field of the measurement messages)}.
    """
    rng = np.random.default_rng(int(daq['seed']))
    fs = float(daq['rate'])
    period = 1.0 / fs
    n = int(math.floor(duration * fs + 1e-9)) + 1
    t = np.arange(n) * period
    out = {'t': t}
    conv = daq['convention']
    for ch in CHANNELS:
        if ch == 'test_input':
            if test_fn is None:
                continue
            tf = np.arange(-0.01, duration + 0.02, 1e-4)
            src = _reader(tf, np.asarray(test_fn(tf), dtype=float) * np.ones(tf.size), conv, period)
            tau = t + daq['skew'][ch] + daq['test_offset']
        else:
            src = _reader(run.t, run.y[:, _SOURCE[ch]], conv, period)
            tau = t + daq['skew'][ch]
        clean = src(tau)
        if ch == 'V_cmd':
            dec = int(daq.get('vcmd_decimation', 1))
            keep = np.arange(0, n, dec)
            out['t_V_cmd'] = t[keep]
            clean, tau = clean[keep], tau[keep]
        x = daq['gain'].get(ch, 1.0) * clean + daq['offset'].get(ch, 0.0)
        a, ph = daq['mains'].get(ch, (0.0, 0.0))
        if a:
            x = x + a * np.sin(2.0 * math.pi * 50.0 * tau + ph)
        sigma = daq['noise'][ch]
        if ch == 'I_a':
            # two current-sense pins, each half of the equivalent motor's current, each with its noise
            s2 = sigma / math.sqrt(2.0)
            out['I_a_a'] = _adc(0.5 * x + s2 * rng.standard_normal(x.size), FULL_SCALE[ch])
            out['I_a_b'] = _adc(0.5 * x + s2 * rng.standard_normal(x.size), FULL_SCALE[ch])
            continue
        x = x + sigma * rng.standard_normal(x.size)
        out[ch] = _adc(x, FULL_SCALE[ch])
    out['theta_c'] = np.interp(t, run.t, run.y[:, Y.theta_c])
    return out
