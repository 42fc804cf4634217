"""3D force distribution with internal forces (reachbot.control.distribution3d).

The compiled QPs are checked against the Clarabel interior-point solver on random spatial stances
(a box body in a random pose, 4 to 6 booms on its corners, anchors 1 to 4.5 m away, random surface
normals, wrenches, limits and masks): same status, same optimum, every constraint met. The
reference problem is written here in the contact forces ``x`` (3 m unknowns), with the efforts
from the paper's Jacobian as the NumPy oracle computes it (:func:`reachbot.model.se3.
boom_jacobian`), not from the triad the compiled code reads. Problems within 1e-6 N of the
feasibility boundary (found by an LP) are counted but not compared.
"""

import math

import clarabel
import numpy as np
import pytest
from scipy import sparse
from scipy.optimize import linprog

from reachbot.control import distribution as D
from reachbot.control import distribution3d as D3
from reachbot.control.methods import METHODS
from reachbot.model import se3
from reachbot.model.spatial import boom_triad, shoulder_frame
from reachbot.model.structure import BoomSection, robot_fos

CORNERS = np.array([[sx * 0.15, sy * 0.10, sz * 0.10]
                    for sx in (1, -1) for sy in (1, -1) for sz in (1, -1)])


def random_rotation(rng):
    q = rng.normal(size=4)
    return se3.quat_matrix(q / np.linalg.norm(q))


def tilt(rng, v, max_angle):
    """A unit vector within ``max_angle`` of the unit vector ``v``."""
    k = np.cross(v, rng.normal(size=3))
    k /= np.linalg.norm(k)
    return se3.rotation(k, rng.uniform(0, max_angle)) @ v


def stance(p, R, corners, tips_local):
    """Contacts, per-boom scratch ``bs`` and the oracle's Jacobians for booms on ``corners`` whose
    tips sit at ``tips_local`` (shoulder frame, m)."""
    n = len(corners)
    contacts = np.empty((n, 3))
    bs = np.zeros((n, 7, 3))
    jac = np.empty((n, 3, 3))
    for i, s in enumerate(corners):
        A = shoulder_frame(s)
        W = R @ A
        shoulder = p + R @ s
        contacts[i] = shoulder + W @ tips_local[i]
        tri = np.empty((3, 3))
        _, _, b, cb = boom_triad(W, *(contacts[i] - shoulder), tri)
        bs[i, :3] = tri
        bs[i, 3:6] = np.eye(3)            # the weights of the fallback: unit (H^dagger)
        bs[i, 6, :2] = b, cb
        jac[i] = se3.boom_jacobian(R, A, se3.joints_of(p, R, s, A, contacts[i]))
    return contacts, bs, jac


def random_stance(rng, n, spread=(2.5, 1.2)):
    """``n`` booms on random corners, azimuth and elevation within ``spread`` of the shoulder's
    neutral direction (outwards from the centre)."""
    p = rng.uniform(-3, 3, size=3)
    R = random_rotation(rng)
    corners = CORNERS[rng.choice(8, n, replace=False)]
    tips = []
    for _ in range(n):
        al, be = rng.uniform(-spread[0], spread[0]), rng.uniform(-spread[1], spread[1])
        tips.append(rng.uniform(1.0, 4.5) * np.array([math.cos(be) * math.cos(al),
                                                      math.cos(be) * math.sin(al), math.sin(be)]))
    contacts, bs, jac = stance(p, R, corners, np.array(tips))
    # a surface facing the robot: within 1.2 rad of -u
    normals = np.array([tilt(rng, -bs[i, 0], 1.2) for i in range(n)])
    return p, contacts, bs, jac, normals


def random_mask(rng, n):
    mask = np.ones(n, dtype=np.bool_)
    if rng.uniform() < 0.3:
        mask[rng.integers(n)] = False
    return mask


