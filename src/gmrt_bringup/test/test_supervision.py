"""Runtime correctness and supervision of `gmrt up` (issues 10 and 11): unpaced runs that all re-simulate,
graphs isolated by ROS domain, a watchdog, a lost controller met by a safe stop that completes, events
printed and failing the exit status. No wall-clock bound anywhere: only what the data say."""
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from gmrt_bringup.bag import read_bag
from gmrt_bringup.determinism import bags_equal, busy_loops, data_topics
from gmrt_bringup.replay import replay

ROOT = Path(__file__).resolve().parents[3]
SCEN = ROOT / 'config' / 'scenarios'
ROS2 = str(ROOT / 'bin' / 'ros2')

from test_processes import Up, gmrt   # noqa: E402  (the same helpers)


@pytest.fixture(scope='module')
def ros():
    import rclpy
    rclpy.init()
    yield
    rclpy.try_shutdown()


def scenario(tmp_path, base: str, **changes) -> Path:
    """A copy of a scenario with changed keys (graph keys merged), its params path made absolute."""
    d = yaml.safe_load((SCEN / base).read_text())
    d['params'] = str((SCEN / d['params']).resolve())
    graph = changes.pop('graph', {})
    d.update(changes)
    d['graph'] = {**d.get('graph', {}), **graph}
    out = tmp_path / f'{d["name"]}.yaml'
    out.write_text(yaml.safe_dump(d, sort_keys=False))
    return out


def test_unpaced_runs_all_resimulate_also_loaded(tmp_path):
    """The check `gmrt bench determinism --runs 20` makes, smaller: unpaced runs (two of them with both cores
    kept busy beside them) each re-simulate bit-identically and equal the first bag field by field."""
    first = None
    for i in range(4):
        load = busy_loops(2) if i >= 2 else []
        try:
            res = gmrt('up', SCEN / 'velocity_step.yaml', '--fast', '--duration', 2.0, '--record', tmp_path / f'r{i}')
        finally:
            for p in load:
                p.kill()
                p.wait()
        assert res.returncode == 0, res.stderr
        _, _, rows, _ = replay(tmp_path / f'r{i}')
        assert all(r['identical'] for r in rows), [r for r in rows if not r['identical']]
        data = data_topics(read_bag(tmp_path / f'r{i}'))
        first = first or data
        assert bags_equal(first, data) == []


def test_sources_pace_on_the_encoder_when_clock_ticks_are_lost(ros):
    """The cause of the non-re-simulating runs: the command source had missed every /clock tick (volatile,
    published before its reader matched), so it never published the chunk for 1.05 s and the drive took
    0 V after 5 s. Now it also follows the transient-local encoder samples: no /clock at all, and it still
    publishes 1 s ahead of the plant."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from gmrt_bringup.up import make_inprocess, node_specs
    from gmrt_common.ros_node import LOCKSTEP_QOS, stamp
    from gmrt_msgs.msg import Measurement, TestInput
    from gmrt_sim.graph_scenario import load_scenario
    sc = load_scenario(SCEN / 'velocity_step.yaml')
    src = make_inprocess(next(s for s in node_specs(sc) if s.name == 'command_source'))
    io = Node('fake_plant')
    pub = io.create_publisher(Measurement, 'plant/encoder', LOCKSTEP_QOS)
    got = []
    io.create_subscription(TestInput, 'command/test_input', got.append, LOCKSTEP_QOS)
    ex = SingleThreadedExecutor()
    ex.add_node(src)
    ex.add_node(io)
    for k in range(0, 220, 10):         # encoder samples at the base ticks up to 1.05 s; never a /clock
        m = Measurement(step=k)
        m.header.stamp = stamp(k * 5_000_000)
        pub.publish(m)
    t0 = time.monotonic()
    def last():
        return max((m.header.stamp.sec + m.header.stamp.nanosec / 1e9 for m in got), default=0.0)

    while time.monotonic() - t0 < 10.0 and last() < 2.05 - 1e-9:
        ex.spin_once(timeout_sec=0.05)
    stamps = [m.header.stamp.sec + m.header.stamp.nanosec / 1e9 for m in got]
    assert max(stamps) == pytest.approx(2.05)      # 1 s ahead of the last encoder sample
    for n in (src, io):
        ex.remove_node(n)
        n.destroy_node()


def test_two_graphs_at_once_equal_a_lone_run(tmp_path, ros_domain):
    """Two `gmrt up` of one scenario at the same time: each on its own ROS domain, both finish, and each bag
    equals a lone run's."""
    lone = gmrt('up', SCEN / 'velocity_step.yaml', '--fast', '--duration', 2.0, '--record', tmp_path / 'lone')
    assert lone.returncode == 0, lone.stderr
    ups = [Up(SCEN / 'velocity_step.yaml', '--fast', '--duration', 2.0, '--record', tmp_path / n) for n in 'ab']
    outs = [u.finish(timeout=240) for u in ups]
    domains = []
    for rc, err in outs:
        assert rc == 0, err
        domains.append(int(re.search(r'ROS domain (\d+)', err).group(1)))
    assert len(set(domains)) == 2
    ref = data_topics(read_bag(tmp_path / 'lone'))
    for n in 'ab':
        assert bags_equal(ref, data_topics(read_bag(tmp_path / n))) == []


