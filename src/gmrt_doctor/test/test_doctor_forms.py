"""The doctor beyond one effect in its own form: DAQ nuisances, forms, several effects, swaps, the open set.

Every test here restricts the library to a few families to stay short; the
whole library is proven on the independent truth by `gmrt doctor-bench`.
"""
import math

import numpy as np
import pytest

from gmrt_common.params import replace


@pytest.fixture(scope='module', autouse=True)
def _one_blas_thread():
    from gmrt_doctor.threads import single_threaded_blas
    single_threaded_blas()


def _lib(*families):
    from gmrt_doctor.effects import library
    return [c for c in library() if c.family in families or c.key in families]


def _truth_bag(tmp_path, seed: int, i: int):
    """Case `i` of the independent truth's 110-case bench plan of `seed`, simulated on config/azimuth.yaml
    into tmp_path/bag: (the case, the bag's path)."""
    import os
    import gmrt_truth
    from gmrt_truth.cases import draw_bench
    c = draw_bench(110, seed)[i]
    gmrt_truth.simulate_case(c, os.path.join(os.environ['GMRT_ROOT'], 'config', 'azimuth.yaml'), str(tmp_path / 'bag'))
    return c, tmp_path / 'bag'


# ------------------------------------------------------------------ nuisances
def test_mains_line_found_and_projected_out():
    from gmrt_doctor.mains import estimate
    rng = np.random.default_rng(0)
    t = np.arange(1, 20001) / 500.0
    r = 0.005 * rng.standard_normal(t.size) + 0.004 * np.sin(2 * np.pi * 49.97 * t + 1.0) \
        + 0.001 * np.sin(2 * np.pi * 2 * 49.97 * t)
    m = estimate(t, r)
    assert m is not None and abs(m.f - 49.97) < 2e-3 and m.harmonics == (1, 2, 3)
    clean = m.remove(r, np.ones(t.size, bool))
    assert np.std(clean) == pytest.approx(0.005, rel=0.03)
    assert estimate(t, 0.005 * rng.standard_normal(t.size)) is None        # white noise: no line


def test_channel_skew_is_estimated(azimuth):
    """cmd A sampled 1.2 ms late is aligned by its skew; the other channels are not moved."""
    from gmrt_doctor.objective import Objective, Split
    from gmrt_doctor.replay import Replayer
    from gmrt_doctor.truth import synthesize
    rec = synthesize(azimuth, 'log_sweep', np.random.default_rng(1), noise_scale=0.5)
    rp = Replayer(rec, azimuth)
    pred = rp.run(azimuth)
    t = rec.t
    rec.analog['V_cmd'] = np.interp(t - 0.0012, t, pred.analog['V_cmd']) + \
        0.0015 * np.random.default_rng(2).standard_normal(t.size)
    sig = {'V_tacho': 0.0025, 'I_a': 0.15, 'V_cmd': 0.0015, 'encoder': 1e-5}
    obj = Objective(rec, sig, Split(rec))
    skews = {}
    obj.rho(pred, skews)
    assert skews['V_cmd'] == pytest.approx(-0.0012, abs=1e-4)
    assert abs(skews['V_tacho']) < 5e-4      # the slow tacho pins its skew loosely (found: 0.25 ms)


# ------------------------------------------------------------------ forms, several effects, the open set
def test_current_limit_inside_the_mcc_card_is_not_a_resistance(azimuth):
    """The limit acting where cmd A does not show it: named current_saturation in its own form."""
    from gmrt_doctor.diagnose import diagnose
    from gmrt_doctor.truth import synthesize
    truth = replace(azimuth, {'effects.current_saturation.I_max': 52.0, 'effects.current_saturation.at': 'current_loop'})
    rec = synthesize(truth, 'composite', np.random.default_rng(5))
    d = diagnose(rec, azimuth, candidates=_lib('current_saturation', 'motor_resistance'), jobs=2, max_effects=1)
    assert d.verdict == 'current_saturation'
    assert d.effects[0].hypothesis.form == 'current_loop'
    assert d.effects[0].params['I_max'] == pytest.approx(52.0, rel=0.02)


