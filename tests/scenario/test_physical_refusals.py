"""What the physics forbids is refused when a scenario is read, one line naming the field:
the body through a wall or the terrain anywhere along its path (in the plane and in 3D), an
anchor inside the body, two booms on one point. The planar body check is tested against an
independent oracle (the body rectangle densely swept, the wall densely sampled), on random
walls around the path."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from cli_helpers import one_line, reachbot_cli
from reachbot.errors import ScenarioError
from reachbot.scenario.loader import load_data, validate

SHORT = load_data(__import__("pathlib").Path(__file__).parents[1] / "data" / "short.toml")
BODY = (0.30, 0.20)


def _oracle_meets(path_ends, wall, size=BODY, step=0.002, samples=400) -> float:
    """Least clearance (m; <= 0: they meet) between a wall and the body rectangle swept along
    the straight piece-wise path through ``path_ends`` (poses (x, y, phi)), by brute force:
    poses every ``step`` metres (and 1 mrad), points every 1/``samples`` of the wall."""
    pts = np.linspace(wall[0], wall[1], samples)
    best = np.inf
    for a, b in zip(path_ends[:-1], path_ends[1:]):
        a, b = np.asarray(a, float), np.asarray(b, float)
        n = max(2, int(max(np.hypot(*(b[:2] - a[:2])) / step, abs(b[2] - a[2]) / 1e-3)) + 1)
        for t in np.linspace(0.0, 1.0, n):
            x, y, phi = a + t * (b - a)
            d = pts - [x, y]
            c, s = math.cos(phi), math.sin(phi)
            bx, by = np.abs(c * d[:, 0] + s * d[:, 1]), np.abs(-s * d[:, 0] + c * d[:, 1])
            out = np.hypot(np.maximum(bx - size[0] / 2, 0), np.maximum(by - size[1] / 2, 0))
            inside = np.minimum(size[0] / 2 - bx, size[1] / 2 - by)
            best = min(best, float(np.where(out > 0, out, -inside).min()))
    return best


def _with_wall(wall, body=(0.3, 2.1, 0.02)):
    data = copy.deepcopy(SHORT)
    data["waypoint"][0]["body"] = list(body)
    data["world"]["walls"].append([list(map(float, wall[0])), list(map(float, wall[1]))])
    return data


def test_random_walls_are_refused_exactly_where_the_swept_body_meets_them():
    rng = np.random.default_rng(7)
    ends = [SHORT["start"]["body"]] + [w["body"] for w in SHORT["waypoint"] if "body" in w]
    checked = {True: 0, False: 0}
    for _ in range(120):
        centre = rng.uniform([-0.3, 1.7], [0.6, 2.4])
        half = rng.uniform(0.005, 0.25) * np.array([math.cos(a := rng.uniform(0, math.pi)),
                                                     math.sin(a)])
        wall = np.array([centre - half, centre + half])
        clearance = _oracle_meets(ends, wall)
        if abs(clearance) < 3e-3:
            continue                                  # too close to call by sampling
        try:
            validate(_with_wall(wall))
            refused = False
        except ScenarioError as exc:
            assert exc.field in ("start.body", "waypoint[1].body", "waypoint[3].body"), str(exc)
            assert "would meet wall 2" in exc.reason, str(exc)
            refused = True
        assert refused == (clearance < 0), (wall.tolist(), clearance)
        checked[refused] += 1
    assert checked[True] > 20 and checked[False] > 20, checked


@pytest.mark.parametrize("body,where", [
    ((0.3, 3.95, 0.0), "waypoint[1].body"),       # ends beyond the upper wall
    ((0.3, 3.92, 0.0), "waypoint[1].body"),       # ends with the body across it
    ((0.3, -0.5, 0.0), "waypoint[1].body"),       # crosses the lower wall on the way
])
def test_a_body_waypoint_beyond_or_into_a_wall_is_refused(body, where):
    data = copy.deepcopy(SHORT)
    data["waypoint"][0]["body"] = list(body)
    data["robot"] = {"boom_max_length": 50.0}      # so that reach is not what refuses it
    with pytest.raises(ScenarioError) as exc:
        validate(data)
    assert exc.value.field == where and "would meet wall" in exc.value.reason, str(exc.value)


def test_check_refuses_a_waypoint_beyond_a_wall_in_one_line(tmp_path):
    import tomli_w

    data = copy.deepcopy(SHORT)
    data["world"]["walls"][1] = [[-3.0, 3.5], [8.0, 3.5]]
    data["waypoint"][0]["body"] = [0.3, 3.9, 0.0]
    (tmp_path / "s.toml").write_text(tomli_w.dumps(data))
    proc = reachbot_cli("check", tmp_path / "s.toml", timeout=120)
    assert proc.returncode == 2
    line = one_line(proc)
    assert line.startswith("error: scenario waypoint[1].body: the body") and "wall 1" in line


def test_an_anchor_inside_the_body_at_the_start_is_refused():
    data = copy.deepcopy(SHORT)
    data["world"]["anchors"].append([0.1, 2.05])
    data["start"]["grasp"][2] = 5
    with pytest.raises(ScenarioError) as exc:
        validate(data)
    assert exc.value.field == "start.grasp[2]" and "inside the body" in exc.value.reason


@pytest.mark.parametrize("where", ["start", "move"])
def test_two_booms_on_two_anchors_at_one_point_are_refused(where):
    data = copy.deepcopy(SHORT)
    if where == "start":
        data["world"]["anchors"].append([1.5, 0.0])          # anchor 5 = anchor 1's point
        data["start"]["grasp"][2] = 5                        # booms 2 and 3 on that point
        field = "start.grasp"
    else:
        data["world"]["anchors"].append([-1.5, 4.0])         # anchor 5 = anchor 2's point
        data["waypoint"][1] = {"boom": 3, "anchor": 5}       # boom 1 holds anchor 2
        field = "waypoint[2].anchor"
    with pytest.raises(ScenarioError) as exc:
        validate(data)
    assert exc.value.field == field and "same point" in exc.value.reason, str(exc.value)


def _module_with_body(body, start=False):
    data = load_data("module")
    if start:
        data["start"]["body"] = list(body)
        return data
    first = next(i for i, w in enumerate(data["waypoint"]) if "body" in w)
    data["waypoint"][first]["body"] = list(body)
    return data, first + 1


@pytest.mark.parametrize("angle", [0.0, 1.0, 2.5, 4.0])
def test_a_3d_body_through_the_module_wall_is_refused(angle):
    """The module is a cylinder of radius 2.1 m about the x axis: a body target beyond its
    wall, in any direction, is refused wherever its path first meets the wall; one well inside
    is not."""
    r = 2.5
    data, number = _module_with_body([2.5, r * math.cos(angle), r * math.sin(angle)])
    with pytest.raises(ScenarioError) as exc:
        validate(data)
    assert exc.value.field == f"waypoint[{number}].body", str(exc.value)
    assert "through the terrain" in exc.value.reason
    # the box's half-diagonal across its section is 0.14 m: at 2.0 m from the axis it touches
    data, _ = _module_with_body([2.5, 2.0 * math.cos(angle), 2.0 * math.sin(angle)])
    with pytest.raises(ScenarioError):
        validate(data)


def test_a_3d_start_in_the_wall_is_refused():
    with pytest.raises(ScenarioError) as exc:
        validate(_module_with_body([2.0, 0.0, 2.05], start=True))
    assert exc.value.field == "start.body" and "through the terrain" in exc.value.reason
