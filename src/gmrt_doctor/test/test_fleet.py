"""`gmrt doctor DIR --fleet`: one diagnosis per antenna's recording on the sweep engine.

Three 20 s velocity steps (a nominal antenna, one with 2.6x the Coulomb friction, one
recording that is not a bag), the library restricted to two families and one effect, so
that the whole file stays short; the doctor itself is proven elsewhere.
"""
import json
import shutil

import numpy as np
import pytest

from gmrt_common.params import replace

ONLY = ['--only', 'coulomb_friction,delay', '--max-effects', '1']


@pytest.fixture(scope='module', autouse=True)
def _one_blas_thread():
    from gmrt_doctor.threads import single_threaded_blas
    single_threaded_blas()


@pytest.fixture(scope='module')
def fleet_dir(tmp_path_factory, azimuth):
    """recs/C00 (nominal), recs/C01 (friction T_c 3 N m), recs/C02 (a metadata.yaml that is not rosbag2's)."""
    from gmrt_doctor.bagio import write_recording
    from gmrt_doctor.truth import synthesize
    d = tmp_path_factory.mktemp('fleet')
    recs = d / 'recs'
    recs.mkdir()
    write_recording(synthesize(azimuth, 'velocity_step', np.random.default_rng(1)), recs / 'C00')
    truth = replace(azimuth, {'effects.coulomb_friction.T_c': 3.0, 'effects.coulomb_friction.T_s': 3.0})
    write_recording(synthesize(truth, 'velocity_step', np.random.default_rng(2)), recs / 'C01')
    (recs / 'C02').mkdir()
    (recs / 'C02' / 'metadata.yaml').write_text('not: a bag\n')
    return d


@pytest.fixture(scope='module')
def serial_run(fleet_dir, config_dir):
    """The fleet on the serial engine: (exit status, OUT)."""
    from gmrt_doctor.cli import main
    out = fleet_dir / 'out-serial'
    rc = main([str(fleet_dir / 'recs'), '--fleet', '--model', str(config_dir / 'azimuth.yaml'), '--out', str(out),
               '--engine', 'serial', *ONLY])
    return rc, out


def _antennas(out, drop=('seconds', 'model', 'outputs')):
    js = json.loads((out / 'fleet.json').read_text())
    return [{k: v for k, v in a.items() if k not in drop} for a in js['antennas']]


def _table_without_seconds(out):
    return [line.rsplit('|', 2)[0] for line in (out / 'fleet.md').read_text().splitlines()]


def test_fleet_is_diagnose_on_each_and_a_bad_recording_is_one_row(serial_run, fleet_dir, azimuth):
    from gmrt_doctor.bagio import read_recording
    from gmrt_doctor.cli import candidates
    from gmrt_doctor.diagnose import diagnose
    rc, out = serial_run
    assert rc == 1                                  # one antenna refused
    ants = {a['antenna']: a for a in json.loads((out / 'fleet.json').read_text())['antennas']}
    assert sorted(ants) == ['C00', 'C01', 'C02']
    for name in ('C00', 'C01'):
        d = diagnose(read_recording(fleet_dir / 'recs' / name), azimuth, candidates=candidates(ONLY[1]), jobs=1,
                     max_effects=1)
        a = ants[name]
        assert a['error'] is None and a['verdict'] == d.verdict
        assert [(e['effect'], e['form'], e['params']) for e in a['effects']] == \
            [(e.hypothesis.effect, e.hypothesis.form, e.params) for e in d.effects]
        assert {f.name for f in (out / name).iterdir()} == {'diagnosis.json', 'model.yaml', 'report.html'}
        assert json.loads((out / name / 'diagnosis.json').read_text())['verdict'] == d.verdict
    assert ants['C00']['verdict'] == 'none' and ants['C01']['verdict'] == 'coulomb_friction'
    bad = ants['C02']
    assert bad['verdict'] == 'error' and 'C02' in bad['error'] and 'not a readable bag' in bad['error']
    assert '\n' not in bad['error'] and not (out / 'C02').exists()
    md = (out / 'fleet.md').read_text()
    assert md.startswith('| antenna | verdict | effects found (parameters) | explained | seconds |')
    assert '| C02 | error |' in md and 'coulomb_friction/' in md
    assert not list(out.glob('.*.tmp'))


