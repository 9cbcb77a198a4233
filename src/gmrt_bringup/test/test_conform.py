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
    assert set(rows) == {'step', 'late start', 'off-grid stamps', 'early stamps', 'NaN', 'tracking', 'swap', 'kill',
                         'late answers (real time)'}, res.stdout + res.stderr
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
