"""Load, validate, modify and write parameter sets in the ROS 2 params-file format.

A file looks like::

    /**:
      ros__parameters:
        axis: azimuth
        motor:
          R_m: 1.828   # ohm, Table 2.2
          ...

The same file is given to the nodes (``--ros-args --params-file``) and to the
library (:func:`load_params`). Every key of the schema must be present; a
missing, unknown (misspelled), non-finite or out-of-range value raises
:class:`ParamError` naming the key and the file. Nothing runs on defaults.
"""
from __future__ import annotations

import dataclasses
import functools
import difflib
import os
import tempfile
from pathlib import Path
from typing import Any, Mapping

import yaml

from gmrt_common import yamlio
from gmrt_common.errors import InputError
from gmrt_common.axis_params import AxisParams
from gmrt_common.schema import ParamSpec, is_group, specs, walk_specs

__all__ = ['ParamError', 'load_params', 'params_from_flat', 'flatten', 'replace', 'to_flat',
           'write_params', 'read_params_file', 'read_params_doc', 'suggest']


class ParamError(InputError):
    """A parameter file or value is wrong; the message names the key, the file and the fix."""


#: a good parameter file, named in the fix of a bad one
EXAMPLE = 'config/azimuth.yaml'


def read_params_doc(path: str | os.PathLike) -> dict[str, Any]:
    """A ROS 2 params file as {node section: flat {dotted key: value}}, every section checked.

    The file must be readable YAML text holding one or more node sections
    (``/**:``, ``/drive:``), each with a ``ros__parameters:`` mapping; anything else
    raises :class:`ParamError` in one line naming the file and the fix.
    """
    path = Path(path)
    try:
        doc = yamlio.load_file(path, 'parameter file', EXAMPLE)
    except yamlio.YamlFileError as exc:
        raise ParamError(str(exc)) from None
    form = "'/**:' holding 'ros__parameters:'"
    if isinstance(doc, dict) and {'params', 'duration'} <= set(doc):
        raise ParamError(f"{path}: a scenario, not a parameter file; its 'params:' names the parameter file "
                         f"({doc['params']!r}, relative to the scenario)")
    if not isinstance(doc, dict) or not doc:
        raise ParamError(f'{path}: expected a node section such as {form} (see {EXAMPLE}), got '
                         f'{type(doc).__name__} {_short(doc)}')
    out = {}
    for section, body in doc.items():
        if not isinstance(body, dict) or 'ros__parameters' not in body:
            raise ParamError(f"{path}: section {section!r} has no 'ros__parameters:' mapping; expected {form} "
                             f"(see {EXAMPLE})")
        extra = sorted(str(k) for k in body if k != 'ros__parameters')
        if extra:
            raise ParamError(f"{path}: section {section!r}: unexpected {', '.join(map(repr, extra))} beside "
                             f"'ros__parameters:' (indent the parameters under it)")
        params = body['ros__parameters']
        if params is None:
            raise ParamError(f"{path}: section {section!r}: 'ros__parameters:' is empty")
        out[str(section)] = flatten(params, source=f'{path}: section {section!r}')
    return out


def _short(v: Any, n: int = 40) -> str:
    text = repr(v)
    return text if len(text) <= n else text[:n] + '...'


def read_params_file(path: str | os.PathLike) -> dict[str, Any]:
    """Read a ROS 2 params file of one axis set into a flat {dotted key: value} dict (the one section)."""
    sections = read_params_doc(path)
    if len(sections) != 1:
        raise ParamError(f"{path}: expected one node section ('/**:') for an axis parameter set, got "
                         f"{len(sections)}: {', '.join(sections)}")
    (flat,) = sections.values()
    return flat


def flatten(tree: Any, prefix: str = '', source: str = '<dict>') -> dict[str, Any]:
    """Nested mapping -> {dotted key: leaf value}, as ROS 2 flattens a params file."""
    out: dict[str, Any] = {}
    if not isinstance(tree, Mapping):
        raise ParamError(f'{source}: expected a mapping at {prefix.rstrip(".") or "top level"}')
    for k, v in tree.items():
        key = f'{prefix}{k}'
        if isinstance(v, Mapping):
            out.update(flatten(v, key + '.', source))
        else:
            out[key] = v
    return out


