"""The scene description: read from the run folder only; old, planned and broken folders."""

from __future__ import annotations

import json
import math
import os

import numpy as np
import pyarrow.parquet as pq
import pytest

from reachbot.errors import InputError
from reachbot.replay import style
from reachbot.replay.scene import load_scene

from replay_helpers import DATA, reachbot


def test_run_folder_scene(short_run):
    sc = load_scene(short_run)
    table = pq.read_table(short_run / "trajectory.parquet", columns=["t", "body_x", "tip3_x",
                                                                      "attached3"])
    assert sc.kind == "run" and sc.name == "short" and sc.status == "done"
    assert sc.n_frames == table.num_rows
    np.testing.assert_array_equal(sc.body[:, 0], table.column("body_x").to_numpy())
    np.testing.assert_array_equal(sc.tips[:, 3, 0], table.column("tip3_x").to_numpy())
    assert sc.attached.dtype == bool and not sc.attached[:, 3].all()  # boom 3 lets go and moves
    assert sc.body_size == (0.3, 0.2) and sc.force_limit == 5.0 and sc.torque_limit == 2.5
    assert [w["kind"] for w in sc.waypoints] == ["body", "end_effector", "body"]
    assert sc.nominal.shape == (3, 7)  # the start and the two body targets
    np.testing.assert_allclose(sc.nominal[1, :3], [0.3, 2.1, 0.0])
    np.testing.assert_allclose(sc.nominal[1, 3:], [np.cos(0.01), 0, 0, np.sin(0.01)])
    # boom bases are the body corners
    assert np.allclose(np.ptp(sc.base_points(0), axis=0), [0.3, 0.2, 0.0], atol=1e-9)


def test_decimation_keeps_waypoint_starts(short_run):
    sc = load_scene(short_run)
    small = sc.decimate(10)
    assert small.n_frames <= sc.duration * 10 + 5
    assert small.t[0] == sc.t[0] and small.t[-1] == sc.t[-1]
    for w in sc.waypoints:
        assert w["start"] in set(small.t.tolist())


def test_older_run_without_safety_columns(short_copy):
    """A run written before the load, grip and safety columns existed still opens."""
    path = short_copy / "trajectory.parquet"
    table = pq.read_table(path)
    keep = [c for c in table.column_names
            if not c.startswith(("tension", "fos", "grip_margin", "attached", "lateral"))]
    pq.write_table(table.select(keep), path)
    sc = load_scene(short_copy)
    assert np.isnan(sc.tension).all() and sc.attached.all()
    assert style.load_color(float(sc.tension[0, 0]), 5.0) == style.UNLOADED
    assert not sc.fos_logged and np.isnan(sc.least_fos()).all()  # not made up


def test_run_scenario_read_through_the_schema(short_copy):
    """A run folder's scenario.toml is read by the package's schema, with its defaults, and
    tolerantly: a header comment and keys of an older version do not stop it."""
    from reachbot.scenario.loader import load_scenario

    p = short_copy / "scenario.toml"
    text = p.read_text()
    p.write_text("# written by an older reachbot\nretired_key = 1\n" + text.replace(
        "[robot]", "[robot]\nold_robot_option = true", 1))
    sc = load_scene(short_copy)
    schema = load_scenario(DATA / "short.toml")
    assert sc.body_size == tuple(schema.robot.body_size)
    assert sc.force_limit == schema.robot.prismatic_force_limit
    np.testing.assert_array_equal(sc.shoulders[:, :2], schema.robot.shoulders())
    # a scenario the user gives (a plan) is not read tolerantly: the unknown key is named
    plan = short_copy / "plan.toml"
    plan.write_text("retired_key = 1\n" + text)
    with pytest.raises(InputError, match="retired_key"):
        load_scene(plan)


@pytest.mark.parametrize("where", ["file", "folder", "builtin"])
def test_planned_scenario(where, tmp_path):
    if where == "file":
        src = DATA / "short.toml"
    elif where == "folder":
        src = tmp_path / "plan"
        src.mkdir()
        (src / "scenario.toml").write_text((DATA / "short.toml").read_text())
    else:
        src = "hallway"
    sc = load_scene(src)
    assert sc.kind == "plan" and sc.status == "planned"
    assert sc.n_frames == len(sc.waypoints) + 1
    anchors = sc.anchors
    for k in range(sc.n_frames):  # every stance: the tips on anchors, grips closed
        d = np.min(np.linalg.norm(sc.tips[k][:, None, :] - anchors[None], axis=2), axis=1)
        assert np.all(d < 1e-12) and sc.attached[k].all()


