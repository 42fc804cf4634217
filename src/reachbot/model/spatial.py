"""Spatial ReachBot: rotations, two-axis shoulder boom kinematics, efforts and dynamics in SE(3).

The home of every 3D equation the compiled simulator uses; the paper's literal block-matrix form
(transition matrices ``T``, bases ``B_i``, ``G``, ``H``, ``J``) is :mod:`reachbot.model.se3`,
the oracle these functions are tested against.

Frames and conventions
----------------------
- ``C_w``: the inertial world frame, z up (gravity ``g`` is a vector in it, m/s^2).
- ``C_r``: the body frame at the centre of mass. Its attitude is the unit quaternion
  ``q = (w, x, y, z)`` (scalar first), mapping body to world: ``R(q) v_r = v_w``.
- Body twist: ``v`` (m/s), the centre-of-mass velocity, and ``omega`` (rad/s), the angular
  velocity, both in ``C_w``. Then ``q' = 1/2 (0, omega) (x) q``.
- ``C_si``: shoulder frame of boom i, fixed in ``C_r`` at ``s_i`` (m, body frame) with axes the
  columns of ``A_i`` (body frame): ``x`` is the shoulder's neutral direction and ``z`` the
  azimuth axis. Its world axes are ``W_i = R A_i``.
- Joints of boom i: ``q_i = (alpha_i, beta_i, b_i)`` — azimuth about the shoulder z axis,
  elevation from the shoulder xy plane towards +z, and boom length (rad, rad, m). The boom's
  unit axis in ``C_si`` is ``u = (cos beta cos alpha, cos beta sin alpha, sin beta)`` and its tip
  is at ``t_i = p + R s_i + W_i b_i u``. The frame is regular for ``|beta| < pi/2`` and
  ``b > 0``.
- The orthonormal triad at the tip, in ``C_si``: ``u``, ``e_alpha = (-sin alpha, cos alpha, 0)``
  and ``e_beta = (-sin beta cos alpha, -sin beta sin alpha, cos beta)``. The boom Jacobian in
  ``C_w`` is ``J_i = W_i [b cos(beta) e_alpha, b e_beta, u]`` (3 x 3; columns: d t_i / d q_i).
- Efforts ``tau_i = (tau_alpha, tau_beta, f_b)`` (N m, N m, N). The force a massless boom's
  actuators push its tip with is ``F_i = J_i^{-T} tau_i`` (``tau_i = J_i^T F_i``, virtual work).
  For an anchored boom the wall's contact force on the tip is ``x_i = -F_i`` (the boom is in
  equilibrium), so ``tau_i = -J_i^T x_i``; the body receives ``x_i`` at the grip:
  ``w = sum_i G_i x_i`` with ``G_i = [I; S(t_i - p)]`` (6 x 3), the grasp matrix of a point
  contact that transmits force only (a ball-joint gripper: the 3D form of the paper's pin joint).
  The boom's axial tension is ``u . x_i`` (N, positive pulling).

All functions are numba-compiled on plain arrays and scalars (inlined into the simulation loop)
and equally callable from Python.
"""

from __future__ import annotations

import math

import numpy as np
from reachbot._jit import jit


# --- rotations ----------------------------------------------------------------------------------
@jit
def quat_to_matrix(q, out):
    """Rotation matrix of a quaternion's direction: the compiled twin of
    :func:`reachbot.model.rotations.quat_to_matrix` (numba needs one that writes one quaternion's
    matrix into a caller's array inside the loop; the tests check the two agree).

    ``R = I + 2 / |q|^2 (w [v]_x + [v]_x^2)`` with ``q = (w, v)``: the rotation of ``q / |q|``
    for any non-zero ``q``, so the intermediate stages of an integrator (whose quaternions are not
    renormalised) still see a rotation.

    Parameters
    ----------
    q : numpy.ndarray, shape (4,)
        ``(w, x, y, z)``, non-zero.
    out : numpy.ndarray, shape (3, 3)
        Receives ``R(q)``, body to world.
    """
    w, x, y, z = q[0], q[1], q[2], q[3]
    s = 2.0 / (w * w + x * x + y * y + z * z)
    out[0, 0] = 1.0 - s * (y * y + z * z)
    out[0, 1] = s * (x * y - w * z)
    out[0, 2] = s * (x * z + w * y)
    out[1, 0] = s * (x * y + w * z)
    out[1, 1] = 1.0 - s * (x * x + z * z)
    out[1, 2] = s * (y * z - w * x)
    out[2, 0] = s * (x * z - w * y)
    out[2, 1] = s * (y * z + w * x)
    out[2, 2] = 1.0 - s * (x * x + y * y)


