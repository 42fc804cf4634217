"""The live viewer's state without a browser: seeking, waypoints, the panel, picking a run."""

from __future__ import annotations

import shutil

import pytest
from replay_helpers import DATA, free_port

from reachbot.replay.scene import find_runs, load_scene
from reachbot.replay.viewer import PortBusy, Replay, check_port, panel_markdown


def test_panel_shows_efforts_against_limits(short_run):
    sc = load_scene(short_run)
    text = panel_markdown(sc, 0)
    assert "force N / 5" in text and "torque N m / 2.5" in text
    assert "least factor of safety" in text and "margin" in text
    assert text.count("| closed |") == 4


def test_seek_play_and_pick_a_run(short_run, tmp_path):
    folder = tmp_path / "runs"
    shutil.copytree(short_run, folder / "a")
    shutil.copytree(short_run, folder / "b")
    (folder / "b" / "scenario.toml").write_text(
        (folder / "b" / "scenario.toml").read_text().replace('name = "short"', 'name = "other"'))
    meta = (folder / "b" / "metrics.json").read_text().replace('"scenario": "short"',
                                                                '"scenario": "other"')
    (folder / "b" / "metrics.json").write_text(meta)
    runs = [(p.name, p) for p in find_runs(folder)]
    assert [r[0] for r in runs] == ["a", "b"]
    replay = Replay(load_scene(folder / "a"), port=free_port(), runs=runs, current="a").start()
    try:
        wp = replay.scene.waypoints[1]
        replay.g_wp.value = "2: boom 3 to anchor 4"  # jump to waypoint 2
        assert replay.scene.t[replay.frame] == pytest.approx(wp["start"], abs=0.03)
        assert replay.g_time.value == pytest.approx(replay.scene.t[replay.frame])
        replay.seek(10.0)
        assert abs(replay.scene.t[replay.frame] - 10.0) < 0.03
        with pytest.raises(PortBusy):
            check_port(replay.port)
        assert replay.switch("b") and replay.scene.name == "other" and replay.frame == 0
    finally:
        replay.stop()


def test_planned_scenario_view():
    replay = Replay(load_scene(DATA / "short.toml"), port=free_port()).start()
    try:
        assert replay.scene.kind == "plan"
        replay.seek(2)
        assert replay.frame == 2 and "stance 2" in replay.g_panel.content
    finally:
        replay.stop()
