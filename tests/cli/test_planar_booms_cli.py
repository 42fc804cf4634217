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
    # the replays draw it: three booms on the scenario's shoulders
    res = invoke(app, "export-html", out, "--output", tmp_path / "a.html")
    assert res.exit_code == 0, res.stderr
    assert '"n_booms":3' in (tmp_path / "a.html").read_text()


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


def test_grasp_failure_boom_checked_against_the_count(app, tmp_path):
    res = invoke(app, "study", "grasp-failure", THREE, "--boom", "3", "--out", tmp_path / "s")
    assert res.exit_code == 2
    assert "--boom: must be 0 to 2" in one_line(res)


def test_api_saves_the_video_of_three_booms(tmp_path):
    import reachbot

    sc = reachbot.load_scenario(THREE)
    res = reachbot.simulate(sc, **{"sim.max_time": 1.0})
    out = res.save(tmp_path / "run", figures=False, animate="mp4")  # the replay draws 3 booms
    assert (out / "animation.mp4").stat().st_size > 0
