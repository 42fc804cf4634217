"""Force distribution with internal forces (reachbot.control.distribution).

The compiled QP is checked against the Clarabel interior-point solver on random stances (random
poses, anchors 1 to 4.5 m from the shoulders, random wall normals, wrenches, limits and masks;
500 in the default suite, 3000 under ``-m slow``): same status, same optimum, every constraint
met. Ambiguous cases (a problem within 1e-6 N of the feasibility boundary, found by an LP) are
counted but not compared.
"""

import math

import clarabel
import numpy as np
import pytest
from scipy import sparse
from scipy.optimize import linprog

import reachbot
from reachbot.control import distribution as D
from reachbot.control.body import stance_efforts_cs
from reachbot.model.grasp import joint_efforts, min_norm_distribution
from reachbot.model.gripper import anchor_normals
from reachbot.model.kinematics import body_corners, boom_axis
from reachbot.model.structure import BoomSection

CORNERS = body_corners(0.30, 0.20)


def rot(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s], [s, c]])


def random_stance(rng):
    pose = np.array([rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-math.pi, math.pi)])
    grips = np.empty((4, 2))
    u = np.empty((4, 2))
    b = np.empty(4)
    normals = np.empty((4, 2))
    for i in range(4):
        shoulder = pose[:2] + rot(pose[2]) @ CORNERS[i]
        a, d = rng.uniform(-math.pi, math.pi), rng.uniform(1.0, 4.5)
        grips[i] = shoulder + d * np.array([math.cos(a), math.sin(a)])
        b[i], u[i, 0], u[i, 1] = boom_axis(*pose, *CORNERS[i], *grips[i])
        normals[i] = rot(rng.uniform(-1.2, 1.2)) @ (-u[i])   # a wall facing the robot
    return pose, grips, grips - pose[:2], u, b, normals


def random_mask(rng):
    mask = np.ones(4, dtype=np.bool_)
    k = rng.choice([4, 4, 3, 2])
    mask[rng.choice(4, 4 - k, replace=False)] = False
    return mask


def h_matrix(r, mask):
    cols = [np.array([[1.0, 0.0], [0.0, 1.0], [-ry, rx]]) for (rx, ry), m in zip(r, mask) if m]
    return np.hstack(cols)


def tight():
    s = clarabel.DefaultSettings()
    s.verbose = False
    s.tol_gap_abs = s.tol_gap_rel = s.tol_feas = 1e-11
    s.tol_ktratio = 1e-9
    s.max_iter = 400
    return s


def clarabel_qp(p, q, a_eq, b_eq, g, h):
    """min 1/2 x'Px + q'x  s.t.  a_eq x = b_eq,  g x <= h (Clarabel)."""
    a = sparse.csc_matrix(np.vstack([a_eq, g]) if len(g) else a_eq)
    bb = np.concatenate([b_eq, h]) if len(g) else b_eq
    cones = [clarabel.ZeroConeT(len(b_eq))] + ([clarabel.NonnegativeConeT(len(h))] if len(g) else [])
    solver = clarabel.DefaultSolver(sparse.csc_matrix(np.triu(p)), q, a, bb, cones, tight())
    res = solver.solve()
    return str(res.status), np.array(res.x)


def feasibility_margin(a_eq, b_eq, g, h):
    """Largest delta (<= 1) with a_eq x = b_eq, g_k x + delta |g_k| <= h_k (HiGHS LP)."""
    n = a_eq.shape[1]
    norms = np.linalg.norm(g, axis=1)
    c = np.zeros(n + 1)
    c[-1] = -1.0
    res = linprog(c, A_ub=np.hstack([g, norms[:, None]]), b_ub=h,
                  A_eq=np.hstack([a_eq, np.zeros((len(b_eq), 1))]), b_eq=b_eq,
                  bounds=[(None, None)] * n + [(None, 1.0)], method="highs")
    return -res.fun if res.status == 0 else -math.inf