def test_colours():
    assert style.load_color(5.0, 5.0) == style.TENSION
    assert style.load_color(-9.0, 5.0) == style.COMPRESSION
    assert style.load_color(0.0, 5.0) == style.UNLOADED
    assert style.fos_color(math.inf) == style.fos_color(10.0) != style.fos_color(0.5)


# --- broken run folders: one line, exit 2 ---------------------------------------------------

def _breaks(folder, how):
    if how == "missing parquet":
        (folder / "trajectory.parquet").unlink()
    elif how == "truncated parquet":
        p = folder / "trajectory.parquet"
        data = p.read_bytes()
        p.write_bytes(data[: len(data) // 2])
    elif how == "empty parquet":
        (folder / "trajectory.parquet").write_bytes(b"")
    elif how == "metrics of another run":
        m = json.loads((folder / "metrics.json").read_text())
        m["sim_time"] = m["sim_time"] + 30.0  # the same scenario, another (longer) run
        (folder / "metrics.json").write_text(json.dumps(m))
    elif how == "metrics of another scenario":
        m = json.loads((folder / "metrics.json").read_text())
        m["scenario"] = "hallway"
        (folder / "metrics.json").write_text(json.dumps(m))
    elif how == "broken metrics":
        (folder / "metrics.json").write_text("{")
    elif how == "broken scenario":
        (folder / "scenario.toml").write_text("name = [")
    elif how in _SPECIAL:
        name, kind = _SPECIAL[how]
        (folder / name).unlink()
        if kind == "fifo":
            os.mkfifo(folder / name)
        else:
            (folder / name).symlink_to("/dev/zero")
    elif how in _METRICS_TEXT:
        text = (folder / "metrics.json").read_text()
        old, new = _METRICS_TEXT[how]
        assert old in text
        (folder / "metrics.json").write_text(text.replace(old, new, 1))
    elif how in _METRICS_VALUE:
        m = json.loads((folder / "metrics.json").read_text())
        m.update(_METRICS_VALUE[how])
        (folder / "metrics.json").write_text(json.dumps(m))
    elif how in _SCENARIO_TEXT:
        text = (folder / "scenario.toml").read_text()
        old, new = _SCENARIO_TEXT[how]
        assert old in text
        (folder / "scenario.toml").write_text(text.replace(old, new, 1))
    elif how in _COLUMNS:
        import pyarrow as pa

        name, value = _COLUMNS[how]
        table = pq.read_table(folder / "trajectory.parquet")
        column = pa.array([value] * table.num_rows)
        table = table.set_column(table.schema.get_field_index(name), name, column)
        pq.write_table(table, folder / "trajectory.parquet")


# hand-edited and hostile run folders, by class: special files, JSON past the bounds or of the
# wrong types, scenarios past the bounds, columns of the wrong kind
_SPECIAL = {"trajectory a FIFO": ("trajectory.parquet", "fifo"),
            "metrics a FIFO": ("metrics.json", "fifo"),
            "scenario a FIFO": ("scenario.toml", "fifo"),
            "metrics a device": ("metrics.json", "device"),
            "trajectory a device": ("trajectory.parquet", "device")}
_METRICS_TEXT = {"5000-digit integer in metrics": ('"seed": 0', '"seed": ' + "9" * 5000),
                 "100,000-deep arrays in metrics": ('"seed": 0', '"seed": ' + "[" * 100_000
                                                    + "]" * 100_000),
                 "30-deep arrays in metrics": ('"seed": 0', '"seed": ' + "[" * 30 + "]" * 30),
                 "NaN in metrics": ('"sim_time": ', '"sim_time": NaN, "x": '),
                 "infinity in metrics": ('"sim_time": ', '"sim_time": -Infinity, "x": '),
                 "integer past 64 bits in metrics": ('"seed": 0', '"seed": ' + "9" * 30)}
_METRICS_VALUE = {"status a list": {"status": [1, 2]}, "seed as text": {"seed": "0"},
                  "waypoints as text": {"waypoints": "abc"}, "scenario a table": {
                      "scenario": {"a": 1}}, "sim_time as text": {"sim_time": "57"},
                  "seed a boolean": {"seed": True}}
_SCENARIO_TEXT = {"3000-deep arrays in scenario": ('name = "short"', 'name = "short"\nx = '
                                                   + "[" * 3000 + "]" * 3000),
                  "grasp as strings": ("grasp = [", 'grasp = ["a", "b", "c", "d"]\nunused = ['),
                  "a limit as a string": ("prismatic_force_limit = 5.0",
                                          'prismatic_force_limit = "5.0"'),
                  "NaN in scenario": ("body_mass = 30.0", "body_mass = nan"),
                  "infinity in scenario": ("body_mass = 30.0", "body_mass = -inf"),
                  "5000-digit integer in scenario": ("seed = 0", "seed = " + "9" * 5000),
                  "grasp naming anchor 999": ("grasp = [", "grasp = [999, 1, 2, 3]\nunused = ["),
                  "a waypoint naming boom 9": ("boom = ", "boom = 9\nunused = ")}
_COLUMNS = {"pose column of text": ("body_x", "a"), "safety column of text": ("fos0", "x"),
            "unknown stage": ("stage", "flying"), "NaN pose": ("body_y", float("nan")),
            "infinite time": ("t", float("inf"))}

BROKEN = ["missing parquet", "truncated parquet", "empty parquet", "metrics of another run",
          "metrics of another scenario", "broken metrics", "broken scenario", *_SPECIAL,
          *_METRICS_TEXT, *_METRICS_VALUE, *_SCENARIO_TEXT, *_COLUMNS]


@pytest.mark.parametrize("how", BROKEN)
def test_broken_folder_is_refused(short_copy, how):
    """Every broken folder is one line naming the file, read in bounded time and memory."""
    _breaks(short_copy, how)
    with pytest.raises(InputError) as err:
        load_scene(short_copy)
    assert err.value.field in ("trajectory.parquet", "metrics.json", "scenario.toml"), err.value
    assert "\n" not in str(err.value) and len(str(err.value)) < 600, str(err.value)


@pytest.mark.parametrize("how", ["missing parquet", "truncated parquet", "metrics of another run",
                                 "trajectory a FIFO", "5000-digit integer in metrics",
                                 "100,000-deep arrays in metrics", "grasp as strings",
                                 "NaN in metrics", "pose column of text"])
@pytest.mark.parametrize("command", ["export-html", "animate", "view"])
def test_broken_folder_cli(short_copy, tmp_path, how, command):
    _breaks(short_copy, how)
    args = {"export-html": ["-o", tmp_path / "r.html"], "animate": ["-o", tmp_path / "r.mp4"],
            "view": ["--no-browser"]}[command]
    proc = reachbot(command, short_copy, *args, timeout=60)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:"), proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "r.html").exists() and not (tmp_path / "r.mp4").exists()


def test_not_a_run_folder(tmp_path):
    proc = reachbot("export-html", tmp_path, "-o", tmp_path / "r.html")
    assert proc.returncode == 2 and "not a run folder" in proc.stderr
    proc = reachbot("view", tmp_path / "nowhere", "--no-browser")
    assert proc.returncode == 2 and "does not exist" in proc.stderr


def test_mujoco_run_and_failed_run(tmp_path):
    """A run of the MuJoCo plant opens like ours; so does a run that timed out."""
    out = tmp_path / "mj"
    proc = reachbot("run", DATA / "short.toml", "--plant", "mujoco", "--out", out,
                    "--no-figures", "--quiet", "--max-time", "10")
    assert proc.returncode == 1, proc.stderr  # timed out, folder written
    sc = load_scene(out)
    assert sc.kind == "run" and sc.status == "timeout" and "waypoint 2" in sc.message
    assert sc.t[-1] == pytest.approx(10.0) and np.isfinite(sc.tension).all()
    proc = reachbot("export-html", out, "-o", tmp_path / "mj.html")
    assert proc.returncode == 0, proc.stderr
