"""``reachbot optimise``: the trajectory folder's files, and one-line refusals (exit 2 for bad
input or a bad output place, checked before computing; exit 1 when no timing keeps the
margin)."""

from __future__ import annotations

import json

import pyarrow.parquet as pq
import pytest

from cli_helpers import one_line, reachbot_cli

pytest.importorskip("toppra")


def test_optimise_writes_the_timed_paths(tmp_path):
    out = tmp_path / "traj"
    proc = reachbot_cli("optimise", "-o", out)
    assert proc.returncode == 0, proc.stderr
    assert "checked at 10 times" in proc.stdout
    facts = json.loads((out / "trajectory.json").read_text())
    assert facts["objective"] == "time" and facts["distribution"] == "pinv"
    assert facts["check"]["max_use"] <= 1.0 - facts["margin"] + 1e-3
    table = pq.read_table(out / "trajectory_plan.parquet")
    assert table.column("t").to_pylist()[-1] == pytest.approx(facts["duration_s"])
    assert (out / "trajectory.png").stat().st_size > 0


@pytest.mark.parametrize("args, field", [(["--margin", "2"], "margin"),
                                         (["--max-speed", "nan"], "max_speed"),
                                         (["--fos", "nan"], "fos"),
                                         (["--fos", "-1"], "fos"),
                                         (["--grip-probability", "1"], "grip_probability"),
                                         (["--objective", "mix"], "time_weight"),
                                         (["--objective", "margin"], "duration"),
                                         (["no-such-scenario"], "scenario")])
def test_bad_input_is_one_line_exit_2(tmp_path, args, field):
    out = tmp_path / "traj"
    proc = reachbot_cli("optimise", *args, "-o", out)
    assert proc.returncode == 2, proc.stderr
    assert field in one_line(proc)
    assert not out.exists()


def test_a_file_as_the_output_place_is_refused_before_computing(tmp_path):
    place = tmp_path / "file.txt"
    place.write_text("mine")
    proc = reachbot_cli("optimise", "-o", place)
    assert proc.returncode == 2
    assert "--out" in one_line(proc)
    assert place.read_text() == "mine"


def test_no_timing_within_the_margin_exits_1(tmp_path):
    out = tmp_path / "traj"
    proc = reachbot_cli("optimise", "lava-tube", "--margin", "0.95", "-o", out)
    assert proc.returncode == 1
    assert "waypoint 1" in one_line(proc)
    assert not out.exists()
