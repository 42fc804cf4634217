"""Spatial model (reachbot.model.spatial) against finite differences, the paper's literal SE(3)
matrices (reachbot.model.se3) and the identities of mechanics: boom Jacobians, efforts and tip
forces, virtual work, frame invariance, quaternions, Euler's equation and the free
end-effector's spherical dynamics.

Every expected value is computed here from an independent route (central differences, axis-angle
rotation matrices, the matrix logarithm, a Cartesian point mass, scipy's integrator), never
copied from the code under test.
"""

from __future__ import annotations

import inspect
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from reachbot.model import rotations as ROT
from reachbot.model import se3
from reachbot.model import spatial as S
from reachbot.simulation import kernel3d as K
from reachbot.simulation import layout3d as L
from reachbot.simulation.noise import seed_state

N_CASES = 200


# --- random robots, poses and stances ------------------------------------------------------------
def random_quat(rng) -> np.ndarray:
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def quat_mul(a, b) -> np.ndarray:
    """Hamilton product a (x) b, (w, x, y, z), written out here."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw])


def axis_angle_quat(axis, angle) -> np.ndarray:
    n = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * n])


def random_inertia(rng, scale=0.3) -> np.ndarray:
    """A full (non-diagonal) inertia tensor of a real body: principal moments obeying the
    triangle inequality, principal axes at a random rotation."""
    mom = np.sort(rng.uniform(0.5, 1.5, 3)) * scale
    mom[2] = min(mom[2], 0.95 * (mom[0] + mom[1]))
    Q = se3.quat_matrix(random_quat(rng))
    return Q @ np.diag(mom) @ Q.T


def random_robot(rng, n):
    """Shoulders inside a 0.3 x 0.2 x 0.2 m box, neutral directions roughly outward, random
    azimuth axes (through reachbot.model.spatial.shoulder_frame)."""
    half = np.array([0.15, 0.10, 0.10])
    shoulders, axes = [], []
    for _ in range(n):
        s = rng.uniform(-1, 1, 3) * half
        out = s / np.linalg.norm(s) + 0.3 * rng.normal(size=3)
        shoulders.append(s)
        axes.append(S.shoulder_frame(out, rng.normal(size=3)))
    return np.array(shoulders), np.array(axes)


def random_joints(rng) -> np.ndarray:
    return np.array([rng.uniform(-math.pi, math.pi), rng.uniform(-1.2, 1.2),
                     rng.uniform(0.5, 4.0)])


def random_stance(rng, shoulders, axes, p, R) -> np.ndarray:
    return np.array([se3.tip_position(p, R, s, A, random_joints(rng))
                     for s, A in zip(shoulders, axes)])


def compiled_triad(p, R, shoulders, axes, i, tip):
    """Joints, world triad (rows u, e_alpha, e_beta) and cos(beta) of boom i, compiled."""
    W, tri, c = np.empty((3, 3)), np.empty((3, 3)), np.empty(3)
    S.shoulder_world(p, R, shoulders, i, c)
    S.shoulder_axes(R, axes, i, W)
    a, be, b, cb = S.boom_triad(W, *(np.asarray(tip) - c), tri)
    return (a, be, b), tri, cb, W, c


# --- boom Jacobian ----------------------------------------------------------------------------
def test_se3_boom_jacobian_matches_central_differences_of_the_tip():
    rng = np.random.default_rng(1)
    h = 1e-6
    for _ in range(N_CASES):
        p, R = rng.normal(size=3), se3.quat_matrix(random_quat(rng))
        s, A = rng.normal(size=3) * 0.2, S.shoulder_frame(rng.normal(size=3), rng.normal(size=3))
        q = random_joints(rng)
        J = se3.boom_jacobian(R, A, q)
        fd = np.column_stack([(se3.tip_position(p, R, s, A, q + h * e)
                               - se3.tip_position(p, R, s, A, q - h * e)) / (2 * h)
                              for e in np.eye(3)])
        np.testing.assert_allclose(J, fd, atol=1e-8 * q[2])
        # the boom's axis is the unit column along b; the angular columns are perpendicular to it
        np.testing.assert_allclose(np.linalg.norm(J[:, 2]), 1.0, rtol=1e-12)
        assert abs(J[:, 0] @ J[:, 2]) < 1e-12 and abs(J[:, 1] @ J[:, 2]) < 1e-12


def test_compiled_triad_columns_are_the_boom_jacobian():
    """boom_triad recovers the joints and its columns b cos(beta) e_alpha, b e_beta, u are the
    central differences of the tip (from the compiled forward map and from se3's)."""
    rng = np.random.default_rng(2)
    h = 1e-6
    for _ in range(N_CASES):
        p, R = rng.normal(size=3), se3.quat_matrix(random_quat(rng))
        shoulders, axes = random_robot(rng, 1)
        q = random_joints(rng)
        tip = se3.tip_position(p, R, shoulders[0], axes[0], q)
        joints, tri, cb, W, c = compiled_triad(p, R, shoulders, axes, 0, tip)
        np.testing.assert_allclose(W, R @ axes[0], atol=1e-15)
        np.testing.assert_allclose(c, p + R @ shoulders[0], atol=1e-14)
        dq = np.array(joints) - q
        dq[0] = math.remainder(dq[0], 2 * math.pi)
        np.testing.assert_allclose(dq, 0.0, atol=1e-12 * max(1.0, q[2]))
        assert cb == pytest.approx(math.cos(q[1]), abs=1e-13)
        b = joints[2]
        cols = np.column_stack([b * cb * tri[1], b * tri[2], tri[0]])

        def fwd(qq):
            return np.array(S.tip_from_joints(W, *qq))

        fd = np.column_stack([(fwd(q + h * e) - fwd(q - h * e)) / (2 * h) for e in np.eye(3)])
        np.testing.assert_allclose(cols, fd, atol=1e-8 * q[2])
        np.testing.assert_allclose(cols, se3.boom_jacobian(R, axes[0], q), atol=1e-12 * q[2])
        np.testing.assert_allclose(c + fwd(q), tip, atol=1e-12 * q[2])
        # an orthonormal right-handed triad: u x e_alpha = e_beta
        np.testing.assert_allclose(tri @ tri.T, np.eye(3), atol=1e-13)
        np.testing.assert_allclose(np.cross(tri[0], tri[1]), tri[2], atol=1e-13)


def test_tip_force_and_joint_efforts_are_inverse_maps():
    """F = J^{-T} tau and tau = J^T F, each the other's inverse, and the same J as se3's."""
    rng = np.random.default_rng(3)
    for _ in range(N_CASES):
        p, R = rng.normal(size=3), se3.quat_matrix(random_quat(rng))
        shoulders, axes = random_robot(rng, 1)
        q = random_joints(rng)
        tip = se3.tip_position(p, R, shoulders[0], axes[0], q)
        (_, _, b), tri, cb, _, c = compiled_triad(p, R, shoulders, axes, 0, tip)
        J = se3.boom_jacobian(R, axes[0], q)
        tau = rng.normal(size=3) * [2.5, 2.5, 5.0]
        F = np.array(S.tip_force(tri, b, cb, *tau))
        np.testing.assert_allclose(J.T @ F, tau, atol=1e-12 * np.abs(tau).max())
        np.testing.assert_allclose(S.joint_efforts(tri, b, cb, *F), tau,
                                   atol=1e-12 * np.abs(tau).max())
        f = rng.normal(size=3) * 10
        t2 = np.array(S.joint_efforts(tri, b, cb, *f))
        np.testing.assert_allclose(t2, J.T @ f, atol=1e-12 * np.abs(J.T @ f).max())
        np.testing.assert_allclose(S.tip_force(tri, b, cb, *t2), f, atol=1e-11 * 10)
        # joint rates invert the Jacobian as well
        dv = rng.normal(size=3)
        np.testing.assert_allclose(J @ np.array(S.joint_rates(tri, b, cb, *dv)), dv, atol=1e-11)


# --- virtual work -------------------------------------------------------------------------------
def moved_pose(p, R, v, w, h):
    """The pose after time h along the constant world twist (v, w)."""
    ang = np.linalg.norm(w) * h
    return p + h * v, (se3.rotation(w, ang) if ang != 0 else np.eye(3)) @ R


def test_virtual_work_of_anchored_booms():
    """tau . q' = w . V: the body twist V = (v, omega) (C_w), joint rates from the constraint that
    anchored tips do not move (compiled, and central differences of se3.joints_of along the
    twist), contact forces x_i, efforts tau_i = -J_i^T x_i and the wrench w = sum G_i x_i
    (compiled sum, se3's world grasp map, and the body-frame H of transition matrices)."""
    rng = np.random.default_rng(4)
    h = 1e-6
    for _ in range(N_CASES):
        n = int(rng.integers(3, 9))
        shoulders, axes = random_robot(rng, n)
        p, R = rng.normal(size=3), se3.quat_matrix(random_quat(rng))
        grips = random_stance(rng, shoulders, axes, p, R)
        v, w = rng.normal(size=3) * 0.3, rng.normal(size=3) * 0.5
        x = rng.normal(size=(n, 3)) * 10
        power_joints = 0.0
        wrench = np.zeros(6)
        p1, R1 = moved_pose(p, R, v, w, h)
        p0, R0 = moved_pose(p, R, v, w, -h)
        for i in range(n):
            (_, _, b), tri, cb, _, _ = compiled_triad(p, R, shoulders, axes, i, grips[i])
            r = grips[i] - p
            rates = np.array(S.joint_rates(tri, b, cb, *(-(v + np.cross(w, r)))))
            dq = (se3.joints_of(p1, R1, shoulders[i], axes[i], grips[i])
                  - se3.joints_of(p0, R0, shoulders[i], axes[i], grips[i]))
            dq[0] = math.remainder(dq[0], 2 * math.pi)
            np.testing.assert_allclose(rates, dq / (2 * h), atol=1e-7 * (1 + np.abs(rates).max()))
            tau = np.array(S.joint_efforts(tri, b, cb, *(-x[i])))
            power_joints += tau @ rates
            wrench += np.concatenate([x[i], np.cross(r, x[i])])
        np.testing.assert_allclose(se3.world_grasp_map(p, grips) @ x.ravel(), wrench, atol=1e-10)
        Hr = se3.grasp_map(R, p, grips)
        np.testing.assert_allclose(np.concatenate([R @ (Hr @ x.ravel())[:3],
                                                   R @ (Hr @ x.ravel())[3:]]), wrench, atol=1e-10)
        power_body = wrench @ np.concatenate([v, w])
        assert power_joints == pytest.approx(power_body, abs=1e-10 * (1 + abs(power_body)))
        # and in the body frame: H x . (R^T v, R^T omega)
        assert (Hr @ x.ravel()) @ np.concatenate([R.T @ v, R.T @ w]) == pytest.approx(
            power_body, abs=1e-10 * (1 + abs(power_body)))


# --- frame invariance ---------------------------------------------------------------------------
def kernel_params(rng, gravity, dt=1e-3, method=0, clip_on=True):
    prm = np.zeros(L.N_PARAMS)
    prm[L.P3_DT], prm[L.P3_INTEGRATOR], prm[L.P3_CLIP] = dt, method, 1.0 if clip_on else 0.0
    I, It = random_inertia(rng), random_inertia(rng, 0.4)
    prm[L.P3_MASS], prm[L.P3_MASS_TRUE], prm[L.P3_EE_MASS] = 30.0, 33.0, 1.0
    prm[L.P3_INERTIA:L.P3_INERTIA + 9] = I.ravel()
    prm[L.P3_INERTIA_TRUE:L.P3_INERTIA_TRUE + 9] = It.ravel()
    prm[L.P3_INERTIA_TRUE_INV:L.P3_INERTIA_TRUE_INV + 9] = np.linalg.inv(It).ravel()
    prm[L.P3_GRAVITY:L.P3_GRAVITY + 3] = gravity
    prm[L.P3_KP:L.P3_KP + 6] = rng.uniform(0.5, 10, 6)
    prm[L.P3_KD:L.P3_KD + 6] = rng.uniform(0.5, 10, 6)
    prm[L.P3_EE_KP:L.P3_EE_KP + 3] = rng.uniform(1, 50, 3)
    prm[L.P3_EE_KD:L.P3_EE_KD + 3] = rng.uniform(1, 30, 3)
    prm[L.P3_MAX_SPEED] = 10.0
    return prm


def random_world(rng, stage):
    """A random robot, stance, state, targets and gravity (a dict of the kernel's arrays)."""
    n = int(rng.integers(4, 7))
    shoulders, axes = random_robot(rng, n)
    p, q = rng.normal(size=3), random_quat(rng)
    grips = random_stance(rng, shoulders, axes, p, se3.quat_matrix(q))
    g = rng.normal(size=3)
    z = np.zeros(L.N_STATE)
    z[L.Y_P:L.Y_P + 3], z[L.Y_Q:L.Y_Q + 4] = p, q
    z[L.Y_V:L.Y_V + 3], z[L.Y_W:L.Y_W + 3] = rng.normal(size=3) * 0.1, rng.normal(size=3) * 0.2
    qd = q + 0.2 * rng.normal(size=4)
    ref = np.concatenate([p + rng.normal(size=3) * 0.2, qd / np.linalg.norm(qd)])
    attached = np.ones(n, dtype=np.bool_)
    moving, tip_ref = -1, np.zeros(3)
    if stage == K.END_EFFECTOR:
        moving = int(rng.integers(n))
        attached[moving] = False
        z[L.Y_TIP:L.Y_TIP + 3] = grips[moving] + rng.normal(size=3) * 0.2
        z[L.Y_TIPV:L.Y_TIPV + 3] = rng.normal(size=3) * 0.1
        tip_ref = grips[moving] + rng.normal(size=3) * 0.3
    return dict(n=n, shoulders=shoulders, axes=axes, grips=grips, g=g * 3.71 / np.linalg.norm(g),
                z=z, ref=ref, attached=attached, moving=moving, tip_ref=tip_ref,
                limits=np.tile([2.5, 2.5, 5.0], (n, 1)))


def moved_world(wd, Q, d):
    """The same world after the rigid motion x -> Q x + d (body-frame data unchanged)."""
    qQ = ROT.matrix_to_quat(Q)
    ref = np.concatenate([Q @ wd["ref"][:3] + d, quat_mul(qQ, wd["ref"][3:])])
    return {**wd, "z": moved_state(wd["z"], Q, d), "ref": ref, "grips": wd["grips"] @ Q.T + d,
            "g": Q @ wd["g"], "tip_ref": Q @ wd["tip_ref"] + d}


def moved_state(z, Q, d):
    """A plant state (or its increment's frame-dependent parts) under x -> Q x + d."""
    qQ = ROT.matrix_to_quat(Q)
    out = z.copy()
    out[L.Y_P:L.Y_P + 3] = Q @ z[L.Y_P:L.Y_P + 3] + d
    out[L.Y_Q:L.Y_Q + 4] = quat_mul(qQ, z[L.Y_Q:L.Y_Q + 4])
    for at in (L.Y_V, L.Y_W, L.Y_TIPV):
        out[at:at + 3] = Q @ z[at:at + 3]
    out[L.Y_TIP:L.Y_TIP + 3] = Q @ z[L.Y_TIP:L.Y_TIP + 3] + d
    return out


def with_scratch(fn, **named):
    """Call a compiled kernel function by argument name, allocating its scratch arrays (names
    not given: ``c`` a 3-vector, the others 3 x 3), so the tests do not depend on the scratch
    a version of the kernel happens to take."""
    args = []
    for name in inspect.signature(fn.py_func).parameters:
        if name in named:
            args.append(named[name])
        else:
            args.append(np.empty(3) if name == "c" else np.empty((3, 3)))
    return fn(*args)


def derivative(wd, tau, prm):
    out = np.zeros(L.N_STATE)
    It = prm[L.P3_INERTIA_TRUE:L.P3_INERTIA_TRUE + 9].reshape(3, 3)
    with_scratch(K.plant_derivative, z=wd["z"], shoulders=wd["shoulders"], axes=wd["axes"],
                 grips=wd["grips"], attached=wd["attached"], tau=tau, moving=wd["moving"],
                 mass=prm[L.P3_MASS_TRUE], inertia=It, inertia_inv=np.linalg.inv(It),
                 ee_mass=prm[L.P3_EE_MASS], g=wd["g"], out=out)
    return out


def body_wrench(wd, dz, prm):
    """The resultant wrench of the booms on the body (C_w) from the plant's accelerations:
    f = m (v' - g), tau = I_w omega' + omega x I_w omega."""
    z = wd["z"]
    R = se3.quat_matrix(z[L.Y_Q:L.Y_Q + 4])
    Iw = R @ prm[L.P3_INERTIA_TRUE:L.P3_INERTIA_TRUE + 9].reshape(3, 3) @ R.T
    w = z[L.Y_W:L.Y_W + 3]
    return np.concatenate([prm[L.P3_MASS_TRUE] * (dz[L.Y_V:L.Y_V + 3] - wd["g"]),
                           Iw @ dz[L.Y_W:L.Y_W + 3] + np.cross(w, Iw @ w)])


def step(wd, prm):
    n = wd["n"]
    z = wd["z"].copy()
    cmd, applied = np.zeros((n, 3)), np.zeros((n, 3))
    prm = prm.copy()
    prm[L.P3_GRAVITY:L.P3_GRAVITY + 3] = wd["g"]
    K.control_step_call(K.BODY if wd["moving"] < 0 else K.END_EFFECTOR, wd["moving"],
                        wd["moving"], z, wd["ref"], wd["tip_ref"], wd["shoulders"], wd["axes"],
                        wd["grips"], wd["attached"], wd["attached"], wd["limits"], prm,
                        seed_state(0), np.zeros((n, 3)), cmd, applied,
                        np.zeros((n, 3), dtype=np.int64))
    return z, cmd, applied


@pytest.mark.parametrize("stage", [K.BODY, K.END_EFFECTOR], ids=["body", "end_effector"])
def test_frame_invariance_under_random_rigid_motions(stage):
    """Move the whole world (body pose and twist, anchors, targets, the free tip, gravity) by a
    random rotation and translation: joints and efforts are unchanged, tip forces, the body
    wrench and every world vector rotate, and one closed-loop step (isotropic gains) commutes
    with the motion."""
    rng = np.random.default_rng(5 + stage)
    for _ in range(40):
        wd = random_world(rng, stage)
        prm = kernel_params(rng, wd["g"])
        # the body gains are diagonal in the world axes: only isotropic gains are frame-free
        for at in (L.P3_KP, L.P3_KD):
            prm[at:at + 3] = rng.uniform(0.5, 10)
            prm[at + 3:at + 6] = rng.uniform(0.5, 10)
        Q, d = se3.quat_matrix(random_quat(rng)), rng.normal(size=3) * 5
        wm = moved_world(wd, Q, d)
        z, zm = wd["z"], wm["z"]
        # kinematics and statics boom by boom
        for i in range(wd["n"]):
            tip = z[L.Y_TIP:L.Y_TIP + 3] if i == wd["moving"] else wd["grips"][i]
            tip_m = zm[L.Y_TIP:L.Y_TIP + 3] if i == wd["moving"] else wm["grips"][i]
            R, Rm = se3.quat_matrix(z[3:7]), compiled_matrix(zm[3:7])
            j1, tri1, cb1, _, _ = compiled_triad(z, R, wd["shoulders"], wd["axes"], i, tip)
            j2, tri2, cb2, _, _ = compiled_triad(zm, Rm, wm["shoulders"], wm["axes"], i, tip_m)
            np.testing.assert_allclose(j2, j1, atol=1e-12)
            np.testing.assert_allclose(tri2, tri1 @ Q.T, atol=1e-12)
            tau = rng.normal(size=3)
            F1 = np.array(S.tip_force(tri1, j1[2], cb1, *tau))
            F2 = np.array(S.tip_force(tri2, j2[2], cb2, *tau))
            np.testing.assert_allclose(F2, Q @ F1, atol=1e-11 * np.abs(F1).max())
            np.testing.assert_allclose(S.joint_efforts(tri2, j2[2], cb2, *(Q @ F1)),
                                       S.joint_efforts(tri1, j1[2], cb1, *F1), atol=1e-11)
        np.testing.assert_allclose(S.attitude_error(zm[3:7], wm["ref"][3:]),
                                   Q @ np.array(S.attitude_error(z[3:7], wd["ref"][3:])),
                                   atol=1e-12)
        # the plant's derivative under given efforts
        tau = rng.normal(size=(wd["n"], 3)) * [2.5, 2.5, 5.0]
        dz, dzm = derivative(wd, tau, prm), derivative(wm, tau, prm)
        expect = moved_state(dz, Q, np.zeros(3))
        expect[L.Y_TIP:L.Y_TIP + 3] = Q @ dz[L.Y_TIP:L.Y_TIP + 3]
        np.testing.assert_allclose(dzm, expect, atol=1e-11 * np.abs(dz).max())
        wr, wrm = body_wrench(wd, dz, prm), body_wrench(wm, dzm, prm)
        assert np.abs(wr).max() > 1.0
        np.testing.assert_allclose(wrm, np.concatenate([Q @ wr[:3], Q @ wr[3:]]),
                                   atol=1e-10 * np.abs(wr).max())
        # one closed-loop step: same efforts, moved state
        z1, cmd1, app1 = step(wd, prm)
        z2, cmd2, app2 = step(wm, prm)
        np.testing.assert_allclose(cmd2, cmd1, atol=1e-10 * np.abs(cmd1).max())
        np.testing.assert_allclose(app2, app1, atol=1e-10 * np.abs(cmd1).max())
        np.testing.assert_allclose(z2, moved_state(z1, Q, d), atol=1e-11 * (1 + np.abs(d).max()))


# --- quaternions ---------------------------------------------------------------------------------
def compiled_matrix(q) -> np.ndarray:
    R = np.empty((3, 3))
    S.quat_to_matrix(np.asarray(q, float), R)
    return R


def test_quat_to_matrix_is_the_axis_angle_rotation():
    rng = np.random.default_rng(10)
    for _ in range(N_CASES):
        q = random_quat(rng)
        R = compiled_matrix(q)
        np.testing.assert_allclose(R, se3.quat_matrix(q), atol=1e-14)
        np.testing.assert_allclose(compiled_matrix(-q), R, atol=1e-15)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-14)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-13)
    # body to world, active: a quarter turn about z takes body x to world y
    np.testing.assert_allclose(compiled_matrix(axis_angle_quat([0, 0, 1], math.pi / 2)) @ [1, 0, 0],
                               [0, 1, 0], atol=1e-15)


