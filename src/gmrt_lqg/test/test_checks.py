"""Bad design input is refused with an error that names the matrix, the key and the state."""
import numpy as np
import pytest

from gmrt_common.params import ParamError, replace
from gmrt_lqg.checks import DesignError
from gmrt_lqg.design_model import STATE_LABELS, design_model
from gmrt_lqg.estimator import kalman_gain
from gmrt_lqg.lqi import lqi_design
from gmrt_lqg.lqr import lqr_design
from gmrt_lqg.regulator import lq_regulator


def test_q_not_psd(p_lqr):
    m = design_model(p_lqr)
    Q = np.zeros((10, 10))
    Q[4, 4] = -3.0
    with pytest.raises(DesignError, match=r'Q \(lqg.lqr_Q\) is not positive semi-definite: eigenvalue -3 '
                                          r'on state x5 \(theta_c\)'):
        lq_regulator(m.A, m.B, Q, [[1.0]], q_name='Q (lqg.lqr_Q)', r_name='R (lqg.lqr_R)', labels=STATE_LABELS)
    # through the parameter file the range check names the key and the element
    q = list(p_lqr.lqg.lqr_Q)
    q[4] = -3.0
    with pytest.raises(ParamError, match=r"lqg.lqr_Q.*element 4"):
        replace(p_lqr, {'lqg.lqr_Q': q})


def test_r_not_pd(p_lqr):
    m = design_model(p_lqr)
    with pytest.raises(DesignError, match=r'R \(lqg.lqr_R\) is not positive definite'):
        lq_regulator(m.A, m.B, np.diag(p_lqr.lqg.lqr_Q), [[0.0]], q_name='Q (lqg.lqr_Q)', r_name='R (lqg.lqr_R)')
    with pytest.raises(ParamError, match='lqg.lqr_R'):
        replace(p_lqr, {'lqg.lqr_R': 0.0})


def test_dimension_mismatch(p_lqr):
    m = design_model(p_lqr)
    with pytest.raises(DesignError, match=r'Q \(lqg.lqr_Q\) has shape 9x9, expected 10x10 \(dimension mismatch\)'):
        lq_regulator(m.A, m.B, np.eye(9), [[1.0]], q_name='Q (lqg.lqr_Q)', r_name='R (lqg.lqr_R)')
    with pytest.raises(DesignError, match=r'R \(lqg.estimator_R\) has shape 2x2, expected 3x3'):
        kalman_gain(m.A, m.C, np.eye(10), np.eye(2))
    with pytest.raises(ParamError, match=r'lqg.estimator_R.*expected 3 numbers'):
        replace(p_lqr, {'lqg.estimator_R': [1.0, 1.0]})


def test_not_detectable(p_lqr):
    # no weight at all: the rigid-body mode (the position integrator) is invisible to the cost
    p = replace(p_lqr, {'lqg.lqr_Q': [0.0] * 10})
    with pytest.raises(DesignError, match=r'LQR: \(A, Q \(lqg.lqr_Q\)\) is not detectable: mode .* weighted in Q'):
        lqr_design(p)
    # an estimator without the encoder cannot see the dish position
    m = design_model(p_lqr)
    C = m.C[[0, 2]]
    with pytest.raises(DesignError, match=r'not detectable: mode .*not seen by the measurements'):
        kalman_gain(m.A, C, np.diag(p_lqr.lqg.estimator_Q), np.eye(2))
    with pytest.raises(DesignError, match='lqg.integral_Q'):
        lqi_design(replace(p_lqr, {'lqg.integral_Q': 0.0}))


def test_not_stabilisable(p_lqr):
    m = design_model(p_lqr)
    with pytest.raises(DesignError, match=r'is not stabilisable: mode .* cannot be moved by the input'):
        lq_regulator(m.A, np.zeros((10, 1)), np.diag(p_lqr.lqg.lqr_Q), [[1.0]], q_name='Q', r_name='R',
                     labels=STATE_LABELS, label='LQR')
