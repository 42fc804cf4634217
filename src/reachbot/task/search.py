"""The stance choice: over every assignment of the robot's booms to the scenario's anchors that
holds the body at a pose, the one whose least task wrench (:func:`reachbot.task.capacity.
least_wrench`) is largest.

Candidates: every one-to-one assignment in which each boom reaches its anchor within its joint
ranges from the pose (:func:`reachbot.compare.reach.in_reach`: the reach test of the scenario
check). A candidate *holds the body* when the scenario, its start stance replaced by it at the
pose and no waypoints, passes the scenario check (:func:`stance_problem`: the loader's own
validation with the planner's physical checks, :mod:`reachbot.scenario.checks`; in the plane
also the planner's pose check, which sees booms crossing).

The search is complete, so the answer is exact (a gap of 0, up to the LP tolerance
:data:`TOL`): every candidate (at most :data:`MAX_ASSIGNMENTS`; more are refused) is either
evaluated or shown by a bound to be unable to beat the incumbent. The bound is weak LP duality
(:class:`PairTable`, as the published stance program bounds its subtrees,
:mod:`reachbot.stance_program.program`): the multipliers of every direction LP solved give, for
each candidate, an upper bound of its capacity in that direction, additive over its (boom,
anchor) pairs and so computed for all candidates at once. The start stance is evaluated first
(the first incumbent when it holds); then, best first, the candidate of largest bound: its
directions from the incumbent's weakest, dropped at the first capacity at or below the
incumbent's value; a candidate that beats the incumbent is put to the scenario check and, if
it holds, is the new incumbent. The search stops when no candidate left has a bound above the
incumbent (ties keep the earlier one, so the result is deterministic).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from reachbot.compare.arm import Robot
from reachbot.errors import InputError, ScenarioError
from reachbot.task.capacity import StanceLP, least_wrench, stance_lp, task_column

#: Most candidate assignments the exhaustive search takes (about 1 to 3 ms of LP each).
MAX_ASSIGNMENTS = 200_000
#: Multipliers of the bound kept per direction (each costs one pass over the candidates).
MAX_CUTS = 24
#: Relative improvement a candidate needs to replace the incumbent (ties keep the first).
TOL = 1e-7


def candidate_table(robot: Robot, pose, anchors) -> np.ndarray:
    """Which boom reaches each anchor from ``pose``: shape (N, m) bool."""
    from reachbot.compare.reach import in_reach

    return in_reach(robot, pose, anchors)


def count_assignments(ok: np.ndarray, limit: int | None = None) -> int:
    """The number of one-to-one assignments of the ``m`` booms (columns of ``ok``) to anchors
    (rows) each boom reaches, counted by recursion; past ``limit`` it stops and returns a
    number above ``limit``."""
    m = ok.shape[1]
    cols = [np.flatnonzero(ok[:, i]) for i in range(m)]
    total = 0
    cap = math.inf if limit is None else limit

    def rec(i, used):
        nonlocal total
        if total > cap:
            return
        if i == m:
            total += 1
            return
        for a in cols[i]:
            if a not in used:
                used.add(a)
                rec(i + 1, used)
                used.discard(a)

    rec(0, set())
    return total


def assignments(ok: np.ndarray):
    """Every one-to-one assignment (tuple of anchors, boom order) within ``ok``, in
    lexicographic order."""
    m = ok.shape[1]
    cols = [np.flatnonzero(ok[:, i]).tolist() for i in range(m)]
    out = []

    def rec(i, chosen):
        if i == m:
            out.append(tuple(chosen))
            return
        for a in cols[i]:
            if a not in chosen:
                chosen.append(a)
                rec(i + 1, chosen)
                chosen.pop()

    rec(0, [])
    return out


def stance_scenario_data(scenario, grasp, pose) -> dict:
    """The scenario's data with its start at ``pose`` holding ``grasp`` and one body waypoint
    there (the scenario check's view of a single stance)."""
    data = scenario.model_dump(mode="json")
    dim = scenario.dimension
    pose = [float(v) for v in pose]
    start = dict(data["start"])
    start["grasp"] = [int(a) for a in grasp]
    start["body"] = pose[:3] if dim == 3 else pose
    wp = {"body": start["body"]}
    if dim == 3:
        start["attitude"] = pose[3:7]
        wp["attitude"] = pose[3:7]
    data["start"] = start
    data["waypoint"] = [wp]
    data.pop("failure", None)
    return data


_PLANAR_MODELS: dict = {}


def _planar_model(scenario):
    """The planner's planar stance model of ``scenario`` with no reach margin (cached)."""
    from reachbot.planning.stance_model import PlanarStanceModel

    key = id(scenario)
    if key not in _PLANAR_MODELS or _PLANAR_MODELS[key][0] is not scenario:
        _PLANAR_MODELS.clear()
        _PLANAR_MODELS[key] = (scenario, PlanarStanceModel(scenario, reach_margin=0.0))
    return _PLANAR_MODELS[key][1]


def stance_problem(scenario, grasp, pose) -> str | None:
    """Why booms on ``grasp`` cannot hold the body at ``pose``, or None: they can.

    The scenario check (the loader's validation of :func:`stance_scenario_data`); in the
    plane also the planner's pose check with no reach margin
    (:meth:`reachbot.planning.stance_model.PlanarStanceModel.check_poses`: no two booms
    crossing, none through the body or a wall, the body clear of the walls), which the planar
    scenario check does not make; its grip test at the design load is left out (the tension
    planner weighs the grips). The 3D scenario check already tests the booms' clearance, the
    terrain and the hold.
    """
    from reachbot.scenario.loader import validate

    try:
        validate(stance_scenario_data(scenario, grasp, pose))
    except ScenarioError as exc:
        return str(exc)
    if scenario.dimension == 2:
        from reachbot.planning.stance_model import GRIP, OK

        model = _planar_model(scenario)
        code = int(model.check_poses(range(model.n_booms), list(grasp),
                                     np.asarray(pose, float)[None])[0])
        if code not in (OK, GRIP):
            return f"start: {model.reasons[code]}"
    return None


@dataclass
class Candidate:
    """A stance evaluated: its anchors, LP, least task wrench (N) and capacities (N per
    direction, NaN where not computed), and the scenario check's answer (None: it holds)."""

    anchors: tuple
    lp: StanceLP | None
    value: float
    scales: np.ndarray
    problem: str | None = None

    @property
    def valid(self) -> bool:
        return self.problem is None and self.lp is not None


@dataclass
class SearchResult:
    """What :func:`best_stance` found.

    Attributes
    ----------
    best : Candidate or None
        The chosen stance (None: no candidate holds the body).
    candidates : int
        Assignments within reach (searched exhaustively).
    checked : int
        Candidates put to the scenario check.
    lps : int
        Direction LPs solved.
    gap : float
        Optimality gap, N: 0 (the search is exhaustive).
    """

    best: Candidate | None
    candidates: int
    checked: int
    lps: int
    gap: float = 0.0
    nodes: int = 0


def evaluate(robot, scenario, pose, anchors_xyz, normals, grasp, directions, point,
             check: bool = True) -> Candidate:
    """One stance's :class:`Candidate`, every direction computed."""
    grasp = tuple(int(a) for a in grasp)
    lp = stance_lp(robot, pose, anchors_xyz[list(grasp)], normals[list(grasp)], grasp,
                   scenario.robot.gripper.gripper(), scenario.robot.boom.section())
    problem = stance_problem(scenario, grasp, pose) if check else None
    if lp is None:
        return Candidate(grasp, None, -math.inf, np.full(len(directions), -math.inf),
                         problem or "a boom cannot reach its anchor")
    v, s, _ = least_wrench(lp, directions, point)
    return Candidate(grasp, lp, v, s, problem)


class PairTable:
    """Per (boom, anchor) pair, what the search's bound needs of the stance LP
    (:class:`reachbot.task.capacity.StanceLP`): the LP is block-separable by boom except for
    its equilibrium rows, ``sum_i A_i w_i + s col = b0 + sum_i beta_i``.

    For any multipliers ``y`` of the equilibrium rows with ``y . col > 0``, weak duality bounds
    the capacity of every stance (:meth:`bound`)::

        s <= (y . b0 + sum_i [y . beta_i + max_{w in W_i} (-A_i^T y) . w]) / (y . col)

    with ``W_i`` the polytope of tip forces boom ``i`` may give on its anchor (its effort,
    Euler and cone rows): its support function is the largest value over its vertices
    (:func:`_vertices`). The blocks are sliced from the LPs of
    :func:`reachbot.task.capacity.stance_lp` (the rows of :func:`reachbot.compare.pull._model`),
    ``beta_i`` from :func:`reachbot.compare.arm.mass_points` and the pull's moment.

    Attributes
    ----------
    cols : list of numpy.ndarray
        Anchors each boom reaches.
    A : dict
        ``(i, a)`` -> ``A_i``, shape (n_eq, dim).
    beta : dict
        ``(i, a)`` -> ``beta_i``, shape (n_eq,).
    vertices : dict
        ``(i, a)`` -> vertices of ``W_i``, shape (n_v, dim) (empty: the pair holds nothing).
    b0 : numpy.ndarray, shape (n_eq,)
    """

    def __init__(self, robot, pose, anchors, normals, ok, gripper, section):
        from reachbot.compare.arm import mass_points
        from reachbot.compare.pull import _moment

        dim, m = robot.dim, robot.n_limbs
        self.cols = [np.flatnonzero(ok[:, i]) for i in range(m)]
        self.A, self.beta, self.vertices = {}, {}, {}
        self.b0 = None
        c = np.asarray(pose, float)[:dim]
        rounds = max((len(col) for col in self.cols), default=0)
        g = robot.gravity
        for r in range(rounds):
            grasp = [int(col[r % len(col)]) if len(col) else 0 for col in self.cols]
            lp = stance_lp(robot, pose, anchors[grasp], normals[grasp], grasp, gripper,
                           section)
            if lp is None:                 # a boom with no anchor in reach
                continue
            masses = mass_points(robot, pose, lp.q)
            betas = []
            for i in range(m):
                mom = np.zeros(lp.A.shape[0] - dim)
                for mk, _, xk in masses[i]:
                    mom += np.atleast_1d(_moment(xk - c, mk * g, dim))
                betas.append(np.concatenate([np.zeros(dim), mom]))
            if self.b0 is None:
                self.b0 = lp.b - np.sum(betas, axis=0)
            for i in range(m):
                key = (i, grasp[i])
                if key in self.A or not len(self.cols[i]):
                    continue
                blk = slice(dim * i, dim * i + dim)
                self.A[key] = lp.A[:, blk].copy()
                self.beta[key] = betas[i]
                mask = np.ones(lp.G.shape[1], bool)
                mask[blk] = False
                rows = np.flatnonzero(np.all(lp.G[:, mask] == 0.0, axis=1)
                                      & np.any(lp.G[:, blk] != 0.0, axis=1))
                self.vertices[key] = _vertices(lp.G[rows][:, blk], lp.h[rows])

    def scores(self, y, n_anchors: int) -> np.ndarray:
        """``y . beta_i + max_{w in W_i} (-A_i^T y) . w`` per boom and anchor, shape
        (m, n_anchors) (``-inf``: out of reach, or the pair holds nothing)."""
        out = np.full((len(self.cols), n_anchors), -math.inf)
        for (i, a), A in self.A.items():
            V = self.vertices[(i, a)]
            if len(V):
                out[i, a] = float(y @ self.beta[(i, a)]) + float(np.max(V @ (-A.T @ y)))
        return out


def _vertices(G, h, tol: float = 1e-9) -> np.ndarray:
    """Vertices of the bounded polytope ``{w : G w <= h}`` in R^dim (dim = 2 or 3): every
    intersection of ``dim`` of its planes that meets all of them (to ``tol`` relative)."""
    import itertools

    dim = G.shape[1]
    scale = np.maximum(1.0, np.abs(h))
    pts = []
    for rows in itertools.combinations(range(len(G)), dim):
        M = G[list(rows)]
        if abs(np.linalg.det(M)) < 1e-12 * max(1.0, float(np.abs(M).max())) ** dim:
            continue
        w = np.linalg.solve(M, h[list(rows)])
        if np.all(G @ w <= h + tol * scale * (1.0 + float(np.abs(w).max()))):
            pts.append(w)
    return np.array(pts).reshape(-1, dim)


def best_stance(robot: Robot, scenario, pose, directions, point, start=None,
                limit: int = MAX_ASSIGNMENTS) -> SearchResult:
    """The stance of largest least task wrench at ``point`` (module notes).

    Parameters
    ----------
    robot : reachbot.compare.arm.Robot
        The scenario's ReachBot (:func:`reachbot.compare.arm.reachbot_robot`).
    pose : array_like
        Body pose, ``C_w``.
    directions : array_like, shape (K, 3 or 6)
        Unit task wrenches.
    point : array_like, shape (dim,)
    start : sequence of int, optional
        The first incumbent (the scenario's start stance), if it holds.
    limit : int
        Most candidates; more raise :class:`reachbot.errors.InputError`.
    """
    from reachbot.planning.waypoints import scenario_anchor_normals

    dim = robot.dim
    m = robot.n_limbs
    anchors = np.asarray(scenario.world.anchors, float).reshape(-1, dim)
    normals = scenario_anchor_normals(scenario)
    ok = candidate_table(robot, pose, anchors)
    n = count_assignments(ok, limit)
    if n > limit:
        raise InputError("scenario", f"more than {limit:,} assignments of the "
                         f"{m} booms to the anchors they reach from the body pose "
                         "(the exhaustive search's bound); give a world with fewer anchors "
                         "within reach")
    gripper = scenario.robot.gripper.gripper()
    section = scenario.robot.boom.section()
    dirs = np.asarray(directions, float)
    table = PairTable(robot, pose, anchors, normals, ok, gripper, section)
    leaves = np.array(assignments(ok), dtype=np.int64).reshape(-1, m)
    ub = np.full(len(leaves), math.inf)         # each candidate's bound (least over the cuts)
    done = np.zeros(len(leaves), bool)
    rows = np.arange(m)
    best, checked, lps, nodes = None, 0, 0, 0
    order = None
    kept: dict = {}                             # multipliers kept per direction

    def learn(duals):
        """Tighten every candidate's bound with the multipliers of the LPs just solved."""
        for k, y in duals:
            col = task_column(pose, dirs[k], point, dim)
            for sign in (1.0, -1.0):
                yy = sign * y
                den = float(yy @ col)
                if den > 1e-12:
                    if kept.get(k, 0) >= MAX_CUTS:
                        break
                    kept[k] = kept.get(k, 0) + 1
                    S = table.scores(yy, len(anchors))
                    total = float(yy @ table.b0) + S[rows, leaves].sum(axis=1)
                    np.minimum(ub, total / den, out=ub)
                    break

    def admit(grasp, lp, v, s):
        nonlocal best, order
        best = Candidate(grasp, lp, v, s)
        order = np.argsort(s, kind="stable").tolist()

    index = {tuple(g): k for k, g in enumerate(leaves.tolist())}
    if start is not None and tuple(int(a) for a in start) in index:
        k0 = index[tuple(int(a) for a in start)]
        done[k0] = True
        nodes += 1
        c = evaluate(robot, scenario, pose, anchors, normals, start, dirs, point)
        checked += 1
        if c.lp is not None:
            duals = []
            least_wrench(c.lp, dirs, point, duals=duals)
            lps += len(dirs)
            learn(duals)
            if c.valid and np.isfinite(c.value):
                admit(c.anchors, c.lp, c.value, c.scales)
    while len(leaves):
        bar = -math.inf if best is None else best.value * (1.0 + TOL) + TOL
        k = int(np.argmax(np.where(done, -math.inf, ub)))
        if done[k] or ub[k] <= bar:
            break                                # no candidate left can beat the incumbent
        done[k] = True
        nodes += 1
        grasp = tuple(int(a) for a in leaves[k])
        lp = stance_lp(robot, pose, anchors[list(grasp)], normals[list(grasp)], grasp,
                       gripper, section)
        if lp is None:
            continue
        duals = []
        v, s, full = least_wrench(lp, dirs, point, stop_below=bar, order=order, duals=duals)
        lps += int(np.count_nonzero(~np.isnan(s)))
        learn(duals)
        if not full or not np.isfinite(v) or v <= bar:
            continue
        checked += 1
        if stance_problem(scenario, grasp, pose) is not None:
            continue
        admit(grasp, lp, v, s)
    return SearchResult(best, n, checked, lps, 0.0, nodes)


def nearest_stance(robot: Robot, scenario, pose, point) -> tuple | None:
    """The stance nearest the point: of the candidates that hold the body, the one of least
    summed anchor distance to ``point`` (ties: lexicographic); None if none holds."""
    dim = robot.dim
    anchors = np.asarray(scenario.world.anchors, float).reshape(-1, dim)
    ok = candidate_table(robot, pose, anchors)
    if count_assignments(ok, MAX_ASSIGNMENTS) > MAX_ASSIGNMENTS:
        return None
    cands = assignments(ok)
    d = np.linalg.norm(anchors - np.asarray(point, float), axis=1)
    keys = np.array([d[list(g)].sum() for g in cands])
    for k in np.argsort(keys, kind="stable"):
        if stance_problem(scenario, cands[k], pose) is None:
            return cands[k]
    return None


__all__ = ["Candidate", "MAX_ASSIGNMENTS", "SearchResult", "TOL", "assignments",
           "best_stance", "candidate_table", "count_assignments", "evaluate", "nearest_stance",
           "stance_problem", "stance_scenario_data"]
