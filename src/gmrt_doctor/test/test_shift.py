"""The objective's fast paths give what the slow ones give: the lattice shift against np.interp,
the chirp-z periodogram against the sums themselves, the cached mains solver against lstsq."""
import math

import numpy as np
import pytest

from gmrt_doctor import mains
from gmrt_doctor.shift import Shifted, lattice

H = 5e-4
TF = H * np.arange(1, 20001)                      # the simulator's rows: t = h, 2h, ...


@pytest.fixture
def yf():
    return np.cumsum(np.random.default_rng(1).normal(size=TF.size))


@pytest.mark.parametrize('t', [TF[3::4], np.r_[0.0, TF[3::4]], TF[0::4], TF[::1]],
                         ids=['every 4th', 'first at t=0', 'from the first row', 'every row'])
@pytest.mark.parametrize('d', [0.0, 1e-4, -3e-3, 0.0074, -0.008, 5e-4])
def test_lattice_shift_is_np_interp(yf, t, d):
    lat = lattice(t, TF)
    assert lat is not None
    sh = Shifted(lat, yf, 0.008)
    scale = float(np.max(np.abs(yf)))
    assert np.max(np.abs(sh.at(d) - np.interp(t + d, TF, yf))) <= 1e-12 * scale
    slope = np.interp(t + d, TF, np.gradient(yf, TF))
    assert np.max(np.abs(sh.slope_at(d) - slope)) <= 1e-10 * float(np.max(np.abs(slope)))


def test_off_the_grid_is_refused():
    assert lattice(TF[3::4] + 1e-5, TF) is None                     # between the rows
    assert lattice(np.r_[TF[3:40:4], TF[44::4]], TF) is None        # a sample missing
    assert lattice(TF[3::4], np.r_[TF[:100], TF[101:]]) is None     # an uneven fine grid


def test_chirp_z_periodogram_is_the_sums():
    rng = np.random.default_rng(0)
    t = 1e-3 * np.arange(1, 30001)
    r = rng.normal(size=t.size) + 0.1 * np.sin(2 * math.pi * 50.013 * t)
    f = np.arange(49.5, 50.5, 0.25 / 30.0)
    direct = np.abs(np.exp(-2j * math.pi * np.outer(f, t)) @ r) ** 2 / r.size
    assert np.allclose(mains._powers(t, r, f), direct, rtol=1e-8, atol=1e-10 * direct.max())
    line = mains.estimate(t, r)
    assert line is not None and abs(line.f - 50.013) < 2e-3


def test_cached_mains_solver_is_lstsq():
    rng = np.random.default_rng(2)
    t = 1e-3 * np.arange(1, 5001)
    m = mains.Mains(50.02, t, (1, 2, 3))
    r = rng.normal(size=t.size) + 0.3 * np.cos(2 * math.pi * 50.02 * t + 0.4)
    mask = rng.random(t.size) < 0.66
    w = rng.uniform(0.5, 2.0, t.size)
    coef, *_ = np.linalg.lstsq(m.B[mask] * w[mask, None], r[mask] * w[mask], rcond=None)
    want = r - m.B @ coef
    for _ in range(2):                       # the second call uses the kept solver
        assert np.allclose(m.remove(r, mask, w), want, rtol=0, atol=1e-10)
    w2 = w.copy()
    w2[:100] = 5.0                           # other weights (a new array): solved afresh
    coef2, *_ = np.linalg.lstsq(m.B[mask] * w2[mask, None], r[mask] * w2[mask], rcond=None)
    assert np.allclose(m.remove(r, mask, w2), r - m.B @ coef2, rtol=0, atol=1e-10)
