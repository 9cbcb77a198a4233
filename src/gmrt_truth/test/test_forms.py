"""Each physical form changes the response the way its physics says, and reports its
parameter right (measured on the truth)."""
import math

import numpy as np
import pytest

from gmrt_truth.axis import load_axis
from gmrt_truth.effects import ARCSEC, FORMS, FORMS_BY_KEY, Setup, form
from gmrt_truth.excitation import signal
from gmrt_truth.layout import Y
from gmrt_truth.run import Drive, simulate


@pytest.fixture(scope='module')
def axis(config_dir):
    return load_axis(str(config_dir / 'azimuth.yaml'))


def _with(axis, family, name, **params):
    ax = axis.copy()
    s = Setup()
    form(family, name).apply(ax, params, s)
    return ax, s


STEP = {'kind': 'sum', 'parts': [{'kind': 'step', 'amplitude': 3.5, 't0': 0.2, 'rise': 0.1},
                                 {'kind': 'step', 'amplitude': -3.5, 't0': 2.0, 'rise': 0.1}]}


@pytest.fixture(scope='module')
def nominal_step(axis):
    return simulate(axis, Drive(3.5, test=signal(STEP)))


def test_every_family_has_two_forms_besides_the_doctors():
    for fam, names in FORMS.items():
        if fam == 'out_of_library':
            assert len(names) >= 4
            continue
        others = [n for n in names if not FORMS_BY_KEY[f'{fam}/{n}'].doctor]
        # inertia: the seed's inertias are J_m, J_c, J_uc and the doctor fits J_c and J_uc: one other
        assert len(others) >= (1 if fam == 'inertia' else 2), fam
    assert len(FORMS) == 14


def test_soft_limit_bends_the_current_peak_and_cmd_a_does_not_show_it(axis, nominal_step):
    ax, _ = _with(axis, 'current_saturation', 'soft_limit', I_asymptote=55.0, knee=0.7)
    r = simulate(ax, Drive(3.5, test=signal(STEP)))
    i_nom, i = np.abs(nominal_step.y[:, Y.I_a]).max(), np.abs(r.y[:, Y.I_a]).max()
    assert i_nom > 70 and 45 < i < 55          # bent below the asymptote, well below the nominal peak
    # the limit sits after the card: cmd A still asks for more than the MCC gives
    assert np.abs(r.y[:, Y.V_cmd]).max() * ax.dc_gain > 65
    ph = form('current_saturation', 'soft_limit').physical(axis, ax, {}, r)
    assert 0.7 * 55 < ph['I_max'] < 55 and ph['active_s'] > 0


def test_armature_limiter_holds_the_current(axis):
    ax, _ = _with(axis, 'current_saturation', 'armature_limit', I_max=50.0, limiter_gain=10.0)
    r = simulate(ax, Drive(3.5, test=signal(STEP)))
    ph = form('current_saturation', 'armature_limit').physical(axis, ax, {}, r)
    # a proportional limiter: the current it holds is the threshold plus its droop
    assert ph['I_threshold'] == 50.0 and 50.0 < ph['I_max'] < ph['I_peak'] < 60.0


def test_command_clamp_is_seen_on_cmd_a(axis):
    ax, _ = _with(axis, 'current_saturation', 'command_clamp', I_max=50.0)
    r = simulate(ax, Drive(3.5, test=signal(STEP)))
    assert abs(np.abs(r.y[:, Y.V_cmd]).max() * ax.dc_gain - 50.0) < 1e-6
    assert np.abs(r.y[:, Y.I_a]).max() < 52.0


