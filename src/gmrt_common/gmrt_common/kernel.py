"""Fixed-step kernel for a piecewise-linear continuous system with friction.

One function, :func:`advance`, steps ``x[k+1] = Phi[m] x[k] + Gam[m] u[k]``
for n steps, choosing the mode m at the start of every step from up to two
channels of each switching element, and resolving motor friction implicitly:

* current-command clamp: the free current command (an output row) beyond
  +-``lim`` selects the clamped mode and sets the hold input. The level may
  fall with the motor speed (a foldback: ``max(floor, lim - fold |omega|)``)
  and the clamp may be soft (``lim tanh(v / lim)``: clamped mode above a
  quarter of the level, the hold input set from the free command at the
  start of every step);
* amplifier saturation: the PI output state v5 at +-``lim`` while the error
  drives it further selects the saturated mode (v5 held on its rail);
* backlash: the mesh twist (an output row) inside +-``b/2`` selects the gap
  mode; in contact the offset input is ``-K_gp b/2 sign(delta)``;
* friction (Karnopp, implicit): the friction torque is chosen so that a
  motor at rest stays at rest while the torque it needs is within stiction
  T_s; a sliding motor sees -T(omega) sign(omega); a reversal inside a step
  ends at rest or breaks away with the torque clipped to T_s. T(omega) =
  T_c, or with a Stribeck speed w_s > 0, T_c + (T_s - T_c) exp(-(omega/w_s)^2);
* delayed feedback (at most one channel): an output row fed back into an
  input column d steps later (a transport delay inside the loop, e.g. in
  the tacho feedback), through a ring buffer that persists between calls.

Mode bits: clamp channels first, then saturation channels, then backlash
channels (one channel each: clamp = 1, saturated = 2, gap = 4). The batch
simulator, the plant core and the drive core all call this one kernel with
their own mode matrices. Compiled with numba when available; the same code
runs as plain Python otherwise.
"""
from __future__ import annotations

import numpy as np

try:  # pragma: no cover - exercised by whichever branch is installed
    from numba import njit
    HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    HAVE_NUMBA = False

    def njit(*args, **kwargs):
        if args and callable(args[0]):
            return args[0]
        return lambda f: f

__all__ = ['advance', 'Config', 'HAVE_NUMBA', 'MAX_CHANNELS']

MAX_CHANNELS = 4
# cfg (float64): counts, then per-channel values
N_FRIC, N_CLAMP, N_SAT, N_BL = range(4)
F_TC, F_TS = 4, 4 + MAX_CHANNELS                      # friction T_c[c], T_s[c]
CL_LIM = 4 + 2 * MAX_CHANNELS                         # clamp limit[c]
SA_LIM = CL_LIM + MAX_CHANNELS                        # v5 limit[c]
BL_HALF, BL_K = SA_LIM + MAX_CHANNELS, SA_LIM + 2 * MAX_CHANNELS   # half gap[c], K_gp[c]
F_WS = BL_K + MAX_CHANNELS                            # Stribeck speed w_s[c] (0: none)
N_DL, DL_STEPS = F_WS + MAX_CHANNELS, F_WS + MAX_CHANNELS + 1   # delayed feedback: count (0/1), steps
CL_FOLD = DL_STEPS + 1                                # clamp foldback (V per rad/s)[c]
CL_FLOOR = CL_FOLD + MAX_CHANNELS                     # clamp floor (V)[c]
CL_SOFT = CL_FLOOR + MAX_CHANNELS                     # clamp soft (tanh) flag[c]
CL_KNEE = CL_SOFT + MAX_CHANNELS                      # soft clamp: linear up to this share of the level[c]
CFG_SIZE = CL_KNEE + MAX_CHANNELS
# idx (int64): per-channel state / output-row / input-column indices
I_OMEGA, U_TAU_F = 0, MAX_CHANNELS
O_VFREE, U_VHOLD = 2 * MAX_CHANNELS, 3 * MAX_CHANNELS
I_V5, O_DV5 = 4 * MAX_CHANNELS, 5 * MAX_CHANNELS
O_DELTA, U_TAU_BL = 6 * MAX_CHANNELS, 7 * MAX_CHANNELS
O_DL, U_DL = 8 * MAX_CHANNELS, 8 * MAX_CHANNELS + 1
I_CL_OMEGA = 8 * MAX_CHANNELS + 2                     # motor-speed state of a foldback clamp[c]
IDX_SIZE = 9 * MAX_CHANNELS + 2


