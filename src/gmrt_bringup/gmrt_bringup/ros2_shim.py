"""A small `ros2` for environments without ros2cli (it is not on PyPI).

    ros2 run <package> <executable> [args...]        as ros2run: <prefix>/lib/<package>/<executable>
    ros2 param list <node>
    ros2 param get <node> <name>
    ros2 param set <node> <name> <value>             value parsed as YAML, like ros2cli
    ros2 param describe <node> <name>
    ros2 node list
    ros2 topic list [-t]
    ros2 topic echo <topic> [--once] [--no-arr]      messages as YAML, like ros2cli
    ros2 topic hz <topic> [--window N]               wall-clock rate, printed each second like ros2cli

`bin/ros2` runs a real ros2cli instead when one is installed elsewhere on PATH.
Output and exit codes follow ros2cli's where they overlap.
"""
from __future__ import annotations

from gmrt_common.startup import quiet_interrupt

quiet_interrupt('ros2')   # Ctrl-C before the executable starts: one line, no traceback

import argparse
import os
import sys
import time

__all__ = ['main']

_TYPE_NAMES = {1: 'Boolean', 2: 'Integer', 3: 'Double', 4: 'String', 5: 'Byte values', 6: 'Boolean values',
               7: 'Integer values', 8: 'Double values', 9: 'String values'}


def _run(args: argparse.Namespace) -> int:
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    try:
        prefix = get_package_prefix(args.package)
    except PackageNotFoundError:
        print(f'Package not found: {args.package}', file=sys.stderr)
        return 1
    libdir = os.path.join(prefix, 'lib', args.package)
    path = os.path.join(libdir, args.executable)
    if not (os.path.isfile(path) and os.access(path, os.X_OK)):
        have = sorted(f for f in os.listdir(libdir) if os.access(os.path.join(libdir, f), os.X_OK)) \
            if os.path.isdir(libdir) else []
        print(f"No executable found: '{args.executable}' in package '{args.package}'"
              + (f" (available: {', '.join(have)})" if have else ''), file=sys.stderr)
        return 1
    cmd = [path] + list(args.argv)
    if args.prefix:
        import shlex
        cmd = shlex.split(args.prefix) + cmd
    sys.stdout.flush()
    os.execvp(cmd[0], cmd)
    return 0   # not reached


def _node_name(name: str) -> str:
    return name if name.startswith('/') else '/' + name


def _value_from_text(text: str):
    """ros2cli's rule: the value is YAML (true -> bool, 1 -> int, 1.0 -> float, [1.0, 2.0] -> array, else str)."""
    import yaml
    from rcl_interfaces.msg import ParameterType, ParameterValue
    try:
        v = yaml.safe_load(text)
    except yaml.YAMLError:
        v = text
    pv = ParameterValue()
    if isinstance(v, bool):
        pv.type, pv.bool_value = ParameterType.PARAMETER_BOOL, v
    elif isinstance(v, int):
        pv.type, pv.integer_value = ParameterType.PARAMETER_INTEGER, v
    elif isinstance(v, float):
        pv.type, pv.double_value = ParameterType.PARAMETER_DOUBLE, v
    elif isinstance(v, list) and v and all(isinstance(x, bool) for x in v):
        pv.type, pv.bool_array_value = ParameterType.PARAMETER_BOOL_ARRAY, v
    elif isinstance(v, list) and v and all(isinstance(x, int) and not isinstance(x, bool) for x in v):
        pv.type, pv.integer_array_value = ParameterType.PARAMETER_INTEGER_ARRAY, v
    elif isinstance(v, list) and v and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
        pv.type, pv.double_array_value = ParameterType.PARAMETER_DOUBLE_ARRAY, [float(x) for x in v]
    elif isinstance(v, list) and v and all(isinstance(x, str) for x in v):
        pv.type, pv.string_array_value = ParameterType.PARAMETER_STRING_ARRAY, v
    else:
        pv.type, pv.string_value = ParameterType.PARAMETER_STRING, text if not isinstance(v, str) else v
    return pv


def _value_text(pv) -> str | None:
    t = pv.type
    if t == 0:
        return None
    kind = _TYPE_NAMES.get(t, 'Unknown')
    field = {1: 'bool_value', 2: 'integer_value', 3: 'double_value', 4: 'string_value', 5: 'byte_array_value',
             6: 'bool_array_value', 7: 'integer_array_value', 8: 'double_array_value',
             9: 'string_array_value'}[t]
    v = getattr(pv, field)
    if t >= 5:
        return f'{kind} are: {list(v)}'
    return f'{kind} value is: {v}'


