"""``metrics.json`` ``pulls`` in 3D (:func:`reachbot.analysis.metrics.pull_metrics`) against the
pulling boom's force rebuilt here from the log: the tip force of a massless boom,
``F = (tau_a / (b cos beta)) e_alpha + (tau_b / b) e_beta + f u`` (the joint efforts are
``J^T F``), from the logged body pose, grip and applied efforts, with only the shoulder frame's
convention taken from the package (as in ``tests/simulation/test_stage_physics3d.py``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import reachbot
from reachbot.model.spatial import shoulder_frame
from reachbot.planning.waypoints import scenario_anchor_normals

DATA = Path(__file__).parents[1] / "data"


def _quat_matrix(q):
    w, x, y, z = q.T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1)],
        axis=1)


def _tip_force(d, sc, i, rows):
    boom = sc.robot.booms[i]
    p = np.stack([d[f"body_{a}"][rows] for a in "xyz"], axis=1)
    R = _quat_matrix(np.stack([d[f"body_q{a}"][rows] for a in "wxyz"], axis=1))
    A = shoulder_frame(boom.direction, boom.up if boom.up is not None else (0.0, 0.0, 1.0))
    s = np.stack([d[f"tip{i}_{a}"][rows] for a in "xyz"], axis=1) - (p + R @ np.asarray(boom.shoulder))
    b = np.linalg.norm(s, axis=1)
    u = s / b[:, None]
    e_a = np.cross(R @ A[:, 2], u)
    cb = np.linalg.norm(e_a, axis=1)
    e_a /= cb[:, None]
    e_b = np.cross(u, e_a)
    ta, tb, f = (d[k][rows] for k in (f"torque_az{i}", f"torque_el{i}", f"force{i}"))
    return (ta / (b * cb))[:, None] * e_a + (tb / b)[:, None] * e_b + f[:, None] * u


def test_spatial_pull_metrics_are_the_logged_force():
    res = reachbot.simulate(DATA / "pull3d.toml")
    (p,) = res.metrics["pulls"]
    d, sc = res.data, res.scenario
    pull = d["stage"] == 2
    after = pull & (d["t"] >= d["t"][pull][0] + 0.2 * 6.0 - 1e-9)
    n = scenario_anchor_normals(sc)[9]
    F = _tip_force(d, sc, 0, after) @ n
    assert p["anchor"] == 9 and p["force_asked"] == 30.0
    assert p["force_achieved_mean"] == pytest.approx(F.mean(), rel=1e-9)
    assert p["force_achieved_least"] == pytest.approx(F.min(), rel=1e-9)
    assert abs(F.mean() - 30.0) <= 0.05 * 30.0
    # the tensions it reports are the log's, and all positive: the claim holds here
    for i in (1, 2, 3):
        assert p["least_tension"][i] == pytest.approx(d[f"tension{i}"][pull].min())
    assert p["all_in_tension"] is True
    assert p["peak_efforts"]["force0"] == pytest.approx(np.abs(d["force0"][pull]).max())
