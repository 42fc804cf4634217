"""The published stance program: the HiGHS MILP and the branch and bound against exhaustive enumeration
(independent LPs per direction) and against each other."""

import functools
import itertools

import numpy as np
import pytest

from reachbot.stance_program import program as sp


def test_sites_on_the_published_cylinder_and_seeded():
    s = sp.sample_sites(30, seed=4)
    assert s.shape == (30, 3)
    np.testing.assert_allclose(np.hypot(s[:, 1], s[:, 2]), 10.0)
    assert np.all(np.abs(s[:, 0]) <= 20.0)
    np.testing.assert_array_equal(s, sp.sample_sites(30, seed=4))
    assert not np.array_equal(s, sp.sample_sites(30, seed=5))
    assert sp.cube_corners().shape == (8, 3) and np.all(np.abs(sp.cube_corners()) == 0.5)
    assert sp.task_basis().shape == (12, 6)


@pytest.mark.parametrize("seed", [8, 11])
def test_milp_matches_exhaustive_on_8_sites(seed):
    sites = sp.sample_sites(8, seed=seed)
    res = sp.solve_stance_program(sites)
    ex, ex_assign = sp.exhaustive_optimum(sites)
    assert res.status == "optimal"
    assert res.objective == pytest.approx(ex, rel=1e-6, abs=1e-6)
    assert ex > 0  # a stance with tension closure exists here
    # the returned assignment: one-to-one, cone respected, and its independent value is the optimum
    assert len(set(res.assignment.tolist())) == 8
    ok = sp.allowed_pairs(sp.cube_corners(), sites, np.pi / 2)
    assert all(ok[c, s] for c, s in enumerate(res.assignment))
    assert sp.evaluate_assignment(res.assignment, sites) == pytest.approx(res.objective, rel=1e-6, abs=1e-6)
    np.testing.assert_allclose(res.objective, np.min(res.scales), rtol=1e-6, atol=1e-6)


def test_reduced_instance_with_weights_and_load():
    # 7 members (a corner dropped), 9 sites, uneven site quality and a small applied load
    corners = sp.cube_corners()[:7]
    sites = sp.sample_sites(9, seed=3)
    kw = dict(site_weights=np.linspace(0.6, 1.0, 9), applied_wrench=[0.0, 0.0, -2.0, 0.0, 0.0, 0.0],
              task_weights=np.r_[np.ones(6), 0.5 * np.ones(6)])
    res = sp.solve_stance_program(sites, corners, **kw)
    ex, _ = sp.exhaustive_optimum(sites, corners, **kw)
    assert res.status == "optimal" and ex > 0
    assert res.objective == pytest.approx(ex, rel=1e-6, abs=1e-6)
    assert sp.evaluate_assignment(res.assignment, sites, corners, **kw) == pytest.approx(
        res.objective, rel=1e-6, abs=1e-6)


def test_lp_relaxation_bounds_the_optimum():
    sites = sp.sample_sites(12, seed=2)
    res = sp.solve_stance_program(sites)
    ub = sp.solve_stance_program(sites, relax=True).objective
    assert res.objective <= ub + 1e-6


def test_infeasible_instances():
    # fewer sites than members
    assert sp.solve_stance_program(sp.sample_sites(5, seed=1)).status == "infeasible"
    # a cone so narrow no member can reach any site
    assert sp.solve_stance_program(sp.sample_sites(10, seed=1), cone_angle=1e-3).status == "infeasible"
    # a load the tension bounds cannot balance
    res = sp.solve_stance_program(sp.sample_sites(8, seed=8), applied_wrench=[0, 0, -1e4, 0, 0, 0])
    assert res.status == "infeasible" and res.assignment is None


def test_degenerate_sites_on_one_side_give_zero():
    # every site ahead of the body: nothing pulls it backwards, so the least resisted wrench is 0
    rng = np.random.default_rng(0)
    sites = np.column_stack([rng.uniform(5, 15, 9), rng.uniform(-5, 5, 9), rng.uniform(-5, 5, 9)])
    res = sp.solve_stance_program(sites, cone_angle=None)
    assert res.status == "optimal"
    assert res.objective == pytest.approx(0.0, abs=1e-7)
    assert sp.evaluate_assignment(res.assignment, sites) == pytest.approx(0.0, abs=1e-7)


# ---------------------------------------------------------------- branch and bound (solve_stance_bb)

from reachbot.stance_program import _bb as kernel  # noqa: E402


@functools.lru_cache(maxsize=None)
def _exhaustive(n, seed, cone=np.pi / 2):
    """LP-based enumeration optimum of the seeded instance (cached: several tests use it)."""
    return sp.exhaustive_optimum(sp.sample_sites(n, seed=seed), cone_angle=cone)[0]


def _assert_same_optimum(res, value, what):
    assert res.status == "optimal", what
    assert res.objective == pytest.approx(value, rel=1e-6, abs=1e-6), what


def _check_stance(res, sites, corners=None, cone=np.pi / 2, **kw):
    """The returned stance is one-to-one, respects the cone and its LP value is the objective."""
    corners = sp.cube_corners() if corners is None else corners
    a = res.assignment
    assert len(set(a.tolist())) == len(corners)
    ok = sp.allowed_pairs(corners, sites, cone)
    assert all(ok[c, s] for c, s in enumerate(a))
    assert sp.evaluate_assignment(a, sites, corners, **kw) == pytest.approx(res.objective, rel=1e-6, abs=1e-6)


def _facet_exhaustive(sites, corners, cone, max_tension=30.0, directions=None, task_weights=None,
                      site_weights=None, applied_wrench=None):
    """Best stance by enumeration, each valued by the facet formula (no bounds, no pruning)."""
    B = sp.task_basis() if directions is None else np.asarray(directions, float)
    lam = np.ones(len(B)) if task_weights is None else np.asarray(task_weights, float)
    w = np.ones(len(sites)) if site_weights is None else np.asarray(site_weights, float)
    w0 = np.zeros(6) if applied_wrench is None else np.asarray(applied_wrench, float)
    G = sp.wrench_columns(corners, sites)
    H = G * (max_tension * w)[None, :, None]
    ok = sp.allowed_pairs(corners, sites, cone)
    comb5 = sp._subsets(len(corners), 5)
    best = -np.inf
    for perm in itertools.permutations(range(len(sites)), len(corners)):
        if all(ok[c, s] for c, s in enumerate(perm)):
            best = max(best, kernel.stance_value(np.array(perm, np.int64), G, H, B, lam, w0, comb5))
    return best


@pytest.mark.parametrize("n, seed, cone", [(8, 1, np.pi / 2), (8, 2, 0.4 * np.pi), (9, 3, np.pi / 2),
                                           pytest.param(10, 5, np.pi / 2,
                                                        marks=pytest.mark.slow)])
def test_bb_matches_exhaustive_lp_enumeration(n, seed, cone):
    sites = sp.sample_sites(n, seed=seed)
    ex = _exhaustive(n, seed, cone)
    for starts in (0, 4):  # without a starting incumbent the search alone must find the optimum
        res = sp.solve_stance_bb(sites, cone_angle=cone, starts=starts)
        _assert_same_optimum(res, ex, (n, seed, cone, starts))
        _check_stance(res, sites, cone=cone)
        assert res.method == "bb"


@pytest.mark.parametrize("n, seed, cone", [(9, 4, 0.6 * np.pi), (10, 7, 0.45 * np.pi),
                                           pytest.param(12, 2, np.pi / 2, marks=pytest.mark.slow)])
def test_bb_matches_milp(n, seed, cone):
    sites = sp.sample_sites(n, seed=seed)
    milp_res = sp.solve_stance_program(sites, cone_angle=cone)
    res = sp.solve_stance_bb(sites, cone_angle=cone, starts=0)
    _assert_same_optimum(res, milp_res.objective, (n, seed, cone))
    _check_stance(res, sites, cone=cone)


def test_bb_matches_milp_with_weights_load_and_seven_members():
    corners = sp.cube_corners()[:7]
    sites = sp.sample_sites(9, seed=3)
    kw = dict(site_weights=np.linspace(0.6, 1.0, 9), applied_wrench=[0.0, 0.0, -2.0, 0.0, 0.0, 0.0],
              task_weights=np.r_[np.ones(6), 0.5 * np.ones(6)])
    ex, _ = sp.exhaustive_optimum(sites, corners, **kw)
    res = sp.solve_stance_bb(sites, corners, starts=0, **kw)
    _assert_same_optimum(res, ex, "weights and load")
    _check_stance(res, sites, corners, **kw)


@pytest.mark.parametrize("seed", range(6))
def test_bb_matches_facet_enumeration_on_random_instances(seed):
    # random cones (or none), loads, uneven sites and task weights; 8 members, 8 sites
    rng = np.random.default_rng(100 + seed)
    sites = sp.sample_sites(8, seed=rng)
    cone = [None, 0.45 * np.pi, 0.55 * np.pi, 0.7 * np.pi][seed % 4]
    kw = dict(site_weights=rng.uniform(0.5, 1.0, 8), task_weights=rng.uniform(0.5, 2.0, 12),
              applied_wrench=np.r_[rng.normal(0, 2, 3), rng.normal(0, 0.5, 3)] * (seed % 2))
    ex = _facet_exhaustive(sites, sp.cube_corners(), cone, **kw)
    res = sp.solve_stance_bb(sites, cone_angle=cone, starts=0, **kw)
    if not np.isfinite(ex):
        assert res.status == "infeasible"
        return
    _assert_same_optimum(res, ex, seed)
    _check_stance(res, sites, cone=cone, **kw)


def test_facet_value_equals_the_direction_lps():
    # the leaf formula against scipy linprog, on random stances, loads that can and cannot be held
    rng = np.random.default_rng(7)
    corners = sp.cube_corners()
    comb5 = sp._subsets(8, 5)
    B = sp.task_basis()
    for trial in range(40):
        sites = sp.sample_sites(12, seed=rng)
        a = rng.permutation(12)[:8]
        w = rng.uniform(0.3, 1.0, 12)
        lam = rng.uniform(0.5, 2.0, 12)
        w0 = np.r_[rng.normal(0, 15, 3), rng.normal(0, 3, 3)] * (trial % 3 != 0)
        G = sp.wrench_columns(corners, sites)
        H = G * (30.0 * w)[None, :, None]
        v = kernel.stance_value(a.astype(np.int64), G, H, B, lam, w0, comb5)
        lp = sp.evaluate_assignment(a, sites, site_weights=w, task_weights=lam, applied_wrench=w0)
        if np.isinf(lp):
            assert v == -np.inf, trial
        else:
            assert v == pytest.approx(lp, rel=1e-7, abs=1e-7), trial


def test_a_wrong_bound_is_caught():
    # bounds scaled down by 20 % prune subtrees that hold the optimum: the comparison with
    # enumeration must see it on these instances (so the tests above can fail)
    caught = 0
    for n, seed in [(8, 1), (9, 3), (10, 5)]:
        sites = sp.sample_sites(n, seed=seed)
        ex = _exhaustive(n, seed, np.pi / 2)
        wrong = sp.solve_stance_bb(sites, starts=0, _bound_scale=0.8)
        try:
            _assert_same_optimum(wrong, ex, (n, seed))
        except AssertionError:
            caught += 1
        _assert_same_optimum(sp.solve_stance_bb(sites, starts=0), ex, (n, seed))
    assert caught >= 2


def test_bb_infeasible_and_degenerate_instances():
    assert sp.solve_stance_bb(sp.sample_sites(5, seed=1)).status == "infeasible"
    assert sp.solve_stance_bb(sp.sample_sites(10, seed=1), cone_angle=1e-3).status == "infeasible"
    res = sp.solve_stance_bb(sp.sample_sites(8, seed=8), applied_wrench=[0, 0, -1e4, 0, 0, 0])
    assert res.status == "infeasible" and res.assignment is None
    rng = np.random.default_rng(0)
    sites = np.column_stack([rng.uniform(5, 15, 9), rng.uniform(-5, 5, 9), rng.uniform(-5, 5, 9)])
    res = sp.solve_stance_bb(sites, cone_angle=None)
    assert res.status == "optimal" and res.objective == pytest.approx(0.0, abs=1e-7)
    assert sp.evaluate_assignment(res.assignment, sites) == pytest.approx(0.0, abs=1e-7)


def test_bb_node_budget_raises():
    with pytest.raises(RuntimeError, match="without a proof"):
        sp.solve_stance_bb(sp.sample_sites(20, seed=20), starts=0, max_nodes=10)


def _restricted(ok, fixed):
    """Allowed pairs with the members in ``fixed`` (member -> site) pinned to their sites."""
    ok = ok.copy()
    for c, s in fixed.items():
        ok[c] = False
        ok[c, s] = True
        for c2 in range(len(ok)):
            if c2 not in fixed:
                ok[c2, s] = False
    return ok


def _best_completion(ok, G, H, B, lam, w0):
    """Best facet value over every one-to-one stance allowed by ``ok`` (no bounds, no pruning)."""
    comb5 = sp._subsets(ok.shape[0], 5)
    best = -np.inf
    for perm in itertools.permutations(range(ok.shape[1]), ok.shape[0]):
        if all(ok[c, s] for c, s in enumerate(perm)):
            best = max(best, kernel.stance_value(np.array(perm, np.int64), G, H, B, lam, w0, comb5))
    return best


def test_bounds_never_cut_off_the_best_completion():
    # random partial stances (2 or 3 members pinned) on random 9-site instances: started just below
    # the best completion (enumerated), the search must still reach it, so no bound -- look-aheads
    # at depths 4 and 5 included -- discards a subtree holding a stance above the value to beat; the
    # same search with every bound scaled down by 20 % must miss it on some of them
    rng = np.random.default_rng(4242)
    corners = sp.cube_corners()
    B = sp.task_basis()
    checked = missed = 0
    for trial in range(12):
        sites = sp.sample_sites(9, seed=rng)
        cone = [None, 0.5 * np.pi, 0.6 * np.pi][trial % 3]
        w = rng.uniform(0.5, 1.0, 9)
        lam = rng.uniform(0.5, 2.0, 12)
        w0 = np.r_[rng.normal(0, 2, 3), rng.normal(0, 0.5, 3)] * (trial % 2)
        G = np.ascontiguousarray(sp.wrench_columns(corners, sites))
        H = np.ascontiguousarray(G * (30.0 * w)[None, :, None])
        ok0 = sp.allowed_pairs(corners, sites, cone)
        members = rng.permutation(8)[:2 + trial % 2]
        fixed = {}
        for c in members:
            free = [s for s in np.flatnonzero(ok0[c]) if s not in fixed.values()]
            if not free:
                break
            fixed[int(c)] = int(rng.choice(free))
        ok = _restricted(ok0, fixed)
        best = _best_completion(ok, G, H, B, lam, w0)
        if not np.isfinite(best) or best <= 0:
            continue
        z0 = best - 1e-6 * max(1.0, abs(best))
        args = (G, H, ok, B, lam, w0, z0, np.full(8, -1, np.int64), 1e-9, sp._subsets(8, 3),
                sp._subsets(8, 4), 10_000_000, 4)
        lead = rng.permutation(8)[:trial % 5].astype(np.int64)  # any branching order
        z, a, *_ = kernel.branch_and_bound(*args, 1.0, 0, 1, 0, lead)
        assert z == pytest.approx(best, rel=1e-9, abs=1e-9), trial
        assert all(ok[c, s] for c, s in enumerate(a)) and len(set(a.tolist())) == 8
        checked += 1
        zw, *_ = kernel.branch_and_bound(*args, 0.8, 0, 1, 0, lead)
        missed += zw < best - 1e-9 * max(1.0, abs(best))
    assert checked >= 8
    assert missed >= 2


def test_parts_cover_the_search_exactly_once():
    # the search dealt out to 1-3 parts at depth 2, 3 or 5: the nodes made there are split between the
    # parts without overlap or gap (they sum to the whole search's), and started from nothing (the
    # parts find better stances as they go, which must not change the tree they share) or just
    # below the best completion (enumerated), the best part reaches it, whichever part holds it
    rng = np.random.default_rng(77)
    corners = sp.cube_corners()
    B = sp.task_basis()
    for trial in range(6):
        sites = sp.sample_sites(9, seed=rng)
        lam = rng.uniform(0.5, 2.0, 12)
        G = np.ascontiguousarray(sp.wrench_columns(corners, sites))
        H = np.ascontiguousarray(G * 30.0)
        ok0 = sp.allowed_pairs(corners, sites, None)
        c0, s0 = int(rng.integers(8)), int(rng.integers(9))
        ok = _restricted(ok0, {c0: s0})  # one member pinned: 8! stances to enumerate
        best = _best_completion(ok, G, H, B, lam, np.zeros(6))
        z0 = best - 1e-6 * max(1.0, abs(best)) if trial % 3 == 2 else -1e-9
        args = (G, H, ok, B, lam, np.zeros(6), z0, np.full(8, -1, np.int64), 1e-9, sp._subsets(8, 3),
                sp._subsets(8, 4), 10_000_000, 4, 1.0)
        lead = rng.permutation(8)[:4].astype(np.int64)
        split = (2, 5, 3, 5, 2, 3)[trial]  # 5: the shared tree prunes (facets and look-ahead)
        whole = kernel.branch_and_bound(*args, 0, 1, split, lead)
        assert whole[0] == pytest.approx(best, rel=1e-9)
        for n_parts in (2, 3):
            parts = [kernel.branch_and_bound(*args, p, n_parts, split, lead) for p in range(n_parts)]
            assert sum(r[5][split] for r in parts) == whole[5][split] > n_parts, (trial, n_parts)
            assert all(r[5][split] > 0 for r in parts)
            assert max(r[0] for r in parts) == pytest.approx(best, rel=1e-9), (trial, n_parts)


def test_parts_and_threads_never_change_the_optimum():
    # threads run the parts: the same stance, value and node count bit for bit on one thread or
    # two; the local search's starts dealt out to parts give what one pass over them gives
    sites = sp.sample_sites(16, seed=3)
    one = sp.solve_stance_bb(sites, threads=1)
    two = sp.solve_stance_bb(sites, threads=2)
    assert one.objective == two.objective and one.nodes == two.nodes
    np.testing.assert_array_equal(one.assignment, two.assignment)
    serial = sp.solve_stance_bb(sites, parts=1)
    assert serial.objective == pytest.approx(one.objective, rel=1e-9)
    corners = sp.cube_corners()
    G = np.ascontiguousarray(sp.wrench_columns(corners, sites))
    H = np.ascontiguousarray(30.0 * G)
    ok = sp.allowed_pairs(corners, sites, np.pi / 2)
    args = (G, H, ok, sp.task_basis(), np.ones(12), np.zeros(6), sp._subsets(8, 5), 9, 3, 5)
    z, a, _, start = kernel.local_search(*args, 0, 1)
    found = [kernel.local_search(*args, p, 4) for p in range(4)]
    zp, ap, _, startp = max(found, key=lambda r: (r[0], -r[3]))
    assert (zp, startp) == (z, start)
    np.testing.assert_array_equal(ap, a)


def test_householder_complement_and_division_free_pattern_bound():
    rng = np.random.default_rng(5)
    for m in range(1, 6):
        for _ in range(50):
            rows = rng.normal(size=(5, 6))
            out = np.zeros((6, 6))
            cond = kernel._complement(rows, m, out)
            Q = out[:6 - m]
            np.testing.assert_allclose(Q @ Q.T, np.eye(6 - m), atol=1e-12)
            assert np.abs(Q @ rows[:m].T).max() < 1e-12
            R = np.linalg.qr(rows[:m].T)[1]
            ref = min(abs(R[j, j]) / np.linalg.norm(rows[j]) for j in range(m))
            assert cond == pytest.approx(ref, rel=1e-9)
        if m > 1:  # dependent rows are reported as such
            rows[m - 1] = 2.0 * rows[0]
            assert kernel._complement(rows, m, np.zeros((6, 6))) < 1e-12
    # the pattern bound of a normal of any length equals that of the unit normal
    for _ in range(200):
        m = int(rng.integers(0, 4))
        A, Bv = rng.uniform(0, 20, m), rng.uniform(0, 20, m)
        Fp, Fm, wn = rng.uniform(0, 30), rng.uniform(0, 30), rng.normal(0, 3)
        rp, rm = rng.uniform(0.05, 1.0, 2)
        ref = kernel._pattern_bound(Fp, Fm, A, Bv, m, wn, rp, rm, np.inf)
        k = rng.uniform(0.1, 10.0)
        got = kernel._pattern_bound_h(k * Fp, k * Fm, k * A, k * Bv, m, k * wn, k * rp, k * rm, k, np.inf)
        assert got == pytest.approx(ref, rel=1e-12)


def test_exact_polish_leaves_no_improving_three_member_move():
    # the incumbent polish: never worse than its start, a valid stance, and (checked by enumerating
    # every re-assignment of every three members) a local optimum of that neighbourhood
    rng = np.random.default_rng(11)
    corners = sp.cube_corners()
    B, lam, w0 = sp.task_basis(), np.ones(12), np.zeros(6)
    comb5 = sp._subsets(8, 5)
    for trial in range(3):
        sites = sp.sample_sites(10, seed=rng)
        G = np.ascontiguousarray(sp.wrench_columns(corners, sites))
        H = np.ascontiguousarray(30.0 * G)
        ok = sp.allowed_pairs(corners, sites, None)
        a0 = rng.permutation(10)[:8].astype(np.int64)
        z0 = kernel.stance_value(a0, G, H, B, lam, w0, comb5)
        z, a, _ = kernel.exact_polish(G, H, ok, B, lam, w0, z0, a0, 1e-9, sp._subsets(8, 3),
                                      sp._subsets(8, 4), 10_000_000)
        assert z >= z0 and len(set(a.tolist())) == 8
        assert kernel.stance_value(a, G, H, B, lam, w0, comb5) == pytest.approx(z, rel=1e-9)
        for trio in itertools.combinations(range(8), 3):
            others = {int(a[c]) for c in range(8) if c not in trio}
            free = [s for s in range(10) if s not in others]
            for pick in itertools.permutations(free, 3):
                b = a.copy()
                b[list(trio)] = pick
                assert kernel.stance_value(b, G, H, B, lam, w0, comb5) <= z + 1e-9 * max(1.0, abs(z))
