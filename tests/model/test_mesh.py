"""Compiled mesh queries (reachbot.model.mesh): segment crossings and point distances.

Oracles: the brute-force NumPy twins of the module; trimesh's plane-line intersection and
barycentric coordinates (an independent method, not Möller–Trumbore); and the analytic
geometry of a closed cylinder (a chord between two points inside it stays inside; a chord from
inside to outside crosses the wall exactly once).
"""

import math
import time

import numpy as np
import pytest
import trimesh

from reachbot.model import mesh as M
from reachbot.model.terrain import Terrain, lava_tube, module, sample_anchors


@pytest.fixture(scope="module")
def tube():
    return lava_tube(radius=3.0, length=8.0, roughness=0.3, seed=4, resolution=0.4)


@pytest.fixture(scope="module")
def cabin():
    return module(diameter=4.2, length=8.0, resolution=0.5)


def random_segments(rng, terrain, n, pad=2.0):
    """Random segments around a terrain's box; a third axis-aligned (zero direction
    components exercise the traversal's special cases), a sixth on grid planes."""
    lo, hi = terrain.bounds
    a = rng.uniform(lo - pad, hi + pad, (n, 3))
    b = rng.uniform(lo - pad, hi + pad, (n, 3))
    for i in range(0, n, 3):
        keep = rng.choice(3, size=int(rng.integers(1, 3)), replace=False)
        b[i, keep] = a[i, keep]
    g, h = terrain.grid_origin, terrain.grid_cell
    for i in range(1, n, 6):
        a[i] = g + h * np.round((a[i] - g) / h)
        b[i, 1:] = a[i, 1:]
    return a, b


@pytest.mark.parametrize("skip_end", [0.0, 0.25])
def test_segments_match_numpy_twin(tube, cabin, skip_end):
    rng = np.random.default_rng(11)
    for terrain in (tube, cabin):
        p0, p1 = random_segments(rng, terrain, 300)
        got = M.segments_hit(p0, p1, *terrain.accel, skip_end)
        want = M.segments_hit_reference(p0, p1, terrain.triangles, skip_end=skip_end)
        np.testing.assert_array_equal(got, want)
        assert 0.2 < np.mean(want >= 0) < 0.9  # both outcomes well represented
        for i in range(0, 300, 37):  # the scalar function is the batch's element
            assert M.segment_hits(p0[i], p1[i], *terrain.accel, skip_end) == got[i]


def test_segments_against_trimesh_plane_intersection(cabin):
    """First crossing and its parameter against trimesh.intersections.planes_lines +
    trimesh.triangles.points_to_barycentric over every (segment, triangle) pair."""
    rng = np.random.default_rng(3)
    p0, p1 = random_segments(rng, cabin, 120)
    tri = cabin.triangles
    n, f = len(p0), len(tri)
    o, d = np.repeat(p0, f, axis=0), np.repeat(p1 - p0, f, axis=0)
    tt = np.tile(tri, (n, 1, 1))
    on_plane, valid = trimesh.intersections.planes_lines(
        tt[:, 0], np.tile(cabin.normals, (n, 1)), o, d)
    t = np.full(n * f, np.inf)
    idx = np.flatnonzero(valid)
    t_line = np.einsum("ij,ij->i", on_plane - o[idx], d[idx]) / np.einsum("ij,ij->i", d[idx],
                                                                          d[idx])
    bary = trimesh.triangles.points_to_barycentric(tt[idx], on_plane)
    inside = np.all(bary >= -1e-12, axis=1) & (t_line >= 0.0) & (t_line <= 1.0)
    t[idx[inside]] = t_line[inside]
    t = t.reshape(n, f)
    oracle_hit = np.isfinite(t).any(axis=1)
    oracle_t = t.min(axis=1)
    got = M.segments_hit(p0, p1, *cabin.accel, 0.0)
    np.testing.assert_array_equal(got >= 0, oracle_hit)
    assert 20 < oracle_hit.sum() < 100
    # the reported triangle is crossed at the oracle's first parameter
    for i in np.flatnonzero(oracle_hit):
        assert t[i, got[i]] == pytest.approx(oracle_t[i], abs=1e-9)


