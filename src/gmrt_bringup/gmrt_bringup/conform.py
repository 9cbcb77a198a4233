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
rejected demands          the drive rejected no NAME/demand for any reason (a wrong `controller`
                          field, a duplicate stamp, ...; all lockstep runs): the first reason quoted
tracking                  sidereal ramp from a steady start: the error settles below 60 arcsec
swap                      NAME -> position_loop -> NAME: both transfers bumpless (< 0.1 V)
kill                      NAME killed (SIGKILL) mid-run: the drive's safe stop ramps the demand
                          to 0 V and latches; gmrt up reports it (the graph's part of the deal)
late answers (real time)  the step in real time: no safe stop, a NAME/demand for every tick of its
                          period, and the fraction of them past their deadline (one exchange
                          interval) at most --late-max (default 5 %)
========================  ==================================================================

A row whose evidence is missing (no NAME/demand in its runs) fails with that
reason: it does not pass vacuously. The lockstep rows are exact and do not depend on the machine; the real-time row
does (its reason gives the measured fraction and the load average).

A controller that exits before it has published NAME/demand stops the battery
at once: one line with its exit status, when it exited and its last output
line, exit 1. Ctrl-C or SIGTERM stops the runs and removes the temporary
directory (exit 130 / 143).
"""
from __future__ import annotations

import argparse
import math
import os
import queue
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import yaml

__all__ = ['main', 'ROWS']

ROOT = Path(os.environ.get('GMRT_ROOT', Path(__file__).resolve().parents[3]))
SCEN = ROOT / 'config' / 'scenarios'

ROWS = ('step', 'late start', 'off-grid stamps', 'early stamps', 'NaN', 'rejected demands', 'tracking', 'swap',
        'kill', 'late answers (real time)')
#: the run each row is judged on
RUN_OF = {'step': 'step', 'late start': 'step', 'off-grid stamps': 'lockstep', 'early stamps': 'lockstep',
          'NaN': 'lockstep', 'rejected demands': 'lockstep', 'tracking': 'tracking', 'swap': 'swap', 'kill': 'kill',
          'late answers (real time)': 'realtime'}
ARCSEC = math.pi / 180 / 3600
#: an outside controller's period (position_loop.T) and the DAC range of the demand
PERIOD_NS, DAC_RANGE = 100_000_000, 10.0


class Run:
    """One `gmrt up` run with the controller beside it: exit code, console, bag."""

    def __init__(self, name: str, rc: int, console: str, bag: dict | None, problem: str = '',
                 never_published: bool = False):
        self.name, self.rc, self.console, self.bag, self.problem = name, rc, console, bag, problem
        #: the controller exited before it published its demand (nothing else can be judged)
        self.never_published = never_published

    def events(self, kind: str | None = None, topic: str | None = None) -> list[tuple[str, str, int]]:
        ev = (self.bag or {}).get('events')
        if ev is None:
            return []
        out = []
        for k, tp, r, n in zip(ev['kind'], ev['topic'], ev['reason'], ev['count']):
            if (kind is None or k == kind) and (topic is None or tp == topic):
                out.append((str(k), str(r), int(n)))
        return out


def _scenario(out: Path, label: str, base: str, name: str, **changes) -> Path:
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
    path = out / f'{label}.yaml'
    path.write_text(yaml.safe_dump(d, sort_keys=False))
    return path


class Battery:
    def __init__(self, command: list[str], name: str, out: Path, startup_timeout: float, late_max: float,
                 log=print, keep: bool = False):
        self.command, self.name, self.out, self.keep = command, name, out, keep
        self.startup_timeout, self.late_max, self.log = startup_timeout, late_max, log
        self.topic = f'{name}/demand'
        #: set when the battery cannot go on (the controller exited before it published): the one line to print
        self.fatal = ''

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
            t_started = None          # wall time the controller was started
            exited = None             # (status, wall s after its start) once it has exited
            published = False         # gmrt up saw its demand topic
            start_error = ''
            got: queue.Queue = queue.Queue()

            def read():
                for ln in up.stderr:
                    got.put(ln)
                got.put(None)
            threading.Thread(target=read, daemon=True).start()
            try:
                while True:
                    try:
                        line = got.get(timeout=0.1)
                    except queue.Empty:
                        line = ''
                    if line is None:
                        break
                    if line:
                        lines.append(line)
                    if line and ctl is None and not start_error and (
                            f"waiting for the controller '{self.name}'" in line
                            or not start_after_wait and 'ROS domain' in line):
                        try:
                            with open(logf, 'w') as fh:
                                ctl = subprocess.Popen(self.command, env=env, stdout=fh, stderr=subprocess.STDOUT,
                                                       stdin=subprocess.DEVNULL, start_new_session=True)
                            t_started = time.monotonic()
                        except OSError as exc:
                            start_error = f'the controller command could not be started: {exc.strerror or exc}'
                            up.send_signal(signal.SIGINT)
                    if line and f"controller '{self.name}' is up" in line:
                        published = True
                    if line and 'nodes up' in line and kill_after is not None and ctl is not None:
                        self._kill_later(ctl, kill_after)
                    if ctl is not None and exited is None and ctl.poll() is not None:
                        exited = (ctl.returncode, time.monotonic() - t_started)
                        if not published and up.poll() is None:
                            up.send_signal(signal.SIGINT)    # nothing to wait for: stop the graph now
                rc = up.wait()
            finally:
                if up.poll() is None:
                    up.send_signal(signal.SIGINT)
                    try:
                        up.wait(timeout=120)
                    except subprocess.TimeoutExpired:
                        up.kill()
                        up.wait()
                if ctl is not None and ctl.poll() is None:
                    try:
                        os.killpg(ctl.pid, signal.SIGINT)
                    except ProcessLookupError:
                        pass
                    try:
                        ctl.wait(timeout=20)
                    except subprocess.TimeoutExpired:
                        try:
                            os.killpg(ctl.pid, signal.SIGKILL)
                        except ProcessLookupError:
                            pass
                        ctl.wait()
        console = ''.join(lines)
        problem = ''
        never = False
        if start_error:
            problem, never = start_error, True
        elif ctl is None:
            problem = 'gmrt up did not get to start the controller: ' + _last_line(console)
        elif exited is not None and not published:
            never = True
            problem = (f'the controller exited with status {exited[0]}, {exited[1]:.1f} s after it was started, '
                       f'before it published {self.topic}; ' + self._output(logf))
        elif ctl.returncode not in (0, -signal.SIGINT, -signal.SIGKILL, 130) and kill_after is None:
            problem = f'the controller exited with status {ctl.returncode} (its output: {logf})'
        try:
            data = read_bag(bag) if bag.exists() else None
        except Exception as exc:   # noqa: BLE001 - the row says it
            data, problem = None, problem or f'its bag is unreadable ({exc})'
        if problem and not never and exited is not None and data is not None and data.get(self.topic):
            problem += f'; its last demand was for {float(data[self.topic]["t"][-1]):.3f} s of sim time'
        return Run(label, rc, console, data, problem, never)

    def _output(self, logf: Path) -> str:
        """Where the controller's output is (with --keep), or its last line (the file goes with the temp dir)."""
        try:
            text = logf.read_text(errors='replace')
        except OSError:
            text = ''
        last = _last_line(text) if text.strip() else ''
        if self.keep:
            return f'its output: {logf}' + (f' (last line: {last})' if last else ' (empty)')
        return f'its last output line: {last}' if last else 'it printed nothing'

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

    def _no_evidence(self, runs: list[Run]) -> str:
        """'' if NAME published a demand in one of `runs`; else why a row judged on them has nothing to judge."""
        if any(len(((r.bag or {}).get(self.topic) or {}).get('t', ())) for r in runs):
            return ''
        names = ', '.join(r.name for r in runs) or 'no run'
        first = next((self._basic(r) for r in runs if self._basic(r)), '')
        return f'no evidence: no demand on {self.topic} in this run ({names})' + (f'; {first}' if first else '')

    def _rejected(self, runs: list[Run], words: tuple[str, ...] | None, recorded=None) -> str:
        """Why NAME's demands broke a rule: from the recorded NAME/demand (`recorded(t_ns, value)` gives the
        reason a message breaks the rule, exact) and from the drive's rejection events naming `words` (None:
        any reason). No NAME/demand in `runs` at all: no evidence, a failure."""
        missing = self._no_evidence(runs)
        if missing:
            return missing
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
                if words is None or any(w in reason for w in words):
                    n += count
                    first = first or f'{r.name}: {reason}'
            if words is None and not r.events('rejected', self.topic):
                k, why = _console_rejections(r.console, self.topic)   # gmrt up's summary, if /events missed it
                if k:
                    n += k
                    first = first or f'{r.name}: {why}'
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
        if r.bag is None or 'drive/applied_demand' not in r.bag:
            return self._basic(r) or f'no drive/applied_demand in the bag (gmrt up exit {r.rc})'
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
        """The fraction of NAME's own demands that missed their deadline: of the ticks of NAME's period at which
        it drove the loop (each answered: :meth:`_basic`), those whose answer the drive flagged late
        (AppliedDemand.late: lateness past one exchange interval). drive/applied_demand has a message for every
        base tick and one for every answer applied after its tick began: not a count of NAME's demands.
        A run that ended in a safe stop (a lost controller) or with fewer NAME/demand than ticks of its period
        fails, with the counts: the applied ticks alone would count no late answer for the demands never sent."""
        ad = (r.bag or {}).get('drive/applied_demand')
        sent = len(((r.bag or {}).get(self.topic) or {}).get('t', ()))
        if ad is None:
            return self._basic(r) or f'no drive/applied_demand in the bag (gmrt up exit {r.rc})'
        t_ad = np.round(np.asarray(ad['t'], float) * 1e9).astype(np.int64)
        who = np.asarray(ad['controller'], dtype=object)
        ticks = len({int(t) for t in t_ad if t % PERIOD_NS == 0})           # every tick of its period in the run
        counts = f'{sent} {self.topic} for {ticks} ticks of its period'
        stop = who == 'safe_stop'
        if stop.any():
            return (f'safe stop at {t_ad[int(np.argmax(stop))] / 1e9:.2f} s (lost controller): {counts}; '
                    f'nothing to measure')
        why = self._basic(r)
        if why:
            return why + (f' ({counts})' if why.startswith('safe stop') else '')
        mine = who == self.name
        if not mine.any():
            return f'{self.name} never drove the loop in real time'
        n = len({int(t) for t in t_ad[mine] if t % PERIOD_NS == 0})        # NAME's ticks while it drove
        if sent < ticks:
            return (f'only {sent} {self.topic} for {ticks} ticks of its period (the drive applied {n} ticks of '
                    f'{self.name}); late answers cannot be counted')
        late = int(np.sum(np.asarray(ad['late'], bool) & mine))          # one message per late answer
        frac = late / max(n, 1)
        load = os.getloadavg()[0]
        worst = float(np.max(np.asarray(ad['lateness'], float)[mine])) * 1e3
        text = (f'{late} of {n} demands late ({100 * frac:.1f} %, at most {100 * self.late_max:g} %; worst '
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
            ('step', lambda: self.run('step', _scenario(out, 'step', 'position_step.yaml', self.name, controller=self.name,
                                                        duration=20.0), '--fast')),
            ('tracking', lambda: self.run('tracking', _scenario(
                out, 'tracking', 'sidereal_wind.yaml', self.name, controller=self.name, duration=30.0, wind=None,
                graph={'nodes': ['plant', 'drive', 'position_loop', 'lqg', 'command_source']}), '--fast')),
            ('swap', lambda: self.run('swap', _scenario(
                out, 'swap', 'position_step.yaml', self.name, controller=self.name, duration=20.0,
                switches=[{'t': 6.0, 'controller': 'position_loop'}, {'t': 12.0, 'controller': self.name}]), '--fast')),
            ('kill', lambda: self.run('kill', _scenario(out, 'kill', 'position_step.yaml', self.name, controller=self.name,
                                                        duration=20.0, graph={'input_timeout': 1.0, 'pace': 2.0}),
                                      kill_after=3.0)),
            ('realtime', lambda: self.run('realtime', _scenario(out, 'realtime', 'position_step.yaml', self.name,
                                                                controller=self.name, duration=10.0),
                                          '--realtime')),
        ]
        for key, go in plan:
            if key in need:
                self.log(f'conform: run {key} ...')
                runs[key] = go()
                if runs[key].never_published:       # nothing of it can be judged, and the next runs alike
                    self.fatal = f'{self.name}: {runs[key].problem}'
                    break
        return runs

    def judge(self, rows: list[str], runs: dict[str, Run]) -> list[tuple[str, bool, str]]:
        lock = [runs[k] for k in ('step', 'tracking', 'swap') if k in runs]
        out = []
        for row in rows:
            try:
                why = self._judge_row(row, runs, lock)
            except KeyError as exc:           # a topic the run's bag lacks (the run broke off)
                run = runs.get(RUN_OF[row] if RUN_OF[row] != 'lockstep' else 'step')
                why = (f'{exc.args[0]} is not in the bag of the {RUN_OF[row]} run'
                       + (f' (gmrt up exit {run.rc}: {_last_line(run.console)})' if run is not None else ''))
            out.append((row, not why or why.startswith('measured: '), why))
        return out

    def _judge_row(self, row: str, runs: dict[str, Run], lock: list[Run]) -> str:
        """'' if `row` passes, 'measured: ...' if it passes with a figure, else why it fails."""
        step = runs.get('step')
        if row == 'step':
            return self.step_row(step)
        if row == 'late start':
            return self.late_start_row(step)
        if row in ('off-grid stamps', 'early stamps', 'NaN') and step.bag is None:
            return self._basic(step)
        if row == 'off-grid stamps':
            return self._rejected(lock, ('off-grid',), lambda t, v: f'stamp {t / 1e9:.6f} s is not on the '
                                  f'{PERIOD_NS / 1e9:g} s grid' if t % PERIOD_NS else '')
        if row == 'early stamps':
            return self._rejected(lock, ('early',))
        if row == 'NaN':
            return self._rejected(lock, ('NaN', 'Inf', 'outside', 'not a number'),
                                  lambda t, v: '' if math.isfinite(v) and abs(v) <= DAC_RANGE else
                                  f'demand {v!r} at {t / 1e9:.4f} s (finite, within +-{DAC_RANGE:g} V)')
        if row == 'rejected demands':
            return self._rejected(lock, None)
        if row == 'tracking':
            return self.tracking_row(runs['tracking'])
        if row == 'swap':
            return self.swap_row(runs['swap'], (6.0, 12.0))
        if row == 'kill':
            return self.kill_row(runs['kill'])
        return self.realtime_row(runs['realtime'])

def _console_rejections(console: str, topic: str) -> tuple[int, str]:
    """(count, last reason) of the drive's rejections of `topic` in gmrt up's summary (its console)."""
    import re
    n, why = 0, ''
    for line in console.splitlines():
        m = re.match(rf'^\s*drive\s+{re.escape(topic)}\s+(\d+)\s*$', line)
        if m:
            n += int(m.group(1))
        m = re.match(r'^\s*last reason at drive: (.*)$', line)
        if m and topic in m.group(1):
            why = m.group(1).strip()
    return n, why or f'{n} rejected (gmrt up\'s summary)'


def _last_line(text: str) -> str:
    lines = [ln.strip() for ln in text.strip().splitlines() if ln.strip()]
    return lines[-1] if lines else '(no output)'


def format_table(rows: list[tuple[str, bool, str]]) -> str:
    w = max(len(r[0]) for r in rows)
    lines = [f'{"row":<{w}}  result  reason', '-' * (w + 40)]
    lines += [f'{name:<{w}}  {"pass" if ok else "FAIL":<6}  {why}' for name, ok, why in rows]
    return '\n'.join(lines)


class _Stopped(Exception):
    """SIGTERM / SIGHUP / SIGINT of `gmrt conform`: the runs stop, the temporary directory goes."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _number(text: str, option: str, ok, rule: str, example: str) -> tuple[float | None, str]:
    """(value, '') or (None, the one line refusing it)."""
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if math.isfinite(v) and ok(v):
        return v, ''
    return None, f'{option} must be {rule}, got {text!r}; e.g. {option} {example}'


def parse_rows(text: str | None) -> tuple[list[str], str]:
    """--rows: (the rows, each once in the order given, '') or ([], the one line refusing it). None: all rows;
    an empty list ('' or ',') is refused, not read as all."""
    if text is None:
        return list(ROWS), ''
    rows = list(dict.fromkeys(r.strip() for r in text.split(',') if r.strip()))
    unknown = [r for r in rows if r not in ROWS]
    if unknown:
        return [], f'--rows: unknown row {unknown[0]!r}; rows are: {", ".join(ROWS)}'
    if not rows:
        return [], (f'--rows {text!r} names no row; give one or more of: {", ".join(ROWS)} (or leave --rows out '
                    f'for all)')
    return rows, ''


def _keep_problem(keep: Path) -> str:
    if keep.exists() and not keep.is_dir():
        return f'--keep {keep} is a file; give a directory to keep the runs in (a new or an empty one)'
    if keep.is_dir():
        if any(keep.iterdir()):
            return (f'--keep {keep} is not empty (the runs of an earlier battery?); give a new or an empty '
                    f'directory')
        return '' if os.access(keep, os.W_OK) else f'--keep {keep} is not writable; keep the runs elsewhere'
    parent = next((q for q in keep.parents if q.exists()), Path('.'))
    if not parent.is_dir():
        return f'--keep {keep}: {parent} is a file; give a directory path that is not under a file'
    if not os.access(parent, os.W_OK):
        return f'--keep {keep}: {parent} is not writable; keep the runs elsewhere'
    return ''


def _command_problem(cmd: list[str]) -> str:
    exe = cmd[0]
    if os.sep in exe:
        if not (os.path.isfile(exe) and os.access(exe, os.X_OK)):
            return (f'the controller command {exe!r} is not an executable file; give the command that starts '
                    f'it after --, e.g. -- python3 examples/outside_controller/g2_controller.py')
    elif shutil.which(exe) is None:
        return (f'the controller command {exe!r} is not on PATH; give the command that starts it after --, e.g. '
                f'-- python3 examples/outside_controller/g2_controller.py')
    return ''


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    cmd = argv[argv.index('--') + 1:] if '--' in argv else []
    own = argv[:argv.index('--')] if '--' in argv else argv
    ap = argparse.ArgumentParser(prog='gmrt conform', description=__doc__.split('\n\n')[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog='rows:\n' + '\n'.join(__doc__.split('\n\n')[2:4]) +
                                        '\n\nexit status: 0 every row passed, 1 a row failed or the controller '
                                        'exited before it published, 2 bad arguments, 130 / 143 interrupted '
                                        '(Ctrl-C / SIGTERM)')
    ap.add_argument('--name', default='mine', help='the controller\'s name: it publishes NAME/demand (default mine)')
    ap.add_argument('--rows', help=f'comma-separated rows to run (default all: {", ".join(ROWS)})')
    ap.add_argument('--keep', metavar='DIR', help='keep the scenarios, bags and logs here (a new or empty '
                    'directory)')
    ap.add_argument('--startup-timeout', default='30', metavar='S',
                    help='how long the graph waits for the controller, wall s, > 0 (default 30 s)')
    ap.add_argument('--late-max', default='0.05', metavar='F',
                    help='real time: the largest fraction of late demands that passes, 0..1 (default 0.05)')
    args = ap.parse_args(own)

    def refuse(text: str) -> int:
        print(f'gmrt conform: {text}', file=sys.stderr)
        return 2
    if not cmd:
        return refuse('give the controller command after --, e.g. '
                      '`gmrt conform -- python3 examples/outside_controller/g2_controller.py`')
    if not args.name.isidentifier():
        return refuse(f'--name {args.name!r} is not a name (letters, digits, _)')
    startup_timeout, why = _number(args.startup_timeout, '--startup-timeout', lambda v: 0 < v <= 86400,
                                   'a number of seconds in (0, 86400] (how long each run waits for the controller '
                                   'to publish)', '30')
    if why:
        return refuse(why)
    late_max, why = _number(args.late_max, '--late-max', lambda v: 0 <= v <= 1,
                            'a fraction of the demands from 0 to 1 (0.05: 5 % may be late)', '0.05')
    if why:
        return refuse(why)
    rows, why = parse_rows(args.rows)
    if why:
        return refuse(why)
    if args.keep and _keep_problem(Path(args.keep)):
        return refuse(_keep_problem(Path(args.keep)))
    if _command_problem(cmd):
        return refuse(_command_problem(cmd))

    def on_signal(signum, _frame):
        for sig in handled:                  # the first one stops the battery; the clean-up is not interrupted
            signal.signal(sig, signal.SIG_IGN)
        raise _Stopped(signum)
    handled = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
    old = {sig: signal.signal(sig, on_signal) for sig in handled}
    tmp = None
    try:
        try:
            if args.keep:
                out = Path(args.keep)
                out.mkdir(parents=True, exist_ok=True)
            else:
                tmp = tempfile.TemporaryDirectory(prefix='gmrt-conform-')
                out = Path(tmp.name)
        except OSError as exc:
            return refuse(f'--keep {args.keep}: {exc.strerror or exc}; keep the runs elsewhere')
        bat = Battery(cmd, args.name, out, startup_timeout, late_max,
                      log=lambda s: print(s, file=sys.stderr, flush=True), keep=bool(args.keep))
        runs = bat.runs_for(rows)
        table = [] if bat.fatal else bat.judge(rows, runs)
    except (_Stopped, KeyboardInterrupt) as exc:
        signum = exc.signum if isinstance(exc, _Stopped) else signal.SIGINT
        print(f'gmrt conform: stopped by {signal.Signals(signum).name}; the runs were stopped'
              + (f' (what they wrote is in {args.keep})' if args.keep else ' and their files removed'),
              file=sys.stderr)
        return 128 + signum
    finally:
        if tmp is not None:
            tmp.cleanup()
        for sig, h in old.items():
            signal.signal(sig, h if h is not None else signal.SIG_DFL)
    if bat.fatal:
        print(f'gmrt conform: {bat.fatal}' + (f'; kept in {out}' if args.keep else ''), file=sys.stderr)
        return 1
    print(f'conformance of `{" ".join(cmd)}` as controller {args.name!r}:')
    print(format_table(table))
    failed = sum(not ok for _, ok, _ in table)
    print(f'\n{len(table) - failed} of {len(table)} rows passed' + (f'; kept in {out}' if args.keep else ''))
    return 1 if failed else 0

if __name__ == '__main__':
    sys.exit(main())
