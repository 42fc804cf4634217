"""Checks that a 3D scenario can be carried out, each failure one line naming the field.

- **Anchors on the surface**: every anchor within :data:`reachbot.scenario.spatial.
  ANCHOR_TOLERANCE` of the terrain.
- **Reach**: every anchored boom's joints (azimuth, elevation, length) within their ranges at
  the start, at every intermediate body target, and, for an end-effector move, along its tip
  path from the pose it starts at.
- **No boom through the terrain**: the segment from each shoulder to its grip (the last 5 cm at
  the grip excepted) and the moving tip's straight path (5 cm at each end excepted) cross no
  triangle of the mesh.
- **No boom through another**: no two anchored booms, and along an end-effector move no point of
  the moving boom's sweep (shoulder to each point of the tip's path), come closer than twice the
  section's envelope radius (:mod:`reachbot.model.clearance`): solid booms cannot pass through
  each other.
- **Holding against gravity**: at every intermediate body target and during every end-effector
  move (with the moving end-effector's weight on its boom), some contact forces of the anchored
  booms balance gravity within every joint's effort limit (a linear program; the ``pinv``
  forces are tried first); and the moving boom's own joints can hold its end-effector's weight
  (``J^T m_e g``) along the tip path.

The paper's ``H^dagger`` may use more of a limit than the best distribution; how much, at every
planned stance, is reported by :func:`hold_report` (not refused).
"""

from __future__ import annotations

import numpy as np

from reachbot.errors import ScenarioError
from reachbot.model import clearance, se3
from reachbot.model.rotations import quat_to_matrix
from reachbot.planning.feasibility import check_body_clear, check_failure, check_pulls
from reachbot.planning.waypoints import BODY, PULL, plan_waypoints

#: Boom length at the grip not tested against the terrain, m (anchors sit on or just in it).
GRIP_SKIP = 0.05
#: Effort use above which holding counts as impossible (1: the limit itself).
HOLD_LIMIT = 1.0


def _fmt(p) -> str:
    return "(" + ", ".join(f"{v:.3f}" for v in p) + ") m"


def _joints(p, R, arrays, i, point):
    return se3.joints_of(p, R, arrays["shoulders"][i], arrays["axes"][i], point)


def _reach_problem(q, ranges) -> str | None:
    names = ("azimuth", "elevation", "length")
    units = ("rad", "rad", "m")
    for j in range(3):
        lo, hi = ranges[j]
        if not lo - 1e-9 <= q[j] <= hi + 1e-9:
            return f"its {names[j]} would be {q[j]:.3f} {units[j]}, outside [{lo:g}, {hi:g}]"
    return None


def _efforts_matrix(p, R, arrays, booms, points):
    """Rows mapping the stacked contact forces to the stacked efforts ``-J_i^T x_i``."""
    m = len(booms)
    E = np.zeros((3 * m, 3 * m))
    for k, (i, pt) in enumerate(zip(booms, points)):
        J = se3.boom_jacobian(R, arrays["axes"][i], _joints(p, R, arrays, i, pt))
        E[3 * k:3 * k + 3, 3 * k:3 * k + 3] = -J.T
    return E


