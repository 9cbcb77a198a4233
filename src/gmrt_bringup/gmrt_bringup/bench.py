"""`gmrt bench graph [--json FILE]`: how fast and how punctual the node graph is on this machine.

* lockstep real-time factor: sim seconds per wall second of `gmrt up` on the
  sidereal-wind scenario (all six nodes as processes) at the default rates,
  without and with bag recording (target: at least 2);
* real-time mode: the share of exchange intervals whose drive waveform came too
  late (or whose plant step ran more than one period late) over 120 s
  (target: under 0.1 %);
* the closed velocity loop of the graph (the in-process runner, bit-identical to
  the ROS graph) against the continuous-time model: -3 dB bandwidth and the
  largest gain and phase deviation (0.1 to 20 Hz), with a Bode plot.

A benchmark, not a test: the figures depend on the machine and its load.
"""
from __future__ import annotations

import argparse
import io
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

__all__ = ['main', 'graph_run', 'response_figures']

ROOT = Path(os.environ.get('GMRT_ROOT', Path(__file__).resolve().parents[3]))
SCENARIO = ROOT / 'config' / 'scenarios' / 'sidereal_wind.yaml'


def cpu_times() -> tuple[int, int] | None:
    """(steal, total) jiffies of all CPUs from /proc/stat (None where there is none): steal is the time the
    hypervisor ran something else while this VM's vCPUs wanted to run."""
    try:
        vals = [int(v) for v in Path('/proc/stat').read_text().split('\n', 1)[0].split()[1:]]
    except (OSError, ValueError):
        return None
    return (vals[7] if len(vals) > 7 else 0), sum(vals[:8])


def graph_run(duration: float, realtime: bool = False, record: str | None = None,
              exchange_rate: float | None = None) -> dict:
    """One `gmrt up` of the sidereal-wind scenario; returns the runner's summary."""
    from gmrt_bringup.up import GraphLaunch
    from gmrt_sim.graph_scenario import load_scenario
    sc = load_scenario(SCENARIO).with_(duration=float(duration))
    sc = sc.with_graph(mode='realtime') if realtime else sc.with_graph(pace=0.0)   # lockstep: unpaced
    if exchange_rate:
        sc = sc.with_graph(exchange_rate=float(exchange_rate))
    buf = io.StringIO()
    launch = GraphLaunch(sc, record=record, out=buf)
    c0 = cpu_times()
    probe = None
    if realtime:   # the machine's own misses, measured at the same time (above the graph's priority)
        import subprocess
        probe = subprocess.Popen([sys.executable, '-m', 'gmrt_bringup.latency_probe', '--duration',
                                  str(float(duration)), '--period', str(1.0 / sc.graph.exchange_rate),
                                  '--priority', '20', '--json'], stdout=subprocess.PIPE, text=True)
    rc = launch.run()
    c1 = cpu_times()
    machine = None
    if probe is not None:
        try:
            out, _ = probe.communicate(timeout=duration + 60.0)
            machine = json.loads(out) if out.strip() else None
        except (subprocess.TimeoutExpired, ValueError):
            probe.kill()
    s = dict(launch.summary)
    s.update({'rc': rc, 'exchange_rate': sc.graph.exchange_rate, 'mode': sc.graph.mode,
              'nodes': list(sc.graph.nodes), 'log': buf.getvalue().strip().splitlines()[-1:]})
    if c0 and c1 and c1[1] > c0[1]:
        s['steal_pct'] = 100.0 * (c1[0] - c0[0]) / (c1[1] - c0[1])
    if realtime and s.get('cycles'):
        s['miss_rate'] = s['deadline_misses'] / s['cycles']
    if machine is not None:
        s['machine_probe'] = machine
    return s


