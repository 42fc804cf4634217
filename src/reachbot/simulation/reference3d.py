"""Readable NumPy reference of one spatial simulation step: the oracle of
:func:`reachbot.simulation.kernel3d.control_step`.

It follows the paper's SE(3) equations literally through :mod:`reachbot.model.se3`: boom
Jacobians from the derivatives of rotation matrices, the contact map ``H`` built from transition
matrices and bases, ``H^dagger`` by :func:`numpy.linalg.pinv`, Newton-Euler in the body frame,
and the attitude error from the matrix logarithm. Nothing here is shared with the compiled code
but the meaning of the arrays (:mod:`reachbot.simulation.layout3d`).
"""

from __future__ import annotations

import numpy as np

from reachbot.control.methods import WEIGHTED
from reachbot.control.spatial import weighted_efforts_reference
from reachbot.model import se3
from reachbot.simulation import layout3d as L
from reachbot.simulation.layout import END_EFFECTOR



def quat_product(a, b) -> np.ndarray:
    """Hamilton product ``a (x) b`` of quaternions ``(w, x, y, z)``."""
    aw, av = a[0], np.asarray(a[1:], float)
    bw, bv = b[0], np.asarray(b[1:], float)
    return np.concatenate([[aw * bw - av @ bv], aw * bv + bw * av + np.cross(av, bv)])


def _prm(prm):
    return dict(
        mass=prm[L.P_MASS], mass_true=prm[L.P_MASS_TRUE], ee_mass=prm[L.P_EE_MASS],
        inertia=prm[L.P3_INERTIA:L.P3_INERTIA + 9].reshape(3, 3),
        inertia_true=prm[L.P3_INERTIA_TRUE:L.P3_INERTIA_TRUE + 9].reshape(3, 3),
        g=prm[L.P3_GRAVITY:L.P3_GRAVITY + 3], kp=prm[L.P3_KP:L.P3_KP + 6],
        kd=prm[L.P3_KD:L.P3_KD + 6], ee_kp=prm[L.P3_EE_KP:L.P3_EE_KP + 3],
        ee_kd=prm[L.P3_EE_KD:L.P3_EE_KD + 3], dt=prm[L.P_DT], clip=prm[L.P_CLIP] > 0,
        method=int(prm[L.P_INTEGRATOR]))


def derivative(z, shoulders, axes, grips, attached, tau, moving, prm) -> np.ndarray:
    """``z'`` of the plant (:data:`reachbot.simulation.layout3d.STATE`), literally."""
    P = _prm(prm)
    p, q, v, w = z[0:3], z[3:7], z[7:10], z[10:13]
    tip, tipv = z[13:16], z[16:19]
    R = se3.quat_matrix(q)
    points, forces = [], []
    out = np.zeros_like(z)
    for i in range(len(shoulders)):
        if attached[i]:
            e = grips[i]
        elif i == moving:
            e = tip
        else:
            continue
        qi = se3.joints_of(p, R, shoulders[i], axes[i], e)
        J = se3.boom_jacobian(R, axes[i], qi)
        F = np.linalg.solve(J.T, tau[i])           # tau = J^T F
        points.append(e)
        forces.append(-F)                            # what the body receives at the tip
        if i == moving:
            out[16:19] = F / P["ee_mass"] + P["g"]
            out[13:16] = tipv
    H = se3.grasp_map(R, p, np.array(points))
    w_r = H @ np.concatenate(forces)
    f_r = w_r[:3] + R.T @ (P["mass_true"] * P["g"])
    v_r, om_r = R.T @ v, R.T @ w
    v_r_dot, om_r_dot = se3.newton_euler_body(P["mass_true"], P["inertia_true"], v_r, om_r,
                                              f_r, w_r[3:])
    out[0:3] = v
    out[3:7] = 0.5 * quat_product(np.concatenate([[0.0], w]), q)
    out[7:10] = R @ (v_r_dot + np.cross(om_r, v_r))
    out[10:13] = R @ om_r_dot
    return out


