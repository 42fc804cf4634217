"""Issue 11 item 1: a planar robot with 3 to 16 booms (``[[robot.booms]]``).

Each test can fail: the 3-, 6- and 8-boom robots must reach every waypoint of a short traversal,
the default corners written out must give the default log bit for bit, and the controllers'
force distribution must give the body exactly the wrench asked for, for any number of booms.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import reachbot
from reachbot.control.distribution import (INFEASIBLE, NUMERICAL, PINV, PRETENSION, QP,
                                           distribution_settings, stance_distribution_cs)
from reachbot.errors import ScenarioError
from reachbot.model.grasp import min_norm_distribution
from reachbot.model.statics import grasp_map, tension_closure_margins
from reachbot.scenario.loader import load_scenario
from reachbot.simulation import layout as L
from reachbot.simulation.kernel import anchored_wrench
from reachbot.simulation.runner import run_kernel

DATA = Path(__file__).parents[1] / "data"
CORNERS = [[0.15, 0.10], [-0.15, 0.10], [-0.15, -0.10], [0.15, -0.10]]


@pytest.fixture(scope="module", params=[("three_booms.toml", 3), ("six_booms.toml", 6),
                                        ("eight_booms.toml", 8)],
                ids=["3 booms", "6 booms", "8 booms"])
def many(request):
    name, n = request.param
    return reachbot.simulate(DATA / name), n


def test_n_booms_reach_every_waypoint(many):
    result, n = many
    assert result.scenario.n_booms == n
    assert result.ok, result.message
    m = result.metrics
    assert m["status"] == "done"
    assert all(w["reached"] for w in m["waypoints"]) and len(m["waypoints"]) == 3
    # the body really moved: it ends at the last waypoint (within the switching tolerance)
    end = np.array([result.data["body_x"][-1], result.data["body_y"][-1]])
    assert np.hypot(*(end - [0.8, 2.0])) < result.scenario.planner.position_tolerance
    assert m["totals"]["body_path_length"] > 0.8
    # one block of columns per boom, each written
    assert result.run.log.shape[1] == L.n_columns(n) == L.L_BOOM0 + n * L.L_BOOM_STRIDE
    assert list(result.data) == L.columns(n)
    assert f"fos{n - 1}" in result.data and f"fos{n}" not in result.data
    assert np.isfinite(result.run.log[:, [L.columns(n).index(f"b{i}") for i in range(n)]]).all()
    assert result.run.clip_count.shape == (n, 2)
    assert set(m["clipped_fraction"]) == {f"{k}{i}" for i in range(n) for k in ("force", "torque")}
    # the moving boom of the end-effector waypoint let go and gripped its new anchor
    moved = result.plan.waypoints[1].boom
    att = result.data[f"attached{moved}"]
    assert att.min() == 0.0 and att[-1] == 1.0
    anchor = result.scenario.world.anchors[result.plan.waypoints[1].anchor]
    tip = [result.data[f"tip{moved}_x"][-1], result.data[f"tip{moved}_y"][-1]]
    assert math.dist(tip, anchor) < result.scenario.planner.position_tolerance


def test_n_booms_run_folder(many, tmp_path):
    import pyarrow.parquet as pq

    result, n = many
    out = result.save(tmp_path / "run", figures=n == 8)     # the figures once (3 s)
    table = pq.read_table(out / "trajectory.parquet")
    assert table.column_names == L.columns(n)
    assert str(table.schema.field(f"attached{n - 1}").type) == "int8"
    if n == 8:
        assert {"overview.png", "efforts.png", "body_error.png", "ee_error.png"} <= {
            p.name for p in out.iterdir()}
    again = load_scenario(out / "scenario.toml")
    assert again.n_booms == n
    assert (again.robot.shoulders() == result.scenario.robot.shoulders()).all()


def test_explicit_corner_booms_are_bit_identical():
    """The hallway with its four corners spelled out as [[robot.booms]]: the same log, bit for
    bit, as the default robot (and the default's resolved scenario has no booms key)."""
    default = load_scenario("hallway")
    explicit = default.with_overrides(**{"robot.booms": [{"shoulder": c} for c in CORNERS]})
    assert default.robot.booms is None and explicit.n_booms == 4
    assert "booms" not in default.model_dump()["robot"]
    a, b = run_kernel(default), run_kernel(explicit)
    assert a.log.shape == b.log.shape == (69103, 81)
    assert a.log.tobytes() == b.log.tobytes()
    assert (a.reached_step == b.reached_step).all() and (a.clip_count == b.clip_count).all()
    assert (a.status, a.steps) == (b.status, b.steps)
    # and moving one shoulder by 1 mm changes it
    moved = [list(c) for c in CORNERS]
    moved[0][0] += 1e-3
    c = run_kernel(default.with_overrides(**{"robot.booms": [{"shoulder": s} for s in moved],
                                             "sim.max_time": 20.0}))
    assert c.log.tobytes() != a.log[:len(c.log)].tobytes()


def _stance(rng, n):
    """A random planar stance: body pose, n shoulders on the body, n grips 1 to 3 m away."""
    pose = np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-math.pi, math.pi)])
    ang = np.sort(rng.uniform(0.0, 2 * math.pi, n))
    corners = np.column_stack([0.2 * np.cos(ang), 0.15 * np.sin(ang)])
    c, s = math.cos(pose[2]), math.sin(pose[2])
    shoulders = pose[:2] + corners @ np.array([[c, s], [-s, c]])
    out = ang + pose[2] + rng.uniform(-0.4, 0.4, n)
    grips = shoulders + rng.uniform(1.0, 3.0, (n, 1)) * np.column_stack([np.cos(out),
                                                                        np.sin(out)])
    return pose, corners, grips