def random_settings(rng, n):
    st = D.distribution_settings(rng.uniform(0, 20), t_max=rng.uniform(10, 100),
                                 fos=rng.uniform(1, 3), kappa=rng.uniform(0.2, 3))
    st[D.S_MU] = rng.uniform(0.3, 1.2)
    st[D.S_ADHESION] = rng.uniform(2, 50)
    limits = np.column_stack([rng.uniform(0.5, 5, n), rng.uniform(0.5, 5, n),
                              rng.uniform(2, 20, n)])
    if rng.uniform() < 0.15:
        limits[:] = math.inf
        st[D.S_M_YIELD] = rng.choice([math.inf, rng.uniform(0.5, 5.0)])
    if rng.uniform() < 0.15:
        st[D.S_GRIP] = 0.0
    return st, limits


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
    cones = [clarabel.ZeroConeT(len(b_eq))]
    if len(g):
        cones.append(clarabel.NonnegativeConeT(len(h)))
    solver = clarabel.DefaultSolver(sparse.csc_matrix(np.triu(p)), q, a, bb, cones, tight())
    res = solver.solve()
    return str(res.status), np.array(res.x)


def feasibility_margin(a_eq, b_eq, g, h):
    """Largest delta (<= 1) with a_eq x = b_eq, g_k x + delta |g_k| <= h_k (HiGHS LP); -inf if
    not even the equalities can be met."""
    n = a_eq.shape[1]
    g = np.asarray(g, float).reshape(-1, n)
    norms = np.linalg.norm(g, axis=1)
    c = np.zeros(n + 1)
    c[-1] = -1.0
    res = linprog(c, A_ub=np.hstack([g, norms[:, None]]) if len(g) else None,
                  b_ub=h if len(g) else None,
                  A_eq=np.hstack([a_eq, np.zeros((len(b_eq), 1))]), b_eq=b_eq,
                  bounds=[(None, None)] * n + [(None, 1.0)], method="highs")
    return -res.fun if res.status == 0 else -math.inf


def boom_frame(jac_i):
    """``u, e_alpha, e_beta, b, cos beta`` from the oracle's Jacobian columns
    ``[b cos(beta) e_alpha, b e_beta, u]``."""
    u = jac_i[:, 2]
    b = np.linalg.norm(jac_i[:, 1])
    bcb = np.linalg.norm(jac_i[:, 0])
    return u, jac_i[:, 0] / bcb, jac_i[:, 1] / b, b, bcb / b


class Problem:
    """A QP in the stacked contact forces of the anchored booms: ``min 1/2 x'Px + q'x``,
    ``A x = w``, ``G x <= h``."""

    def __init__(self, p, contacts, mask, w):
        self.idx = np.flatnonzero(mask)
        m = len(self.idx)
        self.P = np.zeros((3 * m, 3 * m))
        self.q = np.zeros(3 * m)
        self.A = se3.world_grasp_map(p, contacts[self.idx]) if m else np.zeros((6, 0))
        self.w = np.asarray(w, float)
        self.G, self.h = [], []

    def row(self, k, vec, rhs):
        if math.isfinite(rhs):
            g = np.zeros(len(self.q))
            g[3 * k:3 * k + 3] = vec
            self.G.append(g)
            self.h.append(rhs)

    def arrays(self):
        n = len(self.q)
        return np.array(self.G).reshape(-1, n), np.array(self.h)

    def solve(self):
        g, h = self.arrays()
        return clarabel_qp(self.P, self.q, self.A, self.w, g, h)

    def margin(self):
        g, h = self.arrays()
        return feasibility_margin(self.A, self.w, g, h)