@jit
def quat_rate(q, wx, wy, wz, out, at):
    """Attitude kinematics ``q' = 1/2 (0, omega) (x) q`` with ``omega`` in ``C_w`` (rad/s).

    Parameters
    ----------
    q : numpy.ndarray, shape (4,)
    wx, wy, wz : float
        Angular velocity, ``C_w``.
    out : numpy.ndarray
        Receives ``q'`` (1/s) in ``out[at:at + 4]``.
    at : int
    """
    w, x, y, z = q[0], q[1], q[2], q[3]
    out[at] = 0.5 * (-wx * x - wy * y - wz * z)
    out[at + 1] = 0.5 * (wx * w + wy * z - wz * y)
    out[at + 2] = 0.5 * (-wx * z + wy * w + wz * x)
    out[at + 3] = 0.5 * (wx * y - wy * x + wz * w)


@jit
def normalize_quat(y, at):
    """Renormalise the quaternion ``y[at:at + 4]`` in place (after an integration step)."""
    n = math.sqrt(y[at] ** 2 + y[at + 1] ** 2 + y[at + 2] ** 2 + y[at + 3] ** 2)
    inv = 1.0 / n
    for k in range(4):
        y[at + k] *= inv


@jit
def attitude_error(q, qd):
    """Rotation vector of the attitude error ``R R_d^T``, ``C_w`` (rad): the compiled twin of
    ``rotations.quat_to_rotvec(quat_multiply(q, quat_conjugate(qd)))``
    (:mod:`reachbot.model.rotations`; tested against it).

    ``e = theta n`` where ``R R_d^T`` turns by ``theta`` in ``[0, pi]`` about the unit axis ``n``
    (from the quaternion ``q (x) q_d^{-1}``, taken with a non-negative scalar part). For a body
    turning about a fixed axis ``n`` from ``R_d``, ``e = theta n`` exactly, so the controller's
    attitude error obeys the same linear law as the position error; for small errors
    ``e' = omega - omega_d`` to first order.

    Parameters
    ----------
    q, qd : numpy.ndarray, shape (4,)
        Actual and desired attitude.

    Returns
    -------
    (float, float, float)
    """
    # q (x) conj(qd)
    w = q[0] * qd[0] + q[1] * qd[1] + q[2] * qd[2] + q[3] * qd[3]
    x = -q[0] * qd[1] + q[1] * qd[0] - q[2] * qd[3] + q[3] * qd[2]
    y = -q[0] * qd[2] + q[1] * qd[3] + q[2] * qd[0] - q[3] * qd[1]
    z = -q[0] * qd[3] - q[1] * qd[2] + q[2] * qd[1] + q[3] * qd[0]
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    s = math.sqrt(x * x + y * y + z * z)
    if s < 1e-300:
        return 0.0, 0.0, 0.0
    k = 2.0 * math.atan2(s, w) / s
    return k * x, k * y, k * z


