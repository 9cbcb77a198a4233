"""``gmrt report chapter2 --out DIR``: the seed's chapter 2 reproduced.

Writes PNG figures and ``DIR/summary.json``. :func:`compute` returns the
numbers and the simulated runs without plotting (the tests use it).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from gmrt_analysis.calibrate import printed_chain_sweep
from gmrt_analysis.freqresp import modal_pairs
from gmrt_analysis.loops import current_loop, velocity_loop
from gmrt_analysis.metrics import ARCSEC_PER_RAD, step_metrics, tracking_metrics
from gmrt_analysis.sweep import sweep_gain
from gmrt_common.params import load_params, replace
from gmrt_common.progress import Progress
from gmrt_position_loop.commands import LogSweep, Ramp, Step, VelocityStep
from gmrt_sim.analog import analog_system
from gmrt_sim.batch import Scenario, Simulator

__all__ = ['SEED', 'compute', 'report', 'main']

#: the seed's figures (value, where)
SEED = {
    'current_loop_bandwidth_hz': (333.0, 'Table 2.5 (simulated)'),
    'velocity_loop_bandwidth_hz': (2.68, 'Table 2.5 (simulated)'),
    'antiresonance_hz': (1.0, 'section 2.3.2 (measured sweep, C00 azimuth: "about 1 Hz")'),
    'resonance_hz': (1.2, 'section 2.3.2 (measured sweep: "about 1.2 Hz")'),
    'position_step_overshoot_pct': (44.0, 'section 2.3.2, Fig 2.29 (simulated)'),
    'position_step_settling_s': (64.0, 'section 2.3.2 (simulated)'),
    'ramp_tracking_error_arcsec': (5.0, 'section 2.3.2, Fig 2.30 (simulated, "about 5 arcsec")'),
}

STEP_DEG = 1.0              # position-step amplitude (deg); the seed does not give its own
SETTLING_BAND_PCT = 1.0     # settling band; the seed does not give its own
SWEEP = LogSweep(amplitude=0.5, f0=0.2, fT=5.0, T=120.0, t0=2.0)
ANTENNA_VSTEP = VelocityStep(amplitude=1.0, t0=0.5)   # V at the test input (200 rpm demand)
MOTOR_VSTEP = VelocityStep(amplitude=5.0, t0=0.2)     # V (250 rpm with the test-set scaling)


def config_dir() -> Path:
    return Path(os.environ.get('GMRT_ROOT', os.getcwd())) / 'config'


def compute(cfg_dir: str | os.PathLike | None = None, progress=None) -> dict:
    """Everything chapter 2 reports: figures of merit, frequency responses and runs."""
    cfg_dir = Path(cfg_dir or config_dir())
    p = load_params(cfg_dir / 'azimuth.yaml')
    pm = load_params(cfg_dir / 'seed' / 'motor_test.yaml')
    tick = progress or (lambda frac: None)
    out: dict = {'params': p}

    cur = current_loop(p)
    out['current_loop'] = cur
    out['printed_current_loop'] = current_loop(replace(p, {'current_loop.forward_gain': 1.0}))
    out['printed_chain_sweep'] = printed_chain_sweep(p)
    tick(0.1)
    vel = velocity_loop(p)
    out['velocity_loop'] = vel
    sys = analog_system(p)
    import control as ct
    siso = ct.ss(sys.A, sys.B[:, [0]], sys.C[[list(sys.output_labels).index('V_tacho')], :], 0)
    zeros_ = modal_pairs(ct.zeros(siso), 0.3, 3.0)
    poles_ = modal_pairs(ct.poles(siso), 0.3, 3.0)
    out['zeros'], out['poles'] = zeros_, poles_
    tick(0.2)

    sim = Simulator(p)
    sw = sim.run(Scenario(duration=SWEEP.t0 + SWEEP.T + 1.0, test_input=SWEEP, controller='none',
                          record_every=0.002))
    sg = sweep_gain(sw.t, sw.test_input, sw.signal('V_tacho'), SWEEP)
    f_anti, depth = sg.dip(0.5, 3.0)
    f_peak, _ = sg.peak_after(f_anti, 3.0)
    out['sweep'], out['sweep_gain'] = sw, sg
    tick(0.4)

    step = sim.run(Scenario(duration=150.0, reference=Step(math.radians(STEP_DEG), t0=1.0),
                            record_every=0.001))   # 1 kHz: the current peak lasts milliseconds
    sm = step_metrics(step.t, step.signal('theta_c'), 0.0, math.radians(STEP_DEG), 1.0, SETTLING_BAND_PCT)
    lin = Simulator(replace(p, {'effects.coulomb_friction.enabled': False,
                                'effects.quantization.enabled': False}))
    step_lin = lin.run(Scenario(duration=150.0, reference=Step(math.radians(STEP_DEG), t0=1.0)))
    sm_lin = step_metrics(step_lin.t, step_lin.signal('theta_c'), 0.0, math.radians(STEP_DEG), 1.0,
                          SETTLING_BAND_PCT)
    out['step'], out['step_linear'] = step, step_lin
    tick(0.6)
    ramp = sim.run(Scenario(duration=600.0, reference=Ramp(), initial='tracking', record_every=0.05))
    tm = tracking_metrics(ramp.t, Ramp()(ramp.t), ramp.signal('theta_c'), 300.0)
    ramp_lin = lin.run(Scenario(duration=600.0, reference=Ramp(), initial='tracking', record_every=0.1))
    tm_lin = tracking_metrics(ramp_lin.t, Ramp()(ramp_lin.t), ramp_lin.signal('theta_c'), 300.0)
    out['ramp'] = ramp
    tick(0.8)
    out['antenna_vstep'] = sim.run(Scenario(duration=6.0, test_input=ANTENNA_VSTEP, controller='none',
                                            record_every=0.001))
    out['motor_vstep'] = Simulator(pm).run(Scenario(duration=2.0, test_input=MOTOR_VSTEP, controller='none',
                                                    record_every=0.0005))
    tick(1.0)

    res = poles_[0] if poles_ else (float('nan'), float('nan'))
    out['summary'] = {
        'current_loop_bandwidth_hz': cur.bandwidth_hz,
        'current_loop_dc_gain_A_per_V': cur.dc_gain,
        'current_loop_phase_margin_deg': cur.margins.phase_margin_deg,
        'current_loop_bandwidth_printed_chain_hz': out['printed_current_loop'].bandwidth_hz,
        'velocity_loop_bandwidth_hz': vel.bandwidth_hz,
        'velocity_loop_first_minus3db_hz': vel.first_crossing_hz,
        'velocity_loop_phase_margin_deg': vel.margins.phase_margin_deg,
        'velocity_loop_crossover_hz': vel.margins.crossover_hz,
        'antiresonance_hz': f_anti,
        'antiresonance_depth': depth,
        'antiresonance_model_zero_hz': zeros_[0][0] if zeros_ else float('nan'),
        'resonance_hz': res[0],
        'resonance_damping': res[1],
        'sweep_peak_after_dip_hz': f_peak,
        'position_step_deg': STEP_DEG,
        'position_step_overshoot_pct': sm.overshoot_pct,
        'position_step_settling_s': sm.settling_s,
        'position_step_settling_band_pct': SETTLING_BAND_PCT,
        'position_step_overshoot_linear_pct': sm_lin.overshoot_pct,
        'position_step_settling_linear_s': sm_lin.settling_s,
        'position_step_peak_current_A': float(np.abs(step.signal('I_a')).max()),
        'ramp_tracking_error_arcsec': abs(tm.mean_arcsec),
        'ramp_tracking_error_mean_arcsec': tm.mean_arcsec,
        'ramp_tracking_error_peak_arcsec': tm.peak_arcsec,
        'ramp_tracking_error_linear_arcsec': abs(tm_lin.mean_arcsec),
        'ramp_peak_current_A': float(np.abs(ramp.signal('I_a')).max()),
        'encoder_lsb_arcsec': 2 * math.pi / 2**p.effects.quantization.encoder_bits * ARCSEC_PER_RAD,
    }
    out['summary']['seed'] = {k: {'value': v, 'where': w} for k, (v, w) in SEED.items()}
    out['summary']['definitions'] = {
        'current_loop_bandwidth_hz': 'closed current loop V_cmd -> I_a, -3 dB below its DC gain (mechanics attached)',
        'velocity_loop_bandwidth_hz': 'closed velocity loop V_d -> tacho, highest frequency still within -3 dB of DC '
                                      '(the anti-resonance notch below it does not end the band)',
        'antiresonance_hz': 'deepest dip of the simulated log-sweep gain (tacho / test input), 0.5-3 Hz',
        'resonance_hz': 'lightly damped closed-velocity-loop pole pair above the anti-resonance (modal frequency)',
        'sweep_peak_after_dip_hz': 'highest point of the simulated sweep gain after the dip',
        'position_step_settling_s': f'last exit from a +-{SETTLING_BAND_PCT:g} % band after a {STEP_DEG:g} deg step',
        'ramp_tracking_error_arcsec': '|mean(theta_ref - theta_c)| over 300-600 s of a 15 arcsec/s ramp (the dish '
                                      'runs ahead: theta_c - theta_ref is positive)',
    }
    return out


def _plots(res: dict, out: Path) -> list[Path]:
    from gmrt_analysis import plots
    plt = plots.plt
    s = res['summary']
    files = []
    cur, pcur = res['current_loop'], res['printed_current_loop']
    fig, am, ap = plots.bode_axes('Current loop (MCC card): open and closed, Figs 2.13-2.15')
    plots.bode(am, ap, cur.f, cur.open, 'open loop L (calibrated)')
    plots.bode(am, ap, cur.f, cur.closed, 'closed loop I_a/V_cmd (re DC)', scale=cur.dc_gain)
    plots.bode(am, ap, pcur.f, pcur.closed, 'closed loop, printed chain (forward_gain = 1)',
               scale=pcur.dc_gain, ls='--')
    am.axhline(-3, color='k', lw=0.6, ls=':')
    am.set_ylabel('magnitude (dB; L re 1,\nclosed loops re their DC gain)')
    am.axvline(s['current_loop_bandwidth_hz'], color='C1', lw=0.8, ls=':')
    am.annotate(f"{s['current_loop_bandwidth_hz']:.0f} Hz (seed 333 Hz)", (s['current_loop_bandwidth_hz'], -3),
                textcoords='offset points', xytext=(5, 10))
    am.legend(fontsize=8)
    files.append(plots.save(fig, out / 'current_loop_bode.png'))

    fig, ax = plt.subplots(figsize=(7, 4))
    sw = res['printed_chain_sweep']
    ax.semilogx([r['L_a'] * 1e3 for r in sw], [r['bandwidth_hz'] for r in sw], 'o-',
                label='printed chain (forward_gain = 1)')
    ax.axhline(333, color='C1', ls='--', label='seed simulated 333 Hz')
    ax.axhline(10, color='C2', ls='--', label='amplifier manual 10 Hz')
    ax.axhline(2.68, color='C3', ls=':', label='velocity loop 2.68 Hz')
    p = res['params']
    ax.plot([p.motor.L_a * 1e3], [s['current_loop_bandwidth_hz']], 'r*', ms=12,
            label=f'calibrated: L_a = {p.motor.L_a * 1e3:.2f} mH, forward_gain = {p.current_loop.forward_gain:g}')
    ax.set_yscale('log')
    ax.set_xlabel('armature inductance L_a (mH)')
    ax.set_ylabel('closed current-loop bandwidth (Hz)')
    ax.set_title('Current loop calibration: L_a alone cannot reach 333 Hz')
    ax.grid(True, which='both', alpha=0.3)
    ax.legend(fontsize=8)
    files.append(plots.save(fig, out / 'current_loop_calibration.png'))

    vel = res['velocity_loop']
    fig, am, ap = plots.bode_axes('Velocity loop (counter-torque card): Figs 2.16-2.17')
    plots.bode(am, ap, vel.f, vel.plant, 'uncompensated: current command -> tacho (V/V)')
    plots.bode(am, ap, vel.f, vel.open, 'open loop L (compensated)')
    plots.bode(am, ap, vel.f, vel.closed, 'closed loop tacho / V_d (re DC)', scale=vel.dc_gain)
    am.axhline(-3, color='k', lw=0.6, ls=':')
    for fv, lab, c in ((s['velocity_loop_bandwidth_hz'], f"model {s['velocity_loop_bandwidth_hz']:.2f} Hz", 'C2'),
                       (2.68, 'seed sim 2.68 Hz', 'C3'), (3.24, 'C02 measured 3.24 Hz', 'C4')):
        am.axvline(fv, color=c, lw=0.8, ls=':', label=lab)
    am.set_ylim(-60, 40)
    am.set_ylabel('magnitude (dB; re 1 V/V,\nclosed loop re its DC gain)')
    am.legend(fontsize=7)
    files.append(plots.save(fig, out / 'velocity_loop_bode.png'))

    swr, sg = res['sweep'], res['sweep_gain']
    fig = plt.figure(figsize=(8.5, 8.5))
    gs = fig.add_gridspec(3, 1, height_ratios=[1, 1, 1.6])
    a1 = fig.add_subplot(gs[0])
    a2 = fig.add_subplot(gs[1], sharex=a1)
    a3 = fig.add_subplot(gs[2])
    a1.plot(swr.t, swr.test_input, lw=0.5)
    a1.set_ylabel('test input (V)')
    a1.set_title(f'Simulated log sine sweep, eq 2.21-2.22: {SWEEP.amplitude:g} V, {SWEEP.f0}-{SWEEP.fT} Hz in '
                 f'{SWEEP.T:.0f} s from t = {SWEEP.t0:g} s (Fig 2.19)', fontsize=10)
    a2.plot(swr.t, swr.signal('V_tacho'), lw=0.5, color='C1')
    a2.set_ylabel('tacho A (V)')
    a2.set_xlabel('time (s)')
    plt.setp(a1.get_xticklabels(), visible=False)
    # the instantaneous frequency along the top axis, so time and frequency can be read together
    top = a1.secondary_xaxis('top', functions=(lambda t: SWEEP.f0 * SWEEP.beta ** (np.asarray(t) - SWEEP.t0),
                                               lambda fr: SWEEP.t0 + np.log(np.maximum(fr, 1e-9) / SWEEP.f0)
                                               / np.log(SWEEP.beta)))
    top.set_xticks([0.2, 0.5, 1, 2, 5])
    top.set_xticklabels(['0.2', '0.5', '1', '2', '5 Hz'], fontsize=8)
    a3.semilogx(sg.f, 20 * np.log10(sg.gain / sg.low_gain()), label='from the sweep (output / input envelopes)')
    vf = vel.f
    a3.semilogx(vf, 20 * np.log10(np.abs(vel.closed) / vel.dc_gain), '--', label='model closed loop')
    a3.axvline(s['antiresonance_hz'], color='C3', ls=':', label=f"anti-resonance {s['antiresonance_hz']:.2f} Hz (C00: ~1)")
    a3.axvline(s['resonance_hz'], color='C4', ls=':', label=f"resonance pole {s['resonance_hz']:.2f} Hz (C00: ~1.2)")
    a3.set_xlim(SWEEP.f0, SWEEP.fT)
    a3.set_ylim(-30, 10)
    ticks = [0.2, 0.3, 0.5, 0.7, 1, 1.5, 2, 3, 5]
    a3.set_xticks(ticks)
    a3.set_xticklabels([f'{v:g}' for v in ticks])
    a3.xaxis.set_minor_formatter(plt.NullFormatter())
    a3.set_xlabel('frequency (Hz)')
    a3.set_ylabel('tacho A / test input (dB re its\nlow-frequency value)')
    a3.grid(True, which='both', alpha=0.3)
    a3.legend(fontsize=7, loc='lower left')
    files.append(plots.save(fig, out / 'sine_sweep.png'))

    for key, title, fname, scale_note in (
            ('motor_vstep', f'Motor-only velocity step, section 2.2 ({MOTOR_VSTEP.amplitude:g} V; test set: '
                            '10 V = 500 rpm, tacho B off), Figs 2.8-2.10', 'motor_velocity_step.png', 500.0),
            ('antenna_vstep', f'Antenna velocity step ({ANTENNA_VSTEP.amplitude:g} V at the test input), '
                              'Figs 2.26-2.28', 'antenna_velocity_step.png', 2000.0)):
        r = res[key]
        fig, axs = plt.subplots(3, 1, sharex=True, figsize=(8, 7))
        rpm = r.signal('omega_m') * 60 / (2 * math.pi)
        axs[0].plot(r.t, r.signal('V_tacho'), label='tacho A (V)')
        ax2 = axs[0].twinx()
        ax2.plot(r.t, rpm, color='C1', lw=0.6, alpha=0.6)
        ax2.set_ylabel('motor speed (rpm)')
        axs[0].set_ylabel('tacho A (V)')
        axs[0].set_title(title, fontsize=9)
        axs[1].plot(r.t, r.signal('V_cmd'), color='C2')
        axs[1].set_ylabel('current command\nV_cmd (V)')
        axs[2].plot(r.t, r.signal('I_a'), color='C3')
        axs[2].set_ylabel('motor current (A)')
        axs[2].set_xlabel('time (s)')
        for a in axs:
            a.grid(True, alpha=0.3)
        files.append(plots.save(fig, out / fname))

    st, sl = res['step'], res['step_linear']
    fig, ax = plt.subplots(figsize=(8.5, 4.8))
    band = STEP_DEG * SETTLING_BAND_PCT / 100
    ax.axhspan(STEP_DEG - band, STEP_DEG + band, color='C2', alpha=0.18, label=f'+-{SETTLING_BAND_PCT:g} % settling band')
    ax.plot(st.t, np.degrees(st.signal('theta_c')), label='nonlinear model (friction, quantization)')
    ax.plot(sl.t, np.degrees(sl.signal('theta_c')), '--', label='linear model')
    ax.plot([0, 1.0, 1.0, st.t[-1]], [0, 0, STEP_DEG, STEP_DEG], color='k', lw=0.8,
            label=f'reference: {STEP_DEG:g} deg step at t = 1 s')
    th = np.degrees(st.signal('theta_c'))
    i_pk = int(np.argmax(th))
    ax.plot(st.t[i_pk], th[i_pk], 'v', color='C0', ms=8)
    ax.annotate(f"overshoot {s['position_step_overshoot_pct']:.1f} % (seed 44 %)", (st.t[i_pk], th[i_pk]),
                textcoords='offset points', xytext=(8, 2), fontsize=8)
    t_set = 1.0 + s['position_step_settling_s']
    if math.isfinite(t_set):
        y_set = float(np.interp(t_set, st.t, th))
        ax.axvline(t_set, color='C2', ls=':', lw=1.0)
        ax.plot(t_set, y_set, 'o', color='C2', ms=7)
        ax.annotate(f"settled at {t_set:.1f} s ({s['position_step_settling_s']:.1f} s after the step; seed 64 s)",
                    (t_set, y_set), textcoords='offset points', xytext=(10, 14), fontsize=8)
    # the band is +-0.01 deg: an inset shows the last exit from it
    ins = ax.inset_axes([0.3, 0.08, 0.33, 0.42])
    ins.axhspan(STEP_DEG - band, STEP_DEG + band, color='C2', alpha=0.18)
    ins.plot(st.t, th, lw=1.0)
    ins.plot(sl.t, np.degrees(sl.signal('theta_c')), '--', lw=1.0)
    ins.axhline(STEP_DEG, color='k', lw=0.8)
    if math.isfinite(t_set):
        ins.axvline(t_set, color='C2', ls=':', lw=1.0)
        ins.plot(t_set, y_set, 'o', color='C2', ms=5)
    ins.set_xlim(max(t_set - 25.0, 0.0) if math.isfinite(t_set) else 40.0, st.t[-1])
    ins.set_ylim(STEP_DEG - 4 * band, STEP_DEG + 4 * band)
    ins.set_title('zoom on the settling band (deg)', fontsize=7)
    ins.tick_params(labelsize=7)
    ins.grid(True, alpha=0.3)
    ax.set_title(f"Position loop step {STEP_DEG:g} deg (Fig 2.29): overshoot {s['position_step_overshoot_pct']:.1f} % "
                 f"(seed 44 %), settling {s['position_step_settling_s']:.1f} s (seed 64 s)", fontsize=9)
    ax.set_xlabel('time (s)')
    ax.set_ylabel('dish position theta_c (deg)')
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc='lower right')
    files.append(plots.save(fig, out / 'position_step.png'))

    rr = res['ramp']
    fig, (a1, a2) = plt.subplots(2, 1, sharex=True, figsize=(8.5, 6.5))
    rate = np.gradient(rr.signal('theta_c'), rr.t) * ARCSEC_PER_RAD
    a1.plot(rr.t, rate, lw=0.6, label='dish speed d(theta_c)/dt')
    a1.axhline(Ramp().rate * ARCSEC_PER_RAD, color='k', ls='--', lw=0.9, label='reference rate 15 arcsec/s')
    a1.set_ylabel('dish speed (arcsec/s)')
    a1.set_ylim(0, 30)
    a1.legend(fontsize=8, loc='upper right')
    err = (rr.signal('theta_c') - Ramp()(rr.t)) * ARCSEC_PER_RAD       # + : the dish ahead of the reference
    mean = -s['ramp_tracking_error_mean_arcsec']
    a1.set_title(f"Position loop ramp (Fig 2.30): the dish runs {mean:.2f} arcsec ahead of the reference "
                 f"(mean over 300-600 s; seed ~5)", fontsize=9)
    a2.plot(rr.t, err, lw=0.6, label='tracking error theta_c - theta_ref (+: dish ahead)')
    a2.axhline(mean, color='C3', lw=1.0, label=f'mean over 300-600 s: {mean:+.2f} arcsec')
    a2.axhline(s['encoder_lsb_arcsec'] / 2, color='k', ls=':', label=f"half an encoder count "
                                                                    f"({s['encoder_lsb_arcsec'] / 2:.2f} arcsec)")
    a2.axvspan(300, 600, color='0.9', zorder=0, label='averaging window (steady state)')
    a2.set_ylabel('theta_c - theta_ref (arcsec)')
    a2.set_xlabel('time (s)')
    a2.legend(fontsize=8, loc='lower right')
    for a in (a1, a2):
        a.grid(True, alpha=0.3)
    files.append(plots.save(fig, out / 'position_ramp.png'))
    return files


def _json_safe(obj):
    if isinstance(obj, dict):
        return {k: _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_safe(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        return None if not math.isfinite(float(obj)) else float(obj)
    if dataclasses.is_dataclass(obj):
        return _json_safe(dataclasses.asdict(obj))
    return obj


def write_json(obj, path: Path) -> None:
    """Write JSON atomically."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f'.{path.name}.')
    with os.fdopen(fd, 'w') as fh:
        json.dump(_json_safe(obj), fh, indent=2)
        fh.write('\n')
    os.replace(tmp, path)


