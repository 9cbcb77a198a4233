"""`gmrt up SCENARIO.yaml [--record BAG] [--realtime] [--duration S]`: a scenario as a graph of processes.

What a launch file would do: every node is started as its own process, the
way ``ros2 run <package> <executable> --ros-args --params-file FILE`` starts it
(the executable found through the ament index), with a params file holding the
scenario's full axis parameter set and the node's own parameters. The runner
waits until every node is up and the lockstep topics are matched, starts the
plant, optionally records every topic into a bag (MCAP or sqlite3, message
times = sim time), and stops everything cleanly at the scenario's end or on
Ctrl-C / SIGTERM.

Every graph runs on a ROS domain of its own (:mod:`gmrt_common.domain`: the
first free one, or ``--domain N``); the runner prints how another shell joins
it and refuses to start where nodes of its names already run. It supervises
the run: the selected controller must appear within ``--startup-timeout``,
every event on /events (safe stop, rejected input, late demand, interlock) is
printed as it comes, recorded and summarised, and a watchdog stops a graph
whose sim time stops advancing, naming the input it waits for.

Exit status: 0 when the run reaches its end cleanly, 1 when a node dies, 2 for
a bad scenario or set-up (or a controller that never appears), 3 when the run
had safety events or faults (unless ``--allow-faults``), 4 when the watchdog
stopped a stalled graph, 130 / 143 / 129 when Ctrl-C, SIGTERM or SIGHUP stopped
it before its end (the nodes stopped and the bag closed all the same).
"""
from __future__ import annotations

import argparse
import ctypes
import dataclasses
import functools
import math
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import yaml

from gmrt_common.params import to_flat

__all__ = ['main', 'GraphLaunch', 'NodeSpec', 'node_specs', 'flat_parameters', 'make_inprocess']

_PR_SET_PDEATHSIG = 1


#: s (wall clock): how long the start-up barrier waits for the middleware to match every endpoint
MATCH_TIMEOUT = 30.0


def _call(cli, request, timeout: float):
    """One service call from a node another thread spins: the response, or None (no service, no answer)."""
    if not cli.wait_for_service(timeout_sec=timeout):
        return None
    fut = cli.call_async(request)
    t0 = time.monotonic()
    while not fut.done() and time.monotonic() - t0 < timeout:
        time.sleep(0.005)
    return fut.result() if fut.done() else None


@dataclasses.dataclass
class NodeSpec:
    name: str
    package: str
    executable: str
    params: dict


def _nest(flat: dict) -> dict:
    root: dict = {}
    for key, v in flat.items():
        node = root
        *parents, leaf = key.split('.')
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = v
    return root


#: exit statuses of `gmrt up`
EXIT_OK, EXIT_NODE_DIED, EXIT_SETUP, EXIT_FAULTS, EXIT_STALLED = 0, 1, 2, 3, 4
#: nodes whose death the graph survives (the drive's safe stop meets a lost controller)
CONTROLLER_NODES = ('position_loop', 'lqg')
#: event severities that fail a run (unless --allow-faults)
FAILING = ('safety', 'fault')

#: lockstep: the nodes run this much nicer than the shell, so that a graph running as fast as it can
#: leaves CPU to the recorder, to outside subscribers (which would otherwise drop messages) and to the user
LOCKSTEP_NICE = 5
#: lockstep with a recorder: the plant waits while the recorder is more than this far behind (s of sim time)
RECORDER_LAG = 0.1


def node_specs(sc, record: bool = False) -> list[NodeSpec]:
    """The processes of a scenario and their parameters (axis set + node parameters)."""
    from gmrt_plant.wind import WindCore
    from gmrt_common.graph import seconds
    from gmrt_velocity_loop.bandwidth import effective
    from gmrt_sim.graph_runner import controllers_of, graph_rates, initial_conditions
    p = effective(sc.params)
    rates = graph_rates(p, sc)
    g = sc.graph
    ctrls = list(controllers_of(sc))
    tau0 = 0.0
    if sc.wind is not None:
        w = sc.wind
        tau0 = WindCore(w['mean_speed'], w['turbulence'], w['torque_coefficient'], int(w['seed']),
                        seconds(rates.wind)).sample()[0]
    init = initial_conditions(p, sc, tau0)
    common = {'mode': g.mode, 'exchange_rate': float(g.exchange_rate), 'state_rate': float(g.state_rate),
              'wind_rate': float(g.wind_rate), 'clock_rate': float(g.clock_rate), 'controllers': ctrls,
              'input_timeout': float(g.input_timeout)}
    specs = []
    if sc.has('plant'):
        specs.append(NodeSpec('plant', 'gmrt_plant', 'plant', {
            'current_limit': float(g.current_limit), 'use_wind': sc.wind is not None,
            'initial_state': [float(v) for v in init['plant']], 'theta0': float(sc.theta0),
            'duration': float(sc.duration), 'autostart': False, 'pace': float(g.pace),
            'recorder_lag': RECORDER_LAG if record and g.mode == 'lockstep' else 0.0}))
    if sc.has('drive'):
        dp = {'controller': sc.controller, 'tacho_mode': g.tacho_mode,
              'initial_state': [float(v) for v in init['drive']], 'initial_command': float(init['command']),
              'use_test_input': sc.has('command_source')}
        if sc.switches:
            dp['switch_times'] = [float(t) for t, _ in sc.switches]
            dp['switch_to'] = [c for _, c in sc.switches]
        specs.append(NodeSpec('drive', 'gmrt_velocity_loop', 'drive', dp))
    for c, pkg in (('position_loop', 'gmrt_position_loop'), ('lqg', 'gmrt_lqg')):
        if sc.has(c):
            specs.append(NodeSpec(c, pkg, c, {'initial_command': float(init['command']),
                                              'initial_reset': bool(init['reset'])}))
    if sc.has('command_source'):
        specs.append(NodeSpec('command_source', 'gmrt_position_loop', 'command_source', {
            'reference': yaml.safe_dump(sc.reference, default_flow_style=True).strip(),
            'test_input': yaml.safe_dump(sc.test_input, default_flow_style=True).strip(),
            'duration': float(sc.duration)}))
    if sc.has('wind') and sc.wind is not None:
        w = sc.wind
        specs.append(NodeSpec('wind', 'gmrt_plant', 'wind', {
            'mean_speed': float(w['mean_speed']), 'turbulence': float(w['turbulence']),
            'torque_coefficient': float(w['torque_coefficient']), 'seed': int(w['seed']),
            'duration': float(sc.duration)}))
    axis = _nest(to_flat(sc.params))
    for s in specs:
        s.params = {**axis, **common, **s.params}
    return specs