# --- boom kinematics ----------------------------------------------------------------------------
@jit
def shoulder_world(p, R, s, i, out):
    """World position ``p + R s_i`` of shoulder i, m.

    Parameters
    ----------
    p : numpy.ndarray, shape (>= 3,)
        Body position (the first three entries), ``C_w``.
    R : numpy.ndarray, shape (3, 3)
        Body attitude.
    s : numpy.ndarray, shape (n, 3)
        Shoulder positions, body frame.
    i : int
    out : numpy.ndarray, shape (3,)
    """
    for k in range(3):
        out[k] = p[k] + R[k, 0] * s[i, 0] + R[k, 1] * s[i, 1] + R[k, 2] * s[i, 2]


@jit
def shoulder_axes(R, A, i, W):
    """World axes ``W_i = R A_i`` of shoulder i (columns x, y, z).

    Parameters
    ----------
    R : numpy.ndarray, shape (3, 3)
    A : numpy.ndarray, shape (n, 3, 3)
        Shoulder axes in the body frame (columns).
    i : int
    W : numpy.ndarray, shape (3, 3)
    """
    for r in range(3):
        for c in range(3):
            W[r, c] = R[r, 0] * A[i, 0, c] + R[r, 1] * A[i, 1, c] + R[r, 2] * A[i, 2, c]


@jit
def boom_frame(W, dx, dy, dz, tri):
    """Length, ``cos(beta)`` and world triad of a boom from its shoulder-to-tip vector (the
    joints' angles are not needed for efforts: :func:`boom_triad` adds them).

    Parameters
    ----------
    W : numpy.ndarray, shape (3, 3)
        Shoulder axes in ``C_w`` (:func:`shoulder_axes`).
    dx, dy, dz : float
        Tip minus shoulder, ``C_w``, m.
    tri : numpy.ndarray, shape (3, 3)
        Receives, as rows, ``W u``, ``W e_alpha`` and ``W e_beta`` (unit vectors, ``C_w``).

    Returns
    -------
    (float, float, float, float, float)
        ``b`` (m), ``cos(beta)``, and the shoulder-frame ``lx, ly, lz`` of the vector (m).
    """
    # the vector in the shoulder frame
    lx = W[0, 0] * dx + W[1, 0] * dy + W[2, 0] * dz
    ly = W[0, 1] * dx + W[1, 1] * dy + W[2, 1] * dz
    lz = W[0, 2] * dx + W[1, 2] * dy + W[2, 2] * dz
    h = math.sqrt(lx * lx + ly * ly)
    b = math.sqrt(h * h + lz * lz)
    inv_b = 1.0 / b
    ux, uy, uz = lx * inv_b, ly * inv_b, lz * inv_b
    cb = h * inv_b
    inv_h = 1.0 / h
    ca, sa = lx * inv_h, ly * inv_h
    # e_alpha = (-sa, ca, 0); e_beta = (-uz ca, -uz sa, cb)
    for k in range(3):
        tri[0, k] = W[k, 0] * ux + W[k, 1] * uy + W[k, 2] * uz
        tri[1, k] = -W[k, 0] * sa + W[k, 1] * ca
        tri[2, k] = -uz * (W[k, 0] * ca + W[k, 1] * sa) + W[k, 2] * cb
    return b, cb, lx, ly, lz


@jit
def boom_triad(W, dx, dy, dz, tri):
    """:func:`boom_frame` and the joint angles: ``(alpha, beta, b, cos(beta))`` (rad, rad, m)."""
    b, cb, lx, ly, lz = boom_frame(W, dx, dy, dz, tri)
    return math.atan2(ly, lx), math.atan2(lz, cb * b), b, cb


