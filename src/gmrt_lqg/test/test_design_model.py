"""The eq 3.16 design model against the Appendix A programs."""
import numpy as np

from gmrt_lqg.design_model import design_model, design_ss, rigid_mode

from lqg_testlib import program_matrices


def test_matrices_equal_the_programs(p_lqr, p_lqtr):
    for p, juc in ((p_lqr, 10.9e6), (p_lqtr, 8.9e6)):
        m = design_model(p)
        A, B, C2, d = program_matrices(juc)
        assert np.array_equal(m.A, A)          # bit for bit
        assert np.array_equal(m.B, B)
        np.testing.assert_allclose(m.C_I[0] * m.kf, C2, rtol=0, atol=1e-15)   # the program's current row
        assert m.D_I[0, 0] * m.kf == d['Zz0'] * d['N']


def test_condition_number_is_the_seeds(p_lqr):
    c = np.linalg.cond(design_model(p_lqr).A)
    assert 1e23 < c < 1e24, c            # the seed: "about 5e23"


def test_rigid_mode_and_state_space(p_az):
    m = design_model(p_az)
    r = rigid_mode(m)
    assert np.max(np.abs(m.A @ r)) < 1e-9 * np.max(np.abs(m.A))
    sys = design_ss(p_az, wind=True)
    assert sys.ninputs == 2 and sys.noutputs == 4 and sys.nstates == 10
    assert list(sys.output_labels) == ['omega_m', 'theta_c', 'z', 'I_a']
