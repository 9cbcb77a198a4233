"""The wind study as sweeps: which runs, with which seeds, in which folders.

Three parts, all on the engine of gmrt_sweep:

* ``runs/`` (gmrt_study.runs:run_case): the nominal antenna (the --config file) under three
  conditions, every controller x speed x gust seed: the main wind model tracking at sidereal
  rate, the main model at the fastest tracking rate, the other wind model at sidereal rate;
  and every fleet antenna x controller x speed x the first `fleet_seeds` gust seeds under the
  main condition.
* ``margins/`` (gmrt_study.linear:run_margins): each antenna x controller, linear.
* ``frequency/`` (gmrt_study.frequency:run_frequency): each controller on the nominal antenna.

Common random numbers: gust seed g of every run is SeedSequence(seed, spawn_key=(1, g)), the
same for every controller, antenna, condition and speed, so controllers and antennas are
compared in the same gusts (the noise of the gust draw cancels in ratios). A run at 0 km/h has
no randomness and is run once per antenna, controller and condition.
"""
from __future__ import annotations

import dataclasses
import math

from gmrt_common.params import load_params
from gmrt_study.fleet import Antenna, antenna_values
from gmrt_study.frequency import FASTEST_RATE, SIDEREAL_RATE
from gmrt_study.gusts import GustModel
from gmrt_study.linear import CONTROLLERS
from gmrt_sweep import Case, Sweep

__all__ = ['Settings', 'Condition', 'conditions', 'run_cases', 'margin_cases', 'frequency_cases', 'sweeps',
           'NOMINAL', 'GUST_STREAM', 'FLEET_STREAM', 'TRACKING_RATES']

NOMINAL = 'nominal'
GUST_STREAM = 1          # spawn_key (1, g): gust seed g
FLEET_STREAM = 2         # spawn_key (2,): the fleet draw
FREQ_STREAM = 3
TRACKING_RATES = {'sidereal': SIDEREAL_RATE, 'fastest': FASTEST_RATE}


@dataclasses.dataclass(frozen=True)
class Condition:
    """A wind model and a tracking rate for the nominal antenna."""

    name: str
    wind: str
    tracking: str


@dataclasses.dataclass(frozen=True)
class Settings:
    """Everything that fixes the study's results (the sweeps' fingerprints follow from it)."""

    config: str
    speeds: tuple[float, ...]
    seeds: int
    fleet: tuple[Antenna, ...]
    fleet_source: str
    fleet_seeds: int
    models: tuple[GustModel, ...]            # main first
    duration_s: float = 300.0
    warmup_s: float = 30.0
    fleet_duration_s: float = 150.0
    h_s: float = 0.005
    wind_dt_s: float = 0.05
    design: str = 'nominal'
    seed: int = 0
    controllers: tuple[str, ...] = CONTROLLERS
    spectrum_speed_kmh: float = 20.0
    spectrum_duration_s: float = 1830.0
    tf_period_s: float = 400.0
    tf_settle_s: float = 400.0
    tf_periods: int = 3
    tf_error_arcsec: float = 5.0
    tf_line_torque_Nm: float = 30.0e3

    @property
    def main(self) -> GustModel:
        return self.models[0]

    def model(self, name: str) -> GustModel:
        return next(m for m in self.models if m.name == name)


def conditions(st: Settings) -> list[Condition]:
    """The nominal antenna's conditions: main wind at sidereal (the reference), at the fastest rate,
    and each other wind model at sidereal."""
    out = [Condition('main', st.main.name, 'sidereal'), Condition('fastest', st.main.name, 'fastest')]
    out += [Condition(f'wind:{m.name}', m.name, 'sidereal') for m in st.models[1:]]
    return out


def _antenna_fields(name: str, config: str, values) -> dict:
    return {'antenna': name, 'config': config, **dict(values)}


def _nominal_fields(st: Settings) -> dict:
    return _antenna_fields(NOMINAL, st.config, antenna_values(load_params(st.config)))


def _base(st: Settings, ant: dict, controller: str, cond: Condition, duration: float | None = None) -> dict:
    m = st.model(cond.wind)
    return {**ant, 'design': st.design, 'design_config': st.config, 'controller': controller,
            'tracking': cond.tracking, 'rate_arcsec_s': TRACKING_RATES[cond.tracking],
            'wind_model': m.name, 'turbulence': m.turbulence, 'length_m': m.length,
            'torque_coefficient': m.torque_coefficient, 'duration_s': duration or st.duration_s,
            'warmup_s': st.warmup_s,
            'h_s': st.h_s, 'wind_dt_s': st.wind_dt_s}


