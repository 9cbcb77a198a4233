"""Cases: what to conceal, which test to run, how the DAQ records it. All JSON-able.

    rng = np.random.default_rng(3)
    case = draw_case(rng, 'single', 'current_saturation', 'foldback')
    cases = draw_bench(110, seed=0)        # 70 % single, 10 % null, 10 % two effects, 10 % out of library

A case's test is drawn among the tests that show its effects (a current limit is
tested with steps to near full current, a coarse DAC in a position-loop test, ...),
with random magnitudes and a duration of 30-60 s.
"""
from __future__ import annotations

import dataclasses
import json
import math

import numpy as np

from .effects import ALL_TESTS, BIG_CURRENT_TESTS, FAMILIES, FORMS, OUT_OF_LIBRARY, POSITION_TESTS
from .effects import form as get_form

__all__ = ['Case', 'draw_case', 'draw_bench', 'draw_test', 'draw_daq', 'CATEGORIES', 'BENCH_MIX', 'TEST_KIND']

CATEGORIES = ('single', 'none', 'two', 'out_of_library')
#: the bench's mix (shares of N cases)
BENCH_MIX = {'single': 0.7, 'none': 0.1, 'two': 0.1, 'out_of_library': 0.1}
#: the doctor's test kind of each truth test
TEST_KIND = {'velocity_step': 'velocity_step', 'log_sweep': 'log_sweep', 'prbs': 'prbs', 'staircase': 'composite',
             'composite': 'composite', 'position_step': 'position_step', 'position_ramp': 'position_ramp',
             'tracking_gusts': 'position_ramp'}
SIDEREAL = 15.0 / 3600.0 * math.pi / 180.0
ARCSEC = math.pi / 180.0 / 3600.0


