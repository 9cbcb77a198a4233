"""The graph as processes (`gmrt up`, `ros2 run`, `ros2 param`): bags (MCAP, sqlite3) readable by
rosbags and by the mcap library, two runs identical and equal to the in-process runner, a killed
node (non-zero exit, valid bag), Ctrl-C, a killed recorder (recoverable), real-time mode."""
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from gmrt_bringup.bag import bag_custom_data, read_bag, recover
from gmrt_bringup.replay import compare_results, replay

ROOT = Path(__file__).resolve().parents[3]
SCEN = ROOT / 'config' / 'scenarios'
ROS2 = shutil.which('ros2') or str(ROOT / 'bin' / 'ros2')


def gmrt(*args, timeout=240):
    return subprocess.run([sys.executable, '-m', 'gmrt_analysis.cli', *map(str, args)], capture_output=True,
                          text=True, timeout=timeout, cwd=ROOT)


class Up:
    """`gmrt up` in the background, its stderr collected."""

    def __init__(self, *args):
        self.p = subprocess.Popen([sys.executable, '-m', 'gmrt_analysis.cli', 'up', *map(str, args)],
                                  stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True, cwd=ROOT)
        self.lines = []
        self.t = threading.Thread(target=self._read, daemon=True)
        self.t.start()

    def _read(self):
        for line in self.p.stderr:
            self.lines.append(line)

    def wait_for(self, text, timeout=90):
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout:
            if any(text in ln for ln in self.lines):
                return True
            if self.p.poll() is not None:
                break
            time.sleep(0.1)
        return False

    def finish(self, timeout=60):
        rc = self.p.wait(timeout=timeout)
        self.t.join(timeout=5)
        return rc, ''.join(self.lines)


def data_topics(bag):
    return {t: d for t, d in bag.items() if not t.endswith('/status') and t != '/clock'}


def same(a, b):
    if set(a) != set(b):
        return False
    for f in a:
        x, y = a[f], b[f]
        if x.dtype == object or y.dtype == object:
            if list(x) != list(y):
                return False
        elif not np.array_equal(x, y):
            return False
    return True


def check_mcap(path: Path) -> int:
    from mcap.reader import make_reader
    files = list(path.glob('*.mcap'))
    assert len(files) == 1
    with open(files[0], 'rb') as fh:
        r = make_reader(fh)
        summary = r.get_summary()
        n = sum(1 for _ in r.iter_messages())
        meta = {m.name: m.metadata for m in r.iter_metadata()}
    assert n == summary.statistics.message_count > 0
    assert 'custom_data' in meta['rosbag2']['serialized_metadata']
    assert {c.topic for c in summary.channels.values()} >= {'/plant/measurement', '/drive/current', '/clock'}
    return n


@pytest.fixture(scope='module')
def two_runs(tmp_path_factory):
    d = tmp_path_factory.mktemp('bags')
    out = []
    for name in ('a', 'b'):
        res = gmrt('up', SCEN / 'velocity_step.yaml', '--duration', 2.0, '--record', d / name)
        assert res.returncode == 0, res.stderr
        out.append(d / name)
    return out


def test_bag_readable_by_rosbags_and_mcap(two_runs):
    bag = read_bag(two_runs[0])
    assert len(bag['plant/measurement']['t']) == 400
    assert bag['plant/measurement']['t'][-1] == pytest.approx(1.995)
    custom = bag_custom_data(two_runs[0])
    assert yaml.safe_load(custom['scenario'])['name'] == 'velocity_step'
    from gmrt_common.axis_params import AxisParams
    from gmrt_common.schema import specs
    assert set(yaml.safe_load(custom['params'])) == set(specs(AxisParams))      # the full parameter set
    assert custom['version'].startswith('0.1.0')
    check_mcap(two_runs[0])


