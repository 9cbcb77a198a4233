"""G2, DAC, encoder and command sources."""
import math

import numpy as np
import pytest
import scipy.signal

from gmrt_position_loop.commands import LogSweep, Prbs, Ramp, SIDEREAL_RATE, Step, from_spec
from gmrt_position_loop.compensator import G2, g2_coefficients
from gmrt_position_loop.position_loop import PositionLoop
from gmrt_common.quantizers import dac, encoder, encoder_lsb


def test_g2_is_the_bilinear_transform_of_eq_2_13(azimuth):
    c = g2_coefficients(azimuth.position_loop)
    # eq 2.13 by hand: G2 = 0.12 (1 + 4.2 s) / (s (1 + 0.4 s)), s = 20 (z - 1)/(z + 1)
    b, a = scipy.signal.bilinear([0.12 * 4.2, 0.12], [0.4, 1.0, 0.0], fs=10.0)
    np.testing.assert_allclose(c.b, b / a[0], rtol=1e-12)
    np.testing.assert_allclose(c.a, a / a[0], rtol=1e-12)
    g = G2(azimuth.position_loop)
    e = np.sin(np.arange(50) * 0.3)
    np.testing.assert_allclose([g.step(x) for x in e], scipy.signal.lfilter(b, a, e), rtol=1e-12, atol=1e-12)


def test_g2_reset_is_bumpless(azimuth):
    g = G2(azimuth.position_loop)
    g.reset(output=123.0, error=0.7)
    assert g.step(0.7) == pytest.approx(123.0, abs=1e-12)


def test_dac_counts_clamp_and_round():
    assert dac(2048.0, 12, 10.0) == pytest.approx(10.0 * 2047 / 2048)   # clamped to the top code
    assert dac(-5000.0, 12, 10.0) == -10.0
    assert dac(0.4, 12, 10.0) == 0.0 and dac(0.6, 12, 10.0) == pytest.approx(10 / 2048)
    assert dac(0.4, 12, 10.0, quantize=False) == pytest.approx(0.4 * 10 / 2048)


def test_encoder_truncates_to_17_bit_counts():
    lsb = encoder_lsb(17)
    assert lsb * 180 / math.pi * 3600 == pytest.approx(9.8877, abs=1e-4)
    assert encoder(2.5 * lsb, 17) == pytest.approx(2 * lsb)
    assert encoder(-0.5 * lsb, 17) == pytest.approx(-lsb)


def test_position_loop_outputs_dac_volts(azimuth):
    pl = PositionLoop(azimuth)
    v = pl.step(0.0, math.radians(1.0), {'encoder': 0.0})
    # first sample: b0 * 1024 counts -> volts
    assert v == pytest.approx(round(g2_coefficients(azimuth.position_loop).b[0] * 1024) * 10 / 2048)


def test_log_sweep_follows_eq_2_21():
    sw = LogSweep(amplitude=1.0, f0=0.2, fT=5.0, T=100.0)
    assert sw.beta == pytest.approx((5.0 / 0.2) ** 0.01)
    assert sw.frequency(100.0) == pytest.approx(5.0)
    t = np.arange(0, 100, 1e-3)
    y = sw(t)
    # zero crossings spacing near t = 50 s matches half a period of f(50)
    zc = t[1:][np.diff(np.sign(y)) != 0]
    near = zc[(zc > 49) & (zc < 51)]
    assert np.median(np.diff(near)) == pytest.approx(0.5 / sw.frequency(50.0), rel=0.02)


def test_prbs_is_maximal_length():
    seq = Prbs(amplitude=1.0, bit_time=0.01, order=7).bits()
    assert seq.size == 127 and abs(seq.sum()) == 1
    # autocorrelation of a maximal-length sequence is -1 off the peak
    c = [np.dot(seq, np.roll(seq, k)) for k in range(1, 127)]
    assert set(np.round(c).astype(int)) == {-1}


def test_commands_and_bad_specs():
    assert Ramp()(10.0) == pytest.approx(10 * SIDEREAL_RATE)
    assert Step(1.0, t0=2.0)(np.array([1.0, 2.0]))[1] == 1.0
    assert isinstance(from_spec({'kind': 'sine', 'amplitude': 1.0, 'frequency': 0.5}), object)
    with pytest.raises(ValueError, match="unknown field.*amplitud"):
        from_spec({'kind': 'sine', 'amplitud': 1.0, 'frequency': 0.5})
    with pytest.raises(ValueError, match='not one of'):
        from_spec({'kind': 'triangle'})
    with pytest.raises(ValueError, match='not finite'):
        from_spec({'kind': 'step', 'amplitude': float('nan')})
