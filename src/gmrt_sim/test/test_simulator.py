"""The hybrid simulator: kernel exactness, friction, limits, the reference integration."""
import math

import numpy as np
import pytest
import scipy.linalg

from gmrt_common.kernel import Config, advance
from gmrt_common.params import replace
from gmrt_position_loop.commands import Ramp, Step, VelocityStep
from gmrt_sim.analog import INPUTS, OUTPUTS, AnalogModel, analog_system
from gmrt_sim.batch import Scenario, Simulator
from gmrt_sim.reference import ReferenceSimulator

ARCSEC = 180 / math.pi * 3600


def test_kernel_is_exact_for_the_linear_mode(azimuth):
    m = AnalogModel.build(azimuth)
    n = 400
    u = np.zeros((n, len(INPUTS)))
    u[:, 0] = 0.3
    x = np.zeros(m.A.shape[1])
    y = np.zeros((1, len(OUTPUTS)))
    xs = np.zeros((1, x.size))
    c0 = Config()
    advance(x, u, m.Phi, m.Gam, m.C, m.D, c0.cfg, c0.idx, y, xs, n, np.zeros(n, dtype=np.int64), c0.fb, c0.fbpos)
    # exact solution of x' = A x + B u from 0 over n h with constant u
    A, B = m.A[0], m.B[0]
    M = np.zeros((A.shape[0] + 1, A.shape[0] + 1))
    M[:-1, :-1], M[:-1, -1] = A, B @ u[0]
    xe = scipy.linalg.expm(M * n * m.h)[:-1, -1]
    np.testing.assert_allclose(x, xe, rtol=1e-8, atol=1e-12)