def test_armature_current_limiter_is_named_in_its_own_form(azimuth):
    """The amplifier's own limiter on the armature current (E_a cut back above I_max): a current limit
    acting after the MCC card, neither cmd A nor the card's reference shows it; not a resistance change."""
    from gmrt_doctor.diagnose import diagnose
    from gmrt_doctor.truth import synthesize
    from gmrt_doctor.effects import ArmatureLimit
    # a limiter in the amplifier, the configured cmd A clamp (80 A) still there
    truth = ArmatureLimit().apply(azimuth, {'I_max': 48.0, 'droop': 10.0})      # 15 V/A
    assert truth.velocity_loop.V_cmd_max == pytest.approx(80.0 / 7.2727, rel=1e-3)
    rec = synthesize(truth, 'composite', np.random.default_rng(5))
    d = diagnose(rec, azimuth, candidates=_lib('current_saturation', 'motor_resistance'), jobs=2, max_effects=1)
    assert d.verdict == 'current_saturation'
    e = d.effects[0]
    assert e.hypothesis.form == 'armature'
    # threshold and stiffness trade against each other along the current the limiter held (found 48.8 A,
    # 19 V/A); the held current is what the recording pins, at the level the truth's own run held it
    assert e.params['I_threshold'] == pytest.approx(48.0, rel=0.04)
    i = np.abs(d.final.pred.aux['I_a'])
    from gmrt_doctor.replay import Replayer
    it = np.abs(Replayer(rec, truth).run(truth).aux['I_a'])
    assert e.params['I_max'] == pytest.approx(float(np.mean(it[it > 48.0])), rel=0.01)
    assert i.max() == pytest.approx(it.max(), rel=0.01)


def test_a_brush_drop_is_named_in_its_own_form(tmp_path, azimuth):
    """Independent truth (gmrt_truth, bench plan case 67, seed 0): a brush contact drop of 5.8 V in the
    truth's own shape (V_b tanh(I / 1.1 A)) on a PRBS; the current loop hides it at any steady current, the
    reversals show it. Named motor_resistance in its brush_drop form, the plateau within 10 % (a smooth
    knee fitted by a piecewise-linear one), not a constant change of R_m."""
    import gmrt_truth
    from gmrt_doctor.bagio import read_recording
    from gmrt_doctor.diagnose import diagnose
    c, _ = _truth_bag(tmp_path, 0, 67)
    assert c.effects[0]['form'] == 'brush_drop'
    d = diagnose(read_recording(tmp_path / 'bag'), azimuth, candidates=_lib('motor_resistance', 'delay/demand'),
                 jobs=2, max_effects=1)
    assert d.verdict == 'motor_resistance', [(h.key, h.z, h.notes) for h in d.hypotheses[:3]]
    e = d.effects[0]
    assert e.hypothesis.form == 'brush_drop'
    assert e.params['V_b'] == pytest.approx(c.effects[0]['params']['V_brush'], rel=0.10)


def test_a_soft_limit_with_a_knee_is_not_a_torque_saturation(tmp_path, azimuth):
    """Independent truth (bench plan case 101, seed 0): a soft current limit inside the MCC card, linear to
    51 A, then tanh towards 70 A. The torque constant's saturation (also linear to a knee, then bent) fits
    almost as well; the soft limit's knee and asymptote fit the truth's and it wins on held-out data."""
    import gmrt_truth
    from gmrt_doctor.bagio import read_recording
    from gmrt_doctor.diagnose import diagnose
    c, _ = _truth_bag(tmp_path, 0, 101)
    t = c.effects[0]['params']
    d = diagnose(read_recording(tmp_path / 'bag'), azimuth,
                 candidates=_lib('current_saturation/soft', 'torque_constant/saturation'), jobs=2, max_effects=1)
    assert d.verdict == 'current_saturation', [(h.key, h.gain, h.notes) for h in d.hypotheses[:2]]
    e = d.effects[0]
    assert e.params['I_asymptote'] == pytest.approx(t['I_asymptote'], rel=0.03)
    assert e.params['I_knee'] == pytest.approx(t['knee'] * t['I_asymptote'], rel=0.05)


