"""Cases draw as documented, bags read back with the doctor's reader, runs are deterministic."""
import json
import math
import subprocess
import sys

import numpy as np
import pytest

import gmrt_truth
from gmrt_truth.cases import BENCH_MIX, Case, draw_bench, draw_case
from gmrt_truth.effects import POSITION_TESTS, form


@pytest.fixture(scope='module')
def cfg(config_dir):
    return str(config_dir / 'azimuth.yaml')


def _short(case, seconds=6.0):
    case.test['duration'] = seconds
    return case


def test_draw_case_categories_and_json():
    rng = np.random.default_rng(5)
    for cat in gmrt_truth.CATEGORIES:
        c = draw_case(rng, cat)
        assert c.category == cat
        assert len(c.effects) == {'single': 1, 'none': 0, 'two': 2, 'out_of_library': 1}[cat]
        back = Case.from_json(c.to_json())
        assert back == c
        for e in c.effects:
            assert c.test['kind'] in form(e['family'], e['form']).tests
        assert 30.0 <= c.test['duration'] <= 60.0
        assert 200.0 <= c.daq['rate'] <= 1000.0
    two = draw_case(rng, 'two')
    assert two.effects[0]['family'] != two.effects[1]['family']
    c = draw_case(rng, 'single', 'quantization', 'dac_coarse')
    assert c.test['kind'] in POSITION_TESTS
    with pytest.raises(ValueError, match='unknown form'):
        draw_case(rng, 'single', 'backlash', 'nope')


def test_bench_mix_is_stratified():
    cases = draw_bench(110, seed=0)
    cats = [c.category for c in cases]
    assert {k: cats.count(k) for k in BENCH_MIX} == {'single': 77, 'none': 11, 'two': 11, 'out_of_library': 11}
    pairs = {(c.effects[0]['family'], c.effects[0]['form']) for c in cases if c.category == 'single'}
    every = {(f, n) for f in gmrt_truth.FAMILIES for n in gmrt_truth.FORMS[f]}
    assert pairs == every                    # 77 single cases cover all the family x form pairs
    ool = {c.effects[0]['form'] for c in cases if c.category == 'out_of_library'}
    assert ool == set(gmrt_truth.FORMS['out_of_library'])
    assert [c.to_json() for c in draw_bench(110, seed=0)] == [c.to_json() for c in cases]


def test_velocity_bag_reads_back_and_is_deterministic(cfg, tmp_path):
    from gmrt_doctor.bagio import read_recording
    from gmrt_truth.excitation import signal
    from gmrt_truth.simulate import run_case
    case = _short(draw_case(np.random.default_rng(7), 'single', 'backlash', 'gearbox'))
    case.test['give_spec'] = False
    truth = gmrt_truth.simulate_case(case, cfg, str(tmp_path / 'bag'))
    assert json.loads(json.dumps(truth)) == truth                     # JSON-able
    rec = read_recording(tmp_path / 'bag')
    fs = case.daq['rate']
    assert rec.kind == truth['test_kind'] and 'test_input_spec' not in rec.meta
    assert abs(rec.dt - 1 / fs) < 1e-9 and rec.t[0] == 0.0
    assert set(rec.analog) == {'V_tacho', 'I_a', 'V_cmd'}
    assert rec.t_tick.size == 60 and np.allclose(np.diff(rec.t_tick), 0.1)
    # the recorded test input is the generator's signal at the skewed, offset sample instants (+ noise, 16 bit)
    d = case.daq
    ti = rec.t_input if rec.t_input is not None else rec.t
    u = signal(case.test['signal'])(ti + d['skew']['test_input'] + d['test_offset'])
    if d['convention'] == 'instantaneous':
        assert np.std(rec.test_input - u) < 5 * d['noise']['test_input'] + 1e-3
    # encoder: whole 17-bit counts
    lsb = 2 * math.pi / (1 << 17)
    assert np.allclose(rec.encoder / lsb, np.round(rec.encoder / lsb), atol=1e-6)
    # the same case twice: the same recording, sample for sample
    _, r1, _ = run_case(case, cfg)
    _, r2, _ = run_case(case, cfg)
    for k in ('V_tacho', 'I_a_a', 'V_cmd', 'test_input', 'encoder'):
        assert np.array_equal(r1[k], r2[k]), k
    assert np.allclose(rec.analog['V_tacho'], r1['V_tacho'])