def test_cylinder_chords(cabin):
    """Inside the closed cylinder: chords between interior points never cross; chords to the
    outside cross the wall or a cap once, entering the rock against the face normal."""
    rng = np.random.default_rng(7)
    n_around = 27  # ceil(pi 4.2 / 0.5)
    r_in = 2.1 * math.cos(math.pi / n_around) - 1e-3  # inside the inscribed polygon
    m = 400

    def inside(k):
        r = r_in * np.sqrt(rng.uniform(0, 1, k))
        a = rng.uniform(0, 2 * np.pi, k)
        return np.stack([rng.uniform(1e-3, 8.0 - 1e-3, k), r * np.cos(a), r * np.sin(a)], 1)

    a, b = inside(m), inside(m)
    assert np.all(M.segments_hit(a, b, *cabin.accel, 0.0) == -1)
    assert np.all(M.segments_hit_reference(a[:50], b[:50], cabin.triangles) == -1)
    # outside: beyond the wall's circle or beyond a cap
    a2 = rng.uniform(0, 2 * np.pi, m)
    r2 = rng.uniform(2.2, 6.0, m)
    out = np.stack([rng.uniform(-3.0, 11.0, m), r2 * np.cos(a2), r2 * np.sin(a2)], 1)
    hits = M.segments_hit(a, out, *cabin.accel, 0.0)
    assert np.all(hits >= 0)
    d = out - a
    assert np.all(np.einsum("ij,ij->i", cabin.normals[hits], d) < 0)
    # the crossing lies on the wall (radius between the polygon's apothem and 2.1) or a cap
    tri = cabin.triangles[hits]
    n = cabin.normals[hits]
    t = np.einsum("ij,ij->i", tri[:, 0] - a, n) / np.einsum("ij,ij->i", d, n)
    x = a + t[:, None] * d
    radial = np.hypot(x[:, 1], x[:, 2])
    on_cap = np.isclose(x[:, 0], 0.0, atol=1e-9) | np.isclose(x[:, 0], 8.0, atol=1e-9)
    on_wall = (radial > r_in - 1e-9) & (radial < 2.1 + 1e-9)
    assert np.all(on_cap | on_wall)
    assert on_cap.any() and on_wall.any()


def test_skip_end_ignores_the_grip(cabin):
    """A boom from inside to a grip on the wall, or a few mm inside the rock, is clear with
    skip_end and crosses the wall's face without it."""
    rng = np.random.default_rng(2)
    grips, normals = sample_anchors(cabin, 200, seed=5)
    shoulders = np.array([4.0, 0.0, 0.0]) + rng.uniform(-0.5, 0.5, (200, 3))
    axis = (grips - shoulders) / np.linalg.norm(grips - shoulders, axis=1)[:, None]
    inside_rock = grips + 0.004 * axis  # the boom pushed 4 mm on, into the rock
    assert np.all(M.segments_hit(shoulders, grips, *cabin.accel, 0.001) == -1)
    assert np.all(M.segments_hit(shoulders, inside_rock, *cabin.accel, 0.005) == -1)
    hit = M.segments_hit(shoulders, inside_rock, *cabin.accel, 0.003)
    assert np.all(hit >= 0)
    assert np.all(np.einsum("ij,ij->i", cabin.normals[hit], axis) < 0)
    # without the skip the crossing is at the grip, to rounding
    _, closest, dist = M.nearest_faces(grips, *cabin.accel)
    assert dist.max() < 1e-12
    # degenerate segments and a skip longer than the boom
    assert M.segment_hits(grips[0], grips[0], *cabin.accel, 0.0) == -1
    assert M.segment_hits(shoulders[0], inside_rock[0], *cabin.accel, 100.0) == -1


