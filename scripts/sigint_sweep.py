#!/usr/bin/env python3
"""Ctrl-C a node at many moments of its start-up; count the ones it does not act on (a developer's tool).

    python scripts/sigint_sweep.py [--from 0.2] [--to 2.6] [--step 0.02] [--repeat 1] [--signal INT]

Each run starts `ros2 run gmrt_plant plant --ros-args --params-file config/azimuth.yaml` on a ROS domain
of its own, waits until the node's python has numpy loaded, waits DELAY s more, sends the signal and
gives the node 8 s to end. Prints per run the delay, the exit status and the seconds it took to end
(`LOST` if it did not end: its threads' stacks then go into the log, via SIGUSR1), and a summary.
Needs `source setup.bash`. Takes about 3 s per run.
"""
from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def one(delay: float, sig: int, log: Path) -> tuple[int | None, float]:
    from gmrt_common.domain import reserve
    from gmrt_common.startup import loading
    with reserve(None, 'sigint_sweep') as lock, open(log, 'w') as fh:
        env = dict(os.environ, ROS_DOMAIN_ID=str(lock.domain))
        p = subprocess.Popen([str(ROOT / 'bin' / 'ros2'), 'run', 'gmrt_plant', 'plant', '--ros-args',
                              '--params-file', str(ROOT / 'config' / 'azimuth.yaml')],
                             stdout=fh, stderr=subprocess.STDOUT, env=env)
        t0 = time.monotonic()
        while time.monotonic() - t0 < 120 and p.poll() is None and not loading(p.pid, 'lib/gmrt_plant/plant'):
            time.sleep(0.005)
        time.sleep(delay)
        p.send_signal(sig)
        ts = time.monotonic()
        try:
            return p.wait(timeout=8), time.monotonic() - ts
        except subprocess.TimeoutExpired:
            p.send_signal(signal.SIGUSR1)
            time.sleep(1.0)
            p.kill()
            p.wait()
            return None, time.monotonic() - ts


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--from', dest='lo', type=float, default=0.2)
    ap.add_argument('--to', dest='hi', type=float, default=2.6)
    ap.add_argument('--step', type=float, default=0.02)
    ap.add_argument('--repeat', type=int, default=1)
    ap.add_argument('--signal', default='INT', choices=['INT', 'TERM'])
    args = ap.parse_args(argv)
    sig = getattr(signal, 'SIG' + args.signal)
    n = int(round((args.hi - args.lo) / args.step)) + 1
    delays = [round(args.lo + i * args.step, 4) for i in range(n)] * args.repeat
    logs = Path(tempfile.mkdtemp(prefix='sigint_sweep.'))
    lost, codes = [], {}
    for i, d in enumerate(delays):
        rc, took = one(d, sig, logs / f'{i:04d}.log')
        if rc is None:
            lost.append(d)
        codes[rc] = codes.get(rc, 0) + 1
        print(f'{d:6.2f} s  ' + (f'exit {rc:4d} after {took:5.2f} s' if rc is not None else
                                 f'LOST (log {logs / f"{i:04d}.log"})'), flush=True)
    print(f'{len(lost)} of {len(delays)} SIG{args.signal} lost; exit statuses {codes}; logs in {logs}')
    return 1 if lost else 0


if __name__ == '__main__':
    sys.exit(main())