def joint_sectors(ranges) -> np.ndarray:
    """The azimuth and elevation ranges of each boom as the bounds :func:`joint_out_of_range`
    tests without trigonometry.

    Parameters
    ----------
    ranges : numpy.ndarray, shape (n, 3, 2)
        ``(azimuth, elevation, length)`` ranges of each boom, rad, rad, m (azimuth within
        ``[-pi, pi]``, elevation within ``(-pi/2, pi/2)``).

    Returns
    -------
    numpy.ndarray, shape (n, 7)
        ``cos lo, sin lo, cos hi, sin hi`` of the azimuth range, ``1`` if it is wider than pi
        (else ``0``), and ``sin lo, sin hi`` of the elevation range.
    """
    r = np.asarray(ranges, float)
    out = np.empty((len(r), 7))
    out[:, 0], out[:, 1] = np.cos(r[:, 0, 0]), np.sin(r[:, 0, 0])
    out[:, 2], out[:, 3] = np.cos(r[:, 0, 1]), np.sin(r[:, 0, 1])
    out[:, 4] = (r[:, 0, 1] - r[:, 0, 0] > math.pi).astype(float)
    out[:, 5], out[:, 6] = np.sin(r[:, 1, 0]), np.sin(r[:, 1, 1])
    return out


@jit
def joint_out_of_range(lx, ly, lz, b, ranges, sectors, i):
    """Which joint of boom ``i`` is outside its range, from the boom's shoulder-frame vector.

    The joints are those of :func:`boom_triad`: ``alpha = atan2(ly, lx)``, ``beta = atan2(lz,
    h)`` with ``h = sqrt(lx^2 + ly^2)``, ``b = |l|``. Elevation: ``sin beta = lz / b`` grows
    with ``beta`` on ``(-pi/2, pi/2)``, so ``lo <= beta <= hi`` iff ``b sin lo <= lz <= b sin
    hi``. Azimuth: ``(lx, ly)`` lies counter-clockwise of the lower bound's direction and
    clockwise of the upper one's (both, for a range of at most pi; either, for a wider one).

    Parameters
    ----------
    lx, ly, lz : float
        Tip minus shoulder in the shoulder frame (:func:`boom_frame`), m.
    b : float
        Its length, m.
    ranges : numpy.ndarray, shape (n, 3, 2)
    sectors : numpy.ndarray, shape (n, 7)
        :func:`joint_sectors` of ``ranges``.
    i : int

    Returns
    -------
    int
        2 (length), 1 (elevation), 0 (azimuth) for the first joint found outside (in that
        order), -1 if all are within.
    """
    if not (ranges[i, 2, 0] <= b <= ranges[i, 2, 1]):
        return 2
    if not (b * sectors[i, 5] <= lz <= b * sectors[i, 6]):
        return 1
    ccw_of_lo = sectors[i, 0] * ly - sectors[i, 1] * lx >= 0.0
    cw_of_hi = lx * sectors[i, 3] - ly * sectors[i, 2] >= 0.0
    inside = (ccw_of_lo or cw_of_hi) if sectors[i, 4] > 0.0 else (ccw_of_lo and cw_of_hi)
    return -1 if inside else 0


@jit
def tip_force(tri, b, cb, ta, tb, fb):
    """Force a massless boom's actuators push its tip with, ``F = J^{-T} tau``, ``C_w`` (N).

    Parameters
    ----------
    tri : numpy.ndarray, shape (3, 3)
        World triad rows ``u, e_alpha, e_beta`` (:func:`boom_triad`).
    b, cb : float
        Boom length (m) and ``cos(beta)``.
    ta, tb, fb : float
        Azimuth torque, elevation torque (N m) and prismatic force (N).

    Returns
    -------
    (float, float, float)
    """
    ka = ta / (b * cb)
    kb = tb / b
    return (fb * tri[0, 0] + ka * tri[1, 0] + kb * tri[2, 0],
            fb * tri[0, 1] + ka * tri[1, 1] + kb * tri[2, 1],
            fb * tri[0, 2] + ka * tri[1, 2] + kb * tri[2, 2])


@jit
def joint_efforts(tri, b, cb, fx, fy, fz):
    """Efforts that push the tip with ``F``: ``tau = J^T F`` (paper eq. 2-9), N m, N m, N.

    For an anchored boom whose wall force is ``x`` pass ``F = -x``.

    Parameters
    ----------
    tri, b, cb
        As in :func:`tip_force`.
    fx, fy, fz : float
        Force on the tip, ``C_w``, N.

    Returns
    -------
    (float, float, float)
        ``(tau_alpha, tau_beta, f_b)``.
    """
    return (b * cb * (tri[1, 0] * fx + tri[1, 1] * fy + tri[1, 2] * fz),
            b * (tri[2, 0] * fx + tri[2, 1] * fy + tri[2, 2] * fz),
            tri[0, 0] * fx + tri[0, 1] * fy + tri[0, 2] * fz)


