"""The continuous axis in physical variables, and its hybrid integrator (compiled with numba).

Equations (SI units; the seed's symbols; every effect in its physical place):

* **Counter-torque card** (eq 2.7-2.11). Each tacho feeds a lead network: R1
  bridged by R2 + C4, then the R3 / R4 divider, output across R4 (this circuit
  has exactly the transfer function of eq 2.7)::

      i   = (V_t (1/R1 + 1/R2) - v_C4 / R2) / (1 + (R3 + R4)(1/R1 + 1/R2))
      V_o = R4 i ,   C4 dv_C4/dt = (V_t - (R3 + R4) i - v_C4) / R2

  The summing junction takes U1 = P1 V_d / R26 - V_oA / R25 - V_oB / R27 (A) into
  the lag impedance R66 || (R28 + C5) (eq 2.9)::

      V_cmd = R66 (R28 U1 + v_C5v) / (R66 + R28),   C5 dv_C5v/dt = U1 - V_cmd / R66

  and V_cmd is limited to +-V_clamp (the current limit over the loop's DC gain,
  or the card's 12 V rail) by a limiter at the card output.
* **MCC PI** (eq 2.4-2.6): C5 || (R22 + C6) on the summing junction
  i_in = k_ref V_cmd / R23 - R_shunt I_a / R24::

      C5 dv_C5/dt = i_in - (v_C5 - v_C6) / R22 ,   C6 dv_C6/dt = (v_C5 - v_C6) / R22

  E_a = K_amp forward_gain v_C5 (the calibrated factor at the PI output); the PI
  output sits on its rail (E_a = +-E_max) while the error drives it further.
* **Armature** (eq 2.1): L_a dI_a/dt = E_a - K_b omega_m - R_m I_a; torque K_t I_a.
* **Mechanics** (eq 3.11, Table 2.4): motor J_m, the gearbox spring K_mg on
  theta_m / N - theta_g, pinion J_g, the slew-ring mesh K_gp on
  theta_g / N_s - theta_c, the dish J_c, the quadripod K_ad / B_uc to J_uc;
  viscous B_m, B_g, B_c to ground; Coulomb friction with stiction at the motor.

Nonsmooth elements (:data:`gmrt_truth.layout.CHANNELS`) keep a *mode* that is
frozen over a step, so each step integrates a smooth system with classical RK4.
When the state at the end of a step belongs to another mode, the instant of the
switch is located by bisection on the step fraction (2^-12 of a step), the step
is split there, and the mode changes (a motor that reaches zero speed sticks while
the torque it needs stays within its breakaway level; the PI capacitor is held on
its rail while the error pushes outward; a mesh enters or leaves contact). Delayed
signals are read from ring buffers of the step-end values, linearly interpolated.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .layout import M, N_CHANNELS, N_OUTPUTS, N_STATES, P, X, Y

__all__ = ['eval_rhs', 'run_steps', 'natural_modes', 'initial_modes', 'fill_row', 'N_SIG', 'S_TNM', 'S_VFREE',
           'S_VCMD', 'new_history', 'push_history']

# signals computed with the derivatives
(S_VFREE, S_VCMD, S_VIN, S_VMCC, S_DV5F, S_DGP, S_DMG, S_TNM, S_TNC, S_EA, S_E1, S_VTA, S_VTB,
 S_ISENSE, S_TFM, S_LIMV, S_VD, S_WT) = range(18)
N_SIG = 18
#: mode value of an element that is absent (no dead band, no friction, no dead zone)
ABSENT = 2
N_BISECT = 12
MAX_EVENTS = 24


@njit(cache=True, inline='always')
def _sgn(v):
    return 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)


@njit(cache=True)
def _delayed(hist, hm, hh, ch, t, h):
    """Value of buffered channel `ch` at time t (s) from step-end samples (newest at hm[0])."""
    L = hist.shape[1]
    s = (hm[0] - t) / h
    head = hh[0]
    if s <= 0.0:
        return hist[ch, head]
    i0 = int(math.floor(s))
    if i0 >= L - 1:
        return hist[ch, (head + 1) % L]      # the oldest sample
    fr = s - i0
    a = hist[ch, (head - i0) % L]
    b = hist[ch, (head - i0 - 1) % L]
    return (1.0 - fr) * a + fr * b


@njit(cache=True)
def _slide_level(w, th_m, th_c, p):
    """Sliding friction magnitude at the motor (N m): Coulomb, Stribeck, position dependence."""
    tc = p[P.Tc_m]
    T = tc
    if p[P.w_s] > 0.0:
        r = w / p[P.w_s]
        T = tc + (p[P.Ts_m] - tc) * math.exp(-r * r)
    if p[P.fp_a] != 0.0:
        ang = th_c if p[P.fp_dish] > 0.5 else th_m
        T *= 1.0 + p[P.fp_a] * math.sin(p[P.fp_k] * ang + p[P.fp_phi])
    return T


@njit(cache=True)
def _break_level(th_m, th_c, p):
    """Breakaway (static) friction at the motor (N m)."""
    T = p[P.Ts_m]
    if p[P.fp_a] != 0.0:
        ang = th_c if p[P.fp_dish] > 0.5 else th_m
        T *= 1.0 + p[P.fp_a] * math.sin(p[P.fp_k] * ang + p[P.fp_phi])
    return T


@njit(cache=True, inline='always')
def _mesh(mode, K, C, half, d, dd, dh):
    """Mesh force of a spring with a dead band of +-half: ABSENT = plain spring (hardening as
    K d (1 + (d/dh)^2) when dh > 0); +-1 in contact (force K (d -+ half) + C dd, never pulling); 0 in the gap."""
    if mode == ABSENT:
        if dh > 0.0:
            r = d / dh
            return K * d * (1.0 + r * r)
        return K * d
    if mode == 0:
        return 0.0
    f = K * (d - mode * half) + C * dd
    if f * mode < 0.0:
        return 0.0
    return f


@njit(cache=True)
def eval_rhs(t, x, ud, tw, p, md, hist, hm, hh, h, dx, sg):
    """Derivatives dx of state x at time t with demand ud (V) and wind tw (N m) in modes md;
    the signals into sg (see S_*)."""
    wm = x[X.omega_m]
    # the motor frame on a resilient mount (out of library): the tacho and the back-EMF see the rotor
    # speed relative to the frame, the frame takes the reaction of the electromagnetic torque
    mount = p[P.K_x] > 0.0
    wr = wm - x[X.omega_x] if mount else wm
    sg[S_WT] = wr
    # ---- tachos (sensor faults at the tacho A terminals feed both the loop and the DAQ)
    kt = p[P.k_tacho]
    gA = 1.0 + p[P.gA_loop]
    offA = p[P.offA_loop]
    sg[S_VTA] = kt * gA * wr + offA
    sg[S_VTB] = kt * wr
    wd = wr
    if p[P.d_tacho] > 0.0:
        wd = _delayed(hist, hm, hh, 0, t - p[P.d_tacho], h)
    vta = kt * gA * wd + offA
    vtb = kt * wd
    # ---- counter-torque card: lead networks, summing junction, lag network
    R1, R2, R3, R4, C4 = p[P.R1], p[P.R2], p[P.R3], p[P.R4], p[P.C4]
    g12 = 1.0 / R1 + 1.0 / R2
    den = 1.0 + (R3 + R4) * g12
    ia = (vta * g12 - x[X.v_C4a] / R2) / den
    dx[X.v_C4a] = (vta - (R3 + R4) * ia - x[X.v_C4a]) / (R2 * C4)
    ib = (vtb * g12 - x[X.v_C4b] / R2) / den
    dx[X.v_C4b] = (vtb - (R3 + R4) * ib - x[X.v_C4b]) / (R2 * C4)
    u1 = p[P.P1] * ud / p[P.R26] - R4 * ia / p[P.R25] - p[P.tacho_b] * R4 * ib / p[P.R27]
    R28, R66 = p[P.R28], p[P.R66]
    vfree = R66 * (R28 * u1 + x[X.v_C5v]) / (R66 + R28)
    dx[X.v_C5v] = (u1 - vfree / R66) / p[P.C5v]
    if p[P.open_loop] > 0.0:
        vfree = ud
    sg[S_VFREE] = vfree
    sg[S_VD] = ud
    vcmd = vfree if md[M.clamp] == 0 else md[M.clamp] * p[P.V_clamp]
    sg[S_VCMD] = vcmd
    # ---- to the MCC: a delay, and limits at its input
    vin = vcmd
    if p[P.d_cmd] > 0.0:
        vin = _delayed(hist, hm, hh, 1, t - p[P.d_cmd], h)
    sg[S_VIN] = vin
    dcg = p[P.k_ref] * p[P.R24] / (p[P.R23] * p[P.R_shunt])
    kind = p[P.lim_kind]
    lm = md[M.limit]
    vmcc = vin
    limv = 0.0
    if kind == 2.0:
        L = p[P.I_lim] / dcg
        kl = p[P.soft_knee] * L
        limv = kl
        if lm != 0:
            vmcc = lm * (kl + (L - kl) * math.tanh((lm * vin - kl) / (L - kl)))
    elif kind == 3.0:
        limv = max(p[P.fold_floor], p[P.I_lim] - p[P.fold_k] * abs(wr)) / dcg
        if lm != 0:
            vmcc = lm * limv
    sg[S_LIMV] = limv
    sg[S_VMCC] = vmcc
    # ---- MCC PI and amplifier
    I = x[X.I_a]
    isense = I * (1.0 + p[P.gcs_loop])
    sg[S_ISENSE] = isense
    v5, v6 = x[X.v_C5], x[X.v_C6]
    R22 = p[P.R22]
    i_in = p[P.k_ref] * vmcc / p[P.R23] - p[P.R_shunt] * isense / p[P.R24]
    dv5 = (i_in - (v5 - v6) / R22) / p[P.C5i]
    sg[S_DV5F] = dv5
    dx[X.v_C5] = 0.0 if md[M.rail] != 0 else dv5
    dx[X.v_C6] = (v5 - v6) / (R22 * p[P.C6])
    ecmd = p[P.K_amp] * p[P.forward_gain] * v5
    e1 = ecmd
    if p[P.tau_amp] > 0.0:
        e1 = x[X.E_lag]
        dx[X.E_lag] = (ecmd - e1) / p[P.tau_amp]
    else:
        dx[X.E_lag] = 0.0
    sg[S_E1] = e1
    dz = md[M.dead_zone]
    ea = e1
    if dz == 0:
        ea = 0.0
    elif dz != ABSENT:
        ea = e1 - dz * p[P.E_dz]
    if kind == 1.0 and lm != 0:
        ea = ea - p[P.G_lim] * (I - lm * p[P.I_lim])
        emax = p[P.E_max]
        if ea > emax:
            ea = emax
        elif ea < -emax:
            ea = -emax
    sg[S_EA] = ea
    # ---- armature
    R = p[P.R_m]
    if p[P.tau_th] > 0.0:
        dT = x[X.dT]
        R = R * (1.0 + p[P.alpha_cu] * dT)
        dx[X.dT] = (p[P.R_th] * I * I * R - dT) / p[P.tau_th]
    else:
        dx[X.dT] = 0.0
    Kt = p[P.K_t]
    if p[P.I_sat] > 0.0:
        pe = p[P.kt_p]
        Kt = Kt / (1.0 + (abs(I) / p[P.I_sat]) ** pe) ** (1.0 / pe)
    vb = 0.0
    if p[P.V_brush] > 0.0:
        vb = p[P.V_brush] * math.tanh(I / p[P.I_brush])
    dx[X.I_a] = (ea - p[P.K_b] * wr - R * I - vb) / p[P.L_a]
    th_m, th_g, th_c = x[X.theta_m], x[X.theta_g], x[X.theta_c]
    tau_m = Kt * I
    if p[P.cog_a] != 0.0:
        tau_m += p[P.cog_a] * math.sin(p[P.cog_n] * th_m + p[P.cog_phi])
    # ---- meshes
    N, Ns = p[P.N], p[P.N_s]
    wg, wc = x[X.omega_g], x[X.omega_c]
    dmg = th_m / N - th_g
    f_mg = _mesh(md[M.mesh_mg], p[P.K_mg] * p[P.bl_mg_kr], p[P.bl_mg_C], p[P.bl_mg_half], dmg, wm / N - wg, 0.0)
    sg[S_DMG] = dmg
    dgp = th_g / Ns - th_c
    ddgp = wg / Ns - wc
    if p[P.ecc_a] != 0.0:
        ph = th_g + p[P.ecc_phi]
        dgp -= p[P.ecc_a] * math.sin(ph)
        ddgp -= p[P.ecc_a] * math.cos(ph) * wg
    f_gp = _mesh(md[M.mesh_gp], p[P.K_gp] * p[P.bl_gp_kr], p[P.bl_gp_C], p[P.bl_gp_half], dgp, ddgp, p[P.gp_dh])
    sg[S_DGP] = dgp
    # ---- motor with friction
    tnm = tau_m - (p[P.B_m] + p[P.B_fx]) * wm - f_mg / N
    sg[S_TNM] = tnm
    fm = md[M.fric_m]
    if fm == 0:
        dx[X.theta_m] = 0.0
        dx[X.omega_m] = 0.0
        sg[S_TFM] = -tnm
    else:
        tf = 0.0
        if fm != ABSENT:
            tf = -fm * _slide_level(wm, th_m, th_c, p)
        dx[X.theta_m] = wm
        dx[X.omega_m] = (tnm + tf) / p[P.J_m]
        sg[S_TFM] = tf
    # ---- pinion
    dx[X.theta_g] = wg
    dx[X.omega_g] = (f_mg - p[P.B_g] * wg - f_gp / Ns) / p[P.J_g]
    # ---- dish (controlled inertia) and quadripod (uncontrolled)
    th_uc, wuc = x[X.theta_uc], x[X.omega_uc]
    kad = p[P.K_ad] * (th_c - th_uc) + p[P.B_uc] * (wc - wuc)
    if mount:
        dx[X.theta_x] = x[X.omega_x]
        dx[X.omega_x] = (-tau_m - p[P.K_x] * x[X.theta_x] - p[P.B_x] * x[X.omega_x]) / p[P.J_x]
    else:
        dx[X.theta_x] = 0.0
        dx[X.omega_x] = 0.0
    fy = 0.0
    if p[P.K_y] > 0.0:
        fy = p[P.K_y] * (th_c - x[X.theta_y]) + p[P.B_y] * (wc - x[X.omega_y])
        dx[X.theta_y] = x[X.omega_y]
        dx[X.omega_y] = fy / p[P.J_y]
    else:
        dx[X.theta_y] = 0.0
        dx[X.omega_y] = 0.0
    tnc = f_gp - kad - p[P.B_c] * wc + tw - fy
    sg[S_TNC] = tnc
    fc = md[M.fric_c]
    if fc == 0:
        dx[X.theta_c] = 0.0
        dx[X.omega_c] = 0.0
    else:
        tfc = 0.0 if fc == ABSENT else -fc * p[P.Tc_c]
        dx[X.theta_c] = wc
        dx[X.omega_c] = (tnc + tfc) / p[P.J_c]
    dx[X.theta_uc] = wuc
    dx[X.omega_uc] = kad / p[P.J_uc]


@njit(cache=True)
def _friction_mode(old, w, tnet, brk):
    """Next mode of a friction element: keep sliding while the speed keeps its sign; at rest,
    stick while the torque it needs stays within the breakaway level `brk`."""
    if old == ABSENT:
        return ABSENT
    if old != 0:
        if old * w >= 0.0:
            return old
        if abs(tnet) <= brk:
            return 0
        return 1 if tnet > 0.0 else -1
    if abs(tnet) > brk:
        return 1 if tnet > 0.0 else -1
    return 0


@njit(cache=True)
def natural_modes(x, p, md, sg, out):
    """The modes the state x belongs to, given the frozen modes md and the signals sg of x in md."""
    out[M.fric_m] = _friction_mode(md[M.fric_m], x[X.omega_m], sg[S_TNM],
                                   _break_level(x[X.theta_m], x[X.theta_c], p))
    out[M.fric_c] = _friction_mode(md[M.fric_c], x[X.omega_c], sg[S_TNC], p[P.Ts_c])
    vf = sg[S_VFREE]
    lim = p[P.V_clamp]
    out[M.clamp] = 1 if vf > lim else (-1 if vf < -lim else 0)
    kind = p[P.lim_kind]
    if kind == 1.0:
        I = x[X.I_a]
        out[M.limit] = 1 if I > p[P.I_lim] else (-1 if I < -p[P.I_lim] else 0)
    elif kind == 2.0 or kind == 3.0:
        v = sg[S_VIN]
        lv = sg[S_LIMV]
        out[M.limit] = 1 if v > lv else (-1 if v < -lv else 0)
    else:
        out[M.limit] = 0
    v5 = x[X.v_C5]
    rail = p[P.E_max] / (p[P.K_amp] * p[P.forward_gain])
    r = md[M.rail]
    if r == 0:
        out[M.rail] = 1 if (v5 >= rail and sg[S_DV5F] > 0.0) else (-1 if (v5 <= -rail and sg[S_DV5F] < 0.0) else 0)
    else:
        out[M.rail] = r if r * sg[S_DV5F] > 0.0 else 0
    for ch, ih, iv in ((M.mesh_gp, P.bl_gp_half, S_DGP), (M.mesh_mg, P.bl_mg_half, S_DMG)):
        half = p[ih]
        if half <= 0.0:
            out[ch] = ABSENT
        else:
            d = sg[iv]
            out[ch] = 1 if d > half else (-1 if d < -half else 0)
    if p[P.E_dz] <= 0.0:
        out[M.dead_zone] = ABSENT
    else:
        e1 = sg[S_E1]
        out[M.dead_zone] = 1 if e1 > p[P.E_dz] else (-1 if e1 < -p[P.E_dz] else 0)


def initial_modes(p: np.ndarray) -> np.ndarray:
    """Modes of an axis at rest: friction stuck (or absent), meshes in the gap (or plain springs)."""
    md = np.zeros(N_CHANNELS, dtype=np.int64)
    md[M.fric_m] = 0 if (p[P.Tc_m] > 0 or p[P.Ts_m] > 0) else ABSENT
    md[M.fric_c] = 0 if (p[P.Tc_c] > 0 or p[P.Ts_c] > 0) else ABSENT
    md[M.mesh_gp] = 0 if p[P.bl_gp_half] > 0 else ABSENT
    md[M.mesh_mg] = 0 if p[P.bl_mg_half] > 0 else ABSENT
    md[M.dead_zone] = 0 if p[P.E_dz] > 0 else ABSENT
    return md


@njit(cache=True, inline='always')
def _quad(u, f):
    """Quadratic through u[0], u[1], u[2] at step fractions 0, 1/2, 1."""
    return u[0] + f * (-3.0 * u[0] + 4.0 * u[1] - u[2]) + f * f * (2.0 * u[0] - 4.0 * u[1] + 2.0 * u[2])


@njit(cache=True)
def _rk4(t, h, a, b, x, ud3, tw3, p, md, hist, hm, hh, xo, k1, k2, k3, k4, xs, sg):
    """Classical RK4 over step fractions a..b of the step [t, t + h] in frozen modes md; result in xo."""
    dt = (b - a) * h
    fm = 0.5 * (a + b)
    n = x.shape[0]
    eval_rhs(t + a * h, x, _quad(ud3, a), _quad(tw3, a), p, md, hist, hm, hh, h, k1, sg)
    for i in range(n):
        xs[i] = x[i] + 0.5 * dt * k1[i]
    eval_rhs(t + fm * h, xs, _quad(ud3, fm), _quad(tw3, fm), p, md, hist, hm, hh, h, k2, sg)
    for i in range(n):
        xs[i] = x[i] + 0.5 * dt * k2[i]
    eval_rhs(t + fm * h, xs, _quad(ud3, fm), _quad(tw3, fm), p, md, hist, hm, hh, h, k3, sg)
    for i in range(n):
        xs[i] = x[i] + dt * k3[i]
    eval_rhs(t + b * h, xs, _quad(ud3, b), _quad(tw3, b), p, md, hist, hm, hh, h, k4, sg)
    for i in range(n):
        xo[i] = x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit(cache=True)
def _same(a, b):
    for i in range(a.shape[0]):
        if a[i] != b[i]:
            return False
    return True


@njit(cache=True)
def _enter(x, p, md_new):
    """Put the state exactly on the element a new mode holds (zero speed when sticking, v5 on its rail)."""
    if md_new[M.fric_m] == 0:
        x[X.omega_m] = 0.0
    if md_new[M.fric_c] == 0:
        x[X.omega_c] = 0.0
    if md_new[M.rail] != 0:
        x[X.v_C5] = md_new[M.rail] * p[P.E_max] / (p[P.K_amp] * p[P.forward_gain])


@njit(cache=True)
def _modes_at(t, x, ud, tw, p, md, hist, hm, hh, h, dx, sg, out):
    eval_rhs(t, x, ud, tw, p, md, hist, hm, hh, h, dx, sg)
    natural_modes(x, p, md, sg, out)


@njit(cache=True)
def fill_row(row, x, sg):
    """One row of :data:`gmrt_truth.layout.OUTPUTS` from the state and its signals."""
    for j, v in ((Y.theta_c, x[X.theta_c]), (Y.V_tA, sg[S_VTA]), (Y.V_tB, sg[S_VTB]), (Y.I_sense, sg[S_ISENSE]),
                 (Y.V_cmd, sg[S_VCMD]), (Y.omega_m, x[X.omega_m]), (Y.I_a, x[X.I_a]), (Y.E_a, sg[S_EA]),
                 (Y.V_d, sg[S_VD]), (Y.V_mcc, sg[S_VMCC]), (Y.tau_fm, sg[S_TFM]), (Y.theta_m, x[X.theta_m]),
                 (Y.theta_g, x[X.theta_g]), (Y.dT, x[X.dT])):
        row[j] = v


@njit(cache=True)
def push_history(hist, hm, hh, t, w, v):
    L = hist.shape[1]
    k = (hh[0] + 1) % L
    hist[0, k] = w
    hist[1, k] = v
    hh[0] = k
    hm[0] = t


@njit(cache=True)
def run_steps(x, md, t0, h, ud, tw, p, hist, hm, hh, rec_every, out, row0, counters):
    """Integrate `x` (in place) over len(ud) steps of h from t0.

    ud, tw: (n, 3) demand (V) and wind torque (N m) at each step's start, middle and end.
    Every `rec_every`-th step end writes a row of :data:`gmrt_truth.layout.OUTPUTS` into
    out[row0 + ...]. counters: [events located, steps, steps cut short]. Returns rows written.
    """
    n = ud.shape[0]
    nx = x.shape[0]
    work = np.empty((8, nx))
    k1, k2, k3, k4, xs, xe, xm, dx = work[0], work[1], work[2], work[3], work[4], work[5], work[6], work[7]
    sg = np.empty(N_SIG)
    nm = np.empty(md.shape[0], dtype=np.int64)
    rows = 0
    for k in range(n):
        t = t0 + k * h
        u3 = ud[k]
        w3 = tw[k]
        a = 0.0
        fresh = False        # sg holds the step end's signals in the final modes
        for _ in range(MAX_EVENTS):
            _rk4(t, h, a, 1.0, x, u3, w3, p, md, hist, hm, hh, xe, k1, k2, k3, k4, xs, sg)
            _modes_at(t + h, xe, u3[2], w3[2], p, md, hist, hm, hh, h, dx, sg, nm)
            if _same(nm, md):
                for i in range(nx):
                    x[i] = xe[i]
                fresh = True
                break
            # locate the earliest switch: bisection on the step fraction
            lo = a
            hi = 1.0
            for _it in range(N_BISECT):
                mid = 0.5 * (lo + hi)
                _rk4(t, h, a, mid, x, u3, w3, p, md, hist, hm, hh, xm, k1, k2, k3, k4, xs, sg)
                _modes_at(t + mid * h, xm, _quad(u3, mid), _quad(w3, mid), p, md, hist, hm, hh, h, dx, sg, nm)
                if _same(nm, md):
                    lo = mid
                else:
                    hi = mid
            _rk4(t, h, a, hi, x, u3, w3, p, md, hist, hm, hh, xm, k1, k2, k3, k4, xs, sg)
            _modes_at(t + hi * h, xm, _quad(u3, hi), _quad(w3, hi), p, md, hist, hm, hh, h, dx, sg, nm)
            for i in range(nx):
                x[i] = xm[i]
            if not _same(nm, md):
                _enter(x, p, nm)
                for i in range(md.shape[0]):
                    md[i] = nm[i]
            counters[0] += 1
            a = hi
            if a >= 1.0:
                break
        if a < 1.0 and not fresh:
            counters[2] += 1          # more switches in one step than MAX_EVENTS: the rest is skipped
        counters[1] += 1
        # step end: signals in the final modes, history, record
        if not fresh:
            eval_rhs(t + h, x, u3[2], w3[2], p, md, hist, hm, hh, h, dx, sg)
        push_history(hist, hm, hh, t + h, sg[S_WT], sg[S_VCMD])
        if rec_every > 0 and (k + 1) % rec_every == 0:
            fill_row(out[row0 + rows], x, sg)
            rows += 1
    return rows


def new_history(p: np.ndarray, h: float, t0: float, omega0: float, vcmd0: float):
    """Ring buffers for the delayed signals (tacho speed, V_cmd), filled with their initial values."""
    d = max(float(p[P.d_tacho]), float(p[P.d_cmd]), 0.0)
    L = int(math.ceil(d / h)) + 4
    hist = np.empty((2, L))
    hist[0, :] = omega0
    hist[1, :] = vcmd0
    return hist, np.array([t0]), np.array([0], dtype=np.int64)


assert N_OUTPUTS == 14 and N_STATES == 20
