"""Scenario files of the node graph (config/scenarios/*.yaml), ROS-free.

A scenario says what drives one run of the graph: the parameter set, the
duration, the initial condition, the controller (and scheduled swaps), the
pointing reference, the velocity-loop test input, the wind, and the graph's
rates and mode. `gmrt up`, the in-process runner and `gmrt replay` read the
same file; a bag stores it (custom data ``scenario``), so a bag alone says
how it was made. Every key::

    name: sidereal_wind            # identifier
    description: ...               # free text
    params: ../azimuth.yaml        # axis parameter file, relative to this file (or absolute)
    overrides: {}                  # {dotted key: value} applied to the parameter set
    duration: 300.0                # s of sim time
    initial: tracking              # rest | tracking (steady motion of the reference's rate)
    theta0: 0.0                    # rad, axis angle at rest (initial: rest)
    controller: position_loop      # position_loop | lqg | none (DAC held at 0 V)
    switches: []                   # [{t: 120.0, controller: lqg}, ...] scheduled swaps (s of sim time)
    reference: {kind: ramp, rate: 7.27220521664e-05}   # gmrt_position_loop.commands.from_spec
    test_input: {kind: zero}       # signal at the velocity-loop test input (V)
    wind: null                     # or {mean_speed: m/s, turbulence: 1, torque_coefficient: N m/(m/s)^2, seed: int}
    graph:                         # rates and mode (all optional, these are the defaults)
      mode: lockstep               # lockstep | realtime
      exchange_rate: 200.0         # Hz, plant <-> drive (measured choice: docs/node_graph.md)
      state_rate: 100.0            # Hz, plant/state and drive/state
      wind_rate: 20.0              # Hz
      clock_rate: 100.0            # Hz, /clock
      tacho_mode: linear           # hold | linear: the tacho over an exchange interval
      current_limit: 80.0          # A, the plant's hardware current limit
      input_timeout: 5.0           # s: an input silent this long (wall clock in lockstep, sim time in real time), or no valid demand of the controller this long (sim time) -> safe stop
      pace: 1.0                    # lockstep: at most this many sim s per wall s (1: real time, as Gazebo; 0: as fast as it goes)
      nodes: [plant, drive, position_loop, lqg, command_source, wind]
      controllers: [position_loop, lqg]   # demand topics the drive listens to (<name>/demand); add the
                                   # name of an outside controller here (it ticks at position_loop.T)
"""
from __future__ import annotations

import copy
import dataclasses
import math
from pathlib import Path
from typing import Any

from gmrt_common import yamlio
from gmrt_common.errors import InputError
from gmrt_common.axis_params import AxisParams
from gmrt_common.params import ParamError, load_params, replace, suggest
from gmrt_position_loop.commands import from_spec

__all__ = ['GraphSettings', 'GraphScenario', 'load_scenario', 'scenario_from_dict', 'ALL_NODES',
           'ScenarioError']

ALL_NODES = ('plant', 'drive', 'position_loop', 'lqg', 'command_source', 'wind')


#: the longest run a scenario may ask for (s of sim time): 11.6 days; a longer one is a typo, not a test
MAX_DURATION = 1e6

#: graph settings that are numbers: (lowest, highest, unit)
_GRAPH_NUMBERS = {'exchange_rate': (1.0, 1e5, 'Hz'), 'state_rate': (0.1, 1e5, 'Hz'), 'wind_rate': (0.1, 1e5, 'Hz'),
                  'clock_rate': (0.1, 1e5, 'Hz'), 'current_limit': (0.1, 1e4, 'A'),
                  'input_timeout': (0.01, 3600.0, 's'), 'pace': (0.0, 1e6, 'sim s per wall s (0: unpaced)')}


class ScenarioError(InputError):
    """A scenario file is wrong; the message names the key and the file."""


@dataclasses.dataclass(frozen=True)
class GraphSettings:
    mode: str = 'lockstep'
    exchange_rate: float = 200.0
    state_rate: float = 100.0
    wind_rate: float = 20.0
    clock_rate: float = 100.0
    tacho_mode: str = 'linear'
    current_limit: float = 80.0
    input_timeout: float = 5.0
    pace: float = 1.0
    nodes: tuple[str, ...] = ALL_NODES
    controllers: tuple[str, ...] = ('position_loop', 'lqg')


