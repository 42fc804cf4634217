"""The command line as a user meets it: exit codes, one-line errors, complete run folders."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

DATA = Path(__file__).parents[1] / "data"


def reachbot(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "reachbot.cli", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd, timeout=300)


def test_run_writes_every_file(tmp_path):
    out = tmp_path / "run"
    proc = reachbot("run", DATA / "short.toml", "--out", out)
    assert proc.returncode == 0, proc.stderr
    names = {p.name for p in out.iterdir()}
    assert {"trajectory.parquet", "metrics.json", "scenario.toml"} <= names
    assert {"overview.png", "body_error.png", "ee_error.png"} <= names
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "done"
    assert all(w["reached"] for w in metrics["waypoints"])
    assert metrics["versions"]["reachbot"]
    assert "waypoints reached 3/3" in proc.stdout

    import pyarrow.parquet as pq

    table = pq.read_table(out / "trajectory.parquet")
    required = ["t", "stage", "waypoint", "body_x", "body_y", "body_phi", "body_vx", "body_vy",
                "body_omega", "ref_x", "ref_y", "ref_phi"]
    required += [f"{c}{i}" for i in range(4) for c in ("b", "theta", "force", "torque", "attached")]
    required += [f"tip{i}_{a}" for i in range(4) for a in "xy"]
    assert set(required) <= set(table.column_names)
    assert set(table.column("stage").to_pylist()) == {"body", "end_effector"}


def test_resolved_scenario_reruns_identically(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    assert reachbot("run", DATA / "short.toml", "--out", a, "--no-figures", "--noise-std", "0.05",
                    "--seed", "3").returncode == 0
    # the copy of the resolved scenario is itself a valid scenario that gives the same run
    assert reachbot("run", a / "scenario.toml", "--out", b, "--no-figures").returncode == 0
    for name in ("trajectory.parquet", "metrics.json"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name


@pytest.mark.parametrize("content,field", [
    ("[world\n", "TOML syntax error"),
    ((DATA / "short.toml").read_text().replace("[start]", "[start]\ncolour = 1"), "start.colour"),
    ((DATA / "short.toml").read_text().replace("[3.0, 0.0]]", "[9.0, 0.0]]"), "waypoint[2].anchor"),
    ((DATA / "short.toml").read_text().replace("body = [0.3, 2.1, 0.02]", "body = [nan, 2.1, 0.02]"),
     "waypoint[1].body[0]"),
])
def test_bad_scenario_one_line_exit_2_nothing_written(tmp_path, content, field):
    path = tmp_path / "bad.toml"
    path.write_text(content)
    out = tmp_path / "run"
    proc = reachbot("run", path, "--out", out)
    assert proc.returncode == 2
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, proc.stderr
    assert field in lines[0]
    assert "Traceback" not in proc.stderr + proc.stdout
    assert not out.exists()
    assert list(tmp_path.iterdir()) == [path]


def test_bad_override_is_exit_2(tmp_path):
    proc = reachbot("run", DATA / "short.toml", "--out", tmp_path / "r", "--dt", "-0.1")
    assert proc.returncode == 2 and "sim.dt" in proc.stderr
    assert not (tmp_path / "r").exists()


def test_timeout_says_which_waypoint_and_when(tmp_path):
    out = tmp_path / "run"
    proc = reachbot("run", DATA / "short.toml", "--out", out, "--max-time", "3", "--no-figures")
    assert proc.returncode == 1
    assert "did not reach waypoint 1" in proc.stderr and "t = 3.000 s" in proc.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "timeout" and not metrics["waypoints"][0]["reached"]


def test_divergence_is_reported(tmp_path):
    # Unclipped, a true mass a millionth of the modelled one puts the loop's damping pole far
    # outside RK4's stability region at 1 kHz (K_D dt / mass_scale = 4000).
    text = (DATA / "short.toml").read_text().replace("[world]", "[controller]\nclip = false\n[world]")
    text += "[sim]\nmass_scale = 1e-6\nmax_time = 20.0\n"
    path = tmp_path / "unstable.toml"
    path.write_text(text)
    proc = reachbot("run", path, "--out", tmp_path / "run", "--no-figures")
    assert proc.returncode == 1
    assert "diverged at t = 0.0" in proc.stderr, proc.stderr


def test_check_and_scenarios_commands():
    proc = reachbot("check")
    assert proc.returncode == 0 and "hallway: valid (14 waypoints)" in proc.stdout
    assert "hallway" in reachbot("scenarios").stdout


def test_a_grasp_failure_run_reports_the_grip_and_the_safety(tmp_path):
    sc = tmp_path / "fail.toml"
    sc.write_text((DATA / "short.toml").read_text()
                  + '\n[controller]\ndistribution = "qp"\npretension = 1.0\n'
                    "[failure]\nboom = 0\nwaypoint = 1\ndelay = 2.0\n")
    out = tmp_path / "run"
    proc = reachbot("run", sc, "--out", out, "--no-figures")
    assert proc.returncode == 0, proc.stderr
    assert "distribution qp: least factor of safety" in proc.stdout
    assert "grip of boom 0 let go (forced) at t = 2.0 s, re-gripped at t =" in proc.stdout
    m = json.loads((out / "metrics.json").read_text())
    g = m["safety"]["grips"]
    assert g["failure"] == {"boom": 0, "waypoint": 1, "delay": 2.0} and g["release_time"] == 2.0
    assert m["safety"]["distribution"]["method"] == "qp"
    import pyarrow.parquet as pq

    table = pq.read_table(out / "trajectory.parquet")
    assert {"fos", "released", "dist_status", "fos0", "grip_margin3", "lateral2"} <= set(table.column_names)


@pytest.mark.parametrize("extra, field", [
    ("[failure]\nboom = 1\nwaypoint = 2\n", "failure.waypoint"),
    ('[controller]\ndistribution = "pretension"\npretension = 6.0\n', "controller.pretension"),
    ("[robot.gripper]\nmu = -0.5\n", "robot.gripper.mu"),
])
def test_bad_failure_and_distribution_tables_exit_2(tmp_path, extra, field):
    sc = tmp_path / "bad.toml"
    sc.write_text((DATA / "short.toml").read_text() + "\n" + extra)
    out = tmp_path / "run"
    proc = reachbot("run", sc, "--out", out)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0], proc.stderr
    assert not out.exists()


def test_version_option_prints_the_package_version():
    import reachbot as package

    proc = reachbot("--version")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == f"reachbot {package.__version__}"


def test_check_counts_one_waypoint_in_the_singular(tmp_path):
    from reachbot.console import counted

    sc = tmp_path / "one.toml"
    text = (DATA / "short.toml").read_text()
    sc.write_text(text[:text.index("[[waypoint]]")] + "[[waypoint]]\nbody = [0.3, 2.1, 0.0]\n")
    proc = reachbot("check", sc)
    assert proc.returncode == 0, proc.stderr
    assert "short: valid (1 waypoint)" in proc.stdout
    assert (counted(1, "waypoint"), counted(0, "waypoint"), counted(14, "waypoint")) == (
        "1 waypoint", "0 waypoints", "14 waypoints")


def _commands(group, path=()):
    """Every command of a click group as ``(path, command)``, the group's subgroups included."""
    import click

    for name, cmd in group.commands.items():
        yield (*path, name), cmd
        if isinstance(cmd, click.Group):
            yield from _commands(cmd, (*path, name))


