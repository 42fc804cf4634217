"""Checks that a scenario can be carried out: indices, reach, free anchors, stances that hold.

Each failed check raises :class:`reachbot.errors.ScenarioError` naming the field (TOML path,
waypoints counted from 1) and the reason. A check refuses only what the physics forbids; a
quality of the plan (tension-only force closure along the way) is measured by
:func:`stance_quality` and reported, and refused only when the scenario asks
(``planner.require_tension_closure``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from reachbot.errors import ScenarioError
from reachbot.model.kinematics import boom_axis
from reachbot.model.statics import tension_closure_margins, wrench_rank
from reachbot.planning.waypoints import BODY, PULL, plan_waypoints

CLOSURE_EPS = 1e-6


def _fmt_pose(p) -> str:
    return f"({p[0]:.3f} m, {p[1]:.3f} m, {p[2]:.3f} rad)"


def _check_reach(field, pose, corners, pairs, anchors, robot, where):
    """``pairs``: (boom, anchor) couples that must be within reach at ``pose``."""
    for i, a in pairs:
        b, _, _ = boom_axis(pose[0], pose[1], pose[2], corners[i, 0], corners[i, 1],
                            anchors[a, 0], anchors[a, 1])
        if b > robot.boom_max_length:
            raise ScenarioError(field, f"boom {i} would need {b:.3f} m to reach anchor {a} {where}, "
                                f"more than robot.boom_max_length = {robot.boom_max_length} m")
        if b < robot.boom_min_length:
            raise ScenarioError(field, f"boom {i} would be {b:.3f} m long to reach anchor {a} {where}, "
                                f"less than robot.boom_min_length = {robot.boom_min_length} m")


def _check_rank(field, pose, grasp, anchors, where):
    """The anchored booms must be able to give every body wrench (:func:`wrench_rank`; the rank
    does not depend on the body pose, so one check per stance covers its body paths)."""
    if wrench_rank(pose, anchors[list(grasp)]) < 3:
        raise ScenarioError(field, f"the booms on anchors {list(grasp)} cannot hold the body "
                            f"{where}: their grips give the body no moment about one point "
                            "(fewer than two distinct grip points)")


def _closure_error(field, grasp, where):
    return ScenarioError(field, f"the booms on anchors {list(grasp)} cannot hold the body by "
                         f"pulling alone {where} (tension-only force closure, required by "
                         "planner.require_tension_closure: the body is outside the "
                         "force-closure region of its anchors)")


def planned_stances(scenario):
    """The stances (every boom anchored) a scenario's plan passes through, in order.

    Yields
    ------
    (str, int, list of int, numpy.ndarray)
        ``(field, waypoint, grasp, poses)``: the TOML field to name, the waypoint (0 for the
        start), the anchors held by booms 0, 1, ... and the body poses (shape (K, 3)): the start
        pose, or the intermediate targets of a body waypoint.
    """
    plan = plan_waypoints(scenario)
    grasp = list(scenario.start.grasp)
    yield "start.body", 0, grasp, np.asarray(scenario.start.body, float)[None, :]
    for wp in plan.waypoints:
        if wp.kind == BODY:
            yield (f"waypoint[{wp.number}].body", wp.number, grasp,
                   plan.target[wp.first_target:wp.first_target + wp.n_targets])
        grasp = list(wp.grasp)


def stance_quality(scenario) -> dict:
    """Tension-only force closure along a scenario's plan (a quality, not a requirement).

    Returns
    -------
    dict
        ``held_everywhere`` (every planned stance of all booms holds the body by pulling alone),
        ``least_margin`` (:func:`reachbot.model.statics.tension_closure_margin`, in
        ``[0, 1/4]``), ``poses`` and ``poses_without`` (planned poses checked, and those without
        closure), and ``lost``: one entry per start or body waypoint where closure is lost,
        ``{"waypoint", "anchors", "first_pose", "poses_without", "poses"}`` (waypoint 0: the
        start).
    """
    corners = scenario.robot.shoulders()
    anchors = np.asarray(scenario.world.anchors, float)
    lost = []
    least = np.inf
    total = without = 0
    for _, number, grasp, poses in planned_stances(scenario):
        m = tension_closure_margins(poses, corners, anchors[grasp])
        bad = m <= CLOSURE_EPS
        total += len(m)
        without += int(bad.sum())
        least = min(least, float(m.min()))
        if bad.any():
            lost.append({"waypoint": number, "anchors": grasp,
                         "first_pose": [float(v) for v in poses[int(np.argmax(bad))]],
                         "poses_without": int(bad.sum()), "poses": len(m)})
    return {"held_everywhere": not lost, "least_margin": least, "poses": total,
            "poses_without": without, "lost": lost}


def describe_stance_quality(q: dict) -> str:
    """One line for :func:`stance_quality`, as ``reachbot check`` prints it."""
    if q["held_everywhere"]:
        return (f"tension-only force closure holds at all {q['poses']} planned stance poses "
                f"(least margin {q['least_margin']:.3f})")
    where = ", ".join("the start" if e["waypoint"] == 0 else f"waypoint {e['waypoint']}"
                      for e in q["lost"])
    return (f"tension-only force closure is lost at {q['poses_without']} of {q['poses']} "
            f"planned stance poses ({where}): booms there must push as well as pull")


#: Distance below which a wall counts as touching the body, and two anchors as one point, m.
TOUCH = 1e-9
#: Targets checked against the walls at once (bounds the arrays of :func:`_body_hits`).
_CHUNK = 2048


def _outline(poses, size) -> np.ndarray:
    """Corners of the body rectangle at ``poses`` (shape (K, 3), m and rad) in the world frame,
    counter-clockwise from the front-left: shape (K, 4, 2), m."""
    from reachbot.model.kinematics import body_corners

    c = body_corners(*size)
    cos, sin = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
    return np.stack([poses[:, :1] + cos * c[:, 0] - sin * c[:, 1],
                     poses[:, 1:2] + sin * c[:, 0] + cos * c[:, 1]], axis=-1)


def _inside(points, poses, size) -> np.ndarray:
    """Whether each point (shape (K, m, 2)) lies strictly inside the body rectangle at the
    matching pose (shape (K, 3)): shape (K, m)."""
    d = points - poses[:, None, :2]
    cos, sin = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
    bx, by = cos * d[..., 0] + sin * d[..., 1], -sin * d[..., 0] + cos * d[..., 1]
    return (np.abs(bx) < 0.5 * size[0] - TOUCH) & (np.abs(by) < 0.5 * size[1] - TOUCH)


def _body_hits(path, size, walls) -> tuple[int, int] | None:
    """The first pose of ``path`` (shape (K, 3), consecutive poses a straight piece apart)
    where the body meets a wall, and the wall: ``(k, w)``, or ``None``.

    The body meets a wall at pose ``k`` when the wall crosses or touches its outline there, lies
    inside it, or crosses the path of one of its corners from pose ``k - 1`` to pose ``k``
    (with pieces shorter than the body, the outlines at consecutive poses overlap and the
    corners' paths close the gaps between them).
    """
    from reachbot.model.clearance import segment_distance

    out = _outline(path, size)                                  # (K, 4, 2)
    edges0, edges1 = out, np.roll(out, -1, axis=1)
    corner0 = np.concatenate([out[:1], out[:-1]])               # the corners at pose k - 1
    seg0 = np.concatenate([edges0, corner0], axis=1)[:, :, None]      # (K, 8, 1, 2)
    seg1 = np.concatenate([edges1, out], axis=1)[:, :, None]
    w0, w1 = walls[None, None, :, 0], walls[None, None, :, 1]        # (1, 1, W, 2)
    touch = (segment_distance(seg0, seg1, w0, w1) <= TOUCH).any(axis=1)   # (K, W)
    touch |= _inside(np.broadcast_to(walls[:, 0], (len(path),) + walls[:, 0].shape), path,
                     size)
    if not touch.any():
        return None
    k = int(np.argmax(touch.any(axis=1)))
    return k, int(np.argmax(touch[k]))


class _Obstacles(NamedTuple):
    """What the body must stay clear of in one dimension, and how its refusals read.

    Attributes
    ----------
    meets : callable
        ``meets(path)``: for body poses along a path (shape (K, pose size), consecutive poses a
        straight piece apart), the first pose index where the body meets an obstacle and what
        it would do there (``"meet wall 2 from ..."``), or None.
    pose_text : callable
        ``pose_text(pose)``: where a pose is, for the message.
    at_start : str
        Where the start pose is, for the message.
    on_the_way : callable
        ``on_the_way(number)``: where a body waypoint's path is, for the message.
    """

    meets: object
    pose_text: object
    at_start: str
    on_the_way: object


def _walls(scenario) -> _Obstacles | None:
    """The planar walls as obstacles of the body rectangle (:func:`_body_hits`; None without
    walls), walls near each path's bounding box only, in chunks of :data:`_CHUNK` poses."""
    size = scenario.robot.body_size
    walls = np.asarray(scenario.world.walls, float).reshape(-1, 2, 2)
    if not len(walls):
        return None

    def meets(path):
        lo = path[:, :2].min(axis=0) - 0.5 * math.hypot(*size)
        hi = path[:, :2].max(axis=0) + 0.5 * math.hypot(*size)
        near = np.flatnonzero((walls.max(axis=1) >= lo).all(axis=1)
                              & (walls.min(axis=1) <= hi).all(axis=1))
        if not len(near):
            return None
        for first in range(0, len(path), _CHUNK):
            lead = max(first - 1, 0)                     # with the pose before the chunk
            hit = _body_hits(path[lead:first + _CHUNK], size, walls[near])
            if hit is not None:
                k, w = hit
                wall = int(near[w])
                seg = walls[wall]
                return lead + k, (f"meet wall {wall} from ({seg[0, 0]:g}, {seg[0, 1]:g}) to "
                                  f"({seg[1, 0]:g}, {seg[1, 1]:g})")
        return None

    return _Obstacles(meets, _fmt_pose, "at the start pose",
                      lambda number: "on the way to this waypoint")


def _check_grips_outside_body(scenario) -> None:
    """At the planar start no held anchor lies inside the body rectangle."""
    size = scenario.robot.body_size
    anchors = np.asarray(scenario.world.anchors, float)
    start = np.asarray(scenario.start.body, float)[None, :]
    inside = _inside(anchors[list(scenario.start.grasp)][None], start, size)[0]
    if inside.any():
        i = int(np.argmax(inside))
        a = scenario.start.grasp[i]
        raise ScenarioError(f"start.grasp[{i}]", f"anchor {a} at ({anchors[a, 0]:.3f}, "
                            f"{anchors[a, 1]:.3f}) m lies inside the body at the start pose "
                            f"{_fmt_pose(start[0])}: a boom cannot grip there")


def check_body_clear(scenario, plan=None, terrain=None) -> None:
    """The body never meets the world, in either dimension: at the start pose and along the
    path of every body waypoint (its intermediate targets and the straight pieces between
    them), the body (``robot.body_size``) neither crosses, touches nor holds a wall segment
    (planar: the rectangle, :func:`_body_hits`) nor passes through a triangle of the terrain
    (3D: the box, :func:`reachbot.planning.feasibility3d.terrain_obstacle`); and at the planar
    start no held anchor lies inside the body.

    Parameters
    ----------
    scenario : reachbot.scenario.Scenario or reachbot.scenario.spatial.Scenario3D
    plan : reachbot.planning.waypoints.Plan, optional
        The scenario's plan (:func:`reachbot.planning.waypoints.plan_waypoints`, computed when
        needed if not given).
    terrain : optional
        The 3D scenario's surface (``scenario.world.surface()`` if not given).

    Raises
    ------
    ScenarioError
        ``start.grasp[i]``, ``start.body`` or ``waypoint[k].body``, naming the obstacle and
        where.
    """
    size = scenario.robot.body_size
    if scenario.dimension == 3:
        from reachbot.planning.feasibility3d import terrain_obstacle

        obstacles = terrain_obstacle(scenario, terrain if terrain is not None
                                     else scenario.world.surface())
        start = np.concatenate([scenario.start.body, scenario.start.attitude])[None, :]
    else:
        _check_grips_outside_body(scenario)
        obstacles = _walls(scenario)
        start = np.asarray(scenario.start.body, float)[None, :]
    if obstacles is None:
        return
    plan = plan if plan is not None else plan_waypoints(scenario)
    width = start.shape[1]
    paths = [("start.body", obstacles.at_start, start)]
    for wp in plan.waypoints:
        if wp.kind == BODY:
            targets = plan.target[wp.first_target:wp.first_target + wp.n_targets, :width]
            paths.append((f"waypoint[{wp.number}].body", obstacles.on_the_way(wp.number),
                          np.vstack([np.asarray(wp.start, float)[None, :width], targets])))
    for field, where, path in paths:
        hit = obstacles.meets(path)
        if hit is not None:
            k, what = hit
            text = where if field == "start.body" else f"at {obstacles.pose_text(path[k])} {where}"
            raise ScenarioError(field, f"the body ({' x '.join(f'{v:g}' for v in size)} m) "
                                f"would {what} {text}: a body path must stay in the free space")


def _check_same_points(scenario, anchors) -> None:
    """No two booms on two anchors at one point (the start, and after every end-effector
    move): two grippers cannot hold the same spot."""
    held = list(scenario.start.grasp)

    def check(field, what):
        pts = anchors[held]
        d = np.linalg.norm(pts[:, None] - pts[None], axis=-1)
        np.fill_diagonal(d, np.inf)
        if (d <= TOUCH).any():
            i, j = sorted(int(v) for v in np.unravel_index(np.argmin(d), d.shape))
            raise ScenarioError(field, f"booms {i} and {j} would hold anchors {held[i]} and "
                                f"{held[j]}, which are the same point ({pts[i, 0]:g}, "
                                f"{pts[i, 1]:g}) m {what}: two grippers cannot hold one spot")

    check("start.grasp", "at the start")
    for number, wp in enumerate(scenario.waypoint, start=1):
        if wp.kind == "end_effector":
            held[wp.boom] = wp.anchor
            check(f"waypoint[{number}].anchor", f"once boom {wp.boom} grips")


def _check_indices(scenario, n_anchors):
    n_booms = scenario.robot.n_booms
    grasp = scenario.start.grasp
    if len(grasp) != n_booms:
        raise ScenarioError("start.grasp", f"{len(grasp)} anchors for {n_booms} booms (give one "
                            "anchor per boom, in boom order)")
    for i, a in enumerate(grasp):
        if not 0 <= a < n_anchors:
            raise ScenarioError(f"start.grasp[{i}]", f"anchor index {a} is out of range "
                                f"(world.anchors has {n_anchors}, numbered 0 to {n_anchors - 1})")
    held = list(grasp)
    for i in range(n_booms):
        for j in range(i):
            if held[i] == held[j]:
                raise ScenarioError("start.grasp", f"booms {j} and {i} both hold anchor {held[i]}")
    for number, wp in enumerate(scenario.waypoint, start=1):
        if wp.kind != "end_effector":
            continue
        field = f"waypoint[{number}]"
        if not 0 <= wp.boom < n_booms:
            raise ScenarioError(f"{field}.boom", f"boom index {wp.boom} is out of range (booms are "
                                f"0 to {n_booms - 1})")
        if not 0 <= wp.anchor < n_anchors:
            raise ScenarioError(f"{field}.anchor", f"anchor index {wp.anchor} is out of range "
                                f"(world.anchors has {n_anchors}, numbered 0 to {n_anchors - 1})")
        for other, a in enumerate(held):
            if a == wp.anchor:
                who = "it already holds" if other == wp.boom else f"boom {other} holds"
                raise ScenarioError(f"{field}.anchor", f"boom {wp.boom} cannot move to anchor "
                                    f"{wp.anchor}: {who} it (two booms on one anchor)")
        held[wp.boom] = wp.anchor


def check_failure(scenario, n_booms: int) -> None:
    """The scenario's grasp failure (if any) names one of the ``n_booms`` booms and a body
    waypoint (both dimensions).

    Raises
    ------
    reachbot.errors.ScenarioError
    """
    f = scenario.failure
    if f is None:
        return
    if f.boom >= n_booms:
        raise ScenarioError("failure.boom", f"boom {f.boom} does not exist (the robot has "
                            f"{n_booms}: booms are 0 to {n_booms - 1})")
    n_wp = len(scenario.waypoint)
    if f.waypoint > n_wp:
        raise ScenarioError("failure.waypoint", f"waypoint {f.waypoint} does not exist "
                            f"(the scenario has {n_wp}, numbered from 1)")
    kind = scenario.waypoint[f.waypoint - 1].kind
    if kind != "body":
        what = "an end-effector move" if kind == "end_effector" else "a pull"
        raise ScenarioError("failure.waypoint", f"waypoint {f.waypoint} is {what}; "
                            "a grip can only be made to fail during a body movement")


def check_pulls(scenario, n_booms: int) -> None:
    """Every pull waypoint (``pull = {boom = B, ...}``, both dimensions) names a boom of the
    robot that holds an anchor at that point of the plan (every boom holds one between
    waypoints: a move ends on its new anchor), so that the target, the anchor it holds, is
    defined.

    Raises
    ------
    reachbot.errors.ScenarioError
        Naming ``waypoint[k].pull.boom``.
    """
    held = list(scenario.start.grasp)
    for number, wp in enumerate(scenario.waypoint, start=1):
        if wp.kind == "end_effector" and wp.boom is not None and 0 <= wp.boom < len(held):
            held[wp.boom] = wp.anchor
        if wp.pull is None:
            continue
        b = wp.pull.boom
        if not 0 <= b < n_booms or b >= len(held) or held[b] is None or held[b] < 0:
            raise ScenarioError(f"waypoint[{number}].pull.boom",
                                f"boom {b} holds no anchor to pull at this waypoint (the robot "
                                f"has {n_booms} booms, 0 to {n_booms - 1}, each holding the "
                                "anchor of start.grasp or of its last move)")


def _check_options(scenario) -> None:
    """The grasp failure names a body waypoint; a pretension floor leaves the actuators room."""
    check_failure(scenario, scenario.robot.n_booms)
    check_pulls(scenario, scenario.robot.n_booms)
    c, r = scenario.controller, scenario.robot
    if c.distribution == "pretension" and c.clip and c.pretension >= r.prismatic_force_limit:
        raise ScenarioError("controller.pretension", f"{c.pretension} N is not below "
                            f"robot.prismatic_force_limit = {r.prismatic_force_limit} N: clipped "
                            "booms could add no wrench on top of the pretension")


def check_scenario(scenario) -> None:
    """Run every physical check of a schema-valid scenario.

    Checks, in order: anchor and boom indices; no anchor held by two booms; the grasp failure
    during a body waypoint and a pretension floor below the prismatic limit; every boom within
    ``[boom_min_length, boom_max_length]`` at the start, at every intermediate target of every
    body waypoint, and at the new anchor of every end-effector move; the anchored booms able to
    give every body wrench (:func:`reachbot.model.statics.wrench_rank`, pushing and pulling as
    the paper's ``H^dagger`` does) at the start, along every body path and while each boom
    moves; and, only with ``planner.require_tension_closure``, able to hold the body by pulling
    alone (:func:`reachbot.model.statics.tension_closure_margins`) at the start and along every
    body path.

    Raises
    ------
    ScenarioError
    """
    robot = scenario.robot
    anchors = np.asarray(scenario.world.anchors, float)
    corners = robot.shoulders()
    for i, seg in enumerate(scenario.world.walls):
        if seg[0] == seg[1]:
            raise ScenarioError(f"world.walls[{i}]", "a wall segment needs two distinct end points")
    _check_indices(scenario, len(anchors))
    _check_same_points(scenario, anchors)
    _check_options(scenario)
    check_body_clear(scenario)

    start = np.asarray(scenario.start.body, float)
    grasp = list(scenario.start.grasp)
    _check_reach("start.body", start, corners, enumerate(grasp), anchors, robot, "at the start pose")
    _check_rank("start.body", start, grasp, anchors, f"at the start pose {_fmt_pose(start)}")

    plan = plan_waypoints(scenario)
    pose = start
    for wp in plan.waypoints:
        field = f"waypoint[{wp.number}]"
        if wp.kind == BODY:
            targets = plan.target[wp.first_target:wp.first_target + wp.n_targets]
            for p in targets:
                where = f"at {_fmt_pose(p)} on the way to this waypoint"
                _check_reach(f"{field}.body", p, corners, enumerate(grasp), anchors, robot, where)
            pose = wp.end
        elif wp.kind == PULL:
            # the booms that hold the body while this one pulls
            _check_rank(f"{field}.pull.boom", pose,
                        [a for i, a in enumerate(grasp) if i != wp.boom], anchors,
                        f"while boom {wp.boom} pulls, at {_fmt_pose(pose)}")
        else:
            _check_reach(f"{field}.anchor", pose, corners, [(wp.boom, wp.anchor)], anchors, robot,
                         f"from the body pose {_fmt_pose(pose)}")
            # the booms that stay anchored while this one moves
            _check_rank(f"{field}.boom", pose, [a for i, a in enumerate(grasp) if i != wp.boom],
                        anchors, f"while boom {wp.boom} moves, from {_fmt_pose(pose)}")
        grasp = list(wp.grasp)
    if scenario.planner.require_tension_closure:
        for field, _, grasp, poses in planned_stances(scenario):
            m = tension_closure_margins(poses, corners, anchors[grasp])
            if (m <= CLOSURE_EPS).any():
                p = poses[int(np.argmax(m <= CLOSURE_EPS))]
                where = (f"at the start pose {_fmt_pose(p)}" if field == "start.body"
                         else f"at {_fmt_pose(p)} on the way to this waypoint")
                raise _closure_error(field, grasp, where)
