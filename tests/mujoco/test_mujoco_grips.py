"""Grips that let go on the MuJoCo plant, the force distributions and any planar boom count.

The MuJoCo plant takes its decisions from the same state machine and slip test as our plant and
acts on MuJoCo: a grip that lets go switches its ``connect`` equality off, so the end-effector
body moves with its boom. Checked here:

- agreement with our plant (an independent engine) on a forced failure with detection and
  re-grasp, a grip released on its cone limit, the ``qp`` and ``pretension`` distributions and a
  six-boom robot, planar and 3D (a grip released on its cone in 3D too): the same grip events on
  the same steps, every target reached on the same step, the bodies within a few nanometres
  (the tolerances sit about 10 times above the values measured, given beside each);
- the physics of a release in MuJoCo itself: once the equality is off the end-effector's
  momentum changes by the boom's force alone (``m_e dv = F dt``, with ``F = J^{-T} tau`` of the
  applied efforts), while the grip held it the same balance misses by the grip's force; and no
  constraint force reaches the freed boom's joints.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest
from mj_helpers import DATA, module_short

import reachbot
from reachbot.model.grasp import boom_tip_force
from reachbot.api import simulate_mujoco
from reachbot.mujoco.plant import J_B_D, J_B_Q, J_TH_D, J_TH_Q, MujocoLoop
from reachbot.mujoco.validate import compare
from reachbot.simulation import layout as L

SHORT = DATA / "short.toml"
COUPLED = {"sim.end_effector_stage": "coupled"}
#: Boom 0 lets go 0.5 s into the first body waypoint; detected 0.05 s later, re-gripped at its end.
FAIL = {"failure": {"boom": 0, "waypoint": 1, "delay": 0.5}}
#: Grips of 5 N adhesion and mu = 0.5: one slips when boom 3 grips its new anchor (see
#: tests/simulation/test_grips.py) and grips again.
WEAK = {"robot.gripper.adhesion": 5.0, "robot.gripper.mu": 0.5, "sim.grip_release": True}


def both(scenario, **overrides):
    sc = reachbot.load_scenario(scenario, **overrides) if not hasattr(scenario, "sim") else \
        scenario.with_overrides(**overrides)
    return compare(reachbot.simulate(sc), simulate_mujoco(sc))


def assert_same_decisions(v):
    a, b = v.analytic.run, v.mujoco.run
    assert a.status == b.status and a.steps == b.steps
    assert a.grips == b.grips
    np.testing.assert_array_equal(a.reached_step, b.reached_step)
    assert a.distribution == b.distribution


# --- agreement with our plant ---------------------------------------------------------------------
@pytest.mark.parametrize("name, overrides, bound", [
    ("failure", {**COUPLED, **FAIL}, 3e-8),          # measured 2.8e-9 m (tips 3.5e-8 m)
    ("release", {**COUPLED, **WEAK}, 3e-8),          # measured 3.0e-9 m (tips 5.1e-8 m)
    ("qp", {**COUPLED, "controller.distribution": "qp"}, 3e-8),                  # 2.3e-9 m
    ("pretension", {**COUPLED, "controller.distribution": "pretension"}, 3e-8),  # 2.3e-9 m
])
def test_planar_runs_agree(name, overrides, bound):
    v = both(SHORT, **overrides)
    assert v.analytic.ok and v.mujoco.ok, (v.analytic.message, v.mujoco.message)
    assert_same_decisions(v)
    assert v.max_body_difference < bound and v.agree
    assert v.stages["all"]["tip_position"] < 10 * bound
    g = v.mujoco.run.grips
    if name == "failure":
        assert g["release_cause"] == "forced" and g["regrasp_step"] > g["release_step"] > 0
    if name == "release":
        assert g["release_cause"] == "slip" and g["slips"] == 1 and g["regrasp_step"] > 0
    if name in ("failure", "release"):
        # the freed end-effector really moved off its anchor in MuJoCo (the body carried it)
        i = g["release_boom"]
        d = v.mujoco.data
        free = d[f"attached{i}"] == 0
        assert free.any()
        anchor = np.asarray(v.scenario.world.anchors)[v.scenario.start.grasp[i]]
        off = np.hypot(d[f"tip{i}_x"][free] - anchor[0], d[f"tip{i}_y"][free] - anchor[1])
        assert off.max() > 1e-4
        assert np.isnan(d[f"mj_constraint_drift{i}"][free]).all()


def test_six_booms_agree():
    v = both(DATA / "six_booms.toml", **COUPLED)
    assert v.analytic.ok and v.mujoco.ok
    assert_same_decisions(v)
    assert v.scenario.n_booms == 6 and "tip5_x" in v.mujoco.data
    assert v.max_body_difference < 3e-8 and v.agree      # measured 3.8e-9 m
    assert v.stages["all"]["tip_position"] < 3e-8        # measured 3.2e-9 m


#: A weak 3D gripper (2 N adhesion, mu = 1): boom 0 slips on the first step of the body move, the
#: robot goes on on three booms with the end-effector free, and when the loss is detected (50
#: steps later) the wrench shared among the other three makes a second grip slip: stance lost.
WEAK3 = {"sim.grip_release": True, "robot.gripper.mu": 1.0, "robot.gripper.adhesion": 2.0}


@pytest.mark.parametrize("overrides, bound", [
    (FAIL, 5e-8),                                  # measured 2.6e-9 m (tips 5.3e-9 m)
    # (slow: the only default test of the 3D MuJoCo loop with a settings-carrying distribution,
    # a compile of its own; the whole traversals with qp are in test_agreement3d, slow too)
    pytest.param({"controller.distribution": "qp"}, 5e-8,     # measured 2.6e-9 m (tips 1.0e-8 m)
                 marks=pytest.mark.slow),
    (WEAK3, 5e-8),                                 # measured 6.5e-11 m (tips 3.7e-9 m)
])
def test_3d_runs_agree(overrides, bound):
    v = both(module_short(), **overrides)
    assert_same_decisions(v)
    g = v.mujoco.run.grips
    if overrides is WEAK3:
        assert v.mujoco.run.status == L.STATUS_GRIP_LOST
        assert (g["release_step"], g["release_cause"], g["lost_cause"]) == (0, "slip", "slip")
        assert v.mujoco.run.steps >= 50        # the end-effector moved free until detected
    else:
        assert v.analytic.ok and v.mujoco.ok and v.agree
    assert v.max_body_difference < bound
    assert v.stages["all"]["tip_position"] < bound


# --- the physics of a release in MuJoCo -------------------------------------------------------------
def tip_velocity(loop, i):
    """World velocity of boom i's tip site from MuJoCo's own kinematics (on a copy of the data,
    so that the run is not touched)."""
    import mujoco

    d = copy.copy(loop.data)
    mujoco.mj_forward(loop.model, d)
    v = np.zeros(6)
    mujoco.mj_objectVelocity(loop.model, d, mujoco.mjtObj.mjOBJ_SITE,
                             int(loop.index.tip_site[i]), v, 0)
    return v[3:5].copy()


def boom_force(loop, i, q):
    """Force of boom i on its end-effector, ``C_w`` (N): ``J^{-T} tau`` of the last applied
    efforts at the joint values ``q`` (MuJoCo's ``qpos``)."""
    _, jix = loop.addresses
    a = q[loop.index.body_qpos[2]] + q[jix[i, J_TH_Q]]
    f, tau = loop.kernel.efforts[1, i]
    return np.array(boom_tip_force(np.cos(a), np.sin(a), q[jix[i, J_B_Q]], f, tau))


def test_a_released_end_effector_moves_under_its_boom_force_alone():
    sc = reachbot.load_scenario(SHORT, **{**COUPLED, **FAIL})
    loop = MujocoLoop(sc)
    i = sc.failure.boom
    release = int(np.ceil(sc.failure.delay / sc.sim.dt - 1e-9))
    loop.advance(release - 20)
    m_e = sc.robot.end_effector_mass
    dt = sc.sim.dt
    _, jix = loop.addresses
    held, free = [], []
    for _ in range(60):
        attached = bool(loop.attached[i])
        v0, q0 = tip_velocity(loop, i), loop.data.qpos.copy()
        assert loop.advance(1) == L.STATUS_RUNNING
        if attached != bool(loop.attached[i]):
            continue                  # the step on which it lets go
        v1 = tip_velocity(loop, i)
        # the efforts of the step, held; the boom turns a little over it
        f = 0.5 * (boom_force(loop, i, q0) + boom_force(loop, i, loop.data.qpos))
        miss = np.linalg.norm(m_e * (v1 - v0) / dt - f)
        (held if attached else free).append((miss, np.linalg.norm(f)))
        if not attached:
            # no constraint reaches the freed boom's joints (its equality is off)
            qfrc = loop.data.qfrc_constraint
            assert abs(qfrc[jix[i, J_TH_D]]) + abs(qfrc[jix[i, J_B_D]]) < 1e-12
    assert len(held) > 10 and len(free) > 30
    assert loop.istate[L.S_FREE] == i and not loop.attached[i]
    # gripped, the balance misses by the grip's force (the tip is held still, so by all of the
    # boom's force: measured 1.0 of it)
    assert min(m for m, _ in held) > 0.1 * max(f for _, f in held)
    # free, it holds to the boom's own mass (1e-6 kg against 1 kg) and the step's curvature:
    # measured 1.1e-7 of the force
    worst = max(m / f for m, f in free)
    assert worst < 1e-5, worst


def test_validate_says_what_it_compared(tmp_path):
    """``reachbot validate`` of a failure run: ``validation.json`` and the report name the
    failure, the distribution and the boom count, and both runs' grip events, which agree."""
    import json

    from reachbot.mujoco.validate import validate

    sc = reachbot.load_scenario(SHORT, **FAIL)
    v = validate(sc, tmp_path / "val")
    assert v.agree
    report = json.loads((tmp_path / "val" / "validation.json").read_text())
    c = report["compared"]
    assert c["failure"] == FAIL["failure"] and c["booms"] == 4 and c["distribution"] == "pinv"
    assert c["grip_events"]["same"] and c["distribution_events"]["same"]
    g = c["grip_events"]["mujoco"]
    assert g["release_boom"] == 0 and g["release_step"] == 500 and g["regrasp_step"] > 500
    md = (tmp_path / "val" / "validation.md").read_text()
    assert "Compared: 4 booms" in md and "forced failure of boom 0" in md
    assert "let go (forced) at t = 0.5 s" in md and "on both plants" in md
    assert (tmp_path / "val" / "overlay.png").stat().st_size > 10_000