def _efforts(method, pose, corners, grips, mask, w, settings):
    n = len(corners)
    r, u, x, eff = (np.zeros((n, 2)) for _ in range(4))
    b = np.zeros(n)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    status = stance_distribution_cs(method, pose, c, s, corners, grips, mask, np.ones((n, 2)),
                                    settings, w[0], w[1], w[2], r, u, b, x, eff)
    return status, x, eff


@pytest.mark.parametrize("n", [3, 5, 8, 16])
def test_pinv_gives_the_wrench_for_n_booms(n):
    """x = H^dagger w through the grasp map is w exactly; J^T maps it to joint efforts whose
    wrench on the body (the plant's anchored_wrench) is w; x is the least-norm solution."""
    rng = np.random.default_rng(n)
    settings = distribution_settings()
    for _ in range(20):
        pose, corners, grips = _stance(rng, n)
        w = rng.normal(0.0, 5.0, 3)
        mask = np.ones(n, bool)
        if n > 3 and rng.random() < 0.5:
            mask[rng.integers(n)] = False          # a boom without a grip
        status, x, eff = _efforts(PINV, pose, corners, grips, mask, w, settings)
        assert status == 0
        h = grasp_map(pose, grips)
        np.testing.assert_allclose(h @ x.ravel(), w, rtol=0, atol=1e-9 * (1 + abs(w).max()))
        assert (x[~mask] == 0).all() and (eff[~mask] == 0).all()
        c, s = math.cos(pose[2]), math.sin(pose[2])
        got = anchored_wrench(pose, c, s, corners, grips, mask, eff)
        np.testing.assert_allclose(got, w, rtol=0, atol=1e-9 * (1 + abs(w).max()))
        # least norm: H x = w with x orthogonal to the null space of the anchored H
        hm = grasp_map(pose, grips[mask])
        ref = np.linalg.pinv(hm) @ w
        np.testing.assert_allclose(x[mask].ravel(), ref, rtol=0, atol=1e-9 * (1 + abs(w).max()))
        # virtual work: a body twist V moves the anchored shoulders; with the joint rates q'
        # that keep the tips still, tau . q' = w . V
        v = rng.normal(0.0, 0.3, 3)
        power = 0.0
        for i in np.flatnonzero(mask):
            sh = pose[:2] + np.array([[c, -s], [s, c]]) @ corners[i]
            d = grips[i] - sh
            bl = np.hypot(*d)
            uvec = d / bl
            sv = v[:2] + v[2] * np.array([-(sh[1] - pose[1]), sh[0] - pose[0]])
            bd = -(uvec @ sv)
            thd = -(uvec[0] * sv[1] - uvec[1] * sv[0]) / bl - v[2]
            power += eff[i, 0] * bd + eff[i, 1] * thd
        assert power == pytest.approx(w @ v, abs=1e-9 * (1 + abs(w).max()))


