"""The discrete-time LQG tracker: estimator + tracker gains + optional integral action.

Pure Python with explicit state; one call of :meth:`LqgController.update` is one
controller tick. It sees only what the antenna measures: motor speed (tacho,
V / k_tacho), dish position (17-bit encoder) and x9 (the counter-torque card's lag
state z, an internal voltage of the analog card: z = V_C5 R66 / (R28 + R66), read
by an ADC channel) - and its own last output. Output: the velocity demand (V),
limited to the DAC range +-position_loop.dac_range.

Each tick k (current estimator, no computation delay assumed, like G2):

    x^   = x- + M (y - C x-)                      measurement update
    u    = sat(K1 x^ + Ki xi + K2 v + d)           v = [theta_ref, omega_ref]
    xi  += T (theta_enc - theta_ref)               only when not pushing further into the limit
    x-   = Phi x^ + Gamma u                        prediction with the applied (limited) u
    d   *= exp(-T / lqg.transfer_time)             take-over offset (bumpless transfer)

Bumpless take-over from the position loop: :meth:`reset_from` places the estimate
on the steady motion that the measurements and the last command describe; the next
tick outputs exactly the last command (through the integrator with integral action,
else through the decaying offset d).
"""
from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from gmrt_common.axis_params import AxisParams
from gmrt_lqg.design_model import rigid_mode
from gmrt_lqg.discrete import DiscreteDesign, discrete_design

__all__ = ['LqgController', 'measurement_vector']


def measurement_vector(meas, k_tacho: float) -> np.ndarray:
    """y = [omega_m (rad/s), theta_c (rad), z (V)] from a sequence or from the simulator's dict
    {'tacho': V, 'encoder': rad, 'z': V}."""
    if isinstance(meas, Mapping):
        try:
            return np.array([meas['tacho'] / k_tacho, meas['encoder'], meas['z']], float)
        except KeyError as exc:
            raise KeyError(f"measurement {exc.args[0]!r} missing: the LQG controller needs 'tacho' (V), "
                           f"'encoder' (rad) and 'z' (V, the card's lag state x9)") from None
    y = np.asarray(meas, float).ravel()
    if y.size != 3:
        raise ValueError(f'expected 3 measurements [omega_m, theta_c, z], got {y.size}')
    return y