def test_quat_rate_is_the_world_angular_velocity():
    """q' = 1/2 (0, omega) (x) q against central differences of q(t) = exp(omega t) q (omega in
    C_w, so the rotation acts on the left of R)."""
    rng = np.random.default_rng(11)
    h = 1e-6
    for _ in range(N_CASES):
        q, w = random_quat(rng), rng.normal(size=3)
        out = np.zeros(6)
        S.quat_rate(q, *w, out, 2)
        ang = np.linalg.norm(w)
        qp = quat_mul(axis_angle_quat(w, ang * h), q)
        qm = quat_mul(axis_angle_quat(w, -ang * h), q)
        np.testing.assert_allclose(out[2:], (qp - qm) / (2 * h), atol=1e-9)
        np.testing.assert_array_equal(out[:2], 0.0)
        # and the rotation matrix then moves as R' = S(omega) R
        dR = (se3.quat_matrix(qp) - se3.quat_matrix(qm)) / (2 * h)
        np.testing.assert_allclose(dR, se3.skew(w) @ se3.quat_matrix(q), atol=1e-8)
        y = np.concatenate([[7.0], 3.0 * q])
        S.normalize_quat(y, 1)
        assert y[0] == 7.0
        np.testing.assert_allclose(y[1:], q, atol=1e-15)


