"""Stance statics: can the anchored booms move the body, and can they hold it by pulling alone?

Two questions with different weight:

- :func:`wrench_rank`: the booms push, pull and swing (a boom's contact force ``x_i`` is any
  planar vector, ``tau_i = J_i^T x_i``, :mod:`reachbot.model.grasp`), so the anchored booms can
  produce every body wrench exactly when the grasp map ``H = [I I ...; r_1 x, r_2 x, ...]``
  has rank 3: two distinct grip points suffice. Below rank 3 a wrench direction is out of
  reach and the body cannot be held or moved: the scenario checks refuse it.
- :func:`tension_closure_margin`: whether the booms can balance every wrench by *pulling*
  alone (tension-only force closure). A boom that must push is compressed and may buckle; that
  is a quality of a stance (reported by ``reachbot check`` and in a run's metrics), not a law
  of physics, and is refused only when a scenario asks for it
  (``planner.require_tension_closure``).
"""

from __future__ import annotations

import numpy as np

from reachbot.model.kinematics import boom_axis


def tension_directions(pose, corners, grips) -> np.ndarray:
    """Unit wrenches that each boom applies to the body when it pulls, ``C_w``.

    A boom in tension ``T`` pulls its shoulder towards its anchor along ``u_i``; the line of action
    runs through the tip, so the wrench about the centre of mass is ``T (u_i, r_i x u_i)`` with
    ``r_i`` the grip point relative to the centre of mass.

    Parameters
    ----------
    pose : array_like, shape (3,)
        Body pose ``(x, y, phi)``.
    corners, grips : numpy.ndarray, shape (n, 2)
        Shoulder corners (body frame) and grip points (``C_w``), m.

    Returns
    -------
    numpy.ndarray, shape (3, n)
        Columns ``(u_x, u_y, r x u)``, dimensionless and m.
    """
    x, y, phi = pose
    cols = np.empty((3, len(corners)))
    for i, (c, g) in enumerate(zip(corners, grips)):
        _, ux, uy = boom_axis(x, y, phi, c[0], c[1], g[0], g[1])
        rx, ry = g[0] - x, g[1] - y
        cols[:, i] = ux, uy, rx * uy - ry * ux
    return cols


def wrench_rank(pose, grips, tol: float = 1e-9) -> int:
    """Rank of the planar grasp map ``H`` (3 x 2n) of the grips about the body position.

    Parameters
    ----------
    pose : array_like, shape (>= 2,)
        Body position first, m (``C_w``).
    grips : array_like, shape (n, 2)
        Grip points of the anchored booms, ``C_w``, m.
    tol : float
        Relative singular-value tolerance.

    Returns
    -------
    int
        0 to 3; 3 where the contact forces can produce every body wrench.
    """
    g = np.asarray(grips, float).reshape(-1, 2)
    if len(g) == 0:
        return 0
    sv = np.linalg.svd(grasp_map(pose, g), compute_uv=False)
    scale = 1.0 + float(np.max(np.abs(g - np.asarray(pose, float)[:2])))
    return int(np.sum(sv > tol * scale))


def grasp_map(pose, grips) -> np.ndarray:
    """Planar grasp map ``H`` of the grips about the body position.

    Parameters
    ----------
    pose : array_like, shape (>= 2,)
        Body position first, m (``C_w``).
    grips : array_like, shape (n, 2)
        Grip points, ``C_w``, m.

    Returns
    -------
    numpy.ndarray, shape (3, 2n)
        Column pair ``2i, 2i+1`` is ``G_i``: the wrench ``(f_x, f_y, m_z)`` (N, N, N m) of a unit
        contact force along x and y at grip i, so that ``w = H x``.
    """
    g = np.asarray(grips, float).reshape(-1, 2)
    r = g - np.asarray(pose, float)[:2]
    h = np.zeros((3, 2 * len(g)))
    h[0, 0::2] = 1.0
    h[1, 1::2] = 1.0
    h[2, 0::2] = -r[:, 1]
    h[2, 1::2] = r[:, 0]
    return h


