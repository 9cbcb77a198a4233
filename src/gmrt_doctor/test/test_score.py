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



def test_the_tie_rules_keep_their_order_and_promote_only_a_plant_change(tell_apart):
    # fewer parameters first (an inertia of 1 parameter within the tie, beside two of 2)
    hyps = [_h('current_sense_gain/loop', 0.95, k=2), _h('torque_constant/torque', 0.949, k=2),
            _h('inertia/load', 0.945, k=1)]
    assert pick(hyps, obj=None)[1].key == 'inertia/load'
    # another sensor inside a loop is not "a plant change"
    hyps = [_h('current_sense_gain/loop', 0.95), _h('tacho_gain/loop', 0.949)]
    assert pick(hyps, obj=None)[1].key == 'current_sense_gain/loop'


def test_the_bench_counts_an_indistinguishable_family_only_one_to_one():
    from gmrt_doctor.bench import _matched
    kt = {'effect': 'torque_constant', 'indistinguishable_from': ['current_sense_gain']}
    off = {'effect': 'tacho_offset', 'indistinguishable_from': []}
    assert _matched(['tacho_offset', 'current_sense_gain'], [kt, off])      # each truth has its own effect
    assert not _matched(['torque_constant', 'current_sense_gain'], [kt])    # one effect is not two
    assert not _matched(['tacho_offset', 'current_sense_gain'], [off])