def test_a_lower_pi_resistor_is_told_from_a_lower_loop_gain(tmp_path, azimuth):
    """Independent truth (bench plan case 83, seed 0): the MCC PI's R22 at 0.35 of Table 2.3 on a PRBS: the
    proportional gain falls, the integral gain does not. Named in its own form with R22 within 5 %."""
    import gmrt_truth
    from gmrt_doctor.bagio import read_recording
    from gmrt_doctor.diagnose import diagnose
    c, _ = _truth_bag(tmp_path, 0, 83)
    d = diagnose(read_recording(tmp_path / 'bag'), azimuth, candidates=_lib('current_loop_bandwidth'), jobs=2,
                 max_effects=1)
    assert d.verdict == 'current_loop_bandwidth'
    e = d.effects[0]
    assert e.hypothesis.form == 'pi_resistor', [(h.key, h.gain) for h in d.hypotheses[:3]]
    assert e.params['R22_factor'] == pytest.approx(c.effects[0]['params']['R22_factor'], rel=0.05)


def test_a_coarse_dac_is_read_off_the_recorded_demand(tmp_path, azimuth):
    """Independent truth (bench plan case 52, seed 0): an 8-bit DAC where 12 bits are configured, on a
    position ramp. The recording carries its applied demand, which drives the replay, so no fit can see
    the DAC; the demand's two levels 16 codes apart say it (gmrt_doctor.dac)."""
    import gmrt_truth
    from gmrt_doctor.bagio import read_recording
    from gmrt_doctor.diagnose import diagnose
    from gmrt_doctor.report import model_changes
    c, _ = _truth_bag(tmp_path, 0, 52)
    assert c.effects[0]['form'] == 'dac_coarse'
    d = diagnose(read_recording(tmp_path / 'bag'), azimuth, candidates=_lib('delay/demand'), jobs=2, max_effects=1)
    assert d.verdict == 'quantization'
    e = d.effects[-1]
    assert (e.hypothesis.form, e.params['dac_bits']) == ('dac', c.effects[0]['params']['dac_bits'])
    assert 'DAC of 8 bits' in d.remainder['note']
    ch, _ = model_changes(d)
    assert ch['effects.quantization.dac_bits'] == 8


def test_torque_constant_saturation_is_not_a_current_limit(azimuth):
    """The torque per ampere falling above I_sat: the loop asks more current, I_a shows no clamp; named
    torque_constant in its saturation form, not a soft current limit."""
    from gmrt_doctor.diagnose import diagnose
    from gmrt_doctor.truth import synthesize
    truth = replace(azimuth, {'effects.torque_saturation.enabled': True, 'effects.torque_saturation.I_sat': 35.0,
                              'effects.torque_saturation.slope': 0.35})
    rec = synthesize(truth, 'composite', np.random.default_rng(8))
    d = diagnose(rec, azimuth, candidates=_lib('torque_constant', 'current_saturation/soft'), jobs=2, max_effects=1)
    assert d.verdict == 'torque_constant'
    e = d.effects[0]
    assert e.hypothesis.form == 'saturation'
    assert e.params['I_sat'] == pytest.approx(35.0, rel=0.05)
    assert e.params['slope'] == pytest.approx(0.35, abs=0.05)


