"""Grips that let go: the forced grasp failure, grips released on their cone limit, re-grasp,
lost stances, and the force distributions inside the compiled loop."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import reachbot
from reachbot.errors import ScenarioError
from reachbot.simulation import layout as L

DATA = Path(__file__).resolve().parents[1] / "data"
SHORT = DATA / "short.toml"
FAIL = {"boom": 0, "waypoint": 1, "delay": 2.0}


@pytest.fixture(scope="module")
def baseline():
    return reachbot.simulate(SHORT, **{"sim.grip_release": True})


@pytest.fixture(scope="module")
def failed():
    return reachbot.simulate(SHORT, **{"sim.grip_release": True, "failure": FAIL})


def col(res, name, i=None):
    return res.data[name if i is None else f"{name}{i}"]


def test_failure_lets_go_on_the_step_it_is_due(baseline, failed):
    run = failed.run
    assert run.grips["failure_fired"] and run.grips["release_boom"] == 0
    # waypoint 1 begins at step 0; the release comes ceil(delay / dt) steps later
    assert run.grips["release_step"] == math.ceil(FAIL["delay"] / failed.scenario.sim.dt - 1e-9)
    assert failed.metrics["safety"]["grips"]["release_cause"] == "forced"
    assert baseline.run.grips["release_step"] == -1


def test_runs_agree_bit_for_bit_until_the_release(baseline, failed):
    t_rel = failed.run.grips["release_step"] * failed.run.dt
    n = int(np.sum(col(failed, "t") < t_rel - 1e-9))
    assert n > 100
    for name in L.COLUMNS:
        np.testing.assert_array_equal(col(failed, name)[:n], col(baseline, name)[:n], err_msg=name)
    k = np.flatnonzero(col(failed, "t") > t_rel + 0.1)[:50]
    assert not np.allclose(col(failed, "body_x")[k], col(baseline, "body_x")[k], rtol=0,
                           atol=1e-12)


def test_the_free_boom_is_held_at_its_anchor_and_grips_it_again(failed):
    sc, run = failed.scenario, failed.run
    anchor = np.array(sc.world.anchors[sc.start.grasp[0]])
    free = col(failed, "released") == 0
    assert free.any() and np.all(col(failed, "attached", 0)[free] == 0)
    tip = np.column_stack([col(failed, "tip0_x")[free], col(failed, "tip0_y")[free]])
    # the end-effector starts at the anchor and the PD law keeps it near it while the body moves
    assert np.linalg.norm(tip[0] - anchor) < 1e-3
    assert np.max(np.linalg.norm(tip - anchor, axis=1)) < 0.2
    # the body waypoint is reached on three booms, then the boom grips its anchor again
    last = run.plan.waypoints[0].n_targets - 1
    assert run.reached_step[last] >= 0
    assert run.grips["regrasp_step"] > run.reached_step[last]
    regrip = col(failed, "t") > run.grips["regrasp_step"] * run.dt + 1e-9
    assert np.all(col(failed, "attached", 0)[regrip] == 1)
    grip = np.array([col(failed, "tip0_x")[regrip][0], col(failed, "tip0_y")[regrip][0]])
    assert np.linalg.norm(grip - anchor) <= sc.planner.position_tolerance + 1e-9
    # the re-grasp rows are an end-effector stage of boom 0, then the plan goes on to the end
    regrasp_rows = free & (col(failed, "stage") == 1)
    assert regrasp_rows.any() and np.all(col(failed, "ee_boom")[regrasp_rows] == 0)
    assert failed.ok and failed.metrics["waypoints"][-1]["reached"]


def logged_state(res, k):
    d = res.data
    body = np.array([d[c][k] for c in ("body_x", "body_y", "body_phi", "body_vx", "body_vy",
                                       "body_omega")])
    ref = np.zeros(9)
    ref[:3] = [d["ref_x"][k], d["ref_y"][k], d["ref_phi"][k]]
    tip = np.array([d[f"{c}0"][k] for c in ("b", "theta", "b_dot", "theta_dot")])
    return body, ref, tip


def test_controller_believes_the_grip_until_the_loss_is_detected(failed):
    """Within the detection delay the commands are those of the four-boom stance (boom 0 still
    loaded as if anchored); afterwards boom 0 gets the end-effector PD law towards its anchor
    and the other three share the body wrench."""
    from reachbot.control.end_effector import pd_efforts
    from reachbot.model.kinematics import body_corners, boom_joints
    from reachbot.simulation import kernel as K
    from reachbot.simulation.runner import KernelState

    sc, run = failed.scenario, failed.run
    st = KernelState(sc)
    t = col(failed, "t")
    t_rel = run.grips["release_step"] * run.dt
    delay = sc.controller.grip_loss_detection
    window = np.flatnonzero((t >= t_rel - 1e-9) & (t < t_rel + delay - 1e-9))
    after = np.flatnonzero((t > t_rel + delay + 1e-9) & (col(failed, "released") == 0)
                           & (col(failed, "stage") == 0))[:200:20]
    assert len(window) >= 3 and len(after) == 10
    grips = np.array(sc.world.anchors, float)[list(sc.start.grasp)]
    corners = body_corners(*sc.robot.body_size)
    cmd, r, x = np.zeros((4, 2)), np.zeros((4, 2)), np.zeros((4, 2))
    for k in window:
        body, ref, tip = logged_state(failed, k)
        K.command(0, 0, body, tip, ref, 0.0, 0.0, corners, grips, np.ones(4, bool), st.prm,
                  st.kp, st.kd, st.ee_kp, st.ee_kd, cmd, r, x)
        logged = [[col(failed, "force_cmd", i)[k], col(failed, "torque_cmd", i)[k]] for i in range(4)]
        np.testing.assert_allclose(logged, cmd, rtol=1e-9, atol=1e-12)
    for k in after:
        body, ref, tip = logged_state(failed, k)
        b_d, th_d = boom_joints(*body[:3], *corners[0], *grips[0])
        f, tau = pd_efforts(st.ee_kp, st.ee_kd, b_d, th_d, 0.0, 0.0, *tip)
        np.testing.assert_allclose([col(failed, "force_cmd", 0)[k], col(failed, "torque_cmd", 0)[k]],
                                   [f, tau], rtol=1e-9, atol=1e-12)


def test_a_failure_after_its_waypoint_ends_never_happens():
    res = reachbot.simulate(SHORT, **{"failure": {"boom": 0, "waypoint": 1, "delay": 500.0}})
    assert res.ok and not res.run.grips["failure_fired"] and res.run.grips["release_step"] == -1
    assert res.metrics["safety"]["grips"]["release_time"] is None


def test_without_regrasp_the_next_move_of_another_boom_loses_the_stance():
    res = reachbot.simulate(SHORT, **{"failure": FAIL, "controller.regrasp": False})
    assert not res.ok and res.run.status == L.STATUS_GRIP_LOST
    assert res.run.grips["lost_boom"] == 3        # waypoint 2 would let boom 3 go too
    assert "two booms cannot hold the body" in res.message and "t = " in res.message


def weak(**extra):
    """Short traversal with grips that hold little: 0.2 N of adhesion, mu = 0.1; every step
    logged, so the step on which a grip lets go is a row."""
    return {"robot.gripper.adhesion": 0.2, "robot.gripper.mu": 0.1, "sim.log_interval": 0.001,
            **extra}


def wall_normals(sc, points):
    """Normal of the wall nearest to each point (a grip: on its anchor, or where an end-effector
    move ended, within the position tolerance of it), towards the start body position; written
    out here for the scenario's straight walls (not the package's anchor_normals)."""
    start = np.asarray(sc.start.body[:2], float)
    out = []
    for p in np.asarray(points, float):
        best = (np.inf, None)
        for (a, b) in np.asarray(sc.world.walls, float):
            d = b - a
            s_ = np.clip((p - a) @ d / (d @ d), 0.0, 1.0)
            dist = np.linalg.norm(a + s_ * d - p)
            if dist < best[0]:
                n = np.array([-d[1], d[0]]) / np.linalg.norm(d)
                best = (dist, n if n @ (start - a) > 0 else -n)
        assert best[0] <= sc.planner.position_tolerance, f"{p} is on no wall"
        out.append(best[1])
    return np.array(out)


def contact_force(res, rows, i, sign=1.0):
    """The wall's force on end-effector i on logged rows ``rows``, x = J^-T tau with
    J = -[u, b u_perp], from the logged efforts and geometry (``sign`` -1: the force of the
    opposite sign); shape (len(rows), 2)."""
    d = res.data
    a = d["body_phi"][rows] + d[f"theta{i}"][rows]
    b = d[f"b{i}"][rows]
    u = np.column_stack([np.cos(a), np.sin(a)])
    jac = np.stack([-u, -b[:, None] * np.column_stack([-u[:, 1], u[:, 0]])], axis=2)
    tau = np.column_stack([d[f"force{i}"][rows], d[f"torque{i}"][rows]])
    return sign * np.linalg.solve(np.transpose(jac, (0, 2, 1)), tau[:, :, None])[:, :, 0]


def independent_margins(res, rows, i, sign=1.0):
    """Embedded-cone margins (the gripper model) of boom i's grip on logged rows ``rows``, from
    the logged efforts and the logged grip point (pass only rows on which the boom holds, or lets
    go)."""
    from reachbot.model.gripper import Gripper

    sc, d = res.scenario, res.data
    rows = np.atleast_1d(rows)
    g = Gripper(sc.robot.gripper.mu, sc.robot.gripper.adhesion)
    grips = np.column_stack([d[f"tip{i}_x"][rows], d[f"tip{i}_y"][rows]])
    # one grip per stretch of rows: the normals of its distinct points
    pts, inv = np.unique(np.round(grips, 12), axis=0, return_inverse=True)
    normals = wall_normals(sc, pts)[inv.ravel()]
    return g.margin(normals, contact_force(res, rows, i, sign))


def margins_on_row(res, k, booms, sign=1.0):
    return {i: float(independent_margins(res, [k], i, sign)[0]) for i in booms}


def row_of_step(res, step):
    rows = np.flatnonzero(np.isclose(col(res, "t"), step * res.run.dt, rtol=0, atol=1e-9))
    assert len(rows) >= 1, f"step {step} not logged"
    return int(rows[0])


def assert_the_overloaded_grip_lets_go(res, step, boom):
    """On ``step`` (logged), boom ``boom`` let go: among the grips held on that step its margin,
    computed here from the logged efforts, is the least and below -slip_tolerance; with the
    force's sign flipped the choice would be another boom or none; and no step before had a
    grip beyond its cone."""
    tol = res.scenario.sim.slip_tolerance
    k = row_of_step(res, step)
    held = [i for i in range(4) if col(res, "attached", i)[k] == 1 or i == boom]
    m = margins_on_row(res, k, held)
    worst = min(m, key=m.get)
    assert m[worst] < -tol, m
    assert worst == boom, f"boom {boom} let go, but boom {worst} was the most overloaded: {m}"
    flipped = margins_on_row(res, k, held, sign=-1.0)
    f_worst = min(flipped, key=flipped.get)
    assert f_worst != boom or flipped[f_worst] >= -tol, (m, flipped)
    # every step before is logged and no grip there was beyond its cone
    np.testing.assert_allclose(np.diff(col(res, "t")[: k + 1]), res.run.dt, rtol=1e-6)
    for i in range(4):
        before = np.flatnonzero(col(res, "attached", i)[:k] == 1)
        if len(before):
            mi = independent_margins(res, before, i)
            assert np.min(mi) >= -tol, (i, before[np.argmin(mi)], np.min(mi))
            # the log's own margin column agrees with the independent one
            np.testing.assert_allclose(col(res, "grip_margin", i)[before], mi, rtol=1e-9, atol=1e-9)
    return k


def test_a_grip_overloaded_beyond_its_cone_lets_go_only_when_asked():
    held = reachbot.simulate(SHORT, **weak())
    margins = np.array([col(held, "grip_margin", i) for i in range(4)])
    assert np.nanmin(margins) < -1e-3                    # the cone is exceeded somewhere
    assert held.run.grips["release_step"] == -1           # but, switch off, nothing lets go
    assert np.all(col(held, "released") == -1) and held.run.grips["slips"] == 0
    slip = reachbot.simulate(SHORT, **weak(**{"sim.grip_release": True}))
    g = slip.run.grips
    assert g["slips"] >= 1 and g["release_step"] >= 0
    assert slip.metrics["safety"]["grips"]["release_cause"] == "slip"
    # the grip that let go is the one the applied efforts overloaded most on that step, and it
    # is logged free from that step on
    k = assert_the_overloaded_grip_lets_go(slip, g["release_step"], g["release_boom"])
    assert col(slip, "released")[k] == g["release_boom"]
    assert col(slip, "attached", g["release_boom"])[k] == 0.0
    assert np.all(col(slip, "released")[:k] == -1)
    # here every grip is overloaded on the first step, and the second slip loses the stance: the
    # second grip to go is the most overloaded of the three left
    assert slip.run.status == L.STATUS_GRIP_LOST and g["slips"] == 2
    last = len(col(slip, "t")) - 1
    left = [i for i in range(4) if i != g["release_boom"]]
    m = margins_on_row(slip, last, left)
    assert g["lost_boom"] == min(m, key=m.get) and m[g["lost_boom"]] < 0
    # during an end-effector move a slip leaves two booms: the run ends and says why
    lost = reachbot.simulate(SHORT, **weak(**{"sim.grip_release": True,
                                              "robot.gripper.adhesion": 0.0,
                                              "robot.gripper.mu": 0.0}))
    assert lost.run.status == L.STATUS_GRIP_LOST and lost.run.grips["lost_cause"] == "slip"
    assert "was overloaded beyond its cone and let go at t = " in lost.message
    assert "two booms cannot hold the body" in lost.message


@pytest.mark.parametrize("stage_mode", ["frozen", "coupled"])
def test_exactly_the_grip_whose_cone_is_exceeded_lets_go(stage_mode):
    """Grips of 5 N adhesion and mu = 0.5 hold the whole traversal but one step: when boom 3
    grips its new anchor the first body command pulls it beyond its cone while the three others
    keep a margin. That boom, and only it, lets go; a slip test on the force of the wrong sign
    would pick boom 1 instead (checked in :func:`assert_the_overloaded_grip_lets_go`). The robot
    goes on on three booms and grips the anchor again."""
    res = reachbot.simulate(SHORT, **{"robot.gripper.adhesion": 5.0, "robot.gripper.mu": 0.5,
                                      "sim.grip_release": True, "sim.log_interval": 0.001,
                                      "sim.end_effector_stage": stage_mode})
    g = res.run.grips
    assert g["slips"] == 1 and g["release_cause"] == "slip" and g["release_boom"] >= 0
    k = assert_the_overloaded_grip_lets_go(res, g["release_step"], g["release_boom"])
    held = [i for i in range(4) if i != g["release_boom"]]
    others = margins_on_row(res, k, held)
    assert min(others.values()) > 0.1, others          # exactly one cone is exceeded
    flipped = margins_on_row(res, k, held + [g["release_boom"]], sign=-1.0)
    assert min(flipped, key=flipped.get) != g["release_boom"] and min(flipped.values()) < 0
    assert col(res, "released")[k] == g["release_boom"]
    assert res.ok and g["regrasp_step"] > g["release_step"]


def test_grip_margin_in_the_log_is_the_embedded_cone_of_the_applied_force(baseline):
    """An independent evaluation of the margin from the logged joint efforts and geometry."""
    from reachbot.model.gripper import Gripper
    from reachbot.simulation.runner import scenario_anchor_normals

    sc = baseline.scenario
    normals = scenario_anchor_normals(sc)[list(sc.start.grasp)]
    g = Gripper(sc.robot.gripper.mu, sc.robot.gripper.adhesion)
    rows = np.flatnonzero(col(baseline, "waypoint") == 1)[::50]
    for i in range(4):
        b, th, phi = col(baseline, "b", i)[rows], col(baseline, "theta", i)[rows], col(baseline, "body_phi")[rows]
        u = np.column_stack([np.cos(phi + th), np.sin(phi + th)])
        up = np.column_stack([-u[:, 1], u[:, 0]])
        f, tau = col(baseline, "force", i)[rows], col(baseline, "torque", i)[rows]
        x = -(f[:, None] * u + (tau / b)[:, None] * up)      # x = J^-T tau, the wall's force
        np.testing.assert_allclose(col(baseline, "grip_margin", i)[rows],
                                   g.margin(normals[i], x), rtol=1e-9, atol=1e-9)


@pytest.fixture(scope="module")
def qp_run():
    return reachbot.simulate(SHORT, **{"controller.distribution": "qp",
                                       "controller.pretension": 1.0, "controller.fos": 2.0})


def test_qp_in_the_loop_keeps_the_factor_of_safety_of_the_anchored_booms(qp_run):
    assert qp_run.ok
    body = col(qp_run, "stage") == 0
    ok = body & np.isin(col(qp_run, "dist_status"), (0, 3, 4))
    assert ok.sum() > 0.9 * body.sum()
    assert np.min(col(qp_run, "fos")[ok]) >= 2.0 * (1 - 1e-6)
    # the QP respects the actuators, so the body stage is never clipped by the limiter
    for i in range(4):
        np.testing.assert_allclose(col(qp_run, "force", i)[ok], col(qp_run, "force_cmd", i)[ok])


def test_pretension_in_the_loop_keeps_the_floor():
    res = reachbot.simulate(SHORT, **{"controller.distribution": "pretension",
                                      "controller.pretension": 1.5})
    assert res.ok
    rows = (col(res, "stage") == 0) & (col(res, "dist_status") == 0)
    assert rows.sum() > 100
    for i in range(4):
        assert np.min(col(res, "tension", i)[rows]) >= 1.5 - 1e-9


def test_pinv_runs_compile_without_the_qp():
    """The default loop is the specialisation with settings=None (no QP compiled into it)."""
    from reachbot.simulation.loop import run_loop
    from reachbot.simulation.runner import KernelState

    sc = reachbot.load_scenario(SHORT)
    assert KernelState(sc).settings is None
    assert KernelState(sc.with_overrides(**{"controller.distribution": "qp"})).settings is not None
    reachbot.simulate(sc)
    assert any("Model2(" in str(sig) and ", none," in str(sig) for sig in run_loop.signatures)


@pytest.mark.parametrize("overrides, field", [
    ({"failure": {"boom": 0, "waypoint": 2, "delay": 1.0}}, "failure.waypoint"),
    ({"failure": {"boom": 0, "waypoint": 9, "delay": 1.0}}, "failure.waypoint"),
    ({"failure": {"boom": 4, "waypoint": 1}}, "failure.boom"),
    ({"failure": {"boom": 0, "waypoint": 1, "delay": -1.0}}, "failure.delay"),
    ({"controller.distribution": "pretension", "controller.pretension": 5.0}, "controller.pretension"),
    ({"controller.distribution": "lsq"}, "controller.distribution"),
    ({"controller.fos": 0.5}, "controller.fos"),
    ({"robot.gripper.adhesion": -1.0}, "robot.gripper.adhesion"),
    ({"robot.boom.angle": 7.0}, "robot.boom"),
    ({"robot.boom.flange": 1.0}, "robot.boom.flange"),
])
def test_bad_grip_and_distribution_settings_name_the_field(overrides, field):
    with pytest.raises(ScenarioError) as exc:
        reachbot.load_scenario(SHORT, **overrides)
    assert exc.value.field == field, str(exc.value)


def test_chunking_does_not_change_a_bit_with_failures_and_the_qp():
    from reachbot.simulation.runner import run_kernel

    sc = reachbot.load_scenario(SHORT, **{"failure": FAIL, "sim.grip_release": True,
                                          "controller.distribution": "qp",
                                          "controller.pretension": 1.0})
    whole = run_kernel(sc, chunk_steps=10**9)
    pieces = run_kernel(sc, chunk_steps=997)
    np.testing.assert_array_equal(whole.log, pieces.log)
    assert whole.grips == pieces.grips and whole.distribution == pieces.distribution
    np.testing.assert_array_equal(whole.reached_step, pieces.reached_step)