def test_foldback_limit_falls_with_speed(axis):
    ax, _ = _with(axis, 'current_saturation', 'foldback', I_0=75.0, slope=0.4, floor=30.0)
    r = simulate(ax, Drive(3.5, test=signal(STEP)))
    lim_dcg = ax.dc_gain * np.abs(r.y[:, Y.V_mcc])
    w = np.abs(r.y[:, Y.omega_m])
    on = np.abs(r.y[:, Y.V_mcc]) < np.abs(r.y[:, Y.V_cmd]) - 1e-9
    assert on.any()
    # where it limits, the limit is I_0 - slope |w| (above the floor)
    expect = np.maximum(30.0, 75.0 - 0.4 * w[on])
    assert np.max(np.abs(lim_dcg[on] - expect)) < 0.5
    assert w[on].max() - w[on].min() > 10.0


def test_stribeck_friction_drops_with_speed(axis):
    ax, _ = _with(axis, 'coulomb_friction', 'stribeck', T_c=3.0, T_s=5.0, w_s=2.0)
    slow = simulate(ax, Drive(4.0, test=signal({'kind': 'sine', 'amplitude': 1.0, 'frequency': 0.3, 't0': 0.0})))
    w, tf = np.abs(slow.y[:, Y.omega_m]), np.abs(slow.y[:, Y.tau_fm])
    lo = (w > 0.2) & (w < 1.0)
    hi = w > 10.0
    assert lo.any() and hi.any()
    assert tf[lo].mean() > 4.0 and abs(tf[hi].mean() - 3.0) < 0.05


def test_load_bearing_friction_is_on_the_dish(axis):
    ax, _ = _with(axis, 'coulomb_friction', 'load_bearing', T_load_referred=2.0, stiction_ratio=1.1)
    r = simulate(ax, Drive(3.0, test=signal({'kind': 'step', 'amplitude': 1.0, 't0': 0.2})))
    # the motor's own friction is unchanged; the extra torque shows in the steady current
    assert abs(np.abs(r.y[r.y[:, Y.omega_m] > 5, Y.tau_fm]).mean() - 1.165) < 1e-6
    ph = form('coulomb_friction', 'load_bearing').physical(axis, ax, {}, r)
    assert abs(ph['T_c'] - (1.165 + 2.0)) < 1e-3
    base = simulate(axis, Drive(3.0, test=signal({'kind': 'step', 'amplitude': 1.0, 't0': 0.2})))
    di = r.y[-1, Y.I_a] - base.y[-1, Y.I_a]
    assert abs(di * axis['K_t'] - 2.0) < 0.2          # 2 N m more at the motor, through the gears


def test_tacho_daq_gain_changes_the_record_not_the_motion(axis):
    from gmrt_truth.daq import sample
    ax, s = _with(axis, 'tacho_gain', 'daq_channel', gain=1.1)
    r = simulate(ax, Drive(2.0, test=signal({'kind': 'step', 'amplitude': 1.0, 't0': 0.2})))
    base = simulate(axis, Drive(2.0, test=signal({'kind': 'step', 'amplitude': 1.0, 't0': 0.2})))
    assert np.array_equal(r.y, base.y)            # the motion is nominal
    daq = {'rate': 500.0, 'convention': 'instantaneous', 'noise': dict.fromkeys(
        ('V_tacho', 'V_tacho_b', 'I_a', 'V_cmd', 'test_input'), 0.0), 'mains': {}, 'skew': dict.fromkeys(
        ('V_tacho', 'V_tacho_b', 'I_a', 'V_cmd', 'test_input'), 0.0), 'test_offset': 0.0, 'gain': s.daq_gain,
        'offset': {}, 'seed': 1}
    rec, rec0 = sample(r, daq, 2.0), sample(base, {**daq, 'gain': {}}, 2.0)
    big = np.abs(rec0['V_tacho']) > 1.0
    assert np.allclose(rec['V_tacho'][big] / rec0['V_tacho'][big], 1.1, atol=2e-3)


