"""One recorded test, in memory: what drove the axis and what was measured.

Time is in seconds from the start of the test (the instant the simulator
calls t = 0). Two time bases, as on the hardware:

* analog samples at ``t`` (uniform, the DAQ rate): the measured outputs
  ``V_tacho`` (V, tacho A), ``I_a`` (A, motor current), ``V_cmd`` (V, cmd A:
  the counter-torque card's current command), and, for velocity-loop tests,
  ``test_input`` (V at the card's test input) sampled at the same instants;
* servo-computer ticks at ``t_tick`` (T = 0.1 s): ``theta_ref`` (rad, the
  position reference), ``encoder`` (rad, the absolute encoder reading) and
  ``demand`` (V, the DAC output).

:meth:`Recording.validate` refuses a recording that cannot be diagnosed, with
a message that says what is wrong and where: a signal the test kind needs is
missing, time runs backwards, a gap in the samples, a NaN.
"""
from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

__all__ = ['RecordingError', 'Recording', 'VELOCITY_TESTS', 'POSITION_TESTS', 'TEST_KINDS',
           'ANALOG', 'TICK_SIGNALS', 'UNITS']


class RecordingError(ValueError):
    """A recording cannot be diagnosed; the message names the problem and where it is."""


#: velocity-loop tests: the test input drives the card, the position loop is off (DAC at 0)
VELOCITY_TESTS = {
    'motor_velocity_step': 'motor-only velocity step (seed section 2.2)',
    'velocity_step': 'antenna velocity step (seed section 2.3.2)',
    'log_sweep': 'log sine sweep at the velocity-loop test input (eq 2.21-2.22)',
    'sine': 'single-sine frequency test(s) at the velocity-loop test input (Appendix A FFT program)',
    'prbs': 'pseudo-random binary sequence at the velocity-loop test input (seed chapter 4)',
    'composite': 'composite velocity-loop test (steps, sweep, slow sine: see docs/doctor.md)',
}
#: position-loop tests: the servo computer closes the 10 Hz loop on theta_ref
POSITION_TESTS = {
    'position_step': 'position-loop step response (seed Fig 2.29)',
    'position_ramp': 'position-loop ramp (tracking) response (seed Fig 2.30)',
}
TEST_KINDS = {**VELOCITY_TESTS, **POSITION_TESTS}

#: measured analog outputs (at t) and their units
ANALOG = ('V_tacho', 'I_a', 'V_cmd')
#: servo-computer signals (at t_tick)
TICK_SIGNALS = ('theta_ref', 'encoder', 'demand')
UNITS = {'V_tacho': 'V', 'I_a': 'A', 'V_cmd': 'V', 'test_input': 'V', 'theta_ref': 'rad',
         'encoder': 'rad', 'demand': 'V', 'wind': 'N m'}