def test_help_text_survives_rich_markup():
    """Every help text of every command and option reads as written once rich has rendered it:
    square brackets that rich would take for markup (``[[robot.booms]]``) are escaped."""
    import typer
    from rich.text import Text

    from reachbot.cli import app

    group = typer.main.get_command(app)
    texts = [(("reachbot",), group.help or "")]
    for path, cmd in _commands(group):
        texts.append((path, cmd.help or ""))
        texts += [((*path, p.name), getattr(p, "help", None) or "") for p in cmd.params]
    assert len(texts) > 50
    for where, text in texts:
        assert Text.from_markup(text).plain == text.replace("\\[", "["), where


def test_help_shows_robot_booms_literally():
    import os

    env = dict(os.environ, COLUMNS="200")
    proc = subprocess.run([sys.executable, "-m", "reachbot.cli", "study", "grasp-failure",
                           "--help"], capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0, proc.stderr
    assert "with [[robot.booms]], their order" in proc.stdout


def test_readme_names_only_commands_that_exist():
    """Every ``reachbot COMMAND [SUBCOMMAND]`` the README shows (a code line or an inline code
    span that starts with ``reachbot``) is a command, and a subcommand of a group is one of
    its commands."""
    import re

    import click
    import typer

    from reachbot.cli import app

    group = typer.main.get_command(app)
    readme = (Path(__file__).parents[2] / "README.md").read_text()
    shown = [line.split("#")[0].strip() for block in re.findall(r"```.*?```", readme, re.S)
             for line in block.splitlines()]
    shown += re.findall(r"`([^`\n]+)`", re.sub(r"```.*?```", "", readme, flags=re.S))
    named = {tuple(m.group(1, 2)) for text in shown
             if (m := re.match(r"reachbot ([a-z][a-z0-9-]*)(?: ([a-z][a-z0-9|-]*))?", text))}
    assert len(named) >= 10
    for first, second in sorted(named, key=str):
        cmd = group.commands.get(first)
        assert cmd is not None, f"README: reachbot {first} is not a command"
        if isinstance(cmd, click.Group) and second is not None:
            for sub in second.split("|"):          # "study noise|model-error|..."
                assert sub in cmd.commands, f"README: reachbot {first} {sub} is not a command"