@dataclasses.dataclass
class Case:
    """One bench case. ``effects``: [{family, form, params, description}]; ``test``: the truth test
    (kind, duration, signal / reference specs, wind, initial condition); ``daq``: the recording
    chain; ``seed``: the case's own seed (noise and anything drawn later)."""

    category: str
    effects: list
    test: dict
    daq: dict
    seed: int

    def to_json(self) -> str:
        return json.dumps(dataclasses.asdict(self), sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> 'Case':
        return cls(**json.loads(text))


def _u(rng, lo, hi):
    return float(rng.uniform(lo, hi))


def _sign(rng):
    return float(rng.choice([-1.0, 1.0]))


def draw_test(rng: np.random.Generator, kind: str, big_current: bool = False) -> dict:
    """A randomised test of `kind` (see effects.ALL_TESTS); `big_current`: steps to near full current."""
    t = {'kind': kind, 'initial': 'rest', 'theta0': _u(rng, -1.0, 1.0), 'rate': 0.0, 'signal': None,
         'reference': None, 'wind': None, 'give_spec': bool(rng.random() < 0.3)}
    if kind == 'velocity_step':
        dur = _u(rng, 30.0, 60.0)
        a = _sign(rng) * (_u(rng, 3.0, 4.5) if big_current else _u(rng, 0.5, 4.0))
        t0 = _u(rng, 0.5, 2.0)
        rise = _u(rng, 0.0, 0.1) if big_current else (_u(rng, 0.05, 0.25) if rng.random() < 0.3 else 0.0)
        parts = [{'kind': 'step', 'amplitude': a, 't0': t0, 'rise': rise}]
        if rng.random() < 0.5:
            parts.append({'kind': 'step', 'amplitude': -a, 't0': t0 + dur * _u(rng, 0.35, 0.6), 'rise': rise})
        t['signal'] = parts[0] if len(parts) == 1 else {'kind': 'sum', 'parts': parts}
    elif kind == 'log_sweep':
        dur = _u(rng, 40.0, 60.0)
        t0 = _u(rng, 1.0, 3.0)
        t['signal'] = {'kind': 'log_sweep', 'amplitude': _u(rng, 0.3, 1.0), 'f0': _u(rng, 0.1, 0.3),
                       'fT': _u(rng, 10.0, 30.0), 'T': dur - t0 - _u(rng, 0.5, 2.0), 't0': t0}
    elif kind == 'prbs':
        dur = _u(rng, 30.0, 60.0)
        t['signal'] = {'kind': 'prbs', 'amplitude': _u(rng, 1.5, 3.0) if big_current else _u(rng, 0.3, 1.5),
                       'bit_time': _u(rng, 0.05, 0.3), 't0': _u(rng, 0.5, 2.0), 'seed': int(rng.integers(1 << 30))}
    elif kind == 'staircase':
        dur = _u(rng, 30.0, 60.0)
        n = int(rng.integers(4, 9))
        levels = list(np.round(rng.uniform(-4.0, 4.0, n), 3))
        if big_current:        # one big step: to +-3.5-4.5 V from the other side of zero
            k = int(rng.integers(1, n))
            s = _sign(rng)
            levels[k] = s * _u(rng, 3.5, 4.5)
            levels[k - 1] = -s * _u(rng, 0.5, 2.0)
        t0 = _u(rng, 0.5, 2.0)
        t['signal'] = {'kind': 'staircase', 'levels': [float(v) for v in levels], 't0': t0,
                       'dwell': (dur - t0 - 1.0) / n, 'rise': 0.0 if rng.random() < 0.5 else _u(rng, 0.1, 0.5)}
    elif kind == 'composite':
        dur = _u(rng, 50.0, 60.0)
        a = _u(rng, 3.2, 4.0)
        t1 = _u(rng, 0.7, 1.3)
        gap = _u(rng, 2.5, 3.5)
        r1, r2 = _u(rng, 0.15, 0.3), _u(rng, 0.3, 0.5)
        sweep_t0 = t1 + 2 * gap + 2.0
        sweep_T = _u(rng, 25.0, 32.0)
        sine_t0 = sweep_t0 + sweep_T + 1.0
        t['signal'] = {'kind': 'sum', 'parts': [
            {'kind': 'step', 'amplitude': a, 'rise': r1, 't0': t1},
            {'kind': 'step', 'amplitude': -2 * a, 'rise': r2, 't0': t1 + gap},
            {'kind': 'step', 'amplitude': a, 'rise': r1, 't0': t1 + 2 * gap},
            {'kind': 'log_sweep', 'amplitude': _u(rng, 0.3, 0.7), 'f0': 0.2, 'fT': _u(rng, 15.0, 25.0),
             'T': sweep_T, 't0': sweep_t0},
            {'kind': 'sine', 'amplitude': _u(rng, 0.15, 0.4), 'frequency': _u(rng, 0.05, 0.2), 't0': sine_t0}]}
    elif kind == 'position_step':
        dur = _u(rng, 40.0, 60.0)
        amp = _sign(rng) * (_u(rng, 0.6, 2.0) if big_current else _u(rng, 0.1, 2.0))
        t['reference'] = {'kind': 'pos_step', 'start': t['theta0'], 'amplitude': math.radians(amp),
                          't0': _u(rng, 0.5, 2.0)}
    elif kind in ('position_ramp', 'tracking_gusts'):
        dur = _u(rng, 30.0, 60.0)
        rate = _sign(rng) * (_u(rng, 5.0, 60.0) if kind == 'position_ramp' else _u(rng, 10.0, 20.0)) * ARCSEC
        t.update(initial='tracking', rate=rate)
        t['reference'] = {'kind': 'ramp', 'start': t['theta0'], 'rate': rate, 't0': 0.0}
        if kind == 'tracking_gusts':
            t['wind'] = {'mean_speed': _u(rng, 5.0, 12.0), 'turbulence': _u(rng, 0.1, 0.2),
                         'k_w': _u(rng, 600.0, 1500.0), 'seed': int(rng.integers(1 << 30)), 'recorded': True}
    else:
        raise ValueError(f'unknown test {kind!r}; tests: {", ".join(ALL_TESTS)}')
    t['duration'] = float(round(dur, 1))
    return t


def draw_daq(rng: np.random.Generator, loop: str) -> dict:
    """A DAQ: rate 200-1000 Hz, noise around the nominal levels, mains pick-up, channel skew,
    sample convention, a test-input time offset, cmd A possibly logged slower."""
    from .daq import CHANNELS, NOMINAL_NOISE
    rate = float(rng.choice([200.0, 250.0, 400.0, 500.0, 1000.0]))
    noise = {ch: NOMINAL_NOISE[ch] * float(math.exp(rng.uniform(math.log(0.5), math.log(2.0)))) for ch in CHANNELS}
    mains = {ch: [noise[ch] * _u(rng, 0.0, 1.5), _u(rng, 0.0, 2 * math.pi)] for ch in CHANNELS}
    order = [str(c) for c in rng.permutation(CHANNELS)]
    spacing = _u(rng, 0.02, 0.25) / rate
    skew = {ch: order.index(ch) * spacing for ch in CHANNELS}
    decs = [d for d in (1, 1, 2, 5) if rate / d >= 100.0]
    return {'rate': rate, 'convention': 'instantaneous' if rng.random() < 0.6 else 'averaged',
            'noise': noise, 'mains': mains, 'skew': skew, 'scan_order': order,
            'test_offset': _u(rng, -2e-3, 2e-3) if loop == 'velocity' else 0.0,
            'vcmd_decimation': int(rng.choice(decs)), 'gain': {}, 'offset': {},
            'seed': int(rng.integers(1 << 30))}


def _effect(rng, family: str, name: str) -> dict:
    f = get_form(family, name)
    prm = f.draw(rng)
    return {'family': family, 'form': name, 'params': prm, 'description': f.describe(prm)}


def draw_case(rng: np.random.Generator, category: str, family: str | None = None, form: str | None = None) -> Case:
    """One case of `category` ('single', 'none', 'two', 'out_of_library').

    `family` / `form` pick the effect of a single case (a random form of the family when
    `form` is None); for 'out_of_library' the family is out_of_library and `form` picks it.
    """
    if category not in CATEGORIES:
        raise ValueError(f'unknown category {category!r}; expected one of {", ".join(CATEGORIES)}')
    effects = []
    if category == 'single':
        if form and not family:
            raise ValueError(f'draw_case: form {form!r} needs its family (form names repeat across families)')
        fam = family or str(rng.choice(FAMILIES))
        if fam not in FAMILIES:
            raise ValueError(f'unknown family {fam!r}; families: {", ".join(FAMILIES)}')
        effects.append(_effect(rng, fam, form or str(rng.choice(FORMS[fam]))))
    elif category == 'out_of_library':
        effects.append(_effect(rng, OUT_OF_LIBRARY, form or str(rng.choice(FORMS[OUT_OF_LIBRARY]))))
    elif category == 'two':
        for _ in range(100):
            fams = [str(f) for f in rng.choice(FAMILIES, 2, replace=False)]
            picks = [(f, str(rng.choice(FORMS[f]))) for f in fams]
            common = set(get_form(*picks[0]).tests) & set(get_form(*picks[1]).tests)
            if common:
                break
        effects = [_effect(rng, f, n) for f, n in picks]
    tests = set(ALL_TESTS)
    for e in effects:
        tests &= set(get_form(e['family'], e['form']).tests)
    kind = str(rng.choice(sorted(tests)))
    big = any(set(get_form(e['family'], e['form']).tests) <= set(BIG_CURRENT_TESTS) for e in effects)
    test = draw_test(rng, kind, big_current=big)
    daq = draw_daq(rng, 'position' if kind in POSITION_TESTS else 'velocity')
    return Case(category=category, effects=effects, test=test, daq=daq, seed=int(rng.integers(1 << 30)))


def draw_bench(n: int, seed: int, mix: dict | None = None) -> list[Case]:
    """N cases in a fixed mix (default :data:`BENCH_MIX`), the single effects stratified over
    family x form, the out-of-library ones over their forms, in a seeded random order."""
    mix = BENCH_MIX if mix is None else mix
    rng = np.random.default_rng(seed)
    counts = {k: int(math.floor(n * v)) for k, v in mix.items()}
    rest = n - sum(counts.values())
    for k in sorted(mix, key=lambda k: -(n * mix[k] - counts[k]))[:rest]:
        counts[k] += 1
    pairs = [(f, name) for f in FAMILIES for name in FORMS[f]]
    cases = []
    order = [pairs[i] for i in rng.permutation(len(pairs))]
    for i in range(counts.get('single', 0)):
        if i and i % len(pairs) == 0:
            order = [pairs[j] for j in rng.permutation(len(pairs))]
        f, name = order[i % len(pairs)]
        cases.append(draw_case(rng, 'single', f, name))
    ool = list(FORMS[OUT_OF_LIBRARY])
    for i in range(counts.get('out_of_library', 0)):
        cases.append(draw_case(rng, 'out_of_library', form=ool[i % len(ool)]))
    for cat in ('none', 'two'):
        for _ in range(counts.get(cat, 0)):
            cases.append(draw_case(rng, cat))
    return [cases[i] for i in rng.permutation(len(cases))]