@dataclasses.dataclass
class Recording:
    """A recorded test. Arrays are float64; absent signals are None (or missing from `analog`)."""

    kind: str
    t: np.ndarray | None = None                        # s, analog sample times
    analog: dict[str, np.ndarray] = dataclasses.field(default_factory=dict)
    test_input: np.ndarray | None = None               # V at t (or at t_input)
    #: per-signal time bases where a signal was sampled at another rate than `t`
    #: (a bag of the node graph: the drive state at 100 Hz, the measurement at 500 Hz)
    analog_t: dict[str, np.ndarray] = dataclasses.field(default_factory=dict)
    t_input: np.ndarray | None = None                  # s, test-input sample times (default: t)
    t_tick: np.ndarray | None = None                   # s
    theta_ref: np.ndarray | None = None                # rad at t_tick
    encoder: np.ndarray | None = None                  # rad at t_tick
    demand: np.ndarray | None = None                   # V at t_tick
    #: wind torque on the dish (N m), each sample held from its time in t_wind (a recorded input)
    wind: np.ndarray | None = None
    t_wind: np.ndarray | None = None
    #: free-form facts about the test, never the model's parameters: 'test_input_spec'
    #: / 'reference_spec' (the function generator's or the command's settings, a
    #: gmrt_position_loop.commands spec), 'initial' ('rest' / 'tracking'), 'source',
    #: 'topics' (signal -> topic name, for messages)
    meta: dict[str, Any] = dataclasses.field(default_factory=dict)

    # ------------------------------------------------------------ properties
    @property
    def loop(self) -> str:
        """'velocity' (test input drives the card) or 'position' (the 10 Hz loop is closed)."""
        return 'position' if self.kind in POSITION_TESTS else 'velocity'

    @property
    def dt(self) -> float:
        return float(np.median(np.diff(self.t)))

    def times(self, name: str) -> np.ndarray:
        """Sample times of a measured signal (or 'test_input')."""
        if name in ('encoder', 'demand', 'theta_ref'):
            return self.t_tick
        if name == 'test_input':
            return self.t if self.t_input is None else self.t_input
        return self.analog_t.get(name, self.t)

    @property
    def duration(self) -> float:
        ends = [a[-1] for a in (self.t, self.t_tick, *self.analog_t.values()) if a is not None and len(a)]
        return float(max(ends)) if ends else 0.0

    def measured(self) -> dict[str, np.ndarray]:
        """Every measured output by name: analog signals, and encoder / demand at ticks."""
        out = {k: v for k, v in self.analog.items() if v is not None}
        if self.encoder is not None:
            out['encoder'] = self.encoder
        if self.demand is not None and self.loop == 'position' and not self.meta.get('demand_replay'):
            out['demand'] = self.demand
        return out

    def _where(self, name: str) -> str:
        topic = self.meta.get('topics', {}).get(name)
        return f'{name} (topic {topic})' if topic else name

    # ------------------------------------------------------------ validation
    def validate(self) -> 'Recording':
        """Check that the recording can be diagnosed; raise RecordingError listing every problem."""
        problems: list[str] = []
        if self.kind not in TEST_KINDS:
            raise RecordingError(f"unknown test kind {self.kind!r}; expected one of {', '.join(TEST_KINDS)}")
        need = (['test_input', 'V_tacho'] if self.loop == 'velocity' else ['theta_ref', 'encoder'])
        have = set(k for k, v in self.analog.items() if v is not None)
        for name in ('test_input', 'theta_ref', 'encoder', 'demand'):
            if getattr(self, name) is not None:
                have.add(name)
        missing = [n for n in need if n not in have]
        if missing:
            problems.append(f"a {self.kind} test ({TEST_KINDS[self.kind]}) needs "
                            f"{' and '.join(self._where(n) for n in need)}; missing: "
                            f"{', '.join(self._where(n) for n in missing)}")
        if have & (set(ANALOG) | {'test_input'}):
            bases: dict[int, tuple[str, np.ndarray]] = {}
            series = dict(self.analog)
            if self.test_input is not None:
                series['test_input'] = self.test_input
            for name, x in series.items():
                if x is None:
                    continue
                tb = self.times(name)
                key = id(tb)
                if key not in bases:
                    bases[key] = (name, tb)
                    what = 'analog samples' if tb is self.t else f'{self._where(name)} samples'
                    problems += self._check_time(what, tb, None)
                problems += self._check_series(name, x, tb, None if tb is None else len(tb))
        if have & {'theta_ref', 'encoder', 'demand'}:
            problems += self._check_time('servo-computer ticks', self.t_tick, None, min_samples=5)
            n = None if self.t_tick is None else len(self.t_tick)
            for name in ('theta_ref', 'encoder', 'demand'):
                x = getattr(self, name)
                if x is not None:
                    problems += self._check_series(name, x, self.t_tick, n)
        if self.wind is not None:
            problems += self._check_time('wind samples', self.t_wind, None, min_samples=2)
            problems += self._check_series('wind', self.wind, self.t_wind,
                                           None if self.t_wind is None else len(self.t_wind))
        if problems:
            raise RecordingError('recording cannot be diagnosed:\n  ' + '\n  '.join(problems))
        return self

    def _check_time(self, what: str, t, topic, min_samples: int = 50) -> list[str]:
        if t is None:
            return [f'{what}: no time stamps']
        t = np.asarray(t, dtype=float)
        if t.ndim != 1 or t.size < min_samples:
            return [f'{what}: {t.size} samples; at least {min_samples} are needed']
        bad = ~np.isfinite(t)
        if bad.any():
            i = int(np.argmax(bad))
            return [f'{what}: time stamp {i} is {t[i]} (not finite)']
        d = np.diff(t)
        out = []
        back = np.nonzero(d <= 0)[0]
        if back.size:
            i = int(back[0])
            out.append(f'{what}: time runs backwards (or repeats) at sample {i + 1}: '
                       f't = {t[i]:.6g} s then {t[i + 1]:.6g} s' +
                       (f' ({back.size} places)' if back.size > 1 else ''))
        pos = d[d > 0]
        if pos.size:
            step = float(np.median(pos))
            gaps = np.nonzero(d > 1.5 * step)[0]
            if gaps.size:
                i = int(gaps[0])
                out.append(f'{what}: gap of {d[i]:.6g} s (sample period {step:.6g} s) between '
                           f't = {t[i]:.6g} s and {t[i + 1]:.6g} s' +
                           (f'; {gaps.size} gaps in all' if gaps.size > 1 else ''))
            jitter = np.nonzero(np.abs(d - step) > 0.01 * step + 1e-9)[0]
            jitter = np.setdiff1d(jitter, gaps)
            if jitter.size and not back.size:
                i = int(jitter[0])
                out.append(f'{what}: sample period not uniform near t = {t[i]:.6g} s '
                           f'({d[i]:.6g} s instead of {step:.6g} s)')
        return out

    def _check_series(self, name: str, x, t, n) -> list[str]:
        x = np.asarray(x, dtype=float)
        if x.ndim != 1:
            return [f'{self._where(name)}: expected a 1-D series, got shape {x.shape}']
        if n is not None and x.size != n:
            return [f'{self._where(name)}: {x.size} samples but {n} time stamps']
        bad = ~np.isfinite(x)
        if bad.any():
            i = int(np.argmax(bad))
            when = f' at t = {float(t[i]):.6g} s' if t is not None and i < len(t) else ''
            return [f'{self._where(name)}: {int(bad.sum())} NaN/inf value(s), the first at sample {i}{when}']
        return []
