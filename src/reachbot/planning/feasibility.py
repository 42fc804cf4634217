"""Checks that a scenario can be carried out: indices, reach, free anchors, stances that hold.

Each failed check raises :class:`reachbot.errors.ScenarioError` naming the field (TOML path,
waypoints counted from 1) and the reason. A check refuses only what the physics forbids; a
quality of the plan (tension-only force closure along the way) is measured by
:func:`stance_quality` and reported, and refused only when the scenario asks
(``planner.require_tension_closure``).
"""

from __future__ import annotations

import numpy as np

from reachbot.errors import ScenarioError
from reachbot.model.kinematics import boom_axis
from reachbot.model.statics import tension_closure_margins, wrench_rank
from reachbot.planning.waypoints import BODY, plan_waypoints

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
        if wp.body is not None:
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
    if scenario.waypoint[f.waypoint - 1].body is None:
        raise ScenarioError("failure.waypoint", f"waypoint {f.waypoint} is an end-effector move; "
                            "a grip can only be made to fail during a body movement")


def _check_options(scenario) -> None:
    """The grasp failure names a body waypoint; a pretension floor leaves the actuators room."""
    check_failure(scenario, scenario.robot.n_booms)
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
    _check_options(scenario)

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