@jit
def joint_rates(tri, b, cb, dvx, dvy, dvz):
    """Joint rates ``q' = J^{-1} (t' - v - omega x (t - p))`` from the tip's velocity relative
    to the body-fixed shoulder, ``(alpha', beta', b')`` in rad/s, rad/s, m/s.

    Parameters
    ----------
    tri, b, cb
        As in :func:`tip_force`.
    dvx, dvy, dvz : float
        Tip velocity minus the velocity of the body point under the tip, ``C_w``, m/s.
    """
    return ((tri[1, 0] * dvx + tri[1, 1] * dvy + tri[1, 2] * dvz) / (b * cb),
            (tri[2, 0] * dvx + tri[2, 1] * dvy + tri[2, 2] * dvz) / b,
            tri[0, 0] * dvx + tri[0, 1] * dvy + tri[0, 2] * dvz)


@jit
def boom_local(A, i, dx, dy, dz):
    """A boom's geometry in its shoulder frame from the shoulder-to-tip vector in the body frame.

    Parameters
    ----------
    A : numpy.ndarray, shape (n, 3, 3)
        Shoulder axes, body frame (columns).
    i : int
    dx, dy, dz : float
        Tip minus shoulder, body frame, m.

    Returns
    -------
    (float, float, float, float, float, float, float)
        ``1 / b`` (1/m), ``1 / (b cos beta)`` (1/m), ``cos(alpha)``, ``sin(alpha)`` and the
        shoulder-frame axis ``u = (ux, uy, uz)`` (``uz = sin(beta)``; ``cos(beta) = b / (b cos
        beta)`` in these terms). Reciprocals, because the efforts divide by them.
    """
    lx = A[i, 0, 0] * dx + A[i, 1, 0] * dy + A[i, 2, 0] * dz
    ly = A[i, 0, 1] * dx + A[i, 1, 1] * dy + A[i, 2, 1] * dz
    lz = A[i, 0, 2] * dx + A[i, 1, 2] * dy + A[i, 2, 2] * dz
    h2 = lx * lx + ly * ly
    inv_h = 1.0 / math.sqrt(h2)
    inv_b = 1.0 / math.sqrt(h2 + lz * lz)
    return inv_b, inv_h, lx * inv_h, ly * inv_h, lx * inv_b, ly * inv_b, lz * inv_b


@jit
def tip_force_body(A, i, inv_b, inv_h, ca, sa, ux, uy, uz, ta, tb, fb):
    """:func:`tip_force` in the body frame from :func:`boom_local`'s geometry: ``F = A_i (f_b u
    + tau_a / (b cos beta) e_alpha + tau_b / b e_beta)``, N."""
    ka = ta * inv_h
    kb = tb * inv_b
    cb = inv_b / inv_h
    # shoulder frame: e_alpha = (-sa, ca, 0), e_beta = (-uz ca, -uz sa, cb)
    fx = fb * ux - ka * sa - kb * uz * ca
    fy = fb * uy + ka * ca - kb * uz * sa
    fz = fb * uz + kb * cb
    return (A[i, 0, 0] * fx + A[i, 0, 1] * fy + A[i, 0, 2] * fz,
            A[i, 1, 0] * fx + A[i, 1, 1] * fy + A[i, 1, 2] * fz,
            A[i, 2, 0] * fx + A[i, 2, 1] * fy + A[i, 2, 2] * fz)