def flat_parameters(spec: NodeSpec) -> dict:
    """A node's parameters as {dotted name: value} (e.g. for rclpy parameter_overrides)."""
    from gmrt_common.params import flatten
    return flatten(spec.params)


def make_inprocess(spec: NodeSpec):
    """The node of a spec created in this process (rclpy initialised), its parameters as overrides."""
    from rclpy.parameter import Parameter
    overrides = [Parameter(k, value=v) for k, v in flat_parameters(spec).items()]
    if spec.name == 'plant':
        from gmrt_plant.plant_node import PlantNode
        return PlantNode(parameter_overrides=overrides)
    if spec.name == 'drive':
        from gmrt_velocity_loop.drive_node import DriveNode
        return DriveNode(parameter_overrides=overrides)
    if spec.name in ('position_loop', 'lqg'):
        from gmrt_common.graph import make_controller
        from gmrt_position_loop.controller_node import ControllerNode
        return ControllerNode(spec.name, lambda p, n=spec.name: make_controller(n, p),
                              needs_drive_state=spec.name == 'lqg', parameter_overrides=overrides)
    if spec.name == 'command_source':
        from gmrt_position_loop.command_node import CommandNode
        return CommandNode(parameter_overrides=overrides)
    if spec.name == 'wind':
        from gmrt_plant.wind_node import WindNode
        return WindNode(parameter_overrides=overrides)
    raise ValueError(spec.name)


def write_params_file(spec: NodeSpec, path: Path) -> None:
    doc = {f'/{spec.name}': {'ros__parameters': spec.params}}
    path.write_text(f'# gmrt up: parameters of node {spec.name}\n' + yaml.safe_dump(doc, sort_keys=False))


def executable(package: str, exe: str) -> str:
    """`ros2 run`'s lookup: <prefix of package>/lib/<package>/<exe> through the ament index."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    try:
        prefix = get_package_prefix(package)
    except PackageNotFoundError:
        raise FileNotFoundError(f"package '{package}' not found in the ament index (AMENT_PREFIX_PATH); "
                                f"run 'make build' and 'source setup.bash'") from None
    path = Path(prefix) / 'lib' / package / exe
    if not os.access(path, os.X_OK):
        raise FileNotFoundError(f'no executable {exe!r} in {path.parent}')
    return str(path)


def _child_setup(niceness: int = 0) -> None:
    """In the child: die with the runner (SIGTERM when it goes, even on SIGKILL); lower its priority by
    `niceness`."""
    if niceness:
        try:
            os.nice(niceness)
        except OSError:
            pass
    try:
        libc = ctypes.CDLL('libc.so.6', use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except OSError:
        pass


def nodes_on_domain(domain: int, names: set[str], wait: float = 1.5) -> set[str]:
    """The nodes of `names` that run on ROS `domain` (a probe of its own, `wait` s of discovery)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions
    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(domain), signal_handler_options=SignalHandlerOptions.NO)
    try:
        probe = rclpy.create_node('gmrt_up_probe', context=ctx)
        found: set[str] = set()
        t0 = time.monotonic()
        while time.monotonic() - t0 < wait and not found:
            found = {n for n, _ in probe.get_node_names_and_namespaces()} & set(names)
            time.sleep(0.1)
        probe.destroy_node()
        return found
    finally:
        rclpy.shutdown(context=ctx)


def exit_reason(code: int | None) -> str:
    """What a node's exit status says, in words (the status itself in brackets)."""
    if code is None:
        return 'still running'
    if code < 0:
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = f'signal {-code}'
        why = {signal.SIGKILL: 'killed from outside gmrt up (kill -9), or by the kernel when memory ran out '
                               '(see `dmesg`)',
               signal.SIGTERM: 'terminated from outside gmrt up',
               signal.SIGINT: 'interrupted from outside gmrt up',
               signal.SIGSEGV: 'crashed (segmentation fault)',
               signal.SIGABRT: 'aborted (a failed assertion in a C library)'}.get(-code, 'killed by a signal')
        return f'{why} [{name}, exit status {code}]'
    return {0: 'exited by itself before the end of the run [exit status 0]',
            1: 'failed with an error [exit status 1]',
            2: 'refused its configuration [exit status 2]',
            130: 'interrupted while starting [exit status 130]'}.get(code, f'exited with status {code}')


