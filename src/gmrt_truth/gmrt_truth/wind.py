"""Wind torque on the dish: Davenport gusts by the spectral-representation method.

Gust speed v(t) = sum_k sqrt(2 S(f_k) df_k) cos(2 pi f_k t + phi_k) over log-spaced
frequencies (1e-3 to 5 Hz, jittered within their bins, random phases), with the
Davenport spectrum f S(f) / sigma^2 = (2/3) x^2 / (1 + x^2)^(4/3), x = 1200 f / V,
sigma = I V. Torque on the dish: k_w (V + v) |V + v| (N m). This is a different
construction from the project's (a rational filter driven by white noise): same
physics, other numerics.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ['Gusts']


class Gusts:
    """Wind torque tau(t) (N m) for mean speed V (m/s), turbulence I, coefficient k_w (N m/(m/s)^2)."""

    def __init__(self, mean_speed: float, turbulence: float, k_w: float, seed: int, n: int = 600):
        rng = np.random.default_rng(seed)
        edges = np.logspace(-3, math.log10(5.0), n + 1)
        f = edges[:-1] * (edges[1:] / edges[:-1]) ** rng.random(n)
        df = np.diff(edges)
        sigma = turbulence * mean_speed
        x = 1200.0 * f / mean_speed
        S = sigma ** 2 * (2.0 / 3.0) * x ** 2 / (1.0 + x ** 2) ** (4.0 / 3.0) / f
        self.amp = np.sqrt(2.0 * S * df)
        self.w = 2.0 * math.pi * f
        self.phi = rng.uniform(0.0, 2.0 * math.pi, n)
        self.V = float(mean_speed)
        self.k = float(k_w)

    def speed(self, t) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.full(t.shape, self.V)
        for i in range(0, self.w.size, 100):       # in blocks: memory stays small for long runs
            out += np.cos(np.multiply.outer(t, self.w[i:i + 100]) + self.phi[i:i + 100]) @ self.amp[i:i + 100]
        return out

    def __call__(self, t) -> np.ndarray:
        v = self.speed(t)
        return self.k * v * np.abs(v)

    def interpolated(self, duration: float, dt: float = 2e-3):
        """The torque tabulated every dt (s) over [0, duration] and interpolated linearly (for the
        integrator's stage times; the gusts have no content above 5 Hz)."""
        tg = np.arange(0.0, duration + 2 * dt, dt)
        tau = self(tg)
        return lambda t: np.interp(np.asarray(t, dtype=float), tg, tau)
