"""The one error kind a user fixes: bad input (a file, key, value, topic or time), said in one line.

Every check of user input raises a subclass (:class:`gmrt_common.params.ParamError`,
:class:`gmrt_common.yamlio.YamlFileError`, ``gmrt_sim.graph_scenario.ScenarioError``,
``gmrt_bringup.bag.BagError``) whose message names what is wrong and the fix; the
``gmrt`` command prints it as one line and exits 2, never a traceback.
"""
from __future__ import annotations

__all__ = ['InputError']


class InputError(ValueError):
    """Bad input; the message is one line naming the file, key, topic or time and the fix."""
