"""ROS domain reservations: one graph per ROS domain on a machine (ROS-free).

Two graphs on one ROS domain cross (each hears the other's topics and
parameter calls). `gmrt up` and the test suite therefore reserve a domain
before they use it: an exclusive, non-blocking ``flock`` on
``<lock dir>/<domain>.lock`` (default ``/tmp/gmrt-ros-domains``, or
``$GMRT_DOMAIN_LOCKS``), held for as long as the process lives - the kernel
drops it when the process ends, however it ends, so a killed run never leaves
a stale reservation. The file holds the owner's pid and purpose, for the
message that names who holds a domain.

Domains 1..101 are reserved automatically (0, ROS's default, stays for
interactive use; 101 is the highest ID whose ports stay clear of the
ephemeral range on Linux).
"""
from __future__ import annotations

import fcntl
import os
import random
import tempfile
from pathlib import Path

__all__ = ['DomainLock', 'reserve', 'AUTO_DOMAINS', 'lock_dir', 'holder', 'claim_graph', 'DomainError']

AUTO_DOMAINS = range(1, 102)


class DomainError(RuntimeError):
    """No domain could be reserved (the message says why)."""


def lock_dir() -> Path:
    d = Path(os.environ.get('GMRT_DOMAIN_LOCKS') or Path(tempfile.gettempdir()) / 'gmrt-ros-domains')
    d.mkdir(parents=True, exist_ok=True)
    try:
        os.chmod(d, 0o1777)      # every user of the machine shares the reservations
    except OSError:
        pass
    return d


class DomainLock:
    """A reserved (or, with `owned` False, merely chosen) ROS domain."""

    def __init__(self, domain: int, fd: int | None, purpose: str):
        self.domain = int(domain)
        self.fd = fd
        self.purpose = purpose

    @property
    def owned(self) -> bool:
        return self.fd is not None

    def release(self) -> None:
        if self.fd is not None:
            try:
                os.close(self.fd)
            finally:
                self.fd = None

    def __enter__(self) -> 'DomainLock':
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def _try_lock(domain: int, purpose: str, kind: str = 'lock') -> int | None:
    path = lock_dir() / f'{domain}.{kind}'
    fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        return None
    os.ftruncate(fd, 0)
    os.write(fd, f'{os.getpid()} {purpose}\n'.encode())
    return fd


def claim_graph(domain: int, purpose: str) -> tuple[int | None, str]:
    """Claim the one graph a domain runs (``<domain>.graph``, an flock held for the process's life, apart
    from the domain's reservation, which a test may hold for the graphs it starts). Returns (fd, '') or,
    when another process runs a graph there, (None, 'its purpose (pid N)')."""
    fd = _try_lock(domain, purpose, 'graph')
    if fd is not None:
        return fd, ''
    try:
        pid, _, what = (lock_dir() / f'{domain}.graph').read_text().strip().partition(' ')
    except OSError:
        return None, 'another process'
    return None, f'{what} (pid {pid})' if what else 'another process'


def holder(domain: int) -> str:
    """Who holds a domain's reservation ('pid purpose'), or '' if nobody does."""
    path = lock_dir() / f'{domain}.lock'
    if not path.exists():
        return ''
    fd = _try_lock(domain, 'probe')
    if fd is not None:
        os.close(fd)
        return ''
    try:
        return path.read_text().strip()
    except OSError:
        return '?'


def reserve(domain: int | None = None, purpose: str = 'gmrt', skip: set[int] = frozenset()) -> DomainLock:
    """Reserve `domain`, or (None) the first free one of :data:`AUTO_DOMAINS`, in an order that
    differs per process so that processes starting together rarely race for the same one.

    An explicit domain held by another process is still returned (unowned: the caller decides;
    `gmrt up` then checks that no graph of its names runs there)."""
    if domain is not None:
        if not 0 <= int(domain) <= 232:
            raise DomainError(f'ROS domain {domain} is out of range (0..232; 0..101 on every platform)')
        return DomainLock(domain, _try_lock(int(domain), purpose), purpose)
    order = [d for d in AUTO_DOMAINS if d not in skip]
    start = random.Random(os.getpid()).randrange(len(order)) if order else 0
    for d in order[start:] + order[:start]:
        fd = _try_lock(d, purpose)
        if fd is not None:
            return DomainLock(d, fd, purpose)
    raise DomainError(f'every ROS domain {AUTO_DOMAINS.start}..{AUTO_DOMAINS.stop - 1} is reserved '
                      f'(locks in {lock_dir()}); stop a graph or pass --domain N')