def qp_reference(r, u, b, normals, mask, w, st):
    """The QP of qp_distribution written directly in the contact forces x (N)."""
    idx = np.flatnonzero(mask)
    m = len(idx)
    p = np.zeros((2 * m, 2 * m))
    q = np.zeros(2 * m)
    g, h = [], []
    for k, i in enumerate(idx):
        uu = u[i]
        up = np.array([-uu[1], uu[0]])
        sl = slice(2 * k, 2 * k + 2)
        p[sl, sl] = np.outer(uu, uu) + st[D.S_KAPPA] * np.outer(up, up)
        q[sl] = -st[D.S_PRETENSION] * uu
        p_cr = st[D.S_KNOCKDOWN] * math.pi ** 2 * st[D.S_EI] / (st[D.S_K] * b[i]) ** 2

        def row(vec, rhs):
            gg = np.zeros(2 * m)
            gg[sl] = vec
            g.append(gg)
            h.append(rhs)

        # tension u.x <= T_max; compression -u.x <= P_cr / FoS
        row(uu, st[D.S_T_MAX])
        row(-uu, p_cr / st[D.S_FOS])
        # prismatic effort f_b = -u.x and revolute torque tau = b (u_y x_x - u_x x_y)
        f_row = -uu
        t_row = b[i] * np.array([uu[1], -uu[0]])
        for vec, lim in ((f_row, st[D.S_FORCE_LIMIT]), (t_row, st[D.S_TORQUE_LIMIT])):
            if math.isfinite(lim):
                row(vec, lim)
                row(-vec, lim)
        # stress at FoS times the loads: |tau| / S + |u.x| / A within sigma_y / FoS in
        # tension, and the beam-column's tangent bound in compression (module notes)
        m_y, sa = st[D.S_M_YIELD], st[D.S_S_OVER_A]
        if math.isfinite(m_y):
            for vec in (t_row, -t_row):
                row(vec + sa * uu, m_y / st[D.S_FOS])
                row(vec - (sa + m_y / p_cr) * uu, m_y / st[D.S_FOS])
        if st[D.S_GRIP] > 0:
            n = normals[i]
            t = np.array([-n[1], n[0]])
            mu, fa = st[D.S_MU], st[D.S_ADHESION]
            row(t - mu * n, mu * fa)
            row(-t - mu * n, mu * fa)
    return p, q, h_matrix(r, mask), np.array(w, float), np.array(g), np.array(h)


def random_settings(rng):
    st = D.distribution_settings(rng.uniform(0, 20), t_max=rng.uniform(10, 100),
                                 fos=rng.uniform(1, 3), force_limit=rng.uniform(2, 20),
                                 torque_limit=rng.uniform(0.5, 5), kappa=rng.uniform(0.2, 3))
    st[D.S_MU] = rng.uniform(0.3, 1.2)
    st[D.S_ADHESION] = rng.uniform(2, 50)
    if rng.uniform() < 0.15:
        st[D.S_FORCE_LIMIT] = math.inf
        st[D.S_TORQUE_LIMIT] = math.inf
        st[D.S_M_YIELD] = rng.choice([math.inf, rng.uniform(0.5, 5.0)])
    if rng.uniform() < 0.15:
        st[D.S_GRIP] = 0.0
    return st


