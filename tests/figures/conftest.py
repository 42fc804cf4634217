"""Fixtures shared by the figure tests: the runs are simulated once per session."""

from __future__ import annotations

import pytest

import reachbot
from reachbot.scenario.loader import load_scenario


@pytest.fixture(scope="session")
def result3():
    """The built-in module crossing cut to its first 3 waypoints (about 96 s simulated): one
    body waypoint and two end-effector moves of a 3D run."""
    sc = load_scenario("module")
    res = reachbot.simulate(sc.model_copy(update={"waypoint": sc.waypoint[:3]}))
    assert res.ok, res.message
    return res