def qp_reference(p, contacts, jac, normals, mask, limits, st, w):
    """The QP of distribute3(QP) written directly in the contact forces (module notes)."""
    pr = Problem(p, contacts, mask, w)
    fos, m_y, sa = st[D.S_FOS], st[D.S_M_YIELD], st[D.S_S_OVER_A]
    for k, i in enumerate(pr.idx):
        u, ea, eb, b, cb = boom_frame(jac[i])
        sl = slice(3 * k, 3 * k + 3)
        pr.P[sl, sl] = np.outer(u, u) + st[D.S_KAPPA] * (np.eye(3) - np.outer(u, u))
        pr.q[sl] = -st[D.S_PRETENSION] * u
        p_cr = st[D.S_KNOCKDOWN] * math.pi ** 2 * st[D.S_EI] / (st[D.S_K] * b) ** 2
        f_lim = min(limits[i, 2], st[D.S_FORCE_LIMIT])
        pr.row(k, u, min(st[D.S_T_MAX], f_lim))
        pr.row(k, -u, min(p_cr / fos, f_lim))
        # efforts tau = -J^T x, each within its limit
        for col, lim in ((0, limits[i, 0]), (1, limits[i, 1])):
            lim = min(lim, st[D.S_TORQUE_LIMIT])
            pr.row(k, -jac[i][:, col], lim)
            pr.row(k, jac[i][:, col], lim)
        if math.isfinite(m_y):
            ch = math.cos(math.pi / D3.BEND_FACES)
            for f in range(D3.BEND_FACES):
                a = 2 * math.pi * f / D3.BEND_FACES
                lat = b * (math.cos(a) * ea + math.sin(a) * eb)
                pr.row(k, lat + ch * sa * u, ch * m_y / fos)
                pr.row(k, lat - ch * (sa + m_y / p_cr) * u, ch * m_y / fos)
        if st[D.S_GRIP] > 0:
            vals = D3.cone_tangents(*normals[i])
            n_, e1, e2 = np.array(vals[:3]), np.array(vals[3:6]), np.array(vals[6:])
            mu = st[D.S_MU] * math.cos(math.pi / D3.CONE_FACES)
            for f in range(D3.CONE_FACES):
                a = 2 * math.pi * f / D3.CONE_FACES
                pr.row(k, math.cos(a) * e1 + math.sin(a) * e2 - mu * n_, mu * st[D.S_ADHESION])
    return pr


def pinv_forces(p, contacts, mask, w):
    x = np.zeros((len(mask), 3))
    if mask.any():
        h = se3.world_grasp_map(p, contacts[mask])
        x[mask] = (np.linalg.pinv(h) @ w).reshape(-1, 3)
    return x


def test_scratch_and_compiled_without_the_runtime():
    work = D3.scratch3d(5)
    assert len(work) == 20
    assert work[5].shape == (5 * D3.ROWS_PER_BOOM, 15)
    # compiled without NRT: it cannot allocate, so the simulation loop can call it
    assert D3.distribute3.targetoptions.get("_nrt") is False
    assert {D3.PRETENSION, D3.QP} == {METHODS["pretension"], METHODS["qp"]}
    vals = np.array(D3.cone_tangents(0.3, -2.0, 0.5))
    basis = vals.reshape(3, 3)
    np.testing.assert_allclose(basis @ basis.T, np.eye(3), atol=1e-14)
    np.testing.assert_allclose(np.cross(basis[1], basis[2]), basis[0], atol=1e-14)


