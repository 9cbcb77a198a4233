"""Measured-style recordings of the batch simulator, for the identification tools' tests and demos.

The truth (any parameter set) is simulated on a test-input spec and read the
way a DAQ card reads the counter-torque card: white noise on every channel
(the doctor bench's levels: 5 mV tacho, 0.3 A current, 3 mV cmd A, 1 mV test
input), 50 Hz mains pick-up on the tacho, a slow offset drift of the tacho
channel, 16-bit conversion, and optionally channel skew (a multiplexed card)
and a delay on the tacho channel.
"""
from __future__ import annotations

import math

import numpy as np

from gmrt_common.axis_params import AxisParams
from gmrt_doctor.recording import Recording

__all__ = ['simulate_measured', 'NOISE']

NOISE = {'V_tacho': 0.005, 'I_a': 0.3, 'V_cmd': 0.003, 'test_input': 0.001}
FULL_SCALE = {'V_tacho': 20.0, 'I_a': 200.0, 'V_cmd': 20.0, 'test_input': 20.0}


def _adc(x, fs_v, bits=16):
    lsb = 2.0 * fs_v / (1 << bits)
    return np.clip(np.round(x / lsb) * lsb, -fs_v, fs_v)


def simulate_measured(p: AxisParams, spec: dict, duration: float, rng: np.random.Generator, fs: float = 500.0,
                      noise: float = 1.0, drift: float = 0.0, skew: float = 0.0, tacho_delay: float = 0.0,
                      kind: str = 'composite') -> Recording:
    """The truth `p` on test-input `spec`, read by a DAQ at `fs` (see the module doc).

    `drift` (V) is the tacho offset's change over the record; `skew` (s per
    channel, columns test_input, V_tacho, I_a, V_cmd) and `tacho_delay` (s)
    shift those channels' sample instants (the DAQ import can undo both).
    """
    from gmrt_position_loop.commands import from_spec
    from gmrt_sim.batch import Scenario, Simulator
    f = from_spec(spec)
    h = p.sim.h
    res = Simulator(p).run(Scenario(duration=duration + 0.1, test_input=f, controller='none', record_every=h,
                                    theta0=float(rng.uniform(-1, 1))))
    t = np.arange(1, int(math.floor(duration * fs)) + 1) / fs
    order = ['test_input', 'V_tacho', 'I_a', 'V_cmd']
    out = {}
    for k, name in enumerate(order):
        ts = t + k * skew - (tacho_delay if name == 'V_tacho' else 0.0)
        if name == 'test_input':
            y = np.asarray(f(ts), dtype=float) * np.ones(ts.size)
        else:
            y = np.interp(ts, res.t, res.signal(name))
        y = y + noise * NOISE[name] * rng.standard_normal(t.size)
        if name == 'V_tacho':
            y = y + noise * NOISE[name] * math.sqrt(2.0) * np.sin(2 * math.pi * 50.0 * ts + rng.uniform(0, 6.28))
            y = y + drift * t / t[-1]
        out[name] = _adc(y, FULL_SCALE[name])
    rec = Recording(kind=kind, t=t, analog={n: out[n] for n in order[1:]}, test_input=out['test_input'],
                    t_tick=res.t_tick.copy(), encoder=res.encoder.copy(),
                    meta={'source': 'gmrt_sysid.measure (batch simulator, DAQ-style)', 'test_input_spec': spec,
                          'initial': 'rest'})
    n_tick = int(np.searchsorted(rec.t_tick, t[-1] + 1e-9))
    rec.t_tick, rec.encoder = rec.t_tick[:n_tick], rec.encoder[:n_tick]
    return rec.validate()
