"""The 3D MJCF builder: structure, masses, the start stance, our joint coordinates and velocity
conventions, the visual-only terrain, and the export command."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from mj_helpers import reachbot_cli

import reachbot
from reachbot.model.spatial import (
    boom_triad, quat_to_matrix, shoulder_axes, shoulder_world, tip_from_joints,
)
from reachbot.mujoco.mjcf import EE_INERTIA, MjIndex, build_mjcf, load_model, start_qpos
from reachbot.mujoco.mjcf3d import used_grips
from reachbot.mujoco.plant3d import _mj_tip, _read_state
from reachbot.simulation.model import robot_arrays

#: A full (non-diagonal) inertia tensor, kg m^2, body frame.
FULL_INERTIA = [[0.2, 0.01, -0.02], [0.01, 0.325, 0.015], [-0.02, 0.015, 0.3]]


@pytest.fixture(scope="module")
def module():
    return reachbot.load_scenario("module")


def test_structure_joints_equalities_and_masses(module):
    sc = module.with_overrides(**{"robot.body_inertia": FULL_INERTIA, "sim.mass_scale": 1.5,
                                  "sim.inertia_scale": 2.0})
    m, d, ix = load_model(sc, boom_mass=2e-3)        # the planar entry point dispatches
    assert isinstance(ix, MjIndex)
    n = sc.n_booms
    assert (m.nq, m.nv, m.nu) == (7 + 3 * n, 6 + 3 * n, 3 * n)
    J = mujoco.mjtJoint
    assert m.jnt_type[0] == J.mjJNT_FREE and m.jnt_bodyid[0] == 1
    for i in range(n):
        az, el, b = (mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"{p}{i}")
                     for p in ("az", "el", "b"))
        assert [m.jnt_type[k] for k in (az, el, b)] == [J.mjJNT_HINGE, J.mjJNT_HINGE, J.mjJNT_SLIDE]
        assert m.jnt_axis[az].tolist() == [0, 0, 1] and m.jnt_axis[el].tolist() == [0, -1, 0]
        assert m.jnt_axis[b].tolist() == [1, 0, 0]
        # a chain boom{i} -> elev{i} -> ee{i} on the body
        boom, elev, ee = (m.jnt_bodyid[k] for k in (az, el, b))
        assert m.body_parentid[boom] == 1 and m.body_parentid[elev] == boom
        assert m.body_parentid[ee] == elev
        assert m.body_mass[boom] == m.body_mass[elev] == 2e-3
        assert m.body_mass[ee] == sc.robot.end_effector_mass
        assert np.allclose(m.body_inertia[ee], EE_INERTIA[3])
        # motors with gear 1 on (az, el, b), limits the boom's efforts
        for j, k in enumerate((az, el, b)):
            a = ix.actuator[i, j]
            assert m.actuator_trnid[a, 0] == k and m.actuator_gear[a, 0] == 1.0
            lim = sc.robot.booms[i].effort[j]
            assert m.actuator_ctrlrange[a].tolist() == [-lim, lim]
    # the true plant's mass and full inertia tensor (MuJoCo keeps it diagonalised)
    assert m.body_mass[1] == pytest.approx(45.0)
    Q = np.empty(9)
    mujoco.mju_quat2Mat(Q, m.body_iquat[1])
    Q = Q.reshape(3, 3)
    np.testing.assert_allclose(Q @ np.diag(m.body_inertia[1]) @ Q.T,
                               2.0 * np.array(FULL_INERTIA), atol=1e-12)
    assert np.all(m.body_ipos[1] == 0.0)             # the body frame is the centre of mass
    # one site-based connect per anchoring the traversal uses, active in the start grasp
    pairs = used_grips(sc)
    assert m.neq == len(pairs) and len(pairs) > n
    for i, j in pairs:
        e = ix.grip_eq[i, j]
        assert mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_EQUALITY, e) == f"grip{i}_{j}"
        assert m.eq_type[e] == mujoco.mjtEq.mjEQ_CONNECT
        assert m.eq_objtype[e] == mujoco.mjtObj.mjOBJ_SITE
        assert bool(m.eq_active0[e]) == (sc.start.grasp[i] == j)
    assert (ix.grip_eq >= 0).sum() == len(pairs)
    assert m.opt.timestep == sc.sim.dt
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    assert np.all(m.opt.gravity == 0.0)
    with pytest.raises(ValueError):
        build_mjcf(sc, boom_mass=0.0)


def test_gravity_is_the_worlds():
    sc = reachbot.load_scenario("lava-tube")
    m, _, _ = load_model(sc)
    assert m.opt.gravity.tolist() == sc.world.gravity == [0.0, 0.0, -3.71]


def test_start_keyframe_closes_every_loop(module):
    sc = module.with_overrides(**{"start.attitude": [0.9950042, 0.0, 0.0, 0.0998334]})
    m, d, ix = load_model(sc)
    q0 = start_qpos(sc)
    assert np.array_equal(m.qpos0, q0) and np.array_equal(m.key_qpos[0], q0)
    anchors = np.asarray(sc.world.anchors)
    for i, a in enumerate(sc.start.grasp):
        assert np.linalg.norm(d.site_xpos[ix.tip_site[i]] - anchors[a]) < 1e-9
        assert d.eq_active[ix.grip_eq[i, a]]
    assert d.eq_active.sum() == sc.n_booms and d.nefc == 3 * sc.n_booms
    # zero gravity and efforts: at rest nothing accelerates or moves
    assert np.abs(d.qacc).max() < 1e-9
    qpos = d.qpos.copy()
    mujoco.mj_step(m, d, nstep=200)
    assert np.abs(d.qpos - qpos).max() < 1e-12 and np.abs(d.qvel).max() < 1e-9


def test_joint_coordinates_and_velocities_are_ours(module):
    # qpos: (p, q) and (alpha, beta, b) per boom; qvel: (v, omega in the body frame) and the
    # joint rates. The tip sites sit, and move, where our kinematics puts them.
    sc = module
    m, d, ix = load_model(sc)
    r = robot_arrays(sc.robot)
    rng = np.random.default_rng(3)
    R, W, c = np.empty((3, 3)), np.empty((3, 3)), np.empty(3)
    z = np.zeros(19)
    for _ in range(5):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        d.qpos[:7] = [*rng.uniform(-1, 1, 3), *q]
        d.qpos[ix.joint_qpos[:, 0]] = rng.uniform(-1.5, 1.5, sc.n_booms)
        d.qpos[ix.joint_qpos[:, 1]] = rng.uniform(-1.2, 1.2, sc.n_booms)
        d.qpos[ix.joint_qpos[:, 2]] = rng.uniform(0.3, 3.0, sc.n_booms)
        d.qvel[:] = rng.normal(size=m.nv)
        mujoco.mj_forward(m, d)
        _read_state(d.qpos, d.qvel, np.array([ix.body_qpos[0], ix.body_dof[0]]), z, R)
        # the body's world angular velocity is R omega_r
        vel = np.empty(6)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, 1, vel, 0)
        np.testing.assert_allclose(z[10:13], vel[:3], atol=1e-12)
        np.testing.assert_allclose(z[7:10], vel[3:], atol=1e-12)
        quat_to_matrix(z[3:7], R)
        for i in range(sc.n_booms):
            a, be, b = d.qpos[ix.joint_qpos[i]]
            shoulder_world(z, R, r["shoulders"], i, c)
            shoulder_axes(R, r["axes"], i, W)
            tip = c + np.array(tip_from_joints(W, a, be, b))
            np.testing.assert_allclose(d.site_xpos[ix.tip_site[i]], tip, atol=1e-12)
            np.testing.assert_allclose(d.site_xpos[ix.shoulder_site[i]], c, atol=1e-12)
            # the plant's tip state from the joints (position and world velocity)
            got = np.array(_mj_tip(z, R, W, c, r["shoulders"], r["axes"], i, d.qpos, d.qvel,
                                   ix.joint_qpos, ix.joint_dof))
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, ix.tip_site[i], vel, 0)
            np.testing.assert_allclose(got[:3], tip, atol=1e-12)
            np.testing.assert_allclose(got[3:], vel[3:], atol=1e-11)


def test_motors_act_through_our_jacobian(module):
    # MuJoCo's tip Jacobian over (alpha, beta, b) is our J = W [b cos(beta) e_alpha, b e_beta, u],
    # and each motor's generalised force is its control: ctrl is our efforts array
    sc = module
    m, d, ix = load_model(sc)
    r = robot_arrays(sc.robot)
    R, W, tri, c = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3)), np.empty(3)
    quat_to_matrix(d.qpos[3:7], R)
    jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    for i in range(sc.n_booms):
        mujoco.mj_jacSite(m, d, jacp, jacr, ix.tip_site[i])
        shoulder_world(d.qpos, R, r["shoulders"], i, c)
        shoulder_axes(R, r["axes"], i, W)
        dv = d.site_xpos[ix.tip_site[i]] - c
        _, _, b, cb = boom_triad(W, *dv, tri)
        ours = np.column_stack([b * cb * tri[1], b * tri[2], tri[0]])
        np.testing.assert_allclose(jacp[:, ix.joint_dof[i]], ours, atol=1e-12)
    ctrl = np.random.default_rng(0).uniform(-1, 1, (sc.n_booms, 3))
    d.ctrl[ix.actuator.ravel()] = ctrl.ravel()
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(d.qfrc_actuator[ix.joint_dof.ravel()], ctrl.ravel(), atol=1e-15)


def test_terrain_is_a_visual_only_mesh_in_place(module):
    m, d, ix = load_model(module)
    g = ix.terrain_geom
    assert g >= 0 and m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH
    assert m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0
    assert m.geom_bodyid[g] == 0                     # static, in the world body
    assert np.all(m.geom_contype == 0) and np.all(m.geom_conaffinity == 0)
    # MuJoCo re-centres the mesh and sets the geom pose to keep it where our terrain is
    surface = module.world.surface()
    mesh = m.geom_dataid[g]
    start, count = m.mesh_vertadr[mesh], m.mesh_vertnum[mesh]
    assert count == len(surface.vertices) and m.mesh_facenum[mesh] == len(surface.faces)
    v = m.mesh_vert[start:start + count].astype(float)
    world = v @ d.geom_xmat[g].reshape(3, 3).T + d.geom_xpos[g]
    assert np.abs(world - surface.vertices).max() < 1e-6    # single precision
    # it changes nothing in the dynamics: the same steps with and without it, bit for bit
    m2, d2, ix2 = load_model(module, terrain=False)
    assert ix2.terrain_geom == -1 and m2.nv == m.nv
    assert np.array_equal(m2.body_mass, m.body_mass)
    for mm, dd, ii in ((m, d, ix), (m2, d2, ix2)):
        dd.eq_active[ii.grip_eq[1, module.start.grasp[1]]] = 0
        dd.ctrl[ii.actuator[1]] = [0.5, -0.3, 1.0]
        mujoco.mj_step(mm, dd, nstep=100)
    assert np.array_equal(d.qpos, d2.qpos) and np.array_equal(d.qvel, d2.qvel)


def test_export_command_writes_a_3d_model(tmp_path, module):
    out = tmp_path / "robot.xml"
    proc = reachbot_cli("export-mjcf", "module", "-o", out)
    assert proc.returncode == 0, proc.stderr
    assert "18 degrees of freedom, 12 actuators" in proc.stderr
    m = mujoco.MjModel.from_xml_path(str(out))       # one self-contained file
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    ix = MjIndex.of(m)
    assert ix.terrain_geom >= 0
    anchors = np.asarray(module.world.anchors)
    for i, a in enumerate(module.start.grasp):
        assert np.linalg.norm(d.site_xpos[ix.tip_site[i]] - anchors[a]) < 1e-9   # from qpos0