def test_param_set_reaches_only_its_graph_and_a_second_graph_is_refused(tmp_path, ros_domain):
    env = dict(os.environ)
    # both graphs run until the SIGINT at the end (a 60 s run could end on a loaded machine before the
    # last `ros2 param get` reaches it: the start-up and the third graph's refusal took that long)
    mine = Up(SCEN / 'position_step.yaml', '--duration', 900.0, '--domain', ros_domain, '--allow-faults')
    other = Up(SCEN / 'position_step.yaml', '--duration', 900.0, '--allow-faults')
    try:
        assert mine.wait_for('nodes up') and other.wait_for('nodes up'), ''.join(mine.lines + other.lines)
        dom = int(re.search(r'ROS domain (\d+)', ''.join(other.lines)).group(1))
        assert dom != ros_domain
        # a third graph on the session's domain is refused, naming the nodes that run there
        third = gmrt('up', SCEN / 'position_step.yaml', '--domain', ros_domain, '--duration', 1.0)
        assert third.returncode == 2 and 'already run on ROS domain' in third.stderr, third.stderr
        ok = subprocess.run([ROS2, 'param', 'set', '/drive', 'controller', 'lqg'], capture_output=True, text=True,
                            env=env, timeout=60)
        assert ok.returncode == 0, ok.stdout + ok.stderr
        env_other = {**env, 'ROS_DOMAIN_ID': str(dom)}
        get = subprocess.run([ROS2, 'param', 'get', '/drive', 'controller'], capture_output=True, text=True,
                             env=env_other, timeout=60)
        assert 'String value is: position_loop' in get.stdout, get.stdout + get.stderr
        get = subprocess.run([ROS2, 'param', 'get', '/drive', 'controller'], capture_output=True, text=True,
                             env=env, timeout=60)
        assert 'String value is: lqg' in get.stdout, get.stdout + get.stderr
    finally:
        for u in (mine, other):
            u.p.send_signal(signal.SIGINT)
        for u in (mine, other):
            u.finish(timeout=120)


def test_watchdog_names_the_stalled_input(tmp_path):
    """SIGSTOP of the plant: sim time stops; the watchdog stops the graph (exit 4) and names the input."""
    run = tmp_path / 'run'
    up = Up(SCEN / 'velocity_step.yaml', '--duration', 60.0, '--run-dir', run, '--watchdog', 6)
    assert up.wait_for('nodes up'), ''.join(up.lines)
    time.sleep(1.0)
    pids = yaml.safe_load((run / 'pids.yaml').read_text())
    os.kill(pids['plant'], signal.SIGSTOP)
    rc, err = up.finish(timeout=120)
    assert rc == 4, err
    assert 'watchdog' in err and 'plant/measurement stalled: its publisher plant is running' in err, err