def load_params(path: str | os.PathLike, cls: type = AxisParams) -> Any:
    """Load and validate parameter file `path` into a frozen `cls` instance."""
    return params_from_flat(read_params_file(path), cls, source=str(path))


def suggest(key: str, known) -> str:
    """"; did you mean 'x'?" for the closest of `known` to a misspelled `key`, else ''.

    A dotted key is matched on its last part among the keys of its own group first
    ('motor.R_mm' -> 'motor.R_m'), then as a whole with a stricter cutoff ('motr.R_m');
    a new name in a group ('motor.bogus') gets no suggestion.
    """
    key, known = str(key), [str(k) for k in known]
    group, _, leaf = key.rpartition('.')
    if group:
        siblings = {k.rpartition('.')[2]: k for k in known if k.rpartition('.')[0] == group}
        near = difflib.get_close_matches(leaf, list(siblings), n=1, cutoff=0.6)
        if near:
            return f"; did you mean '{siblings[near[0]]}'?"
    near = difflib.get_close_matches(key, known, n=1, cutoff=0.85 if group else 0.6)
    if not near and not group:          # 'R_m' where 'motor.R_m' is meant (the group left out)
        near = [k for k in known if k.rpartition('.')[2] == key][:1]
    return f"; did you mean '{near[0]}'?" if near else ''


#: more missing keys than this are reported as one line (a file of another kind, or an empty section)
MANY_MISSING = 5


def key_problems(flat: Mapping[str, Any], schema: Mapping[str, ParamSpec], allow_extra: bool = False,
                 ignore: Any = ()) -> tuple[dict, list[str]]:
    """({key: checked value}, [problem, ...]) of a flat mapping against a schema: the library's rules.

    Unknown keys get the closest known name; a missing key that an unknown one
    was suggested for is not reported twice; more than :data:`MANY_MISSING`
    missing keys make one line. `ignore`: keys that are neither checked nor unknown.
    """
    problems, values = [], {}
    suggested = set()
    if not allow_extra:
        for k in flat:
            if k in schema or k in ignore:
                continue
            hint = suggest(k, schema.keys())
            if hint:
                suggested.add(hint.split("'")[1])
            problems.append(f"unknown key '{k}'" + (hint or '; remove it'))
    missing = [k for k in schema if k not in flat and k not in suggested]
    if len(missing) > MANY_MISSING:
        groups = sorted({k.split('.')[0] for k in missing})
        problems.append(f"{len(missing)} of the {len(schema)} keys are missing (groups {', '.join(groups)}; "
                        f"first '{missing[0]}'): a parameter file holds the whole set, copy {EXAMPLE} and edit it")
    else:
        for key in missing:
            spec = schema[key]
            problems.append(f"missing key '{key}' ({spec.unit or spec.kind.__name__}: {spec.doc}); add it")
    for key, spec in schema.items():
        if key in flat:
            try:
                values[key] = spec.check(flat[key])
            except ValueError as exc:
                problems.append(f"key '{key}': {exc}")
    return values, problems


def join_problems(source: str, problems: list[str]) -> str:
    """'source: problem' for one, 'source:' and one indented line each for several."""
    return f'{source}: ' + ('\n  '.join([''] + problems) if len(problems) > 1 else problems[0])


def params_from_flat(flat: Mapping[str, Any], cls: type = AxisParams, source: str = '<dict>',
                     allow_extra: bool = False) -> Any:
    """Validate a flat {dotted key: value} mapping into a frozen `cls` instance."""
    values, problems = key_problems(flat, specs(cls), allow_extra)
    if problems:
        raise ParamError(join_problems(source, problems))
    return _build(cls, values, '', source)


