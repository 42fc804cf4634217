"""``reachbot study grasp-failure`` and its Python API on the short traversal (fast path)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from campaign_helpers import SHORT, invoke, one_line_error, unsafe_count
from cli_helpers import markdown_tables

import reachbot
from reachbot.campaign.grasp_failure import case_label, cases, grasp_failure_study

FAIL = dict(boom=0, waypoint=1, delay=2.0)


@pytest.fixture(scope="module")
def study(tmp_path_factory, client):
    out = tmp_path_factory.mktemp("grasp")
    return grasp_failure_study(SHORT, **FAIL, distributions=("pinv", "qp"), pretensions=(1.0,),
                               out=out, client=client)


def test_cases_and_labels():
    assert cases() == [("pinv", 0.0), ("pretension", 0.0), ("pretension", 2.0), ("qp", 0.0),
                       ("qp", 2.0)]
    assert case_label("qp", 2.0) == "qp 2 N" and case_label("pinv", 0.0) == "pinv"
    with pytest.raises(ValueError, match="lsq"):
        cases(("lsq",))


def test_study_reports_every_case(study):
    s = study.summary()
    assert [c["label"] for c in s["cases"]] == ["pinv", "qp 1 N"]
    assert s["failure"] == {"boom": 0, "waypoint": 1, "delay": 2.0, "detection": 0.05}
    for c in s["cases"]:
        assert c["release_time"] == pytest.approx(2.0)
        assert c["recovered"] and c["completed"] and c["grips_held"]
        assert c["regrasp_time"] > c["release_time"]
        # a distance is never negative, so bound it on both sides: the body leaves the path by
        # millimetres (it does not stay on it, nor run off), and the baseline is another run
        assert 1e-5 < c["peak_deviation"] < 0.02 and 1e-5 < c["baseline_peak_deviation"] < 0.02
        assert c["peak_deviation"] != c["baseline_peak_deviation"]
    qp = s["cases"][1]
    assert qp["least_fos"] >= 2.0 * (1 - 1e-6) and qp["baseline_least_fos"] >= 2.0 * (1 - 1e-6)
    md = study.summary_markdown()
    assert "| pinv |" in md and "| qp 1 N |" in md
    (table,) = markdown_tables(md)              # 13 delimiter cells under 12 headers before
    assert table[0][-1] == "unsafe runs" and [row[0] for row in table[1:]] == ["pinv", "qp 1 N"]
    for row, c in zip(table[1:], s["cases"]):
        assert int(row[-1]) == c["unsafe_runs"] == unsafe_count(
            study.table, [c["failure_run"], c["baseline_run"]])
    assert int(table[2][-1]) == 0               # qp keeps controller.fos, with the failure too
    names = {p.name for p in study.folder.iterdir()}
    assert {"summary.md", "summary.json", "grasp_failure.png", "grasp_failure_summary.png"} <= names
    assert json.loads((study.folder / "summary.json").read_text())["cases"][0]["label"] == "pinv"
    assert study.plot().axes and study.plot("grasp_failure_summary").axes


def test_study_deviation_matches_a_direct_simulation(study):
    """The study's peak path deviation, recomputed from a run of the same case in-process."""
    c = study.summary()["cases"][1]
    res = reachbot.simulate(SHORT, **{"sim.grip_release": True, "controller.distribution": "qp",
                                      "controller.pretension": 1.0, "failure": FAIL})
    d = res.data
    wp = res.run.plan.waypoints[0]
    end = res.metrics["waypoints"][0]["reach_time"]
    rows = (d["t"] >= c["release_time"] - 1e-9) & (d["t"] <= end + 1e-9)
    # the body's distance to the straight segment of the waypoint, by the closest point
    a, b = np.asarray(wp.start[:2], float), np.asarray(wp.end[:2], float)
    p = np.column_stack([d["body_x"][rows], d["body_y"][rows]])
    s = np.clip((p - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)
    dev = np.hypot(*(p - (a + s[:, None] * (b - a))).T)
    assert c["peak_deviation"] == pytest.approx(float(dev.max()), rel=1e-5, abs=1e-8)
    assert c["least_fos"] == pytest.approx(float(np.min(d["fos"][rows])), rel=1e-12)


@pytest.mark.parametrize("args, words", [
    (("--waypoint", 2), "failure.waypoint"),
    (("--distributions", "pinv,lsq"), "lsq"),
    (("--boom", 5), "--boom"),
    (("--pretension", "-1"), "--pretension"),
    (("--delay", "nan"), "--delay"),
])
def test_bad_arguments_give_one_line_and_exit_2(app, tmp_path, args, words):
    out = tmp_path / "gf"
    line = one_line_error(invoke(app, "grasp-failure", SHORT, *args, "--out", out, "--workers", 1))
    assert words in line
    assert not out.exists()


def test_cli_writes_the_study(app, tmp_path, client):
    out = tmp_path / "gf"
    result = invoke(app, "grasp-failure", SHORT, "--waypoint", 1, "--delay", 2, "--distributions", "pinv",
                    "--out", out, "--scheduler", client.scheduler.address)
    assert result.exit_code == 0, result.stderr
    assert "# Grasp failure: short" in result.stdout and "| pinv |" in result.stdout
    assert (out / "grasp_failure.png").stat().st_size > 10_000