class Config:
    """Builds the (cfg, idx) arrays of :func:`advance`; each call adds one channel."""

    def __init__(self):
        self.cfg = np.zeros(CFG_SIZE)
        self.idx = -np.ones(IDX_SIZE, dtype=np.int64)
        #: ring buffer of the delayed-feedback channel and its position (see :meth:`reset`)
        self.fb = np.zeros(1)
        self.fbpos = np.zeros(1, dtype=np.int64)

    def _next(self, slot: int) -> int:
        c = int(self.cfg[slot])
        if c >= MAX_CHANNELS:
            raise ValueError(f'at most {MAX_CHANNELS} channels of each element')
        self.cfg[slot] = c + 1
        return c

    def friction(self, T_c: float, T_s: float, i_omega: int, u_tau_f: int, w_s: float = 0.0) -> 'Config':
        c = self._next(N_FRIC)
        self.cfg[F_TC + c], self.cfg[F_TS + c], self.cfg[F_WS + c] = T_c, T_s, w_s
        self.idx[I_OMEGA + c], self.idx[U_TAU_F + c] = i_omega, u_tau_f
        return self

    def delayed_feedback(self, steps: int, o_src: int, u_dst: int) -> 'Config':
        """Feed output row `o_src` into input column `u_dst`, `steps` (>= 1) steps later."""
        if self.cfg[N_DL]:
            raise ValueError('at most one delayed-feedback channel')
        if steps < 1:
            raise ValueError(f'a delayed feedback needs at least one step, got {steps}')
        self.cfg[N_DL], self.cfg[DL_STEPS] = 1, steps
        self.idx[O_DL], self.idx[U_DL] = o_src, u_dst
        self.fb = np.zeros(int(steps))
        return self

    def reset(self, value: float = 0.0) -> None:
        """Fill the delayed-feedback buffer (the fed-back output before t = 0) and rewind it."""
        self.fb[:] = value
        self.fbpos[0] = 0

    def clamp(self, lim: float, o_vcmd_free: int, u_vhold: int, fold: float = 0.0, floor: float = 0.0,
              i_omega: int = -1, soft: bool = False, knee: float = 0.0) -> 'Config':
        """A clamp of output row `o_vcmd_free` at +-`lim` through hold input `u_vhold`; with `fold` > 0 the
        level is max(`floor`, lim - fold |x[i_omega]|); `soft`: lim tanh(v / lim) instead of a hard clamp,
        or with `knee` (0-0.95) linear up to k = knee lim, then k + (lim - k) tanh((|v| - k) / (lim - k))."""
        if not 0.0 <= knee <= 0.95:
            raise ValueError(f'a soft clamp\'s knee is a share of its level in [0, 0.95], got {knee}')
        c = self._next(N_CLAMP)
        self.cfg[CL_LIM + c] = lim
        self.idx[O_VFREE + c], self.idx[U_VHOLD + c] = o_vcmd_free, u_vhold
        if fold > 0.0:
            if i_omega < 0:
                raise ValueError('a foldback clamp needs the motor-speed state')
            self.cfg[CL_FOLD + c], self.cfg[CL_FLOOR + c] = fold, floor
        self.idx[I_CL_OMEGA + c] = i_omega
        self.cfg[CL_SOFT + c] = 1.0 if soft else 0.0
        self.cfg[CL_KNEE + c] = knee if soft else 0.0
        return self

    def saturation(self, v5_lim: float, i_v5: int, o_dv5: int) -> 'Config':
        c = self._next(N_SAT)
        self.cfg[SA_LIM + c] = v5_lim
        self.idx[I_V5 + c], self.idx[O_DV5 + c] = i_v5, o_dv5
        return self

    def backlash(self, width: float, K_gp: float, o_delta: int, u_tau_bl: int) -> 'Config':
        c = self._next(N_BL)
        self.cfg[BL_HALF + c], self.cfg[BL_K + c] = 0.5 * width, K_gp
        self.idx[O_DELTA + c], self.idx[U_TAU_BL + c] = o_delta, u_tau_bl
        return self

    @property
    def n_bits(self) -> int:
        return int(self.cfg[N_CLAMP] + self.cfg[N_SAT] + self.cfg[N_BL])


