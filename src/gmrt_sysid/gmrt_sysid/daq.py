"""Measured DAQ text files (tab-, comma-, semicolon- or space-delimited) -> a :class:`Recording`.

The seed's Appendix A program reads NI SignalExpress exports: tab-delimited
text, a few header lines, one column per channel. A file is read whole, every
problem is collected with its line and column, and nothing is written unless
every check passes.

The column map (``--map``) is ``SIGNAL=COLUMN[:UNIT][*SCALE][+OFFSET]``, comma
separated. COLUMN is the 1-based column number (as the seed's program asks for
it) or a header label. The value is ``raw x unit factor x SCALE + OFFSET`` in the
signal's own unit (V, A, rad, N m, s). A raw unit of another dimension than the
signal's (a current-shunt channel read in volts) needs SCALE in signal units
per raw unit: ``I_a=4:V*20`` is 20 A/V. Examples::

    time=1,test_input=2,V_tacho=3*-1,I_a=4:V*20,V_cmd=5
    test_input=2,V_tacho=3:mV                     (with --rate 500)

Timing quirks of real cards:

* channel skew (``--skew S``): a multiplexed card converts the channels of
  one scan one after the other, S seconds apart, in the order of the file's
  columns (the time column excluded);
* per-channel delay (``--delay SIGNAL=S,...``): an anti-alias filter or
  isolation amplifier delays that channel by S seconds.

Each channel is put back on the scan's time base by linear interpolation at
its true sample instants; the scans at either end that would need
extrapolation are dropped (and said so). Servo-computer signals (encoder,
theta_ref, demand) recorded at the DAQ rate are read at the 10 Hz ticks.
"""
from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np

from gmrt_doctor.recording import TEST_KINDS, Recording, RecordingError

__all__ = ['DaqError', 'ColumnMap', 'DaqTable', 'parse_map', 'parse_delays', 'read_table', 'to_recording',
           'read_daq', 'SIGNALS']


class DaqError(ValueError):
    """A DAQ file or its column map cannot be read; the message names the file, line and column."""


#: signal -> (its unit, its dimension, what it is)
SIGNALS = {
    'time': ('s', 'time', 'sample time'),
    'test_input': ('V', 'voltage', 'velocity-loop test input'),
    'V_tacho': ('V', 'voltage', 'tacho A'),
    'I_a': ('A', 'current', 'motor current (both motors)'),
    'V_cmd': ('V', 'voltage', 'cmd A, the current command'),
    'encoder': ('rad', 'angle', 'absolute-encoder reading (read at the servo ticks)'),
    'theta_ref': ('rad', 'angle', 'position reference (read at the servo ticks)'),
    'demand': ('V', 'voltage', 'DAC output (read at the servo ticks)'),
    'wind': ('N m', 'torque', 'wind torque on the dish'),
}
TICK = ('encoder', 'theta_ref', 'demand')
#: raw unit -> (dimension, factor to the dimension's SI unit)
UNITS = {
    's': ('time', 1.0), 'ms': ('time', 1e-3), 'us': ('time', 1e-6),
    'V': ('voltage', 1.0), 'mV': ('voltage', 1e-3),
    'A': ('current', 1.0), 'mA': ('current', 1e-3),
    'rad': ('angle', 1.0), 'mrad': ('angle', 1e-3), 'deg': ('angle', math.pi / 180.0),
    'arcsec': ('angle', math.pi / 180.0 / 3600.0),
    'Nm': ('torque', 1.0), 'kNm': ('torque', 1e3),
}


@dataclasses.dataclass(frozen=True)
class ColumnMap:
    """One entry of the map: a signal read from a column."""

    signal: str
    column: int               # 0-based
    unit: str
    scale: float = 1.0
    offset: float = 0.0
    label: str = ''           # how the user named the column

    def convert(self, raw: np.ndarray) -> np.ndarray:
        return raw * UNITS[self.unit][1] * self.scale + self.offset


_ENTRY = re.compile(r'^\s*(?P<sig>[A-Za-z_]\w*)\s*=\s*(?P<col>[^:*+]+?)\s*(?::\s*(?P<unit>[A-Za-z]+))?\s*'
                    r'(?:\*\s*(?P<scale>[-+]?[0-9.eE+-]+))?\s*(?:\+\s*(?P<off>[-+]?[0-9.eE+-]+))?\s*$')