def test_two_runs_identical_and_equal_to_the_runner(two_runs):
    a, b = (data_topics(read_bag(p)) for p in two_runs)
    assert set(a) == set(b)
    for t in a:
        assert same(a[t], b[t]), t
    _, sim, rows, _ = replay(two_runs[0])
    assert rows and all(r['identical'] for r in rows), [r for r in rows if not r['identical']]
    res = gmrt('replay', two_runs[0])
    assert res.returncode == 0 and 'bit-identical' in res.stdout
    res = gmrt('compare', two_runs[0], two_runs[1], '--out', two_runs[0].parent / 'cmp')
    assert res.returncode == 0 and (two_runs[0].parent / 'cmp' / 'compare.png').exists()


def test_sqlite3_storage(tmp_path):
    res = gmrt('up', SCEN / 'velocity_step.yaml', '--duration', 1.0, '--record', tmp_path / 'bag',
               '--storage', 'sqlite3')
    assert res.returncode == 0, res.stderr
    assert list((tmp_path / 'bag').glob('*.db3'))
    assert len(read_bag(tmp_path / 'bag')['drive/current']['t']) == 200


def test_params_over_ros2_and_a_killed_node(tmp_path, ros_domain):
    """While the graph runs: ros2 param get/set (an invalid value refused); then SIGKILL the drive:
    gmrt up exits non-zero and the bag is finished and readable."""
    run = tmp_path / 'run'
    up = Up(SCEN / 'sidereal_wind.yaml', '--record', tmp_path / 'bag', '--run-dir', run, '--domain', ros_domain)
    assert up.wait_for('nodes up'), ''.join(up.lines)
    env = dict(os.environ)
    get = subprocess.run([ROS2, 'param', 'get', '/drive', 'controller'], capture_output=True, text=True, env=env,
                         timeout=30)
    assert get.returncode == 0 and 'String value is: position_loop' in get.stdout, get.stdout + get.stderr
    bad = subprocess.run([ROS2, 'param', 'set', '/drive', 'controller', 'bogus'], capture_output=True, text=True,
                         timeout=30)
    assert bad.returncode != 0 and 'Setting parameter failed' in bad.stdout and 'position_loop' in bad.stdout
    good = subprocess.run([ROS2, 'param', 'set', '/drive', 'controller', 'lqg'], capture_output=True, text=True,
                          timeout=30)
    assert good.returncode == 0 and 'successful' in good.stdout
    time.sleep(2.0)
    pids = yaml.safe_load((run / 'pids.yaml').read_text())
    os.kill(pids['drive'], signal.SIGKILL)
    rc, err = up.finish()
    assert rc == 1 and 'node drive died' in err
    bag = read_bag(tmp_path / 'bag')
    who = set(bag['drive/applied_demand']['controller'])
    assert who == {'position_loop', 'lqg'}
    assert 'died' in bag_custom_data(tmp_path / 'bag')['status']
    check_mcap(tmp_path / 'bag')
    # the interrupted run replays exactly as far as it went
    _, _, rows, _ = replay(tmp_path / 'bag')
    assert all(r['identical'] for r in rows if r['topic'] in ('plant/state', 'drive/applied_demand'))


def test_ctrl_c_stops_cleanly(tmp_path):
    up = Up(SCEN / 'log_sweep.yaml', '--record', tmp_path / 'bag', '--fast')
    assert up.wait_for('nodes up')
    time.sleep(2.0)
    up.p.send_signal(signal.SIGINT)
    rc, err = up.finish()
    assert rc == 130 and 'stopped by SIGINT' in err and err.rstrip().endswith('exit 130')
    bag = read_bag(tmp_path / 'bag')
    assert len(bag['plant/state']['t']) > 100
    check_mcap(tmp_path / 'bag')


