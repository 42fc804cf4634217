"""Our 3D analytic plant against MuJoCo: same robot, scenario and controller.

Measured agreement (this machine, MuJoCo 4.0.1, boom links 1e-6 kg, end-effector inertia
1e-9 kg m^2):

- the module cut to a body move with a turn about a tilted axis and one end-effector move
  (42 s simulated, coupled): bodies within 2.6e-9 m and 7e-9 rad, tips within 4.8e-9 m, every
  target reached at the same step;
- a short body move in the lava tube (Mars gravity, the weighted distribution): 6.4e-7 m, the
  weight of the eight boom links (8 x 1e-6 kg under 3.71 m/s^2), which our controller does not
  know, held by its position gain: the body sags by 8 m_b g / (m K_P) = 6.2e-7 m;
- the whole traversals (``-m slow``): ``module`` (660.7 s) within 6e-9 m and ``lava-tube``
  (760.7 s) within 6.4e-7 m, every target at the same step.
"""

from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq
import pytest
import tomli_w
from mj_helpers import cut3, module_short, reachbot_cli

import reachbot
from reachbot.api import SimulationResult, simulate_mujoco
from reachbot.mujoco.validate import compare, validate
from reachbot.simulation import layout3d as L3


@pytest.fixture(scope="module")
def short_runs():
    sc = module_short()
    return sc, reachbot.simulate(sc), simulate_mujoco(sc)


def lava_body_move():
    """The lava tube cut to a 0.1 m body move (4.3 s simulated, Mars gravity)."""
    return cut3("lava-tube", [{"body": [4.1, 0.05, -0.45]}])


def test_short_3d_run_agrees(short_runs):
    sc, ours, mj = short_runs
    assert isinstance(mj, SimulationResult) and mj.dimension == 3
    v = compare(ours, mj)
    assert v.analytic.ok and v.mujoco.ok
    np.testing.assert_array_equal(ours.run.reached_step, mj.run.reached_step)
    s = v.stages["all"]
    assert s["body_position"] < 1e-7           # measured 2.6e-9 m
    assert s["body_attitude"] < 1e-7           # measured 7e-9 rad
    assert s["tip_position"] < 1e-7            # measured 4.8e-9 m
    assert s["drift"] < 1e-7
    assert s["force_cmd"] < 1e-5 and s["torque_cmd"] < 1e-5
    assert v.agree and v.max_body_difference == s["body_position"]
    # the body really moved and turned about all three axes during the end-effector move, so
    # this compares coupled dynamics
    d = ours.data
    rows = d["stage"] == 1
    assert rows.any()
    assert np.sqrt(d["body_vx"][rows] ** 2 + d["body_vy"][rows] ** 2
                   + d["body_vz"][rows] ** 2).max() > 1e-4
    assert np.all(np.abs(np.column_stack([d["body_wx"], d["body_wy"], d["body_wz"]])).max(axis=0)
                  > 5e-3)


def test_mujoco_result_has_our_columns_and_run_folder(short_runs, tmp_path):
    sc, ours, mj = short_runs
    cols = L3.columns(sc.n_booms)
    drift = [f"mj_constraint_drift{i}" for i in range(sc.n_booms)] + ["mj_constraint_drift"]
    assert set(mj.data) == set(cols) | set(drift)
    assert mj.metrics["plant"] == "mujoco" and mj.metrics["dimension"] == 3
    a = ours.save(tmp_path / "ours", figures=False)
    b = mj.save(tmp_path / "mujoco", figures=False)
    assert {p.name for p in a.iterdir()} == {p.name for p in b.iterdir()}
    assert pq.read_table(b / "trajectory.parquet").column_names == cols + drift
    assert json.loads((b / "metrics.json").read_text())["plant"] == "mujoco"


