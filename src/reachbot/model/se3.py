"""The paper's SE(3) model written literally in NumPy: the oracle of :mod:`reachbot.model.spatial`.

Section 4B of Schneider et al. (2022) in block-matrix form, for a robot with ``n`` booms:

- ``S(p)``: the skew-symmetric matrix of ``p`` (:func:`skew`);
- ``T_{gamma,beta} = [[A^T, -A^T S(p)], [0, A^T]]`` (eq. T), the transition matrix taking a
  twist of frame ``beta`` (in ``beta`` coordinates) to the twist of the point at ``p`` in the
  axes ``A`` of frame ``gamma`` (``p``, ``A``: position and orientation of ``gamma`` relative to
  ``beta``) (:func:`transition`);
- ``B_i``: the basis of the contact wrench (eq. basis). The 3D gripper is a ball joint: it
  transmits the three force components and no moment, ``B_i = [I_3; 0]`` (6 x 3), the spatial
  form of the paper's pin joint, whose 2D basis keeps the in-plane force (:func:`basis`);
- ``G = blockdiag(B_1, ..., B_n)`` (6n x 3n) and ``H = [T_{w1,r}^T, ..., T_{wn,r}^T] G``
  (6 x 3n, eq. 2-13), the map from contact forces to the resultant wrench in ``C_r``
  (:func:`grasp_map`); expressed in ``C_w`` it is ``[f_w; tau_w] = sum_i [I; S(r_i)] x_i``;
- the boom Jacobian ``J_i`` (eq. boom_jacobian; 3 x 3: the tip's velocity relative to the body
  per joint rate, in ``C_w``) and ``tau_i = J_i^T B_i^T ...`` (eq. 2-9), with the sign of
  :mod:`reachbot.model.spatial`: ``tau_i = -J_i^T x_i`` for the wall's force ``x_i``;
- Newton-Euler in the body frame (eq. dynamics_eqn): ``M v_r' + omega_r x M v_r = f_r``,
  ``I omega_r' + omega_r x I omega_r = tau_r``, with ``v_r``, ``omega_r`` the body twist in
  ``C_r``.

Every function builds its matrices explicitly (Jacobians from their columns) and none is
compiled: it is slow and plain on purpose. Rotations (quaternion to matrix, axis-angle, the
matrix logarithm) come from :mod:`reachbot.model.rotations`, tested against scipy's.
"""

from __future__ import annotations

import numpy as np

from reachbot.model import rotations as _rot

#: The rotation matrix of a quaternion ``(w, x, y, z)`` and the rotation vector (rad) of a
#: matrix, under the names this module's readers (:mod:`reachbot.simulation.reference3d`, the
#: tests) use: :func:`reachbot.model.rotations.quat_to_matrix` and
#: :func:`~reachbot.model.rotations.matrix_to_rotvec`.
quat_matrix = _rot.quat_to_matrix
log_rotation = _rot.matrix_to_rotvec


def skew(p) -> np.ndarray:
    """``S(p)`` with ``S(p) v = p x v``, shape (3, 3)."""
    x, y, z = np.asarray(p, float)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def rotation(axis, angle: float) -> np.ndarray:
    """Rotation matrix by ``angle`` (rad) about ``axis`` (any non-zero length), shape (3, 3)
    (:func:`reachbot.model.rotations.rotvec_to_matrix`)."""
    k = np.asarray(axis, float)
    return _rot.rotvec_to_matrix(k / np.linalg.norm(k) * angle)


def transition(A, p) -> np.ndarray:
    """``T_{gamma,beta}`` of paper eq. T, shape (6, 6).

    Parameters
    ----------
    A : array_like, shape (3, 3)
        Orientation of frame gamma relative to beta.
    p : array_like, shape (3,)
        Position of gamma's origin in beta.
    """
    A = np.asarray(A, float)
    T = np.zeros((6, 6))
    T[:3, :3] = A.T
    T[:3, 3:] = -A.T @ skew(p)
    T[3:, 3:] = A.T
    return T


def basis() -> np.ndarray:
    """``B_i`` of a ball-joint gripper (force, no moment), shape (6, 3)."""
    return np.vstack([np.eye(3), np.zeros((3, 3))])


