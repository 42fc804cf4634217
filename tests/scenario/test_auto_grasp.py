"""``start.grasp = "auto"`` in the plane (:mod:`reachbot.scenario.grasp`; the 3D rule is tested
in test_spatial_scenario): the greedy nearest-free-anchor rule against a brute force written
here from the geometry, the round trip, the refusal, and generated anchors from the CLI."""

from __future__ import annotations

import math

import numpy as np
import pytest
from cli_helpers import reachbot_cli

from reachbot.errors import ScenarioError
from reachbot.scenario.loader import load_data, validate


def _segments_cross(p, q, a, b) -> bool:
    """Whether the closed segments pq and ab meet (orientation tests, with collinear overlap)."""
    def orient(u, v, w):
        return (v[0] - u[0]) * (w[1] - u[1]) - (v[1] - u[1]) * (w[0] - u[0])

    def on(u, v, w):
        return min(u[0], v[0]) - 1e-12 <= w[0] <= max(u[0], v[0]) + 1e-12 and \
            min(u[1], v[1]) - 1e-12 <= w[1] <= max(u[1], v[1]) + 1e-12

    d1, d2, d3, d4 = orient(a, b, p), orient(a, b, q), orient(p, q, a), orient(p, q, b)
    if ((d1 > 0) != (d2 > 0)) and ((d3 > 0) != (d4 > 0)) and d1 * d2 != 0 and d3 * d4 != 0:
        return True
    return any(abs(d) < 1e-12 and on(*s) for d, s in
               ((d1, (a, b, p)), (d2, (a, b, q)), (d3, (p, q, a)), (d4, (p, q, b))))


def _reaches(sc, i, k) -> tuple[bool, float]:
    """Boom i reaches anchor k from the start pose, by the rule's statement, and the distance."""
    r = sc.robot
    x, y, phi = sc.start.body
    c, s = math.cos(phi), math.sin(phi)
    sx, sy = r.shoulders()[i]
    sh = (x + c * sx - s * sy, y + s * sx + c * sy)
    a = tuple(sc.world.anchors[k])
    d = math.dist(sh, a)

    def inside(p):
        bx = c * (p[0] - x) + s * (p[1] - y)
        by = -s * (p[0] - x) + c * (p[1] - y)
        return abs(bx) < 0.5 * r.body_size[0] and abs(by) < 0.5 * r.body_size[1]

    step = (sh[0] + 1e-3 * (a[0] - sh[0]) / d, sh[1] + 1e-3 * (a[1] - sh[1]) / d)
    end = (a[0] - 0.05 * (a[0] - sh[0]) / d, a[1] - 0.05 * (a[1] - sh[1]) / d)
    ok = (r.boom_min_length <= d <= r.boom_max_length and not inside(a) and not inside(step)
          and not any(_segments_cross(sh, end, tuple(w[0]), tuple(w[1]))
                      for w in sc.world.walls or []))
    return ok, d


def hallway(**start):
    """The hallway world with another start and one waypoint that holds the start pose."""
    data = load_data("hallway")
    data["start"].update(start)
    data["waypoint"] = [{"body": list(data["start"]["body"])}]
    return data


@pytest.mark.parametrize("body", [[0.0, 2.0, 0.0], [3.0, 1.8, 0.3], [5.5, 2.2, -0.4]])
def test_auto_grasp_takes_for_each_boom_the_nearest_free_anchor_it_reaches(body):
    sc = validate(hallway(body=body, grasp="auto"))
    grasp = list(sc.start.grasp)
    assert len(set(grasp)) == len(grasp) == sc.n_booms
    for i, k in enumerate(grasp):
        ok, d = _reaches(sc, i, k)
        assert ok, (i, k)
        for j in range(len(sc.world.anchors)):
            if j in grasp[:i + 1]:
                continue
            other, dj = _reaches(sc, i, j)
            assert not (other and dj < d - 1e-12), (i, j, dj, d)
    again = validate(sc.model_dump(mode="python", exclude_none=True))
    assert list(again.start.grasp) == grasp


def test_auto_grasp_says_why_a_boom_reaches_no_anchor():
    data = hallway(body=[0.0, 2.0, 0.0], grasp="auto")
    data["robot"] = {**data.get("robot", {}), "boom_max_length": 0.5}
    with pytest.raises(ScenarioError) as exc:
        validate(data)
    assert exc.value.field == "start.grasp"
    assert '"auto": boom 0 reaches no free anchor' in exc.value.reason
    assert "outside the boom's length range [0.05, 0.5] m" in exc.value.reason


def test_generated_anchors_with_auto_grasp_check_from_the_command_line(tmp_path):
    import tomli_w

    data = hallway(body=[1.0, 2.0, 0.0], grasp="auto")
    data["world"].pop("anchors")
    data["world"]["generate"] = {"count": 40, "seed": 5}
    data["waypoint"] = [{"body": [1.2, 2.0, 0.0]}]
    path = tmp_path / "auto.toml"
    path.write_text(tomli_w.dumps(data))
    proc = reachbot_cli("check", path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    sc = validate(data)
    assert all(isinstance(k, int) for k in sc.start.grasp)
    assert np.all(np.asarray(sc.world.anchors).shape == (40, 2))