def test_tacho_loop_gain_changes_the_motion(axis):
    ax, _ = _with(axis, 'tacho_gain', 'tacho', gain=1.15)
    f = signal({'kind': 'step', 'amplitude': 1.0, 't0': 0.2})
    r, base = simulate(ax, Drive(6.0, test=f)), simulate(axis, Drive(6.0, test=f))
    w, w0 = r.y[-1, Y.omega_m], base.y[-1, Y.omega_m]
    # the card balances demand against (tacho A + tacho B)/2: the motor runs ~ 2/(1 + 1.15) as fast
    assert abs(w / w0 - 2 / 2.15) < 0.01
    # and the recorded tacho A reads 1.15 x its speed
    assert abs(r.y[-1, Y.V_tA] / (axis['k_tacho'] * w) - 1.15) < 1e-9


def test_current_sense_gain_in_the_loop(axis):
    ax, _ = _with(axis, 'current_sense_gain', 'mcc_sense', gain=1.15)
    f = signal({'kind': 'step', 'amplitude': 1.0, 't0': 0.2})
    r = simulate(ax, Drive(4.0, test=f))
    # the MCC regulates the sensed current, which is what the current pin (and the DAQ) reads
    i_true, i_sense = r.y[-1, Y.I_a], r.y[-1, Y.I_sense]
    assert abs(i_sense / i_true - 1.15) < 1e-9
    assert abs(i_sense - ax.dc_gain * r.y[-1, Y.V_cmd]) < 0.02


def test_inductance_bandwidth_against_linear_analysis_and_a_simulated_sine(axis):
    from gmrt_truth.measure import current_loop_bandwidth
    ax, _ = _with(axis, 'current_loop_bandwidth', 'inductance', bandwidth_target_hz=15.0)
    bw = current_loop_bandwidth(ax)
    assert abs(bw - 15.0) < 0.05
    # independent linear analysis: eq 2.4-2.6 with eq 2.1 and the motor inertia alone (above a few Hz the
    # gearbox spring decouples the load), closed loop I_a / V_cmd
    R22, C5, C6 = ax['R22'], ax['C5i'], ax['C6']
    L, R, Kb, Kt, Jm, Bm = (ax[k] for k in ('L_a', 'R_m', 'K_b', 'K_t', 'J_m', 'B_m'))
    g = ax['K_amp'] * ax['forward_gain']

    def H(f):
        s = 2j * math.pi * f
        Z = (R22 * C6 * s + 1) / (s * ((C5 + C6) + R22 * C6 * C5 * s))
        Y_arm = 1.0 / (L * s + R + Kb * Kt / (Jm * s + Bm))
        fwd = Z * g * Y_arm
        return ax['k_ref'] / ax['R23'] * fwd / (1 + ax['R_shunt'] / ax['R24'] * fwd)
    f = np.logspace(0, 3, 3000)
    m = np.abs([H(x) for x in f])
    bw_lin = f[np.nonzero(m >= ax.dc_gain / math.sqrt(2))[0][-1]]
    assert abs(bw_lin / bw - 1) < 0.03
    # on the nonlinear truth itself: a small sine on V_cmd (velocity loop open), friction and limits as they are
    q = ax.copy()
    q['open_loop'] = 1.0
    amp = 0.05
    r = simulate(q, Drive(3.0, test=lambda t: amp * np.sin(2 * math.pi * bw * np.asarray(t))))
    tt = r.t
    sel = tt > 1.0
    c, s_ = np.cos(2 * math.pi * bw * tt[sel]), np.sin(2 * math.pi * bw * tt[sel])
    Ia = r.y[sel, Y.I_a]
    gain = 2 * np.hypot(np.mean(Ia * c), np.mean(Ia * s_)) / amp
    assert abs(gain / (ax.dc_gain / math.sqrt(2)) - 1) < 0.03


@pytest.mark.parametrize('name,target', [('amplifier_lag', 30.0), ('forward_gain', 12.0)])
def test_bandwidth_forms_reach_their_target(axis, name, target):
    from gmrt_truth.measure import current_loop_bandwidth
    p = {'bandwidth_target_hz': target}
    ax, _ = _with(axis, 'current_loop_bandwidth', name, **p)
    assert abs(current_loop_bandwidth(ax) - target) < 0.01 * target


