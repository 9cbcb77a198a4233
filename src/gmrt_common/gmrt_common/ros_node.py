"""What every node of the graph shares: parameters with descriptors, QoS, stamps, status, main().

The axis parameters are declared from the schema (:func:`gmrt_common.schema.specs`):
every dotted key with its unit and meaning in the description, its range as a
FloatingPointRange / IntegerRange, read-only, and without a default - so a
node started with a params file validates exactly as the library does and a
missing, mistyped or out-of-range value stops it with the key named.
"""
from __future__ import annotations

import array
import math
import os
import sys
import threading
import time
import traceback
from typing import Any, Callable

import numpy as np
import rclpy
from builtin_interfaces.msg import Time
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from gmrt_common.axis_params import AxisParams
from gmrt_common.params import ParamError, params_from_flat
from gmrt_common.schema import specs

__all__ = ['GraphNode', 'short_endpoints', 'stamp', 'stamp_ns', 'LOCKSTEP_QOS', 'LOCKSTEP_SUB_QOS', 'STATUS_QOS', 'EVENTS_QOS', 'PROGRESS_QOS',
           'EVENTS_TOPIC', 'CLOCK_QOS', 'CLOCK_SUB_QOS', 'CLOCK_RECORD_QOS',
           'REALTIME_SUB_QOS', 'run_node', 'ConfigError',
           'graph_rates_param', 'float_array', 'spin_hot', 'HotSpinner']

#: lockstep topics: nothing may be lost, and a late subscriber gets what it missed
#: (a deeper history costs time on every publish; a recorder bounds its lag through the plant instead:
#: plant parameter wait_for_recorder)
LOCKSTEP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: how the lockstep nodes (and the recorder) read those topics: keep all. A reader's KEEP_LAST queue is
#: a ring: a flood of bad messages beside the graph (each rejected on arrival) pushed the one valid
#: message of a step out of it before the node took it, and the lockstep graph waited for it for ever.
#: With KEEP_ALL nothing a reader has not taken is dropped (a full reader makes the writers resend).
LOCKSTEP_SUB_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                              durability=DurabilityPolicy.TRANSIENT_LOCAL)

#: /clock is published reliable (any subscriber matches) and read best effort by the graph (ROS's
#: clock QoS): a reliable reader that falls behind makes a reliable writer wait, and the plant must not
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
CLOCK_SUB_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.BEST_EFFORT,
                           durability=DurabilityPolicy.VOLATILE)
#: lockstep recording of /clock: every tick (reliable and deep; volatile, as the clock publisher)
CLOCK_RECORD_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                              durability=DurabilityPolicy.VOLATILE)
#: real-time mode: how the nodes outside the hard loop (controllers, recorder) read the fast topics,
#: for the same reason (they take the latest; nothing waits for them)
REALTIME_SUB_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.BEST_EFFORT,
                              durability=DurabilityPolicy.VOLATILE)
STATUS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: events (safe stop, rejections, late demands, interlock trips): rare, and none may be lost; a supervisor
#: that joins late gets the history
EVENTS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: lockstep progress signals (recorder/progress): the latest one reaches a reader that matches late, so a
#: waiting node never misses the signal that would release it
PROGRESS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: the events topic (absolute: one per ROS domain, i.e. per graph)
EVENTS_TOPIC = '/events'

_TYPES = {float: ParameterType.PARAMETER_DOUBLE, int: ParameterType.PARAMETER_INTEGER,
          bool: ParameterType.PARAMETER_BOOL, str: ParameterType.PARAMETER_STRING,
          tuple: ParameterType.PARAMETER_DOUBLE_ARRAY}
_KIND_NAMES = {float: 'a number', int: 'an integer', bool: 'true or false', str: 'a string', list: 'a list'}
_PTYPES = {float: Parameter.Type.DOUBLE, int: Parameter.Type.INTEGER, bool: Parameter.Type.BOOL,
           str: Parameter.Type.STRING, tuple: Parameter.Type.DOUBLE_ARRAY}


class ConfigError(RuntimeError):
    """The node cannot start with these parameters (the message says which and why)."""


def float_array(a) -> array.array:
    """numpy float64 array -> array('d') (what a float64[] field stores, without a per-element check)."""
    out = array.array('d')
    out.frombytes(np.ascontiguousarray(a, dtype=float).tobytes())
    return out


