"""Stance quality (issue 9), each function against an independent computation."""

import math

import numpy as np
import pytest
from scipy.optimize import linprog
from scipy.stats import norm

import reachbot
from reachbot.model import stance_quality as sq
from reachbot.model.kinematics import body_corners
from reachbot.model.statics import tension_directions
from reachbot.model.structure import boom_fos

F, T, L = 5.0, 2.5, 0.5


@pytest.fixture(scope="module")
def stance():
    sc = reachbot.load_scenario()
    corners = body_corners(*sc.robot.body_size)
    grips = np.array([sc.world.anchors[a] for a in sc.start.grasp], float)
    return np.array(sc.start.body, float), corners, grips, sc


def _resistible(pose, corners, grips, w, t_max=None):
    """Independent feasibility: contact forces x (C_w components) with H x = -w and the limits
    written as joint efforts f_b = -u.x, tau = -b u_perp.x (grasp.joint_efforts' convention)."""
    u, up, b = sq.boom_frames(pose, corners, grips)
    h = sq.grasp_map(pose, grips)
    n = len(b)
    rows, rhs = [], []
    for i in range(n):
        for row, lim in ((-u[i], F), (-b[i] * up[i], T)):
            r = np.zeros(2 * n)
            r[2 * i:2 * i + 2] = row
            rows += [r, -r]
            rhs += [lim, lim]
        if t_max is not None:
            r = np.zeros(2 * n)
            r[2 * i:2 * i + 2] = u[i]
            rows.append(r)
            rhs.append(t_max)
    res = linprog(np.zeros(2 * n), A_ub=np.array(rows), b_ub=np.array(rhs), A_eq=h, b_eq=-w,
                  bounds=[(None, None)] * (2 * n), method="highs")
    return res.status == 0


def _ray(pose, corners, grips, d, t_max=None):
    """Independent ray length: max s with s d resistible, by bisection on _resistible."""
    lo, hi = 0.0, 1e3
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        if _resistible(pose, corners, grips, mid * d, t_max):
            lo = mid
        else:
            hi = mid
    return lo


@pytest.mark.parametrize("t_max", [None, 3.0])
def test_wrench_capability_against_lp(stance, t_max):
    pose, corners, grips, _ = stance
    r, n = sq.wrench_capability(pose, corners, grips, F, T, t_max, L, details=True)
    assert r > 0.0
    s = np.diag([1.0, 1.0, L])                 # scaled -> physical wrench
    # along the least direction the ray ends at r exactly: inside is held, 0.1 % past is not
    assert _resistible(pose, corners, grips, s @ (0.999 * r * n), t_max)
    assert not _resistible(pose, corners, grips, s @ (1.001 * r * n), t_max)
    # every ray is at least r long (sampled directions), and random wrenches inside are held
    rng = np.random.default_rng(1)
    dirs = rng.normal(size=(40, 3))
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    for d in dirs[:8]:
        assert _ray(pose, corners, grips, s @ d, t_max) >= r * (1 - 1e-6)
    for d in dirs:
        w = d * r * rng.uniform(0.0, 0.999) ** (1 / 3)
        assert _resistible(pose, corners, grips, s @ w, t_max)


def test_wrench_capability_degenerate(stance):
    pose, corners, _, _ = stance
    grips = np.tile([[0.0, 0.0]], (4, 1))         # all grips at one point: no moment
    assert sq.wrench_capability(pose, corners, grips, F, T, None, L) == 0.0


