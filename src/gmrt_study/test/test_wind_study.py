"""The wind study: wind models, statistics, the k fit, the fleet, the linear-vs-simulated
transfer function, a small study end to end (serial engine), and bad input."""
import json
import math
import shutil

import numpy as np
import pytest

from gmrt_common.params import load_params
from gmrt_plant.wind import GMRT_RECORD, WindCore, _POLES, _ZEROS, turbulence_intensity


def test_record_and_davenport_levels():
    assert GMRT_RECORD.turbulence == pytest.approx(1.09 / 3.15)
    assert GMRT_RECORD.torque_coefficient == pytest.approx(49e3 / 3.15 ** 2)
    assert turbulence_intensity(23.16, 0.03) == pytest.approx(0.1474, abs=1e-4)
    with pytest.raises(ValueError):
        turbulence_intensity(0.01, 0.03)


def test_gust_series_matches_the_sample_loop_and_its_variance():
    a = WindCore(2.78, 0.35, 4938.0, 11, 0.05)
    b = WindCore(2.78, 0.35, 4938.0, np.random.SeedSequence(11), 0.05)
    tau_a = np.array([a.sample()[0] for _ in range(3000)])
    tau_b, _ = b.series(3000)
    assert np.allclose(tau_a, tau_b, rtol=1e-12, atol=0)
    # the stationary variance the filter is scaled with: the frequency-domain integral of |H|^2
    g = b.gust
    sc = 2.78 / 1200.0
    z, p = -np.asarray(_ZEROS) * sc, -np.asarray(_POLES) * sc
    u = np.linspace(np.log(1e-9), np.log(1e3), 200001)
    w = np.exp(u)
    H2 = np.abs(np.prod([1j * w - zi for zi in z], axis=0) / np.prod([1j * w - pi for pi in p], axis=0)) ** 2
    var = np.trapezoid(H2 * w, u) / np.pi
    import scipy.signal
    _, _, C, _ = scipy.signal.zpk2ss(z, p, 1.0)
    ratio = (g.C / C.ravel())[0]                  # sigma / sqrt(the variance of the Lyapunov solve)
    assert g.sigma == pytest.approx(0.35 * 2.78)
    assert (g.sigma / ratio) ** 2 == pytest.approx(var, rel=1e-3)


def test_pooled_percentile_and_k_fit():
    from gmrt_study.stats import pooled_percentile, run_stats
    rng = np.random.default_rng(1)
    runs = [rng.standard_normal(5000) * s for s in (1.0, 2.0, 5.0)]
    h = np.array([run_stats(e)['hist'] for e in runs])
    exact = np.percentile(np.abs(np.concatenate(runs)), 99)
    assert pooled_percentile(h, 99) == pytest.approx(exact, rel=0.05)
    from gmrt_study.summary import fit_k, spec_speed
    V = [10.0, 20.0, 30.0, 40.0]
    k, e0 = 0.05, 4.0
    rms = [math.hypot(e0, k * v * v) for v in V]
    f = fit_k([0.0] + V, [e0] + rms, e0, set())
    assert f['k_arcsec_per_kmh2'] == pytest.approx(k, rel=1e-6) and f['max_rel_residual'] < 1e-6
    assert spec_speed(k, e0, 60.0) == pytest.approx(math.sqrt(math.sqrt(60 ** 2 - 16) / k))


def test_fleet_draw_and_folder(tmp_path, config_dir):
    from gmrt_study.fleet import FLEET_KEYS, FleetError, anti_resonance_hz, draw_fleet, folder_fleet
    cfg = str(config_dir / 'azimuth.yaml')
    a = draw_fleet(cfg, 30, np.random.SeedSequence(0, spawn_key=(2,)))
    b = draw_fleet(cfg, 30, np.random.SeedSequence(0, spawn_key=(2,)))
    assert a == b and [x.name for x in a][:2] == ['A01', 'A02']
    assert [k for k, _ in a[0].values] == list(FLEET_KEYS)
    f = np.array([anti_resonance_hz(x.params()) for x in a])
    assert anti_resonance_hz(load_params(cfg)) == pytest.approx(1.200, abs=0.002)
    assert f.min() < 1.1 and f.max() > 1.3                   # the spreads span ~1.0-1.4 Hz
    for x in a:
        v = dict(x.values)
        assert v['effects.coulomb_friction.T_s'] >= v['effects.coulomb_friction.T_c']
    d = tmp_path / 'fleet'
    d.mkdir()
    with pytest.raises(FleetError, match='no params files'):
        folder_fleet(d)
    shutil.copy(cfg, d / 'C02.yaml')
    (d / 'C03.yaml').write_text((config_dir / 'azimuth.yaml').read_text().replace('J_uc: 10900000.0', 'J_uc: -1.0'))
    with pytest.raises(FleetError, match='C03.yaml.*J_uc'):
        folder_fleet(d)
    (d / 'C03.yaml').unlink()
    fl = folder_fleet(d)
    assert [x.name for x in fl] == ['C02'] and dict(fl[0].values)['mechanics.J_uc'] == 10.9e6