@pytest.mark.parametrize("n", [5, 8])
@pytest.mark.parametrize("method", [PRETENSION, QP])
def test_internal_forces_for_n_booms(n, method):
    """pretension and qp beyond four booms: the exact wrench, every boom at or above the floor
    (pretension) when it succeeds."""
    rng = np.random.default_rng(10 * n + method)
    floor = 1.0
    settings = distribution_settings(floor, grip=False)
    solved = 0
    for _ in range(20):
        pose, corners, grips = _stance(rng, n)
        w = rng.normal(0.0, 2.0, 3)
        status, x, eff = _efforts(method, pose, corners, grips, np.ones(n, bool), w, settings)
        assert status in (0, INFEASIBLE, NUMERICAL)
        h = grasp_map(pose, grips)
        np.testing.assert_allclose(h @ x.ravel(), w, rtol=0, atol=1e-7 * (1 + abs(w).max()))
        if status == 0:
            solved += 1
            c, s = math.cos(pose[2]), math.sin(pose[2])
            u = np.empty((n, 2))
            for i in range(n):
                sh = pose[:2] + np.array([[c, -s], [s, c]]) @ corners[i]
                u[i] = (grips[i] - sh) / np.hypot(*(grips[i] - sh))
            tension = np.sum(u * x, axis=1)
            if method == PRETENSION:
                assert tension.min() >= floor - 1e-7
    assert solved >= 10


def test_tension_closure_three_booms_never():
    """Three tension wrenches have no internal tension: no closure, margin 0 (the metrics'
    closed form for three booms)."""
    rng = np.random.default_rng(3)
    for _ in range(10):
        pose, corners, grips = _stance(rng, 3)
        assert tension_closure_margins(pose[None], corners, grips)[0] == 0.0


def test_min_norm_distribution_any_n():
    rng = np.random.default_rng(0)
    for n in (3, 7, 12):
        r = rng.normal(0, 2, (n, 2))
        out = np.zeros((n, 2))
        w = rng.normal(0, 3, 3)
        min_norm_distribution(r, np.ones(n, bool), *w, out)
        np.testing.assert_allclose(grasp_map([0, 0, 0], r) @ out.ravel(), w, atol=1e-10)


@pytest.mark.parametrize("edit, field, words", [
    ({"robot.booms": [{"shoulder": [0.1, 0.0]}, {"shoulder": [-0.1, 0.0]}]}, "robot.booms",
     "at least 3"),
    ({"robot.booms": [{"shoulder": [0.1, 0.01 * k]} for k in range(17)]}, "robot.booms",
     "at most 16"),
    ({"robot.booms": [{"shoulder": [0.1, 0.0, 0.0]}] * 3}, "robot.booms[0].shoulder",
     "2 numbers, not 3"),
    ({"robot.booms": [{"shoulder": [0.1, 0.0], "direction": [1, 0]}] * 3},
     "robot.booms[0].direction", "unknown key"),
    ({"start.grasp": [3, 2, 0, 1]}, "start.grasp", "4 anchors for 3 booms"),
    ({"failure": {"boom": 3, "waypoint": 1}}, "failure.boom", "booms are 0 to 2"),
])
def test_bad_boom_counts_and_indices(edit, field, words):
    with pytest.raises(ScenarioError) as exc:
        load_scenario(DATA / "three_booms.toml", **edit)
    assert exc.value.field == field, str(exc.value)
    assert words in exc.value.reason and "\n" not in str(exc.value)


def test_waypoint_boom_past_the_last():
    from reachbot.scenario.loader import load_data, validate

    data = load_data(DATA / "three_booms.toml")
    data["waypoint"][1]["boom"] = 3
    with pytest.raises(ScenarioError) as exc:
        validate(data)
    assert exc.value.field == "waypoint[2].boom" and "0 to 2" in exc.value.reason


def test_default_four_corner_robot_unchanged():
    sc = load_scenario("hallway")
    assert sc.n_booms == 4 and sc.robot.booms is None
    np.testing.assert_array_equal(sc.robot.shoulders(), CORNERS)
    assert L.columns() == L.COLUMNS and L.int_types() == L.INT_TYPES
    assert L.piecewise_constant() == L.PIECEWISE_CONSTANT and L.n_columns() == L.N_COLUMNS


def test_campaign_row_of_n_booms(many):
    from reachbot.campaign.rows import result_row

    result, n = many
    row = result_row(result)
    # the tip's distance from its active intermediate target (0.1 m apart), jumps included
    assert row["ok"] and 0.0 < row["ee.track_max"] < result.scenario.planner.step + 0.02


def test_grasp_failure_of_the_last_of_six_booms():
    """Boom 5 of six lets go during the first body waypoint; the five others carry the body,
    boom 5 grips its anchor again and the traversal goes on."""
    res = reachbot.simulate(DATA / "six_booms.toml",
                            **{"failure": {"boom": 5, "waypoint": 1, "delay": 2.0}})
    g = res.metrics["safety"]["grips"]
    assert g["failure_fired"] and g["release_boom"] == 5 and g["release_cause"] == "forced"
    assert g["regrasp_time"] is not None and g["regrasp_time"] > g["release_time"] == 2.0
    assert res.ok, res.message
    assert res.data["released"].max() == 5 and res.data["attached5"].min() == 0.0
