"""Scenario loading: the built-in default, user files in the documented shape, and every kind of
bad input rejected with the field named."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

import reachbot
from reachbot.errors import ScenarioError
from reachbot.scenario.loader import builtin_names, loads

DATA = Path(__file__).parents[1] / "data"
EXAMPLE = (DATA / "issue_example.toml").read_text()


def test_default_needs_no_file_and_has_fourteen_waypoints():
    sc = reachbot.load_scenario()
    assert sc.name == "hallway"
    assert len(sc.waypoint) == 14
    kinds = [w.kind for w in sc.waypoint]
    assert "body" in kinds and "end_effector" in kinds
    walls = sc.world.walls
    gap = abs(walls[1][0][1] - walls[0][0][1])
    assert gap < 2 * sc.robot.boom_max_length          # closer than two booms
    assert "hallway" in builtin_names()


def test_paper_defaults():
    r = reachbot.load_scenario().robot
    assert (r.body_mass, r.body_size, r.end_effector_mass) == (30.0, [0.30, 0.20], 1.0)
    assert (r.boom_max_length, r.prismatic_force_limit, r.revolute_torque_limit) == (5.0, 5.0, 2.5)
    assert r.inertia == pytest.approx(30.0 * (0.3**2 + 0.2**2) / 12)
    pl = reachbot.load_scenario().planner
    assert (pl.position_tolerance, pl.speed_tolerance) == (0.005, 0.002)


def test_issue_example_shape_is_accepted():
    sc = loads(EXAMPLE)
    assert sc.name == "my-hallway"
    assert sc.waypoint[0].kind == "end_effector" and sc.waypoint[1].body == [1.0, 2.0, 0.0]


def test_only_world_start_and_waypoints_are_required():
    text = """