def test_gi_qp_textbook_problem():
    # the example of R's quadprog::solve.QP: min -(0,5,0).x + x.x/2, A^T x >= b
    gd, g0 = np.ones(3), np.array([0.0, -5.0, 0.0])
    ci = np.array([[-4.0, -3.0, 0.0], [2.0, 1.0, 0.0], [0.0, -2.0, 1.0]])
    ci0 = -np.array([-8.0, 2.0, 0.0])
    x = np.empty(3)
    status, _ = D.gi_qp(gd, g0, np.zeros((1, 3)), np.zeros(1), 0, ci, ci0, 3, x, 1e-12)
    assert status == D.OPTIMAL
    np.testing.assert_allclose(x, [0.4761905, 1.0476190, 2.0952381], atol=1e-7)
    # with an equality x0 + x1 + x2 = 3 and a bound x2 <= 1
    ce, ce0 = np.ones((1, 3)), np.array([-3.0])
    ci2 = np.vstack([ci, [0.0, 0.0, -1.0]])
    ci02 = np.append(ci0, 1.0)
    status, _ = D.gi_qp(gd, g0, ce, ce0, 1, ci2, ci02, 4, x, 1e-12)
    ref_status, ref = clarabel_qp(np.eye(3), g0, ce, [3.0], -ci2, ci02)
    assert status == D.OPTIMAL and ref_status == "Solved"
    np.testing.assert_allclose(x, ref, atol=1e-7)
    # contradictory bounds x0 >= 1, x0 <= 0
    ci3 = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    status, _ = D.gi_qp(gd, g0, ce, ce0, 0, ci3, np.array([-1.0, 0.0]), 2, x, 1e-12)
    assert status == D.INFEASIBLE
    # dependent equalities: consistent ones are redundant, contradictory ones infeasible
    ce4 = np.array([[1.0, 1.0, 0.0], [2.0, 2.0, 0.0]])
    status, _ = D.gi_qp(gd, g0, ce4, np.array([-1.0, -2.0]), 2, ci, ci0, 0, x, 1e-12)
    assert status == D.OPTIMAL and x[0] + x[1] == pytest.approx(1.0)
    status, _ = D.gi_qp(gd, g0, ce4, np.array([-1.0, -3.0]), 2, ci, ci0, 0, x, 1e-12)
    assert status == D.INFEASIBLE


# 500 stances in the default suite (about 200 optimal and 300 infeasible ones); the 3000 of the
# full check, which begin with the same 500, under -m slow
@pytest.mark.parametrize("n_cases", [500, pytest.param(3000, marks=pytest.mark.slow)])
def test_qp_matches_clarabel_on_random_stances(n_cases):
    rng = np.random.default_rng(2022)
    counts = {"optimal": 0, "infeasible": 0, "ambiguous": 0}
    worst = 0.0
    out = np.zeros((4, 2))
    for case in range(n_cases):
        pose, grips, r, u, b, normals = random_stance(rng)
        mask = random_mask(rng)
        w = rng.normal(size=3) * rng.uniform(0, 15)
        st = random_settings(rng)
        status, _ = D.qp_distribution(r, u, b, normals, mask, *w, st, out)
        p, q, h_mat, b_eq, g, h = qp_reference(r, u, b, normals, mask, w, st)
        margin = feasibility_margin(h_mat, b_eq, g, h)
        if abs(margin) < 1e-6:
            counts["ambiguous"] += 1
            continue
        ref_status, ref_x = clarabel_qp(p, q, h_mat, b_eq, g, h)
        if margin < 0:
            counts["infeasible"] += 1
            assert status == D.INFEASIBLE, (case, D.STATUS_NAMES[status], margin)
            assert ref_status == "PrimalInfeasible", case
            # infeasibility is reported, and the command falls back to H^dagger w
            expect = np.zeros((4, 2))
            min_norm_distribution(r, mask, *w, expect)
            np.testing.assert_allclose(out, expect)
            continue
        counts["optimal"] += 1
        assert status == D.OPTIMAL, (case, D.STATUS_NAMES[status], margin)
        assert ref_status == "Solved", case
        x = out[mask].ravel()
        scale = 1.0 + np.abs(w).max() + st[D.S_PRETENSION]
        np.testing.assert_allclose(h_mat @ x, w, atol=1e-9 * scale)
        assert (g @ x - h).max() <= 1e-8 * scale, case
        np.testing.assert_array_equal(out[~mask], 0.0)
        worst = max(worst, np.abs(x - ref_x).max() / (1.0 + np.abs(ref_x).max()))
        obj = 0.5 * x @ p @ x + q @ x
        ref_obj = 0.5 * ref_x @ p @ ref_x + q @ ref_x
        assert obj <= ref_obj + 1e-7 * (1 + abs(ref_obj)), case
    assert worst < 1e-6, worst
    assert counts["ambiguous"] < 0.01 * n_cases
    assert counts["optimal"] > 0.3 * n_cases and counts["infeasible"] > 0.2 * n_cases, counts