@pytest.mark.parametrize('victim,sig,mode', [('position_loop', signal.SIGKILL, 'lockstep'),
                                              ('lqg', signal.SIGSTOP, 'lockstep'),
                                              ('position_loop', signal.SIGKILL, 'realtime')])
def test_lost_controller_safe_stop_completes(tmp_path, victim, sig, mode):
    """The active controller killed (position loop: 100 ms period on the 50 ms base tick) or stopped (LQG:
    period = base tick) mid-run, in lockstep and in real time: the demand ramps to zero and stays there
    (latched, never toggling back), the dish stops within the ramp's stopping distance, and `gmrt up` prints
    the safety event and exits non-zero (1: a node died, the run went on without it; 3: a safety event)."""
    sc = scenario(tmp_path, 'position_step.yaml', controller=victim, duration=30.0,
                  graph={'input_timeout': 1.0, 'pace': 2.0})
    run = tmp_path / 'run'
    up = Up(sc, '--record', tmp_path / 'bag', '--run-dir', run, *(['--realtime'] if mode == 'realtime' else []))
    assert up.wait_for('nodes up'), ''.join(up.lines)
    time.sleep(4.0)                       # ~8 s of sim time: the dish is moving towards the 1 deg step
    pids = yaml.safe_load((run / 'pids.yaml').read_text())
    os.kill(pids[victim], sig)
    rc, err = up.finish(timeout=240)
    assert rc == (1 if sig == signal.SIGKILL else 3), err
    assert 'SAFETY safe_stop' in err and f'{victim}/demand' in err, err
    bag = read_bag(tmp_path / 'bag')
    ad = bag['drive/applied_demand']
    who = list(ad['controller'])
    k = who.index('safe_stop')
    assert set(who[k:]) == {'safe_stop'}, 'the safe stop must latch'
    level = np.asarray(ad['demand'][k:], float)
    assert np.all(np.diff(np.abs(level)) <= 1e-12) and level[-1] == 0.0
    ps = bag['plant/state']
    t = ps['t']
    t_stop = ad['t'][k]
    # the dish stands still at the end (its structural ring-down after the motor stopped included)
    assert np.abs(ps['omega_c'][t > t[-1] - 2.0]).max() < 2e-5     # rad/s
    from gmrt_common.params import load_params
    from gmrt_velocity_loop.safe_stop import stopping_angle
    p = load_params(ROOT / 'config' / 'azimuth.yaml')
    w_per_v = p.limits.speed_max / 10.0                  # rad/s of motor per volt (10 V = speed_max)
    gear = abs(ps['theta_m'][-1] - ps['theta_m'][t >= t_stop][0]) / max(
        abs(ps['theta_c'][-1] - ps['theta_c'][t >= t_stop][0]), 1e-12)
    motor_travel = abs(ps['theta_m'][-1] - ps['theta_m'][t >= t_stop][0])
    assert motor_travel <= stopping_angle(level[0], 2.0, w_per_v, lag=0.5) * 1.05 + 1e-3, (motor_travel, gear)


FLOODED = ('drive/current', 'plant/measurement', 'position_loop/demand', 'wind/torque')


