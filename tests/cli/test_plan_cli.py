"""``reachbot plan`` as a user meets it: a scenario that runs, "no route" with exit 1, bad input
with one line and exit 2, output places checked before planning."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import pytest
from cli_helpers import one_line
from cli_helpers import reachbot_cli as reachbot

DATA = Path(__file__).parents[1] / "data"

# a cave written by hand in the documented format, with a strength model and no waypoints
CAVE = """
name = "someone's cave"
[world]
walls = [[[-3.0, -0.2], [1.0, -0.6]], [[1.0, -0.6], [4.0, 0.3]], [[4.0, 0.3], [9.0, 0.0]],
         [[-3.0, 3.8], [1.0, 4.3]], [[1.0, 4.3], [4.0, 3.9]], [[4.0, 3.9], [9.0, 4.5]]]
anchors = [[-1.5, -0.35], [1.4, -0.48], [3.0, 0.0], [5.5, 0.21], [7.5, 0.09],
           [-1.5, 3.9875], [1.4, 4.2467], [3.2, 4.0067], [5.8, 4.116], [7.6, 4.332]]
[world.strength]
normal = [40.0, 3.0]
transverse = [20.0, 5.0]
[start]
body = [0.0, 1.9, 0.05]
grasp = [6, 5, 0, 1]
"""



@pytest.fixture
def cave(tmp_path):
    path = tmp_path / "cave.toml"
    path.write_text(CAVE)
    return path


def test_plan_writes_a_scenario_that_runs(tmp_path, cave):
    out = tmp_path / "planned.toml"
    proc = reachbot("plan", cave, "--goal", "5,2", "--min-fos", "0", "-o", out, "--figure",
                    tmp_path / "p.png")
    assert proc.returncode == 0, proc.stderr
    assert "end-effector moves" in proc.stdout
    data = tomllib.loads(out.read_text())
    assert data["world"]["anchor_strength"]            # the same world, resolved
    kinds = {"body" if "body" in w else "ee" for w in data["waypoint"]}
    assert kinds == {"body", "ee"}
    assert (tmp_path / "p.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    run = reachbot("run", out, "--out", tmp_path / "run", "--no-figures", "-q")
    assert run.returncode == 0, run.stderr
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["totals"]["waypoints_reached"] == len(data["waypoint"])
    # planning again replaces its own file
    again = reachbot("plan", cave, "--goal", "5,2", "--min-fos", "0", "-o", out, "-q")
    assert again.returncode == 0, again.stderr


def test_plan_and_run_writes_the_plan_into_the_run_folder(tmp_path):
    proc = reachbot("plan", "--run", "--min-fos", "0", "--out", tmp_path / "run", "-o",
                    tmp_path / "h.toml")
    assert proc.returncode == 0, proc.stderr
    names = {p.name for p in (tmp_path / "run").iterdir()}
    assert {"plan.png", "plan.json", "metrics.json", "trajectory.parquet", "safety.png"} <= names
    plan = json.loads((tmp_path / "run" / "plan.json").read_text())
    assert plan["moves"] <= 8 and plan["stances"][0]["stance"] == [6, 5, 0, 1]
    # per leg, the predicted, the planner's closed-loop and the run's figures side by side; the
    # legs cover every waypoint, so their least run FoS is the run's
    legs = plan["legs"]
    assert len(legs) == plan["moves"] + 1
    assert all({"predicted", "checked", "run"} <= set(leg) for leg in legs)
    assert all(leg["checked"]["reached"] and leg["run"]["reached"] for leg in legs)
    least = json.loads((tmp_path / "run" / "metrics.json").read_text())["safety"]["least_fos"]
    assert min(leg["run"]["least_fos"] for leg in legs
               if leg["run"]["least_fos"] is not None) == pytest.approx(least, rel=1e-12)
    assert plan["closed_loop"]["min_fos"] == 0.0
    # the planned run's safety is said as reachbot run says it, and only when it is unsafe
    sf = json.loads((tmp_path / "run" / "metrics.json").read_text())["safety"]
    unsafe = [line for line in proc.stdout.splitlines() if line.startswith("UNSAFE: ")]
    assert len(unsafe) == (not sf["safe"])
    if unsafe:
        assert f"boom {sf['least_fos_boom']}, t = {sf['least_fos_time']:.1f} s" in unsafe[0]
        assert f"  remedy: {sf['remedy']}" in proc.stdout


def test_no_route_is_one_line_exit_1_and_writes_nothing(tmp_path, cave):
    out = tmp_path / "never.toml"
    proc = reachbot("plan", cave, "--goal", "30,2", "-o", out)
    assert proc.returncode == 1
    line = one_line(proc)
    # no anchor within reach of the goal: refused before any search
    assert "no route" in line and "beyond the anchors' reach" in line
    assert not out.exists()


@pytest.mark.parametrize("args,field", [
    (["--goal", "1,x"], "--goal"),
    (["--goal", "1"], "--goal"),
    (["--goal", "nan,2"], "--goal"),
    (["--goal", "5,2", "--objective", "fastest"], "--objective"),
    ([], "--goal"),
])
def test_bad_arguments_are_one_line_exit_2(tmp_path, cave, args, field):
    proc = reachbot("plan", cave, *args, "-o", tmp_path / "x.toml")
    assert proc.returncode == 2
    assert field in one_line(proc)
    assert not (tmp_path / "x.toml").exists()


@pytest.mark.parametrize("text,field", [
    ("name = 'x'\n[world\n", "TOML syntax"),
    (CAVE.replace("grasp = [6, 5, 0, 1]", "grasp = [6, 5, 0, 99]"), "start.grasp"),
    (CAVE.replace("body = [0.0, 1.9, 0.05]", "body = [0.0, nan, 0.05]"), "start.body"),
    (CAVE.replace("[world.strength]", "[world.strength]\nshear = 3"), "world.strength"),
    (CAVE + "\n[failure]\nboom = 1\nwaypoint = 1\n", "failure"),
])
def test_bad_scenarios_are_one_line_exit_2(tmp_path, text, field):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    proc = reachbot("plan", path, "--goal", "5,2", "-o", tmp_path / "x.toml")
    assert proc.returncode == 2
    assert field in one_line(proc)
    assert not (tmp_path / "x.toml").exists()


def test_output_places_are_checked_before_planning(tmp_path, cave):
    mine = tmp_path / "notes.toml"
    mine.write_text("# my own notes\n")
    proc = reachbot("plan", cave, "--goal", "5,2", "-o", mine)
    assert proc.returncode == 2 and "not written by reachbot" in one_line(proc)
    assert mine.read_text() == "# my own notes\n"
    pic = tmp_path / "holiday.png"
    pic.write_bytes(b"\x89PNG\r\n\x1a\nnot ours")
    proc = reachbot("plan", cave, "--goal", "5,2", "-o", tmp_path / "p.toml", "--figure", pic)
    assert proc.returncode == 2 and "--figure" in one_line(proc)
    assert pic.read_bytes() == b"\x89PNG\r\n\x1a\nnot ours"
    assert not (tmp_path / "p.toml").exists()