def test_qp_without_active_constraints_is_the_projected_target():
    """No limits bind: x = x_target + H^dagger (w - H x_target) (kappa = 1)."""
    rng = np.random.default_rng(7)
    st = D.distribution_settings(3.0, t_max=1e6, section=BoomSection(youngs_modulus=1e16,
                                                                      yield_strength=1e16),
                                 grip=False)
    out = np.zeros((4, 2))
    for _ in range(200):
        pose, grips, r, u, b, normals = random_stance(rng)
        mask = np.ones(4, dtype=np.bool_)
        w = rng.normal(size=3)
        status, _ = D.qp_distribution(r, u, b, normals, mask, *w, st, out)
        assert status == D.OPTIMAL
        h = h_matrix(r, mask)
        xt = (3.0 * u).ravel()
        expect = xt + np.linalg.pinv(h) @ (w - h @ xt)
        np.testing.assert_allclose(out.ravel(), expect, atol=1e-9)


def test_qp_symmetric_stance_holds_the_pretension_target():
    sc = reachbot.load_scenario()
    pose = np.array(sc.start.body)
    grips = np.asarray(sc.world.anchors)[sc.start.grasp]
    normals = anchor_normals(sc.world.walls, grips, pose[:2])
    r = grips - pose[:2]
    u = np.empty((4, 2))
    b = np.empty(4)
    for i in range(4):
        b[i], u[i, 0], u[i, 1] = boom_axis(*pose, *CORNERS[i], *grips[i])
    st = D.distribution_settings(20.0)
    out = np.zeros((4, 2))
    status, _ = D.qp_distribution(r, u, b, normals, np.ones(4, np.bool_), 0.0, 0.0, 0.0, st, out)
    assert status == D.OPTIMAL
    np.testing.assert_allclose(out, 20.0 * u, atol=1e-9)
    # the paper's actuators (5 N, 2.5 N m) cannot hold a 20 N target: tension stops at 5 N
    st = D.distribution_settings(20.0, force_limit=5.0, torque_limit=2.5)
    status, _ = D.qp_distribution(r, u, b, normals, np.ones(4, np.bool_), 0.0, 0.0, 0.0, st, out)
    assert status == D.OPTIMAL
    np.testing.assert_allclose(out, 5.0 * u, atol=1e-9)


def test_qp_edge_cases():
    r = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])
    u = r / np.linalg.norm(r, axis=1, keepdims=True)
    b = np.full(4, 1.2)
    normals = -u
    st = D.distribution_settings(0.0)
    out = np.full((4, 2), 7.0)
    none = np.zeros(4, np.bool_)
    assert D.qp_distribution(r, u, b, normals, none, 0.0, 0.0, 0.0, st, out)[0] == D.OPTIMAL
    np.testing.assert_array_equal(out, 0.0)
    assert D.qp_distribution(r, u, b, normals, none, 1.0, 0.0, 0.0, st, out)[0] == D.INFEASIBLE
    one = np.array([True, False, False, False])
    # a single pin contact cannot produce a moment about the centre of mass that misses it
    assert D.qp_distribution(r, u, b, normals, one, 0.0, 0.0, 1.0, st, out)[0] == D.INFEASIBLE
    # ... but it can produce a force through its own line
    f = np.array([1.0, 1.0])
    status, _ = D.qp_distribution(r, u, b, normals, one, *f, r[0, 0] * f[1] - r[0, 1] * f[0],
                                  st, out)
    assert status == D.OPTIMAL
    np.testing.assert_allclose(out[0], f, atol=1e-12)


