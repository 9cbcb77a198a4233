"""The DAC's resolution read off a recorded applied demand (gmrt_doctor.dac)."""
import numpy as np
import pytest

from gmrt_doctor.dac import MIN_EVIDENCE, read_dac

LSB12 = 10.0 / 2048


def _codes(rng, n, step):
    return np.round(rng.uniform(-300, 300, n) / step) * step * LSB12


def test_a_coarser_dac_is_read_with_its_step():
    rng = np.random.default_rng(1)
    found = read_dac(_codes(rng, 200, 16), 10.0, 12)          # every level a multiple of 16 codes: 8 bits
    assert found['dac_bits'] == 8
    assert found['lsb_V'] == pytest.approx(10.0 / 128)
    assert found['evidence_bits'] >= MIN_EVIDENCE


def test_the_configured_dac_and_a_continuous_demand_are_not_findings():
    rng = np.random.default_rng(2)
    assert read_dac(_codes(rng, 200, 1), 10.0, 12) is None     # 12-bit codes: the configured DAC
    assert read_dac(rng.normal(0.0, 1.0, 200), 10.0, 12) is None   # an LQG's volts, no DAC at all
    # a tracking loop dithering between two adjacent 12-bit codes
    assert read_dac(np.array([5, 6, 5, 5, 6] * 20) * LSB12, 10.0, 12) is None


def test_too_few_levels_are_not_evidence():
    # one level, or a level and zero (zero sits on every lattice through zero)
    assert read_dac(np.full(100, 32 * LSB12), 10.0, 12) is None
    assert read_dac(np.array([0.0, 32 * LSB12] * 50), 10.0, 12) is None
    # two non-zero levels 16 codes apart on the 8-bit lattice: 2 x 4 bits of evidence, enough
    assert read_dac(np.array([-32, -16] * 50) * LSB12, 10.0, 12)['dac_bits'] == 8


def test_a_mid_rise_dac_is_read_too():
    q = 10.0 / 2 ** 9                                            # 10 bits, levels at (k + 1/2) q
    rng = np.random.default_rng(3)
    v = (np.round(rng.uniform(-40, 40, 100)) + 0.5) * q
    assert read_dac(v, 10.0, 12)['dac_bits'] == 10