def response_figures(exchange_rates=(200.0, 500.0), png: str | None = None) -> dict:
    """Graph vs continuous closed velocity loop (and the batch simulator at the default rate)."""
    from gmrt_common.params import load_params
    from gmrt_analysis.graph_response import bandwidth, continuous_response, linear_params, velocity_loop_response
    p = load_params(ROOT / 'config' / 'azimuth.yaml')
    freqs = np.unique(np.r_[np.logspace(-1, np.log10(20.0), 16), np.linspace(0.9, 1.6, 8), np.linspace(2.2, 3.6, 8)])
    lp = linear_params(p)
    dc = abs(continuous_response(lp, [1e-3])[0])
    fd = np.logspace(-1, np.log10(20.0), 1500)
    Hd = continuous_response(lp, fd)
    out = {'continuous_bandwidth_hz': bandwidth(fd, Hd, dc), 'f': freqs.tolist(), 'rates': {}}
    curves = {}
    for i, rate in enumerate(exchange_rates):
        for mode in ('linear', 'hold'):
            r = velocity_loop_response(p, freqs, rate, mode, batch=(i == 0 and mode == 'linear'))
            H, Hc = r['graph'], r['continuous']
            gdb = 20 * np.log10(np.abs(H / Hc))
            ph = np.degrees(np.angle(H / Hc))
            key = f'{rate:g} Hz {mode}'
            out['rates'][key] = {'bandwidth_hz': bandwidth(freqs, H, dc),
                                 'continuous_bandwidth_sampled_hz': bandwidth(freqs, Hc, dc),
                                 'max_gain_dev_db': float(np.abs(gdb).max()),
                                 'max_phase_dev_deg': float(np.abs(ph).max()),
                                 'phase_dev_at_bandwidth_deg': float(np.interp(out['continuous_bandwidth_hz'],
                                                                               freqs, ph))}
            curves[key] = H
            if r['batch'] is not None:
                Hb = r['batch']
                out['batch_simulator'] = {'bandwidth_hz': bandwidth(freqs, Hb, dc),
                                          'max_gain_dev_db': float(np.abs(20 * np.log10(np.abs(Hb / Hc))).max()),
                                          'max_phase_dev_deg': float(np.abs(np.degrees(np.angle(Hb / Hc))).max())}
                curves['batch simulator'] = Hb
    if png:
        import matplotlib
        matplotlib.use('Agg')
        import matplotlib.pyplot as plt
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
        a1.semilogx(fd, 20 * np.log10(np.abs(Hd) / dc), 'k', lw=1.5, label='continuous model (analog_system)')
        a2.semilogx(fd, np.degrees(np.unwrap(np.angle(Hd))), 'k', lw=1.5)
        for (key, H), mk in zip(curves.items(), 'os^vdx'):
            a1.semilogx(freqs, 20 * np.log10(np.abs(H) / dc), mk, ms=4, mfc='none', label=f'graph {key}'
                        if key != 'batch simulator' else key)
            a2.semilogx(freqs, np.degrees(np.unwrap(np.angle(H))), mk, ms=4, mfc='none')
        a1.axhline(-3, color='0.6', lw=0.8, ls=':')
        a1.set_ylabel('|V_tacho / V_test| (dB re DC)')
        a2.set_ylabel('phase (deg)')
        a2.set_xlabel('frequency (Hz)')
        a1.set_title(f'Closed velocity loop: node graph vs continuous model '
                     f'(bandwidth {out["continuous_bandwidth_hz"]:.3f} Hz)', fontsize=10)
        a1.legend(fontsize=7)
        a1.grid(True, which='both', alpha=0.3)
        a2.grid(True, which='both', alpha=0.3)
        fig.tight_layout()
        Path(png).parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(png, dpi=110)
        out['plot'] = str(png)
    return out


#: the longest real-time run (wall s): a day
MAX_REALTIME_S = 86400.0