def test_hostile_flood_leaves_the_run_bit_identical(tmp_path, ros_domain):
    """Issue 10 item 3: a hostile publisher beside the graph floods its input topics (about 1000 bad
    messages/s: NaN, Inf, 1e300, wrong lengths and dt, mismatched, stale and future stamps, off-grid demand
    stamps, a wrong controller field). Every node rejects them: the physics and every topic the flood does
    not touch equal a clean run's bit for bit, the flooded bag re-simulates bit-identically, and `gmrt up`'s
    summary counts the rejections per node and topic (and, rejections being faults, exits 3)."""
    args = (SCEN / 'sidereal_wind.yaml', '--fast', '--duration', 3.0)
    clean = gmrt('up', *args, '--record', tmp_path / 'clean')
    assert clean.returncode == 0, clean.stderr
    counts = tmp_path / 'sent.txt'
    flood = subprocess.Popen([sys.executable, str(Path(__file__).with_name('hostile_publisher.py')), '1000',
                              str(counts)], env={**os.environ, 'ROS_DOMAIN_ID': str(ros_domain)})
    try:
        time.sleep(2.0)        # the flood is on before the graph starts
        res = gmrt('up', *args, '--domain', ros_domain, '--record', tmp_path / 'flood')
    finally:
        flood.send_signal(signal.SIGINT)
        flood.wait(timeout=60)
    sent = eval(counts.read_text())      # noqa: S307 - our own repr of a dict of ints
    assert res.returncode == 3, res.stderr
    a, b = data_topics(read_bag(tmp_path / 'clean')), data_topics(read_bag(tmp_path / 'flood'))
    untouched = {t for t in a if t not in FLOODED}
    assert {'plant/state', 'drive/state', 'drive/applied_demand', 'plant/encoder'} <= untouched
    # drive/applied_demand.rejected counts the rejected demand messages so far: the flood's own count
    flooded_count = a['drive/applied_demand'].pop('rejected'), b['drive/applied_demand'].pop('rejected')
    assert not flooded_count[0].any() and flooded_count[1][-1] > 0
    assert bags_equal({t: a[t] for t in untouched}, {t: b[t] for t in untouched}) == []
    _, _, rows, _ = replay(tmp_path / 'flood')
    assert rows and all(r['identical'] for r in rows), [r for r in rows if not r['identical']]
    # the summary: rejected counts per node and topic, each at most what was sent there (every line of
    # gmrt up's stderr starts with its '[gmrt up] ' tag)
    table = dict(((m.group(1), m.group(2)), int(m.group(3))) for m in
                 re.finditer(r'^\[gmrt up\]\s+(plant|drive)\s+(\S+)\s+(\d+)$', res.stderr, re.M))
    for node, topic in (('plant', 'drive/current'), ('drive', 'plant/measurement'),
                        ('drive', 'position_loop/demand'), ('plant', 'wind/torque')):
        n = next((v for (nd, tp), v in table.items() if nd == node and tp.startswith(topic)), 0)
        assert 0 < n <= sent[topic], (node, topic, n, sent, res.stderr[-3000:])


def test_interlock_trip_and_current_limit_reported_by_up_replay_and_compare(tmp_path):
    """Issue 10 item 6: the elevation axis 0.3 deg above its lower final limit, a 1 deg step down, the
    plant's hardware current limit at 20 A. `gmrt up` prints the trip (SAFETY, exit 3) and the limit hits
    (info) as they happen and summarises them; `gmrt replay` re-simulates the bag bit-identically, names
    both in the recording and the re-simulation and exits 1 (a trip); `gmrt compare` names them too."""
    import math
    start = math.radians(15.3)
    sc = scenario(tmp_path, 'position_step.yaml', name='final_limit_trip', duration=4.0, theta0=start,
                  params=str((ROOT / 'config' / 'elevation.yaml').resolve()),
                  reference={'kind': 'step', 'start': start, 'amplitude': -math.radians(1.0), 't0': 0.5},
                  graph={'current_limit': 20.0})
    res = gmrt('up', sc, '--fast', '--record', tmp_path / 'bag')
    assert res.returncode == 3, res.stderr
    assert re.search(r'plant\s+SAFETY interlock: interlock tripped at [\d.]+ s: final limit LOW', res.stderr), \
        res.stderr
    assert re.search(r'plant\s+info\s+limit: current limit 20 A hit', res.stderr), res.stderr
    assert re.search(r'events: .*interlock safety x1.*limit info x\d+|events: .*limit info x\d+.*interlock '
                     r'safety x1', res.stderr), res.stderr
    rep = gmrt('replay', tmp_path / 'bag')
    assert rep.returncode == 1, rep.stdout + rep.stderr
    assert 're-simulation is bit-identical to the recording' in rep.stdout, rep.stdout
    for who in ('recording', 're-simulation'):
        assert re.search(rf'safety: {who}: final limit LOW tripped .* at t = [\d.]+ s at axis angle 15 deg',
                         rep.stdout), rep.stdout
        assert f'safety: {who}: current limit hit' in rep.stdout, rep.stdout
    cmp = gmrt('compare', tmp_path / 'bag', tmp_path / 'bag')
    assert cmp.returncode == 1, cmp.stdout + cmp.stderr
    assert 'safety: A: final limit LOW tripped' in cmp.stdout and 'safety: B: current limit hit' in cmp.stdout, \
        cmp.stdout


