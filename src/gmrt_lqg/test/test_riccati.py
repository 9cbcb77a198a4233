"""The Riccati solvers on the badly conditioned design: residuals, cross-checks, loud failure."""
import numpy as np
import pytest

from gmrt_lqg.design_model import design_model
from gmrt_lqg.estimator import estimator_design
from gmrt_lqg.riccati import RiccatiError, care, care_residual, dare


def test_estimator_solvers_disagree_and_the_wrong_one_is_rejected(p_lqtr):
    e = estimator_design(p_lqtr)
    by = {c.solver: c for c in e.solution.candidates}
    bad = by['scipy-unbalanced']
    # the unbalanced scipy solve looks converged by the normwise residual but is wrong
    assert bad.residual_norm < 1e-6 and bad.residual > 0.1 and not bad.trusted
    assert np.max(np.abs(bad.K - e.solution.K) / np.max(np.abs(e.solution.K), axis=1, keepdims=True)) > 0.05
    trusted = [c for c in e.solution.candidates if c.trusted and c.agrees]
    assert {c.solver.split('(')[0] for c in trusted} >= {'scipy', 'schur-scaled', 'newton'}
    assert e.solution.residual < 1e-8 and e.solution.spread < 1e-6


def test_every_design_solution_has_a_small_residual(p_lqr):
    m = design_model(p_lqr)
    Q = np.diag(p_lqr.lqg.lqr_Q)
    s = care(m.A, m.B, Q, [[1.0]])
    r, rn = care_residual(m.A, m.B, Q, [[1.0]], s.P)
    assert r == pytest.approx(s.residual) and r < 1e-9 and rn < 1e-9


def test_untrustworthy_problem_fails_loudly():
    # an unstable mode the input cannot reach: no stabilising solution exists
    A = np.array([[1.0, 0.0], [0.0, -1.0]])
    B = np.array([[0.0], [1.0]])
    with pytest.raises(RiccatiError, match='no route gave a trusted solution'):
        care(A, B, np.eye(2), [[1.0]], label='test')
    with pytest.raises(RiccatiError):
        dare(np.array([[1.5, 0.0], [0.0, 0.5]]), B, np.eye(2), [[1.0]])


def test_dare_routes_agree_on_a_simple_problem():
    A = np.array([[1.0, 0.1], [0.0, 1.0]])
    B = np.array([[0.005], [0.1]])
    s = dare(A, B, np.diag([1.0, 0.1]), [[0.01]])
    assert s.residual < 1e-10 and np.max(np.abs(s.closed_loop_poles)) < 1