def test_same_table_on_two_dask_workers_and_per_antenna_configs(serial_run, fleet_dir, config_dir, capsys):
    """Two Dask workers, --model a folder of <antenna>.yaml: the same rows as serially (bar the seconds);
    then the same command again resumes (nothing diagnosed)."""
    from gmrt_doctor.cli import main
    models = fleet_dir / 'models'
    models.mkdir(exist_ok=True)
    for name in ('C00', 'C01', 'C02'):
        shutil.copy(config_dir / 'azimuth.yaml', models / f'{name}.yaml')
    out = fleet_dir / 'out-dask'
    argv = [str(fleet_dir / 'recs'), '--fleet', '--model', str(models), '--out', str(out), '--workers', '2', *ONLY]
    assert main(argv) == 1
    assert _antennas(out) == _antennas(serial_run[1])
    assert _table_without_seconds(out) == _table_without_seconds(serial_run[1])
    assert json.loads((out / 'fleet.json').read_text())['antennas'][0]['model'] == str((models / 'C00.yaml').resolve())
    first = (out / 'C01' / 'diagnosis.json').stat().st_mtime_ns
    capsys.readouterr()
    assert main(argv + ['--quiet']) == 1            # resumed: the diagnosed antennas are not run again
    assert '2 resumed' in capsys.readouterr().out
    assert (out / 'C01' / 'diagnosis.json').stat().st_mtime_ns == first
    assert _antennas(out) == _antennas(serial_run[1])


def test_a_missing_antenna_config_is_refused_naming_it(fleet_dir, config_dir, tmp_path, capsys):
    from gmrt_doctor.cli import main
    models = tmp_path / 'models'
    models.mkdir()
    for name in ('C00', 'C02'):
        shutil.copy(config_dir / 'azimuth.yaml', models / f'{name}.yaml')
    out = tmp_path / 'out'
    assert main([str(fleet_dir / 'recs'), '--fleet', '--model', str(models), '--out', str(out), *ONLY]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and 'Traceback' not in err
    assert str(fleet_dir / 'recs' / 'C01') in err and str(models / 'C01.yaml') in err
    assert not out.exists()


def test_fleet_bad_folders_are_one_line_exit_2(fleet_dir, config_dir, tmp_path, capsys):
    from gmrt_doctor.cli import main
    cfg = str(config_dir / 'azimuth.yaml')
    (tmp_path / 'empty').mkdir()
    (tmp_path / 'a_file').write_text('')
    cases = {str(tmp_path / 'a_file'): 'not a folder', str(tmp_path / 'nothing'): 'not a folder',
             str(tmp_path / 'empty'): 'no recordings in it',
             str(fleet_dir / 'recs' / 'C00'): 'one recording (a bag)'}
    for folder, what in cases.items():
        out = tmp_path / 'out'
        assert main([folder, '--fleet', '--model', cfg, '--out', str(out)]) == 2, folder
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and what in err and folder in err and 'Traceback' not in err, err
        assert not out.exists()
    bad = tmp_path / 'bad.yaml'
    bad.write_text('{not yaml')
    assert main([str(fleet_dir / 'recs'), '--fleet', '--model', str(bad), '--out', str(tmp_path / 'out')]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and 'bad.yaml' in err and not (tmp_path / 'out').exists()
    # the engine's options belong to --fleet; one recording is diagnosed as before
    assert main([str(fleet_dir / 'recs' / 'C00'), '--model', cfg, '--out', str(tmp_path / 'o'), '--engine',
                 'serial']) == 2
    assert '--fleet' in capsys.readouterr().err and not (tmp_path / 'o').exists()
    # the outputs over or among the recordings (OUT/<antenna>/ would replace the antenna's bag), and a
    # test kind that is not one: refused before anything runs, the recordings untouched
    recs = fleet_dir / 'recs'
    before = sorted(str(p.relative_to(recs)) for p in recs.rglob('*'))
    for out, what in ((recs, 'into the folder of recordings'), (recs / 'results', 'into the folder of recordings'),
                      (fleet_dir, 'around the folder of recordings')):
        assert main([str(recs), '--fleet', '--model', cfg, '--out', str(out)]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and what in err and 'give a folder outside it' in err, err
    assert main([str(recs), '--fleet', '--model', cfg, '--out', str(tmp_path / 'o'), '--test', 'bogus']) == 2
    assert "--test 'bogus': not a test kind" in capsys.readouterr().err and not (tmp_path / 'o').exists()
    assert sorted(str(p.relative_to(recs)) for p in recs.rglob('*')) == before
