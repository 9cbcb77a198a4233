"""What the machine itself does to a periodic real-time task (a cyclictest in miniature).

    python -m gmrt_bringup.latency_probe --duration 120 --period 0.005 [--priority 10] [--json]

One SCHED_FIFO thread (the priority of the graph's plant and drive) sleeps to each
period boundary and measures how late it woke. A wake-up later than
`budget` x period is a deadline the bare machine would already have missed for a
task with that much work left per period; `gmrt bench graph` runs this probe
beside the real-time graph, so the graph's misses can be set against the
machine's own. Nothing here uses ROS.
"""
from __future__ import annotations

import argparse
import gc
import json
import os
import sys
import time

__all__ = ['probe', 'main']


def probe(duration: float = 120.0, period: float = 0.005, priority: int = 10, budget: float = 0.5) -> dict:
    """Wake every `period` s for `duration` s at SCHED_FIFO `priority` (0: normal scheduling).

    Returns periods, late (woke more than `budget` x period late), late_pct, lost_s (the summed
    lateness of the late periods), max_lateness_s, p99_lateness_s and the scheduling obtained.
    """
    sched = 'normal'
    if priority > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(priority)))
            sched = f'SCHED_FIFO {priority}'
        except (PermissionError, OSError, AttributeError) as exc:
            sched = f'normal (SCHED_FIFO refused: {exc})'
    gc.collect()
    gc.freeze()
    gc.disable()
    n = int(round(duration / period))
    late_s = [0.0] * n
    t0 = time.monotonic() + period
    for k in range(n):
        due = t0 + k * period
        now = time.monotonic()
        if due > now:
            time.sleep(due - now)
            now = time.monotonic()
        late_s[k] = now - due
    gc.enable()
    limit = budget * period
    late = [x for x in late_s if x > limit]
    srt = sorted(late_s)
    return {'periods': n, 'period_s': period, 'budget': budget, 'late': len(late),
            'late_pct': 100.0 * len(late) / max(n, 1), 'lost_s': float(sum(late)),
            'max_lateness_s': srt[-1] if srt else 0.0, 'p99_lateness_s': srt[int(0.99 * (n - 1))] if srt else 0.0,
            'scheduling': sched}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='python -m gmrt_bringup.latency_probe', description=__doc__.split('\n\n')[0])
    ap.add_argument('--duration', type=float, default=120.0, help='s (default 120)')
    ap.add_argument('--period', type=float, default=0.005, help='s (default 0.005, the graph exchange period)')
    ap.add_argument('--priority', type=int, default=10, help='SCHED_FIFO priority (0: normal; default 10)')
    ap.add_argument('--budget', type=float, default=0.5,
                    help='a wake-up later than this fraction of the period counts as late (default 0.5)')
    ap.add_argument('--json', action='store_true')
    a = ap.parse_args(argv)
    if not (a.duration > 0 and a.period > 0 and 0 < a.budget <= 1):
        print('latency_probe: --duration and --period must be > 0, --budget in (0, 1]', file=sys.stderr)
        return 2
    r = probe(a.duration, a.period, a.priority, a.budget)
    if a.json:
        print(json.dumps(r))
    else:
        print(f"{r['late']} of {r['periods']} periods late by more than {1e3 * a.budget * a.period:.1f} ms "
              f"({r['late_pct']:.3f} %), max {1e3 * r['max_lateness_s']:.1f} ms, p99 "
              f"{1e3 * r['p99_lateness_s']:.2f} ms; {r['scheduling']}")
    return 0


if __name__ == '__main__':
    sys.exit(main())
