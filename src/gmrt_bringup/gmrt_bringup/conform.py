"""`gmrt conform [--name NAME] [--rows ROWS] [--keep DIR] -- COMMAND...`: a controller's conformance battery.

Starts the controller COMMAND beside a graph (each run on a ROS domain of its
own, ROS_DOMAIN_ID set for the command; the controller publishes NAME/demand)
and runs the battery of issue 11, then prints a pass/fail table with the reason
of every failure and exits 1 on any failure (2: bad arguments):

========================  ==================================================================
row                       run and check
========================  ==================================================================
step                      1 deg position step, lockstep, 20 s: NAME answers every tick of its
                          period, the dish reaches 0.9 deg, no safety event
late start                the same run, the controller started only after the graph waits
                          for it: the graph waits, then runs normally
off-grid stamps           no NAME/demand rejected for an off-grid stamp (all lockstep runs)
early stamps              no NAME/demand rejected for an early stamp (all lockstep runs)
NaN                       no NAME/demand rejected for its value (NaN, Inf, beyond the DAC)
tracking                  sidereal ramp from a steady start: the error settles below 60 arcsec
swap                      NAME -> position_loop -> NAME: both transfers bumpless (< 0.1 V)
kill                      NAME killed (SIGKILL) mid-run: the drive's safe stop ramps the demand
                          to 0 V and latches; gmrt up reports it (the graph's part of the deal)
late answers (real time)  the step in real time: the fraction of NAME's demands past their
                          deadline (one exchange interval) at most --late-max (default 5 %)
========================  ==================================================================

The lockstep rows are exact and do not depend on the machine; the real-time row
does (its reason gives the measured fraction and the load average).
"""
from __future__ import annotations

import argparse
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

__all__ = ['main', 'ROWS']

ROOT = Path(os.environ.get('GMRT_ROOT', Path(__file__).resolve().parents[3]))
SCEN = ROOT / 'config' / 'scenarios'

ROWS = ('step', 'late start', 'off-grid stamps', 'early stamps', 'NaN', 'tracking', 'swap', 'kill',
        'late answers (real time)')
#: the run each row is judged on
RUN_OF = {'step': 'step', 'late start': 'step', 'off-grid stamps': 'lockstep', 'early stamps': 'lockstep',
          'NaN': 'lockstep', 'tracking': 'tracking', 'swap': 'swap', 'kill': 'kill',
          'late answers (real time)': 'realtime'}
ARCSEC = math.pi / 180 / 3600
#: an outside controller's period (position_loop.T) and the DAC range of the demand
PERIOD_NS, DAC_RANGE = 100_000_000, 10.0


class Run:
    """One `gmrt up` run with the controller beside it: exit code, console, bag."""

    def __init__(self, name: str, rc: int, console: str, bag: dict | None, problem: str = ''):
        self.name, self.rc, self.console, self.bag, self.problem = name, rc, console, bag, problem

    def events(self, kind: str | None = None, topic: str | None = None) -> list[tuple[str, str, int]]:
        ev = (self.bag or {}).get('events')
        if ev is None:
            return []
        out = []
        for k, tp, r, n in zip(ev['kind'], ev['topic'], ev['reason'], ev['count']):
            if (kind is None or k == kind) and (topic is None or tp == topic):
                out.append((str(k), str(r), int(n)))
        return out


def _scenario(out: Path, base: str, name: str, **changes) -> Path:
    d = yaml.safe_load((SCEN / base).read_text())
    d['params'] = str((SCEN / d['params']).resolve())
    graph = changes.pop('graph', {})
    d.update(changes)
    d['graph'] = {**d.get('graph', {}), **graph}
    d['name'] = f'conform_{d["name"]}'
    ctl = list(d['graph'].get('controllers', ['position_loop', 'lqg']))
    if name not in ctl:
        ctl.append(name)
    d['graph']['controllers'] = ctl
    path = out / f'{d["name"]}.yaml'
    path.write_text(yaml.safe_dump(d, sort_keys=False))
    return path