def pretension_references(r, u, mask, w, t_min):
    """Expected pretension result: the least-sum-of-squares pure-tension distribution if one
    keeps every tension >= t_min (with its LP feasibility margin), else the least lateral load.
    Returns (kind, x or None, margin)."""
    idx = np.flatnonzero(mask)
    m = len(idx)
    a = np.array([[u[i, 0], u[i, 1], r[i, 0] * u[i, 1] - r[i, 1] * u[i, 0]] for i in idx]).T
    margin = feasibility_margin(a, w, -np.eye(m), -np.full(m, t_min))
    if margin > 0:
        status, t = clarabel_qp(np.eye(m), np.zeros(m), a, w, -np.eye(m), -np.full(m, t_min))
        assert status == "Solved"
        x = np.zeros((4, 2))
        x[idx] = t[:, None] * u[idx]
        return "axial", x, margin
    p = np.zeros((2 * m, 2 * m))
    g = np.zeros((m, 2 * m))
    for k, i in enumerate(idx):
        uu = u[i]
        up = np.array([-uu[1], uu[0]])
        p[2 * k:2 * k + 2, 2 * k:2 * k + 2] = D.PRETENSION_EPS * np.outer(uu, uu) + np.outer(up, up)
        g[k, 2 * k:2 * k + 2] = -uu
    h_mat = h_matrix(r, mask)
    lat_margin = feasibility_margin(h_mat, w, g, -np.full(m, t_min))
    status, xs = clarabel_qp(p, np.zeros(2 * m), h_mat, w, g, -np.full(m, t_min))
    x = np.zeros((4, 2))
    if status == "Solved":
        x[idx] = xs.reshape(-1, 2)
        return "lateral", x, min(abs(margin), abs(lat_margin))
    return "infeasible", None, min(abs(margin), abs(lat_margin))


# 750 stances in the default suite (111 axial, 596 lateral, 43 infeasible ones); the 1500 of
# the full check, which begin with the same 750, under -m slow
@pytest.mark.parametrize("n_cases", [750, pytest.param(1500, marks=pytest.mark.slow)])
def test_pretension_matches_references_on_random_stances(n_cases):
    rng = np.random.default_rng(100)
    out = np.zeros((4, 2))
    kinds = {"axial": 0, "lateral": 0, "infeasible": 0, "ambiguous": 0}
    for case in range(n_cases):
        pose, grips, r, u, b, normals = random_stance(rng)
        mask = random_mask(rng)
        w = rng.normal(size=3) * rng.uniform(0, 30)
        t_min = rng.choice([0.0, rng.uniform(0, 50)])
        status = D.pretension_distribution(r, u, mask, *w, t_min, out)
        kind, expect, margin = pretension_references(r, u, mask, w, t_min)
        if margin < 1e-6:
            kinds["ambiguous"] += 1
            continue
        kinds[kind] += 1
        if kind == "infeasible":
            assert status == D.INFEASIBLE, case
            continue
        assert status == D.OPTIMAL, case
        scale = 1.0 + np.abs(w).max() + t_min
        np.testing.assert_allclose(out, expect, atol=2e-6 * scale, err_msg=str(case))
        x = out[mask].ravel()
        np.testing.assert_allclose(h_matrix(r, mask) @ x, w, atol=1e-8 * scale)
        tension = (u * out).sum(axis=1)[mask]
        assert tension.min() >= t_min - 1e-8 * scale
        lateral = (-u[:, 1] * out[:, 0] + u[:, 0] * out[:, 1])[mask]
        if kind == "axial":
            assert np.abs(lateral).max() <= 1e-9 * scale
    assert kinds["ambiguous"] < 15
    assert min(kinds["axial"], kinds["lateral"]) > 100, kinds


def test_pretension_of_the_hallway_stance_is_pure_tension_with_the_floor():
    sc = reachbot.load_scenario()
    pose = np.array(sc.start.body)
    grips = np.asarray(sc.world.anchors)[sc.start.grasp]
    r = grips - pose[:2]
    u = np.array([boom_axis(*pose, *CORNERS[i], *grips[i])[1:] for i in range(4)])
    mask = np.ones(4, np.bool_)
    out = np.zeros((4, 2))
    # lunar weight of 34 kg on the body; the booms pull it up
    weight = 34 * 1.62
    assert D.pretension_distribution(r, u, mask, 0.0, weight, 0.0, 100.0, out) == D.OPTIMAL
    tension = (u * out).sum(axis=1)
    lateral = -u[:, 1] * out[:, 0] + u[:, 0] * out[:, 1]
    np.testing.assert_allclose(lateral, 0.0, atol=1e-12)
    np.testing.assert_allclose(tension[2:], 100.0)            # the lower booms sit on the floor
    np.testing.assert_allclose(tension[0], tension[1])        # left-right symmetry
    assert tension[0] > 100.0
    # the uniform pretension is internal: with no load every boom holds exactly the floor
    assert D.pretension_distribution(r, u, mask, 0.0, 0.0, 0.0, 100.0, out) == D.OPTIMAL
    np.testing.assert_allclose((u * out).sum(axis=1), 100.0)
    # it is the paper's distribution plus an internal force
    xmn = np.zeros((4, 2))
    min_norm_distribution(r, mask, 0.0, weight, 0.0, xmn)
    D.pretension_distribution(r, u, mask, 0.0, weight, 0.0, 100.0, out)
    np.testing.assert_allclose(h_matrix(r, mask) @ (out - xmn).ravel(), 0.0, atol=1e-10)


