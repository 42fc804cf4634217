"""The task wrench a stance can apply at a point: the static pull LP of
:mod:`reachbot.compare.pull` generalised from a pull along a target's normal to any wrench at
any point, with every grip's cone, in either dimension.

A stance: the body at ``pose`` (``C_w``) and boom ``i`` on anchor ``a_i`` (tip ``p_i``, unit
surface normal ``n_i`` out of the rock). The robot applies the task wrench ``s d`` at the task
point ``p`` (``d = (f, tau)``: a force, shape (dim,), N, and a moment about ``p``, shape (1,) in
the plane, (3,) in 3D, N m; a tool rigidly on the body). Unknowns: the force ``w_i`` each tip
applies to the world, and ``s >= 0``. With :func:`reachbot.compare.pull._model`'s equilibrium of
the whole robot (body and grippers under gravity, centre ``c``)::

    sum_i w_i + s f = M g,
    sum_i (p_i - c) x w_i + s ((p - c) x f + tau) = sum_k (x_k - c) x m_k g,

every joint effort ``tau_i = J_i^T w_i - sum_k J_k^T m_k g`` within its limit and a boom's
compression within its Euler load (:func:`reachbot.compare.pull._effort_rows`), and every grip
inside its embedded cone (``[robot.gripper]``, :mod:`reachbot.model.gripper`): the rock's force
on the tip ``x_i = -w_i`` satisfies ``|x_t| <= mu (x_n + F_adh)``; in the plane the two faces
of :func:`reachbot.model.gripper.cone_faces`, in 3D the :data:`CONE_FACES`-gon inscribed in the
circular cone, as the controller's 3D distribution writes it
(:mod:`reachbot.control.distribution3d`: the tangent basis of its ``cone_tangents``, the
friction coefficient times ``cos(pi / F)``; conservative).

:func:`capacity` is the largest ``s`` (an LP, HiGHS through :func:`scipy.optimize.linprog`);
:func:`least_wrench` the least of it over a set of unit task directions, the objective of the
stance choice. Not in this LP: the grips' strength distributions (the tension planner's,
:mod:`reachbot.task.tension`), friction at the task point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from reachbot.compare.arm import Robot, inverse
from reachbot.compare.pull import PULL_CAP, _effort_rows, _model, _moment_rows, stance
from reachbot.errors import InputError

#: Faces of the 3D grip cone's inscribed pyramid (the controller's count).
CONE_FACES = 8
#: Task directions by default: in the plane, unit forces every 360 / 16 degrees; in 3D, a
#: spherical Fibonacci set of unit forces.
DEFAULT_DIRECTIONS = {2: 16, 3: 26}
#: Most task directions (a direction costs one LP per stance evaluated).
MAX_DIRECTIONS = 200


def wrench_size(dim: int) -> int:
    """Length of a wrench ``(f, tau)``: 3 in the plane, 6 in 3D."""
    return 3 if dim == 2 else 6


def _sphere(n: int) -> np.ndarray:
    """``n`` unit vectors spread evenly on the sphere (the spherical Fibonacci lattice)."""
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    r = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    phi = math.pi * (3.0 - math.sqrt(5.0)) * k
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


def task_directions(dim: int, n: int | None = None, moments: bool = False) -> np.ndarray:
    """Unit task wrenches spread evenly: ``n`` unit forces (the plane: at angles ``2 pi k / n``;
    3D: :func:`_sphere`) and, with ``moments``, unit moments (the plane: ``+-m_z``; 3D: ``n``
    on the sphere).

    Returns
    -------
    numpy.ndarray, shape (K, 3) in the plane or (K, 6) in 3D
        Rows ``(f, tau)``: N and N m per unit.
    """
    n = DEFAULT_DIRECTIONS[dim] if n is None else int(n)
    if not 2 <= n <= MAX_DIRECTIONS:
        raise InputError("--directions", f"needs 2 to {MAX_DIRECTIONS} directions, got {n}")
    size = wrench_size(dim)
    if dim == 2:
        a = 2.0 * math.pi * np.arange(n) / n
        forces = np.column_stack([np.cos(a), np.sin(a)])
        torques = np.array([[1.0], [-1.0]])
    else:
        forces = _sphere(n)
        torques = _sphere(n)
    out = np.zeros((len(forces), size))
    out[:, :dim] = forces
    if moments:
        mom = np.zeros((len(torques), size))
        mom[:, dim:] = torques
        out = np.vstack([out, mom])
    return out


def unit_wrenches(rows, dim: int, field: str = "--wrenches") -> np.ndarray:
    """Task wrenches given as rows of forces (``dim`` values) or wrenches (3 or 6 values),
    each scaled to unit Euclidean norm: shape (K, 3 or 6)."""
    size = wrench_size(dim)
    need = (f"needs 1 to {MAX_DIRECTIONS} rows, each of {dim} (force) or {size} (force and "
            "moment) numbers")
    try:
        rows = [np.asarray(r, float).reshape(-1) for r in rows]
    except (TypeError, ValueError):
        raise InputError(field, need) from None
    if not 1 <= len(rows) <= MAX_DIRECTIONS or any(len(r) not in (dim, size) for r in rows):
        raise InputError(field, need)
    w = np.array([np.concatenate([r, np.zeros(size - len(r))]) for r in rows])
    if not np.all(np.isfinite(w)):
        raise InputError(field, "has a value that is not a finite number")
    norm = np.linalg.norm(w, axis=1)
    if np.any(norm == 0.0):
        raise InputError(field, f"row {int(np.argmin(norm)) + 1} is zero (a wrench needs a "
                         "direction)")
    return w / norm[:, None]


def read_wrenches(path, dim: int) -> np.ndarray:
    """Task wrenches from a file (:func:`unit_wrenches`): TOML ``wrenches = [[...], ...]`` or
    CSV, one row per wrench (lines starting with ``#`` and a header of names skipped)."""
    from pathlib import Path

    from reachbot.scenario.loader import parse_toml, read_text

    field = "--wrenches"
    toml = Path(path).suffix.lower() == ".toml"
    try:
        text = read_text(path, what="wrench", error=InputError)
        data = (parse_toml(text, f" in {Path(path).name}", error=InputError,
                           what="wrench file") if toml else None)
    except InputError as exc:
        raise InputError(field, exc.reason) from None
    if toml:
        if not isinstance(data, dict) or "wrenches" not in data:
            raise InputError(field, "a TOML wrench file needs wrenches = [[...], ...]")
        return unit_wrenches(data["wrenches"], dim, field)
    rows = []
    for line in text.splitlines():
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        cells = [c.strip() for c in s.split(",")]
        try:
            rows.append([float(c) for c in cells])
        except ValueError:
            if rows:
                raise InputError(field, f"line {line!r} is not a row of numbers") from None
            continue                                   # a header
        if len(rows) > MAX_DIRECTIONS:
            break
    return unit_wrenches(rows, dim, field)


def cone_rows(normals, mu: float, adhesion: float, dim: int):
    """Linear grip cones over the tips' forces on the world ``w`` (the rock's force on the tip
    is ``-w``): ``D_i w_i <= h_i``, ``D`` shape (m, F, dim) and ``h`` (m, F), N (module notes)."""
    n = np.asarray(normals, float).reshape(-1, dim)
    if dim == 2:
        from reachbot.model.gripper import cone_faces

        D = np.array([np.reshape(cone_faces(float(a), float(b), float(mu)), (2, 2)) for a, b in n])
        h = np.full((len(n), 2), mu * adhesion)
        return -D, h
    from reachbot.control.distribution3d import cone_tangents

    mu_in = mu * math.cos(math.pi / CONE_FACES)
    ang = 2.0 * math.pi * np.arange(CONE_FACES) / CONE_FACES
    D = np.zeros((len(n), CONE_FACES, 3))
    for i, v in enumerate(n):
        t = np.asarray(cone_tangents(float(v[0]), float(v[1]), float(v[2])), float)
        nn, e1, e2 = t[:3], t[3:6], t[6:9]
        d = np.cos(ang)[:, None] * e1 + np.sin(ang)[:, None] * e2       # (F, 3)
        D[i] = d - mu_in * nn                                          # on x = -w
    return -D, np.full((len(n), CONE_FACES), mu_in * adhesion)


@dataclass
class StanceLP:
    """The linear model of a stance over ``x = (w_0, ..., w_{m-1}, s)``.

    Attributes
    ----------
    anchors : tuple of int
        The anchor of each boom.
    pose : numpy.ndarray
    q : numpy.ndarray, shape (m, n_joints)
    tips : numpy.ndarray, shape (m, dim)
    normals : numpy.ndarray, shape (m, dim)
    A, b : numpy.ndarray
        Equilibrium ``A[:, :-1] w = b`` (the last column is the task wrench's, set per
        direction), shape (dim + n_mom, dim m + 1).
    G, h : numpy.ndarray
        ``G x <= h``: efforts, Euler loads and grip cones.
    E, e0 : numpy.ndarray
        Efforts ``E x + e0``, shape (m n_joints,).
    """

    anchors: tuple
    pose: np.ndarray
    q: np.ndarray
    tips: np.ndarray
    normals: np.ndarray
    A: np.ndarray
    b: np.ndarray
    G: np.ndarray
    h: np.ndarray
    E: np.ndarray
    e0: np.ndarray

    def task_column(self, direction, point) -> np.ndarray:
        """:func:`task_column` at this stance's pose."""
        return task_column(self.pose, direction, point, self.tips.shape[1])


def task_column(pose, direction, point, dim: int) -> np.ndarray:
    """The equilibrium column of a unit task wrench ``(f, tau)`` at ``point`` (``C_w``) on a
    body at ``pose``: ``(f, (p - c) x f + tau)``, shape (n_eq,) (it depends on no anchor)."""
    d = np.asarray(direction, float)
    f = d[:dim]
    c = np.asarray(pose, float)[:dim]
    mom = _moment_rows(np.asarray(point, float) - c, dim) @ f + d[dim:]
    return np.concatenate([f, np.atleast_1d(mom)])


def stance_lp(robot: Robot, pose, anchor_points, normals, anchors=(), gripper=None,
              section=None) -> StanceLP | None:
    """The :class:`StanceLP` of booms on ``anchor_points`` (shape (m, dim), one per boom) at
    ``pose``; None when a boom cannot reach its point (joint ranges)."""
    q, ok = inverse(robot, pose, anchor_points)
    if not ok.all():
        return None
    st = stance(robot, pose, q, 0, np.eye(robot.dim)[-1], section)
    A, b, E, e0 = _model(st)
    dim, m = robot.dim, robot.n_limbs
    n_eq = dim + (1 if dim == 2 else 3)
    A, b = A[:n_eq].copy(), b[:n_eq].copy()
    G, h = _effort_rows(st, E, e0, revolute_free=False)
    if gripper is not None:
        D, hc = cone_rows(normals, gripper.mu, gripper.adhesion, dim)
        F = D.shape[1]
        Gc = np.zeros((m * F, A.shape[1]))
        for i in range(m):
            Gc[F * i:F * i + F, dim * i:dim * i + dim] = D[i]
        G, h = np.vstack([G, Gc]), np.concatenate([h, hc.reshape(-1)])
    return StanceLP(tuple(int(a) for a in anchors), np.asarray(pose, float), q, st.tips,
                    np.asarray(normals, float), A, b, G, h, E, e0)


def capacity(lp: StanceLP, direction, point, duals: bool = False):
    """The largest ``s`` of the unit task wrench ``direction`` at ``point`` (module notes), N
    (N m for a moment); ``-inf`` where the stance cannot even hold the body, :data:`PULL_CAP`
    where nothing limits it. ``duals``: also HiGHS's marginals of the equilibrium rows (shape
    (n_eq,); None where infeasible), the multipliers of the search's bound."""
    from scipy.optimize import linprog

    A = lp.A.copy()
    A[:, -1] = lp.task_column(direction, point)
    n_x = A.shape[1]
    c = np.zeros(n_x)
    c[-1] = -1.0
    bounds = [(None, None)] * (n_x - 1) + [(0.0, PULL_CAP)]
    res = linprog(c, A_ub=lp.G, b_ub=lp.h, A_eq=A, b_eq=lp.b, bounds=bounds, method="highs")
    if res.status == 2:
        return (-math.inf, None) if duals else -math.inf
    if res.status != 0:
        raise RuntimeError(f"task wrench LP failed: {res.message}")
    if duals:
        return float(res.x[-1]), np.asarray(res.eqlin.marginals, float)
    return float(res.x[-1])


def least_wrench(lp: StanceLP, directions, point, stop_below: float = -math.inf, order=None,
                 duals: list | None = None):
    """The least :func:`capacity` over ``directions`` (shape (K, 3 or 6)) and every direction's
    capacity (NaN for those not computed).

    ``stop_below``: stop at the first capacity at or below it (the search's incumbent; the
    value returned is then only an upper bound of the least); ``order``: the directions' order
    of evaluation (default as given); ``duals``: a list that receives ``(k, marginals)`` of
    every direction LP solved (:func:`capacity`).

    Returns
    -------
    (float, numpy.ndarray, bool)
        The least capacity, the capacities (shape (K,)) and whether every one was computed.
    """
    dirs = np.asarray(directions, float)
    out = np.full(len(dirs), np.nan)
    best = math.inf
    for k in (range(len(dirs)) if order is None else order):
        if duals is None:
            v = capacity(lp, dirs[k], point)
        else:
            v, y = capacity(lp, dirs[k], point, duals=True)
            if y is not None:
                duals.append((int(k), y))
        out[k] = v
        best = min(best, v)
        if best <= stop_below:
            return best, out, False
    return best, out, True


__all__ = ["CONE_FACES", "DEFAULT_DIRECTIONS", "MAX_DIRECTIONS", "StanceLP", "capacity",
           "cone_rows", "least_wrench", "read_wrenches", "stance_lp", "task_column", "task_directions",
           "unit_wrenches", "wrench_size"]