def parse_map(text: str, header: list[str] | None = None) -> list[ColumnMap]:
    """Parse ``--map``; columns by 1-based number or by header label."""
    if not text or not text.strip():
        raise DaqError('--map is empty; give SIGNAL=COLUMN entries, e.g. time=1,test_input=2,V_tacho=3')
    out: list[ColumnMap] = []
    for part in [p for p in text.split(',') if p.strip()]:
        m = _ENTRY.match(part)
        if not m:
            raise DaqError(f'--map entry {part.strip()!r} is not SIGNAL=COLUMN[:UNIT][*SCALE][+OFFSET] '
                           f'(e.g. V_tacho=3, I_a=4:V*20)')
        sig, col = m['sig'], m['col'].strip()
        if sig not in SIGNALS:
            raise DaqError(f"--map entry {part.strip()!r}: unknown signal {sig!r}; signals: {', '.join(SIGNALS)}")
        if any(c.signal == sig for c in out):
            raise DaqError(f'--map names {sig} twice')
        if col.isdigit():
            idx = int(col) - 1
            if idx < 0:
                raise DaqError(f'--map entry {part.strip()!r}: columns are numbered from 1')
        else:
            names = [h.strip().lower() for h in (header or [])]
            if col.lower() not in names:
                have = ', '.join(repr(h) for h in (header or [])) or 'none (the file has no header line)'
                raise DaqError(f'--map entry {part.strip()!r}: no column labelled {col!r}; labels: {have}')
            idx = names.index(col.lower())
        unit = m['unit'] or SIGNALS[sig][0].replace(' ', '')
        if unit not in UNITS:
            raise DaqError(f"--map entry {part.strip()!r}: unknown unit {unit!r}; units: {', '.join(UNITS)}")
        try:
            scale = float(m['scale']) if m['scale'] else 1.0
            off = float(m['off']) if m['off'] else 0.0
        except ValueError:
            raise DaqError(f'--map entry {part.strip()!r}: scale or offset is not a number') from None
        if not (math.isfinite(scale) and math.isfinite(off)) or scale == 0.0:
            raise DaqError(f'--map entry {part.strip()!r}: scale must be finite and non-zero, offset finite')
        if UNITS[unit][0] != SIGNALS[sig][1] and not m['scale']:
            raise DaqError(f"--map entry {part.strip()!r}: {sig} is a {SIGNALS[sig][1]} ({SIGNALS[sig][0]}) but "
                           f"the column is in {unit}; give the factor, e.g. {sig}={col}:{unit}*20 "
                           f"({SIGNALS[sig][0]} per {unit})")
        out.append(ColumnMap(sig, idx, unit, scale, off, col))
    return out


def parse_delays(text: str | None) -> dict[str, float]:
    """``--delay V_tacho=0.002,I_a=0.001`` -> {signal: seconds}."""
    out: dict[str, float] = {}
    for part in [p for p in (text or '').split(',') if p.strip()]:
        name, _, val = part.partition('=')
        name = name.strip()
        if name not in SIGNALS or name == 'time':
            raise DaqError(f"--delay entry {part.strip()!r}: unknown signal {name!r}; "
                           f"signals: {', '.join(s for s in SIGNALS if s != 'time')}")
        try:
            d = float(val)
        except ValueError:
            raise DaqError(f'--delay entry {part.strip()!r} is not SIGNAL=SECONDS') from None
        if not math.isfinite(d) or abs(d) > 1.0:
            raise DaqError(f'--delay entry {part.strip()!r}: the delay must be finite and within 1 s')
        out[name] = d
    return out


# ------------------------------------------------------------------ the text table
@dataclasses.dataclass
class DaqTable:
    """The numeric body of a DAQ file: rows x columns, with the file line of every row."""

    path: str
    data: np.ndarray                 # float64, rows x columns
    lines: np.ndarray                # 1-based file line of each row
    header: list[str]                # labels of the last header line ([] when none)
    delimiter: str
    decimal_comma: bool
    n_header: int                    # lines before the first data row

    @property
    def n_columns(self) -> int:
        return self.data.shape[1]


_NUM = re.compile(r'^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$')
_NUM_COMMA = re.compile(r'^[-+]?(\d+,?\d*|,\d+)([eE][-+]?\d+)?$')
DELIMS = {'tab': '\t', 'comma': ',', 'semicolon': ';', 'space': None}


def _split(line: str, delim: str | None) -> list[str]:
    if delim is None:
        return line.split()
    fields = [f.strip() for f in line.split(delim)]
    while fields and fields[-1] == '':        # a trailing delimiter (SignalExpress writes one)
        fields.pop()
    return fields


def _guess_delimiter(lines: list[str]) -> str | None:
    sample = [ln for ln in lines if ln.strip() and not ln.lstrip().startswith('#')][-20:]
    for d in ('\t', ';', ','):
        if sample and all(d in ln for ln in sample):
            return d
    return None