def test_attitude_error_is_the_log_of_R_Rd_transpose():
    rng = np.random.default_rng(12)
    for _ in range(N_CASES):
        q, qd = random_quat(rng), random_quat(rng)
        e = np.array(S.attitude_error(q, qd))
        Rm = se3.quat_matrix(q) @ se3.quat_matrix(qd).T
        th = np.linalg.norm(e)
        assert 0.0 <= th <= math.pi + 1e-12
        if th < math.pi - 1e-3:
            np.testing.assert_allclose(e, se3.log_rotation(Rm), atol=1e-10)
        # the rotation vector rebuilds R R_d^T
        np.testing.assert_allclose(se3.rotation(e, th) if th > 0 else np.eye(3), Rm, atol=1e-12)
        np.testing.assert_allclose(S.attitude_error(-q, qd), e, atol=1e-15)
        np.testing.assert_allclose(S.attitude_error(q, -qd), e, atol=1e-15)
        # about a fixed axis: exactly theta n for theta in (0, pi)
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        ang = rng.uniform(0.0, math.pi - 1e-6)
        np.testing.assert_allclose(S.attitude_error(quat_mul(axis_angle_quat(n, ang), qd), qd),
                                   ang * n, atol=1e-12)
    np.testing.assert_allclose(S.attitude_error(qd, qd), 0.0, atol=1e-15)


