"""Fixed-step kernel for a piecewise-linear continuous system with friction.

One function, :func:`advance`, steps ``x[k+1] = Phi[m] x[k] + Gam[m] u[k]``
for n steps, choosing the mode m at the start of every step from three
switching elements, and resolving motor friction implicitly:

* current-command clamp: the free current command (an output row) beyond
  +-``V_cmd_lim`` selects the clamped mode and sets the hold input;
* amplifier saturation: the PI output state v5 at +-``v5_lim`` while the
  error drives it further selects the saturated mode (v5 held);
* backlash: the mesh twist (an output row) inside +-``b/2`` selects the gap
  mode; in contact the offset input is ``-K_gp b/2 sign(delta)``;
* friction (Karnopp, implicit): the friction torque is chosen so that a
  motor at rest stays at rest while the torque it needs is within
  stiction T_s; a sliding motor sees -T_c sign(omega); a reversal inside a
  step ends at rest or breaks away with the torque clipped to T_s.

The batch simulator, the plant core and the drive core all call this one
kernel with their own mode matrices. Compiled with numba when available; the
same code runs as plain Python otherwise.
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

__all__ = ['advance', 'Config', 'HAVE_NUMBA', 'CFG_SIZE', 'IDX_SIZE']

# cfg (float64) slots
C_VCMD_LIM, C_V5_LIM, C_TC, C_TS, C_HALF_GAP, C_KGP = range(6)
C_FRICTION, C_CLAMP, C_SAT, C_BACKLASH = range(6, 10)
CFG_SIZE = 10
# idx (int64) slots: state / output-row / input-column indices, -1 when absent
I_OMEGA, I_V5, O_VCMD_FREE, O_DV5, O_DELTA, U_TAU_F, U_TAU_BL, U_VHOLD = range(8)
IDX_SIZE = 8


class Config:
    """Builds the (cfg, idx) arrays of :func:`advance` by name."""

    def __init__(self):
        self.cfg = np.zeros(CFG_SIZE)
        self.idx = -np.ones(IDX_SIZE, dtype=np.int64)

    def friction(self, T_c: float, T_s: float, i_omega: int, u_tau_f: int) -> 'Config':
        self.cfg[[C_TC, C_TS, C_FRICTION]] = T_c, T_s, 1.0
        self.idx[[I_OMEGA, U_TAU_F]] = i_omega, u_tau_f
        return self

    def clamp(self, V_cmd_lim: float, o_vcmd_free: int, u_vhold: int) -> 'Config':
        self.cfg[[C_VCMD_LIM, C_CLAMP]] = V_cmd_lim, 1.0
        self.idx[[O_VCMD_FREE, U_VHOLD]] = o_vcmd_free, u_vhold
        return self

    def saturation(self, v5_lim: float, i_v5: int, o_dv5: int) -> 'Config':
        self.cfg[[C_V5_LIM, C_SAT]] = v5_lim, 1.0
        self.idx[[I_V5, O_DV5]] = i_v5, o_dv5
        return self

    def backlash(self, width: float, K_gp: float, o_delta: int, u_tau_bl: int) -> 'Config':
        self.cfg[[C_HALF_GAP, C_KGP, C_BACKLASH]] = 0.5 * width, K_gp, 1.0
        self.idx[[O_DELTA, U_TAU_BL]] = o_delta, u_tau_bl
        return self


@njit(cache=True)
def _row(Cm, Dm, r, x, u):
    acc = 0.0
    for j in range(x.shape[0]):
        acc += Cm[r, j] * x[j]
    for j in range(u.shape[0]):
        acc += Dm[r, j] * u[j]
    return acc


@njit(cache=True)
def advance(x, u_ext, Phi, Gam, C, D, cfg, idx, y_out, x_out, out_every, mode_out):
    """Step `x` (modified in place) through the rows of `u_ext` (n, n_u).

    Writes outputs ``C[m] x + D[m] u`` and the state after every `out_every`-th
    step into `y_out` and `x_out` (rows: n // out_every), and the mode used into
    `mode_out` (n).
    Returns the number of output rows written.
    """
    n = u_ext.shape[0]
    nx = x.shape[0]
    nu = u_ext.shape[1]
    u = np.empty(nu)
    xn = np.empty(nx)
    friction = cfg[C_FRICTION] > 0.5
    clamp = cfg[C_CLAMP] > 0.5
    sat = cfg[C_SAT] > 0.5
    backlash = cfg[C_BACKLASH] > 0.5
    i_om = idx[I_OMEGA]
    i_v5 = idx[I_V5]
    u_f = idx[U_TAU_F]
    rows = 0
    for k in range(n):
        for j in range(nu):
            u[j] = u_ext[k, j]
        m = 0
        if clamp:
            vfree = _row(C[0], D[0], idx[O_VCMD_FREE], x, u)
            lim = cfg[C_VCMD_LIM]
            if vfree > lim:
                m |= 1
                u[idx[U_VHOLD]] = lim
            elif vfree < -lim:
                m |= 1
                u[idx[U_VHOLD]] = -lim
        if backlash:
            delta = _row(C[0], D[0], idx[O_DELTA], x, u)
            half = cfg[C_HALF_GAP]
            if delta > half:
                u[idx[U_TAU_BL]] = -cfg[C_KGP] * half
            elif delta < -half:
                u[idx[U_TAU_BL]] = cfg[C_KGP] * half
            else:
                u[idx[U_TAU_BL]] = 0.0
                m |= 4
        if sat:
            v5 = x[i_v5]
            lim5 = cfg[C_V5_LIM]
            if v5 >= lim5 or v5 <= -lim5:
                dv5 = _row(C[m], D[m], idx[O_DV5], x, u)
                if (v5 > 0.0 and dv5 > 0.0) or (v5 < 0.0 and dv5 < 0.0):
                    m |= 2
                    x[i_v5] = lim5 if v5 > 0.0 else -lim5
        if friction:
            u[u_f] = 0.0
        Pm = Phi[m]
        Gm = Gam[m]
        for i in range(nx):
            acc = 0.0
            for j in range(nx):
                acc += Pm[i, j] * x[j]
            for j in range(nu):
                acc += Gm[i, j] * u[j]
            xn[i] = acc
        if friction:
            g = Gm[i_om, u_f]
            w0 = x[i_om]
            w1 = xn[i_om]
            Tc = cfg[C_TC]
            Ts = cfg[C_TS]
            eps = 1e-9
            if w0 > eps or w0 < -eps:
                s0 = 1.0 if w0 > 0.0 else -1.0
                w1c = w1 - g * Tc * s0
                if w1c * s0 >= 0.0:
                    tau = -Tc * s0
                else:
                    tau = -w1 / g
                    if tau > Ts:
                        tau = Ts
                    elif tau < -Ts:
                        tau = -Ts
            else:
                tau = -w1 / g
                if tau > Ts or tau < -Ts:
                    tau = -Tc if w1 > 0.0 else Tc
            for i in range(nx):
                xn[i] += Gm[i, u_f] * tau
            u[u_f] = tau
        for i in range(nx):
            x[i] = xn[i]
        if sat:
            # the op-amp output cannot pass its rail within a step either
            lim5 = cfg[C_V5_LIM]
            if x[i_v5] > lim5:
                x[i_v5] = lim5
            elif x[i_v5] < -lim5:
                x[i_v5] = -lim5
        mode_out[k] = m
        if out_every > 0 and (k + 1) % out_every == 0:
            Cm = C[m]
            Dm = D[m]
            for r in range(Cm.shape[0]):
                y_out[rows, r] = _row(Cm, Dm, r, x, u)
            for i in range(nx):
                x_out[rows, i] = x[i]
            rows += 1
    return rows