def hold_use(p, R, arrays, booms, points, wrench):
    """Effort use of holding a wrench: by ``H^dagger`` and by the best distribution.

    Parameters
    ----------
    p : array_like, shape (3,)
    R : array_like, shape (3, 3)
    arrays : dict
        :func:`reachbot.simulation.model.robot_arrays`.
    booms : sequence of int
        The anchored booms.
    points : array_like, shape (m, 3)
        Their grips.
    wrench : array_like, shape (6,)
        The wrench the contacts must produce on the body, ``C_w`` (to hold it against gravity:
        ``(-m g, 0)``).

    Returns
    -------
    (float, float, float)
        Largest ``|effort| / limit`` over the anchored joints with the ``pinv`` forces, with the
        ``weighted`` distribution, and the least such largest ratio over every distribution (a
        linear program, HiGHS); ``inf`` if no contact forces give the wrench.
    """
    from scipy.optimize import linprog

    from reachbot.control.spatial import weighted_efforts_reference

    points = np.asarray(points, float)
    H = se3.world_grasp_map(p, points)
    E = _efforts_matrix(p, R, arrays, booms, points)
    lim = np.concatenate([arrays["limits"][i] for i in booms])
    x = np.linalg.pinv(H) @ np.asarray(wrench, float)
    if not np.allclose(H @ x, wrench, atol=1e-9 * max(1.0, np.abs(wrench).max())):
        return np.inf, np.inf, np.inf
    u_pinv = float(np.max(np.abs(E @ x) / lim))
    if u_pinv <= 1e-12:
        return u_pinv, u_pinv, u_pinv
    Js = [-E[3 * k:3 * k + 3, 3 * k:3 * k + 3].T for k in range(len(booms))]
    tau_w = weighted_efforts_reference(H, Js, arrays["limits"][list(booms)], wrench)
    u_weighted = float(np.max(np.abs(tau_w).ravel() / lim))
    n = 3 * len(booms)
    # variables (x, t): minimise t subject to H x = w, |E x| <= t lim
    c = np.zeros(n + 1)
    c[-1] = 1.0
    A_ub = np.vstack([np.hstack([E, -lim[:, None]]), np.hstack([-E, -lim[:, None]])])
    res = linprog(c, A_ub=A_ub, b_ub=np.zeros(2 * n), A_eq=np.hstack([H, np.zeros((6, 1))]),
                  b_eq=wrench, bounds=[(None, None)] * n + [(0, None)], method="highs")
    u_best = float(res.x[-1]) if res.status == 0 else np.inf
    return u_pinv, u_weighted, min(u_best, u_pinv, u_weighted)


def _gravity_wrench(scenario, p, tip=None):
    g = np.asarray(scenario.world.gravity, float)
    w = np.concatenate([-scenario.robot.body_mass * g, np.zeros(3)])
    if tip is not None:       # the moving end-effector's weight, carried by its boom
        fe = scenario.robot.end_effector_mass * g
        w -= np.concatenate([fe, np.cross(np.asarray(tip) - p, fe)])
    return w


def _segments_hit(terrain, P0, P1, skip_end):
    from reachbot.model.mesh import segments_hit

    return segments_hit(np.ascontiguousarray(P0, float), np.ascontiguousarray(P1, float),
                        *terrain.accel, skip_end)


#: The body box's 12 edges, as pairs of its corners (corner ``k`` has the signs of the bits
#: of ``k`` along body x, y, z).
_BOX_EDGES = np.array([(a, a | (1 << axis)) for a in range(8) for axis in range(3)
                       if not a & (1 << axis)])


def _box_corners(p, R, size) -> np.ndarray:
    """Corners of the body box at positions ``p`` (shape (K, 3), m) and attitudes ``R`` (shape
    (K, 3, 3), body to world), world frame: shape (K, 8, 3), m."""
    signs = np.array([[1 if k & (1 << axis) else -1 for axis in range(3)] for k in range(8)],
                     float)
    local = 0.5 * signs * np.asarray(size, float)                      # (8, 3)
    return p[:, None, :] + np.einsum("kij,cj->kci", R, local)


def terrain_obstacle(scenario, terrain):
    """The terrain as the obstacle of the body box (``robot.body_size``), for
    :func:`reachbot.planning.feasibility.check_body_clear`: along a path of poses (shape
    (K, 7)), the body meets it where an edge of the box at a pose, a corner's straight path
    from one pose to the next or a piece of the centre's path crosses a triangle of the mesh.

    Returns
    -------
    reachbot.planning.feasibility._Obstacles
    """
    from reachbot.planning.feasibility import _Obstacles

    size = scenario.robot.body_size

    def meets(path):
        R = np.array([quat_to_matrix(q) for q in path[:, 3:7]])
        corners = _box_corners(path[:, :3], R, size)                       # (K, 8, 3)
        a = [corners[:, _BOX_EDGES[:, 0]].reshape(-1, 3)]
        b = [corners[:, _BOX_EDGES[:, 1]].reshape(-1, 3)]
        rows = [np.repeat(np.arange(len(path)), len(_BOX_EDGES))]
        if len(path) > 1:
            a += [corners[:-1].reshape(-1, 3), path[:-1, :3]]
            b += [corners[1:].reshape(-1, 3), path[1:, :3]]
            rows += [np.repeat(np.arange(1, len(path)), 8), np.arange(1, len(path))]
        hits = _segments_hit(terrain, np.vstack(a), np.vstack(b), 0.0)
        if not (hits >= 0).any():
            return None
        j = int(np.argmax(hits >= 0))
        return (int(np.concatenate(rows)[j]),
                f"pass through the terrain (triangle {int(hits[j])})")

    return _Obstacles(meets, lambda pose: _fmt(pose[:3]), "at the start",
                      lambda number: f"on the way to waypoint {number}")


