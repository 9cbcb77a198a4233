"""`gmrt doctor-bench` (independent truth) on the sweep engine: the same rows serially and on two
Dask workers, a kept DIR resumed (rows.jsonl, and the rows an interrupted sweep saved in DIR/sweep/).

Two short cases of the plan --cases 6 --seed 0 (1: a 32 ms current-command delay on the composite
test; 2: a null position ramp), each diagnosed with one process.
"""
import json

import pytest

BENCH = ['--cases', '6', '--seed', '0', '--doctor-jobs', '1']
#: the fields that depend on when and where a case ran
TIMING = ('seconds', 'truth_seconds')


def _rows(keep):
    out = {}
    for line in (keep / 'rows.jsonl').read_text().splitlines():
        r = json.loads(line)
        if (r.pop('seed'), r.pop('n')) == (0, 6):
            out[r['case']] = {k: v for k, v in r.items() if k not in TIMING}
    return out


def _cases(capsys):
    return {r['case']: {k: v for k, v in r.items() if k not in TIMING}
            for r in json.loads(capsys.readouterr().out)['cases_detail']}


@pytest.fixture(scope='module')
def serial_keep(tmp_path_factory):
    """Case 1 alone serially, then cases 1-2 on the same DIR (1 resumed, 2 run): the kept DIR."""
    from gmrt_doctor.bench import main
    keep = tmp_path_factory.mktemp('bench') / 'serial'
    assert main(BENCH + ['--only', '1', '--engine', 'serial', '--keep', str(keep), '--json']) == 0
    assert sorted(_rows(keep)) == [1]
    assert main(BENCH + ['--only', '1-2', '--engine', 'serial', '--keep', str(keep), '--json']) == 0
    return keep


def test_same_rows_serially_and_on_two_workers(serial_keep, tmp_path, capsys):
    from gmrt_doctor.bench import main
    capsys.readouterr()
    assert main(BENCH + ['--only', '1-2', '--jobs', '2', '--keep', str(tmp_path), '--json']) == 0
    dask = _cases(capsys)
    assert sorted(dask) == [1, 2]
    assert dask == _rows(serial_keep) == _rows(tmp_path)
    assert dask[1]['verdict'] == 'delay' and dask[2]['category'] == 'none'
    assert not (tmp_path / 'sweep').exists()        # the sweep's rows are in rows.jsonl once it ends
    assert sorted(p.name for p in tmp_path.glob('case*')) == ['case001', 'case002']


def test_a_kept_dir_resumes_without_diagnosing(serial_keep, capsys):
    """The finished DIR (rows.jsonl only, as the code before the engine left it) is read, not rerun."""
    from gmrt_doctor.bench import main
    lines = (serial_keep / 'rows.jsonl').read_text()
    capsys.readouterr()
    assert main(BENCH + ['--only', '1-2', '--engine', 'serial', '--keep', str(serial_keep), '--json']) == 0
    assert _cases(capsys) == _rows(serial_keep)
    assert (serial_keep / 'rows.jsonl').read_text() == lines
    assert main(BENCH + ['--keep', str(serial_keep), '--partial', '--markdown']) == 0
    assert capsys.readouterr().out.count('(1 of 1)') == 2        # the single effect and the null case


def test_rows_an_interrupted_sweep_saved_are_resumed(serial_keep, tmp_path, capsys):
    """DIR/sweep/ holding case 2's row (a sweep stopped before its rows reached rows.jsonl): --partial
    counts it, a rerun moves it to rows.jsonl and diagnoses nothing."""
    import gmrt_truth
    from gmrt_sweep.store import Store
    from gmrt_sweep.tasks import Row
    from gmrt_doctor.bench import main
    from gmrt_doctor.bench_sweep import bench_sweep
    line = next(ln for ln in (serial_keep / 'rows.jsonl').read_text().splitlines() if json.loads(ln)['case'] == 2)
    row = json.loads(line)
    plan = gmrt_truth.draw_bench(6, 0)
    sw = bench_sweep(plan, [2], 0, 'unused.yaml', str(tmp_path), True, 1)
    st = Store(tmp_path / 'sweep', sw)
    st.add([Row(0, 'case002', {'row_json': line, 'verdict': row['verdict'], 'right': row['right'],
                               'seconds': row['seconds']}, 1.0)], 'test')
    st.flush()
    capsys.readouterr()
    assert main(BENCH + ['--keep', str(tmp_path), '--partial', '--json']) == 0
    assert _cases(capsys) == {2: _rows(serial_keep)[2]}
    assert main(BENCH + ['--only', '2', '--engine', 'serial', '--keep', str(tmp_path), '--json']) == 0
    assert _cases(capsys) == {2: _rows(serial_keep)[2]}
    assert _rows(tmp_path) == {2: _rows(serial_keep)[2]} and not (tmp_path / 'sweep').exists()
    assert not list(tmp_path.glob('case*'))          # nothing diagnosed


def test_engine_options_of_the_bench(tmp_path, capsys):
    from gmrt_doctor.bench import main
    for argv, what in ((['--jobs', '2', '--engine', 'serial'], '--engine serial'),
                       (['--doctor-jobs', '2', '--engine', 'dask'], 'cannot start processes'),
                       (['--jobs', '2', '--workers', '3'], 'give one'),
                       (['--scheduler', 'nonsense'], 'tcp://HOST:PORT')):
        assert main(['--cases', '6', '--keep', str(tmp_path / 'k')] + argv) == 2, argv
        err = capsys.readouterr().err
        assert what in err and len(err.strip().splitlines()) == 1 and 'Traceback' not in err
    assert not (tmp_path / 'k').exists()