class _Client:
    def __init__(self, timeout: float):
        import rclpy
        from rclpy.signals import SignalHandlerOptions
        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
        self.rclpy = rclpy
        self.node = rclpy.create_node(f'_ros2_shim_{os.getpid()}')
        self.timeout = timeout

    def call(self, srv_type, name: str, request):
        cli = self.node.create_client(srv_type, name)
        t0 = time.monotonic()
        while not cli.wait_for_service(timeout_sec=0.1):
            if time.monotonic() - t0 > self.timeout:
                return None
        fut = cli.call_async(request)
        self.rclpy.spin_until_future_complete(self.node, fut, timeout_sec=self.timeout)
        return fut.result() if fut.done() else None

    def close(self):
        self.node.destroy_node()
        self.rclpy.try_shutdown()

    def wait_discovery(self, seconds: float = 1.0) -> None:
        """Spin at least `seconds`, and on until the graph has stopped growing for half a second."""
        t0 = time.monotonic()
        last, changed = -1, t0
        while True:
            self.rclpy.spin_once(self.node, timeout_sec=0.05)
            now = time.monotonic()
            n = len(self.node.get_node_names_and_namespaces()) + len(self.node.get_topic_names_and_types())
            if n != last:
                last, changed = n, now
            if now - t0 >= seconds and now - changed >= 1.0 or now - t0 > max(seconds, 10.0):
                return


def _param(args: argparse.Namespace) -> int:
    from rcl_interfaces.msg import Parameter
    from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters, SetParameters
    node = _node_name(args.node)
    c = _Client(args.timeout)
    try:
        if args.verb == 'list':
            req = ListParameters.Request()
            res = c.call(ListParameters, f'{node}/list_parameters', req)
            if res is None:
                print(f'Node not found: {node}', file=sys.stderr)
                return 1
            for n in sorted(res.result.names):
                print(f'  {n}')
            return 0
        if args.verb == 'get':
            res = c.call(GetParameters, f'{node}/get_parameters', GetParameters.Request(names=[args.name]))
            if res is None:
                print(f'Node not found: {node}', file=sys.stderr)
                return 1
            text = _value_text(res.values[0]) if res.values else None
            if text is None:
                print(f'Parameter not set: {args.name}', file=sys.stderr)
                return 1
            print(text)
            return 0
        if args.verb == 'describe':
            res = c.call(DescribeParameters, f'{node}/describe_parameters',
                         DescribeParameters.Request(names=[args.name]))
            if res is None or not res.descriptors:
                print(f'Node not found or no parameter: {node} {args.name}', file=sys.stderr)
                return 1
            d = res.descriptors[0]
            print(f'Parameter name: {d.name}\n  Type: {_TYPE_NAMES.get(d.type, d.type)}\n  Description: {d.description}')
            for r in d.floating_point_range:
                print(f'  Constraints:\n    Min value: {r.from_value}\n    Max value: {r.to_value}')
            for r in d.integer_range:
                print(f'  Constraints:\n    Min value: {r.from_value}\n    Max value: {r.to_value}')
            if d.read_only:
                print('  Read only: true')
            return 0
        if args.verb == 'set':
            req = SetParameters.Request(parameters=[Parameter(name=args.name, value=_value_from_text(args.value))])
            res = c.call(SetParameters, f'{node}/set_parameters', req)
            if res is None:
                print(f'Node not found: {node}', file=sys.stderr)
                return 1
            r = res.results[0]
            if r.successful:
                print('Set parameter successful')
                return 0
            print('Setting parameter failed' + (f': {r.reason}' if r.reason else ''))
            return 1
    finally:
        c.close()
    return 2


def _node_list(args) -> int:
    c = _Client(args.timeout)
    try:
        c.wait_discovery(args.spin_time)
        for name, ns in sorted(c.node.get_node_names_and_namespaces()):
            if name.startswith('_ros2_shim_'):
                continue
            print(f'{ns.rstrip("/")}/{name}')
    finally:
        c.close()
    return 0


