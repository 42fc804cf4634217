"""The one comparison of two logs (:func:`reachbot.mujoco.validate.differences`), both dimensions."""

from __future__ import annotations

import numpy as np
import pytest

from reachbot.mujoco.validate import differences


def _planar_log(rng, n_rows, n_booms):
    d = {"t": np.arange(n_rows) * 1e-3, "waypoint": np.zeros(n_rows), "stage": np.zeros(n_rows)}
    for key in ("body_x", "body_y", "body_phi"):
        d[key] = rng.uniform(-3, 3, n_rows)
    for i in range(n_booms):
        for key in ("tip{}_x", "tip{}_y", "force_cmd{}", "torque_cmd{}"):
            d[key.format(i)] = rng.uniform(-2, 2, n_rows)
    return d


def test_planar_attitude_difference_is_the_wrapped_heading_difference():
    rng = np.random.default_rng(7)
    a, b = _planar_log(rng, 200, 3), _planar_log(rng, 200, 3)
    rows = np.arange(200)
    d = differences(a, b, rows, rows, 3, 2)
    dphi = a["body_phi"] - b["body_phi"]
    np.testing.assert_allclose(d["body_attitude"], np.abs(np.angle(np.exp(1j * dphi))),
                               atol=1e-12)
    np.testing.assert_allclose(d["body_position"], np.hypot(a["body_x"] - b["body_x"],
                                                            a["body_y"] - b["body_y"]), rtol=1e-14)
    torque = np.max([np.abs(a[f"torque_cmd{i}"] - b[f"torque_cmd{i}"]) for i in range(3)], axis=0)
    np.testing.assert_array_equal(d["torque_cmd"], torque)


def test_spatial_attitude_difference_is_the_rotation_angle():
    """A 3D log against itself turned by known angles about random axes."""
    rng = np.random.default_rng(8)
    n = 100
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1)[:, None]
    angle = rng.uniform(0, np.pi, n)
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1)[:, None]
    dq = np.column_stack([np.cos(angle / 2), np.sin(angle / 2)[:, None] * axis])
    w1, v1 = q[:, 0], q[:, 1:]
    w2, v2 = dq[:, 0], dq[:, 1:]
    q2 = np.column_stack([w1 * w2 - np.sum(v1 * v2, axis=1),
                          w1[:, None] * v2 + w2[:, None] * v1 + np.cross(v1, v2)])
    base = {"t": np.arange(n) * 1.0, "waypoint": np.zeros(n), "stage": np.zeros(n),
            "body_x": np.zeros(n), "body_y": np.zeros(n), "body_z": np.zeros(n),
            "tip0_x": np.zeros(n), "tip0_y": np.zeros(n), "tip0_z": np.zeros(n),
            "force_cmd0": np.zeros(n), "torque_az_cmd0": np.zeros(n),
            "torque_el_cmd0": np.zeros(n)}
    a = {**base, **{f"body_q{c}": q[:, k] for k, c in enumerate("wxyz")}}
    b = {**base, **{f"body_q{c}": -q2[:, k] for k, c in enumerate("wxyz")}}   # -q: same attitude
    rows = np.arange(n)
    d = differences(a, b, rows, rows, 1, 3)
    np.testing.assert_allclose(d["body_attitude"], angle, atol=1e-9)
    assert d["body_position"] == pytest.approx(np.zeros(n))