def test_qp3_matches_clarabel_on_random_stances():
    rng = np.random.default_rng(2024)
    sec = BoomSection()
    n_cases = 500
    counts = {"optimal": 0, "infeasible": 0, "ambiguous": 0}
    worst = 0.0
    work = D3.scratch3d(6)
    for case in range(n_cases):
        n = int(rng.integers(4, 7))
        p, contacts, bs, jac, normals = random_stance(rng, n)
        mask = random_mask(rng, n)
        st, limits = random_settings(rng, n)
        w = rng.normal(size=6) * rng.uniform(0, 12)
        x = np.full((n, 3), 7.0)
        status = D3.qp3(p, contacts, mask, bs, normals, limits, st, w, x, work)
        pr = qp_reference(p, contacts, jac, normals, mask, limits, st, w)
        margin = pr.margin()
        if abs(margin) < 1e-6:
            counts["ambiguous"] += 1
            continue
        ref_status, ref_x = pr.solve()
        if margin < 0:
            counts["infeasible"] += 1
            assert status == D.INFEASIBLE, (case, D.STATUS_NAMES[status], margin)
            assert ref_status == "PrimalInfeasible", case
            # reported, and the command falls back to H^dagger w
            np.testing.assert_allclose(x, pinv_forces(p, contacts, mask, w), atol=1e-9)
            continue
        counts["optimal"] += 1
        assert status == D.OPTIMAL, (case, D.STATUS_NAMES[status], margin)
        assert ref_status == "Solved", case
        xs = x[mask].ravel()
        scale = 1.0 + np.abs(w).max() + st[D.S_PRETENSION]
        np.testing.assert_allclose(pr.A @ xs, w, atol=1e-9 * scale)
        g, h = pr.arrays()
        assert (g @ xs - h).max() <= 1e-8 * scale, case
        np.testing.assert_array_equal(x[~mask], 0.0)
        worst = max(worst, np.abs(xs - ref_x).max() / (1.0 + np.abs(ref_x).max()))
        obj = 0.5 * xs @ pr.P @ xs + pr.q @ xs
        ref_obj = 0.5 * ref_x @ pr.P @ ref_x + pr.q @ ref_x
        assert obj <= ref_obj + 1e-7 * (1 + abs(ref_obj)), case
        # the polyhedral rows are inner bounds: the true cone and the structure model hold
        t = np.zeros(n)
        lat = np.zeros(n)
        lengths = np.ones(n)
        for i in np.flatnonzero(mask):
            u, ea, eb, b, _ = boom_frame(jac[i])
            t[i], lat[i], lengths[i] = u @ x[i], math.hypot(ea @ x[i], eb @ x[i]), b
            if st[D.S_GRIP] > 0:
                nn = normals[i] / np.linalg.norm(normals[i])
                xn = nn @ x[i]
                assert (np.linalg.norm(x[i] - xn * nn)
                        <= st[D.S_MU] * (xn + st[D.S_ADHESION]) + 1e-8 * scale), case
        if st[D.S_M_YIELD] == sec.yield_moment:
            least, _, _ = robot_fos(lengths, t, lat, mask, *sec.fos_args())
            assert least >= st[D.S_FOS] * (1 - 1e-7), (case, least)
    assert worst < 1e-6, worst
    assert counts["ambiguous"] < 0.02 * n_cases
    assert counts["optimal"] > 0.3 * n_cases and counts["infeasible"] > 0.15 * n_cases, counts


def pretension_lateral_problem(p, contacts, jac, mask, limits, st, w):
    """Stage 2 of pretension3 in the contact forces: least sum (|l|^2 + eps t^2)."""
    pr = Problem(p, contacts, mask, w)
    for k, i in enumerate(pr.idx):
        u = jac[i][:, 2]
        sl = slice(3 * k, 3 * k + 3)
        pr.P[sl, sl] = D.PRETENSION_EPS * np.outer(u, u) + np.eye(3) - np.outer(u, u)
        pr.row(k, -u, -st[D.S_PRETENSION])
        pr.row(k, u, min(st[D.S_T_MAX], limits[i, 2], st[D.S_FORCE_LIMIT]))
        for col in (0, 1):
            lim = min(limits[i, col], st[D.S_TORQUE_LIMIT])
            pr.row(k, -jac[i][:, col], lim)
            pr.row(k, jac[i][:, col], lim)
    return pr


def pretension_reference(p, contacts, jac, mask, limits, st, w):
    """Expected pretension3: the least-sum-of-squares pure-tension distribution if one keeps
    every tension in bounds, else the least lateral load. Returns (kind, x or None, margin)."""
    n = len(mask)
    idx = np.flatnonzero(mask)
    m = len(idx)
    t_min = st[D.S_PRETENSION]
    t_hi = np.minimum(np.minimum(limits[idx, 2], st[D.S_FORCE_LIMIT]), st[D.S_T_MAX])
    us = np.array([jac[i][:, 2] for i in idx])
    r = contacts[idx] - p
    a = np.vstack([us.T, np.cross(r, us).T])           # 6 x m tension wrenches
    fin = np.isfinite(t_hi)
    g_ax = np.vstack([-np.eye(m), np.eye(m)[fin]])
    h_ax = np.concatenate([-np.full(m, t_min), t_hi[fin]])
    margin = feasibility_margin(a, w, g_ax, h_ax)
    if margin > 1e-6:
        status, t = clarabel_qp(np.eye(m), np.zeros(m), a, w, g_ax, h_ax)
        assert status == "Solved"
        x = np.zeros((n, 3))
        x[idx] = t[:, None] * us
        return "axial", x, margin
    pr = pretension_lateral_problem(p, contacts, jac, mask, limits, st, w)
    lat_margin = pr.margin()
    close = min(abs(margin), abs(lat_margin))
    if lat_margin < 0:
        return "infeasible", None, close
    status, xs = pr.solve()
    assert status == "Solved"
    x = np.zeros((n, 3))
    x[idx] = xs.reshape(-1, 3)
    return "lateral", x, close


