"""One run of the truth: the continuous axis (:mod:`.plant`) with the servo computer (:mod:`.servo`).

    res = simulate(axis, Drive(duration=30, test=VelocityStep(1.0, 0.5)))
    res.y[:, Y.V_tA]          # tacho A (V) every `rec_dt`, at res.t

The velocity demand at the card is clip(DAC + test input, +-V_d_max); the DAC
output of tick k holds from k T (+ a computation delay) to the next tick. The
test input is evaluated at every RK4 stage time (a function generator's output
is continuous). Outputs are recorded at the end of steps (left limits of the
inputs); the first row is the initial state at t = 0.
"""
from __future__ import annotations

import dataclasses
import math
import time
from typing import Callable

import numpy as np

from .axis import Axis
from .layout import M, N_OUTPUTS, N_STATES, P, X, Y
from .plant import (ABSENT, N_SIG, S_VCMD, eval_rhs, fill_row, initial_modes, natural_modes, new_history,
                    run_steps)
from .servo import Encoder, G2Filter, dac_volts

__all__ = ['Drive', 'RunResult', 'simulate', 'H_STEP', 'REC_DT', 'tracking_state', 'rhs']

H_STEP = 5e-5      # s, integration step (the fastest mode, the 550 Hz pinion, has |lambda h| ~ 0.2)
REC_DT = 1e-4      # s, recorded output grid (the DAQ samples from it)


@dataclasses.dataclass
class Drive:
    """What drives one run. Callables take arrays of times (s)."""

    duration: float
    test: Callable | None = None            # V at the card's test input
    reference: Callable | None = None       # rad; the position loop runs when given
    wind: Callable | None = None            # N m on the dish
    initial: str = 'rest'                   # 'rest' or 'tracking' (steady motion at `rate`)
    theta0: float = 0.0                     # rad, dish angle at t = 0
    rate: float = 0.0                       # rad/s, dish rate of the steady motion ('tracking')


@dataclasses.dataclass
class RunResult:
    t: np.ndarray                 # s, recorded rows (t[0] = 0)
    y: np.ndarray                 # (len(t), N_OUTPUTS), see layout.OUTPUTS
    t_tick: np.ndarray            # s, servo-computer ticks
    encoder: np.ndarray           # rad at the ticks
    theta_ref: np.ndarray | None  # rad at the ticks (position loop)
    demand: np.ndarray            # V, DAC output computed at each tick
    test_recorded: Callable | None
    events: int
    steps: int
    seconds: float                # wall time of the integration
    cpu_seconds: float            # its CPU time (one core)
    x_end: np.ndarray

    def signal(self, name: str) -> np.ndarray:
        return self.y[:, Y[name]]


def rhs(axis: Axis, x: np.ndarray, ud: float = 0.0, tw: float = 0.0, modes=None, t: float = 0.0):
    """(dx, signals) of the truth's equations at one state (for linear analysis and checks)."""
    p = axis.v
    md = initial_modes(p) if modes is None else np.asarray(modes, dtype=np.int64)
    hist, hm, hh = new_history(p, H_STEP, t, float(x[X.omega_m]), 0.0)
    dx = np.zeros(N_STATES)
    sg = np.zeros(N_SIG)
    eval_rhs(t, np.asarray(x, dtype=float), ud, tw, p, md, hist, hm, hh, H_STEP, dx, sg)
    return dx, sg


def _tracking_modes(p: np.ndarray, rate: float, transmitted: float) -> np.ndarray:
    s = 1 if rate > 0 else -1
    md = initial_modes(p)
    if md[M.fric_m] != ABSENT:
        md[M.fric_m] = s if rate != 0 else 0
    if md[M.fric_c] != ABSENT:
        md[M.fric_c] = s if rate != 0 else 0
    c = 1 if transmitted >= 0 else -1
    if md[M.mesh_gp] != ABSENT:
        md[M.mesh_gp] = c
    if md[M.mesh_mg] != ABSENT:
        md[M.mesh_mg] = c
    if md[M.dead_zone] != ABSENT:
        md[M.dead_zone] = c
    return md