def grasp_map(R, p, grips) -> np.ndarray:
    """``H = [T_{w1,r}^T ... T_{wn,r}^T] blockdiag(B_i)`` (eq. 2-13) in ``C_r``, shape (6, 3n).

    The contact frame ``C_wi`` sits at the grip with the world's axes, so relative to ``C_r`` it
    is at ``R^T (g_i - p)`` with orientation ``R^T``; the contact force ``x_i`` is in ``C_w``.

    Parameters
    ----------
    R : array_like, shape (3, 3)
        Body attitude.
    p : array_like, shape (3,)
        Body position, m.
    grips : array_like, shape (n, 3)
        Grip points, ``C_w``, m.
    """
    R = np.asarray(R, float)
    grips = np.asarray(grips, float)
    n = len(grips)
    G = np.zeros((6 * n, 3 * n))
    Ts = []
    for i, gi in enumerate(grips):
        G[6 * i:6 * i + 6, 3 * i:3 * i + 3] = basis()
        Ts.append(transition(R.T, R.T @ (gi - np.asarray(p, float))).T)
    return np.hstack(Ts) @ G


def world_grasp_map(p, grips) -> np.ndarray:
    """The same map with the wrench expressed in ``C_w``: ``blockdiag(R, R) H``, shape (6, 3n)."""
    grips = np.asarray(grips, float)
    cols = [np.vstack([np.eye(3), skew(gi - np.asarray(p, float))]) for gi in grips]
    return np.hstack(cols)


def boom_direction(alpha: float, beta: float) -> np.ndarray:
    """Unit boom axis in the shoulder frame: azimuth about z, then elevation towards +z."""
    return rotation([0, 0, 1], alpha) @ rotation([0, -1, 0], beta) @ np.array([1.0, 0.0, 0.0])


def tip_position(p, R, shoulder, A, q) -> np.ndarray:
    """Tip of a boom, ``C_w``: ``p + R (s + A b u(alpha, beta))``, m."""
    alpha, beta, b = q
    return (np.asarray(p, float)
            + np.asarray(R, float) @ (np.asarray(shoulder, float)
                                      + np.asarray(A, float) @ (b * boom_direction(alpha, beta))))


def boom_jacobian(R, A, q) -> np.ndarray:
    """``J_i``: d(tip)/d(alpha, beta, b) relative to the body, ``C_w``, shape (3, 3), from the
    derivatives of the rotation matrices (not from the closed-form columns)."""
    alpha, beta, b = q
    Rz = rotation([0, 0, 1], alpha)
    Ry = rotation([0, -1, 0], beta)
    ex = np.array([1.0, 0.0, 0.0])
    dRz = skew([0, 0, 1]) @ Rz
    dRy = skew([0, -1, 0]) @ Ry
    M = np.asarray(R, float) @ np.asarray(A, float)
    return np.column_stack([M @ (b * dRz @ Ry @ ex), M @ (b * Rz @ dRy @ ex), M @ (Rz @ Ry @ ex)])


def joints_of(p, R, shoulder, A, tip) -> np.ndarray:
    """``(alpha, beta, b)`` that put the tip of a boom at ``tip`` (``C_w``)."""
    d = np.asarray(A, float).T @ (np.asarray(R, float).T @ (np.asarray(tip, float)
                                                             - np.asarray(p, float))
                                  - np.asarray(shoulder, float))
    b = np.linalg.norm(d)
    return np.array([np.arctan2(d[1], d[0]), np.arcsin(d[2] / b), b])


def newton_euler_body(M, inertia, v_r, w_r, f_r, tau_r) -> tuple[np.ndarray, np.ndarray]:
    """Accelerations from paper eq. dynamics_eqn, body frame: ``(v_r', omega_r')``.

    Parameters
    ----------
    M : float
        Body mass, kg.
    inertia : array_like, shape (3, 3)
        Inertia tensor in ``C_r``.
    v_r, w_r : array_like, shape (3,)
        Body twist in ``C_r``.
    f_r, tau_r : array_like, shape (3,)
        Resultant wrench in ``C_r``.
    """
    inertia = np.asarray(inertia, float)
    Mm = M * np.eye(3)
    v_r, w_r = np.asarray(v_r, float), np.asarray(w_r, float)
    v_dot = np.linalg.solve(Mm, np.asarray(f_r, float) - np.cross(w_r, Mm @ v_r))
    w_dot = np.linalg.solve(inertia, np.asarray(tau_r, float) - np.cross(w_r, inertia @ w_r))
    return v_dot, w_dot