def test_quat_from_matrix_round_trip_on_every_branch():
    rng = np.random.default_rng(13)
    mats = [se3.quat_matrix(random_quat(rng)) for _ in range(N_CASES)]
    # half turns (trace -1) and near half turns about each axis and random axes select the
    # other three branches of Shepperd's method
    for axis in [*np.eye(3), *rng.normal(size=(20, 3))]:
        for ang in (math.pi, math.pi - 1e-3, 2.5):
            mats.append(se3.rotation(axis, ang))
    branches = set()
    for R in mats:
        q = ROT.matrix_to_quat(R)
        assert q[0] >= 0.0 and np.linalg.norm(q) == pytest.approx(1.0, abs=1e-15)
        np.testing.assert_allclose(se3.quat_matrix(q), R, atol=1e-12)
        np.testing.assert_allclose(compiled_matrix(q), R, atol=1e-12)
        branches.add(int(np.argmax([np.trace(R), R[0, 0], R[1, 1], R[2, 2]])))
    assert branches == {0, 1, 2, 3}
    for _ in range(N_CASES):
        q = random_quat(rng)
        np.testing.assert_allclose(ROT.matrix_to_quat(compiled_matrix(q)), q, atol=1e-12)


def test_slerp_endpoints_and_constant_rate_along_one_axis():
    rng = np.random.default_rng(14)
    for _ in range(N_CASES):
        q0, q1 = random_quat(rng), random_quat(rng)
        if rng.random() < 0.5:
            q1 = -q1                      # the same attitude: the shortest arc must not care
        th = ROT.quat_angle(q0, q1)
        # the angle is the rotation angle of R1 R0^T
        np.testing.assert_allclose(th, np.linalg.norm(se3.log_rotation(
            se3.quat_matrix(q1) @ se3.quat_matrix(q0).T)), atol=1e-7)
        np.testing.assert_allclose(ROT.quat_slerp(q0, q1, 0.0), q0, atol=1e-14)
        end = ROT.quat_slerp(q0, q1, 1.0)
        np.testing.assert_allclose(se3.quat_matrix(end), se3.quat_matrix(q1), atol=1e-12)
        axis = np.array(S.attitude_error(q1, q0)) / th
        for s in rng.uniform(0, 1, 5):
            qs = ROT.quat_slerp(q0, q1, s)
            assert np.linalg.norm(qs) == pytest.approx(1.0, abs=1e-14)
            assert ROT.quat_angle(q0, qs) == pytest.approx(s * th, abs=1e-7)
            assert ROT.quat_angle(qs, q1) == pytest.approx((1 - s) * th, abs=1e-7)
            # on the great arc: a rotation of s theta about the axis of the whole turn
            np.testing.assert_allclose(S.attitude_error(qs, q0), s * th * axis, atol=1e-9)
    # nearly equal attitudes (the linear branch) stay unit and in between
    q0 = random_quat(rng)
    q1 = q0 + 1e-13 * rng.normal(size=4)
    q1 /= np.linalg.norm(q1)
    qs = ROT.quat_slerp(q0, q1, 0.5)
    assert np.linalg.norm(qs) == pytest.approx(1.0, abs=1e-15)
    np.testing.assert_allclose(qs, 0.5 * (q0 + q1), atol=1e-15)