def test_compiled_and_python_kernels_agree(azimuth):
    from gmrt_common import kernel
    if not kernel.HAVE_NUMBA:
        pytest.skip('numba not installed')
    sim = Simulator(azimuth)
    m = sim.model
    n = 2000
    u = np.zeros((n, len(INPUTS)))
    u[:, 0] = 1.0
    outs = []
    for fn in (kernel.advance, kernel.advance.py_func):
        x = np.zeros(m.A.shape[1])
        y = np.zeros((n // 10, len(OUTPUTS)))
        xs = np.zeros((n // 10, x.size))
        fn(x, u, m.Phi, m.Gam, m.C, m.D, sim.cfg.cfg, sim.cfg.idx, y, xs, 10, np.zeros(n, dtype=np.int64),
           sim.cfg.fb.copy(), sim.cfg.fbpos.copy())
        outs.append(y)
    np.testing.assert_allclose(outs[0], outs[1], rtol=1e-12, atol=1e-12)


def test_stiction_holds_a_motor_at_rest(azimuth):
    """A demand whose torque stays under T_s leaves the motor-only shaft exactly at rest."""
    p = replace(azimuth, {'sim.load': 'motor_only'})
    sim = Simulator(p)
    # 2 mV demand -> current well below T_s / K_t = 2.3 A
    r = sim.run(Scenario(duration=1.0, test_input=VelocityStep(0.002), controller='none', record_every=0.01))
    assert np.abs(r.signal('omega_m')).max() < 1e-12
    assert np.abs(r.signal('I_a')).max() < p.effects.coulomb_friction.T_s / p.motor.K_t
    r = sim.run(Scenario(duration=1.0, test_input=VelocityStep(0.5), controller='none', record_every=0.01))
    assert r.signal('omega_m')[-1] > 5.0


def test_current_limit_is_enforced(azimuth):
    sim = Simulator(azimuth)
    r = sim.run(Scenario(duration=1.0, test_input=VelocityStep(10.0), controller='none', record_every=0.0005))
    assert np.abs(r.signal('I_a')).max() == pytest.approx(80.0, rel=0.03)   # the current loop holds the limit
    assert np.abs(r.signal('E_a')).max() <= azimuth.current_loop.E_max + 1e-9
    low = Simulator(replace(azimuth, {'effects.current_saturation.I_max': 60.0}))
    r2 = low.run(Scenario(duration=1.0, test_input=VelocityStep(10.0), controller='none', record_every=0.0005))
    assert np.abs(r2.signal('I_a')).max() == pytest.approx(60.0, rel=0.03)
    off = Simulator(replace(azimuth, {'effects.current_saturation.enabled': False}))
    r3 = off.run(Scenario(duration=1.0, test_input=VelocityStep(10.0), controller='none', record_every=0.0005))
    assert np.abs(r3.signal('I_a')).max() > 80.5   # then only the op-amp rail and the 150 V amplifier limit


def test_speed_saturation_limits_the_demand(azimuth):
    sim = Simulator(azimuth)
    r = sim.run(Scenario(duration=6.0, test_input=VelocityStep(15.0), controller='none', record_every=0.01))
    assert r.signal('omega_m')[-1] < azimuth.limits.speed_max * 1.01


def test_delay_shifts_the_response(azimuth):
    d = 0.05
    a = Simulator(azimuth).run(Scenario(duration=1.0, test_input=VelocityStep(1.0, t0=0.1), controller='none',
                                        record_every=0.001))
    b = Simulator(replace(azimuth, {'effects.delay.enabled': True, 'effects.delay.seconds': d})).run(
        Scenario(duration=1.0, test_input=VelocityStep(1.0, t0=0.1), controller='none', record_every=0.001))
    k = int(round(d / 0.001))
    np.testing.assert_allclose(b.signal('omega_m')[k:], a.signal('omega_m')[:-k], atol=1e-9)


def test_backlash_changes_the_reversal(azimuth):
    from gmrt_position_loop.commands import Sine
    q = replace(azimuth, {'effects.backlash.enabled': True, 'effects.backlash.width': 2e-4})
    sc = Scenario(duration=4.0, test_input=Sine(1.0, 0.5), controller='none', record_every=0.001)
    a = Simulator(azimuth).run(sc)
    b = Simulator(q).run(sc)
    gap = np.abs(b.signal('delta_mesh')) < 1e-4
    assert gap.any() and not (np.abs(a.signal('delta_mesh')) < 1e-12).all()
    assert np.abs(b.signal('theta_c') - a.signal('theta_c')).max() > 1e-5


def test_reference_integration_agrees_on_tracking(azimuth):
    sc = Scenario(duration=20.0, reference=Ramp(), initial='tracking', record_every=0.1)
    a = Simulator(azimuth).run(sc)
    b = ReferenceSimulator(azimuth).run(sc)
    assert np.abs(a.signal('theta_c') - b.signal('theta_c')).max() * ARCSEC < 1e-3
    assert np.array_equal(a.encoder, b.encoder)


def test_tracking_initial_state_is_steady(azimuth):
    p = replace(azimuth, {'effects.quantization.enabled': False})
    r = Simulator(p).run(Scenario(duration=10.0, reference=Ramp(), initial='tracking', record_every=0.1))
    e = (Ramp()(r.t) - r.signal('theta_c')) * ARCSEC
    assert np.abs(e).max() < 1e-3


def test_step_runs_are_deterministic(azimuth):
    sc = Scenario(duration=5.0, reference=Step(math.radians(0.5)))
    a = Simulator(azimuth).run(sc)
    b = Simulator(azimuth).run(sc)
    assert np.array_equal(a.outputs, b.outputs)


def test_current_loop_bandwidth_effect(azimuth):
    from gmrt_velocity_loop.bandwidth import current_loop_bandwidth, effective
    q = replace(azimuth, {'effects.current_loop_bandwidth.enabled': True,
                          'effects.current_loop_bandwidth.bandwidth_hz': 10.0})
    assert current_loop_bandwidth(effective(q)) == pytest.approx(10.0, rel=1e-3)
    q = replace(q, {'effects.current_loop_bandwidth.bandwidth_hz': 1000.0})
    assert current_loop_bandwidth(effective(q)) == pytest.approx(1000.0, rel=1e-3)


def test_analog_system_is_stable_in_every_mode(azimuth):
    for clamped in (False, True):
        for saturated in (False, True):
            s = analog_system(azimuth, clamped, saturated)
            ev = np.linalg.eigvals(s.A)
            assert np.all(ev.real < 1e-9), (clamped, saturated)


@pytest.fixture(scope='module')
def pair_params(azimuth):
    return replace(azimuth, {'sim.motors': 'pair'})


def test_pair_without_bias_or_backlash_is_the_equivalent_motor(azimuth, pair_params):
    """The two counter-torqued motors, split from the seed's equivalent, reproduce it exactly."""
    sc = Scenario(duration=20.0, reference=Step(math.radians(1.0), t0=1.0), record_every=0.01)
    a = Simulator(azimuth).run(sc)
    b = Simulator(pair_params).run(sc)
    for name in ('theta_c', 'omega_m', 'I_a', 'V_cmd', 'V_tacho'):
        scale = np.abs(a.signal(name)).max()
        assert np.abs(a.signal(name) - b.signal(name)).max() < 1e-6 * scale, name
    np.testing.assert_allclose(b.signal('I_a_a') + b.signal('I_a_b'), b.signal('I_a'), atol=1e-9)


def test_counter_torque_bias_removes_the_lost_motion(pair_params):
    from gmrt_position_loop.commands import Sine
    sc = Scenario(duration=10.0, test_input=Sine(2.0, 0.2), controller='none', record_every=0.001)
    half = 1.5e-4
    shares = {}
    for bias in (0.0, 5.0):
        q = replace(pair_params, {'effects.backlash.enabled': True, 'effects.backlash.width': 2 * half,
                                  'sim.bias_current': bias})
        r = Simulator(q).run(sc)
        both = (np.abs(r.signal('delta_mesh')) < half) & (np.abs(r.signal('delta_mesh_b')) < half)
        shares[bias] = both[2000:].mean()
        if bias:
            # the bias shows as opposite currents on top of the shared load current
            ia, ib = r.signal('I_a_a')[2000:], r.signal('I_a_b')[2000:]
            assert np.mean(ia - ib) == pytest.approx(2 * bias, rel=0.1)
    assert shares[0.0] > 0.2        # without bias both pinions float through every reversal
    assert shares[5.0] == 0.0       # with 5 A per motor one of them always holds the bull gear


def test_response_is_continuous_in_the_parameters_across_a_rail(azimuth):
    """A run that enters and leaves the amplifier rail moves smoothly with R_m.

    The switching instant is located inside the step (kernel blend), so there are
    no whole-step jumps: the second differences of the response along a fine
    R_m scan stay small next to its first differences.
    """
    vals = []
    for f in np.linspace(1.40, 1.42, 11):
        q = replace(azimuth, {'motor.R_m': azimuth.motor.R_m * f})
        r = Simulator(q).run(Scenario(duration=1.2, test_input=VelocityStep(3.0, t0=0.1), controller='none',
                                      record_every=0.001))
        assert r.signal('E_a').max() == pytest.approx(azimuth.current_loop.E_max)   # on the rail
        vals.append(r.signal('omega_m')[1000])
    d = np.diff(vals)
    assert np.all(np.sign(d) == np.sign(d[0]))                # monotonic
    assert np.abs(np.diff(d)).max() < 2.0 * np.abs(d).mean()  # no jumps of many steps' size


def test_lqg_runs_at_its_own_rate(azimuth):
    """controller='lqg' ticks at lqg.rate (20 Hz), not at the position loop's 10 Hz."""
    r = Simulator(azimuth).run(Scenario(duration=10.0, reference=Step(math.radians(0.1), t0=1.0),
                                        controller='lqg', record_every=0.01))
    assert np.diff(r.t_tick)[0] == pytest.approx(1.0 / azimuth.lqg.rate)
    assert np.degrees(r.signal('theta_c')[-1]) == pytest.approx(0.1, abs=0.005)


# ---------------------------------------------------------------- effect forms (the doctor's library)
def _composite_run(p, duration=12.0):
    from gmrt_position_loop.commands import from_spec
    f = from_spec({'kind': 'sum', 'parts': [{'kind': 'ramp_step', 'amplitude': 3.5, 'rise': 0.25, 't0': 1.0},
                                            {'kind': 'ramp_step', 'amplitude': -7.0, 'rise': 0.5, 't0': 4.0}]})
    return Simulator(p).run(Scenario(duration=duration, test_input=f, controller='none', record_every=0.002))


def test_current_limit_inside_the_mcc_card_leaves_cmd_a_free(azimuth):
    """at: current_loop limits the current as at: command does, but the measured cmd A is not clamped."""
    lim = {'effects.current_saturation.I_max': 45.0}
    r_cmd = _composite_run(replace(azimuth, lim))
    r_in = _composite_run(replace(azimuth, {**lim, 'effects.current_saturation.at': 'current_loop'}))
    for r in (r_cmd, r_in):
        assert np.max(np.abs(r.signal('I_a'))) < 47.0
    v_lim = 45.0 / 7.2727
    assert np.max(np.abs(r_cmd.signal('V_cmd'))) <= v_lim + 1e-9
    assert np.max(np.abs(r_in.signal('V_cmd'))) > v_lim + 0.5
    np.testing.assert_allclose(r_in.signal('I_a'), r_cmd.signal('I_a'), atol=2.0)


def test_armature_limiter_holds_the_current_near_its_threshold(azimuth):
    """at: armature: the amplifier cuts its voltage back by armature_gain per ampere above I_max, so the
    current holds at I_max plus a droop that shrinks as the limiter stiffens; cmd A is not clamped."""
    lim = {'effects.current_saturation.I_max': 45.0, 'effects.current_saturation.at': 'armature'}
    peaks = {}
    for g in (5.0, 20.0, 80.0):
        r = _composite_run(replace(azimuth, {**lim, 'effects.current_saturation.armature_gain': g}))
        i = np.abs(r.signal('I_a'))
        held = i > 45.0
        assert held.any()
        peaks[g] = float(np.percentile(i[held], 90))
        assert np.max(np.abs(r.signal('V_cmd'))) > 45.0 / 7.2727 + 0.5     # the command is not clamped
    assert 45.0 < peaks[80.0] < peaks[20.0] < peaks[5.0]
    # the droop is the amplifier's excess voltage over the gain: at most E_max / G
    assert peaks[80.0] < 45.0 + 150.0 / 80.0 + 0.5
    # continuous where it engages: the same run as the unlimited one up to the first time it acts
    r0 = _composite_run(replace(azimuth, {'effects.current_saturation.I_max': 500.0}))
    r1 = _composite_run(replace(azimuth, {**lim, 'effects.current_saturation.armature_gain': 20.0}))
    first = int(np.argmax(np.abs(r0.signal('I_a')) > 45.0))
    np.testing.assert_allclose(r1.signal('I_a')[:first], r0.signal('I_a')[:first], atol=1e-9)


def test_torque_saturation_bends_the_torque_above_i_sat(azimuth):
    """effects.torque_saturation: above I_sat the torque rises by slope K_t per ampere, so the loop asks
    more current for the same acceleration; below I_sat nothing changes."""
    r0 = _composite_run(azimuth)
    r1 = _composite_run(replace(azimuth, {'effects.torque_saturation.enabled': True,
                                          'effects.torque_saturation.I_sat': 30.0,
                                          'effects.torque_saturation.slope': 0.4}))
    i0, i1 = np.abs(r0.signal('I_a')), np.abs(r1.signal('I_a'))
    first = int(np.argmax(i0 > 30.0))
    np.testing.assert_allclose(r1.signal('I_a')[:first], r0.signal('I_a')[:first], atol=1e-9)
    assert np.max(i1) > np.max(i0) + 1.0 or np.percentile(i1, 95) > np.percentile(i0, 95) + 1.0


def test_soft_current_limit_with_a_knee_is_linear_below_it(azimuth):
    """effects.current_saturation.soft with soft_knee: the card's current reference passes unchanged up to
    k = soft_knee I_max, then bends by tanh towards I_max; the run equals the unlimited one until the demanded
    current first reaches the knee, and never exceeds the asymptote."""
    from gmrt_velocity_loop.current_loop import dc_gain
    lim = {'effects.current_saturation.I_max': 60.0, 'effects.current_saturation.at': 'current_loop',
           'effects.current_saturation.soft': True, 'effects.current_saturation.soft_knee': 0.7}
    r0 = _composite_run(replace(azimuth, {'effects.current_saturation.I_max': 500.0}))
    r1 = _composite_run(replace(azimuth, lim))
    i_dem0 = np.abs(r0.signal('V_cmd')) * dc_gain(azimuth.current_loop)
    first = int(np.argmax(i_dem0 > 0.7 * 60.0))
    assert first > 0
    np.testing.assert_allclose(r1.signal('I_a')[:first], r0.signal('I_a')[:first], atol=1e-9)
    i1 = np.abs(r1.signal('I_a'))
    assert 0.7 * 60.0 < np.max(i1) < 60.0 + 2.0           # the loop's overshoot of the reference aside
    assert np.max(i1) < np.max(np.abs(r0.signal('I_a'))) - 5.0


def test_brush_drop_is_a_resistance_below_its_knee_and_a_constant_drop_above(azimuth):
    """effects.brush_drop between the amplifier and the armature: below I_knee exactly a resistance
    V_b / I_knee in series with R_m; above it a constant V_b against the current, which the MCC PI's
    integrator supplies: the steady current is the nominal one and only E_a carries the drop."""
    br = {'effects.brush_drop.enabled': True}
    # (1) a knee above every current of the run: the same run as R_m + 1 ohm
    r_lin = _composite_run(replace(azimuth, {**br, 'effects.brush_drop.V_b': 100.0,
                                             'effects.brush_drop.I_knee': 100.0}))
    r_res = _composite_run(replace(azimuth, {'motor.R_m': azimuth.motor.R_m + 1.0}))
    for name in ('I_a', 'E_a', 'V_cmd', 'V_tacho'):
        np.testing.assert_allclose(r_lin.signal(name), r_res.signal(name), atol=1e-8, rtol=1e-9)
    # (2) a knee far below: at the end of each step's plateau the armature equation leaves V_b sign(I)
    V_b = 4.0
    r0 = _composite_run(azimuth)
    r1 = _composite_run(replace(azimuth, {**br, 'effects.brush_drop.V_b': V_b, 'effects.brush_drop.I_knee': 0.01}))
    m = azimuth.motor
    for t in (3.9, 11.9):
        k = int(round(t / 0.002))
        i, e, w = r1.signal('I_a')[k], r1.signal('E_a')[k], r1.signal('omega_m')[k]
        assert abs(i) > 0.1
        assert e - m.R_m * i - m.K_b * w == pytest.approx(V_b * np.sign(i), abs=0.02)
        assert i == pytest.approx(r0.signal('I_a')[k], abs=0.02)
        assert r1.signal('V_tacho')[k] == pytest.approx(r0.signal('V_tacho')[k], abs=1e-3)


def test_delay_in_the_tacho_feedback_is_inside_the_loop(azimuth):
    """A 40 ms delay on the demand shifts the response; in the tacho feedback it reshapes it (less damping)."""
    d = {'effects.delay.enabled': True, 'effects.delay.seconds': 0.04}
    r0 = _composite_run(azimuth)
    r_dem = _composite_run(replace(azimuth, d))
    r_tac = _composite_run(replace(azimuth, {**d, 'effects.delay.at': 'tacho'}))
    k = int(0.04 / 0.002)
    # the demand delay is a pure shift of the nominal response
    np.testing.assert_allclose(r_dem.signal('V_tacho')[k:], r0.signal('V_tacho')[:-k], atol=0.02)
    # inside the loop it is not: the step overshoots more
    assert np.max(r_tac.signal('V_tacho')) > np.max(r0.signal('V_tacho')) + 0.05


def test_amplifier_lag_slows_the_current_loop(azimuth):
    from gmrt_velocity_loop.bandwidth import current_loop_bandwidth
    bw0 = current_loop_bandwidth(azimuth)
    bw1 = current_loop_bandwidth(replace(azimuth, {'current_loop.amp_lag': 0.01}))
    bw2 = current_loop_bandwidth(replace(azimuth, {'current_loop.amp_lag': 0.03}))
    assert bw0 > 300.0 and bw1 < 0.5 * bw0 and bw2 < 0.5 * bw1


def test_stribeck_friction_falls_with_speed(azimuth):
    """With w_s > 0 the sliding friction is T_s near rest and T_c at speed: the same steady speed as Coulomb T_c."""
    fr = {'effects.coulomb_friction.T_c': 3.0, 'effects.coulomb_friction.T_s': 6.0}
    r_c = _composite_run(replace(azimuth, {**fr, 'effects.coulomb_friction.T_s': 3.0}))
    r_s = _composite_run(replace(azimuth, {**fr, 'effects.coulomb_friction.w_s': 2.0}))
    i = np.searchsorted(r_c.t, 3.5)                 # 700 rpm, steady: Stribeck term gone
    assert abs(r_s.signal('I_a')[i] - r_c.signal('I_a')[i]) < 0.05
    assert not np.allclose(r_s.signal('I_a'), r_c.signal('I_a'), atol=0.2)


def test_a_gearbox_dead_band_removes_K_mg_and_shows_as_lost_motion_at_the_motor(azimuth):
    """effects.backlash.at: gearbox: the gap mode decouples the motor from the pinion (K_mg removed, not K_gp),
    the kernel's offset torque is referred to the bull gear with K_mg N_s^2, and a velocity reversal costs
    the motor the dead band's width in lost motion (width x N x N_s at the motor shaft)."""
    from gmrt_position_loop.commands import Sine
    from gmrt_plant.mechanics import backlash_stiffness, mechanics_block
    mech, mot = azimuth.mechanics, azimuth.motor
    for at in ('mesh', 'gearbox'):
        on = mechanics_block(mech, mot, True, backlash_at=at)
        gap = mechanics_block(mech, mot, False, backlash_at=at)
        # what the gap removes is exactly the offset input's torque path times the twist across the band
        np.testing.assert_allclose(on.A - gap.A, backlash_stiffness(mech, at) * np.outer(on.B[:, 3], on.C[8]),
                                   rtol=1e-12, atol=1e-12 * np.abs(on.A).max())
    assert np.array_equal(mechanics_block(mech, mot, True).A, mechanics_block(mech, mot, True, backlash_at='gearbox').A)
    w = 300.0 / ARCSEC                                                 # 300 arcsec at the bull gear
    sc = Scenario(duration=6.0, test_input=Sine(1.0, 0.25), controller='none', record_every=0.001)
    runs = {at: Simulator(replace(azimuth, {'effects.backlash.enabled': True, 'effects.backlash.width': w,
                                            'effects.backlash.at': at})).run(sc) for at in ('mesh', 'gearbox')}
    a = Simulator(azimuth).run(sc)
    n = mech.N * mech.N_s
    for at, b in runs.items():
        assert np.abs(b.signal('delta_mesh')).max() <= 0.5 * w * 1.3     # the twist: the band, plus the contact's own
        assert (np.abs(b.signal('delta_mesh')) < 0.45 * w).any()                 # and crosses it at reversals
        # lost motion: the motor (referred to the dish) against the dish, over a reversal, about the width
        slip = b.signal('theta_m') / n - b.signal('theta_c')
        slip0 = a.signal('theta_m') / n - a.signal('theta_c')
        assert np.ptp(slip) - np.ptp(slip0) == pytest.approx(w, rel=0.2), at
    # the two places differ: the pinion's inertia is on the motor's side of a mesh gap, the dish's of a gearbox gap
    assert np.abs(runs['mesh'].signal('omega_m') - runs['gearbox'].signal('omega_m')).max() > 1e-3
    with pytest.raises(ValueError, match='meshes only'):
        from gmrt_sim.analog import topology
        topology(replace(azimuth, {'sim.motors': 'pair', 'effects.backlash.enabled': True,
                                   'effects.backlash.width': w, 'effects.backlash.at': 'gearbox'}))
