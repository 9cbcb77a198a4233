"""`gmrt study wind`: pointing error in wind for the classical loop, LQG and LQG + integral,
over gust seeds, tracking rates, wind models and a fleet of antennas, on the sweep engine.

    gmrt study wind --speeds 0,10,20,30,40 --seeds 20 --antennas 30 --out out/wind --json

writes OUT/summary.json, the figures (OUT/*.png) and the runs (OUT/runs, OUT/margins,
OUT/frequency: Parquet, resumable: the same command again after an interruption runs only
what is missing). Details and the reasoning: docs/wind_study.md.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
import threading
import time
from pathlib import Path

__all__ = ['main', 'settings_from_args', 'run_study', 'parse_speeds']

PROG = 'gmrt study wind'
MAX_SPEED_KMH = 133.0     # the antenna's survival wind (GMRT design figures)


def parse_speeds(text: str) -> tuple[float, ...]:
    out = []
    for part in str(text).split(','):
        part = part.strip()
        if not part:
            raise ValueError(f'--speeds {text!r}: an empty entry; give km/h values separated by commas, e.g. 0,10,20')
        try:
            v = float(part)
        except ValueError:
            raise ValueError(f'--speeds: {part!r} is not a number; give km/h values separated by commas, '
                             f'e.g. 0,10,20') from None
        if not math.isfinite(v) or v < 0:
            raise ValueError(f'--speeds: {part} km/h; give mean wind speeds >= 0')
        if v > MAX_SPEED_KMH:
            raise ValueError(f'--speeds: {part} km/h is beyond the antenna\'s {MAX_SPEED_KMH:g} km/h survival wind; '
                             f'the study covers 0-80 km/h (operating to 40, drive holding to 80)')
        if v in out:
            raise ValueError(f'--speeds: {part} km/h is given twice')
        out.append(v)
    return tuple(sorted(out))


#: the longest simulated run (s): a day; every sample of a run is kept in memory
MAX_RUN_S = 86400.0


def _at_most(name: str, v: float, top: float = MAX_RUN_S) -> None:
    if v > top:
        raise ValueError(f'{name} must be at most {top:g} s (a run keeps every sample in memory), got {v:g}')


def _positive(name: str, v: float, integer: bool = False, zero: bool = False) -> None:
    ok = math.isfinite(v) and (v >= 0 if zero else v > 0)
    if not ok or (integer and int(v) != v):
        kind = 'an integer' if integer else 'a number'
        raise ValueError(f'{name} must be {kind} {">=" if zero else ">"} 0, got {v!r}')


def build_parser() -> argparse.ArgumentParser:
    from gmrt_sweep import add_engine_arguments
    ap = argparse.ArgumentParser(prog=PROG, description=__doc__.split('\n')[0])
    ap.add_argument('--out', required=True, help='output folder (summary.json, figures, Parquet runs)')
    ap.add_argument('--config', default=None, help='params file of the nominal antenna (default config/azimuth.yaml)')
    ap.add_argument('--speeds', default='0,10,20,30,40', help='mean wind speeds, km/h (default 0,10,20,30,40)')
    ap.add_argument('--seeds', type=int, default=20, help='gust seeds per speed for the nominal antenna (default 20)')
    ap.add_argument('--antennas', default='30', metavar='N|DIR',
                    help='fleet: N antennas drawn from the stated spreads, or a folder of params files, one per '
                         'antenna (default 30; 0: nominal only)')
    ap.add_argument('--fleet-seeds', type=int, default=None,
                    help='gust seeds per fleet antenna: the first K of the nominal\'s (default 3, at most --seeds)')
    ap.add_argument('--controllers', default='classical,LQG,LQG + integral',
                    help='comma-separated subset of: classical, LQG, LQG + integral')
    g = ap.add_argument_group('wind')
    g.add_argument('--wind', choices=('record', 'davenport'), default='record',
                   help='main wind model (the other one is run on the nominal antenna too); default record')
    g.add_argument('--turbulence', type=float, default=None,
                   help='Davenport turbulence intensity sigma_v/V (default sqrt(6 kappa) from --height, --roughness)')
    g.add_argument('--height', type=float, default=23.16, help='Davenport height z, m (default 23.16)')
    g.add_argument('--roughness', type=float, default=0.03, help='Davenport roughness length z0, m (default 0.03)')
    g.add_argument('--length', type=float, default=1200.0, help='Davenport length scale L, m (default 1200)')
    g.add_argument('--torque-coefficient', type=float, default=None,
                   help='k in tau = k (V+v)|V+v|, N m/(m/s)^2 (default 4938 from the GMRT record: 49 kN m at 3.15 m/s)')
    r = ap.add_argument_group('runs')
    r.add_argument('--duration', type=float, default=300.0, help='simulated seconds per run (default 300)')
    r.add_argument('--fleet-duration', type=float, default=150.0,
                   help='simulated seconds per fleet run (default 150; the nominal is run the same way to compare)')
    r.add_argument('--warmup', type=float, default=30.0, help='first seconds of each run dropped (default 30)')
    r.add_argument('--step', type=float, default=0.005, help='simulator step h, s (default 0.005; 0.0005 = the '
                   'project default, 10x slower)')
    r.add_argument('--design', choices=('nominal', 'antenna'), default='nominal',
                   help='LQG designed once on the nominal antenna (default) or per antenna')
    r.add_argument('--seed', type=int, default=0, help='root seed (default 0)')
    f = ap.add_argument_group('frequency view')
    f.add_argument('--spectrum-duration', type=float, default=1830.0,
                   help='seconds of the gust run whose error spectrum is shown (default 1830)')
    f.add_argument('--tf-period', type=float, default=400.0,
                   help='multisine period, s: its lowest line is 1/period (default 400)')
    f.add_argument('--tf-settle', type=float, default=400.0, help='seconds before the multisine is analysed (default 400)')
    f.add_argument('--tf-periods', type=int, default=3, help='periods analysed (default 3)')
    r.add_argument('--json', action='store_true', help='print summary.json to stdout')
    r.add_argument('--no-figures', action='store_true', help='skip the PNG figures')
    add_engine_arguments(ap)
    return ap


def settings_from_args(a: argparse.Namespace):
    """Validated study settings; raises ValueError (FleetError, ParamError) with one line naming the option."""
    from gmrt_common.params import load_params
    from gmrt_study.fleet import draw_fleet, folder_fleet
    from gmrt_study.gusts import davenport_model, record_model
    from gmrt_study.linear import CONTROLLERS
    from gmrt_study.wind_study import FLEET_STREAM, Settings
    import numpy as np
    root = Path(os.environ.get('GMRT_ROOT', Path.cwd()))
    config = a.config or str(root / 'config' / 'azimuth.yaml')
    if not Path(config).is_file():
        raise ValueError(f'--config {config}: no such params file')
    load_params(config)
    config = str(Path(config).resolve())
    speeds = parse_speeds(a.speeds)
    _positive('--seeds', a.seeds, integer=True)
    if a.fleet_seeds is None:
        a.fleet_seeds = min(3, a.seeds)
    _positive('--fleet-seeds', a.fleet_seeds, integer=True)
    if a.fleet_seeds > a.seeds:
        raise ValueError(f'--fleet-seeds ({a.fleet_seeds}) cannot exceed --seeds ({a.seeds}): the fleet uses the '
                         f'first K of the nominal antenna\'s gusts')
    for name, v in (('--duration', a.duration), ('--step', a.step), ('--length', a.length),
                    ('--height', a.height), ('--roughness', a.roughness)):
        _positive(name, v)
    _positive('--warmup', a.warmup, zero=True)
    _positive('--fleet-duration', a.fleet_duration)
    for name, d in (('--duration', a.duration), ('--fleet-duration', a.fleet_duration)):
        if a.warmup >= d:
            raise ValueError(f'--warmup ({a.warmup:g} s) must be shorter than {name} ({d:g} s)')
    if a.turbulence is not None:
        _positive('--turbulence', a.turbulence, zero=True)
    if a.torque_coefficient is not None:
        _positive('--torque-coefficient', a.torque_coefficient, zero=True)
    for name, v in (('--spectrum-duration', a.spectrum_duration), ('--tf-period', a.tf_period),
                    ('--tf-settle', a.tf_settle)):
        _positive(name, v)
    _positive('--tf-periods', a.tf_periods, integer=True)
    for name, d in (('--duration', a.duration), ('--fleet-duration', a.fleet_duration),
                    ('--spectrum-duration', a.spectrum_duration),
                    ('--tf-settle + --tf-period x --tf-periods', a.tf_settle + a.tf_period * a.tf_periods)):
        _at_most(name, d)
    if a.tf_period < 20 or abs(a.tf_period * 10 - round(a.tf_period * 10)) > 1e-6:
        raise ValueError(f'--tf-period {a.tf_period:g} s: give at least 20 s, a whole multiple of 0.1 s')
    if a.spectrum_duration <= a.warmup + 60:
        raise ValueError(f'--spectrum-duration ({a.spectrum_duration:g} s) must exceed --warmup by 60 s at least')
    if a.seed < 0:
        raise ValueError(f'--seed must be >= 0, got {a.seed}')
    n_steps = 0.05 / a.step
    if abs(n_steps - round(n_steps)) > 1e-6:
        raise ValueError(f'--step {a.step:g} s must divide the LQG tick (0.05 s), e.g. 0.005 or 0.0005')
    ctrls = tuple(c.strip() for c in a.controllers.split(','))
    for c in ctrls:
        if c not in CONTROLLERS:
            raise ValueError(f'--controllers: {c!r} is not one of {", ".join(CONTROLLERS)}')
    if len(set(ctrls)) != len(ctrls):
        raise ValueError('--controllers: a controller is given twice')
    ant = str(a.antennas)
    if ant.strip().isdigit():
        n = int(ant)
        fleet = tuple(draw_fleet(config, n, np.random.SeedSequence(a.seed, spawn_key=(FLEET_STREAM,))))
        source = f'{n} drawn around {Path(config).name}'
    elif Path(ant).exists():
        fleet = tuple(folder_fleet(ant))
        source = f'folder {ant}'
    else:
        raise ValueError(f'--antennas {ant!r}: give a number of antennas to draw or a folder of params files')
    k = {} if a.torque_coefficient is None else {'torque_coefficient': a.torque_coefficient}
    dav = davenport_model(a.height, a.roughness, a.turbulence, a.length, **k)
    rec = record_model(a.length, **k)
    models = (rec, dav) if a.wind == 'record' else (dav, rec)
    return Settings(config=config, speeds=speeds, seeds=int(a.seeds), fleet=fleet, fleet_source=source,
                    fleet_seeds=int(a.fleet_seeds), models=models, duration_s=float(a.duration),
                    warmup_s=float(a.warmup), fleet_duration_s=float(a.fleet_duration), h_s=float(a.step),
                    design=a.design, seed=int(a.seed),
                    controllers=ctrls, spectrum_duration_s=float(a.spectrum_duration), tf_period_s=float(a.tf_period),
                    tf_settle_s=float(a.tf_settle), tf_periods=int(a.tf_periods))


def _load() -> list[float]:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:      # pragma: no cover
        return []


def run_study(st, out: Path, engine, progress: bool = True) -> dict:
    """Run the sweeps, write summary.json and the figures; returns the summary."""
    from gmrt_study.summary import summarize
    from gmrt_study.wind_study import n_runs, simulated_seconds, sweeps
    from gmrt_sweep import run_sweep
    sw = sweeps(st)
    t0 = time.perf_counter()
    load0 = _load()
    res = {}
    with engine.open(*dict.fromkeys(s.fn for s in sw.values())) as ex:    # imported before workers fork
        t_up = time.perf_counter() - t0
        out.mkdir(parents=True, exist_ok=True)       # only once the engine is up: a refused start leaves nothing
        # the frequency view's few long runs go alongside the others (a thread sharing the client)
        side = _Background(run_sweep, sw['frequency'], out / 'frequency', ex, progress=False) \
            if ex.kind == 'dask' else None
        names = (('margins', 'margins'), ('runs', 'runs')) + ((('frequency', 'frequency view'),) if side is None else ())
        try:
            for name, label in names:
                res[name] = run_sweep(sw[name], out / name, ex, progress=progress, label=f'wind study {label}')
        except BaseException:
            if side is not None:
                ex.cancel()               # stop the frequency view too; its saved rows stay
                side.join(quiet=True)
            raise
        if side is not None:
            res['frequency'] = side.join()
        workers, address, started = ex.workers, getattr(ex, 'address', ''), getattr(ex, 'start_method', '')
    wall = time.perf_counter() - t0
    summary = summarize(st, res['runs'].table, res['margins'].table, res['frequency'].table)
    summary['settings'] = _settings_dict(st)
    summary['timing'] = {'wall_s': wall, 'engine_start_s': t_up, 'engine': engine.kind, 'workers': workers,
                         'workers_started': started,
                         'scheduler': address, 'runs': n_runs(st), 'simulated_s': simulated_seconds(st),
                         'runs_ran_now': res['runs'].ran, 'runs_resumed': res['runs'].resumed,
                         'run_s_inside': sum(r.run_s for r in res.values()),
                         'loadavg_start': load0, 'loadavg_end': _load(), 'cpus': os.cpu_count()}
    _write_json(out / 'summary.json', summary)
    return summary


class _Background(threading.Thread):
    """A call in a thread whose result (or exception) `join` hands back."""

    def __init__(self, fn, *args, **kwargs):
        super().__init__(daemon=True)
        self.fn, self.args, self.kwargs = fn, args, kwargs
        self.result = self.error = None
        self.start()

    def run(self):
        try:
            self.result = self.fn(*self.args, **self.kwargs)
        except BaseException as exc:      # noqa: BLE001 - handed to the caller
            self.error = exc

    def join(self, quiet: bool = False):
        super().join()
        if self.error is not None and not quiet:
            raise self.error
        return self.result


def _settings_dict(st) -> dict:
    return {'config': st.config, 'speeds_kmh': list(st.speeds), 'seeds': st.seeds, 'fleet': st.fleet_source,
            'antennas': len(st.fleet), 'fleet_seeds': st.fleet_seeds, 'controllers': list(st.controllers),
            'main_wind': st.main.name, 'wind_models': [m.describe() for m in st.models],
            'duration_s': st.duration_s, 'warmup_s': st.warmup_s, 'record_s': st.duration_s - st.warmup_s,
            'fleet_duration_s': st.fleet_duration_s,
            'h_s': st.h_s, 'wind_dt_s': st.wind_dt_s, 'design': st.design, 'seed': st.seed,
            'tracking_rates_arcsec_s': {'sidereal': 15.0, 'fastest': 150.0},
            'spectrum_speed_kmh': st.spectrum_speed_kmh, 'spectrum_duration_s': st.spectrum_duration_s}


def _write_json(path: Path, obj) -> None:
    tmp = path.with_name(f'.{path.name}.tmp')
    tmp.write_text(json.dumps(obj, indent=1, allow_nan=False) + '\n')
    os.replace(tmp, path)


def table(summary: dict) -> str:
    """The summary as text: per controller and speed rms / p99 / peak, k, spec, ratios, worst antenna."""
    lines = []
    ctrls = list(summary['controllers'])
    speeds = sorted(summary['controllers'][ctrls[0]]['speeds'], key=float)
    st = summary['settings']
    lines.append(f'nominal antenna, {st["main_wind"]} wind, sidereal tracking, {st["seeds"]} gust seeds x '
                 f'{st["record_s"]:g} s per speed (arcsec: rms / p99 / peak)')
    lines.append('| controller | ' + ' | '.join(f'{v} km/h' for v in speeds) + ' | k ("/(km/h)^2) |')
    lines.append('|---|' + '---|' * (len(speeds) + 1))
    for c in ctrls:
        d = summary['controllers'][c]
        cells = [f'{d["speeds"][v]["rms_arcsec"]:.3g} / {d["speeds"][v]["p99_arcsec"]:.3g} / '
                 f'{d["speeds"][v]["peak_arcsec"]:.3g}' for v in speeds]
        k = d['k_arcsec_per_kmh2']
        lines.append(f'| {c} | ' + ' | '.join(cells) + f' | {k:.3g} |' if k is not None else ' | n/a |')
    v = summary['ratio_speed_kmh']
    lines.append('')
    for c, s in summary['spec'].items():
        lines.append(f'{c}: at {v:g} km/h rms {s["rms_arcsec"]:.3g}", p99 {s["p99_arcsec"]:.3g}", peak '
                     f'{s["peak_arcsec"]:.3g}" against the 60" specification: '
                     f'{"meets" if s["meets_rms"] else "FAILS"} it in rms'
                     + (f', reaches 60" rms at {s["rms_reaches_limit_at_kmh"]:.3g} km/h'
                        if s['rms_reaches_limit_at_kmh'] is not None else ''))
    if 'ratio_lqg_classical' in summary:
        lines.append(f'ratio LQG / classical (rms, {v:g} km/h): {summary["ratio_lqg_classical"]:.3g}'
                     + (f'; LQG + integral / classical: {summary["ratio_lqg_integral_classical"]:.3g}'
                        if 'ratio_lqg_integral_classical' in summary else '')
                     + '; published (LMT, PI rate loop + LQG position loop): 0.5')
    for c, w in summary['fleet']['worst'].items():
        lines.append(f'fleet, {c}: worst antenna {w["antenna"]} ({w["rms_arcsec"]:.3g}" rms at {v:g} km/h, '
                     f'{w["ratio_to_nominal"]:.3f} x nominal); lowest phase margin {w["lowest_phase_margin_antenna"]} '
                     f'({w["lowest_phase_margin_deg"]:.1f} deg)')
    t = summary['timing']
    lines.append(f'{t["runs"]} runs ({t["simulated_s"] / 3600:.1f} h simulated) in {t["wall_s"]:.0f} s on '
                 f'{t["workers"]} {t["engine"]} worker(s); load average {t["loadavg_start"]} -> {t["loadavg_end"]}')
    return '\n'.join(lines)


def main(argv=None) -> int:
    from gmrt_common.params import ParamError
    from gmrt_study.fleet import FleetError
    from gmrt_sweep import Interrupted, SweepError, engine_from_args
    ap = build_parser()
    a = ap.parse_args(argv)
    try:
        st = settings_from_args(a)
        engine = engine_from_args(a)
        out = Path(a.out)
        if out.exists() and not out.is_dir():
            raise ValueError(f'--out {out}: a file is there; give a folder')
    except (ValueError, FleetError, ParamError, SweepError) as exc:
        print(f'{PROG}: {exc}', file=sys.stderr)
        return 2

    def _term(signum, frame):
        raise KeyboardInterrupt
    old = signal.signal(signal.SIGTERM, _term)
    try:
        summary = run_study(st, out, engine)
        if not a.no_figures:
            from gmrt_study.plots import write_figures
            from gmrt_sweep import read_results
            write_figures(summary, read_results(out / 'frequency'), out)
    except Interrupted as exc:
        print(f'{PROG}: {exc}', file=sys.stderr)
        return 130
    except SweepError as exc:
        print(f'{PROG}: {exc}', file=sys.stderr)
        return 1
    finally:
        signal.signal(signal.SIGTERM, old)
    if a.json:
        print(json.dumps(summary, indent=1))
    else:
        print(table(summary))
    sat = {c: d['drive_saturates_kmh'] for c, d in summary['controllers'].items() if d['drive_saturates_kmh']}
    if sat:
        print(f'{PROG}: note: the drive runs into its current limit more than 1 % of the time at '
              + '; '.join(f'{c}: {", ".join(f"{v:g}" for v in vs)} km/h' for c, vs in sat.items())
              + ' (left out of the k fit)', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