def test_safe_stop_reset_resumes_bumplessly(tmp_path, ros_domain):
    """Issue 11: the active controller stopped (SIGSTOP) in lockstep: safe stop, latched at 0 V; continued
    (SIGCONT), it catches up (its answers to ticks already past are dropped: late, not counted as rejected,
    for nothing waits for them in a safe stop); after `ros2 param
    set /drive reset_safe_stop true` it drives again from the next tick, starting from the applied 0 V
    (bumpless), and the dish goes on to the reference."""
    sc = scenario(tmp_path, 'position_step.yaml', duration=40.0, graph={'input_timeout': 1.0, 'pace': 2.0})
    run = tmp_path / 'run'
    up = Up(sc, '--record', tmp_path / 'bag', '--run-dir', run, '--domain', ros_domain, '--allow-faults')
    assert up.wait_for('nodes up'), ''.join(up.lines)
    time.sleep(3.0)
    pid = yaml.safe_load((run / 'pids.yaml').read_text())['position_loop']
    os.kill(pid, signal.SIGSTOP)
    assert up.wait_for('SAFETY safe_stop', timeout=60), ''.join(up.lines)
    time.sleep(2.0)
    os.kill(pid, signal.SIGCONT)
    time.sleep(2.0)
    ok = subprocess.run([ROS2, 'param', 'set', '/drive', 'reset_safe_stop', 'true'], capture_output=True,
                        text=True, timeout=60)
    assert ok.returncode == 0, ok.stdout + ok.stderr
    rc, err = up.finish(timeout=240)
    assert rc == 0 and 'safe_stop_reset' in err, err
    ad = read_bag(tmp_path / 'bag')['drive/applied_demand']
    who, v = list(ad['controller']), np.asarray(ad['demand'], float)
    k_stop = who.index('safe_stop')
    k_back = next(i for i in range(k_stop, len(who)) if who[i] == 'position_loop')
    assert set(who[k_stop:k_back]) == {'safe_stop'} and v[k_back - 1] == 0.0
    assert abs(v[k_back]) <= 0.05                  # V: the first demand after the reset starts from 0 V
    assert set(who[k_back:]) == {'position_loop'}
    ps = read_bag(tmp_path / 'bag')['plant/state']
    t_back = ad['t'][k_back]
    assert np.degrees(ps['theta_c'][-1]) > np.degrees(ps['theta_c'][ps['t'] >= t_back][0]) + 0.1   # it moves on


