"""``gmrt calibrate current-loop``: the armature inductance and the loop-gain factor.

The seed never gives L_a. With every printed value (eq 2.4-2.6, Table 2.3,
0.4 reference scaling, 0.005 ohm shunt, amplifier gain 12.5) the current
loop's mid-band loop gain is 0.33 and its closed-loop bandwidth stays near
2 Hz for any L_a from 0.1 mH to 0.1 H (printed-chain sweep below): slower
than the 2.68 Hz velocity loop it serves, and neither the seed's simulated
333 Hz nor the manual's 10 Hz. The seed's simulation must have had more loop
gain than the printed chain. We keep every printed value and add one
dimensionless factor at the PI output (``current_loop.forward_gain``), then
solve the pair (L_a, forward_gain) for two conditions: the seed's 333 Hz
closed-loop bandwidth (Table 2.5) and a 60 degree phase margin, the usual
design target for a current loop.
"""
from __future__ import annotations

import argparse
import json

import numpy as np
import scipy.optimize

from gmrt_common.axis_params import AxisParams
from gmrt_common.params import load_params, replace
from gmrt_analysis.loops import current_loop

__all__ = ['calibrate', 'printed_chain_sweep', 'main']

TARGET_BW_HZ = 333.0
TARGET_PM_DEG = 60.0


def _with(p: AxisParams, L_a: float, g: float) -> AxisParams:
    return replace(p, {'motor.L_a': float(L_a), 'current_loop.forward_gain': float(g),
                       'effects.current_loop_bandwidth.enabled': False})


def gain_for_bandwidth(p: AxisParams, L_a: float, bw_hz: float = TARGET_BW_HZ) -> float:
    """forward_gain giving closed-loop bandwidth `bw_hz` at inductance `L_a`."""
    f = np.logspace(0, np.log10(5000.0), 700)

    def err(lg):
        return np.log(current_loop(_with(p, L_a, np.exp(lg)), f).bandwidth_hz / bw_hz)
    return float(np.exp(scipy.optimize.brentq(err, np.log(0.05), np.log(5000.0), xtol=1e-7)))


def calibrate(p: AxisParams, bw_hz: float = TARGET_BW_HZ, pm_deg: float = TARGET_PM_DEG) -> dict:
    """Solve (L_a, forward_gain) for bandwidth `bw_hz` and phase margin `pm_deg`."""
    f = np.logspace(0, np.log10(5000.0), 700)

    def pm_err(log_L):
        L_a = np.exp(log_L)
        g = gain_for_bandwidth(p, L_a, bw_hz)
        return current_loop(_with(p, L_a, g), f).margins.phase_margin_deg - pm_deg
    log_L = scipy.optimize.brentq(pm_err, np.log(5e-4), np.log(2e-2), xtol=1e-6)
    L_a = float(np.exp(log_L))
    g = gain_for_bandwidth(p, L_a, bw_hz)
    r = current_loop(_with(p, L_a, g))
    return {'L_a': L_a, 'forward_gain': g, 'bandwidth_hz': r.bandwidth_hz,
            'phase_margin_deg': r.margins.phase_margin_deg, 'crossover_hz': r.margins.crossover_hz,
            'dc_gain_A_per_V': r.dc_gain}


def printed_chain_sweep(p: AxisParams, L_values=(1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 3e-2, 1e-1)) -> list[dict]:
    """Closed-loop bandwidth of the printed chain (forward_gain = 1) for a range of L_a."""
    out = []
    for L_a in L_values:
        r = current_loop(_with(p, L_a, 1.0))
        out.append({'L_a': L_a, 'bandwidth_hz': r.bandwidth_hz})
    return out


def main(argv: list[str] | None = None) -> int:
    import os
    ap = argparse.ArgumentParser(prog='gmrt calibrate current-loop', description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--config', default=os.path.join(os.environ.get('GMRT_ROOT', '.'), 'config', 'azimuth.yaml'))
    ap.add_argument('--json', action='store_true')
    args = ap.parse_args(argv)
    p = load_params(args.config)
    cal = calibrate(p)
    sweep = printed_chain_sweep(p)
    if args.json:
        print(json.dumps({'calibration': cal, 'printed_chain': sweep}, indent=2))
        return 0
    print('printed chain (forward_gain = 1): closed current-loop bandwidth vs L_a')
    for row in sweep:
        print(f"  L_a = {row['L_a'] * 1e3:7.2f} mH   bandwidth {row['bandwidth_hz']:6.2f} Hz")
    print(f"calibrated for {TARGET_BW_HZ:.0f} Hz at {TARGET_PM_DEG:.0f} deg phase margin:")
    print(f"  motor.L_a                  = {cal['L_a']:.6g} H")
    print(f"  current_loop.forward_gain  = {cal['forward_gain']:.6g}")
    print(f"  -> bandwidth {cal['bandwidth_hz']:.1f} Hz, phase margin {cal['phase_margin_deg']:.1f} deg, "
          f"crossover {cal['crossover_hz']:.1f} Hz, DC gain {cal['dc_gain_A_per_V']:.3f} A/V")
    return 0
