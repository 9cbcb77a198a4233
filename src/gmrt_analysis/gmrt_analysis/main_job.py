"""``gmrt run``: the main job of ``make run``.

Simulates the azimuth axis with the classical loops tracking a source at
sidereal rate and answering a 1 degree position step, prints a summary table
(tracking error, overshoot, settling, peak current), and writes the
chapter-2 report (and the chapter-3 report when the optimal-control package
provides it) under --out.
"""
from __future__ import annotations

import argparse
import importlib
from pathlib import Path

from gmrt_analysis import chapter2


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='gmrt run', description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--out', default='out', help='output directory (default: out/)')
    args = ap.parse_args(argv)
    out = Path(args.out)
    res = chapter2.report(out / 'chapter2')
    s = res['summary']
    print('Azimuth axis, classical loops (config/azimuth.yaml)')
    print(f"  sidereal tracking (15 arcsec/s), 300-600 s: mean error {s['ramp_tracking_error_mean_arcsec']:+.2f} arcsec, "
          f"peak {s['ramp_tracking_error_peak_arcsec']:.2f} arcsec, peak current {s['ramp_peak_current_A']:.1f} A")
    print(f"  {s['position_step_deg']:g} deg position step: overshoot {s['position_step_overshoot_pct']:.1f} %, "
          f"settling ({s['position_step_settling_band_pct']:g} % band) {s['position_step_settling_s']:.1f} s, "
          f"peak current {s['position_step_peak_current_A']:.1f} A")
    print()
    print('Chapter 2, seed vs project:')
    chapter2.print_table(s)
    print(f"  figures and summary.json in {out / 'chapter2'}")
    print()
    importlib.import_module('gmrt_lqg.report').main(['--out', str(out / 'chapter3')])
    print()
    print('Classical loop vs LQG vs LQG with integral action (gmrt compare-controllers):')
    importlib.import_module('gmrt_lqg.compare').main(['--config', str(chapter2.config_dir() / 'azimuth.yaml')])
    return 0