def _lock_memory() -> bool:
    """mlockall(MCL_CURRENT | MCL_FUTURE): no page of a real-time process is reclaimed and faulted back in."""
    try:
        import ctypes
        libc = ctypes.CDLL('libc.so.6', use_errno=True)
        return libc.mlockall(1 | 2) == 0
    except OSError:
        return False


def short_endpoints(name: str, answer, viewer) -> list[str]:
    """The endpoints of node `name` whose middleware-matched peers (its ``~/endpoint_matches`` `answer`) fall
    short of the peers the ROS graph shows to `viewer` (a node): the start-up barrier's one rule."""
    short = []
    for topic, is_pub, got in zip(answer.topics, answer.is_publisher, answer.matched):
        peers = viewer.count_subscribers(topic) if is_pub else viewer.count_publishers(topic)
        if got < peers:
            short.append(f'{name} {"publisher" if is_pub else "subscription"} {topic}: {got} of {peers}')
    return short


def stamp(ns: int) -> Time:
    return Time(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


def stamp_ns(t: Time) -> int:
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


class GraphNode(Node):
    """A node of the graph: axis parameters declared from the schema, node parameters, status."""

    #: {params file: {section: flat parameters}} of the node's --params-file arguments (set by run_node)
    params_docs: dict = {}
    #: node parameters a node declares only in some modes (accepted in a params file in every mode)
    optional_parameters: tuple = ('realtime_priority',)

    def __init__(self, name: str, **kwargs):
        super().__init__(name, **kwargs)
        self.axis = self._declare_axis()
        self.mode = self.node_param('mode', 'lockstep', 'lockstep (data-driven sim time) or realtime (wall clock)')
        if self.mode not in ('lockstep', 'realtime'):
            raise ConfigError(f"parameter 'mode' must be lockstep or realtime, got {self.mode!r}")
        self.input_timeout = self.node_param(
            'input_timeout', 5.0, 'an input silent this long (wall s in lockstep, sim s in real time) counts as '
            'gone; so does a controller without a valid demand this long (sim s; drive)', unit='s', lo=0.01, hi=3600.0)
        self.startup_timeout = self.node_param(
            'startup_timeout', 60.0, 'wall seconds to wait for the first message of an expected input',
            unit='s', lo=0.1, hi=86400.0)
        self.cycles = 0
        self.deadline_misses = 0
        self.max_lateness = 0.0
        self.status_pub = None
        self._last_status_ns = -1
        self.input_guards: list = []
        self.silent = False
        self.now_ns = 0                 # the node's present sim time (stamps of its events)
        self.waiting_for = ''           # lockstep: the input the node waits for ('' if none)
        self.waiting_since: float | None = None
        self._event_pub = None
        self._reported: dict[str, tuple[int, int]] = {}   # guard name -> (rejected count reported, at t_ns)
        self.event_counts: dict[str, int] = {}

    #: the middleware's own topics, not part of the graph's contract
    _OWN_TOPICS = ('/parameter_events', '/rosout')

    def _endpoint_matches(self, _request, response):
        """The start-up barrier's question: each topic endpoint and the peers the middleware matched to it."""
        for ends, is_pub in ((self.publishers, True), (self.subscriptions, False)):
            for e in ends:
                if e.topic_name in self._OWN_TOPICS:
                    continue
                response.topics.append(e.topic_name)
                response.is_publisher.append(is_pub)
                response.matched.append(e.get_subscription_count() if is_pub else e.get_publisher_count())
        return response

    # ----------------------------------------------------------- parameters
    def _declare_axis(self) -> AxisParams:
        """Declare the axis set from the schema, after checking the overrides with the library's rules."""
        from gmrt_common.node_params import file_of, is_ros_own
        from gmrt_common.params import join_problems, key_problems
        schema = specs(AxisParams)
        overrides = self._parameter_overrides
        axis = {k: p.value for k, p in overrides.items()
                if k in schema or ('.' in k and not is_ros_own(k))}   # node parameters have no dots
        files = list(self.params_docs)
        if not axis:
            raise ConfigError('no axis parameters: give the axis set, --ros-args --params-file config/azimuth.yaml'
                              + (f" ({', '.join(files)} holds none for node {self.get_name()})" if files else ''))
        values, problems = key_problems(axis, schema)
        if problems:
            located = []
            for p in problems:
                key = p.split("'")[1] if "'" in p else ''
                where = file_of(key, self.params_docs) if key in axis else ''
                located.append(p + (f' [{where}]' if where and len(files) > 1 else ''))
            raise ConfigError(join_problems(', '.join(files) or f'node {self.get_name()} parameters', located))
        for key, spec in schema.items():
            desc = ParameterDescriptor(name=key, type=_TYPES[spec.kind], read_only=True,
                                       description=f'{spec.doc} [{spec.unit or "-"}]'
                                       + (f' one of: {", ".join(spec.choices)}' if spec.choices else ''))
            if spec.kind is float and spec.lo is not None and spec.hi is not None:
                desc.floating_point_range = [FloatingPointRange(from_value=float(spec.lo), to_value=float(spec.hi),
                                                                step=0.0)]
            elif spec.kind is int and spec.lo is not None and spec.hi is not None:
                desc.integer_range = [IntegerRange(from_value=int(spec.lo), to_value=int(spec.hi), step=1)]
            # the library's value (an integer where a number is due is a number, as load_params reads it)
            v = values[key]
            overrides[key] = Parameter(key, value=list(v) if isinstance(v, tuple) else v)
            self.declare_parameter(key, _PTYPES[spec.kind], desc)
        try:
            return params_from_flat(values, AxisParams, source=', '.join(files) or f'node {self.get_name()} parameters')
        except ParamError as exc:
            raise ConfigError(str(exc)) from None

    def node_param(self, name: str, default: Any, doc: str, unit: str = '', lo: float | None = None,
                   hi: float | None = None, read_only: bool = True, choices: tuple | None = None) -> Any:
        kind = type(default)
        given = self._parameter_overrides.get(name)
        if kind is float and given is not None and type(given.value) is int:
            self._parameter_overrides[name] = Parameter(name, value=float(given.value))   # as the library reads it
        desc = ParameterDescriptor(name=name, read_only=read_only,
                                   description=f'{doc} [{unit or "-"}]'
                                   + (f' one of: {", ".join(choices)}' if choices else ''))
        if kind is float and lo is not None and hi is not None:
            desc.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
        elif kind is int and lo is not None and hi is not None:
            desc.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
        try:
            value = self.declare_parameter(name, default, desc).value
        except InvalidParameterTypeException:
            got = self._parameter_overrides[name].value
            raise ConfigError(f"parameter '{name}': expected {_KIND_NAMES.get(kind, kind.__name__)}, got {got!r}"
                              + self._where(name)) from None
        except InvalidParameterValueException:
            got = self._parameter_overrides[name].value
            raise ConfigError(f"parameter '{name}': {got!r} is outside [{lo:g}, {hi:g}] {unit}" + self._where(name)) \
                from None
        if choices and value not in choices:
            raise ConfigError(f"parameter '{name}' must be one of {', '.join(choices)}, got {value!r}" + self._where(name))
        if isinstance(value, float) and not math.isfinite(value):
            raise ConfigError(f"parameter '{name}' is not finite" + self._where(name))
        return value

    def _where(self, name: str) -> str:
        from gmrt_common.node_params import file_of
        where = file_of(name, self.params_docs)
        return f' (in {where})' if where else ''

    def check_unknown_parameters(self) -> None:
        """Refuse overrides no parameter of this node declares (as the library refuses unknown keys)."""
        from gmrt_common.node_params import unknown_node_parameters
        problems = unknown_node_parameters(self._parameter_overrides, self._parameters, self.get_name(),
                                           self.params_docs, self.optional_parameters)
        if problems:
            raise ConfigError('\n  '.join([''] + problems) if len(problems) > 1 else problems[0])

    def on_shutdown(self) -> None:
        """Called once when the node stops (publish a last status, close files)."""

    def realtime_setup(self) -> str:
        """Real-time mode: raise the scheduling priority (parameter realtime_priority: SCHED_FIFO
        priority, 0 = leave it) and freeze the objects made so far out of the garbage collector."""
        prio = self.node_param('realtime_priority', 10, 'real-time mode: SCHED_FIFO priority of this process '
                               '(0: normal scheduling)', '1', 0, 99)
        import gc
        gc.collect()
        gc.freeze()
        locked = _lock_memory()
        if prio <= 0:
            return 'normal scheduling'
        try:
            # every thread of the process: the DDS receive threads deliver the lockstep messages
            tids = [int(t) for t in os.listdir('/proc/self/task')] if os.path.isdir('/proc/self/task') else [0]
            for tid in tids:
                try:
                    os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(prio))
                except ProcessLookupError:
                    pass
            return f'SCHED_FIFO priority {prio} on {len(tids)} threads' + (', memory locked' if locked else '')
        except (PermissionError, OSError, AttributeError) as exc:
            try:
                os.nice(-10)
                return f'nice -10 (SCHED_FIFO refused: {exc})'
            except OSError:
                return f'normal scheduling (SCHED_FIFO refused: {exc})'

    # --------------------------------------------------------------- status
    def make_status(self, msg_type, topic: str, event_type=None, matches_type=None) -> None:
        """The node's status publisher (type gmrt_msgs/Status) and, with `event_type` (gmrt_msgs/Event), its
        /events publisher; with `matches_type` (gmrt_msgs/srv/EndpointMatches) its ``~/endpoint_matches``
        service, which `gmrt up`'s start-up barrier asks (the types are passed in: this package sits on the
        ground floor beside gmrt_msgs)."""
        Event = event_type
        if matches_type is not None:
            self.create_service(matches_type, '~/endpoint_matches', self._endpoint_matches)
        self.status_pub = self.create_publisher(msg_type, topic, STATUS_QOS)
        self._status_type = msg_type
        if Event is not None:
            self._event_pub = self.create_publisher(Event, EVENTS_TOPIC, EVENTS_QOS)
            self._event_type = Event
        self.create_timer(1.0, self._report_waiting)

    # --------------------------------------------------------------- events
    def emit(self, kind: str, severity: str, topic: str, reason: str, t_ns: int | None = None,
             count: int = 1) -> None:
        """Publish one event on /events (and log it): severity info, fault or safety."""
        self.event_counts[kind] = self.event_counts.get(kind, 0) + count
        text = f'{kind}: {reason}' + (f' (x{count})' if count > 1 else '')
        if severity == 'safety':     # (rclpy wants one severity per call site)
            self.get_logger().error(text)
        elif severity == 'fault':
            self.get_logger().warning(text)
        else:
            self.get_logger().info(text)
        if self._event_pub is None:
            return
        m = self._event_type()
        m.header.stamp = stamp(self.now_ns if t_ns is None else t_ns)
        m.header.frame_id = getattr(getattr(self, 'axis', None), 'axis', '')
        m.node, m.kind, m.severity, m.topic, m.reason, m.count = self.get_name(), kind, severity, topic, reason, count
        self._event_pub.publish(m)

    def report_rejections(self, t_ns: int, force: bool = False) -> None:
        """A rejection event per input: the first one at once, then the count once per second of sim time."""
        for g in self.input_guards:
            done, at = self._reported.get(g.name, (0, -1))
            if g.rejected > done and (force or done == 0 or t_ns - at >= 1_000_000_000):
                self._reported[g.name] = (g.rejected, t_ns)
                self.emit('rejected', 'fault', g.name, g.last_reason, t_ns, count=g.rejected - done)

    def wait_for(self, what: str) -> None:
        """Lockstep: the node waits for `what` ('' : no longer waiting); reported after 1 s of wall time."""
        if what != self.waiting_for:
            self.waiting_for = what
            self.waiting_since = time.monotonic() if what else None

    def _report_waiting(self) -> None:
        if self.waiting_for and self.waiting_since is not None and time.monotonic() - self.waiting_since > 1.0:
            self.publish_status(self.now_ns, force=True)

    def publish_status(self, t_ns: int, force: bool = False) -> None:
        """Status once per second of sim time, and at once after a rejection (fault)."""
        if self.status_pub is None:
            return
        self.now_ns = max(self.now_ns, t_ns)
        fault = any(g.fault for g in self.input_guards)
        self.report_rejections(t_ns, force)
        if not (force or fault or self._last_status_ns < 0 or t_ns - self._last_status_ns >= 1_000_000_000):
            return
        self._last_status_ns = t_ns
        m = self._status_type()
        m.header.stamp = stamp(t_ns)
        m.node = self.get_name()
        m.mode = self.mode
        m.fault = fault
        m.safe_stop = bool(self.silent)
        m.inputs = [g.name for g in self.input_guards]
        m.rejected = [int(g.rejected) for g in self.input_guards]
        reasons = [g.last_reason for g in self.input_guards if g.last_reason]
        m.last_reason = reasons[-1] if reasons else ''
        m.cycles = int(self.cycles)
        m.deadline_misses = int(self.deadline_misses)
        m.max_lateness = float(self.max_lateness)
        waiting = self.waiting_since is not None and time.monotonic() - self.waiting_since > 1.0
        m.waiting_for = self.waiting_for if waiting else ''
        m.waiting = time.monotonic() - self.waiting_since if waiting else 0.0
        self.status_pub.publish(m)
        for g in self.input_guards:
            g.fault = False


