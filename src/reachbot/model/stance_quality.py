"""Stance quality: how much a stance (a body pose and its anchored grips) can resist and hold.

Foundations for a stance planner (issue 9). Every function is written against the grasp map
``H`` (``w = H x``, :mod:`reachbot.model.grasp`) and the per-contact effort maps
``tau_i = J_i^T x_i``; the wrench dimension ``d`` is ``H.shape[0]`` (3 in the plane), so the same
programs serve a 3D robot (``d = 6``) given its maps.

- :func:`wrench_capability`: radius of the largest ball of disturbance wrenches (Euclidean norm of
  ``(f_x, f_y, m_z / L)``) that the stance resists within its actuator and tension limits.
  *Exact*, not a polytope approximation: each contact's admissible forces form a box in its
  boom frame (``|f_b| <= F``, ``|tau| <= T``, tension ``<= t_max``), so the resistible wrench set
  is a zonotope whose facet normals are the cross products of generator pairs; the radius is the
  least facet distance from the origin.
- :func:`least_task_wrench`: the largest multiple of each signed basis wrench the stance resists
  (``2 d`` directions: ``+-f_x, +-f_y, +-m_z`` in the plane; the 12 directions
  ``+-f_x +-f_y +-f_z +-m_x +-m_y +-m_z`` of reachbot_manipulation in 3D, of which the plane keeps
  the in-plane six, the out-of-plane ones being carried by the plane itself), with tensions only
  (``0 <= t_i <= t_max``) or the full boom efforts; linear programs (HiGHS).
- :func:`grip_success_probability`: the probability that no grip fails, maximised over the
  tension distributions that hold a required wrench (a convex program, SLSQP).
- :func:`least_fos`: least boom factor of safety of a tension distribution
  (:func:`reachbot.model.structure.boom_fos`).

Kept in :mod:`reachbot.model` (not :mod:`reachbot.analysis`) because these are properties of a
stance computed from the model alone, before and without a simulation: the planner calls them.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
from scipy.optimize import linprog, minimize
from scipy.special import log_ndtr, ndtr, ndtri

from reachbot.model.statics import grasp_map, tension_directions
from reachbot.model.structure import boom_fos


def boom_frames(pose, corners, grips):
    """Boom axes ``u_i`` (shoulder to grip), lateral axes ``u_perp`` and lengths ``b_i``."""
    x, y, phi = pose
    c, s = math.cos(phi), math.sin(phi)
    corners = np.asarray(corners, float).reshape(-1, 2)
    grips = np.asarray(grips, float).reshape(-1, 2)
    sh = np.stack([x + c * corners[:, 0] - s * corners[:, 1],
                   y + s * corners[:, 0] + c * corners[:, 1]], axis=1)
    d = grips - sh
    b = np.hypot(d[:, 0], d[:, 1])
    u = d / b[:, None]
    return u, np.stack([-u[:, 1], u[:, 0]], axis=1), b


def _contact_boxes(pose, corners, grips, force_limit, torque_limit, t_max):
    """Per contact: its box of admissible forces ``x_i = a u + c u_perp``, a in [a_lo, a_hi]
    (tension ``u . x``), c in [-T/b, T/b]. Returns (u, u_perp, a_lo, a_hi, c_hi)."""
    u, up, b = boom_frames(pose, corners, grips)
    a_hi = np.full(len(b), float(force_limit))
    if t_max is not None:
        a_hi = np.minimum(a_hi, float(t_max))
    a_lo = np.full(len(b), -float(force_limit))
    c_hi = float(torque_limit) / b
    return u, up, a_lo, a_hi, c_hi


def wrench_capability(pose, corners, grips, force_limit, torque_limit, t_max=None,
                      length_scale=1.0, details=False):
    """Largest ``r`` such that every disturbance ``w`` with ``||(f_x, f_y, m_z / L)||_2 <= r`` is
    resisted: some ``x`` with ``H x = -w``, ``|f_b| <= F``, ``|tau| <= T``, tension ``<= t_max``.

    Exact (no direction sampling): the resistible set ``-H(X)`` is a zonotope (``X`` a product of
    boxes); ``r`` is its least facet distance from the origin in the scaled coordinates, zero if
    the origin is not inside (rank-deficient stance, or a ``t_max`` below zero).

    Parameters
    ----------
    pose : (3,) body pose; corners : (n, 2) body frame; grips : (n, 2) ``C_w``.
    force_limit, torque_limit : float
        ``F`` (N) and ``T`` (N m).
    t_max : float or None
        Tension limit (N); None: only ``F`` bounds the tension.
    length_scale : float
        ``L`` (m) that makes a moment comparable with a force.
    details : bool
        Also return the unit direction (scaled coordinates) of the least facet normal: the
        disturbance direction resisted least.

    Returns
    -------
    float, N (or ``(float, numpy.ndarray)`` with ``details``).
    """
    h = grasp_map(pose, grips)
    u, up, a_lo, a_hi, c_hi = _contact_boxes(pose, corners, grips, force_limit, torque_limit,
                                             t_max)
    scale = np.diag([1.0, 1.0, 1.0 / float(length_scale)])
    hs = scale @ h
    gens, centre = [], np.zeros(3)
    for i in range(len(u)):
        g = hs[:, 2 * i:2 * i + 2]
        ga, gc = g @ u[i], g @ up[i]
        centre -= ga * 0.5 * (a_lo[i] + a_hi[i])       # resistible set is -H(X)
        gens.append(ga * 0.5 * (a_hi[i] - a_lo[i]))
        gens.append(gc * c_hi[i])
    gens = np.array(gens)
    return _zonotope_inradius(centre, gens, details)


def _zonotope_inradius(centre, gens, details=False):
    """Least distance from the origin to the facets of ``{centre + G^T s : |s|_inf <= 1}``
    (``gens`` rows are generators, ``d`` columns); negative distances clip to zero."""
    d = gens.shape[1]
    gscale = float(np.max(np.linalg.norm(gens, axis=1), initial=0.0))
    best, arg = math.inf, np.zeros(d)
    if gscale == 0.0 or np.linalg.matrix_rank(gens, tol=1e-9 * gscale) < d:
        return (0.0, arg) if details else 0.0
    for sub in itertools.combinations(range(len(gens)), d - 1):
        m = gens[list(sub)]
        # normal of the hyperplane spanned by d-1 generators (generalised cross product)
        _, sv, vt = np.linalg.svd(m)
        if sv[-1] < 1e-9 * gscale:
            continue
        n = vt[-1]
        support = np.sum(np.abs(gens @ n))
        for sgn in (1.0, -1.0):
            dist = support + sgn * float(n @ centre)  # h(sgn n) = sgn n.c + sum |n.g|
            if dist < best:
                best, arg = dist, sgn * n
    r = max(0.0, float(best))
    return (r, arg) if details else r


def wrench_capabilities(poses, corners, grips, force_limit, torque_limit, length_scale=1.0):
    """:func:`wrench_capability` (no tension limit) of one set of booms at many body poses.

    The same exact zonotope inradius, vectorised: the generators of boom i at a pose are
    ``F H_i u_i`` and ``(T / b_i) H_i u_perp_i`` (scaled by ``diag(1, 1, 1/L)``), the box of
    admissible efforts is centred on zero, and the radius is the least over generator pairs of
    ``sum_l |n . g_l|`` with ``n`` their unit cross product.

    Parameters
    ----------
    poses : array_like, shape (K, 3)
        Body poses ``(x, y, phi)``, m and rad.
    corners : numpy.ndarray, shape (m, 2)
        Shoulders of the holding booms, body frame, m.
    grips : numpy.ndarray, shape (m, 2)
        Their grip points, ``C_w``, m.
    force_limit, torque_limit : float
        N and N m.
    length_scale : float
        m.

    Returns
    -------
    numpy.ndarray, shape (K,)
        N; zero where the booms cannot resist every wrench direction.
    """
    p = np.asarray(poses, float).reshape(-1, 3)
    corners = np.asarray(corners, float).reshape(-1, 2)
    grips = np.asarray(grips, float).reshape(-1, 2)
    c, s = np.cos(p[:, 2:3]), np.sin(p[:, 2:3])
    sx = p[:, 0:1] + c * corners[:, 0] - s * corners[:, 1]
    sy = p[:, 1:2] + s * corners[:, 0] + c * corners[:, 1]
    dx, dy = grips[:, 0] - sx, grips[:, 1] - sy
    b = np.hypot(dx, dy)
    ux, uy = dx / b, dy / b
    rx, ry = grips[:, 0] - p[:, 0:1], grips[:, 1] - p[:, 1:2]
    inv_l = 1.0 / float(length_scale)
    lat = float(torque_limit) / b
    ten = np.stack([ux, uy, (rx * uy - ry * ux) * inv_l], -1) * float(force_limit)
    side = np.stack([-uy, ux, (rx * ux + ry * uy) * inv_l], -1) * lat[..., None]
    gens = np.concatenate([ten, side], axis=1)               # (K, 2m, 3)
    j, k = np.triu_indices(gens.shape[1], 1)
    n = np.cross(gens[:, j], gens[:, k])                      # (K, P, 3)
    norm = np.linalg.norm(n, axis=-1)
    gscale = np.max(np.linalg.norm(gens, axis=-1), axis=1)    # (K,)
    good = norm > 1e-9 * gscale[:, None] ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        n = n / norm[..., None]
    support = np.sum(np.abs(np.einsum("kpd,kld->kpl", n, gens)), axis=-1)
    support = np.where(good, support, np.inf)
    r = np.min(support, axis=1)
    return np.where(np.isfinite(r), np.maximum(r, 0.0), 0.0)


_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(48)


def grip_hold_probability(load_n, load_t, mu_n, sigma_n, mu_t, sigma_t):
    """Probability that a grip holds a load under the ellipsoidal strength model.

    The grip holds while ``(L_n / S_n)^2 + (L_t / S_t)^2 <= 1`` with independent strengths
    ``S_n ~ N(mu_n, sigma_n)`` (normal, pull-out) and ``S_t ~ N(mu_t, sigma_t)`` (transverse)
    (:func:`reachbot.model.gripper.strength_utilisation`); a strength drawn at or below zero
    holds no load along its axis. With both loads non-zero,

        P = int_{S_t > L_t} Phi((mu_n - L_n / sqrt(1 - (L_t / S_t)^2)) / sigma_n) dF(S_t),

    integrated by Gauss-Legendre quadrature (48 nodes) in ``u = F(S_t)`` over ``[F(L_t), 1]``,
    where the integrand is smooth.

    Parameters
    ----------
    load_n, load_t : array_like
        Pull-out load along the anchor normal and transverse load magnitude, N (``>= 0``).
    mu_n, sigma_n, mu_t, sigma_t : array_like
        Strength means and standard deviations, N (``sigma > 0``); all broadcast together.

    Returns
    -------
    numpy.ndarray
        Probabilities in ``[0, 1]``, the broadcast shape.
    """
    ln, lt, mn, sn, mt, st = np.broadcast_arrays(*(np.asarray(v, float) for v in
                                                   (load_n, load_t, mu_n, sigma_n, mu_t, sigma_t)))
    only_n = np.where(ln > 0.0, ndtr((mn - ln) / sn), 1.0)
    only_t = np.where(lt > 0.0, ndtr((mt - lt) / st), 1.0)
    u0 = ndtr((lt - mt) / st)[..., None]
    x = 0.5 * (_GL_NODES + 1.0)                               # nodes on [0, 1]
    u = u0 + (1.0 - u0) * x
    s_t = mt[..., None] + st[..., None] * ndtri(np.clip(u, 0.0, 1.0 - 1e-16))
    with np.errstate(divide="ignore", invalid="ignore"):
        q = np.clip(1.0 - (lt[..., None] / s_t) ** 2, 0.0, 1.0)
        need = np.where(q > 0.0, ln[..., None] / np.sqrt(q), np.inf)
    inner = ndtr((mn[..., None] - need) / sn[..., None])
    both = (1.0 - u0[..., 0]) * 0.5 * np.sum(_GL_WEIGHTS * inner, axis=-1)
    out = np.where(lt <= 0.0, only_n, np.where(ln <= 0.0, only_t, both))
    return np.clip(out, 0.0, 1.0)


def grip_risk(load_n, load_t, strength) -> np.ndarray:
    """``-sum log P(grip holds)`` over the grips of each stance, nats (the planner's ``risk``).

    Parameters
    ----------
    load_n, load_t : array_like
        Pull-out and transverse load of each grip, N, shape (K, m) (K stances or poses, m grips).
    strength : array_like
        ``(mu_n, sigma_n, mu_t, sigma_t)`` of each grip's anchor, N, shape (m, 4).

    Returns
    -------
    numpy.ndarray
        Shape (K,); ``inf`` where some grip cannot hold (probability 0). Independent anchors:
        the probability that no grip fails is ``exp(-risk)``
        (:func:`grip_hold_probability` per grip).
    """
    st = np.asarray(strength, float).reshape(-1, 4)
    prob = grip_hold_probability(load_n, load_t, st[:, 0], st[:, 1], st[:, 2], st[:, 3])
    with np.errstate(divide="ignore"):
        return -np.sum(np.log(prob), axis=-1)


def _basis_directions(d):
    """The 2d signed basis wrenches, ordered +e_0, -e_0, +e_1, ..."""
    e = np.eye(d)
    return np.array([s * e[k] for k in range(d) for s in (1.0, -1.0)])


def least_task_wrench(pose, corners, grips, t_max, force_limit=None, torque_limit=None,
                      efforts=False):
    """Least resisted signed basis wrench and the largest multiple of each.

    For each signed basis direction ``e`` of the wrench space (dimension from the grasp map:
    6 directions in the plane, 12 in 3D) the largest ``s >= 0`` such that the stance resists
    ``w = s e``:

    - ``efforts=False`` (tension members): ``A t = -s e``, ``0 <= t_i <= t_max`` with ``A`` the
      tension map (:func:`reachbot.model.statics.tension_directions`);
    - ``efforts=True``: contact forces ``H x = -s e`` within ``|f_b| <= F``, ``|tau| <= T`` and
      tension ``<= t_max`` (``t_max`` may be None).

    Returns
    -------
    (float, numpy.ndarray)
        The least multiple (N, or N m for a moment direction) and all 2d multiples
        (``+f_x, -f_x, +f_y, -f_y, +m_z, -m_z``); ``inf`` for an unbounded direction.
    """
    if efforts:
        h = grasp_map(pose, grips)
        u, up, a_lo, a_hi, c_hi = _contact_boxes(pose, corners, grips, force_limit,
                                                 torque_limit, t_max)
        # variables per contact (a_i, c_i): x_i = a_i u_i + c_i u_perp_i
        n = len(u)
        m = np.zeros((h.shape[0], 2 * n))
        for i in range(n):
            g = h[:, 2 * i:2 * i + 2]
            m[:, 2 * i], m[:, 2 * i + 1] = g @ u[i], g @ up[i]
        bounds = [b for i in range(n) for b in ((a_lo[i], a_hi[i]), (-c_hi[i], c_hi[i]))]
    else:
        m = tension_directions(pose, corners, grips)
        bounds = [(0.0, float(t_max))] * m.shape[1]
    dirs = _basis_directions(m.shape[0])
    vals = np.array([_ray_lp(m, bounds, -e) for e in dirs])
    return float(vals.min()), vals


def _ray_lp(m, bounds, e):
    """max s s.t. m z = s e, z within bounds, s >= 0 (0 if infeasible)."""
    k = m.shape[1]
    c = np.zeros(k + 1)
    c[-1] = -1.0
    a_eq = np.hstack([m, -e[:, None]])
    res = linprog(c, A_eq=a_eq, b_eq=np.zeros(m.shape[0]), bounds=list(bounds) + [(0, None)],
                  method="highs")
    if res.status == 3:
        return math.inf
    if res.status != 0:
        return 0.0
    return float(res.x[-1])


def _log_survival(t, mu, sigma):
    return float(np.sum(log_ndtr((mu - t) / sigma)))


def grip_success_probability(pose, corners, grips, strengths, t_max, wrench=None, normals=None,
                             t_min=0.0):
    """Probability that no grip fails, maximised over tension distributions.

    Grip i fails when its load exceeds its pull strength ``S_i ~ N(mu_i, sigma_i)`` (independent);
    the load is the boom tension ``T_i`` (``normals=None``) or its component along the anchor's
    outward normal, ``T_i max(0, -n_i . u_i)`` (``normals``, shape (n, 2), out of the wall). The
    program ``max sum_i log Phi((mu_i - load_i) / sigma_i)`` s.t. ``A t = wrench`` (the body held:
    default zero), ``t_min <= t_i <= t_max`` is convex (``log Phi`` is concave); SLSQP from the
    feasible start of a linear program.

    Parameters
    ----------
    strengths : array_like, shape (n, 2)
        ``(mu_i, sigma_i)`` of each held anchor's normal strength, N (``sigma > 0``).
    wrench : array_like, shape (d,), optional
        The wrench the tensions must give the body (default zero).
    t_min : float
        Pretension floor, N (default 0: with a zero wrench the booms may then go slack, and the
        probability is that of unloaded grips).

    Returns
    -------
    (float, numpy.ndarray)
        The probability and the tensions (N); ``(0.0, None)`` where no tension set holds.
    """
    a = tension_directions(pose, corners, grips)
    n = a.shape[1]
    st = np.asarray(strengths, float).reshape(n, 2)
    mu, sigma = st[:, 0], st[:, 1]
    w = np.zeros(a.shape[0]) if wrench is None else np.asarray(wrench, float)
    k = np.ones(n)
    if normals is not None:
        u, _, _ = boom_frames(pose, corners, grips)
        k = np.maximum(0.0, -np.sum(np.asarray(normals, float) * u, axis=1))
    lo, hi = float(t_min), float(t_max)
    # feasible start: the tensions with the most room, max s s.t. A t = w, lo + s <= t <= hi - s
    c = np.zeros(n + 1)
    c[-1] = -1.0
    a_ub = np.vstack([np.hstack([-np.eye(n), np.ones((n, 1))]),
                      np.hstack([np.eye(n), np.ones((n, 1))])])
    b_ub = np.concatenate([np.full(n, -lo), np.full(n, hi)])
    res = linprog(c, A_ub=a_ub, b_ub=b_ub, A_eq=np.hstack([a, np.zeros((a.shape[0], 1))]),
                  b_eq=w, bounds=[(lo, hi)] * n + [(0, None)], method="highs")
    if res.status != 0:
        return 0.0, None
    t0 = res.x[:n]

    def f(t):
        return -_log_survival(k * t, mu, sigma)

    def grad(t):
        z = (mu - k * t) / sigma
        # d log Phi(z) / dz = phi(z) / Phi(z), computed in logs for large |z|
        ratio = np.exp(-0.5 * z * z - 0.5 * math.log(2 * math.pi) - log_ndtr(z))
        return ratio * k / sigma

    cons = [{"type": "eq", "fun": lambda t: a @ t - w, "jac": lambda t: a}]
    out = minimize(f, t0, jac=grad, bounds=[(lo, hi)] * n, constraints=cons,
                   method="SLSQP", options={"ftol": 1e-12, "maxiter": 200})
    t = out.x
    if not (np.all(np.isfinite(t)) and np.max(np.abs(a @ t - w), initial=0.0) <= 1e-6
            * (1.0 + float(t_max))) or f(t) > f(t0):
        t = t0
    t = np.clip(t, lo, hi)
    return float(math.exp(-f(t))), t


def least_fos(pose, corners, grips, tensions, section, laterals=None):
    """Least factor of safety of the booms carrying ``tensions`` (N; laterals N, default 0).

    Parameters
    ----------
    section : reachbot.model.structure.BoomSection

    Returns
    -------
    (float, int, int)
        ``(fos, mode, boom)``: :func:`reachbot.model.structure.boom_fos` of the weakest boom
        (``inf``, mode 0, -1 if none is loaded).
    """
    _, _, b = boom_frames(pose, corners, grips)
    t = np.asarray(tensions, float)
    lat = np.zeros_like(t) if laterals is None else np.asarray(laterals, float)
    best, mode, which = math.inf, 0, -1
    args = section.fos_args()
    for i in range(len(b)):
        f, md = boom_fos(float(b[i]), float(t[i]), float(lat[i]), *args)
        if f < best:
            best, mode, which = f, int(md), i
    return float(best), mode, which


def planned_stance_quality(scenario, length_scale: float = 1.0) -> list[dict]:
    """Quality of the planned stances of a scenario: the start, and each body waypoint at its
    first intermediate target (``metrics.json`` ``stance.quality``).

    Per stance: ``waypoint`` (0: the start), ``anchors``, ``pose``, ``wrench_capability``
    (:func:`wrench_capability` with the robot's ``prismatic_force_limit`` and
    ``revolute_torque_limit``, no further tension limit, ``L = length_scale``, N) and
    ``grip_success_probability`` (:func:`grip_success_probability` on the anchors' normal
    strengths, the body held at zero wrench, tensions from the controller's pretension floor,
    0 under ``"pinv"``, up to the larger of it and the prismatic force limit; None without
    ``world.anchor_strength``).
    """
    from reachbot.planning.feasibility import planned_stances

    robot = scenario.robot
    corners = robot.shoulders()
    anchors = np.asarray(scenario.world.anchors, float)
    strength = scenario.world.anchor_strength
    ctl = scenario.controller
    t_min = float(ctl.pretension) if ctl.distribution == "pretension" else 0.0
    t_max = max(float(robot.prismatic_force_limit), t_min)
    out = []
    for _, number, grasp, poses in planned_stances(scenario):
        pose = np.asarray(poses[0], float)
        grips = anchors[grasp]
        entry = {"waypoint": int(number), "anchors": [int(a) for a in grasp],
                 "pose": [float(v) for v in pose],
                 "wrench_capability": float(wrench_capability(
                     pose, corners, grips, robot.prismatic_force_limit,
                     robot.revolute_torque_limit, None, length_scale)),
                 "grip_success_probability": None}
        if strength is not None:
            st = np.asarray(strength, float)[grasp][:, :2]
            p, _ = grip_success_probability(pose, corners, grips, st, t_max, t_min=t_min)
            entry["grip_success_probability"] = p
        out.append(entry)
    return out
