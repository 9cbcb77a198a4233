"""Closed velocity-loop frequency response of the node graph against the continuous-time model.

The graph splits the analog loops between the drive node (card, MCC, armature)
and the plant node (mechanics) and couples them only every exchange interval;
this module shows what that costs. Each frequency is one run of the
in-process graph runner (bit-identical to the ROS graph, see the tests) with a
single sine at the velocity-loop test input and the DAC held at 0 V (the
seed's velocity-loop test), friction off so the loop is linear; gain and phase
of tacho A against the input come from a least-squares sine fit over whole
periods after the transient. The reference is
:func:`gmrt_sim.analog.analog_system` (continuous, V_d -> V_tacho) and the
monolithic batch simulator measured the same way.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from gmrt_common.params import replace
from gmrt_sim.analog import analog_system

__all__ = ['ResponsePoint', 'velocity_loop_response', 'continuous_response', 'bandwidth', 'linear_params']


@dataclasses.dataclass
class ResponsePoint:
    f: float
    gain: float        # |V_tacho / V_test| (V/V)
    phase: float       # deg


def linear_params(p):
    """The parameter set with the loop linear: no friction, no quantization (velocity-loop tests)."""
    return replace(p, {'effects.coulomb_friction.enabled': False, 'effects.quantization.enabled': False,
                       'effects.backlash.enabled': False})


def continuous_response(p, freqs) -> np.ndarray:
    """Complex V_tacho / V_d of the continuous-time closed velocity loop."""
    sys = analog_system(p)
    H = np.asarray(sys.frequency_response(2 * np.pi * np.asarray(freqs), squeeze=False).complex)
    return H[list(sys.output_labels).index('V_tacho'), list(sys.input_labels).index('V_d'), :]


def _fit(t, y, f):
    M = np.column_stack([np.sin(2 * np.pi * f * t), np.cos(2 * np.pi * f * t), np.ones_like(t)])
    a, b, _ = np.linalg.lstsq(M, y, rcond=None)[0]
    return complex(a, b)   # y = Im((a + jb) e^{j w t}) -> phasor a + jb relative to sin


def _window(f, settle, periods):
    n = max(periods, int(math.ceil(2.0 * f)))          # at least ~2 s of data at high frequency
    return settle, settle + n / f


def velocity_loop_response(p, freqs, exchange_rate: float = 200.0, tacho_mode: str = 'linear',
                           amplitude: float = 0.5, settle: float = 4.0, periods: int = 3,
                           batch: bool = True, state_rate: float | None = None) -> dict:
    """Measured response of the graph (and of the batch simulator) at `freqs` (Hz)."""
    from gmrt_position_loop.commands import Sine
    from gmrt_sim.batch import Scenario, Simulator
    from gmrt_sim.graph_runner import GraphRunner
    from gmrt_sim.graph_scenario import scenario_from_dict
    p = linear_params(p)
    if state_rate is None:
        state_rate = next(r for r in (100.0, 50.0, 125.0, 250.0, 500.0)
                          if round(1e9 / r) % round(1e9 / exchange_rate) == 0)
    out = {'f': np.asarray(freqs, float), 'graph': [], 'batch': []}
    sim = Simulator(p) if batch else None
    for f in freqs:
        t0, t1 = _window(f, settle, periods)
        spec = {'kind': 'sine', 'amplitude': amplitude, 'frequency': float(f)}
        sc = scenario_from_dict({'name': f'sine_{f:g}', 'params': '<inline>', 'duration': t1, 'controller': 'none',
                                 'test_input': spec,
                                 'graph': {'exchange_rate': exchange_rate, 'tacho_mode': tacho_mode,
                                           'state_rate': state_rate,
                                           'nodes': ['plant', 'drive', 'position_loop', 'command_source']}},
                                params=p)
        res = GraphRunner(sc, record_fast=True).run()
        ms = res['plant/measurement']
        sel = (ms['t'] >= t0) & (ms['t'] < t1)
        H = _fit(ms['t'][sel], ms['tacho_a'][sel], f) / amplitude
        out['graph'].append(H)
        if sim is not None:
            b = sim.run(Scenario(duration=t1, test_input=Sine(amplitude, float(f)), controller='none',
                                 record_every=sim.h))
            selb = (b.t >= t0) & (b.t < t1)
            # batch outputs are at the end of each step; the test input holds from the step start
            out['batch'].append(_fit(b.t[selb], b.signal('V_tacho')[selb], f) / amplitude)
    out['graph'] = np.array(out['graph'])
    out['batch'] = np.array(out['batch']) if out['batch'] else None
    out['continuous'] = continuous_response(p, freqs)
    return out


def bandwidth(freqs, H, dc_gain: float) -> float:
    """-3 dB roll-off (Hz) of a sampled response, read as the seed reads its Bode plots
    (:func:`gmrt_analysis.freqresp.rolloff_bandwidth`: a notch below it does not end the band)."""
    from gmrt_analysis.freqresp import rolloff_bandwidth
    return rolloff_bandwidth(np.asarray(freqs, float), np.abs(np.asarray(H)), dc_gain)