def closure_stance(rng):
    """Eight booms near their outward directions whose tensions alone hold the body (an internal
    tension with every t_i >= 1 N exists; rejection sampling, about one draw in five)."""
    while True:
        stance_ = random_stance(rng, 8, (0.8, 0.8))
        p, contacts, _, jac, _ = stance_
        us = np.array([j[:, 2] for j in jac])
        a = np.vstack([us.T, np.cross(contacts - p, us).T])
        if feasibility_margin(a, np.zeros(6), -np.eye(8), -np.ones(8)) > 1e-3:
            return stance_


def test_pretension3_matches_references_on_random_stances():
    rng = np.random.default_rng(31)
    work = D3.scratch3d(8)
    kinds = {"axial": 0, "lateral": 0, "infeasible": 0, "ambiguous": 0}
    for case in range(300):
        closure = rng.uniform() < 0.4
        if closure:
            n = 8
            p, contacts, bs, jac, normals = closure_stance(rng)
            mask = np.ones(n, np.bool_)
            w = rng.normal(size=6) * rng.uniform(0, 2)
        else:
            n = int(rng.choice([4, 5, 6, 6, 7, 8]))
            p, contacts, bs, jac, normals = random_stance(rng, n)
            mask = random_mask(rng, n)
            w = rng.normal(size=6) * rng.uniform(0, 10)
        st, limits = random_settings(rng, n)
        st[D.S_PRETENSION] = rng.choice([0.0, rng.uniform(0, 15)])
        x = np.zeros((n, 3))
        status = D3.pretension3(p, contacts, mask, bs, normals, limits, st, w, x, work)
        kind, expect, margin = pretension_reference(p, contacts, jac, mask, limits, st, w)
        if margin < 1e-6:
            kinds["ambiguous"] += 1
            continue
        kinds[kind] += 1
        if kind == "infeasible":
            assert status == D.INFEASIBLE, case
            np.testing.assert_allclose(x, pinv_forces(p, contacts, mask, w), atol=1e-9)
            continue
        assert status == D.OPTIMAL, (case, kind, D.STATUS_NAMES[status])
        scale = 1.0 + np.abs(w).max() + st[D.S_PRETENSION]
        np.testing.assert_allclose(x, expect, atol=2e-6 * scale, err_msg=str(case))
        h = se3.world_grasp_map(p, contacts[mask])
        np.testing.assert_allclose(h @ x[mask].ravel(), w, atol=1e-9 * scale)
        for i in np.flatnonzero(mask):
            u, ea, eb, _, _ = boom_frame(jac[i])
            assert u @ x[i] >= st[D.S_PRETENSION] - 1e-8 * scale     # the floor holds
            tau = -jac[i].T @ x[i]
            assert abs(tau[0]) <= limits[i, 0] + 1e-8 * scale
            assert abs(tau[1]) <= limits[i, 1] + 1e-8 * scale
            if kind == "axial":
                assert math.hypot(ea @ x[i], eb @ x[i]) <= 1e-9 * scale
        # H^dagger w plus an internal force
        xmn = pinv_forces(p, contacts, mask, w)
        np.testing.assert_allclose(h @ (x - xmn)[mask].ravel(), 0.0, atol=1e-8 * scale)
    assert kinds["ambiguous"] < 10, kinds
    assert min(kinds["axial"], kinds["lateral"], kinds["infeasible"]) > 20, kinds