@dataclasses.dataclass(frozen=True)
class GraphScenario:
    name: str
    description: str
    params_file: str
    overrides: dict
    params: AxisParams
    duration: float
    initial: str
    theta0: float
    controller: str
    switches: tuple[tuple[float, str], ...]
    reference: dict
    test_input: dict
    wind: dict | None
    graph: GraphSettings
    source: str = '<dict>'

    def to_dict(self) -> dict:
        """The scenario as a plain mapping (parameter file path absolute), e.g. for a bag's custom data."""
        d = {'name': self.name, 'description': self.description, 'params': self.params_file,
             'overrides': dict(self.overrides), 'duration': self.duration, 'initial': self.initial,
             'theta0': self.theta0, 'controller': self.controller,
             'switches': [{'t': t, 'controller': c} for t, c in self.switches],
             'reference': dict(self.reference), 'test_input': dict(self.test_input),
             'wind': None if self.wind is None else dict(self.wind),
             'graph': {**dataclasses.asdict(self.graph), 'nodes': list(self.graph.nodes),
                       'controllers': list(self.graph.controllers)}}
        return d

    def with_(self, **changes) -> 'GraphScenario':
        return dataclasses.replace(self, **changes)

    def with_graph(self, **changes) -> 'GraphScenario':
        return dataclasses.replace(self, graph=dataclasses.replace(self.graph, **changes))

    def has(self, node: str) -> bool:
        return node in self.graph.nodes

    def duration_problem(self) -> str:
        """'' if the duration is a whole number of exchange periods (the plant's grid), else why not."""
        period = round(1e9 / self.graph.exchange_rate)
        n = round(self.duration * 1e9)
        if period > 0 and n % period == 0:
            return ''
        if abs(period - 1e9 / self.graph.exchange_rate) > 1e-6:
            return (f'graph.exchange_rate {self.graph.exchange_rate:g} Hz: its period, {1e3 / self.graph.exchange_rate:.7g} '
                    f'ms, is not a whole number of ns (the graph stamps its messages in ns); use a rate that divides '
                    f'1e9 (e.g. 200, 250, 400, 500 or 1000 Hz)')
        lo = n // period * period / 1e9
        return (f'duration {self.duration:.12g} s is not a whole number of exchange periods '
                f'({period / 1e6:g} ms at graph.exchange_rate {self.graph.exchange_rate:g} Hz); use '
                + (f'{lo:.12g} or ' if lo > 0 else '') + f'{lo + period / 1e9:.12g} s')

    def speed_problem(self, params_source: str | None = None) -> str:
        """'' unless the run starts tracking (initial: tracking) a reference faster than the motor may turn
        (limits.speed_max): the plant would start beyond its own overspeed interlock and the drive's range."""
        if self.initial != 'tracking':
            return ''
        # the rate the steady start is made for (gmrt_sim.graph_runner.initial_conditions): a ramp's,
        # whenever it begins; 0 for any other reference
        rate = float(getattr(from_spec(self.reference), 'rate', 0.0))            # rad/s of the axis
        m, lim = self.params.mechanics, self.params.limits
        w_m = abs(rate) * m.N * m.N_s
        if math.isfinite(w_m) and w_m <= lim.speed_max:
            return ''
        return (f"'reference' ramps at {rate:.4g} rad/s of the axis and initial: tracking starts the motor at that rate, "
                f"{w_m:.4g} rad/s ({w_m * 30 / math.pi:.4g} rpm), above limits.speed_max "
                f"{lim.speed_max:.4g} rad/s of {params_source or self.params_file} (the axis can track at most "
                f"{lim.speed_max / (m.N * m.N_s):.4g} rad/s); lower the rate or start at rest (initial: rest)")

    def start_angle(self) -> float:
        """Axis angle at t = 0 (rad): theta0 at rest, the reference's start when tracking."""
        if self.initial == 'tracking':
            ref = from_spec(self.reference)
            if hasattr(ref, 'start'):
                return float(ref(0.0))
        return float(self.theta0)

    def travel_problem(self, params_source: str | None = None) -> str:
        """'' if the run starts inside the axis travel, else why not (the final limit switch would trip).
        `params_source`: where the parameter set came from (default: the scenario's params file)."""
        lim, th = self.params.limits, self.start_angle()
        if lim.travel_min <= th <= lim.travel_max:
            return ''
        side = 'travel_min' if th < lim.travel_min else 'travel_max'
        return (f'the run starts at {math.degrees(th):.4g} deg, outside the axis travel '
                f'[{math.degrees(lim.travel_min):.4g}, {math.degrees(lim.travel_max):.4g}] deg '
                f'(limits.{side} of {params_source or self.params_file}): the final limit switch trips as soon as the axis moves '
                f'outward')


#: a good scenario, named in the fix of a bad one
EXAMPLE = 'config/scenarios/velocity_step.yaml'