def tracking_state(axis: Axis, rate: float, theta0: float, tau_w: float = 0.0, dT0: float = 0.0):
    """Steady motion at dish rate `rate` (rad/s) with theta_c = theta0: (x, V_d, modes).

    Newton on the truth's own equations: the speeds are set by the rate, the spring
    twists, currents and circuit voltages are solved so every acceleration and every
    circuit derivative is zero; V_d is the demand that holds the motion.
    """
    p = axis.v.copy()
    p[P.d_tacho] = 0.0            # constant signals: a delay changes nothing
    p[P.d_cmd] = 0.0
    ratio_g, ratio_m = p[P.N_s], p[P.N] * p[P.N_s]
    unknown = [X.I_a, X.v_C5, X.v_C6, X.v_C4a, X.v_C4b, X.v_C5v]
    if p[P.tau_amp] > 0:
        unknown.append(X.E_lag)
    has_x = p[P.K_x] > 0
    has_y = p[P.K_y] > 0
    resid_idx = [X.omega_m, X.omega_g, X.omega_c, X.omega_uc, X.I_a, X.v_C5, X.v_C6, X.v_C4a, X.v_C4b, X.v_C5v]
    if p[P.tau_amp] > 0:
        resid_idx.append(X.E_lag)
    if has_x:
        resid_idx.append(X.omega_x)
    if has_y:
        resid_idx.append(X.omega_y)

    def state(z):
        # z = [d_mg, d_gp, d_ad, (theta_x: the mount's static twist), circuit unknowns..., V_d]
        x = np.zeros(N_STATES)
        d_mg, d_gp, d_ad = z[0], z[1], z[2]
        i = 3
        x[X.theta_c] = theta0
        x[X.theta_g] = ratio_g * (theta0 + d_gp)
        x[X.theta_m] = p[P.N] * (x[X.theta_g] + d_mg)
        x[X.theta_uc] = theta0 - d_ad
        if has_x:
            x[X.theta_x] = z[i]
            i += 1
        if has_y:
            x[X.theta_y] = theta0 - z[i]
            i += 1
        for j in unknown:
            x[j] = z[i]
            i += 1
        x[X.omega_m], x[X.omega_g] = rate * ratio_m, rate * ratio_g
        x[X.omega_c] = x[X.omega_uc] = x[X.omega_y] = rate
        x[X.dT] = dT0
        return x, z[i]

    n = 3 + int(has_x) + int(has_y) + len(unknown) + 1
    scale = np.array([1e-6, 1e-6, 1e-6] + [1e-6] * (int(has_x) + int(has_y)) + [1.0] * len(unknown) + [1.0])
    hist, hm, hh = new_history(p, H_STEP, 0.0, rate * ratio_m, 0.0)
    dx = np.zeros(N_STATES)
    sg = np.zeros(N_SIG)
    # the torque the drive must deliver to the dish: friction and damping against the motion, less the wind
    need = (np.sign(rate) * (p[P.Tc_m] * ratio_m + p[P.Tc_c]) + (p[P.B_c] + p[P.B_m] * ratio_m ** 2) * rate
            - tau_w)
    transmitted = 1.0 if need >= 0 else -1.0
    md = _tracking_modes(p, rate, transmitted)

    def resid(z, md):
        x, vd = state(z)
        eval_rhs(0.0, x, vd, tau_w, p, md, hist, hm, hh, H_STEP, dx, sg)
        return np.array([dx[i] for i in resid_idx]) / _resid_scale(resid_idx)

    for _attempt in range(3):
        z = np.zeros(n)
        # a start inside contact: the mesh twists beyond their half gaps
        z[0] = transmitted * 1.001 * p[P.bl_mg_half]
        z[1] = transmitted * 1.001 * p[P.bl_gp_half]
        for _it in range(30):
            r0 = resid(z, md)
            J = np.empty((r0.size, n))
            for k in range(n):
                e = 1e-4 * scale[k]
                zp = z.copy()
                zp[k] += e
                J[:, k] = (resid(zp, md) - r0) / e
            dz = np.linalg.lstsq(J, -r0, rcond=None)[0]
            z += dz
            if np.all(np.abs(dz) <= 1e-12 * (np.abs(z) + scale)):
                break
        x, vd = state(z)
        # the meshes must be in contact on the side assumed
        ok = all(md[ch] == ABSENT or z[k] * md[ch] > p[half]
                 for ch, k, half in ((M.mesh_mg, 0, P.bl_mg_half), (M.mesh_gp, 1, P.bl_gp_half)))
        if ok:
            break
        transmitted = -transmitted
        md = _tracking_modes(p, rate, transmitted)
    eval_rhs(0.0, x, vd, tau_w, p, md, hist, hm, hh, H_STEP, dx, sg)
    if p[P.lim_kind] in (2.0, 3.0):
        nm = md.copy()
        natural_modes(x, p, md, sg, nm)
        md[M.limit] = nm[M.limit]
    return x, float(vd), md


def _resid_scale(idx):
    s = np.ones(len(idx))
    for k, i in enumerate(idx):
        if i in (X.omega_m, X.omega_g, X.omega_c, X.omega_uc, X.omega_x, X.omega_y):
            s[k] = 1e-3
    return s


def _stages(f: Callable | None, t0: float, n: int, h: float, shift: float = 0.0) -> np.ndarray:
    """(n, 3) values of f at each step's start, middle and end (f evaluated at t - shift).

    The start and end are taken just inside the step (right and left limits), so an input
    that jumps at a step boundary is seen on the right side of the jump by each step."""
    out = np.zeros((n, 3))
    if f is None:
        return out
    base = t0 + h * np.arange(n) - shift
    eps = 1e-6
    for j, c in enumerate((eps, 0.5, 1.0 - eps)):
        out[:, j] = np.asarray(f(base + c * h), dtype=float) * np.ones(n)
    return out