# --- Euler's equation ---------------------------------------------------------------------------
def test_angular_acceleration_gyroscopic_and_inertia_terms_match_newton_euler():
    rng = np.random.default_rng(15)
    for _ in range(N_CASES):
        R, I = se3.quat_matrix(random_quat(rng)), random_inertia(rng)
        w, tau, a = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
        _, w_r_dot = se3.newton_euler_body(30.0, I, R.T @ rng.normal(size=3), R.T @ w,
                                           np.zeros(3), R.T @ tau)
        if hasattr(S, "body_angular_acceleration"):     # Euler's equation in C_r
            got = R @ np.array(S.body_angular_acceleration(I, np.linalg.inv(I), *(R.T @ w),
                                                           *(R.T @ tau)))
        else:                                           # the same, taking C_w vectors
            got = np.array(S.angular_acceleration(R, I, np.linalg.inv(I), *w, *tau))
        np.testing.assert_allclose(got, R @ w_r_dot, atol=1e-11 * np.abs(R @ w_r_dot).max())
        Iw = R @ I @ R.T
        np.testing.assert_allclose(S.gyroscopic_moment(R, I, *w), np.cross(w, Iw @ w), atol=1e-13)
        np.testing.assert_allclose(S.inertia_times(R, I, *a), Iw @ a, atol=1e-13)
        # the world form: I_w omega' + omega x I_w omega = tau
        np.testing.assert_allclose(Iw @ np.array(got) + np.cross(w, Iw @ w), tau, atol=1e-11)