def test_backlash_lets_the_motor_move_without_the_dish(axis):
    ax, _ = _with(axis, 'backlash', 'bull_gear_contact', width_arcsec=120.0, contact_stiffness_ratio=0.4,
                  contact_damping_ratio=0.1)
    # 1 V at 0.25 Hz: the motor swings +-12 rad, 130 arcsec at the bull gear, through the gap and back
    f = signal({'kind': 'sine', 'amplitude': 1.0, 'frequency': 0.25, 't0': 0.0})
    r = simulate(ax, Drive(6.0, test=f))
    twist = r.y[:, Y.theta_g] / ax['N_s'] - r.y[:, Y.theta_c]
    assert 0.9 * 120 * ARCSEC < np.ptp(twist) < 1.2 * 120 * ARCSEC
    ax2, _ = _with(axis, 'backlash', 'gearbox', width_arcsec=120.0, contact_damping_ratio=0.1)
    r2 = simulate(ax2, Drive(6.0, test=f))
    tw2 = r2.y[:, Y.theta_m] / (ax2['N'] * ax2['N_s']) - r2.y[:, Y.theta_g] / ax2['N_s']
    assert 0.9 * 120 * ARCSEC < np.ptp(tw2) < 1.2 * 120 * ARCSEC


def test_test_input_delay_shifts_the_response_not_the_record(axis):
    ax, _ = _with(axis, 'delay', 'test_input', seconds=0.08)
    f = signal({'kind': 'step', 'amplitude': 1.0, 't0': 0.5})
    r, base = simulate(ax, Drive(2.0, test=f)), simulate(axis, Drive(2.0, test=f))
    k = int(round(0.08 / 1e-4))
    assert np.allclose(r.y[k:, Y.V_tA], base.y[:-k, Y.V_tA], atol=1e-6)


def test_tacho_feedback_delay_is_inside_the_loop(axis):
    ax, _ = _with(axis, 'delay', 'tacho_feedback', seconds=0.04)
    f = signal({'kind': 'step', 'amplitude': 0.5, 't0': 0.2})
    r, base = simulate(ax, Drive(3.0, test=f)), simulate(axis, Drive(3.0, test=f))
    assert r.y[:, Y.V_tA].max() > base.y[:, Y.V_tA].max() + 0.03      # less phase margin: more overshoot
    assert abs(r.y[-1, Y.V_tA] - base.y[-1, Y.V_tA]) < 0.01            # same steady speed


def test_encoder_forms(axis):
    from gmrt_truth.servo import Encoder
    e = Encoder(14)
    lsb = 2 * math.pi / (1 << 14)
    th = np.linspace(0.1, 0.1 + 10 * lsb, 1001)
    assert np.all(e.read(th) <= th) and np.all(th - e.read(th) < lsb)
    er = Encoder(14, rounding=True, offset_counts=0.3)
    d = th - er.read(th)
    assert np.all(np.abs(d - 0.3 * lsb) <= 0.5 * lsb + 1e-15)


def test_thermal_resistance_rises_over_the_test(axis):
    ax, _ = _with(axis, 'motor_resistance', 'thermal', start_rise=0.2, R_th=0.2, tau_th=20.0)
    r = simulate(ax, Drive(6.0, test=signal(STEP)))
    ph = form('motor_resistance', 'thermal').physical(axis, ax, {}, r)
    assert abs(ph['deviation_start'] - 0.2) < 1e-9
    assert ph['deviation_end'] > ph['deviation_start'] and ph['deviation'] > 0.2


def test_flux_moves_back_emf_too(axis):
    ax, _ = _with(axis, 'torque_constant', 'flux', factor=0.75)
    assert ax['K_t'] == pytest.approx(0.75 * axis['K_t']) and ax['K_b'] == pytest.approx(0.75 * axis['K_b'])