@njit(cache=True, inline='always')
def _row(C, D, m, r, x, u):
    """Output row r of mode m: C[m, r] x + D[m, r] u (indexing the stacks directly, no views)."""
    acc = 0.0
    for j in range(x.shape[0]):
        acc += C[m, r, j] * x[j]
    for j in range(u.shape[0]):
        acc += D[m, r, j] * u[j]
    return acc


@njit(cache=True, inline='always')
def _clamp_level(c, x, cfg, idx):
    """(threshold of the clamped mode, level) of clamp channel c at state x."""
    lim = cfg[CL_LIM + c]
    fold = cfg[CL_FOLD + c]
    if fold > 0.0:
        lim = lim - fold * abs(x[idx[I_CL_OMEGA + c]])
        if lim < cfg[CL_FLOOR + c]:
            lim = cfg[CL_FLOOR + c]
    if cfg[CL_SOFT + c] > 0.0:
        knee = cfg[CL_KNEE + c]
        return (knee * lim if knee > 0.0 else 0.25 * lim), lim
    return lim, lim


@njit(cache=True, inline='always')
def _clamp_hold(c, vfree, lim, cfg):
    """The hold input (the clamped value) of clamp channel c for the free value vfree."""
    if cfg[CL_SOFT + c] > 0.0:
        k = cfg[CL_KNEE + c] * lim
        a = abs(vfree)
        held = k + (lim - k) * np.tanh((a - k) / (lim - k))
        return held if vfree > 0.0 else -held
    return lim if vfree > 0.0 else -lim


@njit(cache=True, inline='always')
def select_mode(x, u, C, D, cfg, idx):
    """Mode index for state x and held inputs u; writes hold/offset inputs into u and projects v5."""
    n_cl = int(cfg[N_CLAMP])
    n_sa = int(cfg[N_SAT])
    n_bl = int(cfg[N_BL])
    m = 0
    for c in range(n_cl):
        vfree = _row(C, D, 0, idx[O_VFREE + c], x, u)
        thr, lim = _clamp_level(c, x, cfg, idx)
        if vfree > thr or vfree < -thr:
            m |= 1 << c
            u[idx[U_VHOLD + c]] = _clamp_hold(c, vfree, lim, cfg)
    for c in range(n_bl):
        delta = _row(C, D, 0, idx[O_DELTA + c], x, u)
        half = cfg[BL_HALF + c]
        if delta > half:
            u[idx[U_TAU_BL + c]] = -cfg[BL_K + c] * half
        elif delta < -half:
            u[idx[U_TAU_BL + c]] = cfg[BL_K + c] * half
        else:
            u[idx[U_TAU_BL + c]] = 0.0
            m |= 1 << (n_cl + n_sa + c)
    for c in range(n_sa):
        i5 = idx[I_V5 + c]
        v5 = x[i5]
        lim5 = cfg[SA_LIM + c]
        if v5 >= lim5 or v5 <= -lim5:
            dv5 = _row(C, D, m, idx[O_DV5 + c], x, u)
            if (v5 > 0.0 and dv5 > 0.0) or (v5 < 0.0 and dv5 < 0.0):
                m |= 1 << (n_cl + c)
                x[i5] = lim5 if v5 > 0.0 else -lim5
    return m


@njit(cache=True, inline='always')
def _mode_at(x, u, C, D, cfg, idx):
    """Mode bits at state x with held inputs u, read only (no holds written, no projection)."""
    n_cl = int(cfg[N_CLAMP])
    n_sa = int(cfg[N_SAT])
    n_bl = int(cfg[N_BL])
    m = 0
    for c in range(n_cl):
        thr, lim = _clamp_level(c, x, cfg, idx)
        if abs(_row(C, D, 0, idx[O_VFREE + c], x, u)) > thr:
            m |= 1 << c
    for c in range(n_bl):
        if abs(_row(C, D, 0, idx[O_DELTA + c], x, u)) <= cfg[BL_HALF + c]:
            m |= 1 << (n_cl + n_sa + c)
    for c in range(n_sa):
        v5 = x[idx[I_V5 + c]]
        if v5 >= cfg[SA_LIM + c] or v5 <= -cfg[SA_LIM + c]:
            dv5 = _row(C, D, m, idx[O_DV5 + c], x, u)
            if (v5 > 0.0 and dv5 > 0.0) or (v5 < 0.0 and dv5 < 0.0):
                m |= 1 << (n_cl + c)
    return m


