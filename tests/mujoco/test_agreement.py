"""Our analytic plant against MuJoCo: same robot, scenario and controller.

Measured agreement (this machine, MuJoCo 4.0.1, default boom mass 1e-6 kg):

- one body move (short scenario's first waypoint, all booms held): largest body position
  difference 2.5e-9 m, same reach step for every target;
- the short scenario, coupled end-effector stage (body, one end-effector move with the body
  free, body): 2.6e-9 m, same reach steps.

The residual is the booms' mass, which our model sets to zero and MuJoCo cannot (it rejects
massless moving bodies): it grows linearly, 2.2e-7 m at 1e-4 kg and 2.2e-6 m at 1e-3 kg on the
body move, and falls to 3e-10 m at 1e-8 kg, where the soft grip constraints (a few micrometres
of drift right after a gripper closes, nanometres otherwise) and the end-effectors' 1e-6 kg m^2
rotational inertia remain. The tolerances below sit a factor 4 to 40 above the measured values.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from cli_helpers import markdown_tables
from mj_helpers import DATA, one_body_move

import reachbot
from reachbot.api import simulate_mujoco
from reachbot.mujoco.validate import compare, validate


@pytest.fixture(scope="module")
def body_move():
    sc = one_body_move()
    return sc, reachbot.simulate(sc)


def test_short_body_move_agrees(body_move):
    sc, ours = body_move
    v = compare(ours, simulate_mujoco(sc))
    assert v.analytic.ok and v.mujoco.ok
    np.testing.assert_array_equal(v.analytic.run.reached_step, v.mujoco.run.reached_step)
    s = v.stages["all"]
    assert s["body_position"] < 1e-8           # measured 2.5e-9 m
    assert s["body_attitude"] < 1e-8           # measured 5e-10 rad
    assert s["tip_position"] < 2e-8            # the tips are held: this is MuJoCo's drift
    assert s["drift"] < 2e-8
    assert s["force_cmd"] < 1e-6 and s["torque_cmd"] < 1e-6
    assert v.agree and v.max_body_difference == s["body_position"]


def test_residual_is_the_boom_mass(body_move):
    # linear in the boom mass: the analytic plant is MuJoCo's massless-boom limit
    sc, ours = body_move
    d3 = compare(ours, simulate_mujoco(sc, boom_mass=1e-3)).stages["all"]["body_position"]
    d4 = compare(ours, simulate_mujoco(sc, boom_mass=1e-4)).stages["all"]["body_position"]
    assert 1e-6 < d3 < 5e-6                    # measured 2.2e-6 m
    assert d4 / d3 == pytest.approx(0.1, rel=0.05)


def test_coupled_end_effector_stage_agrees():
    sc = reachbot.load_scenario(DATA / "short.toml", **{"sim.end_effector_stage": "coupled"})
    v = compare(reachbot.simulate(sc), simulate_mujoco(sc))
    np.testing.assert_array_equal(v.analytic.run.reached_step, v.mujoco.run.reached_step)
    assert v.stages["all"]["body_position"] < 1e-7          # measured 2.6e-9 m
    ee = v.stages["end_effector"]
    assert ee["body_position"] < 1e-7 and ee["tip_position"] < 1e-5
    assert v.stages["all"]["drift"] < 2e-5                  # measured 3.4e-6 m, at the regrasp
    # the body really moved during the end-effector stage, so this compares coupled dynamics
    rows = v.analytic.data["stage"] == 1
    assert np.hypot(v.analytic.data["body_vx"][rows], v.analytic.data["body_vy"][rows]).max() > 1e-5


def test_validate_reports_and_writes(tmp_path):
    v = validate(one_body_move(), tmp_path / "val", mode="coupled")
    assert v.agree
    report = json.loads((tmp_path / "val" / "validation.json").read_text())
    assert report["max_body_difference"] == pytest.approx(v.max_body_difference)
    assert [w["number"] for w in report["waypoints"]] == [1]
    md = (tmp_path / "val" / "validation.md").read_text()
    assert "| whole traversal |" in md and "same step" in md
    markdown_tables(md)
    assert (tmp_path / "val" / "overlay.png").stat().st_size > 10_000


def test_pull_agrees_with_mujoco(tmp_path):
    """The pull waypoint (tests/data/pull.toml, ``reachbot validate``): on MuJoCo too the body
    holds while boom 0 pulls its anchor with 4 N; the plants agree as on the other runs (measured
    2.7e-9 m over the traversal, 1.6e-9 m in the pull, the same reach steps)."""
    v = validate(DATA / "pull.toml", tmp_path / "val")
    assert v.analytic.ok and v.mujoco.ok
    np.testing.assert_array_equal(v.analytic.run.reached_step, v.mujoco.run.reached_step)
    assert v.stages["pull"]["body_position"] < 1e-7
    assert v.stages["all"]["body_position"] < 1e-7 and v.agree
    # the same pull on both plants: the force achieved, from each log
    (a,), (b,) = v.analytic.metrics["pulls"], v.mujoco.metrics["pulls"]
    assert b["force_achieved_least"] == pytest.approx(a["force_achieved_least"], rel=1e-6)
    assert b["all_in_tension"] and a["all_in_tension"]
    report = json.loads((tmp_path / "val" / "validation.json").read_text())
    assert [w["kind"] for w in report["waypoints"]] == ["body", "pull", "body"]