def test_killed_recorder_leaves_a_recoverable_bag(tmp_path):
    up = Up(SCEN / 'log_sweep.yaml', '--record', tmp_path / 'bag', '--run-dir', tmp_path / 'run', '--fast')
    assert up.wait_for('nodes up')
    # kill once the recorder has written more than its first chunk (a loaded machine is slower)
    t0 = time.monotonic()
    while time.monotonic() - t0 < 60:
        files = list((tmp_path / 'bag.partial').glob('*.mcap'))
        if files and files[0].stat().st_size > 4 << 20:
            break
        time.sleep(0.5)
    up.p.kill()
    up.finish()
    pids = yaml.safe_load((tmp_path / 'run' / 'pids.yaml').read_text())
    t0 = time.monotonic()
    while time.monotonic() - t0 < 15 and any(_alive(p) for p in pids.values()):
        time.sleep(0.2)
    assert not any(_alive(p) for p in pids.values())            # the nodes went with the runner
    assert not (tmp_path / 'bag').exists() and (tmp_path / 'bag.partial').exists()
    out = recover(tmp_path / 'bag.partial', tmp_path / 'recovered')
    bag = read_bag(out)
    assert len(bag['plant/measurement']['t']) > 0
    check_mcap(out)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:   # a zombie of the killed runner counts as gone
        return Path(f'/proc/{pid}/stat').read_text().split()[2] != 'Z'
    except OSError:
        return False


def test_realtime_mode(tmp_path):
    res = gmrt('up', SCEN / 'velocity_step.yaml', '--realtime', '--duration', 3.0)
    assert res.returncode == 0, res.stderr
    assert 'mode realtime' in res.stderr and 'deadline misses' in res.stderr


def test_realtime_late_is_lateness_past_the_deadline(tmp_path):
    """Issue 11: drive/applied_demand's `late` and `lateness` agree by definition - late exactly when the answer
    arrived more than one exchange interval (5 ms) after the drive began its tick's interval (a message had
    late true at 4.6 ms: `late` was judged by the interval it was applied from). Whatever the machine's timing
    (no bound on the figures themselves)."""
    res = gmrt('up', SCEN / 'position_step.yaml', '--realtime', '--duration', 5.0, '--record', tmp_path / 'bag')
    assert res.returncode == 0, res.stderr
    ad = read_bag(tmp_path / 'bag')['drive/applied_demand']
    t_ns = np.round(np.asarray(ad['t']) * 1e9).astype(np.int64)
    answers = t_ns != np.asarray(ad['tick'], np.int64) * 50_000_000      # the late-applied answers' messages
    assert answers.sum() > 0, 'no answer applied after its tick began'
    late, lateness = np.asarray(ad['late'], bool), np.asarray(ad['lateness'], float)
    assert np.array_equal(late, lateness > 0.005), [(float(a), bool(b)) for a, b in zip(lateness, late)
                                                    if b != (a > 0.005)]
    assert not late[~answers].any() and not lateness[~answers].any()    # the tick's own message: 0, on time


def test_ros2_run(tmp_path):
    res = subprocess.run([ROS2, 'run', 'gmrt_plant', 'plant'], capture_output=True, text=True, timeout=60)
    assert res.returncode == 2 and 'no axis parameters: give the axis set, --ros-args --params-file' in res.stderr
    res = subprocess.run([ROS2, 'run', 'gmrt_plant', 'nope'], capture_output=True, text=True, timeout=60)
    assert res.returncode == 1 and 'plant, wind' in res.stderr


def test_paced_and_fast_lockstep(tmp_path):
    """Lockstep is paced at graph.pace (default 1x real time) or unpaced (--fast); the pace changes only how
    an observer sees the run, never the data: both bags hold every /clock tick under fully qualified names and
    are equal. (How close the pace is to real time is a wall-clock figure: `gmrt bench graph`.)"""
    from gmrt_bringup.determinism import bags_equal, data_topics
    for name, extra in (('paced', ['--pace', 1.5]), ('fast', ['--fast'])):
        res = gmrt('up', SCEN / 'velocity_step.yaml', '--duration', 3.0, '--record', tmp_path / name, *extra)
        assert res.returncode == 0, res.stderr
        assert re.search(r'real-time factor [0-9.]+', res.stderr)
        bag = read_bag(tmp_path / name)
        assert len(bag['/clock']['t']) == len(bag['plant/state']['t']) == 301   # 100 Hz over 0..3 s
    assert bags_equal(data_topics(read_bag(tmp_path / 'paced')), data_topics(read_bag(tmp_path / 'fast'))) == []


