"""Grips that let go in 3D: the scenario's forced failure, a grip's cone exceeded, detection,
re-grasp and the lost stance, on short pieces of the built-in ``module`` traversal.

The checks are physical or come from the scenario's own statement, not from the kernel's output:
the failure fires at the waypoint's start plus the delay; the grip closes again on the anchor it
lost; a grip holds exactly while the rock's force (from the logged efforts through the paper's
boom Jacobian, :mod:`reachbot.model.se3`) lies inside the cone, computed here from the angle
to the surface normal.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

import reachbot
from reachbot.model import se3
from reachbot.model.gripper import grip_margin, grip_margin3
from reachbot.planning.waypoints import scenario_anchor_normals
from reachbot.scenario.loader import load_data, validate
from reachbot.simulation.model import robot_arrays
from reachbot.simulation.runner import run_kernel


def module(waypoints, **tables):
    """The ``module`` scenario with other waypoints and some tables replaced or extended."""
    data = load_data("module")
    data["waypoint"] = waypoints
    data["sim"] = {"max_time": 120.0}
    for key, value in tables.items():
        if isinstance(value, dict):
            data.setdefault(key, {}).update(value)
        else:
            data[key] = value
    return validate(data)


TWO_BODY = [{"body": [2.2, 0.0, 0.0]}, {"body": [2.35, 0.0, 0.0]}]
BODY_THEN_MOVE = load_data("module")["waypoint"][:2]       # body 0.5 m, then boom 1 to 11


# --- the cone ---------------------------------------------------------------------------------------
def inside_by_angle(n, x, mu, adh) -> bool:
    """Whether ``x`` lies in the cone of half-angle ``atan(mu)`` about ``n`` with its apex at
    ``-adh n`` (the embedded cone as a geometric statement)."""
    y = np.asarray(x) + adh * np.asarray(n)
    return y @ n >= np.linalg.norm(y) * math.cos(math.atan(mu))


def test_grip_margin3_is_the_cone_and_its_section_is_the_planar_margin():
    rng = np.random.default_rng(0)
    for _ in range(2000):
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        mu, adh = rng.uniform(0.1, 2.0), rng.uniform(0.0, 50.0)
        x = rng.normal(size=3) * 30.0
        m = grip_margin3(*n, *x, mu, adh)
        if abs(m) > 1e-9:
            assert (m >= 0) == inside_by_angle(n, x, mu, adh)
    # the apex: a pure pull of adh with a tangential load t slips by exactly |t|
    n = np.array([0.0, 0.6, 0.8])
    t = np.array([3.0, 0.8, -0.6])
    assert grip_margin3(*n, *(-7.0 * n + t), 0.5, 7.0) == pytest.approx(-np.linalg.norm(t))
    # in the plane z = 0 it is the planar two-face cone
    for _ in range(200):
        a = rng.uniform(0, 2 * math.pi)
        nx, ny = math.cos(a), math.sin(a)
        fx, fy = rng.normal(size=2) * 20.0
        assert grip_margin3(nx, ny, 0.0, fx, fy, 0.0, 0.7, 5.0) == pytest.approx(
            grip_margin(nx, ny, fx, fy, 0.7, 5.0), abs=1e-12)


def rock_forces(sc, data, row_state, row_efforts):
    """The rock's force on each anchored end-effector (world frame, N): the efforts logged in
    ``row_efforts`` through the boom Jacobian (:mod:`reachbot.model.se3`) at the body pose of
    ``row_state``, ``x = -J^{-T} tau``."""
    arrays = robot_arrays(sc.robot)
    p = np.array([data[f"body_{c}"][row_state] for c in "xyz"])
    q = np.array([data[f"body_q{c}"][row_state] for c in "wxyz"])
    R = se3.quat_matrix(q)
    out = []
    for i in range(sc.n_booms):
        grip = np.array([data[f"tip{i}_{c}"][row_state] for c in "xyz"])
        J = se3.boom_jacobian(R, arrays["axes"][i],
                              se3.joints_of(p, R, arrays["shoulders"][i], arrays["axes"][i], grip))
        tau = np.array([data[f"torque_az{i}"][row_efforts], data[f"torque_el{i}"][row_efforts],
                        data[f"force{i}"][row_efforts]])
        out.append(-np.linalg.solve(J.T, tau))
    return np.array(out)


def test_a_grip_just_inside_its_cone_holds_and_just_outside_lets_go():
    """From a run whose grips hold (a strong gripper), the adhesion at which each grip's force of
    the first step would sit on its cone (found on the angle form, by root finding); with the
    adhesion 1 mN above the largest the grips hold on the first step, 1 mN below it the boom
    that needs it most lets go at step 0."""
    mu = 1.0
    sim = {"max_time": 0.01, "log_interval": 0.001, "grip_release": True}
    strong = module(TWO_BODY, sim=sim, robot={"gripper": {"mu": mu, "adhesion": 100.0}})
    res = reachbot.simulate(strong)
    d = res.data
    assert res.metrics["safety"]["grips"]["slips"] == 0
    normals = scenario_anchor_normals(strong)[list(strong.start.grasp)]
    x = rock_forces(strong, d, 0, 0)          # row 0 holds the efforts applied in step 0
    assert np.abs(x).max() > 0.1
    # the logged margins (state and efforts of one row) are the cone's, from these forces
    xr = rock_forces(strong, d, 5, 5)
    for i in range(4):
        xn = xr[i] @ normals[i]
        expected = mu * (xn + 100.0) - np.linalg.norm(xr[i] - xn * normals[i])
        assert d[f"grip_margin{i}"][5] == pytest.approx(expected, rel=1e-9)
    assert res.metrics["safety"]["least_grip_margin"] == pytest.approx(
        np.nanmin([d[f"grip_margin{i}"] for i in range(4)]))

    def on_cone(i):
        f = lambda adh: (  # noqa: E731
            (x[i] + adh * normals[i]) @ normals[i]
            - np.linalg.norm(x[i] + adh * normals[i]) * math.cos(math.atan(mu)))
        return brentq(f, 0.0, 100.0, xtol=1e-12)

    need = np.array([on_cone(i) for i in range(4)])
    worst = int(np.argmax(need))
    assert need[worst] > 0.01
    for delta, slips in ((1e-3, False), (-1e-3, True)):
        sc = strong.with_overrides(**{"robot.gripper.adhesion": float(need[worst] + delta)})
        run = run_kernel(sc)
        g = run.grips
        if slips:
            assert (g["release_step"], g["release_boom"], g["release_cause"]) == (0, worst,
                                                                                 "slip")
        else:
            assert g["release_step"] != 0


# --- forced failure, detection, re-grasp --------------------------------------------------------------
def test_forced_failure_fires_at_the_waypoint_start_plus_the_delay():
    """Boom 2 fails 0.7503 s into body waypoint 2: at the step the waypoint began plus
    ceil(0.7503 / dt) = 751 steps; it is free in the log from then on until it grips its anchor
    again, and the plan completes."""
    sc = module(TWO_BODY, failure={"boom": 2, "waypoint": 2, "delay": 0.7503})
    run = run_kernel(sc)
    wp1 = run.plan.waypoints[0]
    start = int(run.reached_step[wp1.first_target + wp1.n_targets - 1])
    g = run.grips
    assert g["failure_fired"] and g["release_cause"] == "forced" and g["release_boom"] == 2
    assert g["release_step"] == start + 751
    assert run.status == 1 and g["regrasp_step"] > g["release_step"]
    from reachbot.simulation import layout3d as L
    cols = L.columns(4)
    t = run.log[:, cols.index("t")]
    att = run.log[:, cols.index("attached2")]
    t_rel, t_back = g["release_step"] * run.dt, g["regrasp_step"] * run.dt
    assert (att[t <= t_rel] == 1).all()
    assert (att[(t > t_rel + 1e-9) & (t < t_back - 1e-9)] == 0).all()
    assert att[-1] == 1
    margin = run.log[:, cols.index("grip_margin2")]
    assert np.isnan(margin[att == 0]).all() and np.isfinite(margin[att == 1]).all()


#: Three booms carry the body after a loss. With the paper's ``H^dagger`` the module's revolute
#: joints saturate at the next 0.1 m body target and the clipped wrench spins the body (1.6
#: rad/s), until the boom held at its lost anchor leaves its elevation range; the
#: effort-weighted distribution carries it. (The held boom once damped the body's spin: the
#: end-effector law damped its joint rates relative to the body, dragging its tip along.)
AFTER_A_LOSS = {"distribution": "weighted"}


def test_regrasp_on_the_lost_anchor_then_the_plan_goes_on():
    """Boom 0 fails in the middle of the module's first body move. The controller notices after
    ``grip_loss_detection``, holds the free tip at its anchor while three booms carry the body,
    re-grasps the same anchor (within the position tolerance) once the body is there, and the
    next waypoint (boom 1 to anchor 11) is done: every waypoint reached."""
    sc = module(BODY_THEN_MOVE, failure={"boom": 0, "waypoint": 1, "delay": 5.0},
                controller=AFTER_A_LOSS)
    res = reachbot.simulate(sc)
    assert res.ok, res.message
    assert all(w["reached"] for w in res.metrics["waypoints"])
    g = res.metrics["safety"]["grips"]
    assert g["release_time"] == pytest.approx(5.0) and g["release_boom"] == 0
    assert g["regrasp_time"] > 5.0 and g["lost_boom"] is None
    d = res.data
    anchor = np.asarray(sc.world.anchors[sc.start.grasp[0]])
    tip = np.column_stack([d["tip0_x"], d["tip0_y"], d["tip0_z"]])
    assert np.linalg.norm(tip[-1] - anchor) <= sc.planner.position_tolerance
    # the free tip, once the loss is known, stays at its anchor while the body moves on (the
    # end-effector law is damped by the tip's world velocity: held in the world, not dragged
    # along by the body) within a tenth of the body's travel
    held = (d["t"] > 5.0 + sc.controller.grip_loss_detection) & (d["t"] < g["regrasp_time"])
    assert held.sum() > 100
    dist = np.linalg.norm(tip[held] - anchor, axis=1)
    travel = np.ptp(d["body_x"][held])
    assert travel > 0.1                                      # the body does move
    assert dist.max() < 0.1 * travel


def test_without_regrasp_moving_another_boom_loses_the_stance():
    sc = module(BODY_THEN_MOVE, failure={"boom": 0, "waypoint": 1, "delay": 5.0},
                controller={"regrasp": False, **AFTER_A_LOSS})
    res = reachbot.simulate(sc)
    assert res.metrics["status"] == "grip_lost"
    g = res.metrics["safety"]["grips"]
    assert (g["release_boom"], g["lost_boom"], g["lost_cause"]) == (0, 1, "plan")
    assert "two booms cannot hold the body" in res.message


def test_reachbot_run_reports_the_grip_and_writes_it_to_metrics(tmp_path):
    """``reachbot run`` of a 3D scenario with a failure: the summary line and ``metrics.json``
    ``grips`` (the release 5 s into the first body waypoint, the re-grasp)."""
    import json

    import tomli_w
    from typer.testing import CliRunner

    from reachbot.cli import app

    data = load_data("module")
    data["waypoint"] = BODY_THEN_MOVE[:1]
    data["failure"] = {"boom": 1, "waypoint": 1, "delay": 5.0}
    (tmp_path / "f.toml").write_text(tomli_w.dumps(data))
    out = tmp_path / "run"
    res = CliRunner().invoke(app, ["run", str(tmp_path / "f.toml"), "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "grip of boom 1 let go (forced) at t = 5.0 s, re-gripped at" in res.output
    g = json.loads((out / "metrics.json").read_text())["safety"]["grips"]
    assert g["failure"] == {"boom": 1, "waypoint": 1, "delay": 5.0}
    assert g["release_boom"] == 1 and g["release_time"] == pytest.approx(5.0)
    assert g["regrasp_time"] > 5.0 and g["lost_cause"] is None
    assert "[failure]" in (out / "scenario.toml").read_text()


def test_a_free_tip_past_its_booms_reach_before_detection_ends_the_run():
    """Boom 0 lets go 5 s into the first body move and the loss is noticed only 10 s later: the
    controller keeps commanding the boom as if it pulled on its anchor, which pushes the free
    end-effector away. The range check follows the real boom (shoulder to free tip, not to the
    lost anchor): the run ends ``boom_out_of_range`` naming boom 0 when that length, rebuilt
    here from the logged body pose and tip, reaches the 5 m range, before detection."""
    sc = module(BODY_THEN_MOVE, failure={"boom": 0, "waypoint": 1, "delay": 5.0},
                controller={"grip_loss_detection": 10.0})
    res = reachbot.simulate(sc)
    assert res.metrics["status"] == "boom_out_of_range" and "boom 0's length left its range" in res.message
    d = res.data
    t_end = float(d["t"][-1])
    assert 5.0 < t_end < 15.0
    p = np.column_stack([d["body_x"], d["body_y"], d["body_z"]])
    q = np.column_stack([d["body_qw"], d["body_qx"], d["body_qy"], d["body_qz"]])
    tip = np.column_stack([d["tip0_x"], d["tip0_y"], d["tip0_z"]])
    s0 = np.asarray(sc.robot.booms[0].shoulder, float)
    length = np.array([np.linalg.norm(tip[k] - (p[k] + se3.quat_matrix(q[k]) @ s0))
                       for k in range(len(p))])
    hi = sc.robot.booms[0].length[1]
    assert np.all(length[:-1] <= hi + 1e-3) and length[-1] >= hi - 0.01
    anchor = np.asarray(sc.world.anchors[sc.start.grasp[0]], float)
    assert np.linalg.norm(tip[-1] - anchor) > 1.0            # far from the lost anchor


# --- joint ranges -----------------------------------------------------------------------------------
def _narrowed(sc, joint, half):
    """Boom 0's ``joint`` range narrowed to +- ``half`` about its start value (rad or m), as the
    3D model arrays ``(ranges, sectors)``."""
    from reachbot.model.rotations import quat_to_matrix
    from reachbot.model.spatial import joint_sectors

    arr = robot_arrays(sc.robot)
    q0 = se3.joints_of(sc.start.body, quat_to_matrix(sc.start.attitude), arr["shoulders"][0],
                       arr["axes"][0], sc.world.anchors[sc.start.grasp[0]])
    ranges = arr["ranges"].copy()
    ranges[0, joint] = [q0[joint] - half, q0[joint] + half]
    return ranges, joint_sectors(ranges)


@pytest.mark.parametrize("joint", [0, 1, 2])
def test_a_joint_leaving_its_range_ends_the_run_naming_the_joint(joint):
    """Boom 0's azimuth, elevation or length range narrowed to +-10 mrad (mm) about its start
    value; the body's first move turns the boom out of it. The run ends ``boom_out_of_range``
    naming boom 0 and that joint, at the first logged row where the logged joint (the plant's
    own, independent of the check) is outside the range or one row later, and the message
    names the joint and its range."""
    from reachbot.api import failure_message
    from reachbot.simulation import layout as L
    from reachbot.simulation import layout3d as L3
    from reachbot.simulation.runner import KernelState

    sc = module(TWO_BODY, sim={"max_time": 60.0, "log_interval": 0.001})
    ranges, sectors = _narrowed(sc, joint, 0.01)
    ks = KernelState(sc)
    ks.model = ks.model._replace(ranges=ranges, sectors=sectors)
    while ks.advance(20000) == L.STATUS_RUNNING:
        pass
    run = ks.finish()
    assert L.STATUS_NAMES[run.status] == "boom_out_of_range"
    assert (run.fail_boom, run.fail_joint) == (0, joint)
    col = L3.LAYOUT.columns(sc.n_booms).index(("az{i}", "el{i}", "b{i}")[joint].format(i=0))
    q = run.log[:, col]
    outside = np.flatnonzero((q < ranges[0, joint, 0]) | (q > ranges[0, joint, 1]))
    assert outside.size and len(run.log) - 1 - outside[0] <= 1
    msg = failure_message(run, sc)       # names the joint and the scenario's range for it
    name = ("azimuth", "elevation", "length")[joint]
    lo, hi = robot_arrays(sc.robot)["ranges"][0, joint]
    assert msg.startswith(f"boom 0's {name} left its range [{lo:g}, {hi:g}]"), msg
