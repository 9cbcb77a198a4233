"""How visible each effect of a case is: its signature in the recording against the DAQ's noise.

Each effect is removed in turn and the case simulated again with the same test,
DAQ and noise draw; the difference of the two recordings is that effect's
signature alone. Per channel:

* ``snr`` = sqrt(sum (delta / sigma)^2) over the samples: the z that an oracle
  knowing the signature exactly would reach against white noise of the
  channel's sigma (the encoder's sigma is one count);
* ``peak`` = max |delta| / sigma.

An effect whose best channel has ``snr`` below VISIBLE_SNR cannot be told from
a null recording by any method: ``none`` is what the data supports (a backlash
at the bull gear on a gust-tracking run whose wind never reverses the mesh
torque has a signature of exactly zero).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

__all__ = ['VISIBLE_SNR', 'signatures', 'channels']

#: least oracle snr (best channel) of a visible effect
VISIBLE_SNR = 5.0


def channels(rec: dict, daq: dict) -> dict:
    """{channel: (samples, sigma)} of a recording dict (:func:`gmrt_truth.simulate.recording`)."""
    noise = daq['noise']
    out = {'V_tacho': (np.asarray(rec['V_tacho'], float), noise['V_tacho']),
           'I_a': (np.asarray(rec['I_a_a'], float) + np.asarray(rec['I_a_b'], float), noise['I_a']),
           'V_cmd': (np.asarray(rec['V_cmd'], float), noise['V_cmd'])}
    enc = rec.get('encoder')
    if enc is not None and len(enc):
        out['encoder'] = (np.asarray(enc, dtype=float) / rec['encoder_lsb'], 1.0)
    return out


def _compare(full: dict, without: dict, daq: dict) -> dict:
    a, b = channels(full, daq), channels(without, daq)
    snr, peak = {}, {}
    for ch, (x, s) in a.items():
        y = b[ch][0]
        n = min(x.size, y.size)
        d = (x[:n] - y[:n]) / s
        snr[ch] = math.sqrt(float(np.sum(d * d)))
        peak[ch] = float(np.max(np.abs(d))) if n else 0.0
    best = max(snr.values()) if snr else 0.0
    return {'snr': snr, 'peak': peak, 'best_snr': best, 'visible': best >= VISIBLE_SNR}


def signatures(case, config_path: str, full: dict | None = None) -> list[dict]:
    """Per effect of `case` (in its order): {'effect': 'family/form', 'snr', 'peak', 'best_snr',
    'visible'}. `full`: the case's own recording dict, if already simulated."""
    from .simulate import run_case
    if full is None:
        _, full, _ = run_case(case, config_path)
    out = []
    for k, e in enumerate(case.effects):
        rest = [x for i, x in enumerate(case.effects) if i != k]
        _, without, _ = run_case(dataclasses.replace(case, effects=rest), config_path)
        out.append({'effect': f"{e['family']}/{e['form']}", **_compare(full, without, case.daq)})
    return out
