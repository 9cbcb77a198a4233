"""The sweep engine: seeds, determinism whatever the worker count, Parquet schema, resume,
errors, how the embedded cluster's workers start. Tiny sweeps (the demo run function); two tests
start LocalClusters (1 spawned and 2 forked workers; 1 forked worker)."""
import sys
import types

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
    from gmrt_sweep.forking import choose_start
    res = [run_sweep(sw, tmp_path / name, eng, progress=False)
           for name, eng in (('serial', Engine('serial')), ('one', Engine('dask', workers=1, start='spawn')),
                             ('two', Engine('dask', workers=2)))]
    # spawned workers, and forked ones where a fork is safe (not with rclpy loaded by another test)
    assert [r.start_method for r in res] == ['', 'spawn', choose_start('auto')[0]]
    tables = [result_columns(r.table) for r in res]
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


def _inside_worker():
    import signal
    from gmrt_sweep.forking import blas_threads

    def kind(h):
        return getattr(getattr(h, 'func', h), '__name__', str(h))
    return (set(blas_threads().values()), kind(signal.getsignal(signal.SIGINT)),
            signal.getsignal(signal.SIGTERM) == signal.SIG_DFL, 'gmrt_sweep.demo' in sys.modules)


def test_forked_workers_start_as_spawned_ones_would():
    """One BLAS thread, a spawned worker's signal handlers (not this process's SIGTERM handler), and the
    run function's module imported before the fork."""
    import signal
    from gmrt_sweep.forking import choose_start
    if choose_start('fork')[0] != 'fork':
        pytest.skip('no fork here (not Linux)')
    if 'rclpy' in sys.modules:
        pytest.skip('rclpy is loaded in this test process: a fork would copy its threads')

    def term(signum, frame):        # what gmrt doctor --fleet does
        raise KeyboardInterrupt
    seen = {}
    old = signal.signal(signal.SIGTERM, term)
    try:
        for start in ('spawn', 'fork'):
            sys.modules.pop('gmrt_sweep.demo', None)
            with Engine('dask', workers=1, start=start).open(FN) as ex:
                assert ex.start_method == start
                (seen[start],) = ex.client.run(_inside_worker).values()
    finally:
        signal.signal(signal.SIGTERM, old)
    assert signal.getsignal(signal.SIGTERM) is old
    threads, sigint, sigterm_default, imported = seen['fork']
    assert threads == {1} and sigterm_default and imported
    assert seen['spawn'][:3] == seen['fork'][:3]      # the same BLAS threads and signal handling
    assert not seen['spawn'][3]                       # a spawned worker imports the run function at its first task


def test_a_fork_is_not_used_where_it_is_unsafe(monkeypatch):
    from gmrt_sweep.executors import DaskExecutor
    from gmrt_sweep.forking import choose_start
    import dask
    assert choose_start('spawn') == ('spawn', 'asked for')
    monkeypatch.setitem(sys.modules, 'rclpy', types.ModuleType('rclpy'))
    method, why = choose_start('auto')
    assert method == 'spawn' and 'rclpy' in why
    monkeypatch.delitem(sys.modules, 'rclpy')
    monkeypatch.setattr(sys, 'platform', 'darwin')
    assert choose_start('auto')[0] == 'spawn' and choose_start('fork')[0] == 'spawn'
    monkeypatch.undo()
    with dask.config.set({'distributed.worker.multiprocessing-method': 'forkserver'}):
        assert choose_start('auto')[0] == 'forkserver'      # what the user configured stays
    monkeypatch.setenv('GMRT_SWEEP_START', 'spawn')
    assert DaskExecutor(workers=1).start == 'spawn'
    monkeypatch.setenv('GMRT_SWEEP_START', 'thread')
    with pytest.raises(SweepError, match="GMRT_SWEEP_START or Engine.start"):
        DaskExecutor(workers=1)