# --- the free end-effector in spherical joints ----------------------------------------------------
def shoulder_jacobian(q) -> np.ndarray:
    return se3.boom_jacobian(np.eye(3), np.eye(3), q)


def test_spherical_tip_acceleration_is_the_cartesian_point_mass():
    """q'' = J^{-1} (F/m + g - J' q') with F = J^{-T} tau and J' = dJ/dt by central differences
    along q'."""
    rng = np.random.default_rng(16)
    h = 1e-6
    for _ in range(N_CASES):
        q = random_joints(rng)
        qd = rng.normal(size=3) * [0.5, 0.5, 0.3]
        tau = rng.normal(size=3) * [2.5, 2.5, 5.0]
        g = rng.normal(size=3) * 3.0
        m = rng.uniform(0.5, 3.0)
        J = shoulder_jacobian(q)
        F = np.linalg.solve(J.T, tau)
        Jdot = (shoulder_jacobian(q + h * qd) - shoulder_jacobian(q - h * qd)) / (2 * h)
        expect = np.linalg.solve(J, F / m + g - Jdot @ qd)
        got = S.spherical_tip_acceleration(m, q, qd, tau, g)
        np.testing.assert_allclose(got, expect, atol=1e-7 * (1 + np.abs(expect).max()))


def spherical_state(y):
    """Cartesian position and velocity of the tip from (alpha, beta, b, rates)."""
    q, qd = y[:3], y[3:]
    return se3.tip_position(np.zeros(3), np.eye(3), np.zeros(3), np.eye(3), q), \
        shoulder_jacobian(q) @ qd


