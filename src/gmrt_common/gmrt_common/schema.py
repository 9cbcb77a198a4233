"""Typed parameter groups: a dataclass per group, each field with unit and range.

A field is declared with :func:`param`; its metadata (unit, closed range,
one-line meaning) is what the loader validates against, what the ROS nodes
turn into parameter descriptors, and what error messages quote.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, Iterator

__all__ = ['param', 'ParamSpec', 'specs', 'is_group', 'walk_specs']


@dataclasses.dataclass(frozen=True)
class ParamSpec:
    """What a parameter is: dotted key, python type, unit, closed range, meaning."""

    key: str
    kind: type
    unit: str
    lo: float | None
    hi: float | None
    doc: str
    choices: tuple[str, ...] | None = None
    length: int | None = None

    def check(self, value: Any) -> Any:
        """Return `value` coerced to the field's type, or raise ValueError with the reason."""
        kind = self.kind
        if kind is bool:
            if not isinstance(value, bool):
                raise ValueError(f'expected true or false, got {value!r}')
            return value
        if kind is str:
            if not isinstance(value, str):
                raise ValueError(f'expected a string, got {value!r}')
            if self.choices and value not in self.choices:
                raise ValueError(f'expected one of {", ".join(self.choices)}, got {value!r}')
            return value
        if kind is tuple:
            if not isinstance(value, (list, tuple)) or not value:
                raise ValueError(f'expected a non-empty list of numbers, got {value!r}')
            if self.length is not None and len(value) != self.length:
                raise ValueError(f'expected {self.length} numbers, got {len(value)}')
            scalar = dataclasses.replace(self, kind=float, length=None)
            out = []
            for i, v in enumerate(value):
                try:
                    out.append(scalar.check(v))
                except ValueError as exc:
                    raise ValueError(f'element {i}: {exc}') from None
            return tuple(out)
        if kind is int:
            if isinstance(value, bool) or not isinstance(value, int):
                raise ValueError(f'expected an integer, got {value!r}')
        elif kind is float:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f'expected a number, got {value!r}')
            value = float(value)
            if not math.isfinite(value):
                raise ValueError(f'value {value!r} is not finite')
        if self.lo is not None and value < self.lo:
            raise ValueError(f'value {value!r} is below the allowed range [{self.lo}, {self.hi}] {self.unit}')
        if self.hi is not None and value > self.hi:
            raise ValueError(f'value {value!r} is above the allowed range [{self.lo}, {self.hi}] {self.unit}')
        return value


def param(unit: str, lo: float | None = None, hi: float | None = None, doc: str = '',
          choices: tuple[str, ...] | None = None, length: int | None = None) -> Any:
    """Declare a required dataclass field with unit, range [lo, hi] and meaning.

    For a list field (``tuple[float, ...]``) the range applies to each element and
    `length`, when given, fixes the number of elements.
    """
    return dataclasses.field(metadata={'unit': unit, 'lo': lo, 'hi': hi, 'doc': doc,
                                       'choices': choices, 'length': length})


def is_group(tp: Any) -> bool:
    return dataclasses.is_dataclass(tp) and isinstance(tp, type)


def walk_specs(cls: type, prefix: str = '') -> Iterator[tuple[str, Any]]:
    """Yield (dotted key, ParamSpec or nested group class) for every field of `cls`."""
    hints = _resolved_types(cls)
    for f in dataclasses.fields(cls):
        key = f'{prefix}{f.name}'
        tp = hints[f.name]
        if is_group(tp):
            yield key, tp
            yield from walk_specs(tp, key + '.')
        else:
            md = f.metadata
            yield key, ParamSpec(key, tp, md.get('unit', ''), md.get('lo'), md.get('hi'),
                                 md.get('doc', ''), md.get('choices'), md.get('length'))


def specs(cls: type, prefix: str = '') -> dict[str, ParamSpec]:
    """All leaf parameters of group `cls`, by dotted key."""
    return {k: v for k, v in walk_specs(cls, prefix) if isinstance(v, ParamSpec)}


_TYPES = {'float': float, 'int': int, 'bool': bool, 'str': str, 'tuple[float, ...]': tuple}


def _resolved_types(cls: type) -> dict[str, Any]:
    import typing
    mod = __import__(cls.__module__, fromlist=['_'])
    out = {}
    for f in dataclasses.fields(cls):
        tp = f.type
        if isinstance(tp, str):
            tp = _TYPES.get(tp) or typing.get_type_hints(cls, vars(mod))[f.name]
        out[f.name] = tp
    return out