def test_point_queries_match_numpy_twin(tube, cabin):
    rng = np.random.default_rng(9)
    for terrain in (tube, cabin):
        lo, hi = terrain.bounds
        pts = rng.uniform(lo - 3.0, hi + 3.0, (150, 3))
        face, closest, dist = M.nearest_faces(pts, *terrain.accel)
        face_r, closest_r, dist_r = M.nearest_faces_reference(pts, terrain.triangles)
        np.testing.assert_allclose(dist, dist_r, rtol=0, atol=1e-12)
        np.testing.assert_allclose(closest, closest_r, rtol=0, atol=1e-9)
        # the face found is a nearest one (ties at shared edges may name another)
        for i in range(len(pts)):
            own = M.point_distance_reference(pts[i], terrain.triangles[face[i]:face[i] + 1])
            assert own == pytest.approx(dist_r[i], abs=1e-12)
        np.testing.assert_allclose(np.linalg.norm(pts - closest, axis=1), dist, atol=1e-12)
        for i in range(0, 150, 10):
            for cap in (0.2, 1.0, math.inf):
                got = M.point_distance(pts[i], *terrain.accel, cap)
                want = M.point_distance_reference(pts[i], terrain.triangles, max_distance=cap)
                if math.isinf(want):
                    assert math.isinf(got) and dist_r[i] > cap
                else:
                    assert got == pytest.approx(want, abs=1e-12)
            f, x, y, z, d = M.nearest_point(pts[i], *terrain.accel, math.inf)
            assert (x, y, z) == pytest.approx(tuple(closest[i]), abs=1e-12)


def test_point_distance_in_cylinder(cabin):
    """Mid-module points: the wall is between the polygon's apothem and the circle away."""
    apothem = 2.1 * math.cos(math.pi / 27)
    for r in (0.0, 0.7, 1.5, 1.9):
        for a in (0.1, 2.0, 4.0):
            p = np.array([4.0, r * math.cos(a), r * math.sin(a)])
            d = M.point_distance(p, *cabin.accel, math.inf)
            assert apothem - r - 1e-12 <= d <= 2.1 - r + 1e-12
    # near a cap the cap is nearest; outside the module, the distance to its box
    assert M.point_distance(np.array([0.3, 0.2, 0.1]), *cabin.accel, math.inf) == \
        pytest.approx(0.3, abs=1e-12)
    assert M.point_distance(np.array([-5.0, 0.0, 0.0]), *cabin.accel, math.inf) == \
        pytest.approx(5.0, abs=1e-12)


def test_grid_lists_every_triangle_where_it_lies(tube):
    """Every triangle is listed in the cells holding its corners and centroid; lists sorted."""
    origin, h, dims = tube.grid_origin, tube.grid_cell, tube.grid_dims
    start, faces = tube.cell_start, tube.cell_faces
    assert start[0] == 0 and start[-1] == len(faces) and np.all(np.diff(start) >= 0)
    assert len(start) == np.prod(dims) + 1
    tri = tube.triangles
    pts = np.concatenate([tri, tri.mean(axis=1, keepdims=True)], axis=1)  # (F, 4, 3)
    ijk = np.floor((pts - origin) / h).astype(np.int64)
    assert np.all(ijk >= 0) and np.all(ijk < dims)
    flat = (ijk[..., 0] * dims[1] + ijk[..., 1]) * dims[2] + ijk[..., 2]
    for f in range(0, len(tri), 7):
        for c in flat[f]:
            row = faces[start[c]:start[c + 1]]
            assert f in row
            assert np.all(np.diff(row) > 0)


def test_coarse_grid_limits_still_exact(monkeypatch, tube):
    """A grid forced coarse by its limits answers the same."""
    monkeypatch.setattr(M, "MAX_GRID_CELLS", 64)
    grid = M.build_grid(tube.triangles)
    assert np.prod(grid[2]) <= 64
    rng = np.random.default_rng(1)
    p0, p1 = random_segments(rng, tube, 100)
    np.testing.assert_array_equal(M.segments_hit(p0, p1, tube.triangles, *grid, 0.0),
                                  M.segments_hit_reference(p0, p1, tube.triangles))
    pts = rng.uniform(-4, 10, (30, 3))
    np.testing.assert_allclose(M.nearest_faces(pts, tube.triangles, *grid)[2],
                               M.nearest_faces_reference(pts, tube.triangles)[2], atol=1e-12)


