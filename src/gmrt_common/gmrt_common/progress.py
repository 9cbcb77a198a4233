"""A small progress bar on stderr for long work (no dependency)."""
from __future__ import annotations

import sys
import time

__all__ = ['Progress']


class Progress:
    """``with Progress('doctor', total=N) as bar: bar.update(k)``; silent when stderr is not a tty
    unless `force` is set."""

    def __init__(self, label: str, total: float = 1.0, width: int = 30, force: bool = False, stream=None):
        self.label, self.total, self.width = label, float(total), width
        self.stream = stream or sys.stderr
        self.enabled = force or getattr(self.stream, 'isatty', lambda: False)()
        self.t0 = time.monotonic()
        self._last = -1.0
        self.done = 0.0

    def __enter__(self) -> 'Progress':
        self.update(0.0)
        return self

    def __exit__(self, *exc) -> None:
        if self.enabled:
            self.update(self.total)
            self.stream.write('\n')
            self.stream.flush()

    def __call__(self, fraction: float) -> None:
        """Use as a callback taking a fraction in [0, 1]."""
        self.update(fraction * self.total)

    def update(self, done: float, note: str = '') -> None:
        self.done = done
        if not self.enabled:
            return
        now = time.monotonic()
        if now - self._last < 0.1 and done < self.total:
            return
        self._last = now
        frac = 0.0 if self.total <= 0 else min(max(done / self.total, 0.0), 1.0)
        filled = int(round(frac * self.width))
        elapsed = now - self.t0
        eta = elapsed * (1 - frac) / frac if frac > 0 else float('nan')
        self.stream.write(f'\r{self.label} [{"#" * filled}{"." * (self.width - filled)}] '
                          f'{100 * frac:5.1f}%  {elapsed:6.1f}s elapsed, eta {eta:5.1f}s {note}')
        self.stream.flush()