class GraphLaunch:
    """Start, watch, record and stop one scenario's processes."""

    def __init__(self, sc, record: str | None = None, storage: str = 'mcap', run_dir: str | None = None,
                 verbose: bool = False, startup_timeout: float = 90.0, out=sys.stderr, domain: int | None = None,
                 allow_faults: bool = False, watchdog: float | None = None, controller_timeout: float = 60.0):
        self.sc = sc
        self.domain_request = domain
        self.domain = None
        self.allow_faults = allow_faults
        self.watchdog = watchdog if watchdog is not None else max(20.0, 3.0 * sc.graph.input_timeout + 5.0)
        self.controller_timeout = controller_timeout
        self.events: list = []
        self.event_counts: dict[tuple[str, str], int] = {}
        self.lock = None
        self.graph_fd = None    # the flock that says this domain runs our graph
        self.gone: set[str] = set()      # controller nodes that died (the run goes on without them)
        self.record = record
        self.storage = storage
        self.run_dir = Path(run_dir or tempfile.mkdtemp(prefix=f'gmrt-up-{sc.name}-'))
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.verbose = verbose
        self.startup_timeout = startup_timeout
        self.out = out
        self.procs: dict[str, subprocess.Popen] = {}
        self.stop_requested = False
        self.stop_reason = ''
        self.stop_signal = 0             # the signal that stopped the run before its end (0: none)
        self.sim_ns = 0
        self._progress: dict = {}
        self.demand_stamps: dict[str, int] = {}     # recording: newest stamp of each <controller>/demand
        self.end_ns = int(round(sc.duration * 1e9))
        self.last_msg_wall = time.monotonic()
        self.t_end_wall = None
        self.statuses: dict[str, object] = {}
        self.summary: dict = {}

    def log(self, text: str) -> None:
        print(f'[gmrt up] {text}', file=self.out, flush=True)

    # ------------------------------------------------------------ processes
    def start_processes(self, specs: list[NodeSpec]) -> None:
        for s in specs:
            pf = self.run_dir / f'{s.name}.params.yaml'
            write_params_file(s, pf)
            cmd = [executable(s.package, s.executable), '--ros-args', '--params-file', str(pf)]
            nice = LOCKSTEP_NICE if self.sc.graph.mode == 'lockstep' else 0
            logf = open(self.run_dir / f'{s.name}.log', 'wb')
            self.procs[s.name] = subprocess.Popen(cmd, stdout=logf, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                                  preexec_fn=functools.partial(_child_setup, nice),
                                                  start_new_session=True)
            logf.close()
            with open(self.run_dir / 'pids.yaml', 'a') as fh:
                fh.write(f'{s.name}: {self.procs[s.name].pid}\n')
            if self.verbose:
                self.log(f'started {s.name} (pid {self.procs[s.name].pid}): ros2 run {s.package} {s.executable} '
                         f'--ros-args --params-file {pf}')

    def dead(self) -> list[tuple[str, int]]:
        return [(n, p.returncode) for n, p in self.procs.items() if p.poll() is not None]

    def tail(self, name: str, n: int = 15) -> str:
        try:
            lines = (self.run_dir / f'{name}.log').read_text(errors='replace').splitlines()
        except OSError:
            return ''
        return '\n'.join('    ' + ln for ln in lines[-n:])

    def log_lines(self, name: str) -> str:
        """The end of a node's log, or where its (empty) log is."""
        text = self.tail(name)
        path = self.run_dir / f'{name}.log'
        return f'; the end of its log ({path}):\n{text}' if text.strip() else f'; its log {path} is empty'

    def stop_processes(self, grace: float = 6.0) -> dict[str, int]:
        for p in self.procs.values():
            if p.poll() is None:
                try:
                    p.send_signal(signal.SIGINT)
                    p.send_signal(signal.SIGCONT)   # a stopped (SIGSTOP) node can then exit cleanly
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + grace
        for name, p in self.procs.items():
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                try:            # every graph node dumps its threads' stacks to its log on SIGUSR1
                    p.send_signal(signal.SIGUSR1)
                    time.sleep(0.3)
                except ProcessLookupError:
                    pass
                self.log(f'node {name} did not stop within {grace:g} s of SIGINT: terminated; the stacks of its '
                         f'threads at that moment are at the end of {self.run_dir / (name + ".log")}')
                p.terminate()
                try:
                    p.wait(timeout=2.0)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
        return {n: p.returncode for n, p in self.procs.items()}

    # ----------------------------------------------------------------- run
    def run(self) -> int:
        """Run the graph; the signal handlers it installs are those of the caller again afterwards."""
        old = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
        try:
            return self._run()
        finally:
            for sig, h in old.items():
                signal.signal(sig, h if h is not None else signal.SIG_DFL)

    def _run(self) -> int:
        import rclpy
        from rclpy.signals import SignalHandlerOptions
        sc = self.sc
        try:
            specs = node_specs(sc, record=bool(self.record))
        except (ValueError, FileNotFoundError) as exc:
            self.log(f'cannot set up {sc.name}: {exc}')
            return EXIT_SETUP
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            signal.signal(sig, self._on_signal)
        if not self._choose_domain([s.name for s in specs]):
            return EXIT_SETUP
        os.environ['ROS_DOMAIN_ID'] = str(self.domain)        # for the node processes too
        rclpy.init(domain_id=self.domain, signal_handler_options=SignalHandlerOptions.NO)
        node = rclpy.create_node('gmrt_up')
        self._spin_stop = False
        self._ready = threading.Event()
        self.recorder = None
        self.recorder_error = None
        self.bag_path = None
        spin = threading.Thread(target=self._spin, args=(node, specs), daemon=True)
        rc = None                     # None: an exception is on its way out (the printed status is the real one)
        self.t_wall0 = None
        try:
            rc = self._launch(node, specs, spin)
        finally:
            codes = self.stop_processes()
            recorder = self.recorder
            if recorder is not None:
                recorder.set_custom('status', yaml.safe_dump({'ended': self.stop_reason or 'completed',
                                                              'sim_time': self.sim_ns / 1e9,
                                                              'events': {f'{k}/{sev}': n for (k, sev), n in
                                                                         sorted(self.event_counts.items())}}).strip())
            self._spin_stop = True
            if spin.is_alive():
                spin.join(timeout=30.0)      # the recorder closes the bag in its own thread
            # the run's wall time: start of the plant to the end of sim time (or the stop), not the shutdown
            t_wall0 = self.t_wall0
            wall = ((self.t_end_wall or time.monotonic()) - t_wall0) if t_wall0 else 0.0
            self.summary.update({'sim_time': self.sim_ns / 1e9, 'wall_time': wall,
                                 'rtf': (self.sim_ns / 1e9) / wall if wall > 0 else 0.0, 'exit_codes': codes,
                                 'stop_reason': self.stop_reason, 'domain': self.domain,
                                 'events': {f'{k}/{sev}': n for (k, sev), n in sorted(self.event_counts.items())}})
            plant = self.statuses.get('plant')
            if plant is not None:
                self.summary['deadline_misses'] = int(plant.deadline_misses)
                self.summary['cycles'] = int(plant.cycles)
                self.summary['max_lateness'] = float(plant.max_lateness)
            drive = self.statuses.get('drive')
            if drive is not None and sc.graph.mode == 'realtime':
                self.summary['late_demands'] = int(drive.deadline_misses)
                self.summary['max_demand_lateness'] = float(drive.max_lateness)
            if recorder is not None:
                if self.bag_path is not None:
                    self.summary['bag'] = str(self.bag_path)
                    self.summary['messages'] = dict(recorder.counts)
                    self.log(f'bag {self.bag_path}: {sum(recorder.counts.values())} messages')
                else:
                    self.log(f'could not finalise the bag: {self.recorder_error}')
                    rc = rc if rc is None else rc or EXIT_NODE_DIED
            node.destroy_node()
            rclpy.try_shutdown()
            if t_wall0 is not None and rc is not None:
                rc = self._summarise(rc)
            if rc == EXIT_OK and self.stop_signal:
                rc = 128 + int(self.stop_signal)     # stopped before its end (a script can tell): 130, 143, 129
            self.log(f'{self.stop_reason or "done"}: {self.sim_ns / 1e9:g} s of sim time in {wall:.1f} s wall'
                     + (f' (real-time factor {self.summary["rtf"]:.2f})' if wall > 0 else '')
                     + (f'; deadline misses {self.summary["deadline_misses"]} of {self.summary["cycles"]}'
                        if sc.graph.mode == 'realtime' and 'cycles' in self.summary else '')
                     + (f'; late demands {self.summary["late_demands"]} (worst '
                        f'{self.summary["max_demand_lateness"] * 1e3:.1f} ms)' if 'late_demands' in self.summary else '')
                     + f'; logs in {self.run_dir}' + (f'; exit {rc}' if rc is not None else ''))
            if self.lock is not None:
                self.lock.release()
        return rc

    def _launch(self, node, specs: list[NodeSpec], spin) -> int:
        """Start the processes, wait for the graph and the controller, run it: the run's exit status (the
        caller stops, summarises and prints it)."""
        sc = self.sc
        try:
            self.start_processes(specs)
        except FileNotFoundError as exc:
            self.log(str(exc))
            return EXIT_SETUP
        self._watch(node)
        spin.start()
        self._ready.wait(timeout=30.0)
        if self.recorder_error is not None:
            self.log(f'cannot record: {self.recorder_error}')
            return EXIT_SETUP
        if not self._wait_up(node, [s.name for s in specs]):
            return EXIT_NODE_DIED if self.dead() else EXIT_OK if self.stop_requested else EXIT_SETUP
        if not self._wait_controller(node, {s.name for s in specs}):
            return EXIT_OK if self.stop_requested else EXIT_SETUP
        if not self._wait_matched(node, [s.name for s in specs]):
            return EXIT_NODE_DIED if self.dead() else EXIT_OK
        pacing = ''
        if sc.graph.mode == 'lockstep':
            pacing = (f' paced at {sc.graph.pace:g}x real time (--fast: as fast as it goes)' if sc.graph.pace > 0
                      else ' as fast as it goes')
        self.log(f'{len(specs)} nodes up ({", ".join(s.name for s in specs)}); mode {sc.graph.mode}{pacing}; '
                 f'{sc.duration:g} s of sim time' + (f'; recording {self.record}' if self.record else '')
                 + f'; logs and pids in {self.run_dir}')
        if not self._start_plant(node):
            self.log('could not start the plant (parameter service)')
            return EXIT_NODE_DIED
        self.t_wall0 = time.monotonic()
        return self._monitor()

    # ------------------------------------------------------------- domains
    def _choose_domain(self, names: list[str]) -> bool:
        """Reserve a ROS domain where no node of this graph's names runs; print how to join it."""
        from gmrt_common.domain import DomainError, claim_graph, holder, reserve
        self.lock = None
        tried: set[int] = set()
        want = set(names) | {'gmrt_up'}
        while True:
            try:
                lock = reserve(self.domain_request, f'gmrt up {self.sc.name} (pid {os.getpid()})', skip=tried)
            except DomainError as exc:
                self.log(str(exc))
                return False
            self.graph_fd, runner = claim_graph(lock.domain, f'gmrt up {self.sc.name}')
            if runner:            # another gmrt up runs its graph there: no discovery needed to know it
                lock.release()
                if self.domain_request is not None:
                    self.log(f'the nodes of another graph already run on ROS domain {lock.domain} (started by '
                             f'{runner}): stop it, or leave --domain out to take a free domain')
                    return False
                tried.add(lock.domain)
                continue
            found = nodes_on_domain(lock.domain, want)
            if not found:
                break
            os.close(self.graph_fd)
            self.graph_fd = None
            lock.release()
            if self.domain_request is not None:
                who = holder(lock.domain)
                self.log(f'nodes {", ".join(sorted(found))} already run on ROS domain {lock.domain}'
                         + (f' (reserved by {who})' if who else '') + ': another graph is there. Stop it, or leave '
                         '--domain out to take a free domain')
                return False
            tried.add(lock.domain)
        self.lock, self.domain = lock, lock.domain
        how = 'chosen with --domain' if self.domain_request is not None else 'a free one; --domain N to choose'
        self.log(f'ROS domain {self.domain} ({how}). To join this graph from another shell:\n'
                 f'    export ROS_DOMAIN_ID={self.domain}; source setup.bash\n'
                 f'    ros2 param set /drive controller lqg   # or: gmrt rates; ros2 topic echo /events; '
                 f'python3 your_controller.py (rclpy reads ROS_DOMAIN_ID)')
        return True

    def _wait_controller(self, node, started: set[str]) -> bool:
        """The selected controller, when it is an outside one, must publish <name>/demand within
        `controller_timeout` (the graph does not start without it)."""
        c = self.sc.controller
        if c in started or c == 'none':
            return True
        topic = f'/{c}/demand'
        t0 = time.monotonic()
        self.log(f"waiting for the controller '{c}' (it publishes {topic}) on ROS domain {self.domain}, "
                 f'up to {self.controller_timeout:g} s')
        while time.monotonic() - t0 < self.controller_timeout:
            if self.stop_requested:
                return False
            if node.count_publishers(topic) >= 1:
                self.log(f"controller '{c}' is up ({node.count_publishers(topic)} publisher on {topic})")
                return True
            time.sleep(0.1)
        self.stop_reason = f"controller '{c}' did not appear"
        self.log(f"the controller '{c}' did not appear within {self.controller_timeout:g} s: nothing publishes "
                 f'{topic} on ROS domain {self.domain}. Start it there (export ROS_DOMAIN_ID={self.domain}), or '
                 f"select another controller (scenario key controller: {', '.join(sorted(started & {'position_loop', 'lqg'})) or 'none'})")
        return False

    # ---------------------------------------------------------- supervision
    def _on_event(self, m) -> None:
        key = (m.kind, m.severity)
        self.event_counts[key] = self.event_counts.get(key, 0) + max(1, int(m.count))
        self.events.append(m)
        t = m.header.stamp.sec + m.header.stamp.nanosec / 1e9
        tag = {'safety': 'SAFETY', 'fault': 'FAULT', 'info': 'info'}.get(m.severity, m.severity)
        self.log(f'{t:9.3f} s  {m.node:<14s} {tag:<6s} {m.kind}: {m.reason}'
                 + (f' (x{m.count})' if m.count > 1 else ''))

    def _summarise(self, rc: int) -> int:
        """Events and rejections of the run, and the exit status they imply."""
        rows = []
        for name, st in sorted(self.statuses.items()):
            for topic, n in zip(st.inputs, st.rejected):
                if n:
                    rows.append((name, topic, int(n)))
        if rows:
            self.log('rejected input messages (node, topic, count):')
            for name, topic, n in rows:
                self.log(f'    {name:<14s} {topic:<28s} {n}')
            last = {n: st.last_reason for n, st in self.statuses.items() if st.last_reason}
            for name, reason in sorted(last.items()):
                self.log(f'    last reason at {name}: {reason}')
        bad = {k: n for k, n in self.event_counts.items() if k[1] in FAILING}
        if self.event_counts:
            self.log('events: ' + ', '.join(f'{k} {sev} x{n}' for (k, sev), n in sorted(self.event_counts.items())))
        self.summary['rejected'] = [{'node': a, 'topic': b, 'count': c} for a, b, c in rows]
        if (bad or rows) and rc == EXIT_OK:
            if self.allow_faults:
                self.log('the run had safety events or faults; exit 0 (--allow-faults)')
            else:
                self.log('the run had safety events or faults (above): exit 3 (--allow-faults to accept them)')
                rc = EXIT_FAULTS
        return rc

    def _spin(self, node, specs) -> None:
        """The runner's ROS thread: it owns the recorder (sqlite3 objects stay in one thread)."""
        from gmrt_common.ros_node import spin_hot
        try:
            if self.record:
                self.recorder = self._make_recorder(node, specs)
        except Exception as exc:   # noqa: BLE001 - reported by the main thread
            self.recorder_error = exc
            self._ready.set()
            return
        self._ready.set()
        try:
            spin_hot(node, until=lambda: self._spin_stop)
        except Exception as exc:   # noqa: BLE001 - the context shut down, or a recorder error
            if not self._spin_stop:
                self.log(f'recorder / monitor thread stopped: {exc!r}')
        finally:
            if self.recorder is not None:
                try:
                    self.bag_path = self.recorder.close()
                except Exception as exc:   # noqa: BLE001
                    self.recorder_error = exc

    def _on_signal(self, signum, _frame) -> None:
        if not self.stop_requested:
            self.stop_requested = True
            if self.sim_ns < self.end_ns:      # a signal while the finished run closes does not fail it
                self.stop_signal = signum
            self.stop_reason = f'stopped by {signal.Signals(signum).name}'

    def _watch(self, node) -> None:
        from rosgraph_msgs.msg import Clock
        from gmrt_common.ros_node import CLOCK_SUB_QOS, REALTIME_SUB_QOS, STATUS_QOS, stamp_ns
        from gmrt_msgs.msg import Status

        def on_clock(m):
            self.sim_ns = max(self.sim_ns, stamp_ns(m.clock))

        node.create_subscription(Clock, '/clock', on_clock, CLOCK_SUB_QOS)
        from gmrt_common.ros_node import EVENTS_QOS, EVENTS_TOPIC
        from gmrt_msgs.msg import Event
        node.create_subscription(Event, EVENTS_TOPIC, self._on_event, EVENTS_QOS)
        # real time: read best effort, so that this (normal-priority) process never holds a node up
        sq = STATUS_QOS if self.sc.graph.mode == 'lockstep' else REALTIME_SUB_QOS
        for name in self.procs:
            topic = {'command_source': 'command/status'}.get(name, f'{name}/status')
            node.create_subscription(Status, topic, lambda m, n=name: self.statuses.__setitem__(n, m), sq)

    def _make_recorder(self, node, specs):
        from gmrt_bringup.bag import BagWriter, custom_yaml, msg_class, msg_type, project_version
        from rosgraph_msgs.msg import Clock
        from gmrt_common.ros_node import (CLOCK_RECORD_QOS, LOCKSTEP_SUB_QOS, PROGRESS_QOS,
                                          REALTIME_SUB_QOS, STATUS_QOS)
        from gmrt_sim.graph_runner import controllers_of
        sc = self.sc
        custom = {'scenario': custom_yaml(sc.to_dict()), 'params': custom_yaml(to_flat(sc.params)),
                  'version': project_version(),
                  'graph': custom_yaml({'nodes': [s.name for s in specs], 'controllers': list(controllers_of(sc)),
                                        'mode': sc.graph.mode})}
        w = BagWriter(self.record, self.storage, custom)
        names = {s.name for s in specs}
        topics = ['/clock', '/events']
        owners = {'plant': ['plant/measurement', 'plant/encoder', 'plant/state', 'plant/status'],
                  'drive': ['drive/current', 'drive/state', 'drive/applied_demand', 'drive/status'],
                  'position_loop': ['position_loop/demand', 'position_loop/status'],
                  'lqg': ['lqg/demand', 'lqg/status'],
                  'command_source': ['command/reference', 'command/test_input', 'command/status'],
                  'wind': ['wind/torque', 'wind/status']}
        for n, ts in owners.items():
            if n in names:
                topics += ts
        for c in controllers_of(sc):       # every controller the drive listens to, ours or an outside one
            if f'{c}/demand' not in topics:
                topics.append(f'{c}/demand')
        for topic in topics:
            mtype = msg_type(topic)
            msg_cls = msg_class(mtype)
            fast = LOCKSTEP_SUB_QOS if sc.graph.mode == 'lockstep' else REALTIME_SUB_QOS
            status = STATUS_QOS if sc.graph.mode == 'lockstep' else REALTIME_SUB_QOS
            qos = status if topic.endswith('/status') else fast
            if topic == '/events':
                from gmrt_common.ros_node import EVENTS_QOS
                qos = EVENTS_QOS
            if topic == '/clock':      # every tick in the bag: reliable and deep (the publisher is volatile)
                qos = CLOCK_RECORD_QOS if sc.graph.mode == 'lockstep' else REALTIME_SUB_QOS
            w.add_topic(topic, mtype)
            node.create_subscription(msg_cls, topic, lambda raw, t=topic: self._record(w, t, raw), qos, raw=True)
        self.recorded_topics = topics
        # lockstep back-pressure: the plant waits for recorder/progress (see plant parameter recorder_lag)
        self._progress = {t: -1 for t in ('plant/measurement', 'drive/current') if t in topics}
        self._progress_sent = -10_000_000
        self._progress_pub = node.create_publisher(Clock, 'recorder/progress', PROGRESS_QOS)
        return w

    def _record(self, w, topic, raw) -> None:
        self.last_msg_wall = time.monotonic()
        w.write(topic, raw)
        if topic.endswith('/demand'):
            from gmrt_bringup.bag import header_stamp_ns
            ns = header_stamp_ns(raw)
            if ns <= self.end_ns:            # (a far-future stamp is a hostile message, not progress)
                self.demand_stamps[topic] = max(self.demand_stamps.get(topic, -1), ns)
        if topic in self._progress:
            from gmrt_bringup.bag import header_stamp_ns
            self._progress[topic] = header_stamp_ns(raw)
            done = min(self._progress.values())
            if done - self._progress_sent >= 10_000_000:
                from rosgraph_msgs.msg import Clock
                from gmrt_common.ros_node import stamp
                self._progress_sent = done
                self._progress_pub.publish(Clock(clock=stamp(done)))

    def _start_up_over(self) -> bool:
        """During start-up: a stop was requested or a node died (each said, the stop reason set)."""
        if self.stop_requested:
            self.log('stopped before the graph was up')
            return True
        dead = self.dead()
        for n, code in dead:
            self.log(f'node {n} exited during start-up: {exit_reason(code)}{self.log_lines(n)}')
        if dead:
            self.stop_reason = f'node {dead[0][0]} died during start-up'
        return bool(dead)

    def _wait_up(self, node, names: list[str]) -> bool:
        """All node names visible and the lockstep topics matched (or a node died / stop requested)."""
        deadline = time.monotonic() + self.startup_timeout
        want = set(names)
        while time.monotonic() < deadline:
            if self._start_up_over():
                return False
            have = {n for n, _ in node.get_node_names_and_namespaces()}
            matched = True
            if 'drive' in want and 'plant' in want:
                matched = (node.count_subscribers('plant/measurement') >= 1 + bool(self.record)
                           and node.count_subscribers('drive/current') >= 1 + bool(self.record))
            # every controller reads the lockstep inputs from the first tick: one that subscribes late (the
            # LQG designs its gains first) would find the oldest ones gone from the publishers' history (or,
            # inactive, fall behind the run's end): its demands would depend on the machine's timing
            ctrls = want & set(CONTROLLER_NODES)
            for topic, n in (('plant/encoder', len(ctrls)), ('drive/applied_demand', len(ctrls)),
                             ('command/reference', len(ctrls) if 'command_source' in want else 0),
                             ('drive/state', int('lqg' in want))):
                matched = matched and (not n or node.count_subscribers(topic) >= n + bool(self.record))
            # the open-loop sources pace on /clock: they (and this runner) must hear it from the start
            clock_readers = 1 + len(want & {'command_source', 'wind'})
            matched = matched and node.count_subscribers('/clock') >= clock_readers
            if want <= have and matched and self._services_ready(node):
                return True
            time.sleep(0.1)
        self.log(f'timed out waiting for nodes: missing {", ".join(sorted(want - have)) or "topic matches"}')
        self.stop_reason = 'start-up timeout'
        return False

    def _wait_matched(self, node, names: list[str]) -> bool:
        """The start-up barrier: every topic endpoint of every node matched by the middleware to every peer
        the ROS graph shows (``~/endpoint_matches``). The graph's view runs ahead of the pairwise matching,
        by over a second on a loaded machine: a reader matched after its writer's history moved on lost
        the run's first inputs, and a node paced by a reader not yet matched held the lockstep up past
        `input_timeout`. False only when a node died or a stop was requested; a barrier still open after
        MATCH_TIMEOUT is printed and the run starts (its own checks then name what was lost)."""
        from gmrt_common.ros_node import short_endpoints
        from gmrt_msgs.srv import EndpointMatches
        clients = {n: node.create_client(EndpointMatches, f'/{n}/endpoint_matches') for n in names}
        deadline = time.monotonic() + MATCH_TIMEOUT
        try:
            while True:
                if self._start_up_over():
                    return False
                short = []
                for n, cli in clients.items():
                    res = _call(cli, EndpointMatches.Request(), 2.0)
                    if res is None:
                        short.append(f'{n}: no answer')
                        continue
                    short += short_endpoints(n, res, node)
                if not short:
                    return True
                if time.monotonic() > deadline:
                    self.log(f'the middleware has not matched every endpoint after {MATCH_TIMEOUT:g} s '
                             f'({"; ".join(short[:4])}{"; ..." if len(short) > 4 else ""}); starting anyway')
                    return True
                time.sleep(0.05)
        finally:
            for cli in clients.values():
                node.destroy_client(cli)

    def _services_ready(self, node) -> bool:
        services = {n for n, _ in node.get_service_names_and_types()}
        return '/plant/set_parameters' in services

    def _start_plant(self, node) -> bool:
        from rcl_interfaces.msg import Parameter as PMsg
        from rcl_interfaces.msg import ParameterType, ParameterValue
        from rcl_interfaces.srv import SetParameters
        cli = node.create_client(SetParameters, '/plant/set_parameters')
        req = SetParameters.Request()
        req.parameters = [PMsg(name='start', value=ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=True))]
        res = _call(cli, req, 10.0)
        return res is not None and res.results[0].successful

    def _monitor(self) -> int:
        end_ns = int(round(self.sc.duration * 1e9))
        last_ns, last_move = self.sim_ns, time.monotonic()
        while True:
            if self.stop_requested:
                self.t_end_wall = time.monotonic()
                self.log(self.stop_reason)
                return EXIT_OK
            dead = [(n, c) for n, c in self.dead() if n not in self.gone]
            for n, code in dead:
                self.log(f'node {n} died: {exit_reason(code)}{self.log_lines(n)}')
                self.gone.add(n)
            core = [n for n, _ in dead if n not in CONTROLLER_NODES]
            if core:
                self.stop_reason = f'node {core[0]} died'
                return EXIT_NODE_DIED
            if dead:     # a controller: the drive meets its silence with the safe stop; the run goes on
                self.log(f'the graph runs on without {", ".join(n for n, _ in dead)} (the drive\'s safe stop '
                         f'takes over if it was the active controller)')
            if self.sim_ns >= end_ns:
                self.t_end_wall = time.monotonic()
                self._wait_last_demands(end_ns)
                # let the last messages (drive state at the end, statuses) arrive
                t0 = time.monotonic()
                while time.monotonic() - t0 < 5.0 and time.monotonic() - self.last_msg_wall < 0.5:
                    time.sleep(0.05)
                self.stop_reason = '' if not self.gone else f'node {sorted(self.gone)[0]} died'
                return EXIT_OK if not self.gone else EXIT_NODE_DIED
            now = time.monotonic()
            if self.sim_ns != last_ns:
                last_ns, last_move = self.sim_ns, now
            elif now - last_move > self.watchdog:
                self.t_end_wall = last_move
                self.stop_reason = f'stalled at {self.sim_ns / 1e9:.3f} s of sim time'
                self.log(f'watchdog: sim time has not advanced for {now - last_move:.0f} s (at '
                         f'{self.sim_ns / 1e9:.3f} s): {self.stall_cause()}; stopping the graph')
                return EXIT_STALLED
            time.sleep(0.05)

    def _wait_last_demands(self, end_ns: int) -> None:
        """Recording: wait until every running controller of ours has answered its last tick before the end.

        An inactive controller is off the lockstep's critical path (the drive does not wait for it) and may
        lag behind the plant; stopping the graph when the plant ends would cut its demands at a point that
        depends on the machine's load. It is waited for as long as it makes progress (a stopped or stuck one
        for at most the watchdog period)."""
        from gmrt_common.graph import controller_period
        if not self.record or self.sc.graph.mode != 'lockstep':
            return
        lost = {m.topic for m in self.events if m.kind == 'safe_stop'}    # the drive has given up on them
        due = {}
        for c in CONTROLLER_NODES:
            if (c in self.procs and c not in self.gone and self.procs[c].poll() is None
                    and f'{c}/demand' not in lost):
                period = controller_period(self.sc.params, c)
                due[f'{c}/demand'] = (end_ns - 1) // period * period
        last_seen, last_move = dict(self.demand_stamps), time.monotonic()
        while not self.stop_requested:
            late = {t: ns for t, ns in due.items() if self.demand_stamps.get(t, -1) < ns}
            if not late:
                return
            if self.demand_stamps != last_seen:
                last_seen, last_move = dict(self.demand_stamps), time.monotonic()
            elif time.monotonic() - last_move > self.watchdog:
                self.log('the run ended before ' + ', '.join(
                    f'{t} answered its last tick {ns / 1e9:.3f} s (it is at '
                    f'{self.demand_stamps.get(t, -1) / 1e9:.3f} s)' for t, ns in sorted(late.items())))
                return
            time.sleep(0.05)

    def stall_cause(self) -> str:
        """What the graph waits for: each waiting node's input, and the one whose publisher does not wait."""
        waits = {n: st.waiting_for for n, st in self.statuses.items() if getattr(st, 'waiting_for', '')}
        if not waits:
            return 'no node reports what it waits for (a node stopped? SIGSTOP?)'
        publisher = {'plant': 'plant', 'drive': 'drive', 'command': 'command_source', 'wind': 'wind',
                     'recorder': 'gmrt up (recorder)'}
        parts, root = [], None
        for n, what in sorted(waits.items()):
            topic = what.split(' ')[0]
            owner = publisher.get(topic.split('/')[0], topic.split('/')[0])
            parts.append(f'{n} waits for {what}')
            if owner not in waits and root is None:
                alive = owner in self.procs and self.procs[owner].poll() is None
                root = (f'{topic} stalled: its publisher {owner} ' +
                        ('is running but does not publish it (stopped with SIGSTOP? overloaded?)' if alive else
                         'is not part of this graph or not running' if owner not in self.procs else 'has died'))
        return (root + ' (' + '; '.join(parts) + ')') if root else '; '.join(parts)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='gmrt up', description=__doc__.split('\n\n')[0])
    ap.add_argument('scenario', help='scenario file (config/scenarios/*.yaml)')
    ap.add_argument('--record', metavar='BAG', help='record every topic into this bag (a new directory)')
    ap.add_argument('--storage', choices=('mcap', 'sqlite3'), default='mcap', help='bag storage (default mcap)')
    ap.add_argument('--realtime', action='store_true', help='real-time mode: the plant paces on the wall clock')
    ap.add_argument('--duration', type=float, metavar='S', help='override the scenario duration (s of sim time)')
    ap.add_argument('--pace', type=float, metavar='X', help='lockstep: at most X sim s per wall s (default graph.pace, '
                    '1 = real time; 0: as fast as the graph goes; the data are the same)')
    ap.add_argument('--fast', dest='pace', action='store_const', const=0.0, help='the same as --pace 0')
    ap.add_argument('--exchange-rate', type=float, metavar='HZ', help='override graph.exchange_rate')
    ap.add_argument('--controller', metavar='NAME', help="override the scenario's controller (position_loop, lqg, "
                    "none, or a name in graph.controllers)")
    ap.add_argument('--run-dir', help='where the node params files and logs go (default: a temp dir)')
    ap.add_argument('--domain', metavar='N', default='auto', help='ROS domain of the graph (default auto: the first '
                    'free one, reserved while the run lasts; the run prints how to join it)')
    ap.add_argument('--allow-faults', action='store_true', help='exit 0 even if the run had safety events or '
                    'rejected inputs (they are still printed, recorded and summarised)')
    ap.add_argument('--watchdog', type=float, metavar='S', help='stop the graph (exit 4) when sim time has not '
                    'advanced for S wall seconds (default max(20, 3 x input_timeout + 5))')
    ap.add_argument('--startup-timeout', type=float, default=60.0, metavar='S',
                    help='wall seconds an outside controller (the scenario\'s controller, not a node of the '
                    'graph) has to appear (default 60)')
    ap.add_argument('--verbose', '-v', action='store_true')
    args = ap.parse_args(argv)
    from gmrt_sim.graph_scenario import ScenarioError, load_scenario
    if args.realtime and args.pace is not None:
        print('gmrt up: --fast / --pace pace a lockstep run; --realtime runs on the wall clock: give one of them',
              file=sys.stderr)
        return 2
    for opt, v in (('--record', args.record), ('--run-dir', args.run_dir)):
        if v is not None and not v.strip():
            print(f'gmrt up: {opt} needs a path, got an empty one', file=sys.stderr)
            return 2
    if args.run_dir is not None:
        rd = Path(args.run_dir)
        up = next((q for q in [rd, *rd.parents] if q.exists()), Path('.'))
        problem = (f'{up} is a file; give --run-dir a directory (new or existing)' if not up.is_dir() else
                   f'{up} is not writable; give --run-dir a directory you can write' if not _writable(up) else '')
        if problem:
            print(f'gmrt up: --run-dir {problem}', file=sys.stderr)
            return 2
    try:
        sc = load_scenario(args.scenario)
        if args.realtime:
            sc = sc.with_graph(mode='realtime')
        if args.exchange_rate is not None:
            if not 1.0 <= args.exchange_rate <= 1e5:
                raise ScenarioError(f'--exchange-rate must be in [1, 1e5] Hz, got {args.exchange_rate:g}')
            sc = sc.with_graph(exchange_rate=float(args.exchange_rate))
        if args.pace is not None:
            if not (math.isfinite(args.pace) and args.pace >= 0):
                raise ScenarioError(f'--pace must be a finite number >= 0, got {args.pace:g}')
            sc = sc.with_graph(pace=float(args.pace))
        if args.controller is not None:
            allowed = tuple(sc.graph.controllers) + ('none',)
            if args.controller not in allowed:
                raise ScenarioError(f"--controller must be one of {', '.join(allowed)} (graph.controllers of "
                                    f"{args.scenario}, or none), got {args.controller!r}")
            if args.controller != 'none' and args.controller in ('position_loop', 'lqg') \
                    and not sc.has(args.controller):
                raise ScenarioError(f"--controller {args.controller}: {args.scenario} runs no {args.controller} node "
                                    f"(graph.nodes: {', '.join(sc.graph.nodes)})")
            sc = sc.with_(controller=args.controller)
        if args.duration is not None:
            from gmrt_sim.graph_scenario import MAX_DURATION
            if not 0 < args.duration <= MAX_DURATION:
                raise ScenarioError(f'--duration must be in (0, {MAX_DURATION:g}] s of sim time, got {args.duration:g}')
            sc = sc.with_(duration=float(args.duration))
            late = [f'{c} at {t:g} s' for t, c in sc.switches if t >= sc.duration]
            if late:
                raise ScenarioError(f'--duration {args.duration:g} s ends the run before the scenario\'s switches '
                                    f'{", ".join(late)} (s of sim time); give a longer --duration or drop those '
                                    f'switches from {args.scenario}')
        if sc.duration_problem():
            raise ScenarioError(f'--duration: {sc.duration_problem()}' if args.duration is not None
                                else sc.duration_problem())
    except ScenarioError as exc:
        print(f'gmrt up: {exc}', file=sys.stderr)
        return 2
    if args.record:
        bag = Path(args.record)
        parent = next((p for p in [bag.parent, *bag.parent.parents] if p.exists()), Path('.'))
        problem = (f'{bag} exists already; choose a new bag name' if bag.exists() else
                   f'{bag}.partial exists (an interrupted recording): rebuild it with `gmrt bag recover '
                   f'{bag}.partial` or remove it' if bag.with_name(bag.name + '.partial').exists() else
                   f'{parent} is not a directory; give the bag a path in one' if not parent.is_dir() else
                   f'{parent} is not writable; record the bag elsewhere' if not _writable(parent) else '')
        if problem:
            print(f'gmrt up: --record {problem}', file=sys.stderr)
            return 2
    domain = None
    if args.domain != 'auto':
        try:
            domain = int(args.domain)
            if not 0 <= domain <= 232:
                raise ValueError
        except ValueError:
            print(f"gmrt up: --domain must be auto or a ROS domain ID 0..232 (0..101 everywhere), got "
                  f"{args.domain!r}", file=sys.stderr)
            return 2
    for name in ('watchdog', 'startup_timeout'):
        v = getattr(args, name)
        if v is not None and not (math.isfinite(v) and v > 0):
            print(f"gmrt up: --{name.replace('_', '-')} must be a positive number of seconds, got {v:g}",
                  file=sys.stderr)
            return 2
    return GraphLaunch(sc, args.record, args.storage, args.run_dir, args.verbose, domain=domain,
                       allow_faults=args.allow_faults, watchdog=args.watchdog,
                       controller_timeout=args.startup_timeout).run()


def _writable(d: Path) -> bool:
    """Whether a file can be made in directory `d` (os.access says yes for root on /proc)."""
    import tempfile as _tf
    try:
        fd, name = _tf.mkstemp(dir=d, prefix='.gmrt-up-probe-')
    except OSError:
        return False
    os.close(fd)
    os.unlink(name)
    return True


if __name__ == '__main__':
    sys.exit(main())
