"""Gains against the seed's printed numbers (eq 3.28, 3.55, 3.56, 3.68), Table 3.1, the LQR current."""
import numpy as np
import pytest

from gmrt_common.params import replace
from gmrt_lqg.estimator import TABLE_3_1, estimator_design, estimator_errors
from gmrt_lqg.lqr import lqr_design, lqr_response, program_x0
from gmrt_lqg.report import SEED, seed_Ke
from gmrt_lqg.tracker import tracker_design

from lqg_testlib import within_seed


@pytest.fixture(scope='module')
def tracker(p_lqtr):
    return tracker_design(p_lqtr)


@pytest.fixture(scope='module')
def estimator(p_lqtr, tracker):
    return estimator_design(p_lqtr, tracker)


def test_lqr_gain_eq_3_28(p_lqr):
    d = lqr_design(p_lqr)
    assert within_seed(d.K, SEED['K']) == []
    assert d.solution.residual < 1e-9
    assert np.all(d.poles.real < 0)


def test_lqr_peak_current(p_lqr):
    d = lqr_design(p_lqr)
    r = lqr_response(d, program_x0(d.model, p_lqr.lqg.lqr_offset))
    peak = np.max(np.abs(r['I_a']))
    assert peak <= 80.0                       # the current limit
    assert abs(peak - SEED['I_peak']) / SEED['I_peak'] < 0.04, peak   # "about 79 A": 76.6 A
    assert abs(r['theta_c'][-1]) < 1e-3 * p_lqr.lqg.lqr_offset


def test_tracker_gains_eq_3_55_3_56(tracker):
    assert within_seed(tracker.K1, SEED['K1']) == []
    assert within_seed(tracker.K2, SEED['K2']) == []
    assert tracker.sylvester_residual < 1e-12


def test_estimator_gain_eq_3_68(estimator):
    Ke = seed_Ke()
    assert Ke[0, 0] == 1.07106288 and Ke[1, 0] == -9797895.87647351   # column by column
    assert within_seed(estimator.Ke, Ke) == []                         # rows = states
    assert within_seed(estimator.Ke.T, Ke.T) == []                     # rows = printed columns
    assert np.max(np.abs(estimator.Ke - Ke) / np.abs(Ke)) < 1e-4       # in fact to 5e-5
    assert np.all(estimator.error_poles.real < 0)


def test_eq_3_69_printed_weight_does_not_reproduce(p_lqtr, tracker):
    q = list(p_lqtr.lqg.estimator_Q)
    q[0] = q[9] = 1e5                      # eq 3.69 as printed (the program has 10e5 = 1e6)
    e = estimator_design(replace(p_lqtr, {'lqg.estimator_Q': q}), tracker)
    rel = np.abs(e.Ke - seed_Ke()) / np.abs(seed_Ke())
    assert np.sum(rel > 0.01) >= 20 and np.max(rel) > 0.5


def test_table_3_1_order_of_magnitude(p_lqtr, estimator):
    err = np.abs(estimator_errors(estimator, p_lqtr.lqg.ramp_rate)['error'][-1])
    idx = {'theta_m': 0, 'theta_g': 2, 'theta_c': 4, 'theta_uc': 6, 'z': 8, 'w': 9}
    for name, seed in TABLE_3_1.items():
        ratio = err[idx[name]] / seed
        assert 10**-0.5 < ratio < 10**0.5, (name, err[idx[name]], seed)
    # five of the six agree to 4 digits: the table is lsim's zero-order hold, not estimator error
    for name in ('theta_g', 'theta_c', 'theta_uc', 'z', 'w'):
        assert abs(err[idx[name]] / TABLE_3_1[name] - 1) < 1e-3, name