def _node_help(factory: Callable, label: str) -> str:
    """What `ros2 run PKG EXE --help` prints: the node module's docstring and how to start it."""
    import inspect
    mod = inspect.getmodule(factory)
    doc = inspect.cleandoc(mod.__doc__) if mod is not None and mod.__doc__ else f'the {label} node'
    return (f'{doc}\n\nusage: {label} --ros-args --params-file config/azimuth.yaml [-p NAME:=VALUE ...] '
            f'[-r __ns:=/NAMESPACE]\n\nEvery parameter with its unit, range and meaning: '
            f'`ros2 param describe /{label} NAME` while it runs, or docs/node_graph.md ("Parameters").')


def _exe_name(args: list[str]) -> str:
    return os.path.basename(args[0]) if args else 'node'


def run_node(factory: Callable[[], Node], args: list[str] | None = None, spin: Callable | None = None) -> int:
    """Create the node, spin it until shutdown (Ctrl-C, SIGTERM), exit 0; a configuration error exits 2.

    Bad input is one line naming the file or parameter and the fix: every --params-file is checked
    before rcl reads it (:mod:`gmrt_common.node_params`), the overrides with the library's rules, and
    an override the node does not declare is refused.
    """
    from gmrt_common.node_params import check_files, check_overrides, params_files
    from gmrt_common.startup import guarded, mark_started, spinning
    from rclpy.signals import SignalHandlerOptions
    import faulthandler
    import signal
    faulthandler.register(signal.SIGUSR1, all_threads=True)   # `kill -USR1 PID`: where is it stuck?
    args = list(args if args is not None else sys.argv)
    label = _exe_name(args)
    own = args[1:args.index('--ros-args')] if '--ros-args' in args else args[1:]
    if '-h' in own or '--help' in own:
        try:
            print(_node_help(factory, label), flush=True)
        except BrokenPipeError:            # `| head`: the reader has what it wanted
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    try:
        GraphNode.params_docs = check_files(params_files(args))
        check_overrides(args)
    except ParamError as exc:
        print(f'[{label}] configuration error: {exc}', file=sys.stderr)
        return 2
    try:
        # a guarded executable takes SIGINT/SIGTERM in its own thread (gmrt_common.startup); rclpy's
        # handlers would never run there, and in the instant before mark_started() would take a SIGTERM
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO if guarded() else None)
    except Exception as exc:   # noqa: BLE001 - rcl's RCLError for arguments it cannot parse
        print(f'[{label}] cannot start: {str(exc).splitlines()[0]}', file=sys.stderr)
        return 2
    mark_started()
    node = None
    try:
        with spinning():                  # (a stop signal raises KeyboardInterrupt here, not in the cleanup)
            node = factory()
            if isinstance(node, GraphNode):
                node.check_unknown_parameters()
                files = ', '.join(GraphNode.params_docs) or 'overrides'
                node.get_logger().info(f'up: {node.mode}, parameters from {files}; Ctrl-C stops it')
            prof = None
            if os.environ.get('GMRT_PROFILE_DIR'):
                import cProfile
                prof = cProfile.Profile()
                prof.enable()
            try:
                if spin is not None:
                    spin(node)
                else:
                    rclpy.spin(node)
            finally:
                if prof is not None:
                    prof.disable()
                    prof.dump_stats(os.path.join(os.environ['GMRT_PROFILE_DIR'], f'{node.get_name()}.prof'))
    except ConfigError as exc:
        print(f'[{getattr(node, "get_name", lambda: label)()}] configuration error: {exc}', file=sys.stderr)
        return 2
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    except Exception:   # noqa: BLE001 - report and fail, unless it is the shutdown itself
        if not rclpy.ok():
            # Ctrl-C / SIGTERM shut the context down while the node was waiting: rcl then fails the wait
            # set ("failed to initialize wait set"); that is the requested stop, not an error
            return 0
        traceback.print_exc()
        return 1
    finally:
        if node is not None:
            try:
                node.on_shutdown()
            except BaseException:   # noqa: BLE001 - a late KeyboardInterrupt must not skip the rest
                pass
            try:
                node.destroy_node()
            except BaseException:   # noqa: BLE001 - the context may be gone already
                pass
        rclpy.try_shutdown()        # (idempotent: the stop-signal thread may have shut it down already)
    return 0