def read_table(path: str | Path, delimiter: str = 'auto', header: int | None = None) -> DaqTable:
    """Read the numeric body of a DAQ text file; `header` = number of header lines (None: detect)."""
    path = Path(path)
    if not path.exists():
        raise DaqError(f'{path}: no such file')
    if path.is_dir():
        raise DaqError(f'{path}: is a directory, not a DAQ text file')
    raw = path.read_bytes()
    if b'\x00' in raw[:4096]:
        raise DaqError(f'{path}: a binary file (NUL bytes), not DAQ text; export it as tab-delimited text')
    try:
        text = raw.decode('utf-8-sig')
    except UnicodeDecodeError:
        text = raw.decode('latin-1')
    lines = text.splitlines()
    if not any(ln.strip() for ln in lines):
        raise DaqError(f'{path}: the file is empty')
    if delimiter == 'auto':
        delim = _guess_delimiter(lines)
    elif delimiter in DELIMS:
        delim = DELIMS[delimiter]
    else:
        raise DaqError(f"--delimiter {delimiter!r}: choose auto, {', '.join(DELIMS)}")
    # decimal commas (a European-locale export): only with another delimiter than the comma
    body_sample = [f for ln in lines[-50:] if ln.strip() for f in _split(ln, delim)]
    decimal_comma = (delim != ',' and any(',' in f for f in body_sample)
                     and all(_NUM_COMMA.match(f) for f in body_sample if f))

    def is_number(f: str) -> bool:
        return bool((_NUM_COMMA if decimal_comma else _NUM).match(f)) or f.lower() in ('nan', 'inf', '-inf', '+inf')

    rows: list[list[str]] = []
    where: list[int] = []
    head: list[str] = []
    n_header = 0
    detect = header is None
    for i, ln in enumerate(lines, start=1):
        s = ln.strip()
        if not s or s.startswith('#'):
            if not rows:
                n_header = i
            continue
        if header is not None and i <= header:
            head = _split(s, delim)
            n_header = i
            continue
        fields = _split(s, delim)
        if detect and not rows and not all(is_number(f) for f in fields):
            head = fields            # a header line (the last one before the data names the columns)
            n_header = i
            continue
        rows.append(fields)
        where.append(i)
    if not rows:
        raise DaqError(f'{path}: no numeric data rows after {n_header} header line(s)')
    width = len(rows[0])
    problems: list[str] = []
    for fields, i in zip(rows, where):
        if len(fields) != width:
            problems.append(f'line {i}: {len(fields)} fields, expected {width} (as on line {where[0]}): a ragged row')
            if len(problems) >= 5:
                break
    if problems:
        raise DaqError(f'{path}: ' + '; '.join(problems))
    data = np.empty((len(rows), width))
    bad: list[str] = []
    for r, (fields, i) in enumerate(zip(rows, where)):
        for c, f in enumerate(fields):
            g = f.replace(',', '.') if decimal_comma else f
            try:
                data[r, c] = float(g)
            except ValueError:
                bad.append(f'line {i}, column {c + 1}: {f!r} is not a number')
                data[r, c] = math.nan
        if len(bad) >= 5:
            break
    if bad:
        raise DaqError(f'{path}: ' + '; '.join(bad))
    return DaqTable(str(path), data, np.asarray(where), head if len(head) == width else head,
                    'tab' if delim == '\t' else {',': 'comma', ';': 'semicolon', None: 'space'}[delim],
                    decimal_comma, n_header)


# ------------------------------------------------------------------ table -> recording
def _check_finite(table: DaqTable, cm: ColumnMap) -> None:
    col = table.data[:, cm.column]
    bad = ~np.isfinite(col)
    if bad.any():
        i = int(np.argmax(bad))
        raise DaqError(f'{table.path}: line {table.lines[i]}, column {cm.column + 1} ({cm.signal}): '
                       f'{col[i]} is not a finite value ({int(bad.sum())} in this column)')