def test_pretension_edge_cases():
    r = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])
    u = r / np.linalg.norm(r, axis=1, keepdims=True)
    out = np.zeros((4, 2))
    none = np.zeros(4, np.bool_)
    assert D.pretension_distribution(r, u, none, 0.0, 0.0, 0.0, 5.0, out) == D.OPTIMAL
    assert D.pretension_distribution(r, u, none, 1.0, 0.0, 0.0, 5.0, out) == D.INFEASIBLE
    one = np.array([True, False, False, False])
    assert D.pretension_distribution(r, u, one, 0.0, 0.0, 1.0, 5.0, out) == D.INFEASIBLE


def test_stance_distribution_pinv_equals_the_paper_controller():
    rng = np.random.default_rng(11)
    st = D.distribution_settings(10.0)
    for _ in range(200):
        pose, grips, r0, u0, b0, normals = random_stance(rng)
        mask = random_mask(rng)
        w = rng.normal(size=3) * 5
        c, s = math.cos(pose[2]), math.sin(pose[2])
        r, x, eff = np.zeros((4, 2)), np.zeros((4, 2)), np.zeros((4, 2))
        r2, u2, b2 = np.zeros((4, 2)), np.zeros((4, 2)), np.zeros(4)
        x2, eff2 = np.zeros((4, 2)), np.zeros((4, 2))
        stance_efforts_cs(pose, c, s, CORNERS, grips, mask, *w, r, x, eff)
        status = D.stance_distribution_cs(D.PINV, pose, c, s, CORNERS, grips, mask, normals, st,
                                          *w, r2, u2, b2, x2, eff2)
        assert status == D.OPTIMAL
        np.testing.assert_allclose(x2, x, atol=1e-12)
        np.testing.assert_allclose(eff2[mask], eff[mask], atol=1e-12)
        for method in (D.PRETENSION, D.QP):
            status = D.stance_distribution_cs(method, pose, c, s, CORNERS, grips, mask, normals,
                                              st, *w, r2, u2, b2, x2, eff2)
            xref = np.zeros((4, 2))
            if method == D.PRETENSION:
                D.pretension_distribution(r0, u0, mask, *w, 10.0, xref)
            else:
                D.qp_distribution(r0, u0, b0, normals, mask, *w, st, xref)
            np.testing.assert_allclose(x2, xref, atol=1e-9)
            for i in np.flatnonzero(mask):
                np.testing.assert_allclose(eff2[i], joint_efforts(*u0[i], b0[i], *x2[i]),
                                           atol=1e-9)


def test_boom_loads_and_settings():
    u = np.array([[1.0, 0.0], [0.0, 1.0]])
    x = np.array([[3.0, 2.0], [1.0, -4.0]])
    t, lat = np.zeros(2), np.zeros(2)
    D.boom_loads(u, x, np.array([True, False]), t, lat)
    np.testing.assert_allclose(t, [3.0, 0.0])
    np.testing.assert_allclose(lat, [2.0, 0.0])
    st = D.distribution_settings(50.0, force_limit=5.0, torque_limit=2.5)
    sec = BoomSection()
    assert st.shape == (D.N_SETTINGS,)
    assert st[D.S_T_MAX] == pytest.approx(sec.yield_load / 2.0)
    assert st[D.S_EI] == pytest.approx(sec.bending_stiffness)
    assert st[D.S_M_YIELD] == pytest.approx(sec.yield_moment)
    assert st[D.S_S_OVER_A] == pytest.approx(sec.section_modulus / sec.area)
    for bad in (dict(fos=0.5), dict(kappa=0.0), dict(force_limit=-1.0)):
        with pytest.raises(ValueError):
            D.distribution_settings(1.0, **bad)
    from reachbot.control.methods import METHODS, METHODS_OF

    assert {m: METHODS[m] for m in METHODS_OF[2]} == {"pinv": D.PINV, "pretension": D.PRETENSION,
                                                       "qp": D.QP}
    assert len(set(METHODS.values())) == len(METHODS)      # one code per method