def test_motor_mount_mode_shows_in_the_tacho_near_its_frequency(axis):
    from gmrt_truth.layout import N_STATES, X
    from gmrt_truth.measure import frequency_response, linearize
    ax, _ = _with(axis, 'out_of_library', 'motor_mount_mode', frequency_hz=3.5, frame_inertia=0.5, damping_ratio=0.03)
    f = np.linspace(2.0, 6.0, 400)
    A0, B0 = linearize(axis, open_loop=False)
    A1, B1 = linearize(ax, open_loop=False)
    c = np.zeros(N_STATES)
    c[X.omega_m], c[X.omega_x] = 1.0, -1.0            # the tacho reads the rotor against the frame
    h0 = np.abs(frequency_response(A0, B0, X.omega_m, f))
    h1 = np.abs([c @ np.linalg.solve(2j * np.pi * x * np.eye(N_STATES) - A1, B1) for x in f])
    d = 20 * np.log10(h1 / h0)
    assert np.max(np.abs(d)) > 3.0 and 3.0 < f[np.argmax(np.abs(d))] < 4.0


def test_dish_appendage_mode_shows_in_the_dish(axis):
    from gmrt_truth.layout import X
    from gmrt_truth.measure import frequency_response, linearize
    ax, _ = _with(axis, 'out_of_library', 'structural_mode', frequency_hz=3.5, mass_ratio=0.5, damping_ratio=0.03)
    f = np.linspace(2.0, 6.0, 400)
    A0, B0 = linearize(axis, open_loop=False)
    A1, B1 = linearize(ax, open_loop=False)
    d = 20 * np.log10(np.abs(frequency_response(A1, B1, X.theta_c, f) / frequency_response(A0, B0, X.theta_c, f)))
    assert np.max(np.abs(d)) > 6.0


_NOMINAL_RUNS = {}


@pytest.mark.parametrize('key', sorted(FORMS_BY_KEY))
def test_every_form_moves_the_recording(config_dir, key):
    """Each form, at a drawn magnitude, on a 3 s piece of a test that shows it: the motion (or, for a DAQ-only
    form, the recording chain) differs from the nominal axis' on the same test by more than the DAQ noise."""
    import zlib
    from gmrt_truth.cases import Case, draw_test
    from gmrt_truth.effects import BIG_CURRENT_TESTS
    from gmrt_truth.simulate import build
    cfg = str(config_dir / 'azimuth.yaml')
    f = FORMS_BY_KEY[key]
    kind = f.tests[0]
    big = set(f.tests) <= set(BIG_CURRENT_TESTS)
    test = draw_test(np.random.default_rng(1), kind, big_current=big)
    test['duration'] = 3.0
    params = f.draw(np.random.default_rng(zlib.crc32(key.encode())))
    case = Case('single', [{'family': f.family, 'form': f.name, 'params': params, 'description': ''}], test, {}, 0)
    _, ax, setup, _, drive, _, _ = build(case, cfg)
    if setup.daq_gain or setup.daq_offset:       # a DAQ-only form: the motion is the nominal one by construction
        assert set(setup.daq_gain) | set(setup.daq_offset) <= {'V_tacho', 'I_a'}
        return
    r = simulate(ax, drive)
    if (kind, big) not in _NOMINAL_RUNS:
        _, ax0, _, _, drive0, _, _ = build(Case('none', [], test, {}, 0), cfg)
        _NOMINAL_RUNS[(kind, big)] = simulate(ax0, drive0)
    base = _NOMINAL_RUNS[(kind, big)]
    moved = {                                     # largest difference in units of the nominal DAQ noise
        'tacho': np.max(np.abs(r.y[:, Y.V_tA] - base.y[:, Y.V_tA])) / 0.005,
        'current': np.max(np.abs(r.y[:, Y.I_sense] - base.y[:, Y.I_sense])) / 0.3,
        'cmd A': np.max(np.abs(r.y[:, Y.V_cmd] - base.y[:, Y.V_cmd])) / 0.003,
        'encoder': np.max(np.abs(r.encoder - base.encoder)) / (2 * math.pi / (1 << 17)),
    }
    assert max(moved.values()) > 1.0, moved
