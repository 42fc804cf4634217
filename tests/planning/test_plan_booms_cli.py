"""``reachbot plan`` for planar robots of other than four booms (issue 19, item 4): it plans,
writes a scenario the simulator carries to the goal (``--run``), and draws every boom
(``--figure``)."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import invoke

import reachbot
from reachbot.planning.worlds import goal_of, world_toml

DATA = Path(__file__).parents[1] / "data"


@pytest.fixture(scope="module")
def app():
    from reachbot.cli import app

    return app


def _world(tmp_path, booms, kind, seed):
    shoulders = reachbot.load_scenario(DATA / f"{booms}_booms.toml").robot.shoulders()
    text = world_toml(kind, seed, 8.0, 8, shoulders)
    path = tmp_path / f"{booms}-booms.toml"
    path.write_text(text)
    return path, goal_of(text, 8.0), len(shoulders)


@pytest.mark.parametrize("booms,kind,seed", [("six", "hallway", 0), ("three", "hallway", 1)])
def test_plan_runs_to_the_goal(app, tmp_path, booms, kind, seed):
    src, goal, n = _world(tmp_path, booms, kind, seed)
    out, run, fig = tmp_path / "planned.toml", tmp_path / "run", tmp_path / "plan.png"
    res = invoke(app, "plan", src, "--goal", f"{goal[0]},{goal[1]}", "-o", out, "--figure", fig,
                 "--run", "--out", run, "--min-fos", "0")
    assert res.exit_code == 0, res.stderr + res.stdout
    assert "end-effector moves" in res.stdout and "ran the plan" in res.stdout
    data = tomllib.loads(out.read_text())
    assert len(data["robot"]["booms"]) == n
    moved = {w["boom"] for w in data["waypoint"] if "boom" in w}
    assert moved and max(moved) < n
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["status"] == "done"
    assert metrics["totals"]["waypoints_reached"] == len(data["waypoint"])
    last = metrics["waypoints"][-1]                  # the body move to the goal, reached
    assert last["kind"] == "body" and last["reached"]
    assert np.allclose(last["target"][:2], goal[:2]) and last["final_error"] < 0.05
    plan = json.loads((run / "plan.json").read_text())
    assert plan["moves"] == sum("boom" in w for w in data["waypoint"])
    for p in (fig, run / "plan.png"):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_plan_figure_draws_every_boom(tmp_path):
    """One line from each boom's shoulder to its anchor at every stance and at the goal."""
    src, goal, n = _world(tmp_path, "six", "hallway", 0)
    result = reachbot.plan(src, goal, min_fos=None)
    fig = result.plot()
    ax = fig.axes[0]
    anchors = np.asarray(result.scenario.world.anchors, float)
    shoulders = result.scenario.robot.shoulders()
    rows = result.stances
    want = []
    for pose, stance in [(s["pose"], s["stance"]) for s in rows] + [
            (list(result.route.goal_pose), rows[-1]["stance"])]:
        c, s_ = np.cos(pose[2]), np.sin(pose[2])
        sh = np.asarray(pose[:2]) + shoulders @ np.array([[c, s_], [-s_, c]])
        want += [tuple(np.round([*sh[i], *anchors[a]], 6)) for i, a in enumerate(stance)]
    drawn = [tuple(np.round([ln.get_xdata()[0], ln.get_ydata()[0], ln.get_xdata()[1],
                             ln.get_ydata()[1]], 6))
             for ln in ax.get_lines() if len(ln.get_xdata()) == 2]
    booms = [d for d in drawn if np.min(np.hypot(*(anchors - d[2:]).T)) < 1e-6]
    assert sorted(booms) == sorted(want)
    assert len(want) == n * (len(rows) + 1)