def _topic_list(args) -> int:
    c = _Client(args.timeout)
    try:
        c.wait_discovery(args.spin_time)
        for name, types in sorted(c.node.get_topic_names_and_types()):
            print(f'{name} [{", ".join(types)}]' if args.show_types else name)
    finally:
        c.close()
    return 0


def _subscribe(c: _Client, topic: str, callback, depth: int) -> bool:
    """Subscribe `callback` to `topic` once its type is known (within c.timeout); False, with ros2cli's
    warning, when the topic does not appear."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < c.timeout:
        for name, types in c.node.get_topic_names_and_types():
            if name == topic and types:
                from gmrt_bringup.bag import msg_class
                c.node.create_subscription(msg_class(types[0]), topic, callback, depth)
                return True
        c.rclpy.spin_once(c.node, timeout_sec=0.1)
    print(f'WARNING: topic [{topic}] does not appear to be published yet\n'
          f'Could not determine the type for the passed topic', file=sys.stderr)
    return False


def _yaml_lines(msg, indent: str = '', no_arr: bool = False) -> list[str]:
    """ros2cli's echo layout: one `field: value` per line, nested messages indented, arrays as YAML lists."""
    out = []
    for name in msg.get_fields_and_field_types():
        v = getattr(msg, name)
        if hasattr(v, 'get_fields_and_field_types'):
            out.append(f'{indent}{name}:')
            out += _yaml_lines(v, indent + '  ', no_arr)
        elif isinstance(v, (list, tuple)) or (hasattr(v, 'tolist') and not isinstance(v, (str, bytes))):
            items = list(v.tolist() if hasattr(v, 'tolist') else v)
            if no_arr:
                out.append(f"{indent}{name}: '<array type: {type(items[0]).__name__ if items else 'empty'}"
                           f"[{len(items)}]>'")
            elif not items:
                out.append(f'{indent}{name}: []')
            else:
                out.append(f'{indent}{name}:')
                out += [f'{indent}- {x!r}' if isinstance(x, str) else f'{indent}- {x}' for x in items]
        elif isinstance(v, str):
            out.append(f"{indent}{name}: {v}" if v else f"{indent}{name}: ''")
        elif isinstance(v, bool):
            out.append(f'{indent}{name}: {str(v).lower()}')
        else:
            out.append(f'{indent}{name}: {v}')
    return out


def _topic_echo(args) -> int:
    c = _Client(args.timeout)
    topic = _node_name(args.topic)
    try:
        done = []

        def cb(msg):
            print('\n'.join(_yaml_lines(msg, no_arr=args.no_arr)) + '\n---', flush=True)
            done.append(1)
        if not _subscribe(c, topic, cb, 10):
            return 1
        while not (args.once and done):
            c.rclpy.spin_once(c.node, timeout_sec=0.1)
    except KeyboardInterrupt:
        pass
    finally:
        c.close()
    return 0


def _topic_hz(args) -> int:
    import statistics
    c = _Client(args.timeout)
    topic = _node_name(args.topic)
    try:
        stamps: list[float] = []
        if not _subscribe(c, topic, lambda _m: stamps.append(time.monotonic()), 100):
            return 1
        last_print = time.monotonic()
        t_end = None if args.duration is None else last_print + args.duration
        while t_end is None or time.monotonic() < t_end:
            c.rclpy.spin_once(c.node, timeout_sec=0.05)
            if time.monotonic() - last_print >= 1.0:
                last_print = time.monotonic()
                win = stamps[-(args.window + 1):]
                if len(win) < 2:
                    print('no new messages')
                    continue
                d = [b - a for a, b in zip(win, win[1:])]
                mean = statistics.fmean(d)
                print(f'average rate: {1.0 / mean:.3f}\n\tmin: {min(d):.3f}s max: {max(d):.3f}s std dev: '
                      f'{statistics.pstdev(d):.5f}s window: {len(win)}', flush=True)
    except KeyboardInterrupt:
        pass
    finally:
        c.close()
    return 0


