"""Anchor strength keys of ``[world]`` and generated anchors (issue 9 item 1)."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import tomli_w

import reachbot
from reachbot.errors import ScenarioError
from reachbot.scenario.loader import loads, validate
from reachbot.scenario.schema import GenerateConfig, StrengthConfig, WorldConfig, generate_anchors


@pytest.fixture(scope="module")
def base():
    return reachbot.load_scenario().model_dump(mode="python", exclude_none=True)


def _with_world(base, **world):
    d = copy.deepcopy(base)
    d["world"].update(world)
    return d


def test_default_has_no_strength_and_dumps_as_before(base):
    sc = reachbot.load_scenario()
    assert sc.world.anchor_strength is None
    for kw in ({"exclude_none": True}, {}):      # run ids hash model_dump(mode="json")
        assert set(sc.model_dump(mode="json", **kw)["world"]) == {"walls", "anchors"}
        assert set(sc.model_dump(**kw)["world"]) == {"walls", "anchors"}


def test_per_anchor_rows_and_default_table(base):
    n = len(base["world"]["anchors"])
    rows = [[40.0 + i, 3.0, 20.0, 5.0] for i in range(n)]
    assert validate(_with_world(base, anchor_strength=rows)).world.anchor_strength == rows
    sc = validate(_with_world(base, strength={"normal": [50.0, 2.0]}))
    assert sc.world.anchor_strength == [[50.0, 2.0, 20.0, 5.0]] * n
    assert sc.world.strength is None                 # resolved into the rows
    again = validate(sc.model_dump(mode="python", exclude_none=True))
    assert again == sc


@pytest.mark.parametrize("world, field, words", [
    ({"anchor_strength": [[40.0, 3.0, 20.0, 5.0]] * 4}, "world.anchor_strength", "rows for"),
    ({"anchor_strength": "n"}, "world.anchor_strength", ""),
    ({"strength": {"normal": [40.0, 0.0]}}, "world.strength.normal[1]", "greater than 0"),
    ({"strength": {"normal": [-1.0, 3.0]}}, "world.strength.normal[0]", "greater than 0"),
    ({"strength": {"normal": [40.0]}}, "world.strength.normal", ""),
    ({"strength": {"shear": [40.0, 1.0]}}, "world.strength.shear", "unknown key"),
    ({"generate": {"count": 8}}, "world.generate", "not both"),
])
def test_bad_strength_keys(base, world, field, words):
    d = _with_world(base, **world)
    with pytest.raises(ScenarioError) as exc:
        validate(d)
    assert exc.value.field == field
    assert words in str(exc.value) and "\n" not in str(exc.value)


def test_table_and_rows_not_both(base):
    rows = [[1.0, 1.0, 1.0, 1.0]] * len(base["world"]["anchors"])
    with pytest.raises(ScenarioError) as exc:
        validate(_with_world(base, strength={}, anchor_strength=rows))
    assert exc.value.field == "world.anchor_strength" and "not both" in str(exc.value)


def test_row_value_must_be_positive(base):
    n = len(base["world"]["anchors"])
    rows = [[40.0, 3.0, 20.0, 5.0]] * (n - 1) + [[40.0, 3.0, 0.0, 5.0]]
    with pytest.raises(ScenarioError) as exc:
        validate(_with_world(base, anchor_strength=rows))
    assert exc.value.field == f"world.anchor_strength[{n - 1}][2]"


WALLS = [[[-1.0, 0.0], [1.0, 0.0]], [[-1.0, 2.0], [1.0, 2.0]], [[5.0, 5.0], [5.0, 5.0]]]


def test_generated_anchors_on_the_walls_and_reproducible():
    w = WorldConfig.model_validate({"walls": WALLS, "generate": {"count": 400, "seed": 5,
                                                                 "walls": [0, 1, 2]}})
    a = np.array(w.anchors)
    assert a.shape == (400, 2) and w.generate is None
    assert set(np.unique(a[:, 1])) <= {0.0, 2.0}               # on walls 0 and 1 only
    assert np.all(np.abs(a[:, 0]) <= 1.0)
    # uniform along the (equal) walls: about half on each, x spread evenly
    assert abs(np.mean(a[:, 1] == 0.0) - 0.5) < 0.1
    assert abs(np.mean(a[:, 0])) < 0.12
    rows = np.array(w.anchor_strength)
    assert abs(rows[:, 0].mean() - 40.0) < 0.6 and abs(rows[:, 0].std() - 3.0) < 0.5
    assert abs(rows[:, 2].mean() - 20.0) < 1.0 and np.all(rows[:, 2] <= rows[:, 0])
    assert np.all(rows[:, 1] == 3.0) and np.all(rows[:, 3] == 5.0) and np.all(rows > 0)
    w2 = WorldConfig.model_validate({"walls": WALLS, "generate": {"count": 400, "seed": 5,
                                                                  "walls": [0, 1, 2]}})
    assert w2 == w
    # independent: numpy's generator with the same seed, drawn in the documented order
    rng = np.random.default_rng(5)
    s = rng.uniform(0.0, 4.0, 400)
    np.testing.assert_array_equal(np.where(s < 2.0, s - 1.0, s - 3.0), a[:, 0])
    np.testing.assert_array_equal(np.where(s < 2.0, 0.0, 2.0), a[:, 1])


@pytest.mark.parametrize("gen, words", [({"count": 8, "walls": [3]}, "does not exist"),
                                        ({"count": 8, "walls": [2]}, "non-zero length"),
                                        ({"count": 2}, "greater than or equal to 4"),
                                        ({"count": 8, "seed": -1}, "greater than or equal")])
def test_bad_generate(base, gen, words):
    d = copy.deepcopy(base)
    d["world"] = {"walls": WALLS, "generate": gen}
    with pytest.raises(ScenarioError) as exc:
        validate(d)
    assert exc.value.field.startswith("world.generate") and words in str(exc.value)


def test_missing_anchors_named(base):
    d = copy.deepcopy(base)
    d["world"] = {"walls": WALLS}
    with pytest.raises(ScenarioError) as exc:
        validate(d)
    assert exc.value.field == "world" and "world.anchors is missing" in str(exc.value)


def test_generated_scenario_resolves_and_reruns_identically(base):
    """A world of generated anchors, loaded from TOML, dumps (as a run writes scenario.toml)
    with its anchors listed, and that file loads to the same scenario."""
    gen = GenerateConfig(count=40, seed=11)
    walls = [[[-2.0, 0.0], [2.0, 0.0]], [[-2.0, 4.0], [2.0, 4.0]]]
    anchors, _ = generate_anchors(walls, gen, StrengthConfig())
    a = np.array(anchors)
    corners = {0: (1, 1), 1: (-1, 1), 2: (-1, -1), 3: (1, -1)}   # boom i's quadrant
    grasp = []
    for i in range(4):
        sx, sy = corners[i]
        cand = [k for k in range(len(a)) if np.sign(a[k, 0]) == sx and
                (a[k, 1] > 2.0) == (sy > 0)]
        grasp.append(min(cand, key=lambda k: abs(a[k, 0])))
    d = copy.deepcopy(base)
    d["world"] = {"walls": walls, "generate": {"count": 40, "seed": 11}}
    d["start"] = {"body": [0.0, 2.0, 0.0], "grasp": grasp}
    d["waypoint"] = [{"body": [0.05, 2.0, 0.0]}]
    d.pop("failure", None)
    sc = loads(tomli_w.dumps(d))
    assert sc.world.anchors == anchors and len(sc.world.anchor_strength) == 40
    resolved = sc.model_dump(mode="json", exclude_none=True)
    assert "generate" not in resolved["world"]
    assert loads(tomli_w.dumps(resolved)) == sc
