"""The graph's nodes started in-process (one rclpy executor): topics and rates in sim time, parameter
refusal, the controller swap and its transient, bad input and silence, and graph == in-process runner."""
import math
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rcl_interfaces.msg import Parameter as PMsg, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rosgraph_msgs.msg import Clock

from gmrt_bringup.bag import MSG_TYPES
from gmrt_bringup.replay import compare_results, recorded_inputs
from gmrt_bringup.up import make_inprocess, node_specs
from gmrt_common.graph import TOPICS
from gmrt_common.ros_node import (CLOCK_SUB_QOS, EVENTS_QOS, LOCKSTEP_QOS, STATUS_QOS, ConfigError, short_endpoints,
                                  stamp, stamp_ns)
from gmrt_msgs.msg import Event, AppliedDemand, Demand, DriveCurrent, Measurement, Status
from gmrt_sim.graph_runner import GraphRunner, graph_rates
from gmrt_sim.graph_scenario import load_scenario

ROOT = Path(__file__).resolve().parents[3]
SCEN = ROOT / 'config' / 'scenarios'


@pytest.fixture(scope='module')
def ros():
    rclpy.init()
    yield
    rclpy.try_shutdown()


def _msg_row(msg) -> dict:
    d = {}
    for name in msg.get_fields_and_field_types():
        if name == 'header':
            continue
        v = getattr(msg, name)
        d[name] = np.asarray(v, float) if hasattr(v, 'typecode') or isinstance(v, np.ndarray) else v
    d['t'] = stamp_ns(msg.header.stamp) / 1e9
    return d


class Collector(Node):
    def __init__(self, topics):
        super().__init__('collector')
        import importlib
        self.rows = {t: [] for t in topics}
        for t in topics:
            pkg, _, cls = MSG_TYPES[t].split('/')
            typ = getattr(importlib.import_module(f'{pkg}.msg'), cls)
            qos = STATUS_QOS if t.endswith('status') else LOCKSTEP_QOS
            self.create_subscription(typ, t, lambda m, t=t: self.rows[t].append(_msg_row(m)), qos)
        self.clock_ns = 0
        self.create_subscription(Clock, '/clock', lambda m: setattr(self, 'clock_ns', stamp_ns(m.clock)),
                                 CLOCK_SUB_QOS)

    def result(self) -> dict:
        out = {}
        for t, rows in self.rows.items():
            if not rows:
                continue
            rows = sorted(rows, key=lambda r: r['t'])
            out[t] = {k: (np.stack([r[k] for r in rows]) if isinstance(rows[0][k], np.ndarray)
                          else np.array([r[k] for r in rows], dtype=object if isinstance(rows[0][k], str) else None))
                      for k in rows[0]}
        return out


def _set_param_async(node, target, name, value):
    cli = node.create_client(SetParameters, f'/{target}/set_parameters')
    assert cli.wait_for_service(timeout_sec=5.0)
    pv = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
    return cli.call_async(SetParameters.Request(parameters=[PMsg(name=name, value=pv)]))


def _endpoints(node) -> list[tuple[str, bool]]:
    from gmrt_msgs.srv import EndpointMatches
    res = node._endpoint_matches(EndpointMatches.Request(), EndpointMatches.Response())
    return list(zip(res.topics, res.is_publisher))


def _unmatched(nodes, viewer) -> list[str]:
    """The endpoints whose middleware-matched peers fall short of what the ROS graph shows (seen by
    `viewer`), from each node's ~/endpoint_matches answer."""
    from gmrt_msgs.srv import EndpointMatches
    return [line for n in nodes for line in short_endpoints(
        n.get_name(), n._endpoint_matches(EndpointMatches.Request(), EndpointMatches.Response()), viewer)]


