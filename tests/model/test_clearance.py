"""Segment-to-segment distances and the boom section's envelope, against brute-force sampling."""

import math

import numpy as np
import pytest

from reachbot.model.clearance import closest_booms, segment_distance
from reachbot.model.structure import BoomSection


def _sampled(p0, p1, q0, q1, n=801):
    """Least distance over ``n`` evenly spaced points on each segment, and how far above the true
    least distance it can lie (each closest point is within half a spacing of a grid point)."""
    s = np.linspace(0.0, 1.0, n)
    P = p0 + s[:, None] * (p1 - p0)
    Q = q0 + s[:, None] * (q1 - q0)
    slack = 0.5 * (np.linalg.norm(p1 - p0) + np.linalg.norm(q1 - q0)) / (n - 1)
    return float(np.min(np.linalg.norm(P[:, None] - Q[None], axis=-1))), slack


def _random_pair(rng, kind):
    p0, p1, q0, q1 = rng.normal(0.0, 1.0, (4, 3))
    if kind == "parallel":
        q1 = q0 + rng.uniform(-2, 2) * (p1 - p0)
    elif kind == "point":
        q1 = q0.copy()
    elif kind == "points":
        p1, q1 = p0.copy(), q0.copy()
    elif kind == "crossing":  # they meet: q passes through a point of p
        x = p0 + rng.uniform(0, 1) * (p1 - p0)
        q1 = x + rng.uniform(0.2, 1.0) * (x - q0)
    elif kind == "collinear":
        q0 = p0 + rng.uniform(-1, 2) * (p1 - p0)
        q1 = p0 + rng.uniform(-1, 2) * (p1 - p0)
    return p0, p1, q0, q1


@pytest.mark.parametrize("kind", ["general", "parallel", "point", "points", "crossing", "collinear"])
def test_segment_distance_equals_the_sampled_minimum(kind):
    rng = np.random.default_rng(hash(kind) % 2**32)
    for _ in range(60):
        p0, p1, q0, q1 = _random_pair(rng, kind)
        d = float(segment_distance(p0, p1, q0, q1))
        ref, slack = _sampled(p0, p1, q0, q1)
        assert d <= ref + 1e-12                      # no more than a distance the segments reach
        assert d >= ref - slack - 1e-12              # and no less than the least one
        if kind == "crossing":
            assert d < 1e-9


def test_segment_distance_symmetric_batched_and_frame_invariant():
    rng = np.random.default_rng(3)
    P0, P1, Q0, Q1 = rng.normal(0.0, 1.0, (4, 50, 3))
    d = segment_distance(P0, P1, Q0, Q1)
    assert d.shape == (50,)
    np.testing.assert_allclose(d, segment_distance(Q0, Q1, P0, P1), atol=1e-12)
    np.testing.assert_allclose(d, segment_distance(P1, P0, Q1, Q0), atol=1e-12)
    R = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    t = rng.normal(0.0, 5.0, 3)
    moved = [v @ R.T + t for v in (P0, P1, Q0, Q1)]
    np.testing.assert_allclose(segment_distance(*moved), d, atol=1e-12)
    for k in range(0, 50, 7):
        assert d[k] == pytest.approx(float(segment_distance(P0[k], P1[k], Q0[k], Q1[k])), abs=0)


def test_closest_booms_finds_the_closest_pair():
    rng = np.random.default_rng(8)
    starts, ends = rng.normal(0.0, 1.0, (2, 5, 4, 3))
    d, i, j = closest_booms(starts, ends)
    for k in range(5):
        ref = min((float(segment_distance(starts[k, a], ends[k, a], starts[k, b], ends[k, b])), a, b)
                  for a in range(4) for b in range(a + 1, 4))
        assert (d[k], i[k], j[k]) == pytest.approx(ref)
    d1, i1, j1 = closest_booms(starts, ends, pairs=[(0, 3)])
    np.testing.assert_allclose(d1, segment_distance(starts[:, 0], ends[:, 0], starts[:, 3], ends[:, 3]))
    assert np.all(closest_booms(starts[:, :1], ends[:, :1])[0] == np.inf)


@pytest.mark.parametrize("section", [BoomSection.tape_measure(), BoomSection.trac(),
                                     BoomSection(radius=0.03, thickness=0.6e-3),
                                     BoomSection(radius=0.01, thickness=0.5e-3, angle=1.9 * math.pi)])
def test_envelope_radius_holds_every_point_of_the_section(section):
    # points filling each part of the section: none farther from the centroid than the envelope,
    # and some within 0.1 % of it
    xc, yc = section.centroid
    far = 0.0
    for part in section.parts():
        if part[0] == "rect":
            x0, x1, y0, y1 = part[1:]
            x, y = np.meshgrid(np.linspace(x0, x1, 60), np.linspace(y0, y1, 60))
        else:
            cx, cy, r_in, r_out, phi0, phi1 = part[1:]
            rho, phi = np.meshgrid(np.linspace(r_in, r_out, 9), np.linspace(phi0, phi1, 20001))
            x, y = cx + rho * np.cos(phi), cy + rho * np.sin(phi)
        far = max(far, float(np.max(np.hypot(x - xc, y - yc))))
    assert far <= section.envelope_radius * (1 + 1e-12)
    assert far >= section.envelope_radius * (1 - 1e-3)
