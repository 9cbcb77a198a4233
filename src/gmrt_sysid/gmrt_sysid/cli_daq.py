"""``gmrt import daq`` and ``gmrt export daq``: DAQ text files <-> recordings in the graph's layout.

Exit status 0 written, 2 bad input (one line naming the file, line, column or
option, and the fix); nothing is written on an error.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

__all__ = ['import_main', 'export_main', 'load_recording']


def load_recording(path: str, kind: str | None = None, daq_map: str | None = None, rate: float | None = None):
    """A recording from a bag directory, or from a DAQ text file with its map."""
    from gmrt_doctor.bagio import read_recording
    p = Path(path)
    if p.is_file():
        if not daq_map:
            from .daq import DaqError
            raise DaqError(f'{path} is a text file: give its column map (--map) to read it as a DAQ file')
        from .daq import read_daq
        return read_daq(p, daq_map, rate=rate, kind=kind)[0]
    return read_recording(p, kind=kind)


def import_main(argv: list[str] | None = None) -> int:
    from . import daq
    ap = argparse.ArgumentParser(prog='gmrt import daq', description=daq.__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('file', help='DAQ text file (tab, comma, semicolon or space delimited; CSV)')
    ap.add_argument('--map', required=True, dest='mapping',
                    help='SIGNAL=COLUMN[:UNIT][*SCALE][+OFFSET],... signals: ' + ', '.join(daq.SIGNALS))
    ap.add_argument('--rate', type=float, default=None, help='sample rate (Hz) when the map has no time column')
    ap.add_argument('--out', required=True, help='output bag directory (must not exist)')
    ap.add_argument('--delimiter', default='auto', help='auto (default), tab, comma, semicolon, space')
    ap.add_argument('--header', type=int, default=None,
                    help='number of header lines (default: detected; the seed program asks for the line of the last one)')
    ap.add_argument('--skew', type=float, default=0.0, help='channel skew of a multiplexed card (s per channel)')
    ap.add_argument('--delay', default=None, help='per-channel delays, SIGNAL=SECONDS,...')
    ap.add_argument('--kind', default=None, help='test kind (default: composite for a velocity-loop test input)')
    ap.add_argument('--tick', type=float, default=0.1, help='servo-computer period for encoder/reference/DAC (s)')
    ap.add_argument('--start', type=float, default=None,
                    help='time of the first scan after the test started (s; default: the time column if it starts '
                         'within 1 s, else 0)')
    args = ap.parse_args(argv)
    from gmrt_common.cli_numbers import number
    number('--rate', args.rate, gt=0, le=1e6, unit='Hz', note='the DAQ sample rate')
    number('--header', args.header, ge=0, integer=True, note='header lines')
    number('--tick', args.tick, gt=0, le=10, unit='s', note='the servo computer\'s period, 0.1 s')
    number('--start', args.start, unit='s', note='the time of the first scan after the test started')
    from gmrt_doctor.bagio import write_recording
    try:
        rec, notes = daq.read_daq(args.file, args.mapping, rate=args.rate, delimiter=args.delimiter,
                                  header=args.header, skew=args.skew, delays=args.delay, kind=args.kind,
                                  tick=args.tick, start=args.start)
    except daq.DaqError as exc:
        print(f'gmrt import daq: {exc}', file=sys.stderr)
        return 2
    out = Path(args.out)
    if out.exists():
        print(f'gmrt import daq: {out} exists already; choose another --out or remove it', file=sys.stderr)
        return 2
    if not out.parent.exists():
        print(f'gmrt import daq: the directory {out.parent} does not exist', file=sys.stderr)
        return 2
    write_recording(rec, out, description=f'imported from DAQ file {args.file}')
    for n in notes:
        print(n)
    print(f'wrote {out} ({rec.kind}; signals: {", ".join(sorted(rec.measured()))}'
          f'{", test_input" if rec.test_input is not None else ""})')
    return 0


def export_main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='gmrt export daq', description='Write a recording (bag) as DAQ text.')
    ap.add_argument('recording', help='bag directory')
    ap.add_argument('--out', required=True, help='output text file')
    ap.add_argument('--delimiter', default='tab', choices=('tab', 'comma'))
    args = ap.parse_args(argv)
    from gmrt_doctor.recording import RecordingError
    from .daq_export import import_map, write_daq
    try:
        rec = load_recording(args.recording)
    except (RecordingError, ValueError) as exc:
        print(f'gmrt export daq: {exc}', file=sys.stderr)
        return 2
    write_daq(rec, args.out, '\t' if args.delimiter == 'tab' else ',')
    print(f'wrote {args.out}; read it back with: gmrt import daq {args.out} --map {import_map(rec)} --out BAG')
    return 0