def symmetric_stance(reach=2.0):
    """Eight booms on the box corners, each pointing radially away from the centre of mass:
    the uniform tension is an internal force."""
    tips = []
    for s in CORNERS:
        A = shoulder_frame(s)
        tips.append(A.T @ (reach * s / np.linalg.norm(s)))
    p = np.array([0.5, -0.2, 1.0])
    contacts, bs, jac = stance(p, np.eye(3), CORNERS, np.array(tips))
    return p, contacts, bs, jac, -bs[:, 0].copy()


def test_symmetric_stance_holds_the_pretension_floor_and_target():
    p, contacts, bs, jac, normals = symmetric_stance()
    n = 8
    mask = np.ones(n, np.bool_)
    limits = np.tile([2.5, 2.5, 50.0], (n, 1))
    work = D3.scratch3d(n)
    x = np.zeros((n, 3))
    zero = np.zeros(6)
    st = D.distribution_settings(20.0)
    assert D3.pretension3(p, contacts, mask, bs, normals, limits, st, zero, x, work) == D.OPTIMAL
    np.testing.assert_allclose(x, 20.0 * bs[:, 0], atol=1e-9)
    assert D3.qp3(p, contacts, mask, bs, normals, limits, st, zero, x, work) == D.OPTIMAL
    np.testing.assert_allclose(x, 20.0 * bs[:, 0], atol=1e-9)
    # a tension ceiling below the target: the QP stops there, the pretension floor is infeasible
    limits[:, 2] = 5.0
    assert D3.qp3(p, contacts, mask, bs, normals, limits, st, zero, x, work) == D.OPTIMAL
    np.testing.assert_allclose(x, 5.0 * bs[:, 0], atol=1e-9)
    # lift a weight: pure tension, the lower booms at the floor
    limits[:, 2] = 50.0
    w = np.array([0.0, 0.0, 30.0, 0.0, 0.0, 0.0])
    assert D3.pretension3(p, contacts, mask, bs, normals, limits, st, w, x, work) == D.OPTIMAL
    t = (bs[:, 0] * x).sum(axis=1)
    lateral = x - t[:, None] * bs[:, 0]
    np.testing.assert_allclose(lateral, 0.0, atol=1e-9)
    up = contacts[:, 2] > p[2]
    np.testing.assert_allclose(t[~up], 20.0, atol=1e-9)
    assert (t[up] > 20.0).all()
    h = se3.world_grasp_map(p, contacts)
    np.testing.assert_allclose(h @ x.ravel(), w, atol=1e-9)


def test_the_fallback_is_the_effort_weighted_distribution():
    """With the controller's weights in ``bs`` (:func:`contact_compliance` of each boom's limits),
    an infeasible ``pretension`` or ``qp`` gives the efforts of least ``sum (tau / limit)^2``
    that produce the wrench: the NumPy oracle's."""
    from reachbot.control.spatial import contact_compliance, weighted_efforts_reference

    rng = np.random.default_rng(9)
    n = 5
    p, contacts, bs, jac, normals = random_stance(rng, n)
    mask = np.ones(n, np.bool_)
    limits = np.column_stack([rng.uniform(1, 12, n), rng.uniform(1, 12, n), rng.uniform(5, 40, n)])
    for i in range(n):
        C = np.empty((3, 3))
        contact_compliance(bs[i, :3], bs[i, 6, 0], bs[i, 6, 1], *limits[i], C)
        bs[i, 3:6] = C
    w = rng.normal(size=6)
    x = np.zeros((n, 3))
    st = D.distribution_settings(1e3)                 # a floor above every prismatic limit
    assert D3.pretension3(p, contacts, mask, bs, normals, limits, st, w, x, D3.scratch3d(n)) \
        == D.INFEASIBLE
    tau = -np.einsum("kji,kj->ki", jac, x)           # tau_i = J_i^T (-x_i)
    want = weighted_efforts_reference(se3.world_grasp_map(p, contacts), jac, limits, w)
    np.testing.assert_allclose(tau, want, rtol=1e-7, atol=1e-9)
    assert not np.allclose(x, pinv_forces(p, contacts, mask, w), atol=1e-3)