@njit(cache=True, inline='always')
def _linear_friction_step(m, x, u, Phi, Gam, cfg, idx, xn):
    """xn = Phi[m] x + Gam[m] u with the implicit friction torques written into u and applied."""
    nx = x.shape[0]
    nu = u.shape[0]
    n_fr = int(cfg[N_FRIC])
    for c in range(n_fr):
        u[idx[U_TAU_F + c]] = 0.0
    Pm = Phi[m]
    Gm = Gam[m]
    for i in range(nx):
        acc = 0.0
        for j in range(nx):
            acc += Pm[i, j] * x[j]
        for j in range(nu):
            acc += Gm[i, j] * u[j]
        xn[i] = acc
    eps = 1e-9
    for c in range(n_fr):
        i_om = idx[I_OMEGA + c]
        u_f = idx[U_TAU_F + c]
        g = Gm[i_om, u_f]
        w0 = x[i_om]
        w1 = xn[i_om]
        Tc = cfg[F_TC + c]
        Ts = cfg[F_TS + c]
        ws = cfg[F_WS + c]
        if w0 > eps or w0 < -eps:
            s0 = 1.0 if w0 > 0.0 else -1.0
            Tsl = Tc
            if ws > 0.0:
                Tsl = Tc + (Ts - Tc) * np.exp(-(w0 / ws) ** 2)
            w1c = w1 - g * Tsl * s0
            if w1c * s0 >= 0.0:
                tau = -Tsl * s0
            else:
                tau = -w1 / g
                if tau > Ts:
                    tau = Ts
                elif tau < -Ts:
                    tau = -Ts
        else:
            tau = -w1 / g
            if tau > Ts or tau < -Ts:
                Tb = Ts if ws > 0.0 else Tc      # breaking away: the Stribeck curve starts at T_s
                tau = -Tb if w1 > 0.0 else Tb
        for i in range(nx):
            xn[i] += Gm[i, u_f] * tau
        u[u_f] = tau


@njit(cache=True, inline='always')
def _earlier_crossing(alpha, g0, g1):
    """min(alpha, the fraction where g, linear from g0 to g1 over the step, crosses zero) (0..1)."""
    if g0 != g1:
        a = g0 / (g0 - g1)
        if 0.0 <= a < alpha:
            return a
    return alpha


@njit(cache=True, inline='always')
def _switch_fraction(x0, m0, x1, m1, u0, u1, C, D, cfg, idx):
    """Fraction of the step (0..1) at which the earliest changed channel switched.

    Each channel's switching function is interpolated linearly between the
    start and the end of the step: |free command| - limit, |mesh twist| -
    half gap, |v5| - rail (entering saturation), outward push dv5 (leaving it).
    """
    n_cl = int(cfg[N_CLAMP])
    n_sa = int(cfg[N_SAT])
    n_bl = int(cfg[N_BL])
    alpha = 1.0
    for c in range(n_cl):
        b = 1 << c
        if (m0 & b) != (m1 & b):
            r = idx[O_VFREE + c]
            g0 = abs(_row(C, D, 0, r, x0, u0)) - _clamp_level(c, x0, cfg, idx)[0]
            g1 = abs(_row(C, D, 0, r, x1, u1)) - _clamp_level(c, x1, cfg, idx)[0]
            alpha = _earlier_crossing(alpha, g0, g1)
    for c in range(n_bl):
        b = 1 << (n_cl + n_sa + c)
        if (m0 & b) != (m1 & b):
            r = idx[O_DELTA + c]
            g0 = abs(_row(C, D, 0, r, x0, u0)) - cfg[BL_HALF + c]
            g1 = abs(_row(C, D, 0, r, x1, u1)) - cfg[BL_HALF + c]
            alpha = _earlier_crossing(alpha, g0, g1)
    for c in range(n_sa):
        b = 1 << (n_cl + c)
        if (m0 & b) != (m1 & b):
            i5 = idx[I_V5 + c]
            if m1 & b:   # entering: |v5| reaches the rail
                g0 = abs(x0[i5]) - cfg[SA_LIM + c]
                g1 = abs(x1[i5]) - cfg[SA_LIM + c]
            else:        # leaving: the outward push reverses
                r = idx[O_DV5 + c]
                s = 1.0 if x0[i5] > 0.0 else -1.0
                g0 = s * _row(C, D, m0, r, x0, u0)
                g1 = s * _row(C, D, m0, r, x1, u1)
            alpha = _earlier_crossing(alpha, g0, g1)
    return alpha