@jit
def tip_from_joints(W, alpha, beta, b):
    """Tip offset ``W b u(alpha, beta)`` from the shoulder, ``C_w``, m."""
    cb = math.cos(beta)
    ux, uy, uz = cb * math.cos(alpha), cb * math.sin(alpha), math.sin(beta)
    return (b * (W[0, 0] * ux + W[0, 1] * uy + W[0, 2] * uz),
            b * (W[1, 0] * ux + W[1, 1] * uy + W[1, 2] * uz),
            b * (W[2, 0] * ux + W[2, 1] * uy + W[2, 2] * uz))


# --- dynamics -----------------------------------------------------------------------------------
@jit
def body_angular_acceleration(inertia, inertia_inv, bx, by, bz, mx, my, mz):
    """Euler's equation with the full inertia tensor in the body frame (paper eq.
    dynamics_eqn, lower row): ``w_r' = I^{-1} (tau_r - w_r x I w_r)``, rad/s^2.

    The world-frame rate follows as ``omega' = R w_r'`` (the ``omega x omega`` term of
    differentiating ``R w_r`` vanishes).

    Parameters
    ----------
    inertia, inertia_inv : numpy.ndarray, shape (3, 3)
        Inertia tensor about the centre of mass in ``C_r`` (kg m^2) and its inverse.
    bx, by, bz : float
        Angular velocity in ``C_r``.
    mx, my, mz : float
        Resultant moment about the centre of mass in ``C_r``, N m.

    Returns
    -------
    (float, float, float)
    """
    hx = inertia[0, 0] * bx + inertia[0, 1] * by + inertia[0, 2] * bz
    hy = inertia[1, 0] * bx + inertia[1, 1] * by + inertia[1, 2] * bz
    hz = inertia[2, 0] * bx + inertia[2, 1] * by + inertia[2, 2] * bz
    rx = mx - (by * hz - bz * hy)
    ry = my - (bz * hx - bx * hz)
    rz = mz - (bx * hy - by * hx)
    return (inertia_inv[0, 0] * rx + inertia_inv[0, 1] * ry + inertia_inv[0, 2] * rz,
            inertia_inv[1, 0] * rx + inertia_inv[1, 1] * ry + inertia_inv[1, 2] * rz,
            inertia_inv[2, 0] * rx + inertia_inv[2, 1] * ry + inertia_inv[2, 2] * rz)


@jit
def inertia_times(R, inertia, ax, ay, az):
    """``I_w a = R I R^T a`` in ``C_w`` for an angular acceleration ``a`` (N m)."""
    bx = R[0, 0] * ax + R[1, 0] * ay + R[2, 0] * az
    by = R[0, 1] * ax + R[1, 1] * ay + R[2, 1] * az
    bz = R[0, 2] * ax + R[1, 2] * ay + R[2, 2] * az
    hx = inertia[0, 0] * bx + inertia[0, 1] * by + inertia[0, 2] * bz
    hy = inertia[1, 0] * bx + inertia[1, 1] * by + inertia[1, 2] * bz
    hz = inertia[2, 0] * bx + inertia[2, 1] * by + inertia[2, 2] * bz
    return (R[0, 0] * hx + R[0, 1] * hy + R[0, 2] * hz,
            R[1, 0] * hx + R[1, 1] * hy + R[1, 2] * hz,
            R[2, 0] * hx + R[2, 1] * hy + R[2, 2] * hz)


@jit
def gyroscopic_moment(R, inertia, wx, wy, wz):
    """``omega x I_w omega`` in ``C_w`` (N m), ``I_w = R I R^T``: the moment the computed-torque
    law adds so that the body's angular acceleration is the one it asks for."""
    hx, hy, hz = inertia_times(R, inertia, wx, wy, wz)
    return wy * hz - wz * hy, wz * hx - wx * hz, wx * hy - wy * hx