#: the rates the README documents (Hz of sim time) for the sidereal-wind graph
DOCUMENTED_RATES = {'/clock': 100, '/plant/measurement': 200, '/drive/current': 200, '/plant/state': 100,
                    '/drive/state': 100, '/plant/encoder': 20, '/drive/applied_demand': 20,
                    '/position_loop/demand': 10, '/lqg/demand': 20, '/command/reference': 20,
                    '/command/test_input': 20, '/wind/torque': 20, '/plant/status': 1}


def test_outside_subscriber_sees_the_documented_rates(tmp_path, ros_domain):
    """`gmrt rates` (a plain rclpy subscriber in its own process, depth 10) on the default, paced graph:
    every topic on its documented sim-time grid. (Whether such a subscriber keeps up with every message is
    a property of the machine and its load, not of the graph: `gmrt rates` shows the drops, the README
    quotes them; no test bounds them.)"""
    import json
    # the graph runs until the SIGINT below (a 60 s run can end on a loaded machine before `gmrt rates`,
    # which waits for discovery first, has sampled its 6 s)
    up = Up(SCEN / 'sidereal_wind.yaml', '--duration', 300.0, '--domain', ros_domain)
    try:
        assert up.wait_for('nodes up'), ''.join(up.lines)
        res = gmrt('rates', '--duration', 6.0, '--depth', 10, '--json', timeout=90)
        assert res.returncode == 0, res.stderr
    finally:
        up.p.send_signal(signal.SIGINT)
        rc, log = up.finish()
    assert rc == 130, log                  # stopped before its end
    seen = {r['topic']: r for r in json.loads(res.stdout)}
    for topic, hz in DOCUMENTED_RATES.items():
        assert topic in seen, (topic, sorted(seen))
        r = seen[topic]
        grid = (r['received'] + r['dropped'] - 1) / r['span_s']     # the publisher's rate, drops counted back
        assert grid == pytest.approx(hz, rel=0.02), r


def test_ros2_topic_echo_and_hz(ros_domain):
    """The shim's `ros2 topic echo --once` prints a message as YAML; `ros2 topic hz` a wall-clock rate (at the
    default pace about the sim rate, 200 Hz for plant/measurement; a wall-clock figure, so not bounded here)."""
    # long enough that the graph still runs after two discoveries of up to 20 s each (stopped below)
    up = Up(SCEN / 'velocity_step.yaml', '--duration', 300.0, '--domain', ros_domain)
    try:
        assert up.wait_for('nodes up'), ''.join(up.lines)
        # discovery of a new participant can take seconds on a loaded machine: allow it 20 s
        echo = subprocess.run([ROS2, 'topic', 'echo', '/drive/applied_demand', '--once', '--timeout', '20'],
                              capture_output=True, text=True, timeout=60)
        assert echo.returncode == 0 and 'controller: none' in echo.stdout and 'stamp:' in echo.stdout, echo
        hz = subprocess.run([ROS2, 'topic', 'hz', '/plant/measurement', '--duration', '3.5', '--timeout', '20'],
                            capture_output=True, text=True, timeout=60)
        rates = [float(x) for x in re.findall(r'average rate: ([0-9.]+)', hz.stdout)]
        assert rates and rates[-1] > 0.0, hz.stdout + hz.stderr
    finally:
        up.p.send_signal(signal.SIGINT)
        up.finish()
