"""Runs that fail say why: a timeout names the switching tolerance the tracked point could not
meet, from its own log; a body that spins past the divergence rate ends the run there; a long
3D boom's tip under effort noise is held in the world, not carried by the body's wobble."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

import reachbot
from reachbot.scenario.loader import load_data, validate
from reachbot.simulation import layout as L
from reachbot.simulation.model import MAX_BODY_RATE

DATA = Path(__file__).parents[1] / "data"


def _share_within(res, target):
    """Per switching criterion, the share of the last 30 s of rows at ``target`` within its
    tolerance, recomputed here from the log."""
    d, p = res.data, res.scenario.planner
    t = d["t"]
    at = np.flatnonzero(d["target"] == target)
    at = at[t[at] >= t[at[-1]] - 30.0]
    three = "body_z" in d
    axes = "xyz" if three else "xy"
    if d["stage"][at[-1]] == L.BODY:
        dist = np.sqrt(sum((d[f"body_{a}"][at] - d[f"ref_{a}"][at]) ** 2 for a in axes))
        speed = np.sqrt(sum(d[f"body_v{a}"][at] ** 2 for a in axes))
        if three:
            att = d["att_error"][at]
            rate = np.sqrt(sum(d[f"body_w{a}"][at] ** 2 for a in "xyz"))
        else:
            att = np.abs(np.angle(np.exp(1j * (d["body_phi"][at] - d["ref_phi"][at]))))
            rate = np.abs(d["body_omega"][at])
        return {"distance": np.mean(dist <= p.position_tolerance),
                "speed": np.mean(speed <= p.speed_tolerance),
                "attitude error" if three else "heading error": np.mean(att <= p.angle_tolerance),
                "angular speed": np.mean(rate <= p.angular_speed_tolerance)}
    i = int(d["ee_boom"][at[-1]])
    tip = np.stack([d[f"tip{i}_{a}"][at] for a in axes], axis=1)
    ref = np.stack([d[f"ee_ref_{a}"][at] for a in axes], axis=1)
    speed = np.linalg.norm(np.diff(tip, axis=0), axis=1) / np.diff(t[at])
    return {"distance": np.mean(np.linalg.norm(tip - ref, axis=1) <= p.position_tolerance),
            "speed between logged rows": np.mean(speed <= p.speed_tolerance)}


def _lava_default_attitude_gains(**over):
    data = load_data("lava-tube")
    data["controller"]["body_kp"] = [4.0] * 6
    data["controller"]["body_kd"] = [3.0] * 6
    data["waypoint"] = data["waypoint"][:3]
    data["sim"] = {"noise_std": 0.05, "seed": 1, "max_time": 500.0, **over}
    return validate(data)


@pytest.mark.parametrize("scenario", [
    pytest.param(lambda: reachbot.load_scenario(
        DATA / "short.toml", **{"planner.speed_tolerance": 1e-6, "sim.noise_std": 0.05,
                                "sim.max_time": 120.0}), id="planar-speed"),
    pytest.param(_lava_default_attitude_gains, id="3d-soft-attitude")])
def test_a_timeout_names_the_tolerance_met_least_often(scenario):
    """The message's least-met tolerance and its share are those the log gives."""
    res = reachbot.simulate(scenario())
    assert res.run.status == L.STATUS_TIMEOUT
    target = min(res.run.target, len(res.run.plan.kind) - 1)
    share = _share_within(res, target)
    m = re.search(r"the tolerance met least often: ([a-z ]+), on (\d+) % of the logged rows",
                  res.message)
    assert m, res.message
    worst = min(share, key=share.get)
    assert m.group(1) == worst
    assert int(m.group(2)) == round(100 * share[worst])
    for name in share:
        assert f"{name} median" in res.message or f"'s {name} median" in res.message


def test_a_run_cut_short_while_progressing_says_so():
    res = reachbot.simulate(DATA / "short.toml", **{"sim.max_time": 3.0})
    assert res.run.status == L.STATUS_TIMEOUT
    assert "still progressing" in res.message and "sim.max_time" in res.message