def simulate(axis: Axis, drive: Drive, h: float = H_STEP, rec_dt: float = REC_DT) -> RunResult:
    """Run the truth over `drive` and return every recorded output and the servo ticks."""
    p = axis.v
    d = axis.digital
    T = d['T']
    n_tick = int(round(T / h))
    if abs(n_tick * h - T) > 1e-9:
        raise ValueError(f'the servo period {T} s must be a whole number of steps of {h} s')
    rec = int(round(rec_dt / h))
    if n_tick % rec:
        raise ValueError(f'rec_dt ({rec_dt} s) must divide the servo period ({T} s)')
    n_ticks = int(math.ceil(drive.duration / T - 1e-9))
    n = n_ticks * n_tick
    enc = Encoder(d['encoder_bits'], d['encoder_rounding'], d['encoder_offset'])
    closed = drive.reference is not None
    # ---- initial state
    x = np.zeros(N_STATES)
    vd0 = 0.0
    if drive.initial == 'tracking':
        tw0 = float(np.asarray(drive.wind(np.array([0.0])))[0]) if drive.wind is not None else 0.0
        dT0 = axis.digital.get('dT0', 0.0) if p[P.tau_th] > 0 else 0.0
        x, vd0, md = tracking_state(axis, drive.rate, drive.theta0, tw0, dT0)
    elif drive.initial == 'rest':
        x[X.theta_c] = x[X.theta_uc] = x[X.theta_y] = drive.theta0
        x[X.theta_g] = drive.theta0 * p[P.N_s]
        x[X.theta_m] = drive.theta0 * p[P.N] * p[P.N_s]
        md = initial_modes(p)
        if p[P.tau_th] > 0:
            x[X.dT] = axis.digital.get('dT0', 0.0)
    else:
        raise ValueError(f"Drive.initial must be 'rest' or 'tracking', got {drive.initial!r}")
    g2 = G2Filter(d)
    if closed:
        g2.preset(vd0 * 2048.0 / d['dac_range'])
    # ---- inputs
    test_shift = d['test_delay'] + d['demand_delay']
    test_st = _stages(drive.test, 0.0, n, h, test_shift)
    if test_shift > 0 and drive.test is not None:
        t_st = h * np.arange(n)[:, None] + np.array([0.0, 0.5, 1.0]) * h - test_shift
        test_st[t_st < 0] = 0.0
    wind_st = _stages(drive.wind, 0.0, n, h)
    dac_shift = int(round((d['compute_delay'] + d['demand_delay']) / h))
    dac_step = np.full(n + dac_shift + n_tick, dac_volts(vd0 * 2048.0 / d['dac_range'], d['dac_bits'], d['dac_range'])
                       if closed else 0.0)
    vmax = p[P.V_d_max]
    # ---- history buffers (delayed tacho and current command), initial outputs
    hist, hm, hh = new_history(p, h, 0.0, float(x[X.omega_m]), 0.0)
    dx = np.zeros(N_STATES)
    sg = np.zeros(N_SIG)
    ud0 = float(np.clip(vd0 + test_st[0, 0], -vmax, vmax))
    eval_rhs(0.0, x, ud0, wind_st[0, 0], p, md, hist, hm, hh, h, dx, sg)
    nm = md.copy()
    natural_modes(x, p, md, sg, nm)
    md[M.clamp], md[M.limit], md[M.dead_zone] = nm[M.clamp], nm[M.limit], nm[M.dead_zone]
    eval_rhs(0.0, x, ud0, wind_st[0, 0], p, md, hist, hm, hh, h, dx, sg)
    hist[1, :] = sg[S_VCMD]
    n_rows = n // rec + 1
    out = np.zeros((n_rows, N_OUTPUTS))
    fill_row(out[0], x, sg)
    t_tick = np.arange(n_ticks) * T
    encs = np.zeros(n_ticks)
    dem = np.zeros(n_ticks)
    ref = np.asarray(drive.reference(t_tick), dtype=float) * np.ones(n_ticks) if closed else None
    counters = np.zeros(3, dtype=np.int64)
    row = 1
    t_wall = time.perf_counter()
    t_cpu = time.process_time()
    for j in range(n_ticks):
        k0 = j * n_tick
        encs[j] = enc.read(float(x[X.theta_c]))
        if closed:
            err = math.degrees(ref[j] - encs[j]) * d['error_scale']
            v = dac_volts(g2.step(err), d['dac_bits'], d['dac_range'])
        else:
            v = 0.0
        dem[j] = v
        dac_step[k0 + dac_shift:] = v
        seg = dac_step[k0:k0 + n_tick]
        ud = np.clip(seg[:, None] + test_st[k0:k0 + n_tick], -vmax, vmax)
        row += run_steps(x, md, k0 * h, h, ud, wind_st[k0:k0 + n_tick], p, hist, hm, hh, rec, out, row, counters)
    seconds = time.perf_counter() - t_wall
    cpu = time.process_time() - t_cpu
    t = np.arange(n_rows) * rec * h
    return RunResult(t=t, y=out, t_tick=t_tick, encoder=encs, theta_ref=ref, demand=dem,
                     test_recorded=drive.test, events=int(counters[0]), steps=int(counters[1]),
                     seconds=seconds, cpu_seconds=cpu, x_end=x.copy())
