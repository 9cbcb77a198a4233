"""What a bag says about a run, checked: the run's scenario, the open-loop inputs it needs, its safety events.

`gmrt replay` and `gmrt compare` read bags someone else made, possibly cut off,
edited, or recorded beside a hostile publisher. Everything here turns what is
wrong with a bag into one line naming the topic, field and time:

* :func:`bag_scenario`: the scenario and parameter set stored in the custom data;
* :func:`missing_inputs`: the topics replay drives the model with that the bag lacks;
* :func:`recorded_inputs`: the reference, test-input chunks, wind samples and
  controller swaps, keeping only messages the graph would accept (finite values,
  the right length, stamps on the grid) and the first of several with one stamp;
  what was skipped is counted with its first reason;
* :func:`safety_lines`: interlock trips and limit hits of a run (plant/state).
"""
from __future__ import annotations

import math

import numpy as np

from gmrt_common import yamlio

__all__ = ['bag_scenario', 'needed_inputs', 'missing_inputs', 'recorded_inputs', 'Skipped', 'safety_lines',
           'has_trip']


def bag_scenario(bag_path, custom: dict, against: str | None = None):
    """(scenario, scenario dict) of a gmrt up bag, with the bag's own parameter set or `against`'s.

    Raises BagError (bag not from gmrt up, unreadable custom data) or ScenarioError / ParamError
    (the --against file).
    """
    from gmrt_bringup.bag import BagError
    from gmrt_common.params import ParamError, load_params, params_from_flat
    from gmrt_sim.graph_scenario import ScenarioError, scenario_from_dict
    missing = [k for k in ('scenario', 'params') if k not in custom]
    if missing:
        raise BagError(f'{bag_path}: not recorded by `gmrt up --record` (its metadata has no {" or ".join(missing)} '
                       f'custom data); replay needs the scenario and parameter set the run was made with')
    try:
        sdict = yamlio.safe_load(custom['scenario'])
        flat = yamlio.safe_load(custom['params'])
        status = yamlio.safe_load(custom.get('status', '{}')) or {}
    except Exception as exc:   # noqa: BLE001 - yaml errors of an edited bag
        raise BagError(f'{bag_path}: its custom data is not valid YAML ({str(exc).splitlines()[0]})') from None
    if not isinstance(sdict, dict) or not isinstance(flat, dict):
        raise BagError(f'{bag_path}: its custom data scenario / params are not mappings')
    try:
        params = load_params(against) if against else params_from_flat(flat, source=f'{bag_path} custom data params')
    except ParamError as exc:
        raise (exc if against else BagError(str(exc))) from None
    sdict = dict(sdict)
    sdict['overrides'] = {} if not against else sdict.get('overrides', {})
    sim_time = status.get('sim_time') if isinstance(status, dict) else None
    if isinstance(sim_time, (int, float)) and 0 < sim_time < sdict.get('duration', math.inf):
        sdict['duration'] = float(sim_time)    # the recording was interrupted: replay what it has
    try:
        sc = scenario_from_dict(sdict, source=f'{bag_path} scenario', params=params)
    except ScenarioError as exc:
        raise BagError(str(exc)) from None
    return sc, sdict


def needed_inputs(sc) -> list[str]:
    """The topics replay drives the model with, for this scenario."""
    need = []
    if sc.has('command_source'):
        need += ['command/reference', 'command/test_input']
    if sc.wind is not None:
        need.append('wind/torque')
    if sc.has('drive'):
        need.append('drive/applied_demand')
    return need


def missing_inputs(sc, bag: dict) -> list[str]:
    return [t for t in needed_inputs(sc) if t not in bag or not len(bag[t].get('t', ()))]


class Skipped:
    """Recorded messages left out of a replay: count and first reason per topic."""

    def __init__(self):
        self.by_topic: dict[str, list] = {}

    def add(self, topic: str, t: float, why: str) -> None:
        entry = self.by_topic.setdefault(topic, [0, t, why])
        entry[0] += 1

    def lines(self) -> list[str]:
        return [f'{topic}: {n} recorded message(s) left out (first at t = {t:.4f} s: {why})'
                for topic, (n, t, why) in self.by_topic.items()]


def _finite(v) -> bool:
    try:
        return bool(np.all(np.isfinite(np.asarray(v, dtype=float))))
    except (TypeError, ValueError):
        return False