[world]
walls = [[[-3.0, 0.0], [20.0, 0.0]], [[-3.0, 4.0], [20.0, 4.0]]]
anchors = [[-1.5, 0.0], [1.5, 0.0], [-1.5, 4.0], [1.5, 4.0], [4.0, 0.0]]
[start]
body = [0.0, 2.0, 0.0]
grasp = [3, 2, 0, 1]
[[waypoint]]
body = [0.3, 2.0, 0.0]
"""
    sc = loads(text)
    assert sc.sim.dt == 0.001 and sc.controller.clip is True


def edit(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


BAD = [
    # (description, edited text, field, reason pattern)
    ("syntax", lambda t: t + "\n[robot\n", "", r"TOML syntax error"),
    ("unknown key", lambda t: edit(t, "body_mass = 30.0", "body_mass = 30.0\nbody_colour = 1.0"),
     "robot.body_colour", "unknown key"),
    ("unknown table", lambda t: t + "\n[gripper]\nmu = 0.5\n", "gripper", "unknown key"),
    ("wrong type", lambda t: edit(t, "body_mass = 30.0", 'body_mass = "heavy"'),
     "robot.body_mass", "valid number"),
    ("bool for float", lambda t: edit(t, "dt = 0.001", "dt = true"), "sim.dt", "valid number"),
    ("nan", lambda t: edit(t, "body_mass = 30.0", "body_mass = nan"), "robot.body_mass", "finite"),
    ("inf in list", lambda t: edit(t, "body = [1.0, 2.0, 0.0]", "body = [inf, 2.0, 0.0]"),
     "waypoint[2].body[0]", "finite"),
    ("negative mass", lambda t: edit(t, "body_mass = 30.0", "body_mass = -30.0"),
     "robot.body_mass", "greater than 0"),
    ("zero size", lambda t: edit(t, "body_size = [0.30, 0.20]", "body_size = [0.0, 0.20]"),
     "robot.body_size[0]", "greater than 0"),
    ("zero ee mass", lambda t: edit(t, "end_effector_mass = 1.0", "end_effector_mass = 0.0"),
     "robot.end_effector_mass", "greater than 0"),
    ("negative gain", lambda t: edit(t, "body_kp = [1.0, 1.0, 1.0]", "body_kp = [1.0, -1.0, 1.0]"),
     "controller.body_kp[1]", "greater than 0"),
    ("short pose", lambda t: edit(t, "body = [1.0, 2.0, 0.0]", "body = [1.0, 2.0]"),
     "waypoint[2].body", r"must be a pose \[x, y, phi\] \(m, m, rad\): 3 numbers, not 2"),
    ("pose not a list", lambda t: edit(t, "body = [1.0, 2.0, 0.0]", "body = 1.0"),
     "waypoint[2].body", r"must be a pose \[x, y, phi\] .*got float 1.0"),
    ("short point", lambda t: edit(t, "[4.0, 0.0]]", "[4.0]]"), "world.anchors[4]",
     r"must be a point \[x, y\] \(m\): 2 numbers, not 1"),
    ("grasp a word", lambda t: edit(t, "grasp = [3, 2, 0, 1]", 'grasp = "nearest"'),
     "start.grasp", r'a list of anchor numbers, one per boom in boom order, or "auto" \(got str'),
    ("grasp of two", lambda t: edit(t, "grasp = [3, 2, 0, 1]", "grasp = [3, 2]"),
     "start.grasp", r"one anchor per boom \(3 to 16 booms\), not 2"),
    # a heading past one turn either way: degrees by mistake
    ("heading in degrees", lambda t: edit(t, "body = [1.0, 2.0, 0.0]", "body = [1.0, 2.0, 30.0]"),
     "waypoint[2].body", r"heading phi = 30 is beyond 2 pi.*radians.*0\.5236 rad"),
    ("start heading in degrees", lambda t: edit(t, "body = [0.0, 2.0, 0.0]",
                                                "body = [0.0, 2.0, -90.0]"),
     "start.body", r"beyond 2 pi.*radians"),
    # a misspelt key: named with the key it was meant to be, never as that key missing
    ("misspelt key", lambda t: edit(t, "body_mass = 30.0", "body_mas = 30.0"),
     "robot.body_mas", r"unknown key; did you mean body_mass\?"),
    ("misspelt required key", lambda t: edit(t, "grasp = [3, 2, 0, 1]", "grasp_ = [3, 2, 0, 1]"),
     "start.grasp_", r"unknown key; did you mean grasp\?"),
    ("misspelt table", lambda t: edit(t, "[robot]", "[robots]"), "robots",
     r"unknown key; did you mean robot\?"),
    ("misspelt array of tables", lambda t: t.replace("[[waypoint]]", "[[waypoints]]"),
     "waypoints", r"unknown key; did you mean waypoint\?"),
    ("misspelt key in a waypoint", lambda t: edit(t, "boom = 3\nanchor = 4", "boom = 3\nanchr = 4"),
     "waypoint[1].anchr", r"did you mean anchor\?"),
    ("unknown key far from any", lambda t: edit(t, "body_mass = 30.0", "body_mass = 30.0\nzzz = 1"),
     "robot.zzz", r"unknown key \(the keys here: body_mass, body_size"),
    ("waypoint of both kinds", lambda t: edit(t, "boom = 3\nanchor = 4", "boom = 3\nanchor = 4\nbody = [0.0, 2.0, 0.0]"),
     "waypoint[1]", "either body"),
    ("waypoint without anchor", lambda t: edit(t, "boom = 3\nanchor = 4", "boom = 3"),
     "waypoint[1]", "either body"),
    ("grasp anchor out of range", lambda t: edit(t, "grasp = [3, 2, 0, 1]", "grasp = [3, 2, 0, 9]"),
     "start.grasp[3]", "out of range"),
    ("waypoint anchor out of range", lambda t: edit(t, "anchor = 4", "anchor = 5"),
     "waypoint[1].anchor", "out of range"),
    ("boom out of range", lambda t: edit(t, "boom = 3", "boom = 4"), "waypoint[1].boom", "out of range"),
    ("two booms on one anchor at start", lambda t: edit(t, "grasp = [3, 2, 0, 1]", "grasp = [3, 2, 0, 0]"),
     "start.grasp", "both hold anchor 0"),
    ("move onto a held anchor", lambda t: edit(t, "anchor = 4", "anchor = 2"),
     "waypoint[1].anchor", "boom 1 holds it"),
    ("start out of reach", lambda t: edit(t, "boom_max_length = 5.0", "boom_max_length = 2.0"),
     "start.body", r"boom \d would need .* more than robot.boom_max_length"),
    ("new anchor out of reach", lambda t: edit(t, "[4.0, 0.0]]", "[5.3, 0.0]]"),
     "waypoint[1].anchor", r"boom 3 would need 5\.\d+ m to reach anchor 4"),
    ("body waypoint out of reach", lambda t: edit(t, "body = [1.0, 2.0, 0.0]", "body = [-4.5, 2.0, 0.0]"),
     "waypoint[2].body", r"boom \d would need .* on the way to this waypoint"),
    ("body cannot be held by pulling, when required",
     lambda t: _require_closure(edit(t, "body = [1.0, 2.0, 0.0]", "body = [3.2, 2.0, 0.0]")),
     "waypoint[2].body", "cannot hold the body by pulling alone"),
    ("start cannot be held by pulling, when required",
     lambda t: _require_closure(edit(t, "body = [0.0, 2.0, 0.0]", "body = [1.8, 2.0, 0.0]")),
     "start.body", "cannot hold the body by pulling alone"),
]


def _require_closure(text: str) -> str:
    return edit(text, "[planner]\n", "[planner]\nrequire_tension_closure = true\n")


@pytest.mark.parametrize("old,new,where", [
    ("body = [1.0, 2.0, 0.0]", "body = [3.2, 2.0, 0.0]", 2),
    ("body = [0.0, 2.0, 0.0]", "body = [1.8, 2.0, 0.0]", 0),
])
def test_stance_without_tension_closure_is_valid_and_reported(old, new, where):
    """The paper's H^dagger pushes as well as pulls: a stance outside tension-only force closure
    still holds the body, so it is reported, not refused (unless the scenario asks)."""
    from reachbot.planning.feasibility import stance_quality

    q = stance_quality(loads(edit(EXAMPLE, old, new)))
    assert not q["held_everywhere"] and q["poses_without"] > 0
    assert where in [e["waypoint"] for e in q["lost"]]
    assert stance_quality(loads(EXAMPLE))["held_everywhere"]


@pytest.mark.parametrize("name,mutate,field,reason", BAD, ids=[b[0] for b in BAD])
def test_bad_scenarios_name_field_and_reason(name, mutate, field, reason):
    with pytest.raises(ScenarioError) as info:
        loads(mutate(EXAMPLE))
    exc = info.value
    assert exc.field == field
    assert re.search(reason, exc.reason), exc.reason
    assert "\n" not in str(exc)


def test_missing_file_is_a_scenario_error(tmp_path):
    with pytest.raises(ScenarioError, match="cannot read scenario file"):
        reachbot.load_scenario(tmp_path / "nope.toml")


def test_overrides_are_validated():
    sc = reachbot.load_scenario(**{"sim.noise_std": 0.05, "sim.seed": 7})
    assert (sc.sim.noise_std, sc.sim.seed) == (0.05, 7)
    with pytest.raises(ScenarioError) as info:
        sc.with_overrides(**{"sim.dt": -1.0})
    assert info.value.field == "sim.dt"


def test_resolved_scenario_round_trips():
    import tomli_w

    sc = reachbot.load_scenario()
    again = loads(tomli_w.dumps(sc.model_dump(mode="json", exclude_none=True)))
    assert again == sc
