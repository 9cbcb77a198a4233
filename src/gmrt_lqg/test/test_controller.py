"""The sampled LQG controller: stability and margins at the chosen rate, DAC limit, bumpless
take-over, measured signals only, integral action under a constant disturbance torque."""
import numpy as np
import pytest
import scipy.linalg as sla

from gmrt_common.params import replace
from gmrt_lqg.analysis import analog_plant, closed_loop_matrices, design_plant, rate_study, sampled_loop
from gmrt_lqg.controller import LqgController
from gmrt_lqg.discrete import discrete_design, sampled_noise
from gmrt_lqg.lqi import augmented, disturbance_step, lqi_design
from gmrt_lqg.tracker import tracker_design


@pytest.fixture(scope='module')
def designs(p_az):
    return {i: discrete_design(p_az, integral=i) for i in (False, True)}


def test_chosen_rate_is_stable_with_margins_on_both_plants(p_az, designs):
    assert p_az.lqg.rate == 20.0
    ana = analog_plant(p_az)
    for d in designs.values():
        for plant in (design_plant(d), ana):
            L = sampled_loop(d, plant)
            assert L.stable, L.text()
            assert L.margins.phase_margin_deg > 30 and L.margins.vector_margin > 0.5, L.text()
            assert L.margins.gain_margin_db > 6 and L.margins.gain_margin_low_db < -6, L.text()
            assert L.bandwidth_hz > 1.0, L.text()


def test_the_servo_computer_rate_is_not_enough(p_az):
    (lo_model, lo_analog), = rate_study(p_az, rates=(10.0,), integral=True)
    assert lo_analog.margins.vector_margin < 0.5 and lo_analog.margins.phase_margin_deg < 35


def test_discrete_design_tends_to_the_continuous_one(p_lqtr):
    d = discrete_design(p_lqtr, rate=1000.0, integral=False)
    t = tracker_design(p_lqtr)
    assert np.max(np.abs(d.K1 - t.K1) / np.max(np.abs(t.K1))) < 0.03
    assert abs(d.K2[0, 0] / t.K2[0, 0] - 1) < 0.03


def test_sampled_noise_doubling_matches_fine_quadrature(p_az):
    d = discrete_design(p_az, integral=False)
    A = d.model.A
    Qc = np.diag(p_az.lqg.estimator_Q)
    Qn = sampled_noise(A, Qc, d.T)
    # trapezoid on a fine grid of the (smooth, slow part of the) integral, diagonal of theta_c
    s = np.linspace(0, d.T, 4001)
    vals = [sla.expm(A * si) @ Qc @ sla.expm(A * si).T for si in s]
    ref = np.trapezoid(np.array(vals), s, axis=0)
    assert abs(Qn[4, 4] / ref[4, 4] - 1) < 1e-4


def _meas(p, x, i):
    return {'tacho': p.motor.k_tacho * x[1], 'encoder': x[4], 'z': x[8]}


def test_output_limited_to_dac_range(p_az, designs):
    c = LqgController(p_az, designs[True])
    u = c.update([0.0, 0.0, 0.0], theta_ref=0.1)       # a 5.7 deg error
    assert u == p_az.position_loop.dac_range
    u = c.update([0.0, 0.0, 0.0], theta_ref=-0.1)
    assert u == -p_az.position_loop.dac_range


def test_measurements_are_the_three_antenna_signals(p_az, designs):
    c = LqgController(p_az, designs[True])
    with pytest.raises(KeyError, match="'z'"):
        c.step(0.0, 0.0, {'tacho': 0.0, 'encoder': 0.0})
    with pytest.raises(ValueError, match='lqg.rate'):
        c.step(0.05, 0.0, {'tacho': 0.0, 'encoder': 0.0, 'z': 0.0})
        c.step(0.15, 0.0, {'tacho': 0.0, 'encoder': 0.0, 'z': 0.0})


@pytest.mark.parametrize('integral', [False, True])
def test_bumpless_take_over_while_tracking(p_az, designs, integral):
    """Take over at a 10 Hz-loop tick from steady sidereal tracking: no jump in the demand."""
    d = designs[integral]
    m = d.model
    rate = p_az.lqg.ramp_rate
    # the steady ramp state of the design model and the demand that holds it
    c = LqgController(p_az, d)
    from gmrt_lqg.design_model import rigid_mode
    r = rigid_mode(m)
    M = np.vstack([np.hstack([m.A, m.B]), np.hstack([m.C_theta, [[0.0]]])])
    sol = np.linalg.lstsq(M, np.concatenate([rate * r, [0.3]]), rcond=None)[0]
    x, u_last = sol[:10], sol[10]
    c.reset_from(_meas(p_az, x, 0), u_last, 0.3, rate)
    us = []
    Phi, Gam = d.Phi, d.Gamma[:, 0]
    th_ref = 0.3
    for k in range(200):
        us.append(c.update([x[1], x[4], x[8]], th_ref))
        x = Phi @ x + Gam * us[-1]
        th_ref += rate * d.T
    us = np.array(us)
    assert us[0] == pytest.approx(u_last, abs=1e-12)           # the first tick outputs the last command
    assert np.max(np.abs(np.diff(us))) < 0.02 * max(abs(u_last), 0.1)   # no bump afterwards
    assert abs(x[4] - th_ref) < 1e-6                           # still on track (< 0.2 arcsec)


def test_bumpless_from_the_batch_simulators_call(p_az, designs):
    c = LqgController(p_az, designs[True])
    c.reset_from(0.0, 0.0, {'tacho': 0.0, 'encoder': 0.0, 'z': 0.0}, 1.5)
    assert c.step(0.0, 0.0, {'tacho': 0.0, 'encoder': 0.0, 'z': 0.0}) == pytest.approx(1.5)


def test_integral_action_removes_the_steady_disturbance_error(p_az, designs):
    tau = 1e5   # N m on the dish
    # continuous LQI vs tracker
    lq = lqi_design(p_az)
    Az, Bz, Bwz, _ = augmented(lq.model)
    Kz = np.hstack([lq.K1, lq.Ki])
    x_ss = disturbance_step(Az + Bz @ Kz, Bwz, tau)
    assert abs(x_ss[4]) < 1e-12
    t = tracker_design(p_az)
    x_t = disturbance_step(t.model.A + t.model.B @ t.K1, t.model.Bw, tau)
    assert abs(x_t[4]) * 206265 > 5.0                          # the tracker alone keeps an error
    # the sampled loops on the analog model: steady state of x+ = Acl x + Bw tau
    ana = analog_plant(p_az)
    err = {}
    for i, d in designs.items():
        Acl, _, Bw, Ccl, _ = closed_loop_matrices(d, ana)
        xs = np.linalg.solve(np.eye(Acl.shape[0]) - Acl, Bw[:, 0] * tau)
        err[i] = (Ccl[1] @ xs) * 206265
    assert abs(err[True]) < 1e-6 and abs(err[False]) > 5.0


def test_estimator_model_choice(p_lqtr):
    d_cl = discrete_design(p_lqtr, integral=False)
    d_pl = discrete_design(replace(p_lqtr, {'lqg.estimator_model': 'plant'}), integral=False)
    assert not np.allclose(d_cl.M, d_pl.M)
