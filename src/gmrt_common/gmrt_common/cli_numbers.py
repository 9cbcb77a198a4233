"""Numeric command-line options, checked after ``argparse`` in one place.

``argparse`` reads ``--x nan``, ``--x inf`` and ``--x -5`` as floats without a
word; a number the command cannot use must be refused before anything runs, in
one line naming the option, its range and what was given (the ``gmrt``
dispatcher prints an :class:`~gmrt_common.errors.InputError` as that line and
exits 2). ::

    from gmrt_common.cli_numbers import number
    number('--duration', args.duration, gt=0, le=3600, unit='s')
    # InputError: --duration must be a number in (0, 3600] s, got nan
"""
from __future__ import annotations

import math

from gmrt_common.errors import InputError

__all__ = ['number', 'rule']


def _g(v: float) -> str:
    return f'{v:g}'


def rule(gt=None, ge=None, lt=None, le=None, integer: bool = False, unit: str = '') -> str:
    """The range in words: 'a number in (0, 3600] s', 'an integer >= 1', 'a number > 0 Hz', 'a finite number of V'."""
    kind = 'an integer' if integer else 'a number'
    lo = (f'({_g(gt)}' if gt is not None else f'[{_g(ge)}') if gt is not None or ge is not None else None
    hi = (f'{_g(lt)})' if lt is not None else f'{_g(le)}]') if lt is not None or le is not None else None
    if lo and hi:
        text = f'{kind} in {lo}, {hi}'
    elif lo:
        text = f'{kind} {">" if gt is not None else ">="} {_g(gt if gt is not None else ge)}'
    elif hi:
        text = f'{kind} {"<" if lt is not None else "<="} {_g(lt if lt is not None else le)}'
    else:
        text = f'a finite {"integer" if integer else "number"}'
        return f'{text} of {unit}' if unit else text
    return f'{text} {unit}' if unit else text


def number(option: str, value, *, gt=None, ge=None, lt=None, le=None, integer: bool = False, unit: str = '',
           note: str = '', allow_none: bool = True):
    """`value` when it is finite and in range, else :class:`InputError` with the one line refusing it.

    None (an option left out) passes when `allow_none`. `note` is added in brackets after the range (why the
    bound, or what a value means)."""
    if value is None and allow_none:
        return None
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = math.nan
    ok = (math.isfinite(v) and (gt is None or v > gt) and (ge is None or v >= ge)
          and (lt is None or v < lt) and (le is None or v <= le) and (not integer or v == int(v)))
    if ok:
        return value
    text = rule(gt, ge, lt, le, integer, unit) + (f' ({note})' if note else '')
    shown = _g(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else repr(value)
    raise InputError(f'{option} must be {text}, got {shown}')
