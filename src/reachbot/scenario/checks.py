"""The physical checks that :func:`reachbot.scenario.loader.validate` runs after the schema.

The checks themselves (can the start stance hold the body, does every waypoint keep a holding
stance, ...) are the planner's (:func:`reachbot.planning.feasibility.check_scenario` for a
planar scenario, :func:`reachbot.planning.feasibility3d.check_spatial` for a 3D one). The
scenario layer sits below the planner and imports none of it: a layer above registers them here,
one per dimension (``reachbot/__init__.py`` does, and Python runs it before any
``reachbot.scenario`` module, so every validation sees them).

This module imports nothing, so that registering costs nothing at ``import reachbot``.
"""

from __future__ import annotations

from typing import Callable

_CHECKS: dict[int, Callable] = {}


def register(dimension: int, check: Callable) -> None:
    """Make ``check(scenario)`` the physical checks of scenarios of ``dimension`` (2 or 3).

    ``check`` raises :class:`reachbot.errors.ScenarioError` naming the field for an impossible
    scenario and returns nothing otherwise.
    """
    _CHECKS[int(dimension)] = check


def physical_checks(dimension: int) -> Callable:
    """The registered checks of ``dimension``.

    Raises
    ------
    RuntimeError
        If none is registered (a package set up without its root module: a bug, not an input).
    """
    try:
        return _CHECKS[dimension]
    except KeyError:
        raise RuntimeError(f"no physical checks registered for dimension {dimension} "
                           "(reachbot/__init__.py registers the planner's)") from None


__all__ = ["physical_checks", "register"]