def _time_base(table: DaqTable, tmap: ColumnMap | None, rate: float | None, notes: list[str]) -> np.ndarray:
    n = table.data.shape[0]
    if tmap is None:
        if rate is None:
            raise DaqError(f'{table.path}: give the sample rate (--rate HZ) or map a time column (time=COLUMN)')
        return np.arange(n) / rate
    t = tmap.convert(table.data[:, tmap.column])
    d = np.diff(t)
    back = np.flatnonzero(d <= 0)
    if back.size:
        i = int(back[0])
        raise DaqError(f'{table.path}: line {table.lines[i + 1]}, column {tmap.column + 1} (time): '
                       f'time {t[i + 1]:.9g} s is not after {t[i]:.9g} s on line {table.lines[i]}: time runs '
                       f'backwards or repeats' + (f' ({back.size} places)' if back.size > 1 else ''))
    if n < 2:
        raise DaqError(f'{table.path}: a single data row')
    step = float(np.median(d))
    gaps = np.flatnonzero(d > 1.5 * step)
    if gaps.size:
        i = int(gaps[0])
        raise DaqError(f'{table.path}: line {table.lines[i + 1]}: a gap of {d[i]:.6g} s in the time column '
                       f'(sample period {step:.6g} s) after line {table.lines[i]}: scans were lost'
                       + (f'; {gaps.size} gaps in all' if gaps.size > 1 else ''))
    if rate is not None and abs(step * rate - 1.0) > 0.01:
        raise DaqError(f'{table.path}: the time column says {1 / step:.6g} Hz but --rate says {rate:g} Hz')
    # printed time stamps carry rounding jitter: the scan clock is uniform, fit it
    k = np.arange(n)
    slope, icpt = np.polyfit(k, t, 1)
    resid = t - (icpt + slope * k)
    worst = float(np.max(np.abs(resid)))
    if worst > 0.25 * slope:
        i = int(np.argmax(np.abs(resid)))
        raise DaqError(f'{table.path}: line {table.lines[i]}: the time column is not a uniform scan clock '
                       f'(off by {worst:.3g} s, {worst / slope:.2f} sample periods); resample the file first')
    if worst > 1e-9 * max(1.0, abs(t[-1])):
        notes.append(f'time column fitted by a uniform clock: {1 / slope:.6g} Hz, stamps within '
                     f'{worst:.3g} s of it (printed rounding)')
    return icpt + slope * k


def _clipped(x: np.ndarray) -> float:
    """Share of samples sitting at the extreme value of the channel (a DAQ range clip)."""
    if x.size < 20:
        return 0.0
    hi, lo = float(np.max(x)), float(np.min(x))
    span = hi - lo
    if span <= 0:
        return 0.0
    at = np.mean(np.abs(x - hi) <= 1e-9 * span) if np.sum(np.abs(x - hi) <= 1e-9 * span) > 3 else 0.0
    at_lo = np.mean(np.abs(x - lo) <= 1e-9 * span) if np.sum(np.abs(x - lo) <= 1e-9 * span) > 3 else 0.0
    return float(max(at, at_lo))