def _check_indices(scenario) -> None:
    """One anchor per boom at the start; booms and anchors of the waypoints exist; the grasp
    failure names an existing boom and a body waypoint."""
    n = len(scenario.robot.booms)
    na = len(scenario.world.anchors)
    grasp = scenario.start.grasp
    if len(grasp) != n:
        raise ScenarioError("start.grasp", f"{len(grasp)} anchors for {n} booms (one per boom)")
    for i, a in enumerate(grasp):
        if a >= na:
            raise ScenarioError(f"start.grasp[{i}]", f"anchor {a} does not exist "
                                f"(world.anchors has {na})")
    if len(set(grasp)) < len(grasp):
        a = next(a for a in grasp if grasp.count(a) > 1)
        raise ScenarioError("start.grasp", f"two booms on anchor {a} (one boom per anchor)")
    held = list(grasp)
    for k, wp in enumerate(scenario.waypoint, 1):
        if wp.boom is not None and wp.boom >= n:
            raise ScenarioError(f"waypoint[{k}].boom", f"boom {wp.boom} does not exist (the "
                                f"robot has {n})")
        if wp.anchor is not None and wp.anchor >= na:
            raise ScenarioError(f"waypoint[{k}].anchor", f"anchor {wp.anchor} does not exist "
                                f"(world.anchors has {na})")
        if wp.boom is not None:
            if wp.anchor in held and held.index(wp.anchor) != wp.boom:
                raise ScenarioError(f"waypoint[{k}].anchor", f"anchor {wp.anchor} is held by "
                                    f"boom {held.index(wp.anchor)} (one boom per anchor)")
            held[wp.boom] = wp.anchor
    check_failure(scenario, n)
    check_pulls(scenario, n)


