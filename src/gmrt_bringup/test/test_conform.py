"""`gmrt conform` with the example outside controller (examples/outside_controller/) and broken copies of it
(issue 11): the example passes every row, its demand is in the bag and `gmrt replay` reproduces the plant
bit-identically (feeding the recorded demand); each broken copy fails exactly the rows of its fault, with the
reason. These are also the stamp-rule tests with a live outside controller."""
import re
import sys
from pathlib import Path

from gmrt_bringup.replay import replay

from test_processes import gmrt   # noqa: E402  (the same helpers)

HERE = Path(__file__).resolve().parent
EXAMPLE = HERE.parents[2] / 'examples' / 'outside_controller' / 'g2_controller.py'
BROKEN = HERE / 'broken_controller.py'


def table(stdout: str) -> dict[str, tuple[str, str]]:
    """{row: (pass|FAIL, reason)} of conform's table."""
    out = {}
    for line in stdout.splitlines():
        m = re.match(r'^(.+?)\s{2,}(pass|FAIL)\s*(.*)$', line)
        if m:
            out[m.group(1).strip()] = (m.group(2), m.group(3))
    return out


def test_example_passes_every_row_and_replays(tmp_path):
    res = gmrt('conform', '--keep', tmp_path, '--late-max', 1.0, '--', sys.executable, EXAMPLE, '--name', 'mine',
               timeout=1800)
    rows = table(res.stdout)
    assert set(rows) == {'step', 'late start', 'off-grid stamps', 'early stamps', 'NaN', 'rejected demands',
                         'tracking', 'swap', 'kill', 'late answers (real time)'}, res.stdout + res.stderr
    assert res.returncode == 0 and all(v[0] == 'pass' for v in rows.values()), res.stdout + res.stderr
    # the real-time figure is shown, not bounded here (a wall-clock measure)
    assert re.search(r'\d+ of \d+ demands late', rows['late answers (real time)'][1]), rows
    notes: list[str] = []
    rec, _, diff, _ = replay(tmp_path / 'step', notes=notes)
    assert len(rec['mine/demand']['t']) == 200                     # 20 s at 10 Hz, every tick answered
    assert diff and all(r['identical'] for r in diff), [r for r in diff if not r['identical']]
    assert any(n.startswith('mine: not a controller gmrt replay can run') for n in notes), notes


def test_broken_stamps_and_values_fail_their_rows(tmp_path):
    """Off-grid and early extra demands, NaN answers: the drive rejects them (the run goes on: the real
    answers still come) and conform fails exactly those rows, naming the first offence."""
    res = gmrt('conform', '--rows', 'step,off-grid stamps,early stamps,NaN', '--', sys.executable, BROKEN,
               '--fault', 'offgrid,early,nan', timeout=900)
    rows = table(res.stdout)
    assert res.returncode == 1, res.stdout + res.stderr
    assert rows['step'][0] == 'pass', rows
    assert rows['off-grid stamps'][0] == 'FAIL' and 'is not on the 0.1 s grid' in rows['off-grid stamps'][1], rows
    assert rows['early stamps'][0] == 'FAIL' and 'early stamp' in rows['early stamps'][1], rows
    assert rows['NaN'][0] == 'FAIL' and 'demand nan' in rows['NaN'][1], rows


def test_broken_late_start_and_death_fail_their_rows(tmp_path):
    late = gmrt('conform', '--rows', 'step,late start', '--startup-timeout', 10, '--', sys.executable, BROKEN,
                '--fault', 'late-start', timeout=600)
    rows = table(late.stdout)
    assert late.returncode == 1 and rows['step'][0] == rows['late start'][0] == 'FAIL', late.stdout + late.stderr
    assert 'did not appear within 10 s' in rows['step'][1], rows
    dies = gmrt('conform', '--rows', 'step', '--', sys.executable, BROKEN, '--fault', 'die', timeout=600)
    rows = table(dies.stdout)
    assert dies.returncode == 1 and rows['step'][0] == 'FAIL', dies.stdout + dies.stderr
    assert 'safe stop' in rows['step'][1] and 'mine/demand' in rows['step'][1], rows