def load_scenario(path: str | Path) -> GraphScenario:
    path = Path(path)
    try:
        doc = yamlio.load_file(path, 'scenario', EXAMPLE)
    except yamlio.YamlFileError as exc:
        raise ScenarioError(str(exc)) from None
    sc = scenario_from_dict(doc, base=path.parent, source=str(path))
    if sc.duration_problem():       # the plant node ends on the exchange grid: a file must say where
        raise ScenarioError(f'{path}: {sc.duration_problem()}')
    return sc


def _unknown(source: str, where: str, extra, known) -> ScenarioError:
    """One line per unknown key with the closest allowed one (as the parameter files do)."""
    items = [f"unknown key '{where}{k}'" + (suggest(str(k), known).replace("'", f"'{where}", 1)
                                            or f"; allowed: {', '.join(sorted(known))}")
             for k in sorted(extra, key=str)]
    return ScenarioError(f'{source}: ' + '; '.join(items))


def scenario_from_dict(doc: Any, base: str | Path = '.', source: str = '<dict>',
                       params: AxisParams | None = None) -> GraphScenario:
    """Validate a scenario mapping. `params`: use this parameter set instead of the file's (replay --against)."""
    if not isinstance(doc, dict):
        raise ScenarioError(f'{source}: expected a mapping of scenario keys (name, params, duration, ...; see '
                            f'{EXAMPLE}), got {type(doc).__name__}')
    if any(isinstance(v, dict) and 'ros__parameters' in v for v in doc.values()):
        raise ScenarioError(f"{source}: a parameter file ('ros__parameters:'), not a scenario; give a scenario "
                            f"(e.g. {EXAMPLE}) whose 'params:' names it")
    doc = copy.deepcopy(doc)
    known = {'name', 'description', 'params', 'overrides', 'duration', 'initial', 'theta0', 'controller',
             'switches', 'reference', 'test_input', 'wind', 'graph'}
    extra = set(doc) - known
    if extra:
        raise _unknown(source, '', extra, known)

    def need(key, kind, default=None):
        if key not in doc:
            if default is None:
                raise ScenarioError(f"{source}: missing key '{key}'")
            return default
        v = doc[key]
        if kind is float:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ScenarioError(f"{source}: key '{key}' must be a finite number, got {v!r}")
            return float(v)
        if not isinstance(v, kind):
            raise ScenarioError(f"{source}: key '{key}' must be a {kind.__name__}, got {v!r}")
        return v

    name = need('name', str)
    pfile = need('params', str)
    ppath = Path(pfile)
    if not ppath.is_absolute():
        ppath = (Path(base) / ppath).resolve()
    overrides = need('overrides', dict, {}) or {}
    try:
        p = params if params is not None else load_params(ppath)
        if overrides:
            p = replace(p, overrides, source=f'{source}: overrides')
    except ParamError as exc:
        raise ScenarioError(str(exc)) from None
    duration = need('duration', float)
    if not 0 < duration <= MAX_DURATION:
        raise ScenarioError(f"{source}: 'duration' must be in (0, {MAX_DURATION:g}] s of sim time, got {duration:g}")
    initial = need('initial', str, 'rest')
    if initial not in ('rest', 'tracking'):
        raise ScenarioError(f"{source}: 'initial' must be rest or tracking, got {initial!r}")
    g = doc.get('graph') or {}
    if not isinstance(g, dict):
        raise ScenarioError(f"{source}: 'graph' must be a mapping")
    ctrls = g.get('controllers', ('position_loop', 'lqg'))
    if not isinstance(ctrls, (list, tuple)):
        raise ScenarioError(f"{source}: graph.controllers must be a list of names, got {ctrls!r}")
    ctrls = tuple(ctrls)
    if not ctrls or len(set(ctrls)) != len(ctrls) or 'none' in ctrls or \
            not all(isinstance(c, str) and c.isidentifier() for c in ctrls):
        raise ScenarioError(f"{source}: graph.controllers must be distinct names (not 'none'), got {list(ctrls)}")
    allowed = ctrls + ('none',)
    controller = need('controller', str, 'position_loop')
    if controller not in allowed:
        raise ScenarioError(f"{source}: 'controller' must be one of {', '.join(allowed)}, got {controller!r}")
    switches = []
    for i, sw in enumerate(need('switches', list, []) or []):
        if not isinstance(sw, dict) or set(sw) != {'t', 'controller'}:
            raise ScenarioError(f"{source}: switches[{i}] must be {{t: seconds, controller: name}}")
        if sw['controller'] not in allowed:
            raise ScenarioError(f"{source}: switches[{i}].controller must be one of {', '.join(allowed)}")
        t_sw = sw['t']
        if isinstance(t_sw, bool) or not isinstance(t_sw, (int, float)) or not 0 <= t_sw < duration:
            raise ScenarioError(f"{source}: switches[{i}].t must be a time in [0, {duration:g}) s, got {t_sw!r}")
        switches.append((float(t_sw), str(sw['controller'])))
    for key in ('reference', 'test_input'):
        spec = doc.get(key) or {'kind': 'zero'}
        try:
            from_spec(spec)
        except ValueError as exc:
            raise ScenarioError(f"{source}: '{key}': {exc}") from None
        doc[key] = spec
    wind = doc.get('wind')
    if wind is not None:
        req = {'mean_speed', 'turbulence', 'torque_coefficient', 'seed'}
        if not isinstance(wind, dict) or set(wind) != req:
            got = sorted(map(str, wind)) if isinstance(wind, dict) else repr(wind)
            raise ScenarioError(f"{source}: 'wind' must have exactly the keys {', '.join(sorted(req))} "
                                f"(or be null), got {got}")
        for key, lo, hi in (('mean_speed', 0.0, 100.0), ('turbulence', 0.0, 10.0),
                            ('torque_coefficient', 0.0, 1e9)):
            v = wind[key]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and lo <= v <= hi):
                raise ScenarioError(f"{source}: wind.{key} must be a number in [{lo:g}, {hi:g}], got {v!r}")
        if isinstance(wind['seed'], bool) or not isinstance(wind['seed'], int) or not 0 <= wind['seed'] < 2**32:
            raise ScenarioError(f"{source}: wind.seed must be an integer in [0, 2**32), got {wind['seed']!r}")
    g = dict(g)
    fields = {f.name: f for f in dataclasses.fields(GraphSettings)}
    bad = set(g) - set(fields)
    if bad:
        raise _unknown(source, 'graph.', bad, fields)
    g['controllers'] = ctrls
    for key, (lo, hi, unit) in _GRAPH_NUMBERS.items():
        if key in g:
            v = g[key]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and lo <= v <= hi):
                raise ScenarioError(f"{source}: graph.{key} must be a number in [{lo:g}, {hi:g}] {unit}, got {v!r}")
            g[key] = float(v)
    for key in ('mode', 'tacho_mode'):
        if key in g and not isinstance(g[key], str):
            raise ScenarioError(f"{source}: graph.{key} must be a string, got {g[key]!r}")
    if 'nodes' in g:
        if not isinstance(g['nodes'], (list, tuple)) or not all(isinstance(n, str) for n in g['nodes']):
            raise ScenarioError(f"{source}: graph.nodes must be a list of node names ({', '.join(ALL_NODES)}), "
                                f"got {g['nodes']!r}")
        g['nodes'] = tuple(g['nodes'])
        unknown = set(g['nodes']) - set(ALL_NODES)
        if unknown:
            raise ScenarioError(f"{source}: graph.nodes: unknown node(s) {', '.join(sorted(unknown))}")
    settings = GraphSettings(**g)
    if settings.mode not in ('lockstep', 'realtime'):
        raise ScenarioError(f"{source}: graph.mode must be lockstep or realtime, got {settings.mode!r}")
    if settings.tacho_mode not in ('hold', 'linear'):
        raise ScenarioError(f"{source}: graph.tacho_mode must be hold or linear")
    try:
        pace = float(settings.pace)
    except (TypeError, ValueError):
        pace = math.nan
    if not (math.isfinite(pace) and pace >= 0):
        raise ScenarioError(f"{source}: graph.pace must be a finite number >= 0 (sim s per wall s; 0: as fast "
                            f"as it goes), got {settings.pace!r}")
    if wind is not None and 'wind' not in settings.nodes:
        raise ScenarioError(f"{source}: 'wind' is set but graph.nodes has no wind node")
    sc = GraphScenario(name=name, description=str(doc.get('description', '')), params_file=str(ppath),
                         overrides=dict(overrides), params=p, duration=duration, initial=initial,
                         theta0=need('theta0', float, 0.0) if 'theta0' in doc else 0.0,
                         controller=controller, switches=tuple(switches), reference=dict(doc['reference']),
                         test_input=dict(doc['test_input']), wind=None if wind is None else dict(wind),
                         graph=settings, source=source)
    problem = sc.travel_problem()
    if problem and params is None:
        raise ScenarioError(f'{source}: {problem}; start inside it (theta0, or the reference\'s start)')
    problem = sc.speed_problem()
    if problem and params is None:        # a bag's scenario replayed --against another set: that run's matter
        raise ScenarioError(f'{source}: {problem}')
    return sc
