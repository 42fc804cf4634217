"""Issue 11 item 1 at the command line: a planar robot with 3 to 16 booms runs, is checked, and
is refused with one line and exit 2 by the parts that model only the four corner booms."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from cli_helpers import invoke
from cli_helpers import one_line_error as one_line

DATA = Path(__file__).parents[1] / "data"
THREE = DATA / "three_booms.toml"
SIX = DATA / "six_booms.toml"


@pytest.fixture(scope="module")
def app():
    from reachbot.cli import app

    return app



def test_check_n_booms(app):
    res = invoke(app, "check", SIX)
    assert res.exit_code == 0, res.stderr
    assert "six-booms: valid (3 waypoints, 6 booms)" in res.stdout
    assert "tension-only force closure" in res.stdout


def test_run_three_booms_folder(app, tmp_path):
    out = tmp_path / "run"
    res = invoke(app, "run", THREE, "--out", out, "--quiet", "--no-figures")
    assert res.exit_code == 0, res.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "done" and all(w["reached"] for w in m["waypoints"])
    assert "booms = [" in (out / "scenario.toml").read_text() or \
        "[[robot.booms]]" in (out / "scenario.toml").read_text()
    # a replay of the folder refuses the robot it cannot draw
    line = one_line(res := invoke(app, "animate", out, "--output", tmp_path / "a.mp4"))
    assert res.exit_code == 2 and "four corner booms" in line, line


def _scenario(tmp_path, text) -> Path:
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


BASE = THREE.read_text()


@pytest.mark.parametrize("text, field", [
    (BASE.replace('booms = [{shoulder = [0.15, 0.0]}, ', 'booms = ['), "robot.booms"),
    (BASE.replace("grasp = [3, 2, 0]", "grasp = [3, 2, 0, 1]"), "start.grasp"),
    (BASE + "[failure]\nboom = 3\nwaypoint = 1\n", "failure.boom"),
    (BASE.replace("boom = 0\nanchor = 4", "boom = 5\nanchor = 4"), "waypoint[2].boom"),
])
def test_bad_counts_exit_2(app, tmp_path, text, field):
    res = invoke(app, "check", _scenario(tmp_path, text))
    assert res.exit_code == 2
    assert f"scenario {field}:" in one_line(res)


@pytest.mark.parametrize("args", [
    ("run", THREE, "--animate", "mp4", "--quiet"),
    ("plan", THREE, "--goal", "3,2"),
    ("animate", THREE, "--output", "never.mp4"),
])
def test_four_corner_only_commands_refuse(app, tmp_path, args):
    res = invoke(app, *args)
    line = one_line(res)
    assert res.exit_code == 2, res.stderr
    assert "four corner booms" in line, line
    assert not (Path.cwd() / "runs" / "three-booms").exists()


def test_grasp_failure_boom_checked_against_the_count(app, tmp_path):
    res = invoke(app, "study", "grasp-failure", THREE, "--boom", "3", "--out", tmp_path / "s")
    assert res.exit_code == 2
    assert "--boom: must be 0 to 2" in one_line(res)


def test_api_refuses_without_crashing():
    import reachbot
    from reachbot.errors import InputError, ScenarioError

    sc = reachbot.load_scenario(THREE)
    from reachbot.planning.stance_model import PlanarStanceModel

    with pytest.raises(ScenarioError, match="the planner"):
        PlanarStanceModel(sc)
    res = reachbot.simulate(sc, **{"sim.max_time": 1.0})
    with pytest.raises(InputError, match="animation.mp4"):
        res.save("/nonexistent-place/never-written", animate="mp4")