class Battery:
    def __init__(self, command: list[str], name: str, out: Path, startup_timeout: float, late_max: float,
                 log=print):
        self.command, self.name, self.out = command, name, out
        self.startup_timeout, self.late_max, self.log = startup_timeout, late_max, log
        self.topic = f'{name}/demand'

    # ------------------------------------------------------------------ runs
    def run(self, label: str, scenario: Path, *up_args, kill_after: float | None = None,
            start_after_wait: bool = True) -> Run:
        """`gmrt up` on a reserved domain; the controller started once the graph waits for it (or at once)."""
        from gmrt_bringup.bag import read_bag
        from gmrt_common.domain import reserve
        bag = self.out / label
        logf = self.out / f'{label}.controller.log'
        with reserve(None, f'gmrt conform {label} (pid {os.getpid()})') as lock:
            env = {**os.environ, 'ROS_DOMAIN_ID': str(lock.domain)}
            up = subprocess.Popen([sys.executable, '-m', 'gmrt_analysis.cli', 'up', str(scenario), '--domain',
                                   str(lock.domain), '--record', str(bag), '--allow-faults', '--startup-timeout',
                                   str(self.startup_timeout), '--run-dir', str(self.out / f'{label}.logs'),
                                   *map(str, up_args)],
                                  stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True, cwd=ROOT, env=env)
            lines: list[str] = []
            ctl = None
            t_nodes = None
            try:
                for line in up.stderr:
                    lines.append(line)
                    if ctl is None and (f"waiting for the controller '{self.name}'" in line or not start_after_wait
                                        and 'ROS domain' in line):
                        with open(logf, 'w') as fh:
                            ctl = subprocess.Popen(self.command, env=env, stdout=fh, stderr=subprocess.STDOUT,
                                                   start_new_session=True)
                    if 'nodes up' in line:
                        t_nodes = time.monotonic()
                        if kill_after is not None and ctl is not None:
                            self._kill_later(ctl, kill_after)
                rc = up.wait()
            finally:
                if up.poll() is None:
                    up.send_signal(signal.SIGINT)
                    up.wait(timeout=120)
                if ctl is not None and ctl.poll() is None:
                    ctl.send_signal(signal.SIGINT)
                    try:
                        ctl.wait(timeout=20)
                    except subprocess.TimeoutExpired:
                        ctl.kill()
                        ctl.wait()
        console = ''.join(lines)
        problem = ''
        if ctl is None:
            problem = 'gmrt up did not get to start the controller'
        elif ctl.returncode not in (0, -signal.SIGINT, -signal.SIGKILL, 130) and kill_after is None:
            problem = f'the controller exited with status {ctl.returncode} (its output: {logf})'
        try:
            data = read_bag(bag) if bag.exists() else None
        except Exception as exc:   # noqa: BLE001 - the row says it
            data, problem = None, problem or f'its bag is unreadable ({exc})'
        del t_nodes
        return Run(label, rc, console, data, problem)

    @staticmethod
    def _kill_later(proc, delay: float) -> None:
        import threading

        def kill():
            time.sleep(delay)
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
        threading.Thread(target=kill, daemon=True).start()

    # ---------------------------------------------------------------- checks
    def _basic(self, r: Run) -> str:
        """'' if the run went through with the controller answering every tick; else why not."""
        if 'did not appear' in r.console:
            return (f'{self.name} did not appear within {self.startup_timeout:g} s (nothing published '
                    f'{self.topic})')
        stops = r.events('safe_stop')
        if stops:
            return f'safe stop: {stops[0][1]}' + (f'; {r.problem}' if r.problem else '')
        if r.problem:
            return r.problem
        if r.bag is None:
            return f'no bag (gmrt up exit {r.rc}): ' + _last_line(r.console)
        if r.rc not in (0, 3):
            return f'gmrt up exit {r.rc}: ' + _last_line(r.console)
        d = r.bag.get(self.topic)
        ad = r.bag.get('drive/applied_demand')
        if d is None or not len(d['t']):
            return f'{self.topic} not in the bag: {self.name} published nothing'
        if ad is not None:
            period = 0.1
            ticks = {round(t / period) for t in ad['t'] if abs(t / period - round(t / period)) < 1e-6}
            got = {round(t / period) for t in d['t']}
            missing = sorted(ticks - got)
            if missing:
                return f'{len(missing)} of {len(ticks)} ticks unanswered (first at {missing[0] * period:.1f} s)'
        return ''

    def _rejected(self, runs: list[Run], words: tuple[str, ...], recorded=None) -> str:
        """Why NAME's demands broke a rule: from the recorded NAME/demand (`recorded(t_ns, value)` gives the
        reason a message breaks the rule, exact) and from the drive's rejection events naming `words`."""
        n, first = 0, ''
        for r in runs:
            d = (r.bag or {}).get(self.topic)
            if recorded is not None and d is not None:
                for t, v in zip(d['t'], d['demand']):
                    why = recorded(int(round(float(t) * 1e9)), float(v))
                    if why:
                        n += 1
                        first = first or f'{r.name}: {why}'
        if n:
            return f'{n} demand(s) of {self.topic} break the rule; first: {first}'
        for r in runs:
            for _, reason, count in r.events('rejected', self.topic):
                if any(w in reason for w in words):
                    n += count
                    first = first or f'{r.name}: {reason}'
        return f'the drive rejected {n} demand(s); first: {first}' if n else ''

    def step_row(self, r: Run) -> str:
        why = self._basic(r)
        if why:
            return why
        ps = r.bag['plant/state']
        ref = math.radians(1.0)
        th = np.asarray(ps['theta_c'], float)
        e0, e1 = abs(ref - th[0]), abs(ref - th[-1])
        if not (th.max() >= 0.9 * ref and e1 < 0.5 * e0):
            return (f'the dish did not go to the 1 deg reference: at most {math.degrees(th.max()):.3f} deg, error '
                    f'{math.degrees(e1):.3f} deg at the end ({math.degrees(e0):.3f} deg at the start)')
        return ''

    def late_start_row(self, r: Run) -> str:
        if f"waiting for the controller '{self.name}'" not in r.console:
            return 'the graph did not wait for the controller (it was up before the graph)'
        return self._basic(r)

    def tracking_row(self, r: Run) -> str:
        why = self._basic(r)
        if why:
            return why
        ps, ref = r.bag['plant/state'], r.bag['command/reference']
        t = np.asarray(ps['t'])
        rt, rp = np.asarray(ref['t']), np.asarray(ref['position'])
        err = np.interp(t, rt, rp) - np.asarray(ps['theta_c'])
        tail = np.abs(err[t >= t[-1] - 5.0]).max() / ARCSEC
        if not tail < 60.0:
            return f'tracking error {tail:.1f} arcsec over the last 5 s (at most 60)'
        return ''

    def swap_row(self, r: Run, swaps: tuple[float, ...]) -> str:
        why = self._basic(r)
        if why and not why.startswith(('1 of', '2 of')):   # the ticks another controller drove
            return why
        ad = r.bag['drive/applied_demand']
        t, v, who = np.asarray(ad['t']), np.asarray(ad['demand'], float), list(ad['controller'])
        worst, where = 0.0, None
        for ts in swaps:
            k = int(np.argmin(np.abs(t - ts)))
            if k == 0 or who[k] == who[k - 1]:
                return f'no swap at {ts:g} s in drive/applied_demand'
            jump = abs(v[k] - v[k - 1])
            if jump > worst:
                worst, where = jump, (ts, who[k - 1], who[k])
        if worst > 0.1:
            return f'{where[1]} -> {where[2]} at {where[0]:g} s: the demand jumps {worst:.3f} V (at most 0.1 V)'
        return ''

    def kill_row(self, r: Run) -> str:
        if r.bag is None:
            return f'no bag (gmrt up exit {r.rc})'
        ad = r.bag['drive/applied_demand']
        who = list(ad['controller'])
        if 'safe_stop' not in who:
            return 'no safe stop after the controller was killed'
        k = who.index('safe_stop')
        level = np.asarray(ad['demand'][k:], float)
        if set(who[k:]) != {'safe_stop'}:
            return 'the safe stop did not latch'
        if level[-1] != 0.0:
            return f'the demand ended at {level[-1]:.3f} V, not 0 V'
        if 'SAFETY safe_stop' not in r.console:
            return 'gmrt up did not report the safe stop'
        return ''

    def realtime_row(self, r: Run) -> str:
        why = self._basic(r)
        if why and not why.startswith('safe stop'):
            return why
        ad = r.bag['drive/applied_demand']
        mine = [i for i, c in enumerate(ad['controller']) if c == self.name]
        if not mine:
            return f'{self.name} never drove the loop in real time'
        late = int(np.sum(np.asarray(ad['late'])[mine]))
        frac = late / len(mine)
        load = os.getloadavg()[0]
        worst = float(np.max(np.asarray(ad['lateness'])[mine])) * 1e3
        text = (f'{late} of {len(mine)} demands late ({100 * frac:.1f} %, at most {100 * self.late_max:g} %; worst '
                f'{worst:.1f} ms; load average {load:.1f})')
        return text if frac > self.late_max else 'measured: ' + text

    # ----------------------------------------------------------------- battery
    def runs_for(self, rows: list[str]) -> dict[str, Run]:
        need = {RUN_OF[r] for r in rows}
        if 'lockstep' in need:
            need |= {'step'}
        out = self.out
        runs: dict[str, Run] = {}
        plan = [
            ('step', lambda: self.run('step', _scenario(out, 'position_step.yaml', self.name, controller=self.name,
                                                        duration=20.0), '--fast')),
            ('tracking', lambda: self.run('tracking', _scenario(
                out, 'sidereal_wind.yaml', self.name, controller=self.name, duration=30.0, wind=None,
                graph={'nodes': ['plant', 'drive', 'position_loop', 'lqg', 'command_source']}), '--fast')),
            ('swap', lambda: self.run('swap', _scenario(
                out, 'position_step.yaml', self.name, controller=self.name, duration=20.0,
                switches=[{'t': 6.0, 'controller': 'position_loop'}, {'t': 12.0, 'controller': self.name}]), '--fast')),
            ('kill', lambda: self.run('kill', _scenario(out, 'position_step.yaml', self.name, controller=self.name,
                                                        duration=20.0, graph={'input_timeout': 1.0, 'pace': 2.0}),
                                      kill_after=3.0)),
            ('realtime', lambda: self.run('realtime', _scenario(out, 'position_step.yaml', self.name,
                                                                controller=self.name, duration=10.0),
                                          '--realtime')),
        ]
        for key, go in plan:
            if key in need:
                self.log(f'conform: run {key} ...')
                runs[key] = go()
        return runs

    def judge(self, rows: list[str], runs: dict[str, Run]) -> list[tuple[str, bool, str]]:
        lock = [runs[k] for k in ('step', 'tracking', 'swap') if k in runs]
        out = []
        for row in rows:
            if row == 'step':
                why = self.step_row(runs['step'])
            elif row == 'late start':
                why = self.late_start_row(runs['step'])
            elif row == 'off-grid stamps':
                why = self._basic(runs['step']) if runs['step'].bag is None else self._rejected(
                    lock, ('off-grid',), lambda t, v: f'stamp {t / 1e9:.6f} s is not on the {PERIOD_NS / 1e9:g} s '
                                                      f'grid' if t % PERIOD_NS else '')
            elif row == 'early stamps':
                why = self._basic(runs['step']) if runs['step'].bag is None else self._rejected(lock, ('early',))
            elif row == 'NaN':
                why = self._basic(runs['step']) if runs['step'].bag is None else self._rejected(
                    lock, ('NaN', 'Inf', 'outside', 'not a number'),
                    lambda t, v: '' if math.isfinite(v) and abs(v) <= DAC_RANGE else
                    f'demand {v!r} at {t / 1e9:.4f} s (finite, within +-{DAC_RANGE:g} V)')
            elif row == 'tracking':
                why = self.tracking_row(runs['tracking'])
            elif row == 'swap':
                why = self.swap_row(runs['swap'], (6.0, 12.0))
            elif row == 'kill':
                why = self.kill_row(runs['kill'])
            else:
                why = self.realtime_row(runs['realtime'])
            out.append((row, not why or why.startswith('measured: '), why))
        return out


