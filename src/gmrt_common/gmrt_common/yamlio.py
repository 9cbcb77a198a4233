"""YAML as ROS 2 reads it: `1.4e7` is a number (YAML 1.2 / yaml-cpp), not PyYAML's string.

PyYAML follows YAML 1.1, where a float needs a dot and a signed exponent
(``1.4e+7``); rcl's params-file parser and ros2cli read ``1.4e7`` as a double.
:func:`safe_load` is ``yaml.safe_load`` with the YAML 1.2 float rule added.
"""
from __future__ import annotations

import os
import re
from pathlib import Path

import yaml

from gmrt_common.errors import InputError

__all__ = ['Loader', 'StrictLoader', 'safe_load', 'load_file', 'YamlFileError', 'MAX_BYTES']

#: a parameter set or a scenario is a few kB; anything this large is not one (and would take long to parse)
MAX_BYTES = 16 * 1024 * 1024


class YamlFileError(InputError):
    """A YAML file cannot be read or parsed; the message is one line naming the file and the fix."""


class Loader(yaml.SafeLoader):
    """SafeLoader that also resolves YAML 1.2 floats (``1e3``, ``1.4e7``, ``.5E-3``)."""


Loader.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    re.compile(r'''^(?:[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?(?:[eE][-+]?[0-9]+)
                  |[-+]?(?:[0-9][0-9_]*)\.[0-9_]*
                  |[-+]?\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                  |[-+]?\.(?:inf|Inf|INF)
                  |\.(?:nan|NaN|NAN))$''', re.X),
    list('-+0123456789.'))


class DuplicateKey(yaml.YAMLError):
    """A mapping key given twice (:class:`StrictLoader`)."""


class StrictLoader(Loader):
    """:class:`Loader` that refuses a key given twice in one mapping (PyYAML keeps the last one
    silently): a file a person writes where one of two values would be ignored."""

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen = {}
            for key_node, _ in node.value:
                if not isinstance(key_node, yaml.ScalarNode) or key_node.tag == 'tag:yaml.org,2002:merge':
                    continue               # a complex or merge key: the base class takes it as it does
                try:
                    key = self.construct_object(key_node, deep=True)
                    hash(key)
                except Exception:          # a key it cannot make: the base class names it
                    self.recursive_objects.pop(key_node, None)
                    continue
                if key in seen:
                    raise DuplicateKey(f'key {key!r} is given twice (lines {seen[key] + 1} and '
                                       f'{key_node.start_mark.line + 1}); keep one')
                seen[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep=deep)


def safe_load(stream):
    """Parse one YAML document with :class:`Loader` (plain Python objects only)."""
    return yaml.load(stream, Loader=Loader)   # noqa: S506 - Loader is a SafeLoader


def _yaml_problem(exc: yaml.YAMLError) -> str:
    mark = getattr(exc, 'problem_mark', None)
    what = getattr(exc, 'problem', None) or str(exc).splitlines()[0]
    return f'{what} at line {mark.line + 1}, column {mark.column + 1}' if mark is not None else what


def load_file(path: str | os.PathLike, what: str = 'YAML file', example: str = '') -> object:
    """Read and parse one YAML file; every way it can be wrong is one :class:`YamlFileError` line.

    Checked: the path exists, is a file (not a directory), is readable, is at most
    :data:`MAX_BYTES`, is UTF-8 text (not a binary file), is not empty, and parses.
    `what` names the file's role ('parameter file', 'scenario'); `example` names a good one for the fix.
    """
    path = Path(path)
    see = f' (see {example})' if example else ''
    if not path.exists():
        raise YamlFileError(f'{path}: no such {what}; check the path{see}')
    if path.is_dir():
        raise YamlFileError(f'{path}: is a directory, not a {what}; give the .yaml file itself{see}')
    try:
        size = path.stat().st_size
        if size > MAX_BYTES:
            raise YamlFileError(f'{path}: {size / 2**20:.0f} MiB is too large for a {what} '
                                f'(at most {MAX_BYTES / 2**20:.0f} MiB); is it the right file?{see}')
        data = path.read_bytes()
    except PermissionError:
        raise YamlFileError(f'{path}: permission denied reading the {what}; check its permissions (chmod u+r)') \
            from None
    except OSError as exc:
        raise YamlFileError(f'{path}: cannot read the {what} ({exc.strerror or exc})') from None
    try:
        text = data.decode('utf-8')
    except UnicodeDecodeError as exc:
        raise YamlFileError(f'{path}: not a text file (byte {exc.start} is not UTF-8): a {what} is YAML text'
                            f'{see}') from None
    if '\x00' in text:
        raise YamlFileError(f'{path}: not a text file (it holds NUL bytes): a {what} is YAML text{see}')
    if not text.strip() or all(not ln.strip() or ln.lstrip().startswith('#') for ln in text.splitlines()):
        raise YamlFileError(f'{path}: the {what} is empty{see}')
    try:
        return yaml.load(text, Loader=StrictLoader)   # noqa: S506 - a SafeLoader
    except DuplicateKey as exc:
        raise YamlFileError(f'{path}: {exc}') from None
    except yaml.YAMLError as exc:
        raise YamlFileError(f'{path}: not valid YAML: {_yaml_problem(exc)}') from None
    except RecursionError:
        raise YamlFileError(f'{path}: not valid YAML: nested too deeply') from None