def report(out_dir: str | os.PathLike, cfg_dir=None, show_progress: bool = False) -> dict:
    out = Path(out_dir)
    with Progress('chapter 2', force=show_progress) as bar:
        res = compute(cfg_dir, progress=bar)
    res['files'] = [str(f) for f in _plots(res, out)]
    write_json(res['summary'], out / 'summary.json')
    return res


def print_table(s: dict, stream=None) -> None:
    import sys
    stream = stream or sys.stdout
    rows = [('current-loop bandwidth (Hz)', 'current_loop_bandwidth_hz', '{:.1f}'),
            ('velocity-loop bandwidth (Hz)', 'velocity_loop_bandwidth_hz', '{:.2f}'),
            ('anti-resonance (Hz)', 'antiresonance_hz', '{:.2f}'),
            ('resonance (Hz)', 'resonance_hz', '{:.2f}'),
            ('position step overshoot (%)', 'position_step_overshoot_pct', '{:.1f}'),
            ('position step settling (s)', 'position_step_settling_s', '{:.1f}'),
            ('ramp tracking error (arcsec)', 'ramp_tracking_error_arcsec', '{:.2f}')]
    print(f"{'figure':32s} {'seed':>8s} {'project':>9s}", file=stream)
    for label, key, fmt in rows:
        print(f"{label:32s} {SEED[key][0]:8g} {fmt.format(s[key]):>9s}", file=stream)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='gmrt report chapter2', description=__doc__)
    ap.add_argument('--out', required=True, help='output directory for PNG figures and summary.json')
    ap.add_argument('--config-dir', default=None, help='directory holding azimuth.yaml and seed/ (default: config/)')
    args = ap.parse_args(argv)
    res = report(args.out, args.config_dir)
    print_table(res['summary'])
    print(f"wrote {len(res['files'])} figures and {Path(args.out) / 'summary.json'}")
    return 0
