"""YAML as ROS 2 reads it: `1.4e7` is a number (YAML 1.2 / yaml-cpp), not PyYAML's string.

PyYAML follows YAML 1.1, where a float needs a dot and a signed exponent
(``1.4e+7``); rcl's params-file parser and ros2cli read ``1.4e7`` as a double.
:func:`safe_load` is ``yaml.safe_load`` with the YAML 1.2 float rule added.
"""
from __future__ import annotations

import re

import yaml

__all__ = ['Loader', 'safe_load']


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


def safe_load(stream):
    """Parse one YAML document with :class:`Loader` (plain Python objects only)."""
    return yaml.load(stream, Loader=Loader)   # noqa: S506 - Loader is a SafeLoader
