"""Chapter 2 of the seed, reproduced: each figure against the seed, with the reason for its tolerance.

The seed's Simulink models are not given; only its equations, tables and
reported figures. Tolerances therefore say how closely a faithful model of
the printed equations can be expected to land, and why.
"""
import json
import math

import pytest

from gmrt_analysis import chapter2
from gmrt_analysis.calibrate import calibrate


@pytest.fixture(scope='module')
def ch2(config_dir):
    return chapter2.compute(config_dir)


@pytest.fixture(scope='module')
def s(ch2):
    return ch2['summary']


def test_current_loop_bandwidth_333_hz(s):
    # Calibrated target (L_a, forward_gain solved for it): only the rounding of
    # the two stored values (4 significant digits) separates it from 333 Hz.
    assert s['current_loop_bandwidth_hz'] == pytest.approx(333.0, rel=0.01)
    assert s['current_loop_phase_margin_deg'] == pytest.approx(60.0, abs=1.0)
    # the printed chain alone is near 2 Hz: the reason a calibration is needed
    assert s['current_loop_bandwidth_printed_chain_hz'] < 3.0
    # the DC gain follows from the printed resistors: 0.4 R24 / (R23 R_shunt)
    assert s['current_loop_dc_gain_A_per_V'] == pytest.approx(0.4 * 10e3 / (110e3 * 0.005), rel=1e-6)


def test_calibration_reproduces_the_stored_values(azimuth):
    cal = calibrate(azimuth)
    assert cal['L_a'] == pytest.approx(azimuth.motor.L_a, rel=0.01)
    assert cal['forward_gain'] == pytest.approx(azimuth.current_loop.forward_gain, rel=0.01)


def test_velocity_loop_bandwidth_2_68_hz(s):
    # 2.74 Hz with K_t = 0.5 N m/A (section 3.3.2). The seed's own parameter
    # choices move this figure by +-10 % (C5 0.33 vs 0.68 uF: 3.28 Hz; K_t 0.56: 2.94 Hz),
    # so 5 % is a tight match for a model rebuilt from the printed equations.
    assert s['velocity_loop_bandwidth_hz'] == pytest.approx(2.68, rel=0.05)
    # and it stays between the seed's simulation and the C02 measurement (3.24 Hz)
    assert s['velocity_loop_bandwidth_hz'] < 3.24


def test_sweep_anti_resonance_and_resonance(s):
    # The seed's figures are measured on antenna C00 ("about 1 Hz", "about 1.2 Hz");
    # Table 2.4 describes the nominal antenna, and the seed notes (section 2.4) that
    # anti-resonance varies from antenna to antenna with J_uc and the axis stiffness
    # (its own programs' J_uc of 8.9e6 vs 10.9e6 moves it by 10 %). 25 % on the
    # anti-resonance and 15 % on the resonance pole are what the model can honestly claim.
    assert s['antiresonance_hz'] == pytest.approx(1.0, rel=0.25)
    assert s['antiresonance_model_zero_hz'] == pytest.approx(s['antiresonance_hz'], rel=0.05)
    assert s['antiresonance_depth'] < 0.3              # a clear notch in the sweep (< -10 dB)
    assert s['resonance_hz'] == pytest.approx(1.2, rel=0.15)
    assert s['resonance_hz'] > s['antiresonance_hz']   # the order the seed reports


def test_position_step_overshoot_44_pct(s):
    # The compensator of eq 2.13 with its output in DAC counts gives 30 deg of
    # phase margin; 44 % is the seed's simulation of the same law. Friction and
    # quantization move the overshoot by ~2 points (42.4 % linear), hence +-4 points.
    assert s['position_step_overshoot_pct'] == pytest.approx(44.0, abs=4.0)
    assert s['position_step_overshoot_linear_pct'] == pytest.approx(44.0, abs=4.0)


def test_position_step_settling_64_s(s):
    # The seed gives no settling band. With a 1 % band the linear model settles in
    # 64.2 s; the nonlinear model (friction, quantization) in about 60 s. 10 %.
    assert s['position_step_settling_s'] == pytest.approx(64.0, rel=0.10)
    assert s['position_step_settling_linear_s'] == pytest.approx(64.0, rel=0.02)


def test_ramp_tracking_error_about_5_arcsec(s):
    # The loop is type 2, so the linear model tracks a ramp with zero error; the
    # 5 arcsec is the 17-bit encoder's truncation (half a count, 4.94 arcsec): the
    # loop servoes the reading, the dish runs half a count ahead of it.
    assert s['ramp_tracking_error_arcsec'] == pytest.approx(5.0, abs=0.5)
    assert s['ramp_tracking_error_arcsec'] == pytest.approx(s['encoder_lsb_arcsec'] / 2, rel=0.05)
    assert s['ramp_tracking_error_linear_arcsec'] < 1e-3
    assert s['ramp_peak_current_A'] < 80.0


def test_report_writes_figures_and_summary(tmp_path, config_dir):
    res = chapter2.report(tmp_path, config_dir)
    names = {p.name for p in tmp_path.glob('*.png')}
    assert {'current_loop_bode.png', 'velocity_loop_bode.png', 'sine_sweep.png', 'motor_velocity_step.png',
            'antenna_velocity_step.png', 'position_step.png', 'position_ramp.png'} <= names
    summary = json.loads((tmp_path / 'summary.json').read_text())
    for key in ('current_loop_bandwidth_hz', 'velocity_loop_bandwidth_hz', 'antiresonance_hz', 'resonance_hz',
                'position_step_overshoot_pct', 'position_step_settling_s', 'ramp_tracking_error_arcsec'):
        assert math.isfinite(summary[key]) and summary['seed'][key]['value'] > 0
    assert summary == json.loads(json.dumps(summary))
    assert not list(tmp_path.glob('.*'))   # no temp files left behind
    assert res['files']


def test_motor_only_step_uses_the_test_set_scaling(ch2):
    r = ch2['motor_vstep']
    rpm = r.signal('omega_m')[-1] * 60 / (2 * math.pi)
    # 5 V with 10 V = 500 rpm: 250 rpm demanded; the type-0 loop droops under Coulomb friction
    assert 200 < rpm < 250
    assert r.signal('V_tacho')[-1] == pytest.approx(r.signal('omega_m')[-1] * 34 / (2000 * 2 * math.pi / 60),
                                                    rel=1e-3)
