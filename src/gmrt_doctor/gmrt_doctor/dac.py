"""The DAC's resolution, read off the recorded applied demand.

A position-loop recording that carries the servo computer's applied demand
(``drive/applied_demand``, volts after the DAC) is replayed from that demand,
so a coarser DAC than configured changes nothing the replay can fit: the
model is driven by the coarse values themselves. The values say it
directly: a b-bit DAC over +-dac_range can only output multiples of its
step q_b = dac_range / 2**(b-1) (from zero, or from half a step for a
mid-rise converter). The coarsest lattice that holds every distinct level
is the DAC's resolution, when the levels are evidence enough: n distinct
levels of a DAC of the configured B bits would all sit on the b-bit lattice
through zero by chance with probability 2**(-(B - b) n) (zero itself not
counted: it is on every such lattice), on the mid-rise one
with 2**(-(B - b) (n - 1)) (one level fixes its offset), so at least
MIN_EVIDENCE bits of it are asked for.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ['read_dac', 'MIN_EVIDENCE', 'TOLERANCE']

#: bits of evidence asked for: the chance that a configured DAC's levels fit the coarse lattice is <= 2**-8
MIN_EVIDENCE = 8.0
#: how far from the lattice a level may sit, as a share of the coarse step (float32 recordings: ~1e-4)
TOLERANCE = 1e-3
#: the coarsest DAC tested (bits)
MIN_BITS = 4


def _on_lattice(levels: np.ndarray, q: float, offset: float) -> bool:
    """Every level `offset` + a whole number of steps q (offset 0: from zero; 0.5: a mid-rise DAC)."""
    r = levels / q - offset
    return bool(np.all(np.abs(r - np.round(r)) < TOLERANCE))


def read_dac(demand: np.ndarray | None, dac_range: float, configured_bits: int) -> dict | None:
    """{'dac_bits', 'configured_bits', 'lsb_V', 'levels', 'evidence_bits'} when the recorded demand (V)
    shows a DAC coarser than `configured_bits`, else None (finer, the configured one, or too few levels to
    tell)."""
    if demand is None or configured_bits <= MIN_BITS:
        return None
    d = np.asarray(demand, dtype=float)
    d = d[np.isfinite(d)]
    if d.size < 2:
        return None
    levels = np.unique(np.round(d, 12))
    n = levels.size
    if n < 2:
        return None
    for b in range(MIN_BITS, configured_bits):
        q = dac_range / 2.0 ** (b - 1)
        if _on_lattice(levels, q, 0.0):
            # every level pinned but zero, which sits on every lattice through zero
            evidence = (configured_bits - b) * int(np.count_nonzero(np.abs(levels) > 1e-12))
        elif _on_lattice(levels, q, 0.5):
            evidence = (configured_bits - b) * (n - 1)     # a mid-rise lattice: one level fixes the offset
        else:
            continue
        if evidence < MIN_EVIDENCE:
            return None
        return {'dac_bits': b, 'configured_bits': int(configured_bits), 'lsb_V': float(q), 'levels': int(n),
                'evidence_bits': float(evidence)}
    return None


def describe(found: dict) -> str:
    """One line for the user."""
    return (f"the recorded applied demand takes {found['levels']} distinct levels, every one a whole number of "
            f"{1000 * found['lsb_V']:.4g} mV steps: a DAC of {found['dac_bits']} bits, not the configured "
            f"{found['configured_bits']} (a configured DAC would do that by chance with probability "
            f"<= 2^-{found['evidence_bits']:.0f})")


def _check() -> None:          # pragma: no cover - a quick self-check when run as a script
    rng = np.random.default_rng(0)
    v = np.round(rng.uniform(-1, 1, 50) * 2048 / 16) * 16 * 10.0 / 2048
    assert read_dac(v, 10.0, 12)['dac_bits'] == 8
    assert read_dac(np.round(rng.uniform(-1, 1, 50) * 2048) * 10.0 / 2048, 10.0, 12) is None
    assert math.isfinite(read_dac(v, 10.0, 12)['lsb_V'])


if __name__ == '__main__':      # pragma: no cover
    _check()