def command(stage, moving, z, ref, tip_ref, shoulders, axes, grips, attached, limits, prm):
    """Commanded efforts ``(n, 3)`` of one step (see :func:`reachbot.simulation.kernel3d.
    command3`)."""
    P = _prm(prm)
    p, q, v, w = z[0:3], z[3:7], z[7:10], z[10:13]
    R = se3.quat_matrix(q)
    n = len(shoulders)
    cmd = np.zeros((n, 3))
    wrench = np.zeros(6)
    if stage == END_EFFECTOR:
        i = moving
        tip, tipv = z[13:16], z[16:19]
        qd = se3.joints_of(p, R, shoulders[i], axes[i], tip_ref)
        qi = se3.joints_of(p, R, shoulders[i], axes[i], tip)
        J = se3.boom_jacobian(R, axes[i], qi)
        err = qd - qi
        err[0] = (err[0] + np.pi) % (2 * np.pi) - np.pi
        # d/dt (qd - q) = -J^{-1} t' at the target (qd' = -J^{-1} (body point's velocity), q' =
        # J^{-1} (t' - body point's velocity)): the tip's world velocity is the error's rate
        err_dot = -np.linalg.solve(J, tipv)
        c = P["ee_kp"] * err + P["ee_kd"] * err_dot + J.T @ (-P["ee_mass"] * P["g"])
        cmd[i] = c
        if P["clip"]:
            c = np.clip(c, -limits[i], limits[i])
        F = np.linalg.solve(J.T, c)
        wrench += se3.world_grasp_map(p, [tip]) @ F       # cancel the body's -F at the tip
    a = -P["kd"][:3] * v - P["kp"][:3] * (p - ref[:3])
    e_R = se3.log_rotation(R @ se3.quat_matrix(ref[3:7]).T)
    alpha = -P["kd"][3:] * w - P["kp"][3:] * e_R
    I_w = R @ P["inertia"] @ R.T
    wrench += np.concatenate([P["mass"] * (a - P["g"]), I_w @ alpha + np.cross(w, I_w @ w)])
    idx = [i for i in range(n) if attached[i]]
    Js = [se3.boom_jacobian(R, axes[i], se3.joints_of(p, R, shoulders[i], axes[i], grips[i]))
          for i in idx]
    if int(prm[L.P_DIST]) == WEIGHTED:
        cmd[idx] = weighted_efforts_reference(se3.world_grasp_map(p, grips[idx]), Js,
                                              limits[idx], wrench)
        return cmd
    Hw = se3.world_grasp_map(p, grips[idx])
    x = (np.linalg.pinv(Hw) @ wrench).reshape(-1, 3)
    for k, i in enumerate(idx):
        cmd[i] = -Js[k].T @ x[k]
    return cmd


def step(stage, moving, z, ref, tip_ref, shoulders, axes, grips, attached, limits, prm,
         noise=None, free=None, belief=None):
    """One step: command, clipping, noise (given), RK4 or Euler, renormalised quaternion.

    ``stage, moving`` are what the controller acts on and ``belief`` (default ``attached``) the
    booms it believes anchored; the plant has the booms of ``attached`` on the rock and the
    end-effector of ``free`` (default: the moving boom of an end-effector stage, else none) in
    its state. A grip lost during a body stage and not yet detected is ``stage = BODY``,
    ``free = i``, ``belief[i]`` true: the controller commands boom ``i`` as if it held its grip
    ``grips[i]``, and those efforts push the free end-effector (and the body back at the tip).

    Returns
    -------
    (numpy.ndarray, numpy.ndarray, numpy.ndarray)
        The new state (19,), commanded and applied efforts (n, 3).
    """
    P = _prm(prm)
    belief = attached if belief is None else belief
    cmd = command(stage, moving, z, ref, tip_ref, shoulders, axes, grips, belief, limits, prm)
    applied = np.clip(cmd, -limits, limits) if P["clip"] else cmd.copy()
    if noise is not None:
        applied = applied + noise
    mv = (moving if stage == END_EFFECTOR else -1) if free is None else free

    def f(y):
        d = derivative(y, shoulders, axes, grips, attached, applied, mv, prm)
        if mv < 0:
            d[13:] = 0.0
        return d

    dt = P["dt"]
    if P["method"] == 1:
        out = z + dt * f(z)
    else:
        k1 = f(z)
        k2 = f(z + 0.5 * dt * k1)
        k3 = f(z + 0.5 * dt * k2)
        k4 = f(z + dt * k3)
        out = z + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    out[3:7] /= np.linalg.norm(out[3:7])
    return out, cmd, applied
