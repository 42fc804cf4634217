"""From waypoints to intermediate targets: the nominal straight-line paths of the paper.

A body waypoint's nominal path runs straight in ``(x, y, phi)`` from the previous nominal body
pose; an end-effector waypoint's runs straight from the anchor the boom holds to the new anchor.
Each path is cut into equal pieces no longer than ``planner.step`` (and, for the heading,
``planner.angle_step``); the ends of the pieces are the intermediate targets that the controllers
track one after the other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from reachbot.errors import ScenarioError
from reachbot.model.kinematics import wrap_angle
from reachbot.scenario.limits import MAX_TARGETS
from reachbot.simulation.layout import BODY, END_EFFECTOR, STAGE_NAMES  # their one home


@dataclass(frozen=True)
class WaypointPlan:
    """One waypoint's nominal segment.

    Attributes
    ----------
    number : int
        1-based waypoint number.
    kind : int
        :data:`BODY` or :data:`END_EFFECTOR`.
    boom, anchor : int
        The moving boom and its new anchor (-1 for body waypoints).
    start, end : numpy.ndarray, shape (3,)
        Nominal start and end: a body pose ``(x, y, phi)`` or a tip ``(x, y, 0)``.
    grasp : tuple of int
        Anchor held by each boom once the waypoint is reached.
    first_target, n_targets : int
        Slice of the plan's target arrays that belongs to this waypoint.
    """

    number: int
    kind: int
    boom: int
    anchor: int
    start: np.ndarray
    end: np.ndarray
    grasp: tuple
    first_target: int
    n_targets: int


@dataclass(frozen=True)
class Plan:
    """Flat target arrays for the compiled simulator, plus the per-waypoint segments.

    Attributes
    ----------
    kind, boom, anchor, waypoint : numpy.ndarray of int64, shape (K,)
        Per target: stage, moving boom (-1 for body), new anchor on the final target of an
        end-effector move (-1 otherwise) and 1-based waypoint number.
    final : numpy.ndarray of bool, shape (K,)
        Last target of its waypoint.
    target : numpy.ndarray, shape (K, 3)
        Body pose or tip position ``(x, y, 0)`` of each target.
    waypoints : list of WaypointPlan
    """

    kind: np.ndarray
    boom: np.ndarray
    anchor: np.ndarray
    waypoint: np.ndarray
    final: np.ndarray
    target: np.ndarray
    waypoints: list = field(default_factory=list)


def segment_points(start, end, n: int) -> np.ndarray:
    """The ``n`` points ``start + (end - start) k / n`` for ``k = 1..n``; headings wrap.

    Parameters
    ----------
    start, end : numpy.ndarray, shape (3,)
    n : int

    Returns
    -------
    numpy.ndarray, shape (n, 3)
    """
    delta = np.asarray(end, float) - np.asarray(start, float)
    delta[2] = wrap_angle(delta[2])
    k = np.arange(1, n + 1, dtype=float)[:, None] / n
    pts = np.asarray(start, float) + k * delta
    pts[-1] = end
    return pts


def _piece_counts(start, end, step: float, angle_step: float) -> tuple[float, float]:
    """Pieces needed along the position and along the heading, as floats (never overflowing:
    a huge ratio stays a float, to be compared with the target limit before any ``int``)."""
    dist = math.hypot(end[0] - start[0], end[1] - start[1])
    turn = abs(wrap_angle(end[2] - start[2]))
    counts = []
    for length, spacing in ((dist, step), (turn, angle_step)):
        ratio = length / spacing
        counts.append(float(math.ceil(ratio - 1e-9)) if math.isfinite(ratio) and ratio < 1e18
                      else math.inf)
    return counts[0], counts[1]


def pieces(start, end, step: float, angle_step: float) -> int:
    """Number of pieces of a segment: each no longer than ``step`` in position and ``angle_step``
    in heading, at least one.

    Raises
    ------
    reachbot.errors.ScenarioError
        If the segment alone needs more than :data:`reachbot.scenario.limits.MAX_TARGETS`.
    """
    n_pos, n_turn = _piece_counts(start, end, step, angle_step)
    n = max(1.0, n_pos, n_turn)
    if n > MAX_TARGETS:
        _too_many_targets(n, n_pos >= n_turn, step, angle_step)
    return int(n)


def _too_many_targets(n: float, by_position: bool, step: float, angle_step: float):
    field, value, unit = (("planner.step", step, "m") if by_position
                          else ("planner.angle_step", angle_step, "rad"))
    count = f"{int(n):,}" if n < 1e15 else f"{n:.3g}"
    raise ScenarioError(field, f"{value:g} {unit} cuts the paths into {count} intermediate "
                        f"targets, more than the limit of {MAX_TARGETS:,}; raise {field} or "
                        "give fewer or shorter moves")


def count_targets(scenario) -> int:
    """Intermediate targets of a scenario's plan, counted from the path lengths without building
    any array.

    Raises
    ------
    reachbot.errors.ScenarioError
        Naming ``planner.step`` (or ``planner.angle_step``, whichever cuts more pieces) if the
        plan would have more than :data:`reachbot.scenario.limits.MAX_TARGETS` targets.
    """
    anchors = scenario.world.anchors
    pl = scenario.planner
    pose = list(scenario.start.body)
    grasp = list(scenario.start.grasp)
    total, by_pos, by_turn = 0.0, 0.0, 0.0
    for wp in scenario.waypoint:
        if wp.body is not None:
            start, end = pose, list(wp.body)
            pose = end
        else:
            a0, a1 = anchors[grasp[wp.boom]], anchors[wp.anchor]
            start, end = (a0[0], a0[1], 0.0), (a1[0], a1[1], 0.0)
            grasp[wp.boom] = wp.anchor
        n_pos, n_turn = _piece_counts(start, end, pl.step, pl.angle_step)
        total += max(1.0, n_pos, n_turn)
        by_pos += n_pos
        by_turn += n_turn
    if total > MAX_TARGETS:      # (the schema bounds the waypoints: this loop is short)
        _too_many_targets(total, by_pos >= by_turn, pl.step, pl.angle_step)
    return int(total)


def plan_waypoints(scenario) -> Plan:
    """Expand a scenario's waypoints into intermediate targets.

    Anchor and boom indices are taken as given; :mod:`reachbot.planning.feasibility` checks them.
    The number of targets is counted first (:func:`count_targets`) and bounded by
    :data:`reachbot.scenario.limits.MAX_TARGETS`.

    Parameters
    ----------
    scenario : reachbot.scenario.Scenario

    Returns
    -------
    Plan
    """
    count_targets(scenario)   # bounded before any array is built
    anchors = np.asarray(scenario.world.anchors, float)
    pl = scenario.planner
    pose = np.asarray(scenario.start.body, float)
    grasp = list(scenario.start.grasp)
    rows_kind, rows_boom, rows_anchor, rows_wp, rows_final, rows_target = [], [], [], [], [], []
    waypoints = []
    for number, wp in enumerate(scenario.waypoint, start=1):
        if wp.body is not None:
            start, end = pose.copy(), np.asarray(wp.body, float)
            kind, boom, anchor = BODY, -1, -1
            pose = end
        else:
            boom, anchor = wp.boom, wp.anchor
            start = np.array([*anchors[grasp[boom]], 0.0])
            end = np.array([*anchors[anchor], 0.0])
            kind = END_EFFECTOR
            grasp[boom] = anchor
        n = pieces(start, end, pl.step, pl.angle_step)
        pts = segment_points(start, end, n)
        waypoints.append(WaypointPlan(number, kind, boom, anchor, start, end, tuple(grasp),
                                      len(rows_kind), n))
        for k in range(n):
            rows_kind.append(kind)
            rows_boom.append(boom)
            rows_anchor.append(anchor if k == n - 1 else -1)
            rows_wp.append(number)
            rows_final.append(k == n - 1)
            rows_target.append(pts[k])
    return Plan(
        kind=np.array(rows_kind, np.int64),
        boom=np.array(rows_boom, np.int64),
        anchor=np.array(rows_anchor, np.int64),
        waypoint=np.array(rows_wp, np.int64),
        final=np.array(rows_final, np.bool_),
        target=np.array(rows_target, np.float64).reshape(-1, 3),
        waypoints=waypoints,
    )
