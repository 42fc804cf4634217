"""Stance and gait planning: from a world, a start stance and a goal to waypoints that run.

The stance graph
----------------
A *stance* is the anchor held by each boom (a tuple, boom 0 first). Two stances are adjacent
when they differ in one boom; the move between them is one end-effector move of that boom while
the other booms hold the body still at a *transition pose* valid for both stances (every boom of
both in reach, nothing crossing, the holding booms able to resist every wrench). The transition
pose of a move is chosen once, as the pose of the model's candidates (:meth:`candidate_poses`)
where the holding booms' wrench capability is largest, so it depends on the move alone. Between
two moves the body moves straight from the pose it arrived at to the next transition pose, and
the stance must hold it all along the way; the last body move ends at the goal.

The search state is ``(stance, arrival pose)``: the arrival pose is that of the move that led
there (or the start pose), so the graph of states is fixed and a shortest path in it is optimal.
Search is A* (Dijkstra with an admissible, consistent heuristic) on a lexicographic cost:

- ``moves``: (end-effector moves, estimated time);
- ``time``: (estimated time, moves);
- ``risk``: (grip risk in micro-nats, moves, estimated time), the risk of a stance being
  ``-sum log P(grip holds the design load)`` over its four grips at the pose it is reached
  (:meth:`hold_risk`).

Estimated time (s) is a model fitted to the hallway's measured waypoint durations:
``BODY_TIME_PER_M`` per metre and ``BODY_TIME_PER_RAD`` per radian of body motion plus
``BODY_TIME_FIXED`` per body move, and ``EE_TIME_FIXED + EE_TIME_PER_M * length`` per
end-effector move. The simulated traversal (``reachbot run``) measures the real time.

The search is complete over this graph: it stops only when the goal is reached or every state
reachable from the start has been expanded (bounded by :data:`MAX_STATES`).
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field

import numpy as np

from reachbot.errors import InputError, ScenarioError
from reachbot.planning import stance_model as sm
from reachbot.planning.stance_model import PlanarStanceModel

OBJECTIVES = ("moves", "risk", "time")
MAX_STATES = 200_000           # stances expanded before the search gives up, bounded memory
RISK_UNIT = 1e-6               # nats: risk is compared in whole micro-nats

BODY_TIME_PER_M = 19.0         # s/m
BODY_TIME_PER_RAD = 100.0      # s/rad
BODY_TIME_FIXED = 7.0          # s per body move
EE_TIME_FIXED = 35.0           # s per end-effector move
EE_TIME_PER_M = 5.0            # s per metre of the end-effector's path


class NoRoute(Exception):
    """No sequence of stances leads from the start to the goal.

    Attributes
    ----------
    message : str
        One line: "no route", the farthest stance reached and what blocked it.
    farthest : dict
        ``{"stance", "pose", "distance"}`` of the state nearest the goal.
    expanded : int
        States expanded.
    """

    def __init__(self, message: str, farthest: dict, expanded: int):
        super().__init__(message)
        self.message = message
        self.farthest = farthest
        self.expanded = expanded


@dataclass(frozen=True)
class Move:
    """One end-effector move of a planned route.

    Attributes
    ----------
    boom, anchor : int
        The moving boom and its new anchor.
    pose : numpy.ndarray, shape (3,)
        The transition pose: the body is brought there first, then held while the boom moves.
    stance : tuple of int
        The stance after the move.
    quality : float
        Wrench capability (N) of the holding booms at the transition pose.
    risk : float
        ``-sum log P(grip holds)`` of the new stance at the pose, nats.
    """

    boom: int
    anchor: int
    pose: np.ndarray
    stance: tuple
    quality: float
    risk: float


@dataclass
class Route:
    """A planned route: the moves, the goal pose and the search's figures.

    Attributes
    ----------
    start_stance : tuple of int
    start_pose, goal_pose : numpy.ndarray, shape (3,)
    moves : list of Move
    cost : tuple
        The lexicographic cost of the route for the objective.
    objective : str
    expanded : int
        States expanded by the search.
    goal_quality : float
        Wrench capability of the final stance at the goal, N.
    """

    start_stance: tuple
    start_pose: np.ndarray
    goal_pose: np.ndarray
    moves: list
    cost: tuple
    objective: str
    expanded: int = 0
    goal_quality: float = 0.0
    extra: dict = field(default_factory=dict)

    def waypoints(self, tolerance: float = 1e-9) -> list[dict]:
        """Scenario waypoints (``[[waypoint]]`` tables): a body move to each transition pose
        that differs from the current pose, the end-effector move, and the final body move."""
        out = []
        pose = np.asarray(self.start_pose, float)
        for m in self.moves:
            if np.max(np.abs(m.pose - pose)) > tolerance:
                out.append({"body": [float(v) for v in m.pose]})
                pose = m.pose
            out.append({"boom": int(m.boom), "anchor": int(m.anchor)})
        if np.max(np.abs(self.goal_pose - pose)) > tolerance or not out:
            out.append({"body": [float(v) for v in self.goal_pose]})
        return out

    def stances(self) -> list[dict]:
        """The stances in order: ``{"stance", "pose", "quality", "risk"}`` (the start first,
        at the start pose; the others at their transition poses)."""
        rows = [{"stance": list(self.start_stance), "pose": [float(v) for v in self.start_pose],
                 "quality": self.extra.get("start_quality"), "risk": self.extra.get("start_risk")}]
        for m in self.moves:
            rows.append({"stance": list(m.stance), "pose": [float(v) for v in m.pose],
                         "quality": m.quality, "risk": m.risk, "boom": m.boom})
        return rows


def body_time(a, b) -> float:
    """Estimated time (s) of a straight body move between poses ``a`` and ``b``."""
    d = math.hypot(b[0] - a[0], b[1] - a[1])
    turn = abs(math.remainder(b[2] - a[2], 2 * math.pi))
    if d == 0.0 and turn == 0.0:
        return 0.0
    return BODY_TIME_FIXED + BODY_TIME_PER_M * d + BODY_TIME_PER_RAD * turn


def ee_time(a0, a1) -> float:
    """Estimated time (s) of an end-effector move between anchors at ``a0`` and ``a1``."""
    return EE_TIME_FIXED + EE_TIME_PER_M * math.hypot(a1[0] - a0[0], a1[1] - a0[1])


class StanceGraph:
    """The stance graph of a model, a start and a goal, with its edges computed once.

    Parameters
    ----------
    model : PlanarStanceModel (or a 3D model with the same methods)
    start_pose : array_like, shape (3,)
    start_stance : sequence of int
    goal : array_like, shape (2,) or (3,)
        Goal position (and heading).
    """

    def __init__(self, model, start_pose, start_stance, goal):
        self.model = model
        self.start_pose = np.asarray(start_pose, float)
        self.start_stance = tuple(int(a) for a in start_stance)
        self.goal = np.asarray(goal, float)
        self.n_anchors = len(model.anchors)
        self._moves: dict = {}
        self._paths: dict = {}
        self._goal: dict = {}
        self.blocked: dict = {}     # state -> {reason: count} of refused moves

    # --- edges --------------------------------------------------------------------------------
    def move(self, stance, boom, anchor):
        """The transition of boom ``boom`` of ``stance`` to ``anchor``: ``(pose, quality,
        risk, reason)`` with ``pose`` None (and a reason code) when no pose serves."""
        new = stance[:boom] + (anchor,) + stance[boom + 1:]
        key = (min(stance, new), max(stance, new), boom)
        hit = self._moves.get(key)
        if hit is None:
            hit = self._compute_move(stance, boom, anchor, new)
            self._moves[key] = hit
        pose, quality, reason = hit
        if pose is None:
            return None, 0.0, 0.0, reason
        booms = list(range(self.model.n_booms))
        risk = float(self.model.hold_risk(booms, new, pose[None])[0])
        return pose, quality, risk, reason

    def _compute_move(self, stance, boom, anchor, new):
        model = self.model
        ids = list(stance) + [anchor]
        if not model.could_reach(ids):
            return None, 0.0, sm.TOO_LONG
        booms = list(range(model.n_booms))
        holding = [i for i in booms if i != boom]
        cand = model.candidate_poses(booms + [boom], ids)
        if len(cand) == 0:
            return None, 0.0, sm.NO_POSE
        codes = model.check_poses(booms, stance, cand)
        ok = codes == 0
        if ok.any():
            c2 = model.check_poses(booms, new, cand[ok])
            codes[np.flatnonzero(ok)[c2 != 0]] = c2[c2 != 0]
            ok = codes == 0
        if not ok.any():
            return None, 0.0, int(np.bincount(codes).argmax()) if codes.any() else sm.NO_POSE
        cand = cand[ok]
        quality = model.hold_quality(holding, [stance[i] for i in holding], cand)
        if model.check_commands:     # the paper's pinv: the four-boom stances must track too
            quality = np.minimum(quality, np.minimum(model.pinv_capability(stance, cand),
                                                     model.pinv_capability(new, cand)))
        order = np.argsort(-quality, kind="stable")
        last = sm.NO_POSE
        for j in order[:8]:        # the best poses whose end-effector path is clear
            if quality[j] <= 0.0:
                break
            reason = model.tip_path_reason(stance, boom, anchor, cand[j])
            if reason == sm.OK:
                return cand[j], float(quality[j]), sm.OK
            last = reason
        return None, 0.0, last

    def body_path(self, stance, start, end) -> int:
        """Reason code of the straight body path from ``start`` to ``end`` under ``stance``."""
        key = (stance, tuple(start), tuple(end))
        hit = self._paths.get(key)
        if hit is None:
            hit = self.model.body_path_reason(list(stance), start, end)
            self._paths[key] = hit
        return hit

    def goal_reach(self, stance, pose):
        """The goal pose to end at from ``(stance, pose)``: ``(goal_pose, quality, reason)``
        (the best-quality clear one; ``goal_pose`` None and a reason when none is)."""
        key = (stance, tuple(pose))
        hit = self._goal.get(key)
        if hit is not None:
            return hit
        model = self.model
        booms = list(range(model.n_booms))
        cands = model.goal_poses(self.goal)
        codes = model.check_poses(booms, stance, cands)
        best, best_q, reason = None, -1.0, int(codes[codes != 0][0]) if (codes != 0).all() else 0
        for j in np.flatnonzero(codes == 0):
            r = self.body_path(stance, tuple(pose), tuple(cands[j]))
            if r != sm.OK:
                reason = r
                continue
            q = float(model.hold_quality(booms, stance, cands[j][None])[0])
            if q > best_q:
                best, best_q = cands[j], q
        hit = (best, best_q, sm.OK if best is not None else reason)
        self._goal[key] = hit
        return hit

    def successors(self, stance, pose):
        """The moves out of state ``(stance, pose)``: yields ``(boom, anchor, move_pose,
        quality, risk)`` for every adjacent stance whose move and body path are clear, and
        records the reasons of the refused ones in :attr:`blocked`."""
        held = set(stance)
        counts = self.blocked.setdefault((stance, tuple(pose)), {})
        for boom in range(self.model.n_booms):
            for anchor in range(self.n_anchors):
                if anchor in held:
                    continue
                mp, q, risk, reason = self.move(stance, boom, anchor)
                if mp is None:
                    counts[reason] = counts.get(reason, 0) + 1
                    continue
                r = self.body_path(stance, tuple(pose), tuple(mp))
                if r != sm.OK:
                    counts[r] = counts.get(r, 0) + 1
                    continue
                yield boom, anchor, mp, q, risk


def _cost(objective, moves, time, risk):
    if objective == "moves":
        return (moves, time)
    if objective == "time":
        return (time, moves)
    return (int(round(risk / RISK_UNIT)), moves, time)


def _add(objective, cost, moves, time, risk):
    return tuple(a + b for a, b in zip(cost, _cost(objective, moves, time, risk)))


def _heuristic(graph, objective, stance, pose):
    """Admissible, consistent lower bound of the cost to go (per cost component).

    Moves: the booms whose anchor cannot be reached from any pose at the goal (farther than
    ``b_max`` plus the shoulder radius from the goal position) must each move at least once.
    Time: the straight-line body distance to the goal at ``BODY_TIME_PER_M``."""
    model = graph.model
    radius = model.b_max + float(np.max(np.hypot(model.corners[:, 0], model.corners[:, 1])))
    a = model.anchors[list(stance)]
    far = int(np.sum(np.hypot(a[:, 0] - graph.goal[0], a[:, 1] - graph.goal[1]) > radius))
    t = BODY_TIME_PER_M * math.hypot(graph.goal[0] - pose[0], graph.goal[1] - pose[1])
    return _cost(objective, far, far * EE_TIME_FIXED + t, 0.0)


def search(graph: StanceGraph, objective: str = "moves", max_states: int = MAX_STATES,
           heuristic: bool = True) -> Route:
    """A* over the states of ``graph`` for ``objective``.

    Returns
    -------
    Route
        An optimal route in the stance graph for the objective.

    Raises
    ------
    NoRoute
        If no state that can end at the goal is reachable (naming the farthest state and what
        blocked it), or after ``max_states`` expansions.
    """
    if objective not in OBJECTIVES:
        raise InputError("--objective", f"unknown objective {objective!r}: give one of "
                         f"{', '.join(OBJECTIVES)}")
    model = graph.model
    start = (graph.start_stance, tuple(float(v) for v in graph.start_pose))
    zero = _cost(objective, 0, 0.0, 0.0)
    best = {start: zero}
    parent = {start: None}
    tie = 0
    h0 = _heuristic(graph, objective, *start) if heuristic else zero
    heap = [(_add(objective, h0, 0, 0.0, 0.0), tie, zero, start, None)]
    closed = set()
    expanded = 0
    goal_found = None
    nearest = (math.inf, start)
    while heap:
        f, _, g, state, _ = heapq.heappop(heap)
        if state in closed:
            continue
        if state[0] == "goal":
            goal_found = (g, state)
            break
        closed.add(state)
        expanded += 1
        if expanded > max_states:
            raise NoRoute(f"no route: the search stopped after {max_states:,} stances "
                          "(the limit) without reaching the goal", {}, expanded)
        stance, pose = state
        dist = math.hypot(graph.goal[0] - pose[0], graph.goal[1] - pose[1])
        if dist < nearest[0]:
            nearest = (dist, state)
        gp, gq, _ = graph.goal_reach(stance, pose)
        if gp is not None:
            goal_state = ("goal", (stance, pose), tuple(float(v) for v in gp))
            cost = _add(objective, g, 0, body_time(pose, gp), 0.0)
            if cost < best.get(goal_state, (math.inf,)):
                best[goal_state] = cost
                parent[goal_state] = (state, None)
                tie += 1
                heapq.heappush(heap, (cost, tie, cost, goal_state, None))
        a_pos = model.anchors
        for boom, anchor, mp, q, risk in graph.successors(stance, pose):
            new = stance[:boom] + (anchor,) + stance[boom + 1:]
            nxt = (new, tuple(float(v) for v in mp))
            if nxt in closed:
                continue
            step_t = body_time(pose, mp) + ee_time(a_pos[stance[boom]], a_pos[anchor])
            cost = _add(objective, g, 1, step_t, risk)
            if cost < best.get(nxt, (math.inf,)):
                best[nxt] = cost
                parent[nxt] = (state, (boom, anchor, mp, q, risk))
                tie += 1
                h = _heuristic(graph, objective, *nxt) if heuristic else zero
                heapq.heappush(heap, (tuple(a + b for a, b in zip(cost, h)), tie, cost, nxt,
                                      None))
    if goal_found is None:
        raise _no_route(graph, nearest[1], nearest[0], expanded)
    cost, goal_state = goal_found
    moves = []
    state = goal_state
    while True:
        link = parent[state]
        if link is None:
            break
        prev, mv = link
        if mv is not None:
            boom, anchor, mp, q, risk = mv
            moves.append(Move(boom, anchor, np.asarray(mp, float), state[0], q, risk))
        state = prev
    moves.reverse()
    final_stance, final_pose = goal_state[1]
    gp, gq, _ = graph.goal_reach(final_stance, final_pose)
    booms = list(range(model.n_booms))
    route = Route(graph.start_stance, graph.start_pose.copy(), np.asarray(gp, float), moves,
                  cost, objective, expanded, gq)
    route.extra["start_quality"] = float(model.hold_quality(booms, graph.start_stance,
                                                            graph.start_pose[None])[0])
    route.extra["start_risk"] = float(model.hold_risk(booms, graph.start_stance,
                                                      graph.start_pose[None])[0])
    return route


def _no_route(graph, state, dist, expanded) -> NoRoute:
    stance, pose = state
    _, _, goal_reason = graph.goal_reach(stance, pose)
    counts = graph.blocked.get((stance, tuple(pose)), {})
    parts = [f"the goal from there: {sm.REASONS.get(goal_reason, 'blocked')}"]
    if counts:
        top = sorted(counts.items(), key=lambda kv: (-kv[1], kv[0]))[:3]
        parts.append("its other moves blocked because " + "; ".join(
            f"{sm.REASONS.get(r, r)} ({n})" for r, n in top))
    where = f"({pose[0]:.2f} m, {pose[1]:.2f} m, {pose[2]:.2f} rad)"
    goal = ", ".join(f"{v:g}" for v in graph.goal)
    msg = (f"no route to the goal ({goal}) in {expanded} stances: the farthest stance reached "
           f"holds anchors {list(stance)} with the body at {where}, {dist:.2f} m from the goal; "
           + "; ".join(parts))
    return NoRoute(msg, {"stance": list(stance), "pose": list(pose), "distance": dist},
                   expanded)


def plan_route(scenario, goal, objective: str = "moves", model=None, **model_options) -> Route:
    """Plan a route for a scenario's robot from its start to ``goal``.

    Parameters
    ----------
    scenario : reachbot.scenario.Scenario
        Its world, robot and start are used; its waypoints are ignored.
    goal : sequence of float
        ``(x, y)`` or ``(x, y, phi)``, m and rad.
    objective : {"moves", "risk", "time"}
    model : stance model, optional
        Default :class:`reachbot.planning.stance_model.PlanarStanceModel` of the scenario.

    Raises
    ------
    NoRoute, reachbot.errors.InputError
    """
    goal = check_goal(goal)
    if model is None:
        model = PlanarStanceModel(scenario, **model_options)
    graph = StanceGraph(model, scenario.start.body, scenario.start.grasp, goal)
    route = search(graph, objective)
    route.extra["graph"] = graph
    return route


def check_goal(goal, field: str = "--goal") -> np.ndarray:
    """A goal as an array of 2 or 3 finite numbers (planar), else :class:`InputError`."""
    try:
        g = np.asarray([float(v) for v in goal], float)
    except (TypeError, ValueError):
        raise InputError(field, f"give X,Y or X,Y,PHI as numbers (got {goal!r})") from None
    if len(g) not in (2, 3):
        raise InputError(field, f"give X,Y or X,Y,PHI (got {len(g)} numbers)")
    if not np.all(np.isfinite(g)) or np.max(np.abs(g)) > 1e6:
        raise InputError(field, "must be finite numbers within 1e6 m")
    return g


__all__ = ["NoRoute", "Route", "Move", "StanceGraph", "search", "plan_route", "check_goal",
           "OBJECTIVES", "ScenarioError"]