def to_recording(table: DaqTable, cmap: list[ColumnMap], rate: float | None = None, skew: float = 0.0,
                 delays: dict[str, float] | None = None, kind: str | None = None, tick: float = 0.1,
                 start: float | None = None) -> tuple[Recording, list[str]]:
    """A :class:`Recording` from a table and its map; returns (recording, notes)."""
    notes: list[str] = []
    delays = dict(delays or {})
    for s in delays:
        if not any(c.signal == s for c in cmap):
            raise DaqError(f'--delay names {s}, which the map does not read')
    if rate is not None and (not math.isfinite(rate) or rate <= 0):
        raise DaqError(f'--rate {rate}: the sample rate must be a positive number of Hz')
    if not math.isfinite(skew) or abs(skew) > 0.1:
        raise DaqError(f'--skew {skew}: the channel skew must be finite and within 0.1 s')
    for cm in cmap:
        if cm.column >= table.n_columns:
            raise DaqError(f'{table.path}: --map {cm.signal}={cm.label}: column {cm.column + 1} is out of range; '
                           f'the file has {table.n_columns} column(s) (line {table.lines[0]})')
        _check_finite(table, cm)
    tmap = next((c for c in cmap if c.signal == 'time'), None)
    t_scan = _time_base(table, tmap, rate, notes)
    dt = float(t_scan[1] - t_scan[0])
    chans = [c for c in cmap if c.signal != 'time']
    if not chans:
        raise DaqError('--map reads no signal besides time')
    # true sample instant of every channel: scan stamp + its place in the scan (column order) x skew - its delay
    order = sorted(chans, key=lambda c: c.column)
    shift = {c.signal: order.index(c) * skew - delays.get(c.signal, 0.0) for c in chans}
    # channel c is known at t_scan + shift[c]: the output grid stays inside every channel's span
    lo = max([0.0] + list(shift.values()))
    hi = min([0.0] + list(shift.values()))
    keep = (t_scan + 1e-12 >= t_scan[0] + lo) & (t_scan - 1e-12 <= t_scan[-1] + hi)
    if not keep.all():
        notes.append(f'{int((~keep).sum())} scan(s) at the ends dropped: the skew/delay correction would '
                     f'extrapolate there')
    t_out = t_scan[keep]
    series: dict[str, np.ndarray] = {}
    for c in chans:
        y = c.convert(table.data[:, c.column])
        s = shift[c.signal]
        series[c.signal] = np.interp(t_out, t_scan + s, y) if s != 0.0 else y[keep]
        if s != 0.0:
            notes.append(f'{c.signal}: sampled {1e3 * s:+.3f} ms from the scan stamp; interpolated back onto it')
        frac = _clipped(y) if c.signal in ('test_input', 'V_tacho', 'I_a', 'V_cmd') else 0.0
        if frac > 0.01:
            notes.append(f'WARNING {c.signal} (column {c.column + 1}): {100 * frac:.1f} % of the samples sit at '
                         f'its extreme value: clipped by the DAQ input range?')
    # the origin is the file's first scan, not the first one kept: scans dropped at the start must not
    # shift every channel by their length
    if start is not None:
        t = t_out - t_scan[0] + start
    elif tmap is not None and 0.0 <= t_scan[0] <= 1.0:
        t = t_out                                   # the time column's own origin
    else:
        if tmap is not None:
            notes.append(f'time column starts at {t_scan[0]:.9g} s: the first scan is taken as t = 0')
        t = t_out - t_scan[0]
    if t.size < 50:
        raise DaqError(f'{table.path}: {t.size} samples; at least 50 are needed')
    analog = {k: series[k] for k in ('V_tacho', 'I_a', 'V_cmd') if k in series}
    rec = Recording(kind='composite', t=t if (analog or 'test_input' in series) else None, analog=analog,
                    meta={'source': f'DAQ file {table.path}', 'topics': {c.signal: f'column {c.column + 1}'
                                                                         for c in chans}})
    if 'test_input' in series:
        rec.test_input = series['test_input']
    if 'wind' in series:
        rec.wind, rec.t_wind = series['wind'], t.copy()
    if any(s in series for s in TICK):
        if not math.isfinite(tick) or tick <= 0:
            raise DaqError(f'--tick {tick}: the servo period must be positive')
        if tick < dt * 0.999:
            raise DaqError(f'--tick {tick} s is shorter than the sample period {dt:.6g} s')
        k0 = math.ceil(t[0] / tick - 1e-6)
        ticks = np.arange(k0, math.floor(t[-1] / tick + 1e-6) + 1) * tick
        idx = np.clip(np.searchsorted(t, ticks - 0.5 * dt), 0, t.size - 1)
        rec.t_tick = ticks
        for s in TICK:
            if s in series:
                setattr(rec, s, series[s][idx])
    rec.meta['initial'] = 'rest'
    if kind is None:
        if rec.test_input is not None:
            kind = 'composite'
        elif rec.theta_ref is not None:
            d = np.diff(rec.theta_ref)
            kind = 'position_ramp' if d.size and np.mean(np.abs(d) > 1e-12) > 0.5 else 'position_step'
            if kind == 'position_ramp':
                rec.meta['initial'] = 'tracking'
        else:
            raise DaqError('the map reads neither test_input (a velocity-loop test) nor theta_ref '
                           '(a position-loop test); the recording needs one of them')
    if kind not in TEST_KINDS:
        raise DaqError(f"--kind {kind!r}: choose one of {', '.join(TEST_KINDS)}")
    rec.kind = kind
    try:
        rec.validate()
    except RecordingError as exc:
        raise DaqError(f'{table.path}: {exc}') from None
    notes.insert(0, f'{table.data.shape[0]} scans x {table.n_columns} columns ({table.delimiter}-delimited'
                 f'{", decimal commas" if table.decimal_comma else ""}, {table.n_header} header line(s)), '
                 f'{1 / dt:.6g} Hz, {t[-1] - t[0]:.6g} s; test kind {kind}')
    return rec, notes


def read_daq(path: str | Path, mapping: str, rate: float | None = None, delimiter: str = 'auto',
             header: int | None = None, skew: float = 0.0, delays: str | dict | None = None,
             kind: str | None = None, tick: float = 0.1, start: float | None = None) -> tuple[Recording, list[str]]:
    """Read a DAQ text file into a :class:`Recording` (see the module doc); returns (recording, notes)."""
    table = read_table(path, delimiter, header)
    cmap = parse_map(mapping, table.header)
    d = parse_delays(delays) if isinstance(delays, (str, type(None))) else dict(delays)
    return to_recording(table, cmap, rate, skew, d, kind, tick, start)