def test_two_effects_found_with_a_joint_refit(azimuth):
    from gmrt_doctor.diagnose import diagnose
    from gmrt_doctor.truth import synthesize
    truth = replace(azimuth, {'effects.coulomb_friction.T_c': 3.5, 'effects.coulomb_friction.T_s': 3.5,
                              'effects.current_saturation.I_max': 55.0})
    rec = synthesize(truth, 'composite', np.random.default_rng(6))
    d = diagnose(rec, azimuth, candidates=_lib('coulomb_friction/stiction', 'current_saturation/command',
                                               'motor_resistance', 'inertia/motor'), jobs=2)
    assert {e.hypothesis.effect for e in d.effects} == {'coulomb_friction', 'current_saturation'}
    fr = next(e for e in d.effects if e.hypothesis.effect == 'coulomb_friction')
    cs = next(e for e in d.effects if e.hypothesis.effect == 'current_saturation')
    assert fr.params['T_c'] == pytest.approx(3.5, rel=0.05)
    assert cs.params['I_max'] == pytest.approx(55.0, rel=0.03)
    assert d.remainder['explained_share'] > 0.95


def test_an_effect_outside_the_library_is_unexplained(azimuth):
    """A 3.5 Hz torque ripple on the dish that the recording does not carry: no library family claims it."""
    from gmrt_doctor.diagnose import diagnose
    from gmrt_doctor.replay import Replayer
    from gmrt_doctor.truth import synthesize
    from gmrt_sim.batch import Scenario, Simulator
    rec = synthesize(azimuth, 'composite', np.random.default_rng(7), noise_scale=0.5)
    # the same test with an unrecorded disturbance torque on the dish
    rp = Replayer(rec, azimuth)
    sc = rp.scenario()
    sc.wind = lambda t: 3.0e4 * np.sin(2 * np.pi * 3.5 * np.asarray(t))
    res = Simulator(azimuth).run(sc)
    for n in ('V_tacho', 'I_a', 'V_cmd'):
        rec.analog[n] = rec.analog[n] + np.interp(rec.t, res.t, res.signal(n)) - rp.run(azimuth).analog[n]
    d = diagnose(rec, azimuth, candidates=_lib('stiffness', 'inertia', 'backlash'), jobs=2)
    assert d.verdict == 'unexplained'
    assert d.remainder['mismatched_signals']
    assert not d.confident


def test_implausible_fit_is_flagged_not_claimed(azimuth):
    """A current loop of 2 Hz cannot serve a 2.7 Hz velocity loop: flagged, never a finding."""
    from gmrt_doctor.effects import CurrentLoopGain, Inductance
    p = azimuth
    c = CurrentLoopGain()
    from gmrt_doctor.effects import gain_for_bandwidth
    assert c.plausible(p, {'forward_gain': gain_for_bandwidth(p, 2.0)})
    assert c.plausible(p, {'forward_gain': gain_for_bandwidth(p, 20.0)}) is None
    assert Inductance().plausible(p, {'L_a': 1.0}) is None


# ------------------------------------------------------------------ the recording's own facts
def test_a_controller_swap_is_replayed_from_the_recorded_demand(azimuth):
    """A position step with a swap to the LQG and back: replayed from the applied demand, nothing is claimed."""
    import os
    from pathlib import Path
    import yaml
    from gmrt_doctor.bagio import recording_from_graph
    from gmrt_doctor.diagnose import diagnose
    from gmrt_sim.graph_runner import GraphRunner
    from gmrt_sim.graph_scenario import scenario_from_dict
    root = Path(os.environ['GMRT_ROOT'])
    doc = yaml.safe_load((root / 'config' / 'scenarios' / 'position_step.yaml').read_text())
    doc.update(duration=30.0, switches=[{'t': 8.0, 'controller': 'lqg'}, {'t': 18.0, 'controller': 'position_loop'}])
    res = GraphRunner(scenario_from_dict(doc, base=root / 'config' / 'scenarios')).run()
    rec = recording_from_graph(res, {k: v for k, v in doc.items() if k not in ('params', 'overrides')})
    assert set(rec.meta['controllers']) == {'position_loop', 'lqg'}
    d = diagnose(rec, azimuth, candidates=_lib('backlash', 'coulomb_friction/stiction', 'delay/demand'), jobs=2)
    assert any('swapped' in n for n in d.notes), d.notes
    assert d.verdict == 'none', (d.verdict, d.located['signals'])


