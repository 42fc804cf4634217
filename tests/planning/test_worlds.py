"""Generated worlds planned and then traversed (issue 9, item 4): a fast path of the
20-world study of ``benchmarks/plan_worlds.py``, which runs whole under ``-m slow``."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

from reachbot.planning.worlds import goal_of, plan_and_run, world_toml


def test_generated_world_is_a_documented_scenario_and_reproducible(tmp_path):
    text = world_toml("cave", 3)
    assert text == world_toml("cave", 3)
    data = tomllib.loads(text)
    assert data["world"]["generate"]["seed"] == 3 and "strength" in data["world"]
    assert len(data["start"]["grasp"]) == 4


def _planned_safely(tmp_path, text):
    """Plan and run a world; where no route keeps the default least factor of safety (1) with
    the world's distribution, the refusal names ``qp`` and the same world with ``qp`` is
    planned, traversed, and keeps a factor of safety of at least 1 in its run."""
    import tomli_w

    path = tmp_path / "w.toml"
    path.write_text(text)
    row = plan_and_run(path, goal_of(text))
    if not row["planned"]:
        assert 'distribution = "qp"' in row["reason"], row["reason"]
        data = tomllib.loads(text)
        data.setdefault("controller", {})["distribution"] = "qp"
        path = tmp_path / "w-qp.toml"
        path.write_text(tomli_w.dumps(data))
        row = plan_and_run(path, goal_of(text))
    assert row["planned"] and row["traversed"], row["reason"]
    assert row["least_fos"] >= 1.0
    return row


@pytest.mark.parametrize("kind,seed", [("hallway", 4), ("cave", 8)])
def test_generated_world_is_planned_and_traversed(tmp_path, kind, seed):
    row = _planned_safely(tmp_path, world_toml(kind, seed))
    assert 0.0 < row["p_no_grip_failure"] <= 1.0
    assert row["least_grip_margin"] > 0.0


@pytest.mark.slow
@pytest.mark.parametrize("kind,seed", [(k, s) for k in ("hallway", "cave") for s in range(10)])
def test_twenty_generated_worlds(tmp_path, kind, seed):
    _planned_safely(tmp_path, world_toml(kind, seed))


def test_grip_holds_probability_follows_the_strength(tmp_path):
    import reachbot
    from reachbot.analysis.grips import grip_holds
    from reachbot.model.stance_quality import grip_hold_probability

    run = reachbot.simulate("tests/data/short.toml")
    n = len(run.scenario.world.anchors)
    strong = grip_holds(run, [[400.0, 3.0, 200.0, 5.0]] * n)
    weak = grip_holds(run, [[3.0, 1.0, 2.0, 1.0]] * n)
    assert strong["probability_no_failure"] == pytest.approx(1.0, abs=1e-9)
    assert weak["probability_no_failure"] < strong["probability_no_failure"]
    h = weak["grips"][0]
    assert h["probability"] == pytest.approx(float(grip_hold_probability(
        h["pull"], h["shear"], 3.0, 1.0, 2.0, 1.0)))
    assert weak["probability_no_failure"] == pytest.approx(
        np.prod([g["probability"] for g in weak["grips"]]))
