"""Task-driven manipulation on a scenario's world (Morton et al., IROS 2024): the stance whose
least task wrench at a point is largest (:mod:`reachbot.task.capacity`,
:mod:`reachbot.task.search`), the boom tensions that maximise the probability that no grip
fails and a Monte Carlo over random tasks (:mod:`reachbot.task.tension`); :func:`task` runs them
all (:mod:`reachbot.task.study`), ``reachbot task`` on the command line.

The package is itself callable, so that ``reachbot.task(...)`` is the Python API's mirror of
``reachbot task`` whether or not a submodule was imported first (as :mod:`reachbot.compare`).
"""

from __future__ import annotations

import sys
import types


def task(scenario=None, **kwargs):
    """Choose the stance for a task at a point; see :func:`reachbot.task.study.task`."""
    from reachbot.task.study import task as _task

    return _task(scenario, **kwargs)


class _CallablePackage(types.ModuleType):
    def __call__(self, scenario=None, **kwargs):
        return task(scenario, **kwargs)


sys.modules[__name__].__class__ = _CallablePackage

__all__ = ["task"]