@pytest.fixture(scope='module')
def graph_run(ros):
    """sidereal_wind for 3 s, all six nodes in this process; at 1 s an invalid and a valid swap request."""
    sc = load_scenario(SCEN / 'sidereal_wind.yaml').with_(duration=3.0)
    specs = node_specs(sc, record=False)
    nodes = [make_inprocess(s) for s in specs]
    topics = [t for t in MSG_TYPES if t != '/clock']
    col = Collector(topics)
    ex = SingleThreadedExecutor()
    for n in nodes + [col]:
        ex.add_node(n)
    plant = next(n for n in nodes if n.get_name() == 'plant')
    drive = next(n for n in nodes if n.get_name() == 'drive')
    t0 = time.monotonic()
    while time.monotonic() - t0 < 60.0 and _unmatched(nodes, col):     # the start-up barrier of gmrt up
        ex.spin_once(timeout_sec=0.01)
    out_unmatched = _unmatched(nodes, col)
    plant.start()
    futures, t_wall = {}, time.monotonic()
    while not plant.finished and time.monotonic() - t_wall < 240:
        ex.spin_once(timeout_sec=0.05)
        if not futures and col.clock_ns >= 1_000_000_000:
            futures['bad'] = _set_param_async(col, 'drive', 'controller', 'bogus')
            futures['good'] = _set_param_async(col, 'drive', 'controller', 'lqg')
    wall = time.monotonic() - t_wall
    t1 = time.monotonic()
    while time.monotonic() - t1 < 1.0:          # let the last messages arrive
        ex.spin_once(timeout_sec=0.02)
    out = {'sc': sc, 'rec': col.result(), 'futures': futures, 'wall': wall, 'finished': plant.finished,
           'unmatched': out_unmatched,
           'controller_param': drive.get_parameter('controller').value,
           'drive_matches': _endpoints(drive)}
    for n in nodes + [col]:
        ex.remove_node(n)
        n.destroy_node()
    return out


def test_graph_runs_to_the_end(graph_run):
    assert graph_run['finished']


def test_every_endpoint_answers_the_start_up_barrier(graph_run):
    """~/endpoint_matches lists each node's graph endpoints (not the middleware's own) and the barrier closed:
    every one had the peers the graph shows before the plant started."""
    assert graph_run['unmatched'] == []
    drive = graph_run['drive_matches']
    assert ('/drive/state', True) in drive and ('/plant/measurement', False) in drive
    assert not any(t in ('/rosout', '/parameter_events') for t, _ in drive)


def test_topics_and_rates_in_sim_time(graph_run):
    rec, sc = graph_run['rec'], graph_run['sc']
    r = graph_rates(sc.params, sc)
    expect = {TOPICS['measurement']: 1e9 / r.exchange, TOPICS['current']: 1e9 / r.exchange,
              TOPICS['plant_state']: 100.0, TOPICS['drive_state']: 100.0, TOPICS['encoder']: 20.0,
              TOPICS['applied']: 20.0, TOPICS['reference']: 20.0, TOPICS['test_input']: 20.0,
              TOPICS['wind']: 20.0, 'position_loop/demand': 10.0, 'lqg/demand': 20.0}
    for topic, hz in expect.items():
        t = rec[topic]['t']
        t = t[t < sc.duration]
        assert len(t) == pytest.approx(hz * sc.duration, abs=1), topic
        assert np.allclose(np.diff(t), 1.0 / hz), topic
    assert rec['plant/status']['node'][0] == 'plant'


def test_invalid_controller_refused_and_the_swap_taken(graph_run):
    bad = graph_run['futures']['bad'].result().results[0]
    good = graph_run['futures']['good'].result().results[0]
    assert not bad.successful and 'position_loop, lqg' in bad.reason
    assert good.successful and graph_run['controller_param'] == 'lqg'
    ad = graph_run['rec']['drive/applied_demand']
    who = list(ad['controller'])
    assert who[0] == 'position_loop' and who[-1] == 'lqg'
    i = who.index('lqg')
    assert round(ad['t'][i] * 1e9) % 100_000_000 == 0           # on the 10 Hz grid
    assert 'bogus' not in who


def test_swap_is_bumpless(graph_run):
    """The transient: the inactive LQG tracked the applied demand, and on the swap tick it starts
    exactly from the last position-loop command; the motor feels no step."""
    rec = graph_run['rec']
    ad = rec['drive/applied_demand']
    who = list(ad['controller'])
    i = who.index('lqg')
    d = np.asarray(ad['demand'], float)
    assert d[i] == d[i - 1]                                       # first LQG tick = last command
    lq = rec['lqg/demand']
    k = int(np.searchsorted(lq['t'], ad['t'][i]))
    assert not lq['active'][k - 1] and lq['active'][k + 1]
    assert lq['demand'][k - 1] == pytest.approx(d[i - 2], abs=1e-9)   # tracking while inactive
    st = rec['plant/state']
    j = int(np.searchsorted(st['t'], ad['t'][i]))
    w = np.asarray(st['omega_m'], float)
    assert np.abs(np.diff(w[j - 10:j + 5])).max() < 0.05         # rad/s per 10 ms, up to the LQG's 2nd tick