def wall() -> float:
    return time.monotonic()


def graph_rates_param(node: GraphNode):
    """Declare the graph's rate parameters on `node` and return (Rates, {controller: period ns}).

    Every node declares the same ones, so that all compute the same time grid.
    """
    from gmrt_common.graph import Rates, base_tick, controller_period
    p = node.axis
    ex = node.node_param('exchange_rate', 200.0, 'plant <-> drive exchange rate', 'Hz', 1.0, 100000.0)
    st = node.node_param('state_rate', 100.0, 'rate of plant/state and drive/state', 'Hz', 0.1, 100000.0)
    wr = node.node_param('wind_rate', 20.0, 'wind sample rate', 'Hz', 0.1, 100000.0)
    cr = node.node_param('clock_rate', 100.0, '/clock publication rate', 'Hz', 0.1, 100000.0)
    names = node.node_param('controllers', ['position_loop', 'lqg'],
                            'controllers of the graph (their tick periods set the base tick grid)')
    periods = {c: controller_period(p, c) for c in names}
    try:
        rates = Rates.from_hz(p.sim.h, ex, base_tick(list(periods.values()) + [controller_period(p, 'position_loop')]),
                              st, wr, cr)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    return rates, periods


class HotSpinner:
    """Serve a node's `hot` subscriptions (default: all) through a small rcl wait set of their own.

    rclpy's executor rebuilds its wait set and walks every entity (parameter
    services, timers) for each callback, which costs more than the physics of
    an exchange interval. The hot inputs are taken and dispatched here directly
    (the same callbacks the executor would call); everything else (services,
    timers) is served by the executor between them, at least every
    `service_period` seconds.
    """

    def __init__(self, node: Node, hot: list | None = None, service_period: float = 0.02):
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
        self.node = node
        self.ctx = node.context
        self.hot = list(node.subscriptions) if hot is None else list(hot)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(node)
        self.ws = _rclpy.WaitSet(len(self.hot), 0, 0, 0, 0, 0, self.ctx.handle)
        self.service_period = service_period
        self.last_service = time.monotonic()

    def once(self, timeout: float) -> bool:
        """Wait up to `timeout` s for hot messages, dispatch them; serve the rest when due. True if any came."""
        ws = self.ws
        ws.clear_entities()
        for s in self.hot:
            ws.add_subscription(s.handle)
        with self.ctx.handle:
            ws.wait(max(0, int(timeout * 1e9)))
        got = False
        for i, s in enumerate(self.hot):
            if ws.is_ready('subscription', i):
                while True:
                    with s.handle:
                        taken = s.handle.take_message(s.msg_type, s.raw)
                    if taken is None:
                        break
                    got = True
                    s.callback(taken[0])
        now = time.monotonic()
        if (not got and timeout >= self.service_period) or now - self.last_service >= self.service_period:
            self.last_service = now
            self.executor.spin_once(timeout_sec=0.0)
        return got

    def spin(self, until: Callable[[], bool] | None = None) -> None:
        while self.ctx.ok() and not (until is not None and until()):
            self.once(self.service_period)

    def close(self) -> None:
        self.executor.remove_node(self.node)
        self.executor.shutdown(timeout_sec=0.1)


def spin_hot(node: Node, hot: list | None = None, service_period: float = 0.02,
             until: Callable[[], bool] | None = None) -> None:
    """Spin `node` with a :class:`HotSpinner` until the context shuts down (or `until()`)."""
    sp = HotSpinner(node, hot, service_period)
    try:
        sp.spin(until)
    finally:
        sp.close()
