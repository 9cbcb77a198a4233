"""The sweep engine: seeds, determinism whatever the worker count, Parquet schema, resume,
errors. Tiny sweeps (the demo run function); one test starts LocalClusters of 1 and 2 workers."""
import numpy as np
import pyarrow as pa
import pytest

from gmrt_sweep import Case, Engine, Interrupted, Sweep, SweepError, read_results, run_seed, run_sweep
from gmrt_sweep.executors import SerialExecutor
from gmrt_sweep.tasks import plan_tasks

FN = 'gmrt_sweep.demo:noise_stats'


def demo(n=12, **kw):
    cases = [Case(f'c{i}', {'n': 50 + i, 'scale': 1.0 + 0.5 * i, 'label': f'g{i // 4}'}, group=f'g{i // 4}', **kw)
             for i in range(n)]
    return Sweep('demo', FN, cases, seed=7)


def result_columns(t: pa.Table) -> pa.Table:
    return t.drop_columns(['_run_s', '_worker'])


def test_run_seed_is_spawn():
    kids = np.random.SeedSequence(7).spawn(5)
    for i, k in enumerate(kids):
        assert np.array_equal(run_seed(7, (i,)).generate_state(4), k.generate_state(4))
    # a nested key is the child of a child
    assert np.array_equal(run_seed(7, (1, 3)).generate_state(4),
                          np.random.SeedSequence(7).spawn(2)[1].spawn(4)[3].generate_state(4))


def test_parquet_schema_and_values(tmp_path):
    r = run_sweep(demo(), tmp_path / 's', Engine('serial'), progress=False)
    t = r.table
    assert t.num_rows == 12 and r.ran == 12 and r.resumed == 0
    sch = t.schema
    assert sch.field('_index').type == pa.int64() and sch.field('_key').type == pa.string()
    assert sch.field('n').type == pa.int64() and sch.field('scale').type == pa.float64()
    assert sch.field('label').type == pa.string()
    assert sch.field('rms').type == pa.float64() and sch.field('n_used').type == pa.int64()
    assert sch.field('positive').type == pa.bool_()
    assert sch.field('first').type == pa.list_(pa.float64())
    assert sch.field('_seed').type == pa.string() and sch.field('_run_s').type == pa.float64()
    assert t.column('_index').to_pylist() == list(range(12))
    assert t.column('_seed').to_pylist()[3] == '7/3'
    # the values are the run function's for the case's SeedSequence
    rng = np.random.default_rng(np.random.SeedSequence(7).spawn(12)[5])
    x = 3.5 * rng.standard_normal(55)
    assert t.column('rms').to_pylist()[5] == float(np.sqrt(np.mean(x ** 2)))
    assert t.column('first').to_pylist()[5] == x[:4].tolist()
    assert (tmp_path / 's' / 'results.parquet').exists() and not list((tmp_path / 's').glob('part-*'))


def test_same_numbers_with_1_and_2_workers_and_serially(tmp_path):
    """The wind study's own run function: three controllers in two gusts, 40 s each."""
    from gmrt_study.bench import bench_cases
    sw = Sweep('det', 'gmrt_study.runs:run_case', bench_cases(6, 40.0), seed=3)
    tables = [result_columns(run_sweep(sw, tmp_path / name, eng, progress=False).table)
              for name, eng in (('serial', Engine('serial')), ('one', Engine('dask', workers=1)),
                                ('two', Engine('dask', workers=2)))]
    assert tables[0].equals(tables[1]) and tables[0].equals(tables[2])
    assert len(set(tables[0].column('rms_arcsec').to_pylist())) == 6     # six different runs


def test_resume_after_interruption(tmp_path):
    sw = demo()
    full = result_columns(run_sweep(sw, tmp_path / 'full', Engine('serial'), progress=False).table)

    class Stops(SerialExecutor):
        def run(self, fn, root, tasks):
            for k, res in enumerate(super().run(fn, root, tasks)):
                if k == 2:
                    raise KeyboardInterrupt
                yield res

    with pytest.raises(Interrupted, match='run the same command again'):
        run_sweep(sw, tmp_path / 'cut', Stops(), progress=False, flush_seconds=0.0)
    saved = read_results(tmp_path / 'cut')
    assert 0 < saved.num_rows < 12
    r = run_sweep(sw, tmp_path / 'cut', Engine('serial'), progress=False)
    assert r.resumed == saved.num_rows and r.ran == 12 - saved.num_rows
    assert result_columns(r.table).equals(full)
    again = run_sweep(sw, tmp_path / 'cut', Engine('serial'), progress=False)
    assert again.ran == 0 and result_columns(again.table).equals(full)


def test_another_sweep_in_the_folder_is_refused(tmp_path):
    run_sweep(demo(4), tmp_path / 's', Engine('serial'), progress=False)
    with pytest.raises(SweepError, match='holds another sweep'):
        run_sweep(demo(5), tmp_path / 's', Engine('serial'), progress=False)


def test_a_failing_run_stops_the_sweep_and_keeps_the_rest(tmp_path):
    cases = [Case(f'c{i}', {'n': 10, 'fail': i == 3}, group='a') for i in range(6)]
    with pytest.raises(SweepError, match="run 'c3' failed: ValueError: asked to fail"):
        run_sweep(Sweep('f', FN, cases), tmp_path / 'f', Engine('serial', tasks_per_worker=6), progress=False)
    assert read_results(tmp_path / 'f').column('_key').to_pylist() == ['c0', 'c1', 'c2']


def test_bad_sweeps_are_refused_with_the_case_named(tmp_path):
    with pytest.raises(SweepError, match="'module:function'"):
        Sweep('x', 'nocolon', [Case('a', {'n': 1})]).validate()
    with pytest.raises(SweepError, match='cannot import'):
        Sweep('x', 'no_such_module_zz:f', [Case('a', {'n': 1})]).validate()
    with pytest.raises(SweepError, match="case 'a': spec field 'v' is list"):
        Sweep('x', FN, [Case('a', {'v': [1, 2]})]).validate()
    with pytest.raises(SweepError, match='keys must be unique'):
        Sweep('x', FN, [Case('a', {'n': 1}), Case('a', {'n': 2})]).validate()
    with pytest.raises(SweepError, match='seed_key'):
        Sweep('x', FN, [Case('a', {'n': 1}, seed_key=(-1,))]).validate()


def test_a_scheduler_that_does_not_answer(tmp_path):
    eng = Engine('dask', scheduler='tcp://127.0.0.1:9', connect_timeout=1.0)
    with pytest.raises(SweepError, match='no Dask scheduler answers at tcp://127.0.0.1:9'):
        run_sweep(demo(2), tmp_path / 's', eng, progress=False)


def test_tasks_keep_groups_together_and_go_largest_first():
    sw = demo(12)
    tasks = plan_tasks(sw, list(range(12)), workers=2, tasks_per_worker=2)
    for t in tasks:
        assert len({sw.cases[it.index].group for it in t}) == 1
    sizes = [len(t) for t in tasks]
    assert sizes == sorted(sizes, reverse=True) and sum(sizes) == 12
