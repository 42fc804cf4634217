"""Worlds written by someone else traverse with the defaults, and qp keeps its factor of safety in
every stage.

``ahead.toml``: every anchor of the start stance lies ahead of the body, so no boom can pull it
backwards (no tension-only force closure; the old stance check refused it). ``cave.toml``:
slanted, uneven walls, a climbing and turning body.
"""

from __future__ import annotations

from pathlib import Path

import pytest

import reachbot
from reachbot.errors import ScenarioError

DATA = Path(__file__).parents[1] / "data"
WORLDS = ["ahead.toml", "cave.toml", "issue_example.toml"]


@pytest.mark.parametrize("world", WORLDS)
def test_traverses_with_the_defaults(world):
    res = reachbot.simulate(DATA / world)
    assert res.ok, res.message
    assert res.metrics["totals"]["waypoints_reached"] == len(res.scenario.waypoint)


def test_a_stance_without_tension_closure_is_reported_not_refused():
    res = reachbot.simulate(DATA / "ahead.toml")
    stance = res.metrics["stance"]
    assert not stance["planned"]["held_everywhere"]
    assert [e["waypoint"] for e in stance["planned"]["lost"]] == [0, 1]
    assert stance["logged"]["rows_without_closure"] > 0
    assert stance["logged"]["first_time_without"] == 0.0
    # the booms push there: some anchored boom is compressed while closure is lost
    d = res.data
    lost = d["t"] <= stance["logged"]["last_time_without"]
    assert min(d[f"tension{i}"][lost].min() for i in range(4)) < 0.0
    with pytest.raises(ScenarioError, match="pulling alone"):
        reachbot.load_scenario(DATA / "ahead.toml", **{"planner.require_tension_closure": True})


@pytest.mark.parametrize("world", WORLDS)
def test_qp_keeps_its_factor_of_safety_in_every_stage_or_says_why(world):
    res = reachbot.simulate(DATA / world, **{"controller.distribution": "qp",
                                             "controller.fos": 2.0})
    assert res.ok, res.message
    sf = res.metrics["safety"]
    dist = sf["distribution"]
    for stage in ("body", "end_effector"):
        least = sf[f"least_fos_{stage}"]
        rows = dist["rows_by_stage"][stage]
        if least is not None and least < 2.0 * (1 - 1e-6):   # the QP solves to ~1e-9
            # only where the distribution could not meet the request, and the metrics say when
            assert rows["infeasible"] + rows["numerical"] > 0
            assert dist["first_nonoptimal_time_by_stage"][stage] is not None
