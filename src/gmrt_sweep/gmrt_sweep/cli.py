"""The engine options every sweep command shares: --engine, --scheduler, --workers."""
from __future__ import annotations

import argparse

__all__ = ['add_engine_arguments', 'engine_from_args', 'check_address']


def add_engine_arguments(ap: argparse.ArgumentParser) -> None:
    g = ap.add_argument_group('engine')
    g.add_argument('--engine', choices=('dask', 'serial'), default='dask',
                   help='dask: Dask distributed (an embedded LocalCluster unless --scheduler); '
                        'serial: every run in this process (debugging)')
    g.add_argument('--scheduler', metavar='ADDRESS', default=None,
                   help='run on the existing Dask cluster at ADDRESS (e.g. tcp://host:8786); its workers need '
                        'the project installed')
    g.add_argument('--workers', type=int, default=None,
                   help='worker processes of the embedded LocalCluster (default: one per core)')
    g.add_argument('--connect-timeout', type=float, default=10.0, metavar='S',
                   help='seconds to wait for --scheduler to answer (default 10)')


def engine_from_args(args: argparse.Namespace):
    from gmrt_sweep.cases import SweepError
    from gmrt_sweep.engine import Engine
    from gmrt_common.cli_numbers import number
    from gmrt_common.errors import InputError
    try:
        number('--workers', args.workers, ge=1, le=256, integer=True, note='LocalCluster worker processes')
        number('--connect-timeout', args.connect_timeout, gt=0, le=3600, unit='s')
    except InputError as exc:
        raise SweepError(str(exc)) from None
    if args.scheduler is not None and args.engine == 'serial':
        raise SweepError('--scheduler needs --engine dask (the serial engine runs in this process)')
    if args.scheduler is not None:
        check_address(args.scheduler)
    return Engine(args.engine, args.workers, args.scheduler, args.connect_timeout)


def check_address(address: str) -> None:
    """Refuse a scheduler address that is not PROTOCOL://HOST:PORT or HOST:PORT."""
    import re
    from gmrt_sweep.cases import SweepError
    if not re.fullmatch(r'((tcp|tls|ws|wss|ucx)://)?(\[[0-9a-fA-F:]+\]|[A-Za-z0-9_.\-]+):\d{1,5}', address.strip()):
        raise SweepError(f'--scheduler {address!r}: give the scheduler\'s address as tcp://HOST:PORT '
                         f'(what `dask scheduler` prints, e.g. tcp://10.0.0.5:8786)')
