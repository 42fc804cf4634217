"""Stance statics: the wrench rank that the checks refuse on, and tension-only force closure."""

from __future__ import annotations

import numpy as np
import pytest

from reachbot.model.kinematics import body_corners
from reachbot.model.statics import (
    tension_closure_margin, tension_closure_margins, tension_directions, wrench_rank,
)

CORNERS = body_corners(0.30, 0.20)


def test_closed_form_closure_equals_the_linear_program():
    """Four booms: the null-vector formula against the margin LP, on random stances (about
    half of them in closure, half not)."""
    rng = np.random.default_rng(3)
    inside = 0
    for _ in range(300):
        # one grip in each quadrant around the body's corners, then bodies moved about
        grips = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]]) * rng.uniform(0.3, 3.0, (4, 2))
        poses = np.column_stack([rng.uniform(-1, 1, (4, 2)), rng.uniform(-0.7, 0.7, 4)])
        fast = tension_closure_margins(poses, CORNERS, grips)
        slow = np.array([tension_closure_margin(p, CORNERS, grips) for p in poses])
        np.testing.assert_allclose(fast, slow, atol=1e-8)
        inside += int(np.sum(slow > 0))
    assert 100 < inside < 1100                  # both kinds of stance well represented


def test_margin_is_the_internal_tension_set():
    """Where it is positive, the margin's tensions ``t`` (``sum t = 1``) balance: ``A t = 0``,
    and a symmetric stance pulls equally on all four booms (margin 1/4)."""
    grips = np.array([[1.0, 2.0], [-1.0, 2.0], [-1.0, -2.0], [1.0, -2.0]])
    assert tension_closure_margins(np.zeros((1, 3)), CORNERS, grips)[0] == pytest.approx(0.25)
    # a body off-centre: the tensions differ, but still balance
    pose = np.array([0.3, -0.2, 0.1])
    m = tension_closure_margins(pose[None], CORNERS, grips)[0]
    assert 0.0 < m < 0.25
    a = tension_directions(pose, CORNERS, grips)
    _, _, vt = np.linalg.svd(a)
    t = vt[-1] / vt[-1].sum()
    np.testing.assert_allclose(a @ t, 0.0, atol=1e-12)
    assert m == pytest.approx(t.min())


def test_anchors_all_ahead_cannot_be_held_by_pulling():
    grips = np.array([[2.0, 2.0], [0.5, 2.0], [0.5, -2.0], [2.0, -2.0]])
    assert tension_closure_margins(np.zeros((1, 3)), CORNERS, grips)[0] == 0.0
    # but they can push and pull: every wrench is within reach
    assert wrench_rank([0.0, 0.0], grips) == 3


def test_wrench_rank():
    rng = np.random.default_rng(5)
    for _ in range(50):
        grips = rng.uniform(-3, 3, (rng.integers(2, 5), 2))
        pose = rng.uniform(-1, 1, 2)
        assert wrench_rank(pose, grips) == 3
        # the rank does not depend on the point the moments are taken about
        assert wrench_rank(pose + rng.uniform(-5, 5, 2), grips) == 3
    one = rng.uniform(-3, 3, 2)
    assert wrench_rank([0.0, 0.0], one[None]) == 2              # a pin gives no moment about it
    assert wrench_rank([0.0, 0.0], np.stack([one, one, one])) == 2
    assert wrench_rank([0.0, 0.0], np.zeros((0, 2))) == 0


def test_more_booms_fall_back_to_the_linear_program():
    grips = np.array([[1.0, 2.0], [-1.0, 2.0], [-1.0, -2.0]])
    corners = CORNERS[:3]
    # three tension members cannot be in closure in the plane (three wrench dimensions)
    assert tension_closure_margins(np.zeros((2, 3)), corners, grips).tolist() == [0.0, 0.0]
