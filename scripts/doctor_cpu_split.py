#!/usr/bin/env python3
"""Where one diagnosis spends its CPU time (a developer's tool, not a test).

    python scripts/doctor_cpu_split.py BAG [--model config/azimuth.yaml]

Diagnoses BAG in this one process (``jobs=1``) and prints the process CPU seconds
inside the replay's parts: the stepping kernel, the simulator around it, the
analog models (SimCache.get: python-control's interconnection, expm), the
objective's residuals and channel-skew search, and the rest.
"""
from __future__ import annotations

import argparse
import collections
import functools
import time


def _timed(acc, cnt, obj, name, label):
    f = getattr(obj, name)

    @functools.wraps(f)
    def g(*a, **k):
        c = time.process_time()
        try:
            return f(*a, **k)
        finally:
            acc[label] += time.process_time() - c
            cnt[label] += 1
    setattr(obj, name, g)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('bag')
    ap.add_argument('--model', default='config/azimuth.yaml')
    args = ap.parse_args()
    import gmrt_sim.batch as batch
    from gmrt_common.params import load_params
    from gmrt_doctor import diagnose as pipeline, objective, replay
    from gmrt_doctor.bagio import read_recording
    from gmrt_doctor.threads import single_threaded_blas
    single_threaded_blas()
    acc, cnt = collections.Counter(), collections.Counter()
    for obj, name, label in ((batch, 'advance', 'kernel (compiled stepping)'),
                             (batch.Simulator, 'run', 'simulator run (kernel included)'),
                             (replay.SimCache, 'get', 'analog models (SimCache.get)'),
                             (replay.Replayer, '_run', 'replay (all of the above)'),
                             (objective.Objective, 'rho', 'residuals (Objective.rho)'),
                             (objective.Objective, 'align', 'channel-skew search (in residuals)')):
        _timed(acc, cnt, obj, name, label)
    p = load_params(args.model)
    rec = read_recording(args.bag)
    c = time.process_time()
    d = pipeline.diagnose(rec, p, jobs=1)
    total = time.process_time() - c
    print(f'{args.bag}: verdict {d.verdict}, {d.n_sims} simulations, {total:.1f} s CPU')
    for label, v in acc.most_common():
        print(f'  {label:38s} {v:7.1f} s  {100 * v / total:5.1f} %  ({cnt[label]} calls)')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