@njit(cache=True)
def advance(x, u_ext, Phi, Gam, C, D, cfg, idx, y_out, x_out, out_every, mode_out, fb, fbpos):
    """Step `x` (modified in place) through the rows of `u_ext` (n, n_u).

    The mode is chosen at the start of each step; when the state at the end
    of the step belongs to another mode, the switching instant is located by
    interpolation and the step becomes the blend (alpha, 1 - alpha) of the
    two modes' steps, so the response moves continuously with the parameters
    (no whole-step jumps at a rail, a limit or a gap edge).

    Writes outputs ``C[m] x + D[m] u`` and the state after every `out_every`-th
    step into `y_out` and `x_out` (rows: n // out_every), and the mode used into
    `mode_out` (n). After a switching step the outputs are those of the mode the
    step ends in, with that mode's held inputs: the blended inputs are right for
    the state but not for the instant at the end of the step (a clamp engaging
    would read, for one sample, the rail value blended with the unused hold
    input: cmd A at -8.6 V between -10.97 V and the -11 V rail). Returns the
    number of output rows written. `fb`, `fbpos`: the delayed-feedback ring
    buffer and its position (:meth:`Config.delayed_feedback`; unused without the
    channel).
    """
    n = u_ext.shape[0]
    nx = x.shape[0]
    nu = u_ext.shape[1]
    u = np.empty(nu)
    u1 = np.empty(nu)
    xa = np.empty(nx)
    xb = np.empty(nx)
    xp = np.empty(nx)
    n_cl = int(cfg[N_CLAMP])
    n_sa = int(cfg[N_SAT])
    n_dl = int(cfg[N_DL])
    d_dl = int(cfg[DL_STEPS])
    o_dl = idx[O_DL]
    u_dl = idx[U_DL]
    rows = 0
    for k in range(n):
        for j in range(nu):
            u[j] = u_ext[k, j]
        if n_dl > 0:
            u[u_dl] = fb[fbpos[0]]
        m = select_mode(x, u, C, D, cfg, idx)
        m_end = -1
        _linear_friction_step(m, x, u, Phi, Gam, cfg, idx, xa)
        # which mode does the end of the step belong to?
        m1 = _mode_at(xa, u, C, D, cfg, idx)
        if m1 != m:
            for j in range(nu):
                u1[j] = u_ext[k, j]
            if n_dl > 0:
                u1[u_dl] = fb[fbpos[0]]
            for i in range(nx):
                xp[i] = xa[i]
            m1 = select_mode(xp, u1, C, D, cfg, idx)
        if m1 != m:
            alpha = _switch_fraction(x, m, xa, m1, u, u1, C, D, cfg, idx)
            # the second mode's step from the start state, placed on the rail it enters
            for i in range(nx):
                xp[i] = x[i]
            for c in range(n_sa):
                b = 1 << (n_cl + c)
                if (m1 & b) and not (m & b):
                    i5 = idx[I_V5 + c]
                    xp[i5] = cfg[SA_LIM + c] if xa[i5] > 0.0 else -cfg[SA_LIM + c]
            _linear_friction_step(m1, xp, u1, Phi, Gam, cfg, idx, xb)
            for i in range(nx):
                x[i] = alpha * xa[i] + (1.0 - alpha) * xb[i]
            for j in range(nu):
                u[j] = alpha * u[j] + (1.0 - alpha) * u1[j]
            m_end = m1
            m = m1 if alpha < 0.5 else m
        else:
            for i in range(nx):
                x[i] = xa[i]
        for c in range(n_sa):
            # the op-amp output cannot pass its rail within a step either
            i5 = idx[I_V5 + c]
            lim5 = cfg[SA_LIM + c]
            if x[i5] > lim5:
                x[i5] = lim5
            elif x[i5] < -lim5:
                x[i5] = -lim5
        mode_out[k] = m
        if n_dl > 0:
            fb[fbpos[0]] = _row(C, D, m_end, o_dl, x, u1) if m_end >= 0 else _row(C, D, m, o_dl, x, u)
            fbpos[0] = (fbpos[0] + 1) % d_dl
        if out_every > 0 and (k + 1) % out_every == 0:
            if m_end >= 0:
                for r in range(C.shape[1]):
                    y_out[rows, r] = _row(C, D, m_end, r, x, u1)
            else:
                for r in range(C.shape[1]):
                    y_out[rows, r] = _row(C, D, m, r, x, u)
            for i in range(nx):
                x_out[rows, i] = x[i]
            rows += 1
    return rows