def test_least_task_wrench_tensions(stance):
    pose, corners, grips, _ = stance
    t_max = 100.0
    least, vals = sq.least_task_wrench(pose, corners, grips, t_max)
    assert vals.shape == (6,)
    a = tension_directions(pose, corners, grips)
    for k, v in enumerate(vals):
        e = np.zeros(3)
        e[k // 2] = 1.0 if k % 2 == 0 else -1.0
        # independent: a feasibility LP at v (feasible) and 1 % past it (not)
        ok = [linprog(np.zeros(4), A_eq=a, b_eq=-s * e, bounds=[(0, t_max)] * 4,
                      method="highs").status == 0 for s in (0.999 * v, 1.01 * v + 1e-9)]
        assert ok == [True, False]
    assert least == vals.min()


def test_least_task_wrench_efforts(stance):
    pose, corners, grips, _ = stance
    least, vals = sq.least_task_wrench(pose, corners, grips, None, F, T, efforts=True)
    for k, v in enumerate(vals):
        e = np.zeros(3)
        e[k // 2] = 1.0 if k % 2 == 0 else -1.0
        assert _resistible(pose, corners, grips, 0.999 * v * e)
        assert not _resistible(pose, corners, grips, 1.001 * v * e)
    # the least basis multiple is at least the ball radius of the same norm (L = 1)
    assert least >= sq.wrench_capability(pose, corners, grips, F, T, None, 1.0) * (1 - 1e-9)


@pytest.mark.parametrize("wrench, t_min", [([5.0, -3.0, 1.0], 0.0), ([0.0, 0.0, 0.0], 30.0)])
def test_grip_success_probability(stance, wrench, t_min):
    pose, corners, grips, _ = stance
    t_max = 60.0
    strengths = np.array([[40.0, 3.0], [38.0, 5.0], [45.0, 3.0], [30.0, 8.0]])
    wrench = np.array(wrench)
    p, t = sq.grip_success_probability(pose, corners, grips, strengths, t_max, wrench,
                                       t_min=t_min)
    assert 0.01 < p < 0.999
    a = tension_directions(pose, corners, grips)
    np.testing.assert_allclose(a @ t, wrench, atol=1e-6)
    assert np.all((t >= t_min) & (t <= t_max))
    exact = float(np.prod(norm.cdf((strengths[:, 0] - t) / strengths[:, 1])))
    assert p == pytest.approx(exact, rel=1e-9)
    # optimality: four booms, three wrench rows -> the feasible set is a segment along the null
    # vector of A; a fine scan of it finds nothing better
    nu = np.linalg.svd(a)[2][-1]
    s = np.linspace(-200, 200, 400001)
    ts = t[None, :] + s[:, None] * nu[None, :]
    ok = np.all((ts >= t_min) & (ts <= t_max), axis=1)
    scan = np.prod(norm.cdf((strengths[:, 0] - ts[ok]) / strengths[:, 1]), axis=1)
    assert scan.max() <= p * (1 + 1e-6)
    # Monte Carlo: drawn strengths against the optimal tensions, within 3 binomial sigma
    rng = np.random.default_rng(7)
    m = 200_000
    draws = rng.normal(strengths[:, 0], strengths[:, 1], size=(m, 4))
    surv = np.mean(np.all(draws > t, axis=1))
    assert abs(surv - p) <= 3 * math.sqrt(p * (1 - p) / m)


def test_grip_success_infeasible(stance):
    pose, corners, grips, _ = stance
    p, t = sq.grip_success_probability(pose, corners, grips, [[40, 3]] * 4, 1.0,
                                       [500.0, 0.0, 0.0])
    assert p == 0.0 and t is None


def test_least_fos_reuses_boom_fos(stance):
    pose, corners, grips, sc = stance
    sec = sc.robot.boom.section()
    t = np.array([10.0, -2.0, 30.0, 0.0])
    fos, mode, boom = sq.least_fos(pose, corners, grips, t, sec)
    _, _, b = sq.boom_frames(pose, corners, grips)
    each = [boom_fos(b[i], t[i], 0.0, *sec.fos_args())[0] for i in range(4)]
    assert boom == int(np.argmin(each)) and fos == min(each)
    assert sq.least_fos(pose, corners, grips, np.zeros(4), sec)[2] == -1


def test_strength_utilisation_ellipse():
    from reachbot.model.gripper import strength_utilisation
    n = np.array([0.0, 1.0])
    ang = np.linspace(0.0, math.pi, 7)                      # pulls on the ellipse's boundary
    f = np.stack([20.0 * np.cos(ang), -40.0 * np.sin(ang)], axis=1)
    np.testing.assert_allclose(strength_utilisation(n, f, 40.0, 20.0), 1.0)
    assert strength_utilisation(n, [0.0, 100.0], 40.0, 20.0) == 0.0   # a push: no pull


def test_planned_stance_quality_hallway():
    import time
    sc = reachbot.load_scenario()
    n = len(sc.world.anchors)
    sc = sc.with_overrides(**{"world.anchor_strength": [[6.0, 1.0, 3.0, 1.0]] * n,
                              "controller.distribution": "pretension",
                              "controller.pretension": 1.0})
    t0 = time.perf_counter()
    q = sq.planned_stance_quality(sc)
    assert time.perf_counter() - t0 < 0.2
    assert q[0]["waypoint"] == 0 and len(q) == 1 + sum(w.kind == "body" for w in sc.waypoint)
    corners = body_corners(*sc.robot.body_size)
    from reachbot.planning.feasibility import stance_quality
    lost = {e["waypoint"] for e in stance_quality(sc)["lost"]}
    for e in q:
        grips = np.array(sc.world.anchors)[e["anchors"]]
        assert e["wrench_capability"] == pytest.approx(sq.wrench_capability(
            e["pose"], corners, grips, 5.0, 2.5, None, 1.0))
        p = e["grip_success_probability"]
        # p = 0 exactly where no internal tension set lies within [1, 5] N (independent LP)
        a = tension_directions(e["pose"], corners, grips)
        without = linprog(np.zeros(4), A_eq=a, b_eq=np.zeros(3), bounds=[(1.0, 5.0)] * 4,
                          method="highs").status != 0
        assert (p == 0.0) == without
        if not without:
            assert 0.5 < p <= 1.0
            ref, _ = sq.grip_success_probability(e["pose"], corners, grips, [[6.0, 1.0]] * 4,
                                                 5.0, t_min=1.0)
            assert p == ref
    # a stance without tension closure has no internal tensions at all
    assert lost <= {e["waypoint"] for e in q if e["grip_success_probability"] == 0.0}
    assert reachbot.load_scenario().world.anchor_strength is None
    assert sq.planned_stance_quality(reachbot.load_scenario())[0]["grip_success_probability"] \
        is None


def test_vectorised_wrench_capabilities_equal_the_scalar_program():
    from reachbot.model.kinematics import body_corners
    from reachbot.model.stance_quality import wrench_capabilities

    rng = np.random.default_rng(11)
    corners = body_corners(0.3, 0.2)
    grips = np.array([[1.5, 4.0], [-1.5, 4.0], [-1.5, 0.0], [1.5, 0.0]])
    poses = np.column_stack([rng.uniform(-1, 1, 40), rng.uniform(1, 3, 40),
                             rng.uniform(-0.3, 0.3, 40)])
    for sel, scale in (([0, 1, 2, 3], 1.0), ([0, 1, 3], 0.7), ([1, 2], 1.0)):
        got = wrench_capabilities(poses, corners[sel], grips[sel], 5.0, 2.5, scale)
        ref = [sq.wrench_capability(p, corners[sel], grips[sel], 5.0, 2.5, None, scale)
               for p in poses]
        assert np.allclose(got, ref, rtol=1e-12, atol=1e-12)
    # one boom alone cannot resist every wrench direction
    assert np.all(wrench_capabilities(poses, corners[[0]], grips[[0]], 5.0, 2.5) < 1e-12)


@pytest.mark.parametrize("load_n,load_t", [(5.0, 3.0), (35.0, 10.0), (38.0, 15.0), (0.0, 18.0),
                                           (30.0, 0.0), (0.0, 0.0)])
def test_grip_hold_probability_against_monte_carlo(load_n, load_t):
    from reachbot.model.stance_quality import grip_hold_probability

    rng = np.random.default_rng(5)
    n = 400_000
    s_n = rng.normal(40.0, 3.0, n)
    s_t = rng.normal(20.0, 5.0, n)
    # a strength drawn at or below zero holds no load along its axis
    with np.errstate(divide="ignore", invalid="ignore"):
        un = np.where(s_n > 0, load_n / np.where(s_n > 0, s_n, 1.0), np.where(load_n > 0, np.inf, 0))
        ut = np.where(s_t > 0, load_t / np.where(s_t > 0, s_t, 1.0), np.where(load_t > 0, np.inf, 0))
    mc = float(np.mean(un ** 2 + ut ** 2 <= 1.0))
    p = float(grip_hold_probability(load_n, load_t, 40.0, 3.0, 20.0, 5.0))
    se = max(np.sqrt(mc * (1 - mc) / n), 1.0 / n)
    assert abs(p - mc) <= 5 * se + 1e-6