def _realtime_run(n_ticks: int, late_ticks: set[int]):
    """A real-time run's bag as the drive records it, made up: NAME (100 ms) drives on 50 ms base ticks; every
    answer comes after its tick began and is applied in a message of its own, the `late_ticks` ones past the
    5 ms deadline."""
    import numpy as np
    from gmrt_bringup.conform import Run
    rows = []                                      # (t s, tick, controller, late, lateness s)
    for j in range(2 * n_ticks):
        rows.append((j * 0.05, j, 'mine', False, 0.0))
        if j % 2 == 0:
            k = j // 2
            lateness = 0.008 if k in late_ticks else 0.002
            rows.append((j * 0.05 + (0.01 if k in late_ticks else 0.005), j, 'mine', k in late_ticks, lateness))
    rows.sort(key=lambda r: r[0])
    ad = {'t': np.array([r[0] for r in rows]), 'tick': np.array([r[1] for r in rows]),
          'controller': np.array([r[2] for r in rows], dtype=object), 'late': np.array([r[3] for r in rows]),
          'lateness': np.array([r[4] for r in rows]), 'demand': np.zeros(len(rows))}
    demand = {'t': np.arange(n_ticks) * 0.1, 'demand': np.zeros(n_ticks)}
    return Run('realtime', 0, '', {'drive/applied_demand': ad, 'mine/demand': demand})


def test_realtime_row_counts_against_the_controllers_own_demands(tmp_path):
    """Issue 11: the real-time row's fraction is of NAME's own demands (one per tick of its period), not of
    every drive/applied_demand message (one per base tick plus one per applied answer: 3 per demand here, so
    5 late of 20 read as 5 of 60, 8.3 %)."""
    from gmrt_bringup.conform import Battery
    run = _realtime_run(20, {1, 4, 9, 12, 17})
    fail = Battery(['true'], 'mine', tmp_path, 30.0, 0.05).realtime_row(run)
    assert fail.startswith('5 of 20 demands late (25.0 %, at most 5 %; worst 8.0 ms'), fail
    ok = Battery(['true'], 'mine', tmp_path, 30.0, 0.25).realtime_row(run)
    assert ok.startswith('measured: 5 of 20 demands late (25.0 %'), ok


def test_controller_that_exits_at_once_is_one_line(tmp_path):
    """Issue 11: a controller that exits at once stops the battery as soon as it has exited (it waited out the
    start-up timeout, then ended in a KeyError traceback): one line with its status, that it never published
    and its last output line; exit 1; only the first run was started."""
    res = gmrt('conform', '--', sys.executable, '-c', "import sys; print('no gains file'); sys.exit(3)",
               timeout=600)
    assert res.returncode == 1 and 'Traceback' not in res.stdout + res.stderr, res.stdout + res.stderr
    last = res.stderr.strip().splitlines()[-1]
    assert re.fullmatch(r'gmrt conform: mine: the controller exited with status 3, [\d.]+ s after it was started, '
                        r'before it published mine/demand; its last output line: no gains file', last), last
    assert 'conform: run step' in res.stderr and 'conform: run tracking' not in res.stderr, res.stderr
    assert res.stdout == '', res.stdout


