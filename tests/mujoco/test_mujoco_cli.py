"""The command-line side: export-mjcf and validate as a user meets them."""

from __future__ import annotations

import json

import pytest
from mj_helpers import DATA, reachbot_cli


@pytest.mark.parametrize("command", ["export-mjcf", "validate"])
def test_bad_scenario_is_one_line_and_exit_2(tmp_path, command):
    bad = tmp_path / "bad.toml"
    bad.write_text((DATA / "short.toml").read_text().replace("[start]", "[start]\ncolour = 1"))
    proc = reachbot_cli(command, bad)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "start.colour" in lines[0], proc.stderr
    proc = reachbot_cli(command, tmp_path / "missing.toml")
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1


def test_validate_writes_the_report(tmp_path):
    out = tmp_path / "val"
    proc = reachbot_cli("validate", DATA / "short.toml", "--out", out, "--strict")
    assert proc.returncode == 0, proc.stderr
    assert "EE stage" in proc.stdout and "agree within" in proc.stdout
    names = {p.name for p in out.iterdir()}
    assert {"validation.md", "validation.json", "overlay.png", "analytic", "mujoco"} <= names
    report = json.loads((out / "validation.json").read_text())
    assert report["agree"] and report["end_effector_stage"] == "coupled"
    assert report["max_body_difference"] < 1e-4
    assert {"body", "end_effector", "all"} <= set(report["stages"])
    assert (out / "mujoco" / "trajectory.parquet").exists()
    assert json.loads((out / "mujoco" / "metrics.json").read_text())["plant"] == "mujoco"


def _run_has_plant_option() -> bool:
    proc = reachbot_cli("run", "--help")
    return "--plant" in proc.stdout


def test_run_with_mujoco_plant_writes_the_same_run_folder(tmp_path):
    if not _run_has_plant_option():
        pytest.skip("reachbot run has no --plant option yet")
    a, b = tmp_path / "ours", tmp_path / "mujoco"
    proc = reachbot_cli("run", DATA / "short.toml", "--out", b, "--plant", "mujoco")
    assert proc.returncode == 0, proc.stderr
    assert reachbot_cli("run", DATA / "short.toml", "--out", a, "--no-figures").returncode == 0
    assert {p.name for p in a.iterdir()} <= {p.name for p in b.iterdir()}
    assert (b / "safety.png").stat().st_size > 10_000        # every run folder, either plant
    ours = json.loads((a / "metrics.json").read_text())
    theirs = json.loads((b / "metrics.json").read_text())
    # the same safety verdict, said the same way
    assert set(theirs["safety"]) == set(ours["safety"])
    assert theirs["safety"]["safe"] == ours["safety"]["safe"] is False
    assert "BELOW 1: boom" in proc.stdout and "remedy:" in proc.stdout
    assert theirs["plant"] == "mujoco" and theirs["status"] == "done"
    assert theirs["steps"] == ours["steps"]

    import pyarrow.parquet as pq

    ta, tb = pq.read_table(a / "trajectory.parquet"), pq.read_table(b / "trajectory.parquet")
    assert set(ta.column_names) <= set(tb.column_names)
    dx = abs(ta.column("body_x").to_numpy() - tb.column("body_x").to_numpy())
    assert dx.max() < 1e-7


def _scenario_with(tmp_path, extra, base=DATA / "short.toml"):
    sc = tmp_path / "sc.toml"
    sc.write_text(base.read_text().replace("[[waypoint]]", extra + "[[waypoint]]", 1))
    return sc


def test_run_with_mujoco_plant_simulates_a_grasp_failure(tmp_path):
    """What the MuJoCo plant once refused runs: ``[failure]`` from the command line, with the
    grips in ``metrics.json`` as our plant's."""
    from typer.testing import CliRunner

    from reachbot.cli import app

    sc = _scenario_with(tmp_path, "[failure]\nboom = 0\nwaypoint = 1\ndelay = 0.5\n")
    runs = {}
    for plant in ("analytic", "mujoco"):
        out = tmp_path / plant
        res = CliRunner().invoke(app, ["run", str(sc), "--plant", plant, "--out", str(out),
                                       "--no-figures", "--quiet"])
        assert res.exit_code == 0, res.stderr
        runs[plant] = json.loads((out / "metrics.json").read_text())
    assert runs["mujoco"]["plant"] == "mujoco"
    ga, gb = runs["analytic"]["safety"]["grips"], runs["mujoco"]["safety"]["grips"]
    assert gb["release_cause"] == "forced" and gb == ga


@pytest.mark.parametrize("command", ["export-mjcf", "validate"])
def test_a_three_boom_robot_runs_on_mujoco_from_the_console_script(tmp_path, command):
    out = tmp_path / "out"
    proc = reachbot_cli(command, DATA / "three_booms.toml", "-o", out)
    assert proc.returncode == 0, proc.stderr
    if command == "export-mjcf":
        import mujoco

        m = mujoco.MjModel.from_xml_path(str(out))
        assert m.nu == 6 and m.nv == 9
    else:
        report = json.loads((out / "validation.json").read_text())
        assert report["agree"] and report["compared"]["booms"] == 3
