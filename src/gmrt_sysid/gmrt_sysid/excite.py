"""Test-signal design for the velocity-loop test input: PRBS, log sweep, multisine.

Each design is a ``gmrt_position_loop.commands`` spec that the graph's
command source plays (``gmrt up SCENARIO``) and the batch simulator and the
doctor replay. Physics the design respects:

* **an offset**, reached along a ramp (``ramp_step``), keeps the motor
  turning one way: Coulomb friction and backlash then act as a constant
  torque and a closed gap instead of a nonlinearity at every reversal, and
  the linear frequency response is what the test measures (without it a
  0.5 V sweep reverses the motor and friction moves the 1.2 Hz gain by 2-3 dB).
  The analysis starts `settle` seconds after the offset is reached;
* **band**: PRBS bit time ``T_b = 0.44 / f_hi`` (the sequence's spectrum
  sinc^2 is 3 dB down at 0.44 / T_b), order so that one period 
  ``(2^n - 1) T_b`` is at least ``1 / f_lo``; a log sweep from f_lo to f_hi;
  a multisine on log-spaced harmonics of 1 / period with Schroeder phases
  (low crest factor);
* **limits**: the peak motor current and speed of the design on the linear
  model (the worst PRBS flip is a step of twice the amplitude) are checked
  against the configured current limit and speed limit; a design beyond
  them is refused with the numbers.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from gmrt_common.axis_params import AxisParams

__all__ = ['Design', 'prbs', 'sweep', 'multisine', 'peak_response', 'ExcitationError']


class ExcitationError(ValueError):
    """A design that the axis cannot take (current, speed) or that cannot meet its band."""


@dataclasses.dataclass
class Design:
    kind: str
    spec: dict                 # the test-input spec (commands.from_spec)
    duration: float            # s, the whole scenario
    analysis_start: float      # s, where the identification should start (offset settled)
    notes: list


def _offset_parts(offset: float, rise: float) -> list[dict]:
    return [{'kind': 'ramp_step', 'amplitude': float(offset), 'rise': float(rise), 't0': 0.5}] if offset else []


def prbs(amplitude: float, f_lo: float, f_hi: float, offset: float = 0.0, periods: int = 2,
         settle: float = 4.0, rise: float = 2.0) -> Design:
    """PRBS of +-`amplitude` V covering f_lo..f_hi (Hz), `periods` periods after the offset settles."""
    _check_band(f_lo, f_hi)
    tb = max(round(0.44 / f_hi, 3), 0.001)
    n = max(5, math.ceil(math.log2(1.0 / (f_lo * tb) + 1.0)))
    if n > 15:
        raise ExcitationError(f'band {f_lo:g}-{f_hi:g} Hz needs a PRBS of order {n} (max 15): narrow the band')
    t0 = (0.5 + rise + settle) if offset else 1.0
    period = ((1 << n) - 1) * tb
    spec = {'kind': 'sum', 'parts': _offset_parts(offset, rise) + [
        {'kind': 'prbs', 'amplitude': float(amplitude), 'bit_time': tb, 'order': n, 't0': t0}]}
    return Design('prbs', spec, t0 + periods * period + 1.0, t0,
                  [f'bit time {tb:g} s (-3 dB at {0.44 / tb:.3g} Hz), order {n}: period {period:.4g} s '
                   f'(resolution {1 / period:.3g} Hz), {periods} period(s)'])


def sweep(amplitude: float, f_lo: float, f_hi: float, length: float, offset: float = 0.0, settle: float = 4.0,
          rise: float = 2.0, tail: float = 4.0) -> Design:
    """Log sine sweep (eq 2.21-2.22) of `amplitude` V from f_lo to f_hi over `length` s."""
    _check_band(f_lo, f_hi)
    if not length > 0:
        raise ExcitationError(f'sweep length {length}: must be > 0 s')
    t0 = (0.5 + rise + settle) if offset else 2.0
    spec = {'kind': 'sum', 'parts': _offset_parts(offset, rise) + [
        {'kind': 'log_sweep', 'amplitude': float(amplitude), 'f0': float(f_lo), 'fT': float(f_hi),
         'T': float(length), 't0': t0}]}
    return Design('sweep', spec, t0 + length + tail, t0 - 0.5,
                  [f'log sweep {f_lo:g} -> {f_hi:g} Hz in {length:g} s; analyse with --method smoothed '
                   f'(the whole record, {tail:g} s of decay after the sweep)'])


def multisine(amplitude: float, f_lo: float, f_hi: float, period: float, lines: int = 40, offset: float = 0.0,
              periods: int = 4, settle: float = 4.0, rise: float = 2.0) -> Design:
    """Multisine of rms `amplitude` V: up to `lines` log-spaced harmonics of 1/`period` in f_lo..f_hi."""
    _check_band(f_lo, f_hi)
    df = 1.0 / period
    if f_lo < df:
        raise ExcitationError(f'f_lo {f_lo:g} Hz is below the resolution 1/period = {df:g} Hz: lengthen --period')
    k = np.unique(np.round(np.geomspace(f_lo / df, f_hi / df, lines)).astype(int))
    freqs = k * df
    m = freqs.size
    ph = [-math.pi * j * (j - 1) / m for j in range(1, m + 1)]           # Schroeder phases
    a = amplitude * math.sqrt(2.0 / m)
    t0 = (0.5 + rise + settle) if offset else 1.0
    spec = {'kind': 'sum', 'parts': _offset_parts(offset, rise) + [
        {'kind': 'multisine', 'frequencies': [float(x) for x in freqs], 'amplitudes': [a] * m,
         'phases': [float((x + math.pi) % (2 * math.pi) - math.pi) for x in ph], 't0': t0}]}
    return Design('multisine', spec, t0 + periods * period + 0.5, t0 + period,
                  [f'{m} lines from {freqs[0]:.3g} to {freqs[-1]:.3g} Hz, period {period:g} s, {periods} periods '
                   f'(analyse from the second period: the first carries the transient)'])


def _check_band(f_lo, f_hi):
    if not (math.isfinite(f_lo) and math.isfinite(f_hi) and 0 < f_lo < f_hi):
        raise ExcitationError(f'band {f_lo}-{f_hi} Hz: need 0 < f_lo < f_hi')
    if f_hi > 250.0:
        raise ExcitationError(f'f_hi {f_hi:g} Hz is above what the test input and a 500 Hz DAQ carry (250 Hz)')


def peak_response(p: AxisParams, d: Design) -> dict:
    """Peak motor current (A) and speed (rad/s) of the design, simulated on the linear model."""
    from gmrt_common.params import replace
    from gmrt_position_loop.commands import from_spec
    from gmrt_sim.batch import Scenario, Simulator
    q = replace(p, {'effects.current_saturation.enabled': False, 'effects.quantization.enabled': False,
                    'effects.coulomb_friction.enabled': False, 'effects.backlash.enabled': False})
    f = from_spec(d.spec)
    res = Simulator(q).run(Scenario(duration=d.duration, test_input=f, controller='none', record_every=0.002))
    w = res.signal('omega_m')
    after = res.t >= d.analysis_start
    return {'peak_current_A': float(np.max(np.abs(res.signal('I_a')))),
            'peak_speed_rad_s': float(np.max(np.abs(w))),
            'min_speed_rad_s': float(np.min(w[after])) if after.any() else float('nan'),
            'max_speed_rad_s': float(np.max(w[after])) if after.any() else float('nan'),
            'peak_V_cmd': float(np.max(np.abs(res.signal('V_cmd'))))}


def check_limits(p: AxisParams, d: Design, peaks: dict) -> list[str]:
    """Problems of a design against the axis's limits (empty when it is safe); notes on reversals."""
    bad = []
    i_lim = p.effects.current_saturation.I_max if p.effects.current_saturation.enabled else math.inf
    if peaks['peak_current_A'] > 0.9 * i_lim:
        bad.append(f"peak motor current {peaks['peak_current_A']:.1f} A on the linear model is above 90 % of the "
                   f"{i_lim:g} A limit: lower the amplitude or lengthen the offset's rise")
    if peaks['peak_speed_rad_s'] > 0.9 * p.limits.speed_max:
        bad.append(f"peak motor speed {peaks['peak_speed_rad_s']:.1f} rad/s is above 90 % of "
                   f"{p.limits.speed_max:g} rad/s: lower the amplitude or the offset")
    if peaks['peak_V_cmd'] > p.velocity_loop.V_cmd_max:
        bad.append(f"cmd A would reach {peaks['peak_V_cmd']:.2f} V, beyond the card's {p.velocity_loop.V_cmd_max:g} V "
                   f"rail: lower the amplitude")
    return bad