def _spec(config, controller):
    from gmrt_study.fleet import antenna_values
    s = {'part': 'frequency', 'antenna': 'nominal', 'config': str(config), 'design': 'nominal',
         'design_config': str(config), 'controller': controller, 'tracking': 'sidereal', 'rate_arcsec_s': 15.0,
         'speed_kmh': 20.0, 'wind_model': 'record', 'turbulence': GMRT_RECORD.turbulence, 'length_m': 1200.0,
         'torque_coefficient': GMRT_RECORD.torque_coefficient, 'gust': 0, 'duration_s': 120.0, 'warmup_s': 30.0,
         'h_s': 0.005, 'wind_dt_s': 0.05, 'tf_period_s': 400.0, 'tf_settle_s': 400.0, 'tf_periods': 3,
         'tf_error_arcsec': 5.0, 'tf_line_torque_Nm': 30e3}
    s.update(dict(antenna_values(load_params(config))))
    return s


@pytest.mark.parametrize('controller', ['classical', 'LQG', 'LQG + integral'])
def test_linear_and_simulated_transfer_functions_agree_within_1_db(config_dir, controller):
    """The batch simulator (friction, DAC and encoder quantization, current limit) against the linear
    sampled loop, multisine 0.0025-4 Hz at the fastest tracking rate: within 1 dB on every line
    standing 20 dB above the quantization noise (all of them here)."""
    from gmrt_study.frequency import _loop, _transfer
    s = _spec(config_dir / 'azimuth.yaml', controller)
    o = _transfer(s, _loop(s), np.random.default_rng(5))
    assert o['tf_linear_lines'] >= 30
    assert o['tf_max_dev_db'] < 1.0
    assert o['tf_peak_torque_kNm'] < 700.0         # well inside the drive's 750 kN m


def test_small_study_end_to_end_and_resume(tmp_path, capsys):
    from gmrt_study.cli import main
    args = ['--speeds', '0,20', '--seeds', '2', '--antennas', '2', '--fleet-seeds', '1', '--duration', '60',
            '--warmup', '10', '--spectrum-duration', '200', '--tf-period', '50', '--tf-settle', '50',
            '--tf-periods', '1', '--engine', 'serial', '--out', str(tmp_path / 'w'), '--json']
    assert main(args) == 0
    s = json.loads(capsys.readouterr().out)
    for c in ('classical', 'LQG', 'LQG + integral'):
        for v in ('0', '20'):
            d = s['controllers'][c]['speeds'][v]
            assert d['rms_arcsec'] > 0 and d['p99_arcsec'] <= d['peak_arcsec'] * 1.0001
        assert s['controllers'][c]['k_arcsec_per_kmh2'] > 0
    assert 0 < s['ratio_lqg_classical'] < 1 and 0 < s['ratio_lqg_integral_classical'] < s['ratio_lqg_classical']
    assert s['fleet']['worst']['classical']['antenna'] in ('A01', 'A02')
    assert set(s['conditions']) == {'main', 'fastest', 'wind:davenport'}
    assert s['timing']['runs'] == 3 * 3 * 3 + 3 * 3 * 2      # nominal curves + (nominal + 2 antennas) in the fleet
    for f in ('summary.json', 'rms_vs_speed.png', 'conditions.png', 'fleet.png', 'wind_tf.png', 'error_spectrum.png',
              'error_trace.png', 'runs/results.parquet'):
        assert (tmp_path / 'w' / f).exists(), f
    # the same command again runs nothing and gives the same numbers
    assert main(args) == 0
    s2 = json.loads(capsys.readouterr().out)
    assert s2['timing']['runs_ran_now'] == 0 and s2['controllers'] == s['controllers']


@pytest.mark.parametrize('args, message', [
    (['--speeds', '0,ten'], "--speeds: 'ten' is not a number"),
    (['--speeds', '-5'], '--speeds: -5 km/h; give mean wind speeds >= 0'),
    (['--speeds', '20,20'], 'given twice'),
    (['--speeds', '200'], 'survival wind'),
    (['--seeds', '0'], '--seeds must be an integer > 0'),
    (['--antennas', '/no/such/folder'], "--antennas '/no/such/folder'"),
    (['--warmup', '400'], 'must be shorter than --duration'),
    (['--step', '0.003'], 'must divide the LQG tick'),
    (['--controllers', 'PID'], "'PID' is not one of"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, args, message):
    from gmrt_study.cli import main
    assert main(args + ['--out', str(tmp_path / 'o')]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not (tmp_path / 'o').exists()
