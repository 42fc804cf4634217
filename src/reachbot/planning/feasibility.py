"""Checks that a scenario can be carried out: indices, reach, free anchors, stances that hold.

Each failed check raises :class:`reachbot.errors.ScenarioError` naming the field (TOML path,
waypoints counted from 1) and the reason.
"""

from __future__ import annotations

import numpy as np

from reachbot.errors import ScenarioError
from reachbot.model.kinematics import body_corners, boom_axis
from reachbot.model.statics import tension_closure_margin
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


def _check_hold(field, pose, corners, grasp, anchors, where):
    grips = anchors[list(grasp)]
    if tension_closure_margin(pose, corners, grips) <= CLOSURE_EPS:
        raise ScenarioError(field, f"the booms on anchors {list(grasp)} cannot hold the body {where}: "
                            "no set of boom tensions balances every wrench (the body is outside "
                            "the force-closure region of its anchors)")


def _check_indices(scenario, n_anchors):
    n_booms = 4
    grasp = scenario.start.grasp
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
            raise ScenarioError(f"{field}.boom", f"boom index {wp.boom} is out of range (booms are 0 to 3)")
        if not 0 <= wp.anchor < n_anchors:
            raise ScenarioError(f"{field}.anchor", f"anchor index {wp.anchor} is out of range "
                                f"(world.anchors has {n_anchors}, numbered 0 to {n_anchors - 1})")
        for other, a in enumerate(held):
            if a == wp.anchor:
                who = "it already holds" if other == wp.boom else f"boom {other} holds"
                raise ScenarioError(f"{field}.anchor", f"boom {wp.boom} cannot move to anchor "
                                    f"{wp.anchor}: {who} it (two booms on one anchor)")
        held[wp.boom] = wp.anchor


def _check_options(scenario) -> None:
    """The grasp failure names a body waypoint; a pretension floor leaves the actuators room."""
    f = scenario.failure
    n_wp = len(scenario.waypoint)
    if f is not None:
        if f.waypoint > n_wp:
            raise ScenarioError("failure.waypoint", f"waypoint {f.waypoint} does not exist "
                                f"(the scenario has {n_wp}, numbered from 1)")
        if scenario.waypoint[f.waypoint - 1].body is None:
            raise ScenarioError("failure.waypoint", f"waypoint {f.waypoint} is an end-effector move; "
                                "a grip can only be made to fail during a body movement")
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
    body waypoint, and at the new anchor of every end-effector move; and the anchored booms able
    to hold the body by pulling (:func:`reachbot.model.statics.tension_closure_margin`) at the
    start and along every body path.

    Raises
    ------
    ScenarioError
    """
    robot = scenario.robot
    anchors = np.asarray(scenario.world.anchors, float)
    corners = body_corners(*robot.body_size)
    for i, seg in enumerate(scenario.world.walls):
        if seg[0] == seg[1]:
            raise ScenarioError(f"world.walls[{i}]", "a wall segment needs two distinct end points")
    _check_indices(scenario, len(anchors))
    _check_options(scenario)

    start = np.asarray(scenario.start.body, float)
    grasp = list(scenario.start.grasp)
    _check_reach("start.body", start, corners, enumerate(grasp), anchors, robot, "at the start pose")
    _check_hold("start.body", start, corners, grasp, anchors, f"at the start pose {_fmt_pose(start)}")

    plan = plan_waypoints(scenario)
    pose = start
    for wp in plan.waypoints:
        field = f"waypoint[{wp.number}]"
        if wp.kind == BODY:
            targets = plan.target[wp.first_target:wp.first_target + wp.n_targets]
            for p in targets:
                where = f"at {_fmt_pose(p)} on the way to this waypoint"
                _check_reach(f"{field}.body", p, corners, enumerate(grasp), anchors, robot, where)
                _check_hold(f"{field}.body", p, corners, grasp, anchors, where)
            pose = wp.end
        else:
            _check_reach(f"{field}.anchor", pose, corners, [(wp.boom, wp.anchor)], anchors, robot,
                         f"from the body pose {_fmt_pose(pose)}")
        grasp = list(wp.grasp)
