"""`gmrt design ... --json`, `gmrt report chapter3`, the comparison table."""
import json
import math

import numpy as np

from gmrt_lqg import cli
from gmrt_lqg.compare import compare_controllers
from gmrt_lqg.report import SEED, report_chapter3, seed_Ke

from lqg_testlib import config, within_seed


def _run(capsys, *argv):
    rc = cli.main(list(argv))
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_design_json_keys_and_gains(capsys):
    rc, out, _ = _run(capsys, 'lqr', '--config', str(config('seed/lqr.yaml')), '--json')
    r = json.loads(out)
    assert rc == 0 and within_seed(r['K'], SEED['K']) == [] and r['riccati_residual'] < 1e-9
    rc, out, _ = _run(capsys, 'lqtr', '--config', str(config('seed/lqtr.yaml')), '--json')
    r = json.loads(out)
    assert within_seed(r['K1'], SEED['K1']) == [] and within_seed(r['K2'], SEED['K2']) == []
    assert len(r['poles']) == 10 and all(re < 0 for re, _ in r['poles'])
    rc, out, _ = _run(capsys, 'estimator', '--config', str(config('seed/lqtr.yaml')), '--json')
    r = json.loads(out)
    Ke = np.array(r['Ke'])
    assert Ke.shape == (10, 3) and within_seed(Ke, seed_Ke()) == []
    rc, out, _ = _run(capsys, 'lqg', '--config', str(config('seed/lqtr.yaml')), '--json')
    r = json.loads(out)
    assert {'K1', 'K2', 'Ke', 'poles', 'riccati_residual', 'discrete'} <= set(r)
    assert within_seed(np.array(r['Ke']), seed_Ke()) == []
    rc, out, _ = _run(capsys, 'lqi', '--config', str(config('azimuth.yaml')), '--json')
    r = json.loads(out)
    assert rc == 0 and len(r['K']) == 11 and r['Ki'] < 0


def test_design_text_and_errors(capsys, tmp_path):
    rc, out, _ = _run(capsys, 'lqg', '--config', str(config('azimuth.yaml')))
    assert rc == 0 and 'sampled LQG at 20 Hz' in out and 'Riccati residual' in out and 'on the analog model: stable' in out
    bad = tmp_path / 'bad.yaml'
    bad.write_text(config('seed/lqr.yaml').read_text().replace(
        'lqr_Q: [0.0, 0.0, 0.0, 0.0, 20000.0,', 'lqr_Q: [0.0, 0.0, 0.0, 0.0, 0.0,'))
    rc, _, err = _run(capsys, 'lqr', '--config', str(bad))
    assert rc == 2 and 'not detectable' in err and 'lqg.lqr_Q' in err


def test_report_chapter3(tmp_path):
    res = report_chapter3(tmp_path)
    names = {p.rsplit('/', 1)[-1] for p in res['files']}
    assert {'lqr_current.png', 'lqr_position.png', 'lqtr_current.png', 'lqtr_position.png', 'lqtr_velocity.png',
            'lqtr_bode.png', 'estimator_errors.png', 'tracker_step.png', 'chapter3.json'} <= names
    assert all((tmp_path / n).stat().st_size > 1000 for n in names)
    assert 75.0 < res['numbers']['I_peak_A'] <= 80.0


def test_comparison_table_linear():
    tab = compare_controllers(config('azimuth.yaml'), simulator='linear')
    assert tab.columns == ('classical', 'LQG', 'LQG + integral')
    os_ = dict(zip(tab.columns, tab.rows[0][2]))
    assert 35 < os_['classical'] < 50                            # chapter 2: 44 %
    wind = {c: tab.value('steady error under constant disturbance torque', c) for c in tab.columns}
    assert abs(wind['LQG']) > 5 and abs(wind['LQG + integral']) < 0.1
    assert tab.value('closed-loop bandwidth (-3 dB)', 'LQG') > 10 * tab.value('closed-loop bandwidth (-3 dB)', 'classical')
    assert 'steady error' in tab.text()


def test_comparison_table_batch():
    tab = compare_controllers(config('azimuth.yaml'), step=math.radians(1.0), simulator='batch')
    ts = {c: tab.value('position step settling time (2 % band)', c) for c in tab.columns}
    assert ts['LQG'] < 10 and ts['LQG + integral'] < 10 and ts['classical'] > 30
    ipk = {c: tab.value('peak motor current (step)', c) for c in tab.columns}
    assert max(ipk.values()) <= 81.0   # the 80 A limit clamps the current command; the MCC loop overshoots it by < 1 %
    wind = {c: abs(tab.value('steady error under constant disturbance torque', c)) for c in tab.columns}
    assert wind['LQG + integral'] < 10.0 < wind['LQG']            # within one 17-bit encoder count
    # what the controllers see: integral action drives the encoder reading onto the reference exactly
    read = {c: abs(tab.value('the same error as the encoder reads it', c)) for c in tab.columns}
    assert read['LQG + integral'] < 1e-9 and read['LQG'] > 10.0
