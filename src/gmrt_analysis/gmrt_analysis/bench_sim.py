"""``gmrt bench sim``: batch-simulator speed and accuracy, side by side in one process.

600 s of sidereal tracking (15 arcsec/s ramp from the steady tracking state) on
the azimuth set, run by the fast fixed-step simulator and by the reference
integration (solve_ivp, Radau, stepped between position-loop samples). Prints
simulated seconds per wall second, the speed-up over the reference and the
largest dish-position difference.
"""
from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from gmrt_common.params import load_params
from gmrt_common.progress import Progress
from gmrt_position_loop.commands import Ramp
from gmrt_sim.batch import Scenario, Simulator
from gmrt_sim.reference import ReferenceSimulator

ARCSEC = 180.0 / np.pi * 3600.0
#: the longest benchmark (s of sim time): both simulators keep every sample (the reference steps through all of it)
MAX_DURATION = 3600.0


def default_config() -> str:
    root = os.environ.get('GMRT_ROOT', os.getcwd())
    return os.path.join(root, 'config', 'azimuth.yaml')


def run(config: str, duration: float) -> dict:
    p = load_params(config)
    sc = Scenario(duration=duration, reference=Ramp(), initial='tracking', record_every=0.1)
    fast = Simulator(p)
    fast.run(Scenario(duration=1.0, reference=Ramp(), initial='tracking'))  # compile (cached on disk)
    t0 = time.perf_counter()
    a = fast.run(sc)
    wall_fast = time.perf_counter() - t0
    with Progress('reference solve_ivp') as bar:
        t0 = time.perf_counter()
        b = ReferenceSimulator(p).run(sc, progress=bar)
        wall_ref = time.perf_counter() - t0
    diff = np.abs(a.signal('theta_c') - b.signal('theta_c')).max() * ARCSEC
    return {
        'config': config,
        'simulated_s': duration,
        'wall_fast_s': wall_fast,
        'wall_reference_s': wall_ref,
        'realtime_factor': duration / wall_fast,
        'speedup_vs_reference': wall_ref / wall_fast,
        'max_position_diff_arcsec': float(diff),
        'encoder_readings_identical': bool(np.array_equal(a.encoder, b.encoder)),
        'targets': {'realtime_factor': '>= 1000', 'speedup_vs_reference': '>= 20',
                    'max_position_diff_arcsec': '< 0.1'},
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='gmrt bench sim', description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--config', default=default_config(), help='parameter file (default: config/azimuth.yaml)')
    ap.add_argument('--duration', type=float, default=600.0,
                    help=f'simulated seconds, in (0, {MAX_DURATION:g}] (default 600)')
    ap.add_argument('--json', action='store_true', help='print JSON only')
    args = ap.parse_args(argv)
    from gmrt_common.cli_numbers import number
    number('--duration', args.duration, gt=0, le=MAX_DURATION, unit='s of sim time',
           note='both simulators keep every sample; 600 is the benchmark')
    r = run(args.config, args.duration)
    if args.json:
        print(json.dumps(r, indent=2))
        return 0
    print(f"batch simulator, {r['simulated_s']:.0f} s of sidereal tracking ({r['config']})")
    print(f"  fast kernel      {r['wall_fast_s']:8.3f} s wall   realtime factor {r['realtime_factor']:9.0f}x   (target >= 1000x)")
    print(f"  reference ivp    {r['wall_reference_s']:8.3f} s wall   speed-up        {r['speedup_vs_reference']:9.1f}x   (target >= 20x)")
    print(f"  max dish-position difference {r['max_position_diff_arcsec']:.2e} arcsec  (target < 0.1)")
    return 0