def test_a_diverging_model_costs_infinity_not_the_diagnosis(azimuth, monkeypatch):
    """Values that make the model diverge (NaN states) are a point of infinite cost for the search."""
    import gmrt_doctor.fit as fit
    from gmrt_doctor.effects import MotorResistance
    from gmrt_doctor.objective import Objective, Split
    from gmrt_doctor.replay import Replayer
    from gmrt_doctor.truth import synthesize
    rec = synthesize(azimuth, 'velocity_step', np.random.default_rng(3))
    rp = Replayer(rec, azimuth)
    obj = Objective(rec, {'V_tacho': 0.005, 'I_a': 0.3, 'V_cmd': 0.003, 'encoder': 1e-5}, Split(rec))
    c = MotorResistance()
    ev = fit._Evaluator(c, azimuth, rp, obj, c.params)

    def diverged(*a, **k):
        raise ValueError('cannot convert float NaN to integer')
    monkeypatch.setattr(fit, 'predict', diverged)
    pred, rho, cost, q = ev(c.nominal(azimuth))
    assert pred is None and cost == math.inf


@pytest.mark.parametrize('case, verdict', [(80, 'motor_resistance'), (85, 'none')], ids=['R_m_-33%', 'null'])
def test_a_small_effect_is_named_on_its_held_out_evidence(azimuth, tmp_path, case, verdict):
    """Independent truth (gmrt_truth, the bench's plan, seed 0): an armature resistance 33 % low behind the
    current loop leaves every signal within its noise floor, but the held-out blocks confirm it at z >> 10:
    named, marked small, R_m within 2 % of the truth's. A null recording of the plan with a candidate that
    does gain (an amplifier voltage limit, z about 6) stays `none`."""
    import gmrt_truth
    from gmrt_doctor.bagio import read_recording
    from gmrt_doctor.diagnose import diagnose
    from gmrt_doctor.score import Z_STRONG
    c, _ = _truth_bag(tmp_path, 0, case)
    d = diagnose(read_recording(tmp_path / 'bag'), azimuth, candidates=_lib(
        'motor_resistance', 'current_saturation/amplifier_voltage', 'delay/demand'), jobs=2, max_effects=1)
    assert not d.located['mismatched_signals']
    assert d.verdict == verdict, [(h.key, h.z, h.notes) for h in d.hypotheses[:3]]
    if verdict == 'none':
        assert all(h.z < Z_STRONG for h in d.hypotheses if h.status == 'fitted' and h.material)
        return
    assert d.remainder['small'] and 'noise floor' in d.remainder['note']
    assert d.effects[0].hypothesis.z >= Z_STRONG
    assert d.effects[0].params['R_m'] == pytest.approx(0.669 * azimuth.motor.R_m, rel=0.02)


def test_wind_samples_of_a_continuous_gust_are_not_held(tmp_path, azimuth):
    """Independent truth (bench plan case 0, seed 1): a null recording of tracking in gusts, the wind torque
    recorded at 20 Hz as readings of a continuous gust. Held sample by sample (as the graph's plant holds
    its wind node's), it lags the gust by 25 ms and the loop's answer left cmd A 1.6 times its floor, named
    a gearbox stiffness; read through its samples, every signal is at its floor."""
    import gmrt_truth
    from gmrt_doctor.bagio import read_recording
    from gmrt_doctor.diagnose import diagnose
    c, _ = _truth_bag(tmp_path, 1, 0)
    assert not c.effects and c.test.get('wind')
    d = diagnose(read_recording(tmp_path / 'bag'), azimuth, candidates=_lib('stiffness/gearbox'), jobs=2,
                 max_effects=1)
    assert d.nuisance['wind_samples'] == 'sampled'
    assert d.verdict == 'none', d.located['mismatched_signals']


