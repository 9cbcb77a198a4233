"""Command sources: pointing references for the position loop and the seed's test
signals at the velocity-loop test input.

Every source is a small frozen object with ``__call__(t) -> value`` that also
accepts numpy arrays of times; positions in rad, test signals in volts.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

__all__ = ['SIDEREAL_RATE', 'Hold', 'Step', 'Ramp', 'VelocityStep', 'RampStep', 'LogSweep', 'Sine', 'Prbs',
           'Sum', 'Zero', 'from_spec']

#: 15 arcsec/s, the seed's tracking rate (LQTR programs), in rad/s
SIDEREAL_RATE = 15.0 / 3600.0 * math.pi / 180.0


@dataclasses.dataclass(frozen=True)
class Zero:
    """No signal."""

    def __call__(self, t):
        return np.zeros_like(np.asarray(t, dtype=float)) if np.ndim(t) else 0.0


@dataclasses.dataclass(frozen=True)
class Hold:
    """Constant position (rad)."""

    position: float = 0.0

    def __call__(self, t):
        return self.position + 0.0 * np.asarray(t, dtype=float) if np.ndim(t) else self.position


@dataclasses.dataclass(frozen=True)
class Step:
    """Position step of `amplitude` (rad) at `t0` (s) from `start` (rad)."""

    amplitude: float
    t0: float = 0.0
    start: float = 0.0

    def __call__(self, t):
        return self.start + self.amplitude * (np.asarray(t, dtype=float) >= self.t0)


@dataclasses.dataclass(frozen=True)
class Ramp:
    """Position ramp of `rate` (rad/s) starting at `t0` (s) from `start` (rad): sidereal tracking."""

    rate: float = SIDEREAL_RATE
    t0: float = 0.0
    start: float = 0.0

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        return self.start + self.rate * np.maximum(t - self.t0, 0.0)


@dataclasses.dataclass(frozen=True)
class VelocityStep:
    """Step of `amplitude` (V) at the velocity-loop test input at `t0` (s)."""

    amplitude: float
    t0: float = 0.0

    def __call__(self, t):
        return self.amplitude * (np.asarray(t, dtype=float) >= self.t0)


@dataclasses.dataclass(frozen=True)
class RampStep:
    """A step of `amplitude` (V) reached along a straight ramp of `rise` (s) from `t0` (s)."""

    amplitude: float
    rise: float
    t0: float = 0.0

    def __post_init__(self):
        if not self.rise > 0:
            raise ValueError(f'ramp_step: rise must be > 0 s, got {self.rise}')

    def __call__(self, t):
        x = (np.asarray(t, dtype=float) - self.t0) / self.rise
        return self.amplitude * np.clip(x, 0.0, 1.0)


@dataclasses.dataclass(frozen=True)
class Sum:
    """Sum of signals: a composite test (e.g. steps, a sweep and a slow sine in one run)."""

    parts: tuple

    def __call__(self, t):
        out = 0.0
        for p in self.parts:
            out = out + p(t)
        return out


@dataclasses.dataclass(frozen=True)
class LogSweep:
    """Logarithmic sine sweep of eq 2.21-2.22: f(t) = f0 beta^t, beta = (fT/f0)^(1/T).

    `amplitude` (V) from `f0` to `fT` (Hz) over `T` (s), starting at `t0`; zero
    outside [t0, t0 + T]. The phase is the integral of 2 pi f(t).
    """

    amplitude: float
    f0: float
    fT: float
    T: float
    t0: float = 0.0

    @property
    def beta(self) -> float:
        return (self.fT / self.f0) ** (1.0 / self.T)

    def frequency(self, t):
        """Instantaneous frequency (Hz) at time t."""
        return self.f0 * self.beta ** (np.asarray(t, dtype=float) - self.t0)

    def __call__(self, t):
        tau = np.asarray(t, dtype=float) - self.t0
        lb = math.log(self.beta)
        phase = 2.0 * math.pi * self.f0 * (np.exp(lb * tau) - 1.0) / lb
        return np.where((tau >= 0.0) & (tau <= self.T), self.amplitude * np.sin(phase), 0.0)


@dataclasses.dataclass(frozen=True)
class Sine:
    """Single-frequency test sine: `amplitude` (V) at `frequency` (Hz) from `t0`."""

    amplitude: float
    frequency: float
    t0: float = 0.0

    def __call__(self, t):
        tau = np.asarray(t, dtype=float) - self.t0
        return np.where(tau >= 0.0, self.amplitude * np.sin(2.0 * math.pi * self.frequency * tau), 0.0)


@dataclasses.dataclass(frozen=True)
class Prbs:
    """Pseudo-random binary sequence (maximal-length LFSR): +-`amplitude` (V), one bit per `bit_time` (s)."""

    amplitude: float
    bit_time: float
    order: int = 9
    t0: float = 0.0
    seed: int = 1

    _TAPS = {5: (5, 3), 6: (6, 5), 7: (7, 6), 8: (8, 6, 5, 4), 9: (9, 5), 10: (10, 7), 11: (11, 9),
             12: (12, 11, 10, 4), 13: (13, 12, 11, 8), 14: (14, 13, 12, 2), 15: (15, 14)}

    def bits(self) -> np.ndarray:
        """One period of the sequence as +-1 (length 2**order - 1)."""
        if self.order not in self._TAPS:
            raise ValueError(f'Prbs.order must be one of {sorted(self._TAPS)}, got {self.order}')
        taps = self._TAPS[self.order]
        n = self.order
        mask = (1 << n) - 1
        state = (self.seed % mask) or 1
        out = np.empty(mask)
        for i in range(mask):
            # Fibonacci LFSR: feedback = XOR of the tapped bits (bit 1 = least significant)
            bit = 0
            for tap in taps:
                bit ^= (state >> (tap - 1)) & 1
            out[i] = 1.0 if (state >> (n - 1)) & 1 else -1.0
            state = ((state << 1) | bit) & mask
        return out

    def __call__(self, t):
        seq = self.bits()
        tau = np.asarray(t, dtype=float) - self.t0
        k = np.floor(np.maximum(tau, 0.0) / self.bit_time).astype(int) % seq.size
        return np.where(tau >= 0.0, self.amplitude * seq[k], 0.0)


@dataclasses.dataclass(frozen=True)
class Multisine:
    """Sum of sines from `t0`: amplitudes (V) at frequencies (Hz) with phases (rad), periodic when every
    frequency is a multiple of 1/period (a designed multisine, ``gmrt excite multisine``)."""

    frequencies: tuple
    amplitudes: tuple
    phases: tuple
    t0: float = 0.0

    def __post_init__(self):
        for name in ('frequencies', 'amplitudes', 'phases'):
            v = tuple(float(x) for x in getattr(self, name))
            if not all(math.isfinite(x) for x in v):
                raise ValueError(f'Multisine.{name} must be finite numbers')
            object.__setattr__(self, name, v)
        if not (len(self.frequencies) == len(self.amplitudes) == len(self.phases)) or not self.frequencies:
            raise ValueError('Multisine needs equally long, non-empty frequencies, amplitudes and phases')

    def __call__(self, t):
        tau = np.asarray(t, dtype=float) - self.t0
        out = np.zeros_like(tau)
        for f, a, ph in zip(self.frequencies, self.amplitudes, self.phases):
            out = out + a * np.sin(2.0 * math.pi * f * tau + ph)
        out = np.where(tau >= 0.0, out, 0.0)
        return out if out.ndim else float(out)


#: fields that must be > 0 (frequencies, durations)
_POSITIVE = {'f0', 'fT', 'T', 'bit_time', 'rise'}

_KINDS = {'zero': Zero, 'hold': Hold, 'step': Step, 'ramp': Ramp, 'velocity_step': VelocityStep,
          'ramp_step': RampStep, 'log_sweep': LogSweep, 'sine': Sine, 'prbs': Prbs,
          'multisine': Multisine}


def from_spec(spec: dict | None):
    """Build a source from a mapping like ``{'kind': 'log_sweep', 'amplitude': 1.0, ...}``.

    ``{'kind': 'sum', 'parts': [spec, ...]}`` adds sources (a composite test).
    """
    if spec is None:
        return Zero()
    if not isinstance(spec, dict):
        raise ValueError(f'a command spec must be a mapping, got {type(spec).__name__}')
    spec = dict(spec)
    kind = spec.pop('kind', None)
    if kind == 'sum':
        parts = spec.pop('parts', None)
        if spec:
            raise ValueError(f"command 'sum': unknown field(s) {', '.join(sorted(spec))}; allowed: parts")
        if not isinstance(parts, (list, tuple)) or not parts:
            raise ValueError("command 'sum' needs a non-empty list 'parts'")
        return Sum(tuple(from_spec(p) for p in parts))
    if kind not in _KINDS:
        import difflib
        near = difflib.get_close_matches(str(kind), list(_KINDS) + ['sum'], n=1)
        raise ValueError(f"command kind {kind!r} is not one of {', '.join(list(_KINDS) + ['sum'])}"
                         + (f"; did you mean '{near[0]}'?" if near else ''))
    cls = _KINDS[kind]
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = set(spec) - set(fields)
    if unknown:
        import difflib
        hints = [f"'{k}'" + (f" (did you mean '{m[0]}'?)" if (m := difflib.get_close_matches(str(k), fields, n=1))
                             else '') for k in sorted(unknown, key=str)]
        raise ValueError(f"command {kind!r}: unknown field(s) {', '.join(hints)}; allowed: {', '.join(sorted(fields))}")
    for name, v in spec.items():
        want = fields[name].type
        if want in ('float', float) and (isinstance(v, bool) or not isinstance(v, (int, float))):
            raise ValueError(f'command {kind!r}: field {name} must be a number, got {v!r}')
        if want in ('int', int) and (isinstance(v, bool) or not isinstance(v, int)):
            raise ValueError(f'command {kind!r}: field {name} must be an integer, got {v!r}')
    try:
        obj = cls(**spec)
    except (TypeError, ValueError) as exc:
        raise ValueError(f'command {kind!r}: {exc}') from None
    for f in dataclasses.fields(cls):
        v = getattr(obj, f.name)
        if isinstance(v, float) and not math.isfinite(v):
            raise ValueError(f'command {kind!r}: field {f.name} is not finite ({v})')
        if f.name in _POSITIVE and not v > 0:
            raise ValueError(f'command {kind!r}: field {f.name} must be positive, got {v!r}')
        if f.name == 'frequency' and v < 0:
            raise ValueError(f'command {kind!r}: field frequency must be >= 0 Hz, got {v!r}')
    if isinstance(obj, Prbs) and obj.order not in Prbs._TAPS:
        raise ValueError(f"command 'prbs': field order must be one of {sorted(Prbs._TAPS)}, got {obj.order}")
    return obj