def recorded_inputs(bag: dict, rates, skipped: Skipped | None = None) -> dict:
    """Open-loop inputs and controller swaps of a bag, in the runner's `inputs` form.

    Only what the graph would have used: a stamp on its grid, finite values, a
    test-input chunk of one tick's length; of several messages with one stamp the
    first (the others are counted in `skipped`, with the first reason and time).
    """
    skipped = skipped if skipped is not None else Skipped()
    out: dict = {}

    def take(topic: str, key_of, value_of, check) -> dict | None:
        d = bag.get(topic)
        if d is None:
            return None
        got: dict = {}
        for i, t in enumerate(d['t']):
            t_ns = int(round(float(t) * 1e9))
            why = check(d, i, t_ns)
            if why:
                skipped.add(topic, float(t), why)
                continue
            key = key_of(d, i, t_ns)
            if key in got:
                skipped.add(topic, float(t), 'a second message with the same stamp (the first one is used)')
                continue
            got[key] = value_of(d, i)
        return got

    def on_tick(what):
        def check(d, i, t_ns):
            if t_ns % rates.tick:
                return f'stamp not on the {rates.tick / 1e6:g} ms tick grid'
            return '' if _finite(d[what][i]) else f'{what} not finite ({d[what][i]!r})'
        return check

    def chunk_check(d, i, t_ns):
        why = on_tick('samples')(d, i, t_ns)
        n = np.size(d['samples'][i])
        return why or ('' if n == rates.steps_per_tick else f'{n} samples, one tick holds {rates.steps_per_tick}')

    def wind_check(d, i, t_ns):
        if not _finite(d['torque'][i]):
            return f'torque not finite ({d["torque"][i]!r})'
        idx = int(d['index'][i])
        return '' if idx * rates.wind == t_ns else f'index {idx} does not match its stamp'

    ref = take('command/reference', lambda d, i, t: t, lambda d, i: float(d['position'][i]), on_tick('position'))
    if ref is not None:
        out['reference'] = ref
    ti = take('command/test_input', lambda d, i, t: t, lambda d, i: np.asarray(d['samples'][i], float), chunk_check)
    if ti is not None:
        out['test_input'] = ti
    w = take('wind/torque', lambda d, i, t: int(d['index'][i]), lambda d, i: float(d['torque'][i]), wind_check)
    if w is not None:
        out['wind'] = w

    def applied_check(d, i, t_ns):
        c = d['controller'][i]
        if not isinstance(c, str) or not (c.isidentifier() or c == 'safe_stop'):
            return f'controller {c!r} is not a name'
        return on_tick('demand')(d, i, t_ns)

    ad = take('drive/applied_demand', lambda d, i, t: t, lambda d, i: str(d['controller'][i]), applied_check)
    if ad:
        sw, stops, items = [], {}, sorted(ad.items())
        prev = items[0][1]
        for t_ns, c in items:
            if c == 'safe_stop' and prev != 'safe_stop':
                stops[t_ns] = 'stop'        # the drive's safe stop (a wall-clock decision) re-entered by tick
            elif c != 'safe_stop' and prev == 'safe_stop':
                stops[t_ns] = 'reset'
            if c != prev and c != 'safe_stop':
                sw.append((t_ns / 1e9, c))
            prev = c
        out['switches'] = tuple(sw)
        out['safe_stops'] = stops
        first = next((c for _, c in items if c != 'safe_stop'), None)
        out['initial_controller'] = items[0][1] if items[0][1] != 'safe_stop' else first

    # every controller's recorded demand (an outside controller's too): replay feeds those it cannot run
    # open-loop; only demands the drive would accept (on the grid, finite, its own controller field)
    demands = {}
    for topic in sorted(t for t in bag if t.endswith('/demand') and 'demand' in bag[t]):
        name = topic.rsplit('/', 1)[0]

        def demand_check(d, i, t_ns, name=name):
            c = d['controller'][i] if 'controller' in d else name
            if c != name:
                return f'controller field {c!r} on {name}/demand'
            return on_tick('demand')(d, i, t_ns)

        demands[name] = take(topic, lambda d, i, t: t, lambda d, i: float(d['demand'][i]), demand_check)
    out['demands'] = demands
    return out


def safety_lines(run: dict, label: str) -> list[str]:
    """'label: final limit LOW tripped ... at t = 1.310 s ...' per interlock bit the run shows.

    Latched trips are read off plant/state; the bits of one exchange interval (a current-limit hit, an
    input fault) off plant/measurement too, where every interval is (plant/state at 100 Hz shows only
    every second one: an 80 A hit of one interval fell between its samples). Measurements sharing a
    stamp with another (a second publisher on the topic) are not read."""
    from gmrt_plant.interlocks import LATCHED, interlock_events
    ev = {}
    st = run.get('plant/state')
    if st is not None and 'interlock' in st:
        ev = {e.bit: e for e in interlock_events(st['t'], _bits(st['interlock']), st.get('theta_c'))}
    me = run.get('plant/measurement')
    if me is not None and 'interlock' in me and len(me['t']):
        t = np.asarray(me['t'], float)
        ns = np.round(t * 1e9).astype(np.int64)
        _, inv, cnt = np.unique(ns, return_inverse=True, return_counts=True)
        alone = cnt[inv] == 1
        if 'step' in me and ns.size > 1:      # and stamped on the plant's own grid (step x exchange period)
            try:
                step = np.asarray(me['step'], dtype=np.int64)
                gaps = np.diff(np.unique(ns))
                period = int(np.median(gaps)) if gaps.size else 0
                if period > 0:
                    alone &= ns == step * period
            except (TypeError, ValueError, OverflowError):
                pass
        bits = _bits(me['interlock'])
        ang = me.get('encoder_angle')
        ang = None if ang is None else _floats(ang)
        for e in interlock_events(t[alone], bits[alone], None if ang is None else ang[alone]):
            if not e.bit & LATCHED and (e.bit not in ev or e.t < ev[e.bit].t):
                ev[e.bit] = e
    return [f'{label}: {ev[b].text()}' for b in sorted(ev, key=lambda b: (ev[b].t, b))]


def _bits(a) -> np.ndarray:
    """An interlock column as integers (a malformed row reads 0)."""
    try:
        return np.asarray(a, dtype=np.int64).ravel()
    except (TypeError, ValueError, OverflowError):
        out = []
        for x in a:
            try:
                out.append(int(x))
            except (TypeError, ValueError, OverflowError):
                out.append(0)
        return np.asarray(out, dtype=np.int64)


def _floats(a) -> np.ndarray | None:
    try:
        return np.asarray(a, dtype=float).ravel()
    except (TypeError, ValueError):
        return None


def has_trip(run: dict) -> bool:
    from gmrt_plant.interlocks import LATCHED
    st = run.get('plant/state')
    return st is not None and 'interlock' in st and bool(np.any(np.asarray(st['interlock'], np.int64) & LATCHED))