def tension_closure_margins(poses, corners, grips) -> np.ndarray:
    """:func:`tension_closure_margin` at many body poses of one stance.

    With one boom more than wrench dimensions (four booms in the plane) the internal tension
    set is the null vector of the 3 x 4 tension map ``A``, ``nu_j = (-1)^j det A_(j)`` (``A``
    without column ``j``), and the margin is closed-form: ``min nu / sum nu`` where every
    component has one sign, zero otherwise. Other boom counts solve the linear program of
    :func:`tension_closure_margin` pose by pose.

    Parameters
    ----------
    poses : array_like, shape (K, 3)
        Body poses ``(x, y, phi)``.
    corners, grips : numpy.ndarray, shape (n, 2)
        Shoulder corners (body frame) and grip points (``C_w``), m.

    Returns
    -------
    numpy.ndarray, shape (K,)
        Margins in ``[0, 1/n]``.
    """
    poses = np.asarray(poses, float).reshape(-1, 3)
    corners = np.asarray(corners, float)
    grips = np.asarray(grips, float)
    n = len(corners)
    if n != 4:
        return np.array([_closure_lp(tension_directions(p, corners, grips)) for p in poses])
    x, y, phi = poses[:, 0:1], poses[:, 1:2], poses[:, 2:3]
    c, s = np.cos(phi), np.sin(phi)
    sx = x + c * corners[:, 0] - s * corners[:, 1]          # (K, n) shoulders in C_w
    sy = y + s * corners[:, 0] + c * corners[:, 1]
    dx, dy = grips[:, 0] - sx, grips[:, 1] - sy
    length = np.hypot(dx, dy)
    ux, uy = dx / length, dy / length
    rx, ry = grips[:, 0] - x, grips[:, 1] - y
    a = np.stack([ux, uy, rx * uy - ry * ux], axis=1)        # (K, 3, n)
    minors = np.stack([np.linalg.det(np.delete(a, j, axis=2)) for j in range(n)], axis=1)
    nu = minors * np.array([1.0, -1.0, 1.0, -1.0])
    total = nu.sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = nu / total[:, None]
    scale = np.max(np.abs(nu), axis=1)
    ok = (np.abs(total) > 1e-12 * np.maximum(scale, 1e-300)) & np.all(t > 0.0, axis=1)
    return np.where(ok, np.min(np.where(ok[:, None], t, 0.0), axis=1), 0.0)


def _closure_lp(a: np.ndarray) -> float:
    """The margin linear program of :func:`tension_closure_margin` for a tension map ``a``."""
    # SciPy imported here, on the first program: what imports this module (the scenario checks
    # of every command, a campaign's client) need not load scipy.optimize
    from scipy.optimize import linprog

    n = a.shape[1]
    if np.linalg.matrix_rank(a, tol=1e-9) < 3:
        return 0.0
    # variables (t_1..t_n, s): maximise s subject to A t = 0, sum t = 1, t_i >= s.
    c = np.zeros(n + 1)
    c[-1] = -1.0
    a_eq = np.zeros((4, n + 1))
    a_eq[:3, :n] = a
    a_eq[3, :n] = 1.0
    b_eq = np.array([0.0, 0.0, 0.0, 1.0])
    a_ub = np.hstack([-np.eye(n), np.ones((n, 1))])
    res = linprog(c, A_ub=a_ub, b_ub=np.zeros(n), A_eq=a_eq, b_eq=b_eq,
                  bounds=[(0, None)] * n + [(None, None)], method="highs")
    if res.status != 0:
        return 0.0
    return max(0.0, float(-res.fun))


def tension_closure_margin(pose, corners, grips) -> float:
    """How well a stance is in force closure with booms that only pull.

    The stance can balance every body wrench with non-negative boom tensions iff the tension
    wrenches ``A`` (:func:`tension_directions`) span the wrench space and some strictly positive
    tension set is internal, ``A t = 0`` (Bicchi and Kumar's unisense grasp condition). The margin
    is ``max_t min_i t_i`` over internal tension sets with ``sum t_i = 1``.

    Returns
    -------
    float
        In ``[0, 1/n]``; zero where the stance cannot hold the body (for example, the centre of
        mass outside the booms' hull, or a rank-deficient set of boom lines).
    """
    return _closure_lp(tension_directions(pose, corners, grips))