class LqgController:
    """Discrete LQG tracker with explicit state (x_prior, xi, d, last u, last reference)."""

    def __init__(self, p: AxisParams, design: DiscreteDesign | None = None):
        self.p = p
        self.design = design if design is not None else discrete_design(p)
        d = self.design
        self.T = d.T
        self.u_max = d.u_max
        self.k_tacho = p.motor.k_tacho
        self.decay = math.exp(-d.T / p.lqg.transfer_time) if p.lqg.transfer_time > 0 else 0.0
        self._k1, self._k2, self._ki = d.K1[0].copy(), d.K2[0].copy(), float(d.Ki[0, 0])
        self._gamma = d.Gamma[:, 0].copy()
        self.reset()

    # ----------------------------------------------------------------- state
    def reset(self) -> None:
        """Everything at rest and zero."""
        n = self.design.Phi.shape[0]
        self.x_prior = np.zeros(n)
        self.x_post = np.zeros(n)
        self.xi = 0.0
        self.offset = 0.0
        self.u = 0.0
        self.theta_ref_last: float | None = None
        self._dref_last = 0.0
        self._omega_ref = 0.0
        self.t_last: float | None = None
        self._pending: float | None = None

    def steady_state(self, y: np.ndarray, u: float) -> np.ndarray:
        """Design-model state of steady motion matching y = [omega_m, theta_c, z] under demand u.

        Least squares on A x = w r - B u (constant speed w along the rigid mode r) with
        x5 = theta_c, w = omega_m / (N N_s), in balanced coordinates.
        """
        m = self.design.model
        r = rigid_mode(m)
        w = y[0] / (m.N_gear * m.N_s)
        rhs = w * r - m.B[:, 0] * u
        s = np.maximum(np.abs(m.A).max(axis=1), 1.0)        # row scaling
        A = np.vstack([m.A / s[:, None], m.C / 1.0])
        b = np.concatenate([rhs / s, y])
        cs = np.maximum(np.abs(A).max(axis=0), 1e-300)       # column scaling
        x = np.linalg.lstsq(A / cs[None, :], b, rcond=None)[0] / cs
        return x

    def reset_from(self, *args) -> None:
        """Take over bumplessly.

        ``reset_from(measurement, last_command[, theta_ref[, omega_ref]])`` or the batch
        simulator's ``reset_from(t, theta_ref, meas, last_command)``. The next
        :meth:`update` returns `last_command` exactly; the difference to the LQG's own
        output then fades (integrator preset, or offset decaying over lqg.transfer_time).
        """
        if len(args) == 4 and np.ndim(args[0]) == 0 and not isinstance(args[0], Mapping):
            t, theta_ref, meas, last = args
            omega_ref = None
        else:
            meas, last, theta_ref, omega_ref = (list(args) + [None, None])[:4]
            t = None
        y = measurement_vector(meas, self.k_tacho)
        self.reset()
        # the next update's measurement step starts from the prior: put it on the steady motion
        self.x_prior = self.steady_state(y, float(last))
        self.u = float(last)
        self._pending = float(np.clip(last, -self.u_max, self.u_max))
        if theta_ref is not None:
            # the reference is taken to be moving at the given rate, or at the dish's present rate
            m = self.design.model
            rate = float(omega_ref) if omega_ref is not None else y[0] / (m.N_gear * m.N_s)
            self.theta_ref_last = float(theta_ref) - rate * self.T
            self._dref_last = rate * self.T
            self._omega_ref = rate
        self.t_last = None if t is None else float(t) - self.T

    def reference_rate(self, theta_ref: float) -> float:
        """Reference rate (rad/s) from successive references: a difference that repeats is a
        ramp (its rate is taken); one that does not is a step or a start, and the last
        rate is kept, so a position step does not kick the rate feed-forward."""
        if self.theta_ref_last is None:
            self._dref_last = 0.0
            return self._omega_ref
        dref = theta_ref - self.theta_ref_last
        if abs(dref - self._dref_last) <= 1e-9 + 1e-3 * abs(dref):
            self._omega_ref = dref / self.T
        self._dref_last = dref
        return self._omega_ref

    # ------------------------------------------------------------------ tick
    def update(self, y, theta_ref: float, omega_ref: float | None = None) -> float:
        """One tick: measurements y, reference position (rad) and rate (rad/s; default:
        :meth:`reference_rate`). Returns the DAC demand (V)."""
        d = self.design
        y = measurement_vector(y, self.k_tacho)
        if omega_ref is None:
            omega_ref = self.reference_rate(theta_ref)
        else:
            self._dref_last = 0.0 if self.theta_ref_last is None else theta_ref - self.theta_ref_last
            self._omega_ref = float(omega_ref)
        self.theta_ref_last = float(theta_ref)
        xp = self.x_prior + d.M @ (y - d.C @ self.x_prior)
        v = np.array([theta_ref, omega_ref])
        ki = self._ki
        u_lin = float(self._k1 @ xp + self._k2 @ v) + ki * self.xi
        if self._pending is not None:
            # bumpless: reproduce the last command on this tick
            gap = self._pending - u_lin
            if d.integral and ki != 0.0:
                self.xi += gap / ki
                u_lin += gap
            else:
                self.offset = gap
            self._pending = None
        u_cmd = u_lin + self.offset
        u = min(max(u_cmd, -self.u_max), self.u_max)
        if d.integral:
            e = y[1] - theta_ref
            winding = (u_cmd > self.u_max and ki * e > 0) or (u_cmd < -self.u_max and ki * e < 0)
            if not winding:
                self.xi += d.T * e
        self.x_post = xp
        self.x_prior = d.Phi @ xp + self._gamma * u
        self.offset *= self.decay
        self.u = u
        return u

    def step(self, t: float, theta_ref: float, meas) -> float:
        """The node / batch-simulator call: time (s), reference (rad), measurements
        ({'tacho', 'encoder', 'z'} or [omega_m, theta_c, z]). Checks the tick period."""
        if self.t_last is not None:
            dt = t - self.t_last
            if abs(dt - self.T) > 1e-6 * max(self.T, 1.0) + 1e-9:
                raise ValueError(f'LQG controller designed for T = {self.T:g} s (lqg.rate = {1 / self.T:g} Hz) '
                                 f'but called {dt:g} s after the last tick; run it at lqg.rate')
        self.t_last = float(t)
        return self.update(meas, theta_ref)
