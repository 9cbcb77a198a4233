"""The pick among fitted candidates (gmrt_doctor.score.pick), on stub hypotheses: no simulation."""
import pytest

from gmrt_doctor import score
from gmrt_doctor.score import Hypothesis, pick


def _h(key, gain, k=1):
    fam, form = key.split('/')
    return Hypothesis(effect=fam, form=form, acts_at='', status='fitted', params={}, sd={}, units={}, k=k,
                      nrmse_before=1.0, nrmse_after=0.1, heldout_nrmse_before=1.0, heldout_nrmse_after=0.1,
                      score=gain, gain=gain, t_stat=10.0, z=100.0, p_value=1e-9, significant=True,
                      identifiable=True, notes=[], fit=key)


@pytest.fixture
def tell_apart(monkeypatch):
    """distinguishable(obj, a, b) from a table of pairs (the stub fits are the keys); 0.5 otherwise."""
    table = {}
    monkeypatch.setattr(score, 'distinguishable', lambda obj, a, b: table.get((a, b), 0.5))
    return table


def test_a_plant_change_is_named_before_an_in_loop_sensor_it_cannot_be_told_from(tell_apart):
    # bench seed 1 case 82 (a K_t 27 % low on a position ramp): the MCC current sense in the loop led
    # by 1e-5 of held-out gain, Wilcoxon p = 0.19
    hyps = [_h('current_sense_gain/loop', 0.98227), _h('torque_constant/torque', 0.98226),
            _h('coulomb_friction/viscous', 0.98222)]
    tell_apart[('current_sense_gain/loop', 'coulomb_friction/viscous')] = 1e-4
    _, chosen = pick(hyps, obj=None)
    assert chosen.key == 'torque_constant/torque'
    assert 'current_sense_gain' in chosen.indistinguishable
    assert any('sensor error inside a loop' in n for n in chosen.notes)


def test_an_in_loop_sensor_the_recording_tells_apart_stays_named(tell_apart):
    # a test that excites the current loop (its gain moves with the sense gain) separates the two
    hyps = [_h('current_sense_gain/loop', 0.95), _h('torque_constant/torque', 0.948)]
    tell_apart[('current_sense_gain/loop', 'torque_constant/torque')] = 1e-6
    _, chosen = pick(hyps, obj=None)
    assert chosen.key == 'current_sense_gain/loop'
    assert 'torque_constant' not in chosen.indistinguishable


def test_an_in_loop_sensor_that_fits_markedly_better_stays_named(tell_apart):
    hyps = [_h('current_sense_gain/loop', 0.95), _h('torque_constant/torque', 0.90)]
    _, chosen = pick(hyps, obj=None)
    assert chosen.key == 'current_sense_gain/loop'


# ------------------------------------------------------------------ a resonance the model does not have
def _remainder(f_peak, db=20.0, share=0.95, signal='V_cmd'):
    return {'mismatched_signals': [signal],
            'bands': {signal: [{'f_lo': 0.8 * f_peak, 'f_hi': 1.2 * f_peak, 'f_peak': f_peak,
                                'peak_db_above_noise': db, 'power_share': share}]}}


def test_a_residual_peak_far_from_every_model_mode_is_a_mode_the_library_lacks(azimuth):
    from gmrt_doctor.modes import model_mode_frequencies, unmodelled_resonance
    modes = model_mode_frequencies(azimuth)
    # the mechanics (free 1.48 and 6.0 Hz, motor held 1.20 and 5.95 Hz) and the closed velocity loop
    assert [round(m, 2) for m in modes if m < 10] == [1.2, 1.26, 1.48, 1.56, 5.95, 5.99, 6.0]
    # bench seed 1 case 4: a 3.13 Hz appendage (41 % of J_c) left V_cmd's residual peaked at 3.1 Hz
    found = unmodelled_resonance(_remainder(3.125), azimuth, {'V_cmd': 500.0})
    assert found['f_hz'] == 3.125 and found['signal'] == 'V_cmd'
    # near a mode of the model, too low, too weak, too spread, or past the DAQ's band: not claimed
    assert unmodelled_resonance(_remainder(1.9), azimuth, {}) is None
    assert unmodelled_resonance(_remainder(0.3), azimuth, {}) is None
    assert unmodelled_resonance(_remainder(3.125, db=8.0), azimuth, {}) is None
    assert unmodelled_resonance(_remainder(3.125, share=0.3), azimuth, {}) is None
    assert unmodelled_resonance(_remainder(90.0), azimuth, {'V_cmd': 200.0}) is None
    assert unmodelled_resonance(_remainder(3.125, signal='encoder'), azimuth, {}) is None
