"""MuJoCo as the plant: a complete result, the grips switched with the attach state, both loops."""

from __future__ import annotations

import json

import numpy as np
import pytest
from mj_helpers import DATA, one_body_move

import reachbot
from reachbot.api import SimulationResult, simulate_mujoco
from reachbot.mujoco.plant import MujocoLoop
from reachbot.planning.waypoints import BODY, END_EFFECTOR
from reachbot.simulation import layout as L


@pytest.fixture(scope="module")
def coupled_run():
    return simulate_mujoco(DATA / "short.toml", **{"sim.end_effector_stage": "coupled"})


def test_run_is_a_complete_simulation_result(coupled_run, tmp_path):
    res = coupled_run
    assert isinstance(res, SimulationResult)
    assert res.ok and res.message is None
    assert res.metrics["status"] == "done" and res.metrics["plant"] == "mujoco"
    assert all(w["reached"] for w in res.metrics["waypoints"])
    n = len(res.data["t"])
    assert n == res.run.log.shape[0] > 100
    for name in L.COLUMNS:
        assert len(res.data[name]) == n, name
        # NaN by design: no tip target in a body stage, no grip margin without a grip;
        # infinite factor of safety for an unloaded boom
        if name not in ("ee_ref_x", "ee_ref_y") and not name.startswith(("grip_margin", "fos")):
            assert np.all(np.isfinite(res.data[name])), name
    assert set(np.unique(res.data["stage"])) == {BODY, END_EFFECTOR}
    mj = res.metrics["mujoco"]
    assert mj["end_effector_stage"] == "coupled"
    assert 0.0 < mj["max_constraint_drift"] < 2e-5
    drift = res.data["mj_constraint_drift"]
    assert np.nanmax(drift) == pytest.approx(mj["max_constraint_drift"])
    # attached booms have a drift, the moving one none
    moving = res.data["stage"] == END_EFFECTOR
    assert np.all(np.isnan(res.data["mj_constraint_drift3"][moving]))
    assert np.all(np.isfinite(res.data["mj_constraint_drift0"]))
    # the run folder is the same as for our plant, plus the drift columns
    out = res.save(tmp_path / "run", figures=True)
    import pyarrow.parquet as pq

    table = pq.read_table(out / "trajectory.parquet")
    assert set(L.COLUMNS) <= set(table.column_names)
    assert "mj_constraint_drift" in table.column_names
    meta = json.loads((out / "metrics.json").read_text())
    assert meta["plant"] == "mujoco" and meta["versions"]["mujoco"]
    assert {"overview.png", "body_error.png", "ee_error.png"} <= {p.name for p in out.iterdir()}


@pytest.mark.parametrize("mode", ["coupled", "frozen"])
def test_grips_follow_the_attach_state(mode):
    sc = reachbot.load_scenario(DATA / "short.toml", **{"sim.end_effector_stage": mode})
    loop = MujocoLoop(sc)
    ix, d, m = loop.index, loop.data, loop.model
    seen = set()
    while loop.advance(250) == L.STATUS_RUNNING:
        k = loop.istate[L.S_TARGET]
        stage, moving = loop.plan.kind[k], loop.plan.boom[k]
        active = {(i, j) for i in range(4) for j in range(ix.grip_eq.shape[1])
                  if d.eq_active[ix.grip_eq[i, j]]}
        held = {(i, int(loop.held[i])) for i in range(4) if loop.attached[i]}
        assert active == held
        if stage == END_EFFECTOR:
            assert not loop.attached[moving] and len(active) == 3
        else:
            assert loop.attached.all() and len(active) == 4
        hold = bool(d.eq_active[ix.hold_eq].all())
        assert hold == (mode == "frozen" and stage == END_EFFECTOR)
        assert not d.eq_active[ix.hold_eq].any() or hold
        for i, j in held:  # each grip site is where the gripper closed
            assert m.site_pos[ix.grip_site[i, j], :2] == pytest.approx(loop.grips[i], abs=0)
        seen.add(stage)
    assert loop.istate[L.S_STATUS] == L.STATUS_DONE and seen == {BODY, END_EFFECTOR}
    final = loop.plan.waypoints[-1].grasp
    assert tuple(loop.held) == final
    # the new grip is within the planner's tolerance of its anchor
    anchor = np.asarray(sc.world.anchors)[final[3]]
    assert np.linalg.norm(loop.grips[3] - anchor) <= sc.planner.position_tolerance


def test_frozen_mode_holds_the_body():
    res = simulate_mujoco(DATA / "short.toml", **{"sim.end_effector_stage": "frozen"})
    ee = res.data["stage"] == END_EFFECTOR
    x = res.data["body_x"][ee]
    assert np.ptp(x) < 1e-6 and np.ptp(res.data["body_y"][ee]) < 1e-6
    assert np.abs(res.data["body_vx"][ee]).max() < 1e-6


def test_the_loop_steps_mujoco_as_its_python_bindings_do():
    """The compiled loop's plant step calls MuJoCo's C mj_step through its address: one step of
    it must leave the data exactly as the bindings' own mujoco.mj_step does."""
    import mujoco
    from numba import njit

    from reachbot.mujoco.plant import call_mj_step, mj_step_address

    @njit
    def step(fn, m, d):
        call_mj_step(fn, m, d)

    sc = one_body_move(**{"sim.max_time": 1.5})
    a = MujocoLoop(sc)
    b = MujocoLoop(sc)
    rng = np.random.default_rng(3)
    for _ in range(5):
        ctrl = rng.normal(0.0, 2.0, a.data.ctrl.shape)
        a.data.ctrl[:] = ctrl
        b.data.ctrl[:] = ctrl
        step(mj_step_address(), a.model._address, a.data._address)
        mujoco.mj_step(b.model, b.data)
        np.testing.assert_array_equal(a.data.qpos, b.data.qpos)
        np.testing.assert_array_equal(a.data.qvel, b.data.qvel)
    assert np.abs(a.data.qpos - a.model.qpos0).max() > 0.0     # it moved


def test_same_noise_and_same_failure_as_our_plant():
    sc = one_body_move(**{"sim.max_time": 2.0, "sim.noise_std": 0.05, "sim.seed": 11})
    ours = reachbot.simulate(sc)
    theirs = simulate_mujoco(sc)
    assert not ours.ok and not theirs.ok
    assert theirs.message == ours.message and "did not reach" in theirs.message
    for i in range(4):
        # applied = clip(command) + noise: the same noise sample on every row
        na = ours.data[f"force{i}"] - np.clip(ours.data[f"force_cmd{i}"], -5, 5)
        nb = theirs.data[f"force{i}"] - np.clip(theirs.data[f"force_cmd{i}"], -5, 5)
        np.testing.assert_allclose(na, nb, atol=1e-9)
        assert np.std(na) > 0.01


def test_visual_booms_change_nothing():
    sc = one_body_move(**{"sim.max_time": 3.0})
    a = MujocoLoop(sc)                       # the simulator's model: no boom tendons
    b = MujocoLoop(sc, visual_booms=True)    # the exported model draws them
    assert a.model.ntendon == 0 and b.model.ntendon == 4
    a.advance(10**9)
    b.advance(10**9)
    np.testing.assert_array_equal(a.finish().log, b.finish().log)