def main(argv: list[str] | None = None) -> int:
    fmt = argparse.RawDescriptionHelpFormatter
    ap = argparse.ArgumentParser(prog='ros2', formatter_class=fmt,
                                 description='ros2: the gmrt-servo shim (no ros2cli is installed).\nThe commands '
                                             'below behave as ros2cli\'s, with its output and exit codes.',
                                 epilog='ros2 COMMAND --help and ros2 COMMAND VERB --help describe each one.')
    sub = ap.add_subparsers(dest='command', required=True, metavar='COMMAND')
    r = sub.add_parser('run', help='run an executable of a package (ros2 run PKG EXE [--ros-args ...])',
                       description='run <prefix>/lib/PKG/EXE of a package found through the ament index, with the '
                                   'arguments after it (e.g. --ros-args --params-file config/azimuth.yaml)')
    r.add_argument('--prefix', help='prefix command, e.g. "gdb -ex run --args"')
    r.add_argument('package', help='package name, e.g. gmrt_plant')
    r.add_argument('executable', help='executable of the package, e.g. plant')
    r.add_argument('argv', nargs=argparse.REMAINDER, help='arguments for the executable')
    p = sub.add_parser('param', help='list, get, set or describe the parameters of a running node',
                       description='the parameters of a running node, over its rcl_interfaces services')
    psub = p.add_subparsers(dest='verb', required=True, metavar='VERB')
    verbs = {'list': ('the parameter names of a node', []),
             'get': ('the value of one parameter', ['name']),
             'describe': ('type, description, range and read-only flag of a parameter', ['name']),
             'set': ('set a parameter (the value is parsed as YAML, as ros2cli does: 1.0 double, 1 integer, '
                     'true bool, [1.0, 2.0] array, else string)', ['name', 'value'])}
    for verb, (what, extra) in verbs.items():
        q = psub.add_parser(verb, help=what, description=what)
        q.add_argument('node', help='node name, e.g. /drive')
        for e in extra:
            q.add_argument(e, help={'name': 'parameter name, e.g. controller', 'value': 'the new value'}[e])
        q.add_argument('--timeout', type=float, default=5.0, help='seconds to wait for the node (default 5)')
    n = sub.add_parser('node', help='list the running nodes', description='the nodes of the ROS graph')
    nsub = n.add_subparsers(dest='verb', required=True, metavar='VERB')
    nl = nsub.add_parser('list', help='the fully qualified names of the running nodes',
                         description='the fully qualified names of the running nodes')
    nl.add_argument('--spin-time', type=float, default=3.0, help='seconds to discover the graph (default 3)')
    nl.add_argument('--timeout', type=float, default=5.0, help='seconds to wait at most (default 5)')
    t = sub.add_parser('topic', help='list topics, print their messages, measure their rate',
                       description='the topics of the ROS graph')
    tsub = t.add_subparsers(dest='verb', required=True, metavar='VERB')
    tl = tsub.add_parser('list', help='the topics of the graph (-t: with their types)',
                         description='the topics of the graph')
    tl.add_argument('-t', '--show-types', action='store_true', help='show each topic\'s message type')
    tl.add_argument('--spin-time', type=float, default=3.0, help='seconds to discover the graph (default 3)')
    tl.add_argument('--timeout', type=float, default=5.0, help='seconds to wait at most (default 5)')
    te = tsub.add_parser('echo', help='print the messages of a topic (YAML)',
                         description='print the messages of a topic as YAML, in ros2cli\'s layout')
    te.add_argument('topic', help='topic name, e.g. /plant/state')
    te.add_argument('--once', action='store_true', help='print one message and exit')
    te.add_argument('--no-arr', action='store_true', help='print array fields as their size only')
    te.add_argument('--timeout', type=float, default=5.0, help='seconds to wait for the topic (default 5)')
    th = tsub.add_parser('hz', help='wall-clock rate of a topic (at the default pace 1 this is the sim rate)',
                         description='the rate at which a topic\'s messages arrive (wall clock), printed each '
                                     'second as ros2cli does')
    th.add_argument('topic', help='topic name, e.g. /plant/measurement')
    th.add_argument('--window', '-w', type=int, default=10000, help='messages in the window (default 10000)')
    th.add_argument('--duration', type=float, help='stop after this many seconds (default: Ctrl-C)')
    th.add_argument('--timeout', type=float, default=5.0, help='seconds to wait for the topic (default 5)')
    args = ap.parse_args(sys.argv[1:] if argv is None else argv)
    if args.command == 'run':
        if args.argv and args.argv[0] == '--':
            args.argv = args.argv[1:]
        return _run(args)
    if args.command == 'param':
        return _param(args)
    if args.command == 'node':
        return _node_list(args)
    return {'list': _topic_list, 'echo': _topic_echo, 'hz': _topic_hz}[args.verb](args)


if __name__ == '__main__':
    sys.exit(main())