def test_position_bag_with_wind(cfg, tmp_path):
    from gmrt_doctor.bagio import read_recording
    rng = np.random.default_rng(2)
    case = draw_case(rng, 'none')
    case.test = gmrt_truth.cases.draw_test(rng, 'tracking_gusts')
    case.test['give_spec'] = True
    _short(case, 5.0)
    truth = gmrt_truth.simulate_case(case, cfg, str(tmp_path / 'pos'))
    rec = read_recording(tmp_path / 'pos')
    assert rec.kind == 'position_ramp' and truth['test_kind'] == 'position_ramp'
    assert rec.meta['initial'] == 'tracking' and rec.meta['reference_spec']['kind'] == 'ramp'
    assert rec.theta_ref is not None and rec.demand is not None and rec.wind is not None
    assert rec.wind.size == 100 and np.all(rec.wind > 0)
    assert np.allclose(np.diff(rec.theta_ref), case.test['rate'] * 0.1)


def test_an_existing_bag_is_refused_and_nothing_partial_is_left(cfg, tmp_path):
    case = _short(draw_case(np.random.default_rng(1), 'none'), 2.0)
    (tmp_path / 'b').mkdir()
    with pytest.raises(FileExistsError):
        gmrt_truth.simulate_case(case, cfg, str(tmp_path / 'b'))
    assert sorted(p.name for p in tmp_path.iterdir()) == ['b']


def test_cli_writes_a_bag_and_refuses_bad_input(cfg, tmp_path):
    out = tmp_path / 'cli'
    r = subprocess.run([sys.executable, '-m', 'gmrt_truth', '--category', 'single', '--family', 'current_saturation',
                        '--form', 'foldback', '--seed', '3', '--duration', '4', '--config', cfg, '--out', str(out)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    truth = json.loads(r.stdout)
    assert truth['effects'][0]['form'] == 'foldback' and 'I_max' in truth['effects'][0]['physical']
    assert (out / 'metadata.yaml').exists()
    r = subprocess.run([sys.executable, '-m', 'gmrt_truth', '--family', 'frction', '--config', cfg, '--out',
                        str(tmp_path / 'x')], capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and r.stderr.count('\n') == 1 and 'unknown family' in r.stderr
    assert not (tmp_path / 'x').exists()


def test_visibility_is_the_effects_signature_against_the_noise(cfg):
    from gmrt_truth.visibility import VISIBLE_SNR, signatures
    plan = draw_bench(110, 1)
    # bench seed 1 case 90: a bull-gear backlash on a gust-tracking run whose wind never reverses the
    # mesh torque: the dish stays on one flank, the recording is the nominal one to the bit
    (hidden,) = signatures(_short(plan[90], 10.0), cfg)
    assert hidden['effect'] == 'backlash/bull_gear'
    assert hidden['best_snr'] == 0.0 and not hidden['visible']
    # case 91: a brush drop on a staircase, seen in the tacho at each current reversal
    (seen,) = signatures(_short(plan[91], 10.0), cfg)
    assert seen['effect'] == 'motor_resistance/brush_drop'
    assert seen['visible'] and seen['best_snr'] > 4 * VISIBLE_SNR
    assert set(seen['snr']) == {'V_tacho', 'I_a', 'V_cmd', 'encoder'}


def test_an_averaging_daq_read_past_the_run_holds_the_last_value():
    from gmrt_truth.daq import _reader
    t = np.linspace(0.0, 1.0, 2001)
    y = np.full(t.size, 2.0)
    period = 0.004
    for conv in ('averaged', 'instantaneous'):
        read = _reader(t, y, conv, period)
        # the last sample of a channel read 1 ms late (skew) averages a period that ends past the run
        assert read(np.array([0.5, 1.0 + 0.001, 1.0 + period])) == pytest.approx([2.0, 2.0, 2.0], abs=1e-12)