GRAVITY_SHOULDER = np.array([3.71 * 0.9, 0.4, -3.71 * 0.3])


def integrate_spherical(y0, t_end, m, spring=0.0, rest=1.5, n_out=201):
    def rhs(_, y):
        tau = (0.0, 0.0, -spring * (y[2] - rest))
        return np.concatenate([y[3:], S.spherical_tip_acceleration(m, y[:3], y[3:], tau,
                                                                   GRAVITY_SHOULDER)])

    sol = solve_ivp(rhs, (0.0, t_end), y0, method="DOP853", rtol=1e-12, atol=1e-12,
                    t_eval=np.linspace(0.0, t_end, n_out))
    assert sol.success
    return sol


def energy(y, m, spring=0.0, rest=1.5):
    t, v = spherical_state(y)
    return 0.5 * m * v @ v - m * GRAVITY_SHOULDER @ t + 0.5 * spring * (y[2] - rest) ** 2


def test_unforced_end_effector_conserves_energy_and_falls_on_a_parabola():
    """No efforts, gravity on: 40 s of the spherical ODE (the tip passes the shoulder's side and
    falls thousands of metres away) keeps m |t'|^2 / 2 - m g . t and follows the free-fall
    parabola t0 + v0 t + g t^2 / 2."""
    m = 1.0
    y0 = np.array([0.8, 0.4, 1.2, -0.3, 0.2, 0.5])
    sol = integrate_spherical(y0, 40.0, m)
    e0 = energy(y0, m)
    assert abs(e0) > 1.0
    drift = max(abs(energy(y, m) - e0) for y in sol.y.T) / abs(e0)
    assert drift < 1e-9
    p0, v0 = spherical_state(y0)
    for t, y in zip(sol.t[::20], sol.y.T[::20]):
        expect = p0 + v0 * t + 0.5 * GRAVITY_SHOULDER * t * t
        np.testing.assert_allclose(spherical_state(y)[0], expect, atol=1e-9 * (1 + t * t))
    assert sol.y[2, -1] > 1000.0


