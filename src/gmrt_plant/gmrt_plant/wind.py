"""Wind-gust torque on the dish, ROS-free (after Gawronski, "Modeling wind-gust disturbances
for the analysis of antenna pointing accuracy", IEEE Antennas Propag. Mag. 46, 2004).

Wind speed at the dish = mean speed V + gust v(t). The gust is stationary
Gaussian with the Davenport spectrum

    f S_v(f) / sigma_v^2 = (2/3) x^2 / (1 + x^2)^(4/3),    x = L f / V,  L = 1200 m

(Davenport's form with its variance 6 kappa V^2 = sigma_v^2 written through the
turbulence intensity I = sigma_v / V). The torque on the axis is quadratic in
the speed, as Gawronski takes it:

    tau_w = k (V + v) |V + v|          (N m; k in N m / (m/s)^2)

v(t) is white noise through a rational filter fitted to the Davenport shape
(4 zeros, 5 poles; within 0.41 dB of it for 1e-3 < x < 100, i.e. gust periods
from a few seconds to hours at 10 m/s), discretised exactly (Van Loan) at the
sample period, scaled to the requested intensity, started from its stationary
distribution, and driven by numpy's PCG64 generator seeded with `seed`: the
same seed gives the same gust, sample for sample.
"""
from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import scipy.linalg
import scipy.signal

from gmrt_common.kernel import njit

__all__ = ['DAVENPORT_LENGTH', 'davenport_psd', 'turbulence_intensity', 'WindRecord', 'GMRT_RECORD', 'DavenportGust',
           'WindCore']

DAVENPORT_LENGTH = 1200.0  # m

# filter in the normalised Laplace variable s_n = s L / V (zeros and poles in rad per unit x)
_ZEROS = (8.95173039e-03, 8.43346564e-02, 6.95116362e-01, 1.06048821e+02)
_POLES = (2.89730576e-02, 2.42238367e-01, 2.00333619e+00, 1.13606397e+01, 1.67037210e+02)


def turbulence_intensity(height: float, roughness: float) -> float:
    """Davenport turbulence intensity sigma_v / V = sqrt(6 kappa), kappa = 1 / (2.5 ln(z / z0))^2
    (surface drag coefficient of the terrain; height z and roughness length z0 in m)."""
    if not (math.isfinite(height) and math.isfinite(roughness) and height > roughness > 0):
        raise ValueError(f'Davenport needs height > roughness length > 0 (m), got z = {height!r}, z0 = {roughness!r}')
    kappa = 1.0 / (2.5 * math.log(height / roughness)) ** 2
    return math.sqrt(6.0 * kappa)


@dataclasses.dataclass(frozen=True)
class WindRecord:
    """A measured wind record summarised: mean and standard deviation of the speed (m/s), and the
    steady torque about the axis at that mean (N m)."""

    mean_speed: float
    std_speed: float
    steady_torque: float
    source: str = ''

    @property
    def turbulence(self) -> float:
        """Turbulence intensity sigma_v / V (1)."""
        return self.std_speed / self.mean_speed

    @property
    def torque_coefficient(self) -> float:
        """k in tau = k V |V| (N m/(m/s)^2)."""
        return self.steady_torque / self.mean_speed ** 2


#: the GMRT record of the reference file (a servo internship report: 24 h at 10 Hz; mean force 5.44 kN
#: on 1590 m^2 of dish, steady torque 49 kN m)
GMRT_RECORD = WindRecord(3.15, 1.09, 49.0e3, 'GMRT wind record, 24 h at 10 Hz (pointing-anchors.md)')


def davenport_psd(f: np.ndarray, mean_speed: float, turbulence: float,
                  length: float = DAVENPORT_LENGTH) -> np.ndarray:
    """One-sided Davenport gust spectrum S_v(f) ((m/s)^2/Hz) with variance (turbulence x mean_speed)^2."""
    f = np.asarray(f, dtype=float)
    x = length * f / mean_speed
    sigma2 = (turbulence * mean_speed) ** 2
    return sigma2 * (2.0 / 3.0) * x**2 / (f * (1.0 + x**2) ** (4.0 / 3.0))