def _cost(duration: float, controller: str) -> float:
    return duration * (1.0 if controller == 'classical' else 1.6)


def run_cases(st: Settings) -> list[Case]:
    """The nominal antenna's curves (every condition, all seeds, `duration_s`), then the fleet: the
    nominal again and every fleet antenna, main condition, the first `fleet_seeds` seeds,
    `fleet_duration_s` (the nominal in the same gusts and duration is what the antennas are
    compared with)."""
    cases = []
    nominal = _nominal_fields(st)
    members = [('curve', nominal, conditions(st), st.seeds, st.duration_s)]
    main = conditions(st)[:1]
    if st.fleet:
        members.append(('fleet', nominal, main, st.fleet_seeds, st.fleet_duration_s))
    members += [('fleet', _antenna_fields(a.name, a.config, a.values), main, st.fleet_seeds, st.fleet_duration_s)
                for a in st.fleet]
    for part, ant, conds, n_seeds, dur in members:
        for cond in conds:
            for c in st.controllers:
                base = _base(st, ant, c, cond, dur)
                for v in st.speeds:
                    for g in (range(n_seeds) if v > 0 else range(1)):
                        spec = dict(base, part=part, condition=cond.name, speed_kmh=float(v), gust=g)
                        key = f'{part}/{ant["antenna"]}/{cond.name}/{c}/{v:g}/{g}'
                        cases.append(Case(key, spec, seed_key=(GUST_STREAM, g),
                                          group=f'{part}/{ant["antenna"]}/{c}', cost=_cost(dur, c)))
    return cases


def margin_cases(st: Settings) -> list[Case]:
    cases = []
    speeds = ','.join(f'{v:g}' for v in st.speeds)
    ants = [_nominal_fields(st)] + [_antenna_fields(a.name, a.config, a.values) for a in st.fleet]
    for ant in ants:
        for c in st.controllers:
            spec = dict(_base(st, ant, c, conditions(st)[0]), speeds_kmh=speeds)
            cases.append(Case(f'{ant["antenna"]}/{c}', spec, seed_key=(0,), group=ant['antenna'], cost=1.0))
    return cases


def frequency_cases(st: Settings) -> list[Case]:
    cases = []
    ant = _nominal_fields(st)
    for c in st.controllers:
        spec = dict(_base(st, ant, c, conditions(st)[0]), speed_kmh=st.spectrum_speed_kmh,
                    spectrum_speed_kmh=st.spectrum_speed_kmh, spectrum_duration_s=st.spectrum_duration_s,
                    tf_period_s=st.tf_period_s, tf_settle_s=st.tf_settle_s, tf_periods=st.tf_periods,
                    tf_error_arcsec=st.tf_error_arcsec, tf_line_torque_Nm=st.tf_line_torque_Nm)
        cases.append(Case(f'{NOMINAL}/{c}', spec, seed_key=(FREQ_STREAM,), group=c,
                          cost=st.spectrum_duration_s + 2 * (st.tf_settle_s + st.tf_periods * st.tf_period_s)))
    return cases


def sweeps(st: Settings) -> dict[str, Sweep]:
    """The study's sweeps by folder name."""
    return {'runs': Sweep('wind study runs', 'gmrt_study.runs:run_case', run_cases(st), st.seed),
            'margins': Sweep('wind study margins', 'gmrt_study.linear:run_margins', margin_cases(st), st.seed),
            'frequency': Sweep('wind study frequency view', 'gmrt_study.frequency:run_frequency',
                               frequency_cases(st), st.seed)}


def n_runs(st: Settings) -> int:
    return len(run_cases(st))


def simulated_seconds(st: Settings) -> float:
    return sum(c.spec['duration_s'] for c in run_cases(st)) + len(st.controllers) * (
        st.spectrum_duration_s + 2 * (st.tf_settle_s + st.tf_periods * st.tf_period_s))


def check_speeds(speeds) -> tuple[float, ...]:
    out = tuple(float(v) for v in speeds)
    if not out:
        raise ValueError('no speeds')
    for v in out:
        if not math.isfinite(v) or v < 0:
            raise ValueError(f'speed {v!r} km/h: give mean wind speeds >= 0')
    return out

