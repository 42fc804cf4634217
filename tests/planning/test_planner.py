"""The stance planner: complete and optimal against exhaustive enumeration, clear of walls and
crossings by an independent check, compiled checks equal to their NumPy references, and the
plans traversed by the simulator -- for the four corner booms and for planar robots of 3 and 6
booms (``tests/data/three_booms.toml``, ``six_booms.toml``)."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest

import reachbot
from reachbot.planning import _geometry as geo
from reachbot.planning import planner as P
from reachbot.planning import stance_model as sm
from reachbot.planning.result import load_plan_input
from reachbot.planning.stance_model import PlanarStanceModel
from reachbot.planning.worlds import goal_of, world_toml

# small generated worlds (8 m, 8 anchors): routes of 2 to 7 moves, and two without a route
ROUTED = [("hallway", 0), ("hallway", 7), ("cave", 0), ("cave", 3), ("cave", 5)]
NO_ROUTE = [("cave", 1), ("hallway", 0)]     # the hallway's goal moved past its anchors
FAR = (20.0, 2.0)
DATA = Path(__file__).parents[1] / "data"
#: Boom shoulders (body frame) of the robots of other boom counts, as the data files give them
LAYOUTS = {n: reachbot.load_scenario(DATA / f"{name}_booms.toml").robot.shoulders()
           for n, name in ((3, "three"), (6, "six"))}


def small_world(tmp_path, kind, seed, booms=4):
    text = world_toml(kind, seed, 8.0, 8, None if booms == 4 else LAYOUTS[booms])
    path = tmp_path / f"{kind}-{seed}-{booms}.toml"
    path.write_text(text)
    return load_plan_input(path), goal_of(text, 8.0)


def graph(base, goal, objective="moves"):
    g = P.StanceGraph(PlanarStanceModel(base), base.start.body, base.start.grasp, goal)
    g.need_risk = objective == "risk"
    return g


# (booms, kind, seed): the 3- and 6-boom worlds route in 1 to 11 moves
N_BOOM_ROUTED = [(3, "cave", 3), (6, "hallway", 0), (6, "cave", 0)]


@pytest.mark.parametrize("booms,kind,seed", [(4, "hallway", 0), (4, "cave", 0), (4, "cave", 5)]
                         + N_BOOM_ROUTED
                         + [pytest.param(4, k, s, marks=pytest.mark.slow)
                            for k, s in (("hallway", 7), ("cave", 3))]
                         + [pytest.param(n, k, s, marks=pytest.mark.slow)
                            for n, k, s in ((3, "hallway", 0), (3, "cave", 0), (6, "cave", 1))])
@pytest.mark.parametrize("objective", P.OBJECTIVES)
def test_optimal_against_exhaustive_enumeration(tmp_path, booms, kind, seed, objective):
    base, goal = small_world(tmp_path, kind, seed, booms)
    assert base.robot.n_booms == booms
    route = P.search(graph(base, goal, objective), objective)
    best, n_states = P.exhaustive(graph(base, goal, objective), objective)
    assert n_states > 50
    assert best is not None
    assert route.cost[0] == best[0] and route.cost[1:] == pytest.approx(best[1:], abs=1e-9)
    # and the route's cost is what its moves add up to
    pose, stance, total = base.start.body, tuple(base.start.grasp), 0.0
    anchors = np.asarray(base.world.anchors, float)
    times = P.TIME_MODELS[2]
    for m in route.moves:
        length = float(np.linalg.norm(anchors[m.anchor] - anchors[stance[m.boom]]))
        total += P.body_time(pose, m.pose, times) + P.ee_time(length, times)
        pose, stance = m.pose, m.stance
    total += P.body_time(pose, route.goal_pose, times)
    assert total == pytest.approx(route.cost[{"moves": 1, "time": 0, "risk": 2}[objective]])


@pytest.mark.parametrize("kind,seed,booms", [(k, s, 4) for k, s in NO_ROUTE]
                         + [("hallway", 2, 3)])
def test_complete_no_route_only_where_enumeration_finds_none(tmp_path, kind, seed, booms):
    base, goal = small_world(tmp_path, kind, seed, booms)
    goal = FAR if (kind, booms) == ("hallway", 4) else goal
    best, _ = P.exhaustive(graph(base, goal))
    assert best is None
    with pytest.raises(P.NoRoute, match="no route") as exc:
        P.search(graph(base, goal))
    assert "farthest stance reached holds anchors" in exc.value.message


def test_heuristic_search_expands_fewer_states_and_finds_the_same_optimum(tmp_path):
    base, goal = small_world(tmp_path, "cave", 0)
    with_h = P.search(graph(base, goal))
    without = P.search(graph(base, goal), heuristic=False)
    assert with_h.cost == without.cost
    assert with_h.expanded < without.expanded


def test_an_inflated_heuristic_is_caught_by_the_optimality_check(tmp_path):
    """The comparison with enumeration has teeth: inflating the heuristic (weighted A*) gives
    a costlier route on at least one of the small worlds."""
    worse = 0
    for kind, seed in ROUTED:
        base, goal = small_world(tmp_path, kind, seed)
        best, _ = P.exhaustive(graph(base, goal, "time"), "time")
        got = P.search(graph(base, goal, "time"), "time", weight=4.0).cost
        worse += got[0] > best[0] + 1e-9
    assert worse >= 1


def _crosses(p0, p1, q0, q1, keep=1.0):
    """Independent segment test: solve p0 + t (p1 - p0) = q0 + u (q1 - q0) with numpy.linalg."""
    a = np.column_stack([p1 - p0, q0 - q1])
    if abs(np.linalg.det(a)) < 1e-12:
        return False
    t, u = np.linalg.solve(a, q0 - p0)
    return 0.0 <= t <= keep and 0.0 <= u <= 1.0


def _in_body(base, pose, points) -> np.ndarray:
    """Whether world points lie strictly inside the body rectangle at ``pose``."""
    length, width = base.robot.body_size
    c, s = np.cos(pose[2]), np.sin(pose[2])
    d = np.asarray(points, float) - np.asarray(pose[:2], float)
    bx, by = c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]
    return (np.abs(bx) < 0.5 * length - 1e-9) & (np.abs(by) < 0.5 * width - 1e-9)


def _clear(model, stance, pose):
    """Why a stance is not clear at a pose, checked from the scenario with numpy.linalg and
    sampling (None: it is): every grip in reach, no two booms crossing, no boom through a wall
    or through the body."""
    base = model.scenario
    shoulders = base.robot.shoulders()
    n = len(shoulders)
    c, s = np.cos(pose[2]), np.sin(pose[2])
    sh = np.asarray(pose[:2]) + shoulders @ np.array([[c, s], [-s, c]])
    a = model.anchors[list(stance)]
    assert len(stance) == n
    for i, j in itertools.combinations(range(n), 2):
        if _crosses(sh[i], a[i], sh[j], a[j]):
            return f"booms {i} and {j} cross"
    t = np.linspace(0.0, 1.0, 4001)[1:, None]
    for i in range(n):
        length = np.hypot(*(a[i] - sh[i]))
        if not base.robot.boom_min_length <= length <= base.robot.boom_max_length:
            return f"boom {i} is {length:.3f} m"
        for w0, w1 in model.walls:
            if _crosses(sh[i], a[i], w0, w1, 1.0 - model.clearance / length):
                return f"boom {i} passes through a wall"
        if np.any(_in_body(base, pose, sh[i] + t * (a[i] - sh[i]))):
            return f"boom {i} passes through the body"
    return None


def _resists(model, booms, stance, pose, radius, directions=24, seed=0) -> bool:
    """Whether booms ``booms`` on ``stance`` at ``pose`` resist every sampled body wrench of norm
    ``radius`` (N, N m at 1 m) within their limits: a linear programme per wrench over the
    tension ``|f_i| <= F`` and the lateral force ``|c_i| <= T / b_i`` of each boom, from the
    scenario (independent of the zonotope the planner measures)."""
    from scipy.optimize import linprog

    base = model.scenario
    shoulders = base.robot.shoulders()[list(booms)]
    grips = model.anchors[[stance[i] for i in booms]]
    c, s = np.cos(pose[2]), np.sin(pose[2])
    sh = np.asarray(pose[:2]) + shoulders @ np.array([[c, s], [-s, c]])
    d = grips - sh
    b = np.hypot(d[:, 0], d[:, 1])
    u = d / b[:, None]
    up = np.column_stack([-u[:, 1], u[:, 0]])
    r = grips - np.asarray(pose[:2])
    cols, bounds = [], []
    for i in range(len(booms)):
        for v, lim in ((u[i], base.robot.prismatic_force_limit),
                       (up[i], base.robot.revolute_torque_limit / b[i])):
            cols.append([v[0], v[1], r[i, 0] * v[1] - r[i, 1] * v[0]])
            bounds.append((-lim, lim))
    A = np.array(cols).T
    rng = np.random.default_rng(seed)
    for w in rng.normal(size=(directions, 3)):
        w *= radius / np.linalg.norm(w)
        res = linprog(np.zeros(A.shape[1]), A_eq=A, b_eq=-w, bounds=bounds, method="highs")
        if res.status != 0:
            return False
    return True


def _pinv_within_limits(model, stance, pose, radius, directions=24, seed=1) -> bool:
    """Whether the paper's ``pinv`` distribution of every sampled body wrench of norm ``radius``
    over all the booms of ``stance`` keeps every effort within its limit: ``x = H^+ w`` with an
    explicit pseudo-inverse of the grasp map, ``f_i = u_i . x_i``, ``tau_i = b_i u_perp_i . x_i``."""
    base = model.scenario
    shoulders = base.robot.shoulders()
    grips = model.anchors[list(stance)]
    c, s = np.cos(pose[2]), np.sin(pose[2])
    sh = np.asarray(pose[:2]) + shoulders @ np.array([[c, s], [-s, c]])
    r = grips - np.asarray(pose[:2])
    n = len(grips)
    H = np.zeros((3, 2 * n))
    for i in range(n):
        H[:, 2 * i:2 * i + 2] = [[1.0, 0.0], [0.0, 1.0], [-r[i, 1], r[i, 0]]]
    Hp = np.linalg.pinv(H)
    d = grips - sh
    b = np.hypot(d[:, 0], d[:, 1])
    u = d / b[:, None]
    rng = np.random.default_rng(seed)
    for w in rng.normal(size=(directions, 3)):
        x = (Hp @ (w * radius / np.linalg.norm(w))).reshape(n, 2)
        f = np.sum(u * x, axis=1)
        tau = b * (u[:, 0] * x[:, 1] - u[:, 1] * x[:, 0])
        if np.any(np.abs(f) > base.robot.prismatic_force_limit) or \
                np.any(np.abs(tau) > base.robot.revolute_torque_limit):
            return False
    return True


@pytest.mark.parametrize("kind,seed,booms", [(k, s, 4) for k, s in ROUTED[:3]]
                         + [(k, s, n) for n, k, s in N_BOOM_ROUTED])
def test_planned_stances_never_cross_or_pass_through_walls(tmp_path, kind, seed, booms):
    """Every planned stance, along its body paths and at its moves, checked independently
    (:func:`_clear`), and the quality each move claims resisted by its holding booms."""
    base, goal = small_world(tmp_path, kind, seed, booms)
    model = PlanarStanceModel(base)
    route = P.search(P.StanceGraph(model, base.start.body, base.start.grasp, goal))
    stance, pose = tuple(base.start.grasp), np.asarray(base.start.body, float)
    checked = 0
    for m in route.moves + [None]:
        end = route.goal_pose if m is None else m.pose
        for p in model.path_poses(pose, end):          # the body path under the stance
            assert _clear(model, stance, p) is None
            checked += 1
        if m is not None:                               # and the new stance at the move
            assert _clear(model, m.stance, m.pose) is None
            holding = [i for i in range(booms) if i != m.boom]
            assert m.quality > 0.0
            assert _resists(model, holding, stance, m.pose, 0.999 * m.quality)
            # the check has teeth: half as much again as the holding booms' capability is not
            # resisted in every direction
            cap = model.hold_quality(holding, [stance[i] for i in holding], m.pose[None])[0]
            assert not _resists(model, holding, stance, m.pose, 1.5 * cap, 200)
            if base.controller.distribution == "pinv":
                for st in (stance, m.stance):
                    assert _pinv_within_limits(model, st, m.pose, 0.999 * m.quality)
                    pinv_cap = model.pinv_capability(st, m.pose[None])[0]
                    assert not _pinv_within_limits(model, st, m.pose, 1.5 * pinv_cap, 200)
            stance, pose = m.stance, m.pose
    assert checked > 10


#: Shoulders off the corners and off the outline: on an edge, outside the body, at its centre
ODD = [[0.15, 0.10], [0.30, 0.0], [-0.15, -0.10], [0.0, 0.0], [0.05, -0.10]]


def layout_world(tmp_path, layout):
    """A world and its stance model: the planner's cave file for the four corner booms, a
    generated cave for the 6-boom robot and for the :data:`ODD` shoulders."""
    if layout == 4:
        base = load_plan_input("tests/data/cave.toml")
    else:
        text = world_toml("cave", 0, 8.0, 8, LAYOUTS.get(layout, ODD))
        path = tmp_path / "layout.toml"
        path.write_text(text)
        base = load_plan_input(path)
    return base, PlanarStanceModel(base)


@pytest.mark.parametrize("layout", [4, 6, "odd"])
def test_compiled_pose_and_path_checks_equal_their_numpy_references(tmp_path, layout):
    base, model = layout_world(tmp_path, layout)
    n = model.n_booms
    rng = np.random.default_rng(7)
    poses = np.column_stack([rng.uniform(-3, 8, 3000), rng.uniform(-1, 5, 3000),
                             rng.uniform(-1, 1, 3000)])
    sets = [(list(range(n)), list(rng.permutation(len(model.anchors))[:n])),
            ([0, 1, n - 1], [6, 4, 2]), ([0, 2], [7, 1])]
    seen = set()
    for booms, ids in sets:
        codes = model.check_poses(booms, ids, poses)
        assert np.array_equal(codes, model.check_poses_reference(booms, ids, poses))
        assert len(set(codes.tolist())) >= 3          # several reasons exercised
        seen.update(codes.tolist())
        cand = model.candidate_poses(booms, ids)
        assert np.allclose(cand, model.candidate_poses_reference(booms, ids), atol=1e-12)
    assert sm.THROUGH_BODY in seen
    ids = list(base.start.grasp)
    seen = set()
    for _ in range(300):
        s0 = np.asarray(base.start.body) + rng.normal(0, [0.3, 0.3, 0.05])
        e = s0 + rng.normal(0, [1.5, 0.8, 0.1])
        code = model.body_path_reason(ids, s0, e)
        assert code == model.body_path_reason_reference(ids, s0, e)
        seen.add(code)
    assert {sm.OK, sm.TOO_LONG} <= seen
    if layout == 4:
        assert sm.COMMAND in seen
    seen = set()
    for _ in range(300):             # end-effector paths of every boom from the start stance
        boom = int(rng.integers(n))
        anchor = int(rng.choice([a for a in range(len(model.anchors)) if a not in ids]))
        pose = np.asarray(base.start.body) + rng.normal(0, [0.3, 0.3, 0.1])
        code = model.tip_path_reason(ids, boom, anchor, pose)
        assert code == model.tip_path_reason_reference(ids, boom, anchor, pose)
        seen.add(code)
    assert sm.OK in seen and len(seen) >= 3


def test_through_body_against_sampled_points():
    """The body-rectangle test of a boom, compiled and in NumPy, against points sampled along
    the boom, for shoulders on corners, on edges, outside and inside the body."""
    hx, hy = 0.15, 0.10
    rng = np.random.default_rng(11)
    shoulders = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy], [0.0, hy], [hx, 0.02],
                          [0.4, 0.0], [0.1, -0.3], [0.0, 0.0], [0.05, 0.05]])
    t = np.concatenate([np.geomspace(1e-9, 1e-3, 200), np.linspace(1e-3, 1.0, 4000)])
    hits = 0
    for i, (sx, sy) in enumerate(shoulders):
        d = rng.normal(size=(200, 2)) * rng.choice([0.05, 1.0], size=(200, 1))
        got = [geo.through_body(sx, sy, dx, dy, hx, hy) for dx, dy in d]
        ref = sm.through_body_reference(shoulders[[i]], (hx, hy), d[:, :1], d[:, 1:])[:, 0]
        assert np.array_equal(got, ref)
        inside = abs(sx) < hx and abs(sy) < hy
        pts = np.array([sx, sy]) + t[None, :, None] * d[:, None, :]
        sampled = np.any((np.abs(pts[..., 0]) < hx) & (np.abs(pts[..., 1]) < hy), axis=1)
        assert np.array_equal(got, sampled & (not inside))
        hits += int(np.sum(got))
    assert 100 < hits < 1500


@pytest.mark.parametrize("source", [None, "tests/data/cave.toml", 6, "odd"])
def test_move_candidates_equal_candidate_poses_and_both_checks(tmp_path, source):
    """The one-call move check: the candidates of ``candidate_poses`` and, per pose, the code of
    ``check_poses`` for the old stance or, where that is OK, the new one -- against the compiled
    and the NumPy checks, on moves of every boom to every other anchor from random stances."""
    if source in (6, "odd"):
        base, model = layout_world(tmp_path, source)
    else:
        base = load_plan_input(source)
        model = PlanarStanceModel(base)
    rng = np.random.default_rng(3)
    n = len(model.anchors)
    every = list(range(model.n_booms))
    start = tuple(base.start.grasp)
    near = [start[:b] + (a,) + start[b + 1:] for b in every for a in range(n) if a not in start]
    seen = set()
    moves = 0
    for k in [0] + list(rng.choice(len(near), min(10, len(near)), replace=False) + 1):
        stance = ([start] + near)[k]
        for boom in every:
            for anchor in range(n):
                if anchor in stance:
                    continue
                new = stance[:boom] + (anchor,) + stance[boom + 1:]
                cand, codes, quality = model.move_candidates(stance, boom, anchor)
                assert quality is None
                want = model.candidate_poses(every + [boom], list(stance) + [anchor])
                assert np.array_equal(cand, want)
                if len(cand) == 0:
                    continue
                for check in (model.check_poses, model.check_poses_reference):
                    expect = check(every, stance, cand)
                    ok = expect == 0
                    if ok.any():
                        expect[ok] = check(every, new, cand[ok])
                    assert np.array_equal(codes, expect)
                seen.update(codes.tolist())
                moves += 1
    four = model.n_booms == 4
    assert moves > (100 if four else 20) and sm.OK in seen and len(seen) >= (5 if four else 4)


def test_move_quality_equals_capabilities():
    base = load_plan_input(None)
    model = PlanarStanceModel(base)
    old, new = (6, 5, 0, 1), (8, 5, 0, 1)
    cand = model.candidate_poses([0, 1, 2, 3, 0], list(old) + [8])
    q = model.move_quality(0, old, new, cand)
    ref = np.minimum(model.hold_quality([1, 2, 3], [5, 0, 1], cand),
                     np.minimum(model.pinv_capability(old, cand), model.pinv_capability(new, cand)))
    assert np.allclose(q, ref, rtol=1e-12, atol=1e-12)


def test_pinv_efforts_equal_the_pseudo_inverse_distribution():
    """``pinv_efforts`` against an explicit H^+ and J^T built here."""
    from reachbot.model.statics import grasp_map

    base = load_plan_input(None)
    model = PlanarStanceModel(base)
    pose = np.array([0.3, 1.8, 0.07])
    ids = list(base.start.grasp)
    w = np.array([3.0, -2.0, 0.5])
    x = np.linalg.pinv(grasp_map(pose, model.anchors[ids])) @ w
    sh = model.shoulders(pose)[0]
    expect = []
    for i in range(4):
        d = model.anchors[ids[i]] - sh[i]
        b = np.hypot(*d)
        u = d / b
        expect.append((u @ x[2 * i:2 * i + 2]) / model.force_limit)
    for i in range(4):
        d = model.anchors[ids[i]] - sh[i]
        b = np.hypot(*d)
        u = d / b
        expect.append(b * (np.array([-u[1], u[0]]) @ x[2 * i:2 * i + 2]) / model.torque_limit)
    got = model.pinv_efforts(ids, pose[None])[0] @ w
    assert np.allclose(got, expect, rtol=1e-10)


def test_segments_cross_cases():
    z = np.zeros(2)
    assert geo.cross_segments(0, 0, 1, 1, 0, 1, 1, 0, 1.0)
    assert not geo.cross_segments(0, 0, 1, 1, 2, 0, 3, -1, 1.0)
    assert not geo.cross_segments(0, 0, 1, 0, 0, 1, 1, 1, 1.0)          # parallel
    assert not geo.cross_segments(0, 0, 1, 0, 1, -1, 1, 1, 0.99)        # end left out
    assert sm.segments_cross(z, np.array([1.0, 1.0]), np.array([0.0, 1.0]),
                             np.array([1.0, 0.0]))


def test_reason_codes_agree():
    for name in ("OK", "TOO_LONG", "TOO_SHORT", "THROUGH_BODY", "CROSSING", "THROUGH_WALL",
                 "BODY_IN_WALL", "GRIP", "COMMAND"):
        assert getattr(geo, name) == getattr(sm, name)


def test_risk_objective_avoids_weak_grips(tmp_path):
    """With weak anchors the risk objective pays moves for safer grips."""
    base, goal = small_world(tmp_path, "hallway", 0)
    by_moves = P.search(graph(base, goal, "moves"), "moves")
    by_risk = P.search(graph(base, goal, "risk"), "risk")
    model = PlanarStanceModel(base)
    risk = lambda r: sum(m.risk for m in r.moves) if r.moves else 0.0  # noqa: E731
    risk_moves = sum(float(model.hold_risk(range(4), m.stance, m.pose[None])[0])
                     for m in by_moves.moves)
    assert risk(by_risk) < risk_moves
    assert len(by_risk.moves) >= len(by_moves.moves)


def test_hallway_plan_runs_and_beats_the_hand_made_waypoints():
    plan = reachbot.plan(min_fos=None)
    assert len(plan.route.moves) <= 8            # the hand-made hallway has 8 moves
    assert plan.seconds < 5.0
    run = plan.simulate()
    assert run.ok, run.message
    assert run.metrics["totals"]["waypoints_reached"] == len(plan.scenario.waypoint)


def test_plan_summary_is_text_and_facts_are_its_data():
    """``PlanResult.summary()`` is what ``reachbot plan`` prints, in words, with the numbers of
    ``facts()`` (the dict of ``plan.json``)."""
    plan = reachbot.plan(min_fos=None)
    facts, text = plan.facts(), plan.summary()
    assert isinstance(text, str) and isinstance(facts, dict)
    assert text.startswith(f"planned {plan.scenario.name}: {facts['moves']} end-effector move")
    assert f"{facts['waypoints']} waypoints" in text
    assert f"estimated {facts['estimated_time']:.0f} s" in text
    assert f"{facts['states_expanded']} stances searched" in text
    assert f"least hold capability {facts['least_hold_capability']:.2f} N" in text
    assert [s["stance"] for s in facts["stances"]] == [s["stance"] for s in plan.stances]


def test_cave_plan_runs():
    plan = reachbot.plan("tests/data/cave.toml", (3.6, 2.2, 0.1), min_fos=None)
    run = plan.simulate()
    assert run.ok, run.message


def test_goal_is_checked():
    from reachbot.errors import InputError

    for bad in [(1.0,), (1, 2, 3, 4), ("a", 2), (np.nan, 1.0), (1e9, 0.0)]:
        with pytest.raises(InputError):
            P.check_goal(bad)
    with pytest.raises(InputError, match="goal"):
        reachbot.plan("tests/data/cave.toml")


@pytest.mark.slow
@pytest.mark.parametrize("kind,seed", [(k, s) for k in ("hallway", "cave") for s in range(6)])
def test_optimal_on_more_small_worlds(tmp_path, kind, seed):
    base, goal = small_world(tmp_path, kind, seed)
    for objective in P.OBJECTIVES:
        best, _ = P.exhaustive(graph(base, goal, objective), objective)
        try:
            cost = P.search(graph(base, goal, objective), objective).cost
        except P.NoRoute:
            cost = None
        assert (cost is None) == (best is None)
        if best is not None:
            assert cost[0] == pytest.approx(best[0]) and cost[1:] == pytest.approx(best[1:])


@pytest.mark.parametrize("kind,seed,far", [(k, s, False) for k, s in ROUTED]
                         + [(k, s, k == "hallway") for k, s in NO_ROUTE])
def test_greedy_search_is_complete_valid_and_never_better_than_optimal(tmp_path, kind, seed,
                                                                        far):
    base, goal = small_world(tmp_path, kind, seed)
    goal = FAR if far else goal
    best, _ = P.exhaustive(graph(base, goal))
    if best is None:
        with pytest.raises(P.NoRoute, match="no route"):
            P.greedy_search(graph(base, goal))
        return
    model = PlanarStanceModel(base)
    route = P.greedy_search(P.StanceGraph(model, base.start.body, base.start.grasp, goal))
    assert route.extra["optimal"] is False
    assert route.cost >= best
    stance = tuple(base.start.grasp)
    for m in route.moves:
        assert _clear(model, m.stance, m.pose) is None and _clear(model, stance, m.pose) is None
        stance = m.stance


def test_auto_search_proves_or_improves_the_greedy_route(tmp_path, monkeypatch):
    base, goal = small_world(tmp_path, ROUTED[2][0], ROUTED[2][1])
    best, _ = P.exhaustive(graph(base, goal))
    route = P.plan_route(base, goal)
    assert route.extra["optimal"] is True
    assert route.cost[0] == best[0] and route.cost[1] == pytest.approx(best[1])
    monkeypatch.setattr(PlanarStanceModel, "auto_optimal_states", 1)
    route = P.plan_route(base, goal)
    if route.extra.get("optimal") is not True:
        assert "not proven optimal" in route.extra["fallback"]
    with pytest.raises(P.BudgetExceeded, match="within the budget"):
        P.search(graph(base, goal), max_states=1)