def _build(cls: type, values: Mapping[str, Any], prefix: str, source: str) -> Any:
    kwargs = {}
    for key, item in walk_specs(cls, prefix):
        name = key[len(prefix):]
        if '.' in name:
            continue
        kwargs[name] = _build(item, values, key + '.', source) if is_group(item) else values[key]
    obj = cls(**kwargs)
    check = getattr(obj, 'validate', None)
    if check is not None:
        try:
            check()
        except ValueError as exc:
            raise ParamError(f'{source}: {exc}') from None
    return obj


def to_flat(p: Any, prefix: str = '') -> dict[str, Any]:
    """Frozen parameter object -> {dotted key: value}."""
    out = {}
    for f in dataclasses.fields(p):
        v = getattr(p, f.name)
        key = f'{prefix}{f.name}'
        if dataclasses.is_dataclass(v):
            out.update(to_flat(v, key + '.'))
        else:
            out[key] = list(v) if isinstance(v, tuple) else v
    return out


@functools.lru_cache(maxsize=16)
def _schema(cls: type) -> dict[str, ParamSpec]:
    return specs(cls)


def replace(p: Any, changes: Mapping[str, Any], source: str = 'replace()') -> Any:
    """Copy of `p` with dotted keys changed, validated like a file: every changed value by its key's
    rules, and the cross-field rules of every group on the way to it (the rest was valid already)."""
    schema = _schema(type(p))
    checked, problems = {}, []
    for k, v in changes.items():
        spec = schema.get(k)
        if spec is None:
            raise ParamError(f"{source}: unknown key '{k}'" + suggest(k, schema.keys()))
        try:
            checked[k] = spec.check(v)
        except ValueError as exc:
            problems.append(f"key '{k}': {exc}")
    if problems:
        raise ParamError(join_problems(source, problems))
    return _replace_nested(p, checked, source)


def _replace_nested(obj: Any, changes: Mapping[str, Any], source: str) -> Any:
    direct: dict[str, Any] = {}
    nested: dict[str, dict] = {}
    for k, v in changes.items():
        head, _, rest = k.partition('.')
        if rest:
            nested.setdefault(head, {})[rest] = v
        else:
            direct[head] = v
    for head, ch in nested.items():
        direct[head] = _replace_nested(getattr(obj, head), ch, source)
    new = dataclasses.replace(obj, **direct)
    check = getattr(new, 'validate', None)
    if check is not None:
        try:
            check()
        except ValueError as exc:
            raise ParamError(f'{source}: {exc}') from None
    return new


def _nest(flat: Mapping[str, Any]) -> dict:
    root: dict = {}
    for key, v in flat.items():
        node = root
        *parents, leaf = key.split('.')
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = v
    return root


def write_params(p: Any, path: str | os.PathLike, header: str = '',
                 comments: Mapping[str, str] | None = None) -> None:
    """Write `p` as a ROS 2 params file, atomically (a temp file renamed into place).

    `comments` maps dotted keys to end-of-line comments (for example the source
    of a fitted value); every other key gets its unit.
    """
    flat = to_flat(p)
    schema: dict[str, ParamSpec] = specs(type(p))
    comments = dict(comments or {})
    lines = [f'# {ln}' if ln else '#' for ln in header.splitlines()]
    lines += ['/**:', '  ros__parameters:']

    def emit(tree: dict, indent: int, prefix: str) -> None:
        for k, v in tree.items():
            key = f'{prefix}{k}'
            pad = '  ' * indent
            if isinstance(v, dict):
                lines.append(f'{pad}{k}:')
                emit(v, indent + 1, key + '.')
                continue
            text = yaml.safe_dump(v, default_flow_style=True, width=10_000).strip()
            if text.endswith('...'):
                text = text[:-3].strip()
            spec = schema.get(key)
            note = comments.get(key) or (spec.unit if spec else '')
            lines.append(f'{pad}{k}: {text}' + (f'  # {note}' if note else ''))

    emit(_nest(flat), 2, '')
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f'.{path.name}.', suffix='.tmp')
    try:
        with os.fdopen(fd, 'w') as fh:
            fh.write('\n'.join(lines) + '\n')
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise
