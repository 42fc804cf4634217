"""The published stance program (MILP, HiGHS) against exhaustive enumeration with independent LPs."""

import numpy as np
import pytest

from reachbot.planning import stance_program as sp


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
