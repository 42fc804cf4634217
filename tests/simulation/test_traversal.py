"""Whole traversals: the paper's hallway, users' scenarios, reproducibility."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import reachbot

DATA = Path(__file__).parents[1] / "data"


@pytest.fixture(scope="module")
def hallway():
    return reachbot.simulate()


def test_default_reaches_all_fourteen_waypoints(hallway):
    m = hallway.metrics
    assert hallway.ok and m["status"] == "done"
    assert [w["reached"] for w in m["waypoints"]] == [True] * 14
    # reach times increase and every waypoint ends within the 5 mm switching tolerance
    times = [w["reach_time"] for w in m["waypoints"]]
    assert times == sorted(times)
    assert max(w["final_error"] for w in m["waypoints"]) <= 0.005 + 1e-9
    # alternating stages, as in the paper's Figure full_trajectory
    kinds = [w["kind"] for w in m["waypoints"]]
    assert kinds.count("body") >= 3 and kinds.count("end_effector") >= 8


def test_limits_hold_and_clipping_is_counted(hallway):
    d = hallway.data
    r = hallway.scenario.robot
    for i in range(4):
        assert np.max(np.abs(d[f"force{i}"])) <= r.prismatic_force_limit + 1e-12
        assert np.max(np.abs(d[f"torque{i}"])) <= r.revolute_torque_limit + 1e-12
        # every logged row whose command exceeded the limit shows the clipped value
        over = np.abs(d[f"torque_cmd{i}"]) > r.revolute_torque_limit
        assert np.all(np.abs(d[f"torque{i}"][over]) == r.revolute_torque_limit)
    frac = hallway.metrics["clipped_fraction"]
    assert set(frac) == {f"{k}{i}" for i in range(4) for k in ("force", "torque")}
    assert any(v > 0 for v in frac.values()) and all(0 <= v < 1 for v in frac.values())


def test_free_body_and_moving_tip_in_the_log(hallway):
    d = hallway.data
    ee = d["stage"] == 1
    # the default (coupled) stage: the body is free while a boom moves, and the three anchored
    # booms keep it within millimetres of its last body target
    assert np.max(np.hypot(d["body_vx"][ee], d["body_vy"][ee])) > 0.0
    assert np.max(np.hypot(d["body_x"][ee] - d["ref_x"][ee], d["body_y"][ee] - d["ref_y"][ee])) < 0.01
    for i in range(4):
        moving = ee & (d["ee_boom"] == i)
        assert np.all(d[f"attached{i}"][moving] == 0)
        assert np.all(d[f"attached{i}"][d["stage"] == 0] == 1)
    # anchored tips sit on their grips: the logged joint state puts the tip there
    from reachbot.model.kinematics import body_corners, tip_position

    corners = body_corners(0.3, 0.2)
    for i in range(4):
        j = np.flatnonzero(d[f"attached{i}"] == 1)[::500]
        tx, ty = np.vectorize(tip_position)(d["body_x"][j], d["body_y"][j], d["body_phi"][j],
                                            corners[i, 0], corners[i, 1], d[f"b{i}"][j],
                                            d[f"theta{i}"][j])
        assert np.allclose(tx, d[f"tip{i}_x"][j], atol=1e-9)
        assert np.allclose(ty, d[f"tip{i}_y"][j], atol=1e-9)


def test_users_scenario_in_the_issue_shape_runs_to_completion():
    res = reachbot.simulate(DATA / "issue_example.toml")
    assert res.ok and res.metrics["totals"]["waypoints_reached"] == 2


def test_noise_perturbs_but_the_robot_still_arrives():
    res = reachbot.simulate(DATA / "short.toml", **{"sim.noise_std": 0.05, "sim.seed": 1})
    quiet = reachbot.simulate(DATA / "short.toml")
    assert res.ok
    assert res.metrics["sim_time"] != quiet.metrics["sim_time"]


def test_underestimated_mass_converges_slower_with_overshoot():
    # paper Figure model_error: a true mass of 200 % of the model converges more slowly and
    # overshoots; 70 % and 200 % both still reach every waypoint
    base = reachbot.simulate(DATA / "short.toml")
    heavy = reachbot.simulate(DATA / "short.toml", **{"sim.mass_scale": 2.0})
    light = reachbot.simulate(DATA / "short.toml", **{"sim.mass_scale": 0.7})
    assert heavy.ok and light.ok
    t = lambda r: r.metrics["waypoints"][0]["duration"]
    assert t(base) < t(heavy)

    def overshoot(r):
        d = r.data
        rows = (d["stage"] == 0) & (d["waypoint"] == 1)
        return np.max(d["body_x"][rows] - d["ref_x"][rows])   # past the target along +x

    assert overshoot(heavy) > 1.5 * overshoot(base)


def test_euler_integrator_is_selectable_and_close():
    rk4 = reachbot.simulate(DATA / "short.toml")
    eul = reachbot.simulate(DATA / "short.toml", **{"sim.integrator": "euler"})
    assert eul.ok
    n = min(len(rk4.data["t"]), len(eul.data["t"]), 2000)
    assert np.max(np.abs(rk4.data["body_x"][:n] - eul.data["body_x"][:n])) < 1e-3