def _check(args) -> list[float]:
    """The exchange rates of --rates; every number checked first, and each duration on each rate's grid
    (InputError: one line)."""
    from gmrt_common.cli_numbers import number
    from gmrt_common.errors import InputError
    from gmrt_sim.graph_scenario import MAX_DURATION, load_scenario
    number('--lockstep-duration', args.lockstep_duration, gt=0, le=MAX_DURATION, unit='s of sim time')
    number('--realtime-duration', args.realtime_duration, gt=0, le=MAX_REALTIME_S, unit='s of wall time')
    rates = []
    for part in args.rates.split(','):
        try:
            r = float(part)
        except ValueError:
            raise InputError(f'--rates: {part.strip()!r} is not a number; give exchange rates in Hz separated by '
                             f'commas, e.g. 200,500') from None
        rates.append(number('--rates', r, ge=1, le=1e5, unit='Hz', note='each exchange rate'))
    sc = load_scenario(SCENARIO)
    for rate in rates:
        for opt, d in (('--lockstep-duration', args.lockstep_duration), ('--realtime-duration', args.realtime_duration)):
            why = sc.with_(duration=float(d)).with_graph(exchange_rate=rate).duration_problem()
            if why:
                raise InputError(f'{opt}: {why}')
    return rates


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='gmrt bench graph', description=__doc__.split('\n\n')[0])
    ap.add_argument('--json', nargs='?', const='-', metavar='FILE', help='print (or write) the figures as JSON')
    ap.add_argument('--lockstep-duration', type=float, default=120.0, help='s of sim time per lockstep run')
    ap.add_argument('--realtime-duration', type=float, default=120.0, help='s of the real-time run')
    ap.add_argument('--rates', default='200', help='exchange rates to run, comma separated (default: 200)')
    ap.add_argument('--no-record', action='store_true', help='skip the lockstep run with recording')
    ap.add_argument('--no-realtime', action='store_true')
    ap.add_argument('--response', metavar='PNG', nargs='?', const='out/graph/velocity_loop_response.png',
                    help='also measure the velocity-loop response (default plot out/graph/velocity_loop_response.png)')
    args = ap.parse_args(argv)
    import tempfile
    rates = _check(args)
    res: dict = {'machine': {'cpus': os.cpu_count(), 'load_average': os.getloadavg()}, 'runs': []}
    t0 = time.monotonic()
    for rate in rates:
        runs = [('lockstep', dict(duration=args.lockstep_duration, exchange_rate=rate))]
        if not args.no_record:
            runs.append(('lockstep + record', dict(duration=args.lockstep_duration, exchange_rate=rate,
                                                   record='__tmp__')))
        if not args.no_realtime:
            runs.append(('realtime', dict(duration=args.realtime_duration, exchange_rate=rate, realtime=True)))
        for name, kw in runs:
            with tempfile.TemporaryDirectory() as tmp:
                if kw.get('record') == '__tmp__':
                    kw['record'] = str(Path(tmp) / 'bag')
                s = graph_run(**kw)
            s['run'] = name
            res['runs'].append(s)
            line = (f'{name:18s} {rate:6g} Hz  {s["sim_time"]:7.1f} s sim in {s["wall_time"]:7.1f} s wall: '
                    f'RTF {s["rtf"]:.2f}')
            if 'miss_rate' in s:
                line += (f'; deadline misses {s["deadline_misses"]} of {s["cycles"]} ({100 * s["miss_rate"]:.3f} %),'
                         f' max lateness {1e3 * s.get("max_lateness", 0):.1f} ms')
            if 'machine_probe' in s:
                m = s['machine_probe']
                line += (f'\n{"":18s} bare machine at the same time (latency_probe, FIFO 20): {m["late"]} of '
                         f'{m["periods"]} periods woke > {1e3 * m["budget"] * m["period_s"]:.1f} ms late '
                         f'({m["late_pct"]:.3f} %), max {1e3 * m["max_lateness_s"]:.1f} ms')
            if 'steal_pct' in s:
                line += f'; vCPU steal {s["steal_pct"]:.2f} %'
            if s['rc'] != 0:
                line += f'  [exit {s["rc"]}: {s.get("stop_reason")}]'
            print(line, file=sys.stderr if args.json == '-' else sys.stdout, flush=True)
    if args.response:
        fr = response_figures(tuple(sorted(set(rates) | {200.0, 500.0})), args.response)
        res['velocity_loop'] = fr
        lines = [f'velocity loop: continuous bandwidth {fr["continuous_bandwidth_hz"]:.4f} Hz']
        for key, v in fr['rates'].items():
            lines.append(f'  graph {key:12s} bandwidth {v["bandwidth_hz"]:.4f} Hz, max |gain dev| '
                         f'{v["max_gain_dev_db"]:.3f} dB, max |phase dev| {v["max_phase_dev_deg"]:.2f} deg '
                         f'(at the bandwidth {v["phase_dev_at_bandwidth_deg"]:+.2f} deg), 0.1-20 Hz')
        if 'batch_simulator' in fr:
            b = fr['batch_simulator']
            lines.append(f'  batch simulator    bandwidth {b["bandwidth_hz"]:.4f} Hz, max |gain dev| '
                         f'{b["max_gain_dev_db"]:.3f} dB, max |phase dev| {b["max_phase_dev_deg"]:.2f} deg')
        lines.append(f'  plot: {fr.get("plot")}')
        print('\n'.join(lines), file=sys.stderr if args.json == '-' else sys.stdout)
    res['bench_wall_time'] = time.monotonic() - t0
    if args.json:
        text = json.dumps(res, indent=2, default=float)
        if args.json == '-':
            print(text)
        else:
            Path(args.json).parent.mkdir(parents=True, exist_ok=True)
            Path(args.json).write_text(text)
    return 0


if __name__ == '__main__':
    sys.exit(main())