def test_end_effector_on_an_elastic_boom_conserves_energy_over_a_long_run():
    """A conservative boom force f_b = -k (b - b0) keeps the motion bounded (an elastic
    spherical pendulum hanging along the shoulder's x axis): 60 s, the energy including
    k (b - b0)^2 / 2 stays constant to 1e-9."""
    m, k = 1.0, 5.0
    y0 = np.array([0.8, 0.4, 1.2, -0.3, 0.2, 0.5])
    sol = integrate_spherical(y0, 60.0, m, spring=k)
    e0 = energy(y0, m, k)
    drift = max(abs(energy(y, m, k) - e0) for y in sol.y.T) / abs(e0)
    assert drift < 1e-9
    assert 0.5 < sol.y[2].min() and sol.y[2].max() < 4.0       # bounded
    assert np.abs(sol.y[1]).max() < 1.45                          # away from the pole
    # the unforced energy (without the spring's) is not conserved: the check can fail
    unforced = [energy(y, m) for y in sol.y.T]
    assert np.ptp(unforced) > 1e-2 * abs(e0)


def test_joint_range_test_agrees_with_the_joint_angles():
    """:func:`reachbot.model.spatial.joint_out_of_range` (no trigonometry) against the joints by
    ``atan2``/``arcsin`` (:func:`reachbot.model.se3.joints_of`'s formulas) on random boom
    vectors and random ranges, narrow and wider than pi, asymmetric, and the full circle."""
    rng = np.random.default_rng(11)
    n = 4000
    lo_a = rng.uniform(-np.pi, np.pi, n)
    hi_a = np.minimum(lo_a + rng.uniform(0.05, 2 * np.pi, n), np.pi)
    hi_a[:50], lo_a[:50] = np.pi, -np.pi
    lo_b = rng.uniform(-1.5, 1.4, n)
    hi_b = np.minimum(lo_b + rng.uniform(0.05, 3.0, n), 1.5)
    lo_l = rng.uniform(0.05, 2.0, n)
    hi_l = lo_l + rng.uniform(0.1, 3.0, n)
    ranges = np.stack([np.column_stack([lo_a, hi_a]), np.column_stack([lo_b, hi_b]),
                       np.column_stack([lo_l, hi_l])], axis=1)
    sectors = S.joint_sectors(ranges)
    v = rng.normal(size=(n, 3)) * rng.uniform(0.1, 5.0, (n, 1))
    seen = set()
    for i in range(n):
        lx, ly, lz = v[i]
        b = math.sqrt(lx * lx + ly * ly + lz * lz)
        alpha, beta = math.atan2(ly, lx), math.asin(lz / b)
        inside = [lo_a[i] <= alpha <= hi_a[i], lo_b[i] <= beta <= hi_b[i],
                  lo_l[i] <= b <= hi_l[i]]
        margin = min(abs(alpha - lo_a[i]), abs(alpha - hi_a[i]), abs(beta - lo_b[i]),
                     abs(beta - hi_b[i]))
        if margin < 1e-9:
            continue                      # on a bound: either answer is right
        expected = next((j for j in (2, 1, 0) if not inside[j]), -1)
        got = S.joint_out_of_range(lx, ly, lz, b, ranges, sectors, i)
        assert got == expected, (i, alpha, beta, b, ranges[i])
        seen.add(got)
    assert seen == {-1, 0, 1, 2}