def test_gravity_residual_is_the_boom_links_weight():
    sc = lava_body_move()
    ours = reachbot.simulate(sc)
    g, m, kp = -sc.world.gravity[2], sc.robot.body_mass, sc.controller.body_kp[2]
    sag = {}
    for bm in (1e-6, 1e-5):
        mj = simulate_mujoco(sc, boom_mass=bm)
        v = compare(ours, mj)
        np.testing.assert_array_equal(ours.run.reached_step, mj.run.reached_step)
        sag[bm] = mj.data["body_z"][-1] - ours.data["body_z"][-1]
        assert sag[bm] == pytest.approx(-2 * sc.n_booms * bm * g / (m * kp), rel=0.02)
        assert v.stages["all"]["body_position"] < 1.5 * abs(sag[bm])
    assert sag[1e-5] / sag[1e-6] == pytest.approx(10.0, rel=1e-3)


def test_validate_command_and_mujoco_run_on_a_3d_scenario(tmp_path):
    path = tmp_path / "short3d.toml"
    path.write_text(tomli_w.dumps(lava_body_move().model_dump(mode="json", exclude_none=True)))
    out = tmp_path / "val"
    proc = reachbot_cli("validate", path, "--out", out, "--strict")
    assert proc.returncode == 0, proc.stderr
    assert "attitude" in proc.stdout and "agree within" in proc.stdout
    report = json.loads((out / "validation.json").read_text())
    assert report["agree"] and report["max_body_difference"] < 1e-6    # measured 6.4e-7 m
    assert {"body_position", "body_attitude", "tip_position"} <= set(report["stages"]["all"])
    assert (out / "overlay.png").stat().st_size > 10_000
    assert (out / "mujoco" / "trajectory.parquet").exists()
    run = tmp_path / "run"
    proc = reachbot_cli("run", path, "--plant", "mujoco", "--out", run)
    assert proc.returncode == 0, proc.stderr
    assert json.loads((run / "metrics.json").read_text())["plant"] == "mujoco"
    assert (run / "safety.png").stat().st_size > 10_000


@pytest.mark.slow
@pytest.mark.parametrize("name, overrides, bound", [
    ("module", {}, 1e-7), ("lava-tube", {}, 2e-6),
    # issue 19: a grasp failure (detected, re-gripped) and the qp distribution on MuJoCo
    ("module", {"failure": {"boom": 0, "waypoint": 1, "delay": 5.0}}, 1e-7),
    ("module", {"controller.distribution": "qp"}, 1e-7),
    ("lava-tube", {"controller.distribution": "qp"}, 2e-6),
])
def test_whole_traversal_agrees(name, overrides, bound):
    # issue 11: under 1 mm over the whole traversals; measured 6e-9 m (module) and 6.4e-7 m
    # (lava-tube, the boom links' weight)
    v = validate(name, **overrides)
    assert v.analytic.ok and v.mujoco.ok
    assert v.compared["grip_events"]["same"] and v.compared["distribution_events"]["same"]
    np.testing.assert_array_equal(v.analytic.run.reached_step, v.mujoco.run.reached_step)
    assert v.max_body_difference < bound
    assert v.stages["all"]["tip_position"] < 1e-6
    assert v.agree


def test_pull_agrees_with_mujoco():
    """The lava-tube pull (tests/data/pull3d.toml, ``reachbot validate``): boom 0 pulls its
    ceiling anchor with 30 N on MuJoCo too; measured 6.4e-7 m over the traversal (the boom links'
    weight, as on the lava tube), 6.2e-7 m in the pull, the same reach steps."""
    from mj_helpers import DATA

    v = validate(DATA / "pull3d.toml")
    assert v.analytic.ok and v.mujoco.ok
    np.testing.assert_array_equal(v.analytic.run.reached_step, v.mujoco.run.reached_step)
    assert v.stages["pull"]["body_position"] < 2e-6 and v.max_body_difference < 2e-6 and v.agree
    (a,), (b,) = v.analytic.metrics["pulls"], v.mujoco.metrics["pulls"]
    assert b["force_achieved_least"] == pytest.approx(a["force_achieved_least"], rel=1e-6)
    assert a["all_in_tension"] and b["all_in_tension"]