def spherical_tip_acceleration(mass, q, q_dot, tau, g_shoulder):
    """Free end-effector on a massless boom whose shoulder is at rest, in spherical joints.

    A point mass ``m`` at ``b u(alpha, beta)`` in the shoulder frame, under the efforts
    ``tau = (tau_alpha, tau_beta, f_b)`` and gravity ``g`` (expressed in the shoulder frame),
    has the Lagrangian ``m (b'^2 + b^2 beta'^2 + b^2 cos^2(beta) alpha'^2) / 2 + m g . b u`` and
    obeys

        b''     = f_b / m + b beta'^2 + b cos^2(beta) alpha'^2 + g . u
        beta''  = tau_beta / (m b^2) - 2 b' beta' / b - sin(beta) cos(beta) alpha'^2
                  + g . e_beta / b
        alpha'' = tau_alpha / (m b^2 cos^2 beta) - 2 b' alpha' / b + 2 tan(beta) alpha' beta'
                  + g . e_alpha / (b cos beta).

    (the 3D form of the paper's polar end-effector dynamics, Section 4C). With ``tau = 0`` the
    energy ``m |t'|^2 / 2 - m g . t`` is conserved. The simulator integrates the same motion in
    Cartesian form (the tip's position and velocity in ``C_w`` under ``J^{-T} tau + m g``),
    which holds on a moving body too; the tests hold the two against each other.

    Parameters
    ----------
    mass : float
        kg.
    q, q_dot : array_like, shape (3,)
        ``(alpha, beta, b)`` (rad, rad, m) and their rates.
    tau : array_like, shape (3,)
        ``(tau_alpha, tau_beta, f_b)``, N m, N m, N.
    g_shoulder : array_like, shape (3,)
        Gravity in the shoulder frame, m/s^2.

    Returns
    -------
    numpy.ndarray, shape (3,)
        ``(alpha'', beta'', b'')``.
    """
    a, be, b = (float(v) for v in q)
    ad, bed, bd = (float(v) for v in q_dot)
    ta, tb, fb = (float(v) for v in tau)
    g = np.asarray(g_shoulder, float)
    ca, sa, cb, sb = math.cos(a), math.sin(a), math.cos(be), math.sin(be)
    u = np.array([cb * ca, cb * sa, sb])
    e_a = np.array([-sa, ca, 0.0])
    e_b = np.array([-sb * ca, -sb * sa, cb])
    b_dd = fb / mass + b * bed**2 + b * cb**2 * ad**2 + g @ u
    be_dd = tb / (mass * b * b) - 2.0 * bd * bed / b - sb * cb * ad**2 + g @ e_b / b
    a_dd = (ta / (mass * b * b * cb * cb) - 2.0 * bd * ad / b + 2.0 * (sb / cb) * ad * bed
            + g @ e_a / (b * cb))
    return np.array([a_dd, be_dd, b_dd])


# --- robot description helpers (Python) ---------------------------------------------------------
def shoulder_frame(neutral, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """Shoulder axes ``A_i`` (columns, body frame) from a neutral direction.

    ``x`` is ``neutral`` normalised; ``z`` (the azimuth axis) is ``up`` made orthogonal to it
    (body z by default; body y when the neutral direction is within 1e-6 of it, then x); ``y``
    completes the right-handed frame.

    Parameters
    ----------
    neutral : array_like, shape (3,)
    up : array_like, shape (3,)

    Returns
    -------
    numpy.ndarray, shape (3, 3)
    """
    x = np.asarray(neutral, float)
    x = x / np.linalg.norm(x)
    for cand in (up, (0.0, 1.0, 0.0), (1.0, 0.0, 0.0)):
        z = np.asarray(cand, float) - (np.asarray(cand, float) @ x) * x
        if np.linalg.norm(z) > 1e-6:
            break
    z = z / np.linalg.norm(z)
    y = np.cross(z, x)
    return np.column_stack([x, y, z])


def box_inertia(mass: float, size) -> np.ndarray:
    """Inertia tensor of a uniform box about its centre, body frame (kg m^2), shape (3, 3)."""
    a, b, c = (float(v) for v in size)
    return np.diag([b * b + c * c, a * a + c * c, a * a + b * b]) * mass / 12.0
