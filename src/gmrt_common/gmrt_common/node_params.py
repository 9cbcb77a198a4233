"""A node's parameters checked exactly as the library checks a parameter file, ROS-free.

rcl reads ``--params-file`` itself and hands rclpy the values as overrides; a
key nobody declares is silently ignored there, and a file rcl cannot parse
fails inside ``rclpy.init`` with an RCLError. The graph's nodes instead:

* check every ``--params-file`` before rcl sees it (:func:`check_files`: readable,
  UTF-8 YAML, node sections with ``ros__parameters``, not empty), one line each;
* check the axis keys among the overrides with the library's own rules
  (:func:`gmrt_common.params.key_problems`: unknown keys with the closest name,
  missing keys, types, ranges) and name the file a key came from;
* refuse overrides that no parameter of the node declares (:func:`unknown_node_parameters`).
"""
from __future__ import annotations

from typing import Any, Iterable, Mapping

from gmrt_common.params import read_params_doc, suggest

__all__ = ['params_files', 'check_files', 'check_overrides', 'file_of', 'unknown_node_parameters', 'is_ros_own', 'ROS_OWN']

#: parameters rclpy and ROS tools declare or accept on every node
ROS_OWN = ('use_sim_time', 'start_type_description_service')


def params_files(args: Iterable[str]) -> list[str]:
    """The ``--params-file FILE`` arguments among a node's ROS arguments (in order)."""
    args = list(args)
    out, ros = [], False
    for i, a in enumerate(args):
        if a == '--ros-args':
            ros = True
        elif a == '--':
            ros = False
        elif ros and a == '--params-file' and i + 1 < len(args):
            out.append(args[i + 1])
    return out


def check_overrides(args: Iterable[str]) -> None:
    """Every ``-p name:=value`` among the ROS arguments well formed (rcl would fail with an RCLError)."""
    import yaml
    from gmrt_common import yamlio
    from gmrt_common.params import ParamError
    args = list(args)
    ros = False
    for i, a in enumerate(args):
        if a == '--ros-args':
            ros = True
        elif a == '--':
            ros = False
        elif ros and a in ('-p', '--param'):
            rule = args[i + 1] if i + 1 < len(args) else ''
            name, sep, value = rule.partition(':=')
            if not sep or not name:
                raise ParamError(f"-p {rule!r}: expected name:=value, e.g. -p controller:=lqg")
            try:
                yamlio.safe_load(value)
            except yaml.YAMLError as exc:
                raise ParamError(f"-p {rule!r}: the value is not valid YAML ({getattr(exc, 'problem', exc)}); quote "
                                 f"it for the shell, e.g. -p '{name}:=[1.0, 2.0]'") from None


def check_files(files: Iterable[str]) -> dict[str, dict[str, dict[str, Any]]]:
    """{file: {section: flat parameters}} of each params file; ParamError (one line) for the first bad one."""
    out = {}
    for f in files:
        out[f] = read_params_doc(f)
    return out


def file_of(key: str, docs: Mapping[str, Mapping[str, Mapping[str, Any]]]) -> str:
    """The params file (and section) that sets `key`, or '' if none does (a -p override)."""
    for f, sections in docs.items():
        for section, flat in sections.items():
            if key in flat:
                return f'{f} (section {section})' if len(sections) > 1 else f
    return ''


def is_ros_own(key: str) -> bool:
    return key in ROS_OWN or key.startswith('qos_overrides.')


def unknown_node_parameters(overrides: Iterable[str], declared: Iterable[str], node: str,
                            docs: Mapping[str, Any] | None = None, optional: Iterable[str] = ()) -> list[str]:
    """One problem per override that the node does not declare, with the closest declared name and the file."""
    declared = set(declared)
    problems = []
    for key in sorted(set(overrides) - declared - set(optional)):
        if is_ros_own(key):
            continue
        where = file_of(key, docs or {})
        hint = suggest(key, sorted(declared | set(optional)))
        problems.append(f"unknown parameter '{key}' for node {node}" + (f' in {where}' if where else '')
                        + (hint or '; remove it (a key for another node belongs in its own /<node>: section)'))
    return problems