def test_inprocess_graph_equals_the_runner(graph_run):
    rec, sc = graph_run['rec'], graph_run['sc']
    inputs = recorded_inputs(rec, graph_rates(sc.params, sc))
    sim = GraphRunner(sc, inputs=inputs).run()
    rows = compare_results(rec, sim)
    assert rows and all(r['identical'] for r in rows), [r for r in rows if not r['identical']]


def test_bad_parameters_refused_at_start(ros):
    from gmrt_plant.plant_node import PlantNode
    sc = load_scenario(SCEN / 'velocity_step.yaml')
    spec = next(s for s in node_specs(sc) if s.name == 'plant')
    spec.params['motor']['R_m'] = -1.0
    with pytest.raises(ConfigError, match='motor.R_m'):
        make_inprocess(spec)
    with pytest.raises(ConfigError, match="no axis parameters: give the axis set, --ros-args --params-file"):
        PlantNode(parameter_overrides=[])
    spec.params['motor']['R_m'] = 1.828
    spec.params['motor']['R_mm'] = spec.params['motor'].pop('R_m')     # misspelled: the library's suggestion
    with pytest.raises(ConfigError, match=r"unknown key 'motor.R_mm'; did you mean 'motor.R_m'\?$"):
        make_inprocess(spec)


def test_drive_rejects_bad_demand_and_stops_safely_when_silent(ros):
    sc = load_scenario(SCEN / 'position_step.yaml')
    spec = next(s for s in node_specs(sc) if s.name == 'drive')
    spec.params.update({'controllers': ['position_loop'], 'use_test_input': False, 'input_timeout': 1.0,
                        'safe_stop_rate': 5.0, 'initial_command': 0.0})
    drive = make_inprocess(spec)
    io = Node('fake_io')
    pm = io.create_publisher(Measurement, 'plant/measurement', LOCKSTEP_QOS)
    pd = io.create_publisher(Demand, 'position_loop/demand', LOCKSTEP_QOS)
    applied, status, currents = [], [], []
    io.create_subscription(AppliedDemand, 'drive/applied_demand', applied.append, LOCKSTEP_QOS)
    io.create_subscription(Status, 'drive/status', status.append, STATUS_QOS)
    n_meas = [0]

    def on_current(m):                             # a plant: measurement k + 1 answers current k
        currents.append(m)
        if m.step + 1 < n_meas[0]:
            meas(m.step + 1)

    io.create_subscription(DriveCurrent, 'drive/current', on_current, LOCKSTEP_QOS)
    ex = SingleThreadedExecutor()
    ex.add_node(drive)
    ex.add_node(io)
    per_tick = 20                                  # 100 ms ticks at 200 Hz

    def spin(seconds):
        t0 = time.monotonic()
        while time.monotonic() - t0 < seconds:
            ex.spin_once(timeout_sec=0.01)

    def demand(tick, v):
        m = Demand(controller='position_loop', demand=v, tick=tick)
        m.header.stamp = stamp(tick * 100_000_000)
        pd.publish(m)

    def meas(k):
        m = Measurement(step=k)
        m.header.stamp = stamp(k * 5_000_000)
        pm.publish(m)

    events = []
    io.create_subscription(Event, '/events', events.append, EVENTS_QOS)
    spin(0.5)
    demand(0, math.nan)
    n_meas[0] = 3 * per_tick                       # tick 2 never gets a demand: silent
    meas(0)
    spin(0.4)                                      # the drive waits at tick 1 (0.1 s) now
    demand(1, 2.0)
    spin(2.5)
    assert [a.demand for a in applied[:2]] == [0.0, 2.0]
    assert applied[0].fault and not applied[1].fault and applied[0].rejected == 1
    assert applied[2].safe_stop and applied[2].controller == 'safe_stop'
    assert len(currents) == 3 * per_tick
    st = status[-1]
    assert st.fault or any(s.fault for s in status)
    assert dict(zip(st.inputs, st.rejected))['position_loop/demand'] >= 1
    assert 'NaN' in ''.join(s.last_reason for s in status)
    kinds = [(e.kind, e.severity, e.topic) for e in events]
    assert ('rejected', 'fault', 'position_loop/demand') in kinds
    assert ('safe_stop', 'safety', 'position_loop/demand') in kinds
    for n in (drive, io):
        ex.remove_node(n)
        n.destroy_node()
