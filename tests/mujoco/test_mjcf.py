"""The MJCF builder: the model loads, the keyframe closes every loop, actuators and masses match."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from mj_helpers import DATA, one_body_move, reachbot_cli

import reachbot
from reachbot.model.kinematics import body_corners, tip_position
from reachbot.mujoco.mjcf import build_mjcf, load_model, start_qpos


def rotated_start():
    """A start stance with a turned body (exercises the world-aligned slide axes)."""
    return one_body_move(body=(0.1, 2.0, 0.1), **{"start.body": [0.0, 2.0, 0.25]})


SCENARIOS = {"hallway": lambda: reachbot.load_scenario(),
             "short": lambda: reachbot.load_scenario(DATA / "short.toml"),
             "rotated": rotated_start,
             "three-booms": lambda: reachbot.load_scenario(DATA / "three_booms.toml"),
             "six-booms": lambda: reachbot.load_scenario(DATA / "six_booms.toml"),
             "eight-booms": lambda: reachbot.load_scenario(DATA / "eight_booms.toml")}


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_keyframe_closes_every_loop(name):
    sc = SCENARIOS[name]()
    m, d, ix = load_model(sc)
    anchors = np.asarray(sc.world.anchors, float)
    # qpos0 (what the viewer starts from) is the start stance, and so is the keyframe
    assert np.array_equal(m.qpos0, start_qpos(sc))
    assert np.array_equal(m.key_qpos[0], start_qpos(sc))
    assert d.qpos[ix.body_qpos] == pytest.approx(sc.start.body, abs=1e-15)
    for i, a in enumerate(sc.start.grasp):
        assert np.linalg.norm(d.site_xpos[ix.tip_site[i], :2] - anchors[a]) < 1e-9
        assert d.site_xpos[ix.tip_site[i], 2] == 0.0
        assert d.eq_active[ix.grip_eq[i, a]]
    n = sc.n_booms
    assert len(ix.tip_site) == n and ix.actuator.shape == (n, 2) and m.nu == 2 * n
    assert m.nv == 3 + 2 * n
    assert d.eq_active.sum() == n and d.nefc == 3 * n
    # at rest with zero efforts nothing accelerates, and nothing moves over 200 steps
    assert np.abs(d.qacc).max() < 1e-9
    q0 = d.qpos.copy()
    mujoco.mj_step(m, d, nstep=200)
    assert np.abs(d.qpos - q0).max() < 1e-12
    assert np.abs(d.qvel).max() < 1e-9


@pytest.mark.parametrize("name", ["rotated", "six-booms"])
def test_joint_coordinates_are_ours(name):
    # qpos of the body and boom joints are (x, y, phi) and (theta_i, b_i): the sites sit where our
    # kinematics puts the tips, for an arbitrary configuration
    sc = SCENARIOS[name]()
    m, d, ix = load_model(sc)
    rng = np.random.default_rng(1)
    corners = sc.robot.shoulders()
    n = len(corners)
    if name == "rotated":
        assert np.array_equal(corners, body_corners(*sc.robot.body_size))
    for _ in range(5):
        d.qpos[ix.body_qpos] = [rng.uniform(-2, 2), rng.uniform(0, 4), rng.uniform(-3, 3)]
        d.qpos[ix.joint_qpos[:, 1]] = rng.uniform(-3, 3, n)
        d.qpos[ix.joint_qpos[:, 0]] = rng.uniform(0.5, 4, n)
        mujoco.mj_kinematics(m, d)
        x, y, phi = d.qpos[ix.body_qpos]
        for i in range(n):
            tip = tip_position(x, y, phi, corners[i, 0], corners[i, 1], d.qpos[ix.joint_qpos[i, 0]],
                               d.qpos[ix.joint_qpos[i, 1]])
            assert d.site_xpos[ix.tip_site[i], :2] == pytest.approx(tip, abs=1e-12)
            c, s = math.cos(phi), math.sin(phi)
            shoulder = (x + c * corners[i, 0] - s * corners[i, 1], y + s * corners[i, 0] + c * corners[i, 1])
            assert d.site_xpos[ix.shoulder_site[i], :2] == pytest.approx(shoulder, abs=1e-12)


def test_masses_limits_and_options():
    sc = reachbot.load_scenario(DATA / "short.toml", **{"sim.mass_scale": 1.5})
    m, _, ix = load_model(sc, boom_mass=2e-3)
    body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "body")
    assert m.body_mass[body] == pytest.approx(45.0)
    assert m.body_inertia[body, 2] == pytest.approx(1.5 * sc.robot.inertia)
    for i in range(4):
        ee = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"ee{i}")
        boom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"boom{i}")
        assert m.body_mass[ee] == sc.robot.end_effector_mass
        assert m.body_mass[boom] == 2e-3
        f, t = ix.actuator[i]
        assert m.actuator_ctrlrange[f].tolist() == [-sc.robot.prismatic_force_limit, sc.robot.prismatic_force_limit]
        assert m.actuator_ctrlrange[t].tolist() == [-sc.robot.revolute_torque_limit, sc.robot.revolute_torque_limit]
        assert m.actuator_trnid[f, 0] == mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"b{i}")
        assert m.actuator_trnid[t, 0] == mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"theta{i}")
        assert m.actuator_gear[f, 0] == 1.0 and m.actuator_gear[t, 0] == 1.0
    assert m.opt.timestep == sc.sim.dt
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert np.all(m.opt.gravity == 0.0)
    assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    assert np.all(m.geom_contype == 0) and np.all(m.geom_conaffinity == 0)
    # one connect per (boom, anchor), site-based, plus the three body holds
    n = len(sc.world.anchors)
    assert m.neq == 4 * n + 3
    assert np.all(m.eq_type[ix.grip_eq.ravel()] == mujoco.mjtEq.mjEQ_CONNECT)
    assert np.all(m.eq_objtype[ix.grip_eq.ravel()] == mujoco.mjtObj.mjOBJ_SITE)
    with pytest.raises(ValueError):
        build_mjcf(sc, boom_mass=0.0)


def test_actuator_signs_follow_our_convention():
    # a free boom under +f extends, under +tau turns counter-clockwise relative to the body
    sc = reachbot.load_scenario(DATA / "short.toml")
    m, d, ix = load_model(sc)
    d.eq_active[ix.grip_eq[3, sc.start.grasp[3]]] = False
    b0, th0 = d.qpos[ix.joint_qpos[3, 0]], d.qpos[ix.joint_qpos[3, 1]]
    d.ctrl[ix.actuator[3, 0]] = 1.0
    d.ctrl[ix.actuator[3, 1]] = 0.5
    mujoco.mj_step(m, d, nstep=50)
    assert d.qpos[ix.joint_qpos[3, 0]] > b0 + 1e-4
    assert d.qpos[ix.joint_qpos[3, 1]] > th0 + 1e-4


def test_hold_equalities_lock_the_body():
    sc = reachbot.load_scenario(DATA / "short.toml")
    m, d, ix = load_model(sc)
    target = np.array([0.01, 2.02, 0.03])
    d.eq_active[ix.grip_eq.ravel()] = False
    for j in range(3):
        a = ix.body_qpos[j]
        m.eq_data[ix.hold_eq[j], 0] = target[j] - m.qpos0[a]
        d.eq_active[ix.hold_eq[j]] = True
    mujoco.mj_step(m, d, nstep=500)
    assert d.qpos[ix.body_qpos] == pytest.approx(target, abs=1e-6)


def test_export_command_writes_a_model_mujoco_loads(tmp_path):

    out = tmp_path / "robot.xml"
    proc = reachbot_cli("export-mjcf", DATA / "short.toml", "-o", out)
    assert proc.returncode == 0, proc.stderr
    assert "python -m mujoco.viewer" in proc.stderr
    m = mujoco.MjModel.from_xml_path(str(out))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    assert m.nu == 8 and m.nv == 11
    anchors = np.asarray(reachbot.load_scenario(DATA / "short.toml").world.anchors)
    sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "tip0")
    assert np.linalg.norm(d.site_xpos[sid, :2] - anchors[3]) < 1e-9   # from qpos0 directly
    # to standard output when no file is given
    proc = reachbot_cli("export-mjcf", DATA / "short.toml")
    assert proc.returncode == 0 and proc.stdout.startswith("<mujoco")


@pytest.mark.parametrize("name", ["hallway", "six-booms", "module"])
def test_one_index_maps_efforts_to_their_joints_in_both_dimensions(name):
    """One :class:`MjIndex` for both dimensions: ``ctrl[index.actuator] = efforts`` puts each
    effort column on the joint whose addresses ``joint_qpos, joint_dof`` name (planar ``(b,
    theta)``, 3D ``(alpha, beta, b)``), and ``start_qpos`` is read back at those addresses."""
    from reachbot.mujoco.mjcf import MjIndex, start_joints

    sc = reachbot.load_scenario(name) if name == "module" else SCENARIOS[name]()
    m, d, ix = load_model(sc)
    assert isinstance(ix, MjIndex) and ix.dimension == sc.dimension
    k = 2 if sc.dimension == 2 else 3
    assert ix.joint_qpos.shape == ix.joint_dof.shape == ix.actuator.shape == (sc.n_booms, k)
    assert len(ix.body_qpos) == (3 if k == 2 else 7) and len(ix.body_dof) == (3 if k == 2 else 6)
    assert len(ix.hold_eq) == (3 if k == 2 else 0)
    for i in range(sc.n_booms):
        for j in range(k):
            joint = m.actuator_trnid[ix.actuator[i, j], 0]
            assert m.jnt_qposadr[joint] == ix.joint_qpos[i, j]
            assert m.jnt_dofadr[joint] == ix.joint_dof[i, j]
    np.testing.assert_array_equal(d.qpos[ix.joint_qpos], start_joints(sc))
    rng = np.random.default_rng(4)
    efforts = rng.uniform(-1.0, 1.0, (sc.n_booms, k))
    d.ctrl[ix.actuator] = efforts
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(d.qfrc_actuator[ix.joint_dof], efforts, atol=1e-15)