def _last_line(text: str) -> str:
    lines = [ln.strip() for ln in text.strip().splitlines() if ln.strip()]
    return lines[-1] if lines else '(no output)'


def format_table(rows: list[tuple[str, bool, str]]) -> str:
    w = max(len(r[0]) for r in rows)
    lines = [f'{"row":<{w}}  result  reason', '-' * (w + 40)]
    lines += [f'{name:<{w}}  {"pass" if ok else "FAIL":<6}  {why}' for name, ok, why in rows]
    return '\n'.join(lines)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    cmd = argv[argv.index('--') + 1:] if '--' in argv else []
    own = argv[:argv.index('--')] if '--' in argv else argv
    ap = argparse.ArgumentParser(prog='gmrt conform', description=__doc__.split('\n\n')[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog='rows:\n' + '\n'.join(__doc__.split('\n\n')[2:4]) +
                                        '\n\nexit status: 0 every row passed, 1 a row failed, 2 bad arguments')
    ap.add_argument('--name', default='mine', help='the controller\'s name: it publishes NAME/demand (default mine)')
    ap.add_argument('--rows', help=f'comma-separated rows to run (default all: {", ".join(ROWS)})')
    ap.add_argument('--keep', metavar='DIR', help='keep the scenarios, bags and logs here')
    ap.add_argument('--startup-timeout', type=float, default=30.0, metavar='S',
                    help='how long the graph waits for the controller (default 30 s)')
    ap.add_argument('--late-max', type=float, default=0.05, metavar='F',
                    help='real time: the largest fraction of late demands that passes (default 0.05)')
    args = ap.parse_args(own)
    if not cmd:
        print('gmrt conform: give the controller command after --, e.g. '
              '`gmrt conform -- python3 examples/outside_controller/g2_controller.py`', file=sys.stderr)
        return 2
    if not args.name.isidentifier():
        print(f'gmrt conform: --name {args.name!r} is not a name (letters, digits, _)', file=sys.stderr)
        return 2
    rows = list(ROWS) if not args.rows else [r.strip() for r in args.rows.split(',') if r.strip()]
    unknown = [r for r in rows if r not in ROWS]
    if unknown:
        print(f'gmrt conform: unknown row {unknown[0]!r}; rows are: {", ".join(ROWS)}', file=sys.stderr)
        return 2
    tmp = None if args.keep else tempfile.TemporaryDirectory(prefix='gmrt-conform-')
    out = Path(args.keep or tmp.name)
    out.mkdir(parents=True, exist_ok=True)
    bat = Battery(cmd, args.name, out, args.startup_timeout, args.late_max,
                  log=lambda s: print(s, file=sys.stderr, flush=True))
    try:
        runs = bat.runs_for(rows)
        table = bat.judge(rows, runs)
    except KeyboardInterrupt:
        print('gmrt conform: interrupted', file=sys.stderr)
        return 130
    finally:
        if tmp is not None:
            tmp.cleanup()
    print(f'conformance of `{" ".join(cmd)}` as controller {args.name!r}:')
    print(format_table(table))
    failed = sum(not ok for _, ok, _ in table)
    print(f'\n{len(table) - failed} of {len(table)} rows passed' + (f'; kept in {out}' if args.keep else ''))
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main())