def test_sigterm_stops_the_runs_and_removes_the_temp_dir(tmp_path):
    """Issue 11: SIGTERM of `gmrt conform` mid-run: the graph and the controller are stopped, the temporary
    directory is removed, one line, exit 143 (it left the directory behind)."""
    import os
    import shutil
    import signal
    import subprocess
    import time

    import yaml

    from gmrt_common.domain import lock_dir
    ctl = tmp_path / 'ctl' / 'g2_controller.py'          # a copy: its processes are found by this path
    ctl.parent.mkdir()
    shutil.copy(EXAMPLE, ctl)
    tmp = tmp_path / 'tmp'
    tmp.mkdir()
    env = {**os.environ, 'TMPDIR': str(tmp), 'GMRT_DOMAIN_LOCKS': str(lock_dir())}   # the machine's domain locks
    p = subprocess.Popen([sys.executable, '-m', 'gmrt_analysis.cli', 'conform', '--rows', 'step', '--',
                          sys.executable, str(ctl)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         cwd=HERE.parents[2], env=env)
    pids = None
    for _ in range(1200):                                  # until the graph and the controller run
        dirs = list(tmp.glob('gmrt-conform-*'))
        if dirs and (dirs[0] / 'step.logs' / 'pids.yaml').exists() and (dirs[0] / 'step.controller.log').exists():
            pids = yaml.safe_load((dirs[0] / 'step.logs' / 'pids.yaml').read_text())
            if pids and len(pids) >= 5:
                break
        assert p.poll() is None, p.communicate()
        time.sleep(0.1)
    assert pids, 'the step run did not start'
    time.sleep(2.0)
    p.send_signal(signal.SIGTERM)
    out, err = p.communicate(timeout=300)
    assert p.returncode == 143, err
    assert err.strip().splitlines()[-1] == ('gmrt conform: stopped by SIGTERM; the runs were stopped and their '
                                            'files removed'), err
    assert 'Traceback' not in out + err, err
    assert list(tmp.glob('gmrt-conform-*')) == [], list(tmp.iterdir())

    def alive(pid):
        try:
            return Path(f'/proc/{pid}/stat').read_text().split()[2] != 'Z'
        except OSError:
            return False
    assert not [n for n, pid in pids.items() if alive(pid)], pids
    def cmdline(d):
        try:
            return (d / 'cmdline').read_bytes()
        except OSError:
            return b''
    mine = [d.name for d in Path('/proc').iterdir() if d.name.isdigit() and str(ctl).encode() in cmdline(d)
            and alive(d.name)]
    assert mine == [], mine


def _events(*rows):
    """A bag's /events: rows of (kind, topic, reason, count)."""
    import numpy as np
    return {'kind': np.array([r[0] for r in rows], dtype=object), 'topic': np.array([r[1] for r in rows], dtype=object),
            'reason': np.array([r[2] for r in rows], dtype=object), 'count': np.array([r[3] for r in rows])}


def test_rows_without_any_demand_fail_with_no_evidence(tmp_path):
    """D1: a controller that never published in the run (it started 45 s late): the off-grid, early-stamp, NaN
    and rejected-demand rows had nothing to judge and said pass; now each fails, saying there was no demand."""
    from gmrt_bringup.conform import Battery, Run
    run = _realtime_run(20, set())
    del run.bag['mine/demand']
    run.name, run.console = 'step', "gmrt up: mine did not appear within 30 s\n"
    bat = Battery(['true'], 'mine', tmp_path, 30.0, 0.05)
    rows = bat.judge(['off-grid stamps', 'early stamps', 'NaN', 'rejected demands'], {'step': run})
    for row, ok, why in rows:
        assert not ok and why.startswith('no evidence: no demand on mine/demand in this run (step)'), rows
        assert 'did not appear within 30 s' in why, rows
    # with the demand there and clean, the same rows pass
    rows = bat.judge(['off-grid stamps', 'early stamps', 'NaN', 'rejected demands'],
                     {'step': _realtime_run(20, set())})
    assert all(ok and why == '' for _, ok, why in rows), rows


def test_realtime_row_fails_on_a_safe_stop_and_on_too_few_demands(tmp_path):
    """D2: a controller killed at 3 s of an 8 s real-time run: 30 mine/demand, then the drive's safe stop drives
    the ticks. The row counted the applied ticks and passed ('0 of 80 demands late'); now it fails with the
    counts. Fewer demands than ticks without a safe stop fails too, naming the count."""
    import numpy as np
    from gmrt_bringup.conform import Battery
    bat = Battery(['true'], 'mine', tmp_path, 30.0, 0.05)
    run = _realtime_run(80, set())
    ad = run.bag['drive/applied_demand']
    ad['controller'][np.asarray(ad['t']) >= 3.0 - 1e-9] = 'safe_stop'
    run.bag['mine/demand'] = {k: v[:30] for k, v in run.bag['mine/demand'].items()}
    why = bat.realtime_row(run)
    assert why == ('safe stop at 3.00 s (lost controller): 30 mine/demand for 80 ticks of its period; nothing to '
                   'measure'), why
    assert not bat.judge(['late answers (real time)'], {'realtime': run})[0][1]
    few = _realtime_run(80, set())
    few.bag['mine/demand'] = {k: v[:30] for k, v in few.bag['mine/demand'].items()}
    why = bat.realtime_row(few)
    assert why and not why.startswith('measured') and '80' in why, why


def test_rejected_demands_row_quotes_the_drives_reason(tmp_path):
    """D4: a controller that fills its Demand's `controller` field wrongly ('bogus'): the drive rejects every
    demand (gmrt up exits 3) but every row passed. The 'rejected demands' row fails on any rejection of NAME's
    demands, whatever the reason, quoting it: from /events in the bag, or from gmrt up's summary."""
    from gmrt_bringup.conform import Battery
    bat = Battery(['true'], 'mine', tmp_path, 30.0, 0.05)
    reason = ("mine/demand: controller field 'bogus' on mine/demand: expected 'mine' (each controller publishes "
              "<its name>/demand)")
    run = _realtime_run(20, set())
    run.name = 'step'
    run.bag['events'] = _events(('rejected', 'mine/demand', reason, 1), ('rejected', 'mine/demand', reason, 9))
    (row, ok, why), = bat.judge(['rejected demands'], {'step': run})
    assert not ok and why == f'the drive rejected 10 demand(s); first: step: {reason}', why
    quiet = _realtime_run(20, set())
    quiet.name = 'step'
    quiet.console = ('rejected input messages (node, topic, count):\n'
                     '    drive          mine/demand                  20\n'
                     f'    last reason at drive: {reason}\n')
    (row, ok, why), = bat.judge(['rejected demands'], {'step': quiet})
    assert not ok and why == f'the drive rejected 20 demand(s); first: step: {reason}', why
    # another input's rejection is not NAME's
    other = _realtime_run(20, set())
    other.bag['events'] = _events(('rejected', 'wind/torque', 'wind/torque: NaN', 1))
    assert bat.judge(['rejected demands'], {'step': other})[0][1]


def test_rows_empty_is_refused_and_duplicates_run_once():
    """D5: `--rows ''` ran the whole battery and `--rows step,step` ran step twice."""
    from gmrt_bringup.conform import ROWS, parse_rows
    assert parse_rows('step,step') == (['step'], '')
    assert parse_rows('NaN, step,NaN') == (['NaN', 'step'], '')
    assert parse_rows(None) == (list(ROWS), '')
    for text in ('', ',', ' , '):
        rows, why = parse_rows(text)
        assert rows == [] and why.startswith(f'--rows {text!r} names no row; give one or more of: step,'), why
    res = gmrt('conform', '--rows', '', '--', sys.executable, EXAMPLE, timeout=120)
    assert res.returncode == 2 and res.stdout == '', res.stdout + res.stderr
    assert res.stderr.strip().splitlines() == ["gmrt conform: --rows '' names no row; give one or more of: "
                                               + ', '.join(ROWS) + ' (or leave --rows out for all)'], res.stderr


def test_broken_controller_field_fails_the_rejected_demands_row(tmp_path):
    """D4 with a live controller: every Demand names 'bogus'; the drive rejects them all and conform's
    'rejected demands' row fails quoting the drive's reason (it passed every row before)."""
    res = gmrt('conform', '--rows', 'step,rejected demands', '--startup-timeout', 60, '--', sys.executable, BROKEN,
               '--fault', 'bogus-name', timeout=900)
    rows = table(res.stdout)
    assert res.returncode == 1 and 'Traceback' not in res.stdout + res.stderr, res.stdout + res.stderr
    assert rows['rejected demands'][0] == 'FAIL', rows
    assert "controller field 'bogus' on mine/demand: expected 'mine'" in rows['rejected demands'][1], rows


def test_live_no_evidence_and_realtime_death_fail_with_the_counts(tmp_path):
    """D1 and D2 with a live controller: one that starts after the graph gave up leaves the stamp and NaN rows
    without evidence (they said pass); one that dies at 5 s of a real-time run ends in the drive's safe stop and
    the real-time row fails with its demand count (it said '0 of N demands late')."""
    late = gmrt('conform', '--rows', 'off-grid stamps,early stamps,NaN', '--startup-timeout', 10, '--',
                sys.executable, BROKEN, '--fault', 'late-start', timeout=600)
    rows = table(late.stdout)
    assert late.returncode == 1 and set(rows) == {'off-grid stamps', 'early stamps', 'NaN'}, late.stdout + late.stderr
    for row, (result, why) in rows.items():
        assert result == 'FAIL' and why.startswith('no evidence: no demand on mine/demand in this run (step)'), rows
    dies = gmrt('conform', '--rows', 'late answers (real time)', '--late-max', 1.0, '--', sys.executable, BROKEN,
                '--fault', 'die', timeout=600)
    rows = table(dies.stdout)
    assert dies.returncode == 1 and 'Traceback' not in dies.stdout + dies.stderr, dies.stdout + dies.stderr
    result, why = rows['late answers (real time)']
    assert result == 'FAIL' and re.match(r'safe stop at [\d.]+ s \(lost controller\): (\d+) mine/demand for (\d+) '
                                         r'ticks of its period; nothing to measure$', why), rows
    sent, ticks = map(int, re.match(r'.*: (\d+) mine/demand for (\d+) ticks', why).groups())
    assert sent < ticks, why
