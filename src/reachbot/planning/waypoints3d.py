"""From 3D waypoints to intermediate targets: straight paths in position, slerp in attitude.

The 3D counterpart of :mod:`reachbot.planning.waypoints`: a body waypoint's path runs straight
from the previous nominal position and turns along the shortest arc (quaternion slerp) from the
previous nominal attitude; an end-effector waypoint's leaves the held anchor along its surface
normal by ``planner.ee_lift``, runs straight to the same height over the new anchor and comes in
along its normal (on a rough wall a straight move would scrape the rock). Each path is cut into equal pieces no longer than ``planner.step`` in position and
``planner.angle_step`` in attitude angle, counted before any array is built.
"""

from __future__ import annotations

import math

import numpy as np

from reachbot.model.rotations import quat_angle, quat_slerp
from reachbot.planning.waypoints import BODY, END_EFFECTOR, Plan, WaypointPlan, _too_many_targets
from reachbot.scenario.limits import MAX_TARGETS


def _count(length: float, spacing: float) -> float:
    ratio = length / spacing
    return float(math.ceil(ratio - 1e-9)) if math.isfinite(ratio) and ratio < 1e18 else math.inf


def anchor_normals3(scenario) -> np.ndarray:
    """Unit surface normal (into the free space) at each anchor, from the terrain, shape (n, 3)."""
    from reachbot.model.terrain import closest_points

    _, _, normals = closest_points(scenario.world.surface(),
                                   np.asarray(scenario.world.anchors, float))
    return normals


def move_path(a0, a1, n0, n1, lift: float) -> np.ndarray:
    """Corners of an end-effector move's nominal path, shape (k, 3): off the old anchor along its
    normal by ``lift``, straight across to the same height over the new anchor, and in along its
    normal (``lift = 0``: the straight segment)."""
    if lift <= 0.0:
        return np.array([a0, a1], float)
    return np.array([a0, a0 + lift * n0, a1 + lift * n1, a1], float)


def _segments(scenario):
    """``(kind, boom, anchor, start, end, grasp, corners)`` of each waypoint; start and end are
    7-vectors ``(p, q)`` for body waypoints and ``(tip, 0, 0, 0, 0)`` for moves, ``corners`` the
    move's path (:func:`move_path`; ``None`` for body waypoints)."""
    anchors = np.asarray(scenario.world.anchors, float)
    normals = anchor_normals3(scenario) if any(w.body is None for w in scenario.waypoint) \
        else None
    p = np.asarray(scenario.start.body, float)
    q = np.asarray(scenario.start.attitude, float)
    grasp = list(scenario.start.grasp)
    out = []
    for wp in scenario.waypoint:
        if wp.body is not None:
            p1 = np.asarray(wp.body, float)
            q1 = np.asarray(wp.attitude, float) if wp.attitude is not None else q
            if float(q @ q1) < 0.0:
                q1 = -q1   # the same attitude on the near hemisphere: no needless turn
            out.append((BODY, -1, -1, np.concatenate([p, q]), np.concatenate([p1, q1]),
                        tuple(grasp), None))
            p, q = p1, q1
        else:
            k0, k1 = grasp[wp.boom], wp.anchor
            a0, a1 = anchors[k0], anchors[k1]
            grasp[wp.boom] = wp.anchor
            corners = move_path(a0, a1, normals[k0], normals[k1], scenario.planner.ee_lift)
            out.append((END_EFFECTOR, wp.boom, wp.anchor, np.concatenate([a0, np.zeros(4)]),
                        np.concatenate([a1, np.zeros(4)]), tuple(grasp), corners))
    return out


def _piece_counts(corners, step) -> list[float]:
    return [max(1.0, _count(float(np.linalg.norm(b - a)), step))
            for a, b in zip(corners[:-1], corners[1:])]


def _pieces(kind, start, end, step, angle_step, corners=None):
    if kind != BODY:
        return float(sum(_piece_counts(corners, step))), 0.0
    n_pos = _count(float(np.linalg.norm(end[:3] - start[:3])), step)
    n_turn = _count(quat_angle(start[3:], end[3:]), angle_step)
    return n_pos, n_turn


def count_targets3(scenario) -> int:
    """Targets of a 3D plan, counted from the path lengths and turns before any array exists.

    Raises
    ------
    reachbot.errors.ScenarioError
        ``planner.step`` or ``planner.angle_step`` past :data:`reachbot.scenario.limits.
        MAX_TARGETS`.
    """
    pl = scenario.planner
    total = by_pos = by_turn = 0.0
    for kind, _, _, start, end, _, corners in _segments(scenario):
        n_pos, n_turn = _pieces(kind, start, end, pl.step, pl.angle_step, corners)
        total += max(1.0, n_pos, n_turn)
        by_pos += n_pos
        by_turn += n_turn
    if total > MAX_TARGETS:
        _too_many_targets(total, by_pos >= by_turn, pl.step, pl.angle_step)
    return int(total)


def plan_waypoints3(scenario) -> Plan:
    """Expand a 3D scenario's waypoints into intermediate targets.

    Returns
    -------
    reachbot.planning.waypoints.Plan
        With ``target`` of shape (K, 7): body ``(p, q)`` or tip ``(x, y, z, 0, 0, 0, 0)``.
    """
    count_targets3(scenario)
    pl = scenario.planner
    kinds, booms, anchors, wps, finals, targets = [], [], [], [], [], []
    waypoints = []
    for number, (kind, boom, anchor, start, end, grasp, corners) in enumerate(
            _segments(scenario), 1):
        pts = []
        if kind == BODY:
            n_pos, n_turn = _pieces(kind, start, end, pl.step, pl.angle_step)
            n = int(max(1.0, n_pos, n_turn))
            for k in range(1, n + 1):
                s = k / n
                t = np.empty(7)
                t[:3] = start[:3] + s * (end[:3] - start[:3])
                t[3:] = quat_slerp(start[3:], end[3:], s)
                if k == n:
                    t[:3] = end[:3]
                    t[3:] = end[3:] / np.linalg.norm(end[3:])
                pts.append(t)
        else:
            for a, b, m in zip(corners[:-1], corners[1:], _piece_counts(corners, pl.step)):
                m = int(m)
                for k in range(1, m + 1):
                    t = np.zeros(7)
                    t[:3] = b if k == m else a + (k / m) * (b - a)
                    pts.append(t)
        n = len(pts)
        waypoints.append(WaypointPlan(number, kind, boom, anchor, start, end, grasp, len(kinds),
                                      n))
        for k, t in enumerate(pts, 1):
            kinds.append(kind)
            booms.append(boom)
            anchors.append(anchor if k == n else -1)
            wps.append(number)
            finals.append(k == n)
            targets.append(t)
    return Plan(kind=np.array(kinds, np.int64), boom=np.array(booms, np.int64),
                anchor=np.array(anchors, np.int64), waypoint=np.array(wps, np.int64),
                final=np.array(finals, np.bool_),
                target=np.array(targets, np.float64).reshape(-1, 7), waypoints=waypoints)