def test_qp_keeps_every_failure_mode_above_its_factor_of_safety():
    """The QP's linear bending rows are an inner bound of the beam-column stress limit: where it
    is optimal, every boom's factor of safety over buckling, yield and combined axial plus
    bending (model.structure, the nonlinear model) is at least the QP's FoS."""
    from reachbot.model.structure import robot_fos

    rng = np.random.default_rng(23)
    sec = BoomSection()
    optimal = 0
    for _ in range(1500):
        pose, grips, r, u, b, normals = random_stance(rng)
        mask = random_mask(rng)
        fos = rng.uniform(1.0, 3.0)
        st = D.distribution_settings(rng.uniform(0, 3), fos=fos, force_limit=math.inf,
                                     torque_limit=math.inf, section=sec)
        w = rng.normal(size=3) * rng.choice([0.3, 1.0, 3.0])
        x = np.zeros((4, 2))
        status, _ = D.qp_distribution(r, u, b, normals, mask, *w, st, x)
        if status != D.OPTIMAL:
            continue
        optimal += 1
        t, lat = np.zeros(4), np.zeros(4)
        D.boom_loads(u, x, mask, t, lat)
        least, _, _ = robot_fos(b, t, lat, mask, *sec.fos_args())
        assert least >= fos * (1 - 1e-7), (least, fos)
    assert optimal > 300


def test_free_boom_limit_keeps_every_failure_mode_above_the_factor_of_safety():
    """The moving boom under ``qp`` (limit_free_boom_efforts), against the nonlinear structure
    model: every limited command has FoS >= fos; a command already safe is left alone; a limited
    one lies on a row of the QP's (linear, conservative) strength polygon, written here from the
    section's properties: not limited more than those rows demand."""
    from reachbot.model.structure import boom_fos

    section = BoomSection()
    fos = 2.0
    settings = D.distribution_settings(0.0, section=section, fos=fos, force_limit=5.0,
                                       torque_limit=2.5)
    args = section.fos_args()
    rng = np.random.default_rng(11)
    changed = 0
    for _ in range(4000):
        b = rng.uniform(0.1, 5.0)
        f, tau = rng.uniform(-6.0, 6.0), rng.uniform(-3.0, 3.0)
        f2, tau2, limited = D.limit_free_boom_efforts(settings, b, f, tau)
        # massless boom: tension -f, lateral load -tau / b (as the kernel logs them)
        after, _ = boom_fos(b, -f2, -tau2 / b, *args)
        assert after >= fos * (1 - 1e-9)
        assert abs(f2) <= 5.0 + 1e-12 and abs(tau2) <= 2.5 + 1e-12
        assert tau2 * tau >= 0.0                                  # the swing keeps its sense
        before, _ = boom_fos(b, -f, -tau / b, *args)
        if before >= fos and abs(f) <= 5.0 and abs(tau) <= 2.5:
            assert not limited and (f2, tau2) == (f, tau)
        elif limited:
            changed += 1
            p_cr = section.euler_load(b)
            m_y, sa = section.yield_moment / fos, section.section_modulus / section.area
            slope = sa + section.yield_moment / p_cr
            t = -f2
            t_lo = max(-p_cr / fos, -5.0, -m_y / slope)
            t_hi = min(section.yield_load / fos, 5.0, m_y / sa)
            m_hi = max(0.0, min(2.5, m_y - sa * t, m_y + slope * t))
            axial_kept = f2 == f or math.isclose(t, t_lo, abs_tol=1e-12) or math.isclose(
                t, t_hi, abs_tol=1e-12)
            moment_kept = tau2 == tau or math.isclose(abs(tau2), m_hi, rel_tol=1e-9, abs_tol=1e-12)
            assert axial_kept and moment_kept, (b, f, tau, f2, tau2)
    assert changed > 500