def test_a_spinning_body_has_diverged_at_the_rate_limit():
    """A 3D body given a thousandth of its inertia under strong noise spins up: the run ends
    `diverged` on the first step past the rate limit, with every earlier logged rate below it."""
    data = load_data("module")
    data["waypoint"] = data["waypoint"][:2]
    data["sim"] = {"noise_std": 2.0, "inertia_scale": 1e-3, "max_time": 60.0,
                   "log_interval": 0.001}
    data["controller"] = {**data.get("controller", {}), "clip": False}
    res = reachbot.simulate(validate(data))
    assert res.run.status == L.STATUS_DIVERGED, res.message
    d = res.data
    w = np.sqrt(d["body_wx"] ** 2 + d["body_wy"] ** 2 + d["body_wz"] ** 2)
    assert w[-1] > MAX_BODY_RATE and np.all(w[:-1] <= MAX_BODY_RATE)
    assert f"{MAX_BODY_RATE:g} rad/s" in res.message
    assert re.search(r"last logged: [\d.e+-]+ m/s, ([\d.e+-]+) rad/s", res.message)
    assert float(re.search(r", ([\d.e+-]+) rad/s\)", res.message).group(1)) == \
        pytest.approx(w[-1], rel=1e-2)


def test_a_planar_body_spinning_past_the_rate_limit_diverges():
    res = reachbot.simulate(DATA / "short.toml", **{"sim.noise_std": 5.0, "controller.clip": False,
                                                    "sim.inertia_scale": 1e-4,
                                                    "sim.log_interval": 0.001,
                                                    "sim.max_time": 30.0})
    assert res.run.status == L.STATUS_DIVERGED, res.message
    w = np.abs(res.data["body_omega"])
    assert w[-1] > MAX_BODY_RATE and np.all(w[:-1] <= MAX_BODY_RATE)


def test_the_3d_tip_under_noise_is_held_in_the_world():
    """Under effort noise a light body wobbles; the moving boom's tip is damped by its world
    velocity, so it wanders far less than the body's wobble times the boom's length would carry
    it (what damping the joint rates relative to the body did: 5-17 cm on the lava tube)."""
    sc = _lava_default_attitude_gains(max_time=60.0)
    res = reachbot.simulate(sc)
    d = res.data
    ee = (d["stage"] == L.END_EFFECTOR) & (d["t"] > 20.0)
    i = int(d["ee_boom"][ee][0])
    tip = np.stack([d[f"tip{i}_{a}"][ee] for a in "xyz"], axis=1)
    ref = np.stack([d[f"ee_ref_{a}"][ee] for a in "xyz"], axis=1)
    err = np.linalg.norm(tip - ref, axis=1)
    carried = d["att_error"][ee] * d[f"b{i}"][ee]          # the body's wobble at the tip
    assert np.median(carried) > 0.01                          # the body does wobble (cm)
    assert np.median(err) < 0.2 * np.median(carried)


def test_the_lava_tube_under_noise_reaches_every_waypoint():
    """The built-in lava tube at the noise study's default sigma traverses (its first cycle here;
    every waypoint in the slow study test)."""
    data = load_data("lava-tube")
    data["waypoint"] = data["waypoint"][:6]
    data["sim"] = {"noise_std": 0.05, "seed": 2}
    res = reachbot.simulate(validate(data))
    assert res.ok, res.message


@pytest.mark.slow
@pytest.mark.parametrize("name", ["lava-tube", "module", "hallway"])
def test_the_noise_study_completes_on_every_built_in(name, tmp_path):
    from reachbot.campaign import noise_study

    study = noise_study(name, seeds=4, out=tmp_path / name)
    assert study.failed == 0
    assert all(math.isfinite(v) for v in study.table.column("traversal_time").to_pylist())


def test_the_3d_pretension_fallback_keeps_the_lava_tube_body_still():
    """Where ``pretension`` finds no solution, the 3D controller falls back to the
    effort-weighted distribution, which asks each joint in proportion to its limit: the lava
    tube traverses with the body never turning faster than a hundredth of the divergence rate
    (``H^dagger`` there asked its 12 N m revolute joints for 60 N m and spun it to 2.7 rad/s)."""
    res = reachbot.simulate("lava-tube", **{"controller.distribution": "pretension"})
    assert res.ok, res.message
    assert res.run.distribution["bad_steps"] > 0                 # the fallback did run
    d = res.data
    w = np.sqrt(d["body_wx"] ** 2 + d["body_wy"] ** 2 + d["body_wz"] ** 2)
    assert w.max() < 0.01 * MAX_BODY_RATE
    # the commands stayed within a few times each limit (H^dagger's were five times)
    for i, boom in enumerate(res.scenario.robot.booms):
        for col, lim in zip(("torque_az_cmd", "torque_el_cmd", "force_cmd"), boom.effort):
            assert np.max(np.abs(d[f"{col}{i}"])) < 2.0 * lim
