"""The end-of-run summary reads whole in an 80-column terminal."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

DATA = Path(__file__).parents[1] / "data"


def test_summary_fits_80_columns(tmp_path):
    env = dict(os.environ, COLUMNS="80", LINES="50")
    # a frozen run prints every line the summary has (the held-body lines too)
    proc = subprocess.run([sys.executable, "-m", "reachbot.cli", "run", str(DATA / "short.toml"),
                           "--out", str(tmp_path / "run"), "--no-figures",
                           "--end-effector-stage", "frozen"],
                          capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert len(lines) > 8
    assert max(len(line) for line in lines) <= 80
    assert "…" not in proc.stdout                          # no header or cell cut short
    for header in ("stage", "target / move", "took", "dev"):
        assert header in proc.stdout
    assert any(line.startswith("held body (frozen):") for line in lines)
    # the factor-of-safety line warns exactly when the least factor is below 1
    least = json.loads((tmp_path / "run" / "metrics.json").read_text())["safety"]["least_fos"]
    assert any(line.startswith("  BELOW 1: boom") for line in lines) == (least < 1.0)
    # one sentence per line: no line continues a number or unit from the one before
    assert not any(line[:1].isdigit() for line in lines if not line.startswith(" "))


def test_3d_summary_says_the_safety_lines_of_the_plane(tmp_path):
    """A 3D run whose factor of safety falls below 1 says so in its summary as a planar run
    does: the least factor of safety (boom, time, failure mode) and the least grip margin, from
    its ``metrics.json`` ``safety``."""
    import tomli_w

    from reachbot.scenario.loader import load_data

    data = load_data("module")
    data["waypoint"] = data["waypoint"][:2]
    data["sim"] = {"max_time": 120.0}
    path = tmp_path / "module2.toml"
    path.write_text(tomli_w.dumps(data))
    env = dict(os.environ, COLUMNS="80", LINES="50")
    proc = subprocess.run([sys.executable, "-m", "reachbot.cli", "run", str(path),
                           "--out", str(tmp_path / "run"), "--no-figures"],
                          capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr
    sf = json.loads((tmp_path / "run" / "metrics.json").read_text())["safety"]
    lines = proc.stdout.splitlines()
    assert sf["least_fos"] < 1.0 and sf["least_grip_margin"] is not None   # a limit crossed
    assert (f"distribution {sf['distribution']['method']}: least factor of safety "
            f"{sf['least_fos']:.2f} (boom {sf['least_fos_boom']}, t = "
            f"{sf['least_fos_time']:.1f} s)") in lines
    assert f"  set by {sf['least_fos_mode']}" in lines
    assert (f"  BELOW 1: boom {sf['least_fos_boom']} would fail at t = "
            f"{sf['least_fos_time']:.1f} s in waypoint {sf['least_fos_waypoint']}") in lines
    assert (f"  {100 * sf['fos_below_one']:.1f}% of logged rows below 1, the first at t = "
            f"{sf['first_below_one_time']:.1f} s") in lines
    assert any(line.startswith('  remedy: set controller.distribution = "qp"') for line in lines)
    assert any(line.startswith(f"least grip margin {sf['least_grip_margin']:.1f} N")
               for line in lines)
    assert max(len(line) for line in lines) <= 80


def _run(*args, timeout=600):
    env = dict(os.environ, COLUMNS="80", LINES="50")
    return subprocess.run([sys.executable, "-m", "reachbot.cli", "run", *map(str, args)],
                          capture_output=True, text=True, env=env, timeout=timeout)


def test_default_hallway_says_its_failing_boom_and_strict_exits_1(tmp_path):
    """The default hallway's least factor of safety is below 1: its summary names the boom, the
    time, the waypoint and the failure mode, suggests the remedy, and ``--strict`` exits 1 with
    one line, after writing the whole run folder."""
    folder = tmp_path / "hallway"
    proc = _run("--out", folder, "--no-figures", "--strict")
    assert proc.returncode == 1, proc.stderr
    m = json.loads((folder / "metrics.json").read_text())
    sf = m["safety"]
    assert m["status"] == "done" and sf["least_fos"] < 1.0 and not sf["safe"]
    assert {"trajectory.parquet", "scenario.toml", ".reachbot.json"} <= {
        p.name for p in folder.iterdir()}
    lines = proc.stdout.splitlines()
    below = [line for line in lines if line.startswith("  BELOW 1:")]
    assert below == [f"  BELOW 1: boom {sf['least_fos_boom']} would fail at t = "
                     f"{sf['least_fos_time']:.1f} s in waypoint {sf['least_fos_waypoint']}"]
    assert f"  set by {sf['least_fos_mode']}" in lines
    assert any(line.startswith("  remedy: set controller.distribution") for line in lines)
    # the waypoint named is the one being tracked at that time
    w = m["waypoints"][sf["least_fos_waypoint"] - 1]
    assert w["start_time"] <= sf["least_fos_time"] <= w["reach_time"]
    (err,) = [line for line in proc.stderr.splitlines() if line.strip()]
    assert err.startswith("run unsafe (strict): least factor of safety")
    assert f"boom {sf['least_fos_boom']}, t = {sf['least_fos_time']:.1f} s" in err
    assert max(len(line) for line in lines) <= 80


def test_strict_exits_0_on_a_safe_run_and_sim_strict_as_the_option(tmp_path):
    """``qp`` keeps the short traversal at ``controller.fos``: ``--strict`` exits 0 and the
    summary has no warning; the same traversal with ``pinv`` and ``sim.strict = true`` in its
    file exits 1 without the option, and without either exits 0."""
    import tomllib

    import tomli_w

    data = tomllib.loads((DATA / "short.toml").read_text())
    data["controller"] = {"distribution": "qp"}
    safe = tmp_path / "safe.toml"
    safe.write_text(tomli_w.dumps(data))
    proc = _run(safe, "--out", tmp_path / "safe", "--no-figures", "--strict")
    assert proc.returncode == 0, proc.stderr
    sf = json.loads((tmp_path / "safe" / "metrics.json").read_text())["safety"]
    assert sf["safe"] and sf["least_fos"] >= 1.0 and sf["remedy"] is None
    assert "BELOW 1" not in proc.stdout and "remedy" not in proc.stdout
    assert "SLIP" not in proc.stdout
    data["controller"] = {"distribution": "pinv"}
    data["sim"] = {"strict": True}
    strict = tmp_path / "strict.toml"
    strict.write_text(tomli_w.dumps(data))
    proc = _run(strict, "--out", tmp_path / "strict", "--no-figures", "--quiet")
    assert proc.returncode == 1 and "run unsafe (strict)" in proc.stderr
    assert (tmp_path / "strict" / "metrics.json").is_file()
    # the resolved scenario keeps the setting
    assert tomllib.loads((tmp_path / "strict" / "scenario.toml").read_text())["sim"]["strict"]
    proc = _run(DATA / "short.toml", "--out", tmp_path / "lenient", "--no-figures", "--quiet")
    assert proc.returncode == 0, proc.stderr


def test_summary_names_anchors_and_joints_in_words(tmp_path):
    """The waypoint table names the anchor of a move ("boom 3 -> anchor 4"); the clipping line
    names the joint clipped most in words, from ``metrics.json``."""
    from reachbot.analysis.metrics import JOINT_WORDS

    proc = _run(DATA / "short.toml", "--out", tmp_path / "run", "--no-figures")
    assert proc.returncode == 0, proc.stderr
    m = json.loads((tmp_path / "run" / "metrics.json").read_text())
    for w in m["waypoints"]:
        if w["kind"] != "body":
            assert f"boom {w['boom']} -> anchor {w['anchor']}" in proc.stdout
    clipped = m["clipped_fraction"]
    worst = max(clipped, key=clipped.get)
    assert clipped[worst] > 0.0
    name = worst.rstrip("0123456789")
    assert (f"most clipped: boom {worst[len(name):]} {JOINT_WORDS[name]} "
            f"({100 * clipped[worst]:.1f}% of steps)") in proc.stdout.splitlines()
    assert worst not in proc.stdout


def test_clipping_words():
    from reachbot.cli import _clipped

    assert _clipped({"force0": 0.0, "torque0": 0.0}) == "no effort clipped"
    assert _clipped({"force0": 0.01, "torque12": 0.028}) == \
        "most clipped: boom 12 revolute torque (2.8% of steps)"
    assert _clipped({"torque_az1": 0.0, "torque_el3": 0.5, "force2": 0.1}) == \
        "most clipped: boom 3 elevation torque (50.0% of steps)"


def test_a_slipping_grip_is_said_with_its_boom_time_and_waypoint(tmp_path):
    import tomllib

    import tomli_w

    data = tomllib.loads((DATA / "short.toml").read_text())
    data["robot"] = {"gripper": {"mu": 0.2, "adhesion": 0.5}}
    path = tmp_path / "weak.toml"
    path.write_text(tomli_w.dumps(data))
    proc = _run(path, "--out", tmp_path / "run", "--no-figures", "--strict")
    assert proc.returncode == 1
    sf = json.loads((tmp_path / "run" / "metrics.json").read_text())["safety"]
    assert (f"  SLIP: the grip of boom {sf['first_slip_boom']} left its cone at t = "
            f"{sf['first_slip_time']:.1f} s in waypoint {sf['first_slip_waypoint']}"
            ) in proc.stdout.splitlines()
    remedy = proc.stdout[proc.stdout.index("  remedy: "):proc.stdout.index("wrote ")]
    assert "every grip inside its cone" in " ".join(remedy.split())
    assert f"the grip of boom {sf['first_slip_boom']} slipped" in proc.stderr