def test_all_nan_controller_is_lost_like_a_silent_one(tmp_path, ros_domain):
    """Issue 11: an outside controller that answers every tick but NaN from 5 s on (so never silent) is lost
    once it has given no valid demand for input_timeout (1 s) of sim time: in lockstep the safe stop is
    entered at exactly 6.0 s, ramps to 0 V and latches; `gmrt up` prints the safety event and exits 3; the
    drive's status and the bag record it. Deterministic: the in-process runner, fed the recorded demands
    but not the recorded safe stop, enters it at the same tick; and the bag re-simulates bit-identically."""
    from gmrt_bringup.bag_inputs import bag_scenario
    from gmrt_bringup.bag import bag_custom_data
    from gmrt_bringup.replay import recorded_inputs
    from gmrt_sim.graph_runner import GraphRunner, graph_rates
    from gmrt_velocity_loop.bandwidth import effective
    sc = scenario(tmp_path, 'position_step.yaml', name='nan_after', controller='mine', duration=9.0,
                  graph={'input_timeout': 1.0, 'controllers': ['position_loop', 'lqg', 'mine']})
    env = {**os.environ, 'ROS_DOMAIN_ID': str(ros_domain)}
    ctl = subprocess.Popen([sys.executable, str(Path(__file__).with_name('broken_controller.py')), '--fault',
                            'nan-after', '--at', '5.0'], env=env, stdout=subprocess.DEVNULL,
                           stderr=subprocess.STDOUT)
    try:
        res = gmrt('up', sc, '--fast', '--domain', ros_domain, '--record', tmp_path / 'bag', timeout=400)
    finally:
        ctl.send_signal(signal.SIGINT)
        ctl.wait(timeout=60)
    assert res.returncode == 3, res.stderr
    assert re.search(r'6\.000 s\s+drive\s+SAFETY safe_stop: mine/demand: no valid demand for 1\.1 s of sim time',
                     res.stderr), res.stderr
    assert 'exit 3' in res.stderr.splitlines()[-1], res.stderr
    bag = read_bag(tmp_path / 'bag')
    ad = bag['drive/applied_demand']
    who = list(ad['controller'])
    k = who.index('safe_stop')
    assert round(ad['t'][k] * 1e9) == 6_000_000_000
    assert set(who[:k]) == {'mine'} and set(who[k:]) == {'safe_stop'}          # latched
    level = np.asarray(ad['demand'][k:], float)
    assert np.all(np.diff(np.abs(level)) <= 1e-12) and level[-1] == 0.0
    t_ns = np.round(np.asarray(ad['t']) * 1e9).astype(np.int64)
    nan_ticks = (t_ns >= 5_000_000_000) & (t_ns < 6_000_000_000) & (t_ns % 100_000_000 == 0)
    assert nan_ticks.sum() == 10 and np.asarray(ad['fault'])[nan_ticks].all()     # rejected, last good held
    assert len(set(np.asarray(ad['demand'])[(t_ns >= 4_900_000_000) & (t_ns < 6_000_000_000)])) == 1
    assert np.asarray(bag['drive/status']['safe_stop'])[-1]
    ev = bag['events']
    assert [(n, kd, sv) for n, kd, sv in zip(ev['node'], ev['kind'], ev['severity'])
            if kd == 'safe_stop'] == [('drive', 'safe_stop', 'safety')]
    # the runner decides the same from the recorded demands alone (sim time, not the wall clock)
    scr, _ = bag_scenario(tmp_path / 'bag', bag_custom_data(tmp_path / 'bag'))
    inputs = recorded_inputs(bag, graph_rates(effective(scr.params), scr))
    assert inputs['safe_stops'] == {6_000_000_000: 'stop'}
    inputs['safe_stops'] = {}
    sim = GraphRunner(scr.with_(controller='mine'), inputs=inputs).run()
    sim_who = list(sim['drive/applied_demand']['controller'])
    assert round(sim['drive/applied_demand']['t'][sim_who.index('safe_stop')] * 1e9) == 6_000_000_000
    _, _, rows, _ = replay(tmp_path / 'bag')
    assert rows and all(r['identical'] for r in rows), [r for r in rows if not r['identical']]


def test_controller_that_never_appears_fails_with_the_printed_status():
    """Issue 11: the selected outside controller never publishes: `gmrt up` names it and exits 2, and its last
    line prints that status (it printed 'exit 0')."""
    res = gmrt('up', ROOT / 'examples' / 'outside_controller' / 'position_step_mine.yaml', '--fast',
               '--startup-timeout', 2)
    assert res.returncode == 2, res.stderr
    assert "the controller 'mine' did not appear within 2 s" in res.stderr, res.stderr
    last = res.stderr.strip().splitlines()[-1]
    assert last.endswith('; exit 2'), last
