"""Controllers by name: a registry filled from entry points, so the ground floor imports none of them.

A package that provides a controller declares it in its ``setup.py``::

    entry_points={'gmrt_servo.controllers': ['lqg = gmrt_lqg.controller:LqgController']}

and anything that needs a controller by name (the graph's controller host, the
in-process graph runner, the batch simulator) calls :func:`make`. The factory
is called with the axis parameter set and returns an object with
``step(t, theta_ref, meas) -> demand (V)`` and, for bumpless transfer,
``reset_from(t, theta_ref, meas, last_command)``. :func:`register` adds one in
process (a test, a notebook, an outside controller written in Python).
"""
from __future__ import annotations

import importlib
from importlib import metadata
from typing import Any, Callable

__all__ = ['GROUP', 'ControllerNotFound', 'register', 'available', 'factory', 'make']

#: the entry-point group controllers are declared in
GROUP = 'gmrt_servo.controllers'

_registered: dict[str, Callable[[Any], Any]] = {}


class ControllerNotFound(LookupError):
    """No controller of that name is registered or installed (the message lists the known ones)."""


def register(name: str, factory_: Callable[[Any], Any]) -> None:
    """Make `factory_(params)` the controller called `name` in this process (overrides an entry point)."""
    if not (isinstance(name, str) and name.isidentifier()):
        raise ValueError(f'controller name must be an identifier, got {name!r}')
    _registered[name] = factory_


def _entry_points() -> dict[str, metadata.EntryPoint]:
    return {ep.name: ep for ep in metadata.entry_points(group=GROUP)}


def available() -> dict[str, str]:
    """{name: where it comes from} of every controller this process can make."""
    out = {n: ep.value for n, ep in _entry_points().items()}
    out.update({n: f'registered in process ({getattr(f, "__qualname__", f)!s})' for n, f in _registered.items()})
    return dict(sorted(out.items()))


def factory(name: str) -> Callable[[Any], Any]:
    """The factory of controller `name`; ControllerNotFound if there is none."""
    if name in _registered:
        return _registered[name]
    ep = _entry_points().get(name)
    if ep is None:
        known = ', '.join(available()) or 'none installed'
        raise ControllerNotFound(f"no controller named {name!r} (known: {known}); a package declares one under "
                                 f"the entry-point group '{GROUP}', or call gmrt_common.controllers.register")
    module, _, attr = ep.value.partition(':')
    obj = importlib.import_module(module.strip())
    for part in attr.strip().split('.'):
        obj = getattr(obj, part)
    return obj


def make(name: str, params: Any) -> Any:
    """A new controller `name` for the axis parameter set `params`."""
    return factory(name)(params)