def test_triangle_soup_of_large_triangles():
    """Large random triangles over a grid of small cells: each spans many cells, so a cell's
    candidates include triangles crossed far beyond it, and the walk must keep going until the
    best crossing is behind it."""
    rng = np.random.default_rng(5)
    tri = rng.uniform(0.0, 10.0, (60, 3, 3))
    tri.setflags(write=False)
    grid = M.build_grid(tri, cell=1.0)
    assert tuple(grid[2]) == (10, 10, 10) and len(grid[4]) > 20 * len(tri)
    p0 = rng.uniform(-1.0, 11.0, (400, 3))
    p1 = rng.uniform(-1.0, 11.0, (400, 3))
    got = M.segments_hit(p0, p1, tri, *grid, 0.0)
    want = M.segments_hit_reference(p0, p1, tri)
    np.testing.assert_array_equal(got, want)
    # most segments cross several triangles: the first is not simply the first found
    t_all = np.array([M._crossings_reference(a, b - a, tri) for a, b in zip(p0, p1)])
    assert np.mean(np.isfinite(t_all).sum(axis=1) >= 2) > 0.5
    pts = rng.uniform(-2.0, 12.0, (60, 3))
    np.testing.assert_allclose(M.nearest_faces(pts, tri, *grid)[2],
                               M.nearest_faces_reference(pts, tri)[2], atol=1e-12)


def test_single_triangle_edges():
    """Hand-made cases on one triangle: through the interior, an edge, a corner, beside it,
    parallel to it and ending short of it."""
    terrain = Terrain(np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]), np.array([[0, 1, 2]]))
    acc = terrain.accel
    assert np.allclose(terrain.normals, [[0, 0, 1]])
    cases = [
        ((0.2, 0.2, 1.0), (0.2, 0.2, -1.0), 0),    # through the interior
        ((0.5, 0.5, 1.0), (0.5, 0.5, -1.0), 0),    # through the hypotenuse
        ((0.0, 0.0, 1.0), (0.0, 0.0, -1.0), 0),    # through a corner
        ((0.6, 0.6, 1.0), (0.6, 0.6, -1.0), -1),   # beside it
        ((0.2, 0.2, 0.5), (0.2, 0.2, 0.1), -1),    # ends above it
        ((0.2, 0.2, 1.0), (0.2, 0.2, 0.0), 0),     # ends on it
        ((-1.0, 0.2, 0.0), (2.0, 0.2, 0.0), -1),   # in its plane
    ]
    for a, b, want in cases:
        a, b = np.array(a), np.array(b)
        assert M.segment_hits(a, b, *acc, 0.0) == want, (a, b)
        assert M.segment_hits_reference(a, b, terrain.triangles) == want, (a, b)
    # ends on it, but the last 1 mm is skipped
    assert M.segment_hits(np.array([0.2, 0.2, 1.0]), np.array([0.2, 0.2, 0.0]), *acc,
                          1e-3) == -1


def test_ten_thousand_booms_on_a_20k_triangle_tube_are_fast():
    """The acceptance figure: 10^4 segments against a 20,000-triangle tube in well under 1 s
    (about 15 ms on the 2-core development machine)."""
    big = lava_tube(resolution=0.25)
    assert 19_000 < len(big.faces) < 21_000
    rng = np.random.default_rng(0)
    grips, _ = sample_anchors(big, 10_000, seed=1)
    shoulders = rng.uniform([0, -1, -1], [20, 1, 1], (10_000, 3))
    M.segments_hit(shoulders[:2], grips[:2], *big.accel, 0.005)  # compiled already; warm
    t = time.perf_counter()
    hits = M.segments_hit(shoulders, grips, *big.accel, 0.005)
    elapsed = time.perf_counter() - t
    assert elapsed < 0.5, elapsed
    # the tube is not convex, but seen from near its axis almost every grip is in sight
    assert np.mean(hits == -1) > 0.95