def test_a_channel_offset_beside_a_large_effect_is_found_second(tmp_path, azimuth, monkeypatch):
    """Independent truth (bench plan case 43, seed 1): a 151 arcsec backlash and a -26 mV offset of the
    tacho's DAQ channel. Against the nominal model the offset lowers nothing (the backlash dominates), so
    with the whole library it was not among the families carried into the second round (here: one family
    carried, a structure stiffness that fits the first round better); a channel's own error needs no
    simulation and is tried in every round."""
    import gmrt_truth
    from gmrt_doctor import diagnose as pipeline
    from gmrt_doctor.bagio import read_recording
    from gmrt_doctor.diagnose import diagnose
    monkeypatch.setattr(pipeline, 'NEXT_FAMILIES', 1)
    c, _ = _truth_bag(tmp_path, 1, 43)
    assert [e['form'] for e in c.effects] == ['bull_gear', 'daq_channel']
    d = diagnose(read_recording(tmp_path / 'bag'), azimuth,
                 candidates=_lib('backlash', 'stiffness/structure', 'tacho_offset/channel'), jobs=2, max_effects=2)
    assert [e.hypothesis.key for e in d.effects] == ['backlash/mesh', 'tacho_offset/channel'], d.rounds
    assert d.effects[1].params['offset'] == pytest.approx(c.effects[1]['params']['offset_V'], rel=0.1)


def test_a_coarser_encoder_left_alone_above_its_floor_is_tried(tmp_path, azimuth):
    """Independent truth (bench plan case 39, seed 1): Stribeck friction and a 15-bit truncating encoder
    where 17 bits are configured. Against the nominal model the encoder's family lowers nothing; once the
    friction is in, the encoder is the one signal left above its floor, and its family is tried."""
    import gmrt_truth
    from gmrt_doctor.bagio import read_recording
    from gmrt_doctor.diagnose import diagnose
    c, _ = _truth_bag(tmp_path, 1, 39)
    assert [e['form'] for e in c.effects] == ['stribeck', 'encoder_truncating']
    d = diagnose(read_recording(tmp_path / 'bag'), azimuth, candidates=_lib('coulomb_friction/stribeck', 'quantization'),
                 jobs=2, max_effects=2)
    assert [e.hypothesis.key for e in d.effects] == ['coulomb_friction/stribeck', 'quantization/encoder'], d.rounds
    assert d.effects[1].params['encoder_bits'] == 15


def test_a_one_sample_daq_glitch_is_not_a_mismatch(azimuth, monkeypatch):
    """A one-sample spike (or a partial last sample of an averaging converter: bench seed 1 case 103,
    a null, came back `unexplained` from its last V_tacho sample) is named and not compared."""
    from gmrt_doctor.diagnose import diagnose
    from gmrt_doctor.objective import Objective
    from gmrt_doctor.truth import synthesize
    rec = synthesize(azimuth, 'velocity_step', np.random.default_rng(4))
    i = int(np.searchsorted(rec.t, 7.3))
    rec.analog['V_tacho'][i] += 0.5               # about 100 noise floors, one sample
    lib = _lib('inertia', 'delay')
    d = diagnose(rec, azimuth, candidates=lib, max_effects=1)
    assert d.verdict == 'none', d.remainder
    assert d.nuisance['glitches_s'] == {'V_tacho': [pytest.approx(rec.t[i])]}
    assert any('DAQ glitches not compared' in n for n in d.notes)
    monkeypatch.setattr(Objective, 'GLITCH', math.inf)       # compared, the spike alone is a mismatch
    assert diagnose(rec, azimuth, candidates=lib, max_effects=1).verdict != 'none'