def test_infeasible_problems_fall_back_to_pinv_with_unit_weights():
    rng = np.random.default_rng(5)
    n = 5
    p, contacts, bs, jac, normals = random_stance(rng, n)
    mask = np.ones(n, np.bool_)
    limits = np.tile([2.5, 2.5, 5.0], (n, 1))
    w = rng.normal(size=6)
    work = D3.scratch3d(n)
    x = np.zeros((n, 3))
    # a pretension floor above the prismatic limit
    st = D.distribution_settings(6.0)
    assert D3.pretension3(p, contacts, mask, bs, normals, limits, st, w, x, work) == D.INFEASIBLE
    np.testing.assert_allclose(x, pinv_forces(p, contacts, mask, w), atol=1e-9)
    # a floor within the limit is held (lateral loads free)
    st = D.distribution_settings(4.0)
    free = limits.copy()
    free[:, :2] = np.inf
    assert D3.pretension3(p, contacts, mask, bs, normals, free, st, w, x, work) == D.OPTIMAL
    t = (bs[:, 0] * x).sum(axis=1)
    assert (t >= 4.0 - 1e-9).all() and (t <= 5.0 + 1e-9).all()
    # a wrench beyond every limit
    big = 1e4 * w
    assert D3.qp3(p, contacts, mask, bs, normals, limits, st, big, x, work) == D.INFEASIBLE
    np.testing.assert_allclose(x, pinv_forces(p, contacts, mask, big), atol=1e-6)
    # no anchored boom: only the zero wrench
    none = np.zeros(n, np.bool_)
    assert D3.qp3(p, contacts, none, bs, normals, limits, st, np.zeros(6), x, work) == D.OPTIMAL
    np.testing.assert_array_equal(x, 0.0)
    assert D3.qp3(p, contacts, none, bs, normals, limits, st, w, x, work) == D.INFEASIBLE
    np.testing.assert_array_equal(x, 0.0)
    # two booms cannot hold an arbitrary moment
    two = np.array([True, True, False, False, False])
    st = D.distribution_settings(0.0)
    assert D3.qp3(p, contacts, two, bs, normals, np.full((n, 3), np.inf), st, w, x,
                  work) == D.INFEASIBLE


def test_qp3_without_active_constraints_is_the_projected_target():
    """No limit binds: x = x_target + H^dagger (w - H x_target) (kappa = 1)."""
    rng = np.random.default_rng(8)
    st = D.distribution_settings(3.0, t_max=1e6, grip=False,
                                 section=BoomSection(youngs_modulus=1e16, yield_strength=1e16))
    work = D3.scratch3d(6)
    for _ in range(50):
        n = int(rng.integers(4, 7))
        p, contacts, bs, jac, normals = random_stance(rng, n)
        mask = np.ones(n, np.bool_)
        w = rng.normal(size=6)
        x = np.zeros((n, 3))
        limits = np.full((n, 3), np.inf)
        assert D3.qp3(p, contacts, mask, bs, normals, limits, st, w, x, work) == D.OPTIMAL
        h = se3.world_grasp_map(p, contacts)
        xt = (3.0 * bs[:, 0]).ravel()
        np.testing.assert_allclose(x.ravel(), xt + np.linalg.pinv(h) @ (w - h @ xt), atol=1e-9)


@pytest.mark.parametrize("n", [4, 6])
def test_scratch_for_more_booms_than_anchored_gives_the_same_result(n):
    rng = np.random.default_rng(n)
    p, contacts, bs, jac, normals = random_stance(rng, n)
    mask = np.ones(n, np.bool_)
    mask[0] = False
    st, limits = random_settings(rng, n)
    w = rng.normal(size=6)
    x1, x2 = np.zeros((n, 3)), np.zeros((n, 3))
    for method in (D3.PRETENSION, D3.QP):
        s1 = D3.distribute3(method, p, contacts, mask, bs, normals, limits, st, w, x1,
                            D3.scratch3d(n))
        big = D3.scratch3d(8)
        for a in big:
            a[...] = 123.0                       # contents need no initialisation
        s2 = D3.distribute3(method, p, contacts, mask, bs, normals, limits, st, w, x2, big)
        assert s1 == s2
        np.testing.assert_array_equal(x1, x2)