class DavenportGust:
    """Gust speed v (m/s) sampled every `dt` seconds."""

    def __init__(self, mean_speed: float, turbulence: float, dt: float, seed: int | np.random.SeedSequence,
                 length: float = DAVENPORT_LENGTH):
        self.mean_speed = float(mean_speed)
        self.sigma = float(turbulence) * float(mean_speed)
        self.dt = float(dt)
        self.rng = np.random.Generator(np.random.PCG64(seed if isinstance(seed, np.random.SeedSequence)
                                                       else int(seed)))
        if self.sigma <= 0.0 or self.mean_speed <= 0.0:
            self.n = 0
            return
        scale = self.mean_speed / length           # s = s_n V / L
        z = -np.asarray(_ZEROS) * scale
        p = -np.asarray(_POLES) * scale
        A, B, C, D = scipy.signal.zpk2ss(z, p, 1.0)
        n = A.shape[0]
        # exact discretisation of the continuous white-noise-driven filter (Van Loan)
        M = np.zeros((2 * n, 2 * n))
        M[:n, :n] = -A * self.dt
        M[:n, n:] = B @ B.T * self.dt
        M[n:, n:] = A.T * self.dt
        E = scipy.linalg.expm(M)
        Phi = E[n:, n:].T
        Qd = Phi @ E[:n, n:]
        Qd = 0.5 * (Qd + Qd.T)
        # the pole spread (4 decades) makes the Lyapunov system look ill-conditioned to scipy, but the
        # stationary variance it gives matches the frequency-domain integral of |H|^2 to 1e-4 (test)
        with warnings.catch_warnings():
            warnings.simplefilter('ignore', scipy.linalg.LinAlgWarning)
            P = scipy.linalg.solve_discrete_lyapunov(Phi, Qd)
        var = float((C @ P @ C.T).item())
        self.Phi = Phi
        self.Lq = _psd_sqrt(Qd)
        self.C = (C / math.sqrt(var)).ravel() * self.sigma
        self.n = n
        self.x = _psd_sqrt(P) @ self.rng.standard_normal(n)    # stationary start

    def next(self) -> float:
        """The gust now (m/s); then advance one sample."""
        if self.n == 0:
            return 0.0
        v = float(self.C @ self.x)
        self.x = self.Phi @ self.x + self.Lq @ self.rng.standard_normal(self.n)
        return v

    def series(self, count: int) -> np.ndarray:
        """The next `count` gust samples (m/s) at once (compiled): the same random numbers as `count` calls
        of :meth:`next`, the same samples to rounding (1e-12)."""
        out = np.zeros(count)
        if self.n == 0:
            return out
        w = self.rng.standard_normal((count, self.n)) @ self.Lq.T
        self.x = _filter_series(self.Phi, self.C, w, self.x.copy(), out)
        return out


@njit(cache=True)
def _filter_series(Phi, C, w, x, out):
    """out[i] = C x; x <- Phi x + w[i], for every row of w; returns the final x."""
    n = x.size
    nxt = np.empty(n)
    for i in range(w.shape[0]):
        acc = 0.0
        for a in range(n):
            acc += C[a] * x[a]
        out[i] = acc
        for a in range(n):
            acc = w[i, a]
            for b in range(n):
                acc += Phi[a, b] * x[b]
            nxt[a] = acc
        x, nxt = nxt, x
    return x


def _psd_sqrt(M: np.ndarray) -> np.ndarray:
    w, V = np.linalg.eigh(0.5 * (M + M.T))
    return V * np.sqrt(np.maximum(w, 0.0))


class WindCore:
    """Wind torque samples (N m), one per `dt`: sample i holds over [i dt, (i+1) dt)."""

    def __init__(self, mean_speed: float, turbulence: float, torque_coefficient: float,
                 seed: int | np.random.SeedSequence, dt: float, length: float = DAVENPORT_LENGTH):
        for name, v in (('mean_speed', mean_speed), ('turbulence', turbulence),
                        ('torque_coefficient', torque_coefficient), ('dt', dt), ('length', length)):
            if not math.isfinite(v):
                raise ValueError(f'wind {name} must be finite, got {v!r}')
        if mean_speed < 0 or turbulence < 0 or dt <= 0 or length <= 0:
            raise ValueError('wind mean_speed and turbulence must be >= 0, dt and length > 0')
        self.mean_speed = float(mean_speed)
        self.k = float(torque_coefficient)
        self.gust = DavenportGust(mean_speed, turbulence, dt, seed, length)
        self.index = 0

    def sample(self) -> tuple[float, float]:
        """(torque N m, speed m/s) of the next sample."""
        speed = self.mean_speed + self.gust.next()
        self.index += 1
        return self.k * speed * abs(speed), speed

    def series(self, count: int) -> tuple[np.ndarray, np.ndarray]:
        """(torque N m, speed m/s) of the next `count` samples."""
        speed = self.mean_speed + self.gust.series(count)
        self.index += count
        return self.k * speed * np.abs(speed), speed