def test_a_coarser_encoder_beside_a_backlash_of_another_form_is_judged_on_the_encoder(tmp_path, azimuth):
    """Independent truth (bench plan case 108, seed 2): a backlash with contact stiffness and damping
    (a form the library's dead band only approximates) and a 15-bit truncating encoder. The backlash's
    leftover in the analog channels is most of what remains, so the encoder's count explains 0.4 % of
    it, and 67 % of what remains in the encoder, the one signal it moves: it is judged there."""
    import gmrt_truth
    from gmrt_doctor.bagio import read_recording
    from gmrt_doctor.diagnose import SIGNAL_SHARE, diagnose
    c, _ = _truth_bag(tmp_path, 2, 108)
    assert [e['form'] for e in c.effects] == ['encoder_truncating', 'bull_gear_contact']
    d = diagnose(read_recording(tmp_path / 'bag'), azimuth, candidates=_lib('backlash', 'quantization'),
                 jobs=2, max_effects=2)
    assert [e.hypothesis.key for e in d.effects] == ['backlash/mesh', 'quantization/encoder'], d.rounds
    assert d.effects[1].params['encoder_bits'] == 15
    ev = d.effects[1].hypothesis.one_signal
    assert ev['signal'] == 'encoder' and ev['picked'] and ev['share'] >= SIGNAL_SHARE
    from gmrt_doctor.diagnose import NEXT_SHARE
    assert d.rounds[1]['share_of_remaining'] < NEXT_SHARE      # the whole-data rule would have stopped
    assert d.rounds[1]['judged_on'] == 'encoder'
    assert d.as_json()['effects'][1]['judged_on'] == 'encoder'
    assert 'of what remained in encoder' in d.effects[1].explains


def test_a_gearbox_backlash_is_tried_in_the_gearbox(tmp_path, azimuth):
    """Independent truth (bench plan case 99, seed 2): a position-loop computation delay of 88 ms and a
    137 arcsec dead band in the gearbox (1722 arcsec at the pinion shaft, with contact damping). Against the
    nominal model the library's gearbox form (the gap across K_mg, the pinion on the dish's side) fits better
    than a dead band in the mesh; beside the delay the two forms come within 4 % of held-out gain of each
    other (either is the family; neither recovers the width there: the delay fit sits at its 100 ms bound)."""
    from gmrt_doctor.bagio import read_recording
    from gmrt_doctor.diagnose import diagnose
    c, _ = _truth_bag(tmp_path, 2, 99)
    assert [(e['family'], e['form']) for e in c.effects] == [('delay', 'computation'), ('backlash', 'gearbox')]
    d = diagnose(read_recording(tmp_path / 'bag'), azimuth, candidates=_lib('backlash', 'delay/demand'), jobs=2,
                 max_effects=2)
    assert {e.hypothesis.effect for e in d.effects} == {'delay', 'backlash'}, d.rounds
    first = {s['key']: s for s in d.rounds[0]['scores']}
    assert first['backlash/gearbox']['claimable'] and first['backlash/mesh']['claimable']
    assert first['backlash/gearbox']['heldout_gain'] > first['backlash/mesh']['heldout_gain'] + 0.03


def test_a_second_effect_left_under_a_mismatch_but_above_the_noise_is_looked_for(tmp_path, azimuth):
    """Independent truth (bench plan case 6, seed 2): a 62 ms position-loop computation delay and J_c +30 %.
    With the delay in the model, V_cmd's mean squared residual is 1.50 noise variances: under a mismatch
    (1.5 + 5 sqrt(2/n)), and forward selection used to stop there. It goes on above CONTINUE_LEVEL (1.2), and
    the inertia is found (J_c x1.19 against the truth's x1.30: the load form moves J_uc beside it)."""
    from gmrt_doctor.bagio import read_recording
    from gmrt_doctor.diagnose import diagnose
    c, _ = _truth_bag(tmp_path, 2, 6)
    assert [(e['family'], e['form']) for e in c.effects] == [('delay', 'computation'), ('inertia', 'J_c')]
    d = diagnose(read_recording(tmp_path / 'bag'), azimuth, candidates=_lib('delay/demand', 'inertia/load'), jobs=2,
                 max_effects=2)
    assert [e.hypothesis.key for e in d.effects] == ['delay/demand', 'inertia/load'], d.rounds
    assert d.effects[0].params['seconds'] == pytest.approx(c.effects[0]['params']['seconds'], abs=0.002)
    assert d.effects[1].params['J_c'] == pytest.approx(c.effects[1]['params']['factor'] * azimuth.mechanics.J_c,
                                                       rel=0.12)