def check_spatial(scenario) -> None:
    """Run the checks of this module on a validated :class:`reachbot.scenario.spatial.
    Scenario3D`.

    Raises
    ------
    reachbot.errors.ScenarioError
    """
    from reachbot.scenario.spatial import ANCHOR_TOLERANCE
    from reachbot.model.terrain import closest_points
    from reachbot.simulation.model import robot_arrays

    _check_indices(scenario)
    terrain = scenario.world.surface()
    anchors = np.asarray(scenario.world.anchors, float)
    _, dist, normals = closest_points(terrain, anchors)
    far = np.flatnonzero(dist > ANCHOR_TOLERANCE)
    if len(far):
        a = int(far[0])
        raise ScenarioError(f"world.anchors[{a}]", f"anchor {a} at {_fmt(anchors[a])} is "
                            f"{dist[a]:.3f} m from the terrain's surface (at most "
                            f"{ANCHOR_TOLERANCE:g} m: an anchor is a point on the rock)")
    arrays = robot_arrays(scenario.robot)
    plan = plan_waypoints(scenario)
    check_body_clear(scenario, plan, terrain)
    grasp = list(scenario.start.grasp)
    n = len(grasp)
    p = np.asarray(scenario.start.body, float)
    q = np.asarray(scenario.start.attitude, float)

    def stance_checks(field, p, q, booms, where, tip=None, extra=None):
        R = quat_to_matrix(q)
        shoulders = p + (R @ arrays["shoulders"].T).T
        pts = anchors[[grasp[i] for i in booms]]
        for i, pt in zip(booms, pts):
            problem = _reach_problem(_joints(p, R, arrays, i, pt), arrays["ranges"][i])
            if problem:
                raise ScenarioError(field, f"boom {i} cannot reach anchor {grasp[i]} {where}: "
                                    f"{problem}")
        clash_check(field, shoulders[list(booms)], pts, list(booms), where)
        hits = _segments_hit(terrain, shoulders[list(booms)], pts, GRIP_SKIP)
        if (hits >= 0).any():
            k = int(np.argmax(hits >= 0))
            raise ScenarioError(field, f"boom {booms[k]} to anchor {grasp[booms[k]]} passes "
                                f"through the terrain {where} (triangle {int(hits[k])})")
        if not np.any(scenario.world.gravity):
            return
        wrench = _gravity_wrench(scenario, p, tip)
        if extra is not None:    # a pull's reaction on the body, carried by these booms too
            wrench = wrench + extra
        _, _, best = hold_use(p, R, arrays, booms, pts, wrench)
        if best > HOLD_LIMIT:
            what = "no contact forces" if not np.isfinite(best) else (
                f"the best distribution needs {best:.0%} of a joint's limit")
            raise ScenarioError(field, f"the booms on anchors {[grasp[i] for i in booms]} "
                                f"cannot hold the body against gravity {where}: {what}")

    need = 2.0 * scenario.robot.boom.section().envelope_radius

    def clash_check(field, shoulders, ends, booms, where, moving=None):
        """No two of ``booms`` (segments shoulder -> end, rows of ``shoulders``/``ends`` in the
        order of ``booms``) closer than ``need``; with ``moving``, only pairs with that boom."""
        pairs = [(a, b) for a in range(len(booms)) for b in range(a + 1, len(booms))
                 if moving is None or moving in (booms[a], booms[b])]
        d, a, b = clearance.closest_booms(shoulders[None], ends[None], pairs)
        if d[0] < need:
            i, j = sorted((booms[a[0]], booms[b[0]]))
            raise ScenarioError(field, f"booms {i} and {j} would come within "
                                f"{1e3 * d[0]:.1f} mm of each other {where} (their sections need "
                                f"{1e3 * need:.1f} mm between the lines: robot.boom)")

    stance_checks("start", p, q, list(range(n)), f"at the start {_fmt(p)}")
    g = np.asarray(scenario.world.gravity, float)
    me = scenario.robot.end_effector_mass
    for wp in plan.waypoints:
        field = f"waypoint[{wp.number}]"
        if wp.kind == BODY:
            for k in range(wp.first_target, wp.first_target + wp.n_targets):
                t = plan.target[k]
                stance_checks(field, t[:3], t[3:], list(range(n)),
                              f"at {_fmt(t[:3])} on the way to waypoint {wp.number}")
            p, q = plan.target[wp.first_target + wp.n_targets - 1, :3], \
                plan.target[wp.first_target + wp.n_targets - 1, 3:]
            continue
        if wp.kind == PULL:
            # the booms that hold the body while one pulls its anchor: at the start of the ramp
            # (the pulling boom carries nothing) and at the full force, whose reaction on the
            # body through the pulling boom, F n at its grip, the others balance too
            holding = [j for j in range(n) if j != wp.boom]
            stance_checks(f"{field}.pull.boom", p, q, holding,
                          f"while boom {wp.boom} pulls (body at {_fmt(p)})")
            Fn = wp.force * normals[wp.anchor]
            stance_checks(f"{field}.pull.force", p, q, holding,
                          f"while boom {wp.boom} pulls with {wp.force:g} N (body at {_fmt(p)})",
                          extra=np.concatenate([Fn, np.cross(anchors[wp.anchor] - p, Fn)]))
            continue
        i = wp.boom
        holding = [j for j in range(n) if j != i]
        R = quat_to_matrix(q)
        path = plan.target[wp.first_target:wp.first_target + wp.n_targets, :3]
        stance_checks(field, p, q, holding, f"while boom {i} moves (body at {_fmt(p)})",
                      tip=path[len(path) // 2])
        shoulders = p + (R @ arrays["shoulders"].T).T
        order = holding + [i]
        for t in np.vstack([wp.start[:3], path]):
            ends = np.vstack([anchors[[grasp[j] for j in holding]], t])
            clash_check(f"{field}.anchor", shoulders[order], ends, order,
                        f"while boom {i}'s end-effector passes {_fmt(t)} on the way to anchor "
                        f"{wp.anchor}", moving=i)
            qi = _joints(p, R, arrays, i, t)
            problem = _reach_problem(qi, arrays["ranges"][i])
            if problem:
                raise ScenarioError(f"{field}.anchor", f"boom {i} cannot follow its path to "
                                    f"anchor {wp.anchor} from the body at {_fmt(p)}: at "
                                    f"{_fmt(t)} {problem}")
            if np.any(g):
                J = se3.boom_jacobian(R, arrays["axes"][i], qi)
                use = np.abs(J.T @ (-me * g)) / arrays["limits"][i]
                if use.max() > HOLD_LIMIT:
                    j = int(np.argmax(use))
                    raise ScenarioError(f"{field}.boom", f"boom {i} cannot hold its "
                                        f"end-effector against gravity at {_fmt(t)} on the way "
                                        f"to anchor {wp.anchor}: joint {j} needs {use[j]:.0%} "
                                        "of its limit")
        pieces = np.vstack([wp.start[:3], path])
        a, b = pieces[:-1].copy(), pieces[1:].copy()
        length = np.linalg.norm(b - a, axis=1)
        u = (b - a) / np.maximum(length, 1e-300)[:, None]
        # the rock at the grips excepted: the first piece leaves it, the last comes to it
        a[0] += min(GRIP_SKIP, 0.5 * length[0]) * u[0]
        b[-1] -= min(GRIP_SKIP, 0.5 * length[-1]) * u[-1]
        hit = _segments_hit(terrain, a, b, 0.0)
        if (hit >= 0).any():
            k = int(np.argmax(hit >= 0))
            raise ScenarioError(f"{field}.anchor", f"the path of boom {i}'s end-effector to "
                                f"anchor {wp.anchor} passes through the terrain near "
                                f"{_fmt(b[k])} (triangle {int(hit[k])}; planner.ee_lift sets "
                                "how far it leaves the wall)")
        grasp[i] = wp.anchor
        stance_checks(field, p, q, list(range(n)), f"once boom {i} grips anchor {wp.anchor}")


def hold_report(scenario) -> list[dict]:
    """Effort use of holding the body against gravity at each planned stance (start and each
    body waypoint's end, four booms) and during each end-effector move (the others, with the
    moving end-effector's weight at the middle of its path), with the ``pinv`` and ``weighted``
    distributions and the best one, as fractions of the limits (a quality, reported: above 1
    the controller's commands are clipped).

    Returns
    -------
    list of dict
        ``stance`` (what holds the body), ``pinv_use``, ``weighted_use``, ``best_use``.
    """
    from reachbot.simulation.model import robot_arrays

    arrays = robot_arrays(scenario.robot)
    anchors = np.asarray(scenario.world.anchors, float)
    plan = plan_waypoints(scenario)
    out = []
    p = np.asarray(scenario.start.body, float)
    q = np.asarray(scenario.start.attitude, float)
    grasp = tuple(scenario.start.grasp)
    n = len(grasp)
    phases = [("start", p, q, grasp, list(range(n)), None)]
    for wp in plan.waypoints:
        if wp.kind == BODY:
            p, q = wp.end[:3], wp.end[3:]
            phases.append((f"waypoint {wp.number}", p, q, wp.grasp, list(range(n)), None))
        elif wp.kind == PULL:
            phases.append((f"waypoint {wp.number} (boom {wp.boom} pulling)", p, q, grasp,
                           [j for j in range(n) if j != wp.boom], None))
        else:
            path = plan.target[wp.first_target:wp.first_target + wp.n_targets, :3]
            phases.append((f"waypoint {wp.number} (boom {wp.boom} moving)", p, q, grasp,
                           [j for j in range(n) if j != wp.boom], path[len(path) // 2]))
        grasp = wp.grasp
    for name, p, q, held, booms, tip in phases:
        R = quat_to_matrix(q)
        u_pinv, u_weighted, u_best = hold_use(
            p, R, arrays, booms, anchors[[held[i] for i in booms]],
            _gravity_wrench(scenario, np.asarray(p), tip))
        out.append({"stance": name, "pinv_use": u_pinv, "weighted_use": u_weighted,
                    "best_use": u_best})
    return out
