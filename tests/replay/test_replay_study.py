"""Replays of a study folder's runs: the base scenario kept, a run picked and simulated again."""

from __future__ import annotations

import json
import shutil
import socket

import numpy as np
import pytest
from replay_helpers import DATA, reachbot as cli

import reachbot
from reachbot.replay.scene import load_scene
from reachbot.replay.study import base_scenario, rebuild, study_runs, study_scene

SHORT = DATA / "short.toml"
RUNS = [{"robot.body_mass": 30.0}, {"robot.body_mass": 40.0}]


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """A study of two short runs (one local worker), built once for this module."""
    from reachbot.campaign import Campaign

    folder = tmp_path_factory.mktemp("study") / "mass"
    report = Campaign(SHORT, RUNS).run(folder, workers=1)
    assert report.total == 2 and report.missing == 0
    return folder


@pytest.fixture()
def old_study(study, tmp_path):
    """The study as an older version wrote it: campaign.json without the base scenario."""
    folder = tmp_path / "old"
    shutil.copytree(study, folder)
    manifest = json.loads((folder / "campaign.json").read_text())
    del manifest["base_scenario"]
    (folder / "campaign.json").write_text(json.dumps(manifest))
    return folder


def _run_of(folder, mass):
    return next(r for r in study_runs(folder) if r.params["robot.body_mass"] == mass)


def test_study_folder_keeps_the_base_scenario(study):
    from reachbot.scenario.loader import load_scenario

    manifest = json.loads((study / "campaign.json").read_text())
    assert manifest["base_scenario"] == load_scenario(SHORT).model_dump(mode="json",
                                                                         exclude_none=True)
    assert base_scenario(study) == load_scenario(SHORT)
    runs = study_runs(study)
    assert [r.params["robot.body_mass"] for r in runs] == [30.0, 40.0]  # ordered by parameter
    assert all(r.ok and "robot.body_mass=" in r.label and r.run_id[:12] in r.label for r in runs)


def test_picked_run_is_the_direct_simulation(study, tmp_path):
    run = _run_of(study, 40.0)
    assert rebuild(study, run).robot.body_mass == 40.0
    scene = study_scene(study, run.run_id[:8])
    direct = reachbot.simulate(SHORT, **RUNS[1])
    ref = load_scene(direct.save(tmp_path / "direct", figures=False))
    assert scene.body[:, 0].tobytes() == ref.body[:, 0].tobytes()
    assert scene.body[:, 0].tobytes() == direct.data["body_x"].tobytes()
    assert np.array_equal(scene.tension, ref.tension, equal_nan=True)
    assert scene.n_frames == ref.n_frames and scene.name == "short"


def test_viewer_picks_another_run(study):
    from reachbot.replay.viewer import Replay

    runs = study_runs(study)
    base = base_scenario(study)
    first = study_scene(study, runs[0], base)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    replay = Replay(first, port=port, runs=[(r.label, r) for r in runs], current=runs[0].label,
                    load=lambda r: study_scene(study, r, base)).start()
    try:
        assert replay.g_run.value == runs[0].label
        assert replay.switch(runs[1].label) and replay.current == runs[1].label
        direct = reachbot.simulate(SHORT, **RUNS[1])
        assert replay.full.body[:, 0].tobytes() == direct.data["body_x"].tobytes()
    finally:
        replay.stop()


def test_old_study_folder_is_refused_with_one_line(old_study, study):
    ids = [r.run_id[:12] for r in study_runs(study)]
    proc = cli("view", old_study, "--no-browser")
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "older" in lines[0] and all(i in lines[0] for i in ids)


def test_resuming_an_old_study_adds_the_base_scenario(old_study):
    from reachbot.campaign import Campaign

    report = Campaign(SHORT, RUNS).run(old_study)  # nothing to run: no cluster
    assert report.skipped == 2
    assert "base_scenario" in json.loads((old_study / "campaign.json").read_text())


def test_run_option_on_the_command_line(study, tmp_path):
    run = _run_of(study, 30.0)
    for args in (("view", study, "--no-browser"), ("export-html", study, "-o", tmp_path / "x.html"),
                 ("animate", study, "-o", tmp_path / "x.gif")):
        proc = cli(*args, "--run", "0123456789abcdef")  # unknown id
        lines = proc.stderr.strip().splitlines()
        assert proc.returncode == 2 and len(lines) == 1 and "is not a run of" in lines[0], args
    proc = cli("export-html", study, "-o", tmp_path / "x.html")  # no --run: how to choose
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1 and "--run RUN_ID" in lines[0]
    assert not (tmp_path / "x.html").exists()
    proc = cli("export-html", study, "-o", tmp_path / "x.html", "--run", run.run_id[:10])
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "x.html").stat().st_size > 10_000
    proc = cli("export-html", SHORT, "-o", tmp_path / "y.html", "--run", run.run_id)
    assert proc.returncode == 2 and "only for a study folder" in proc.stderr


def _one_error_line(proc) -> str:
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    return lines[0]


def test_campaign_manifest_is_read_within_the_bounds(study, tmp_path):
    """campaign.json is read as every file of a run folder: the study's own manifest fits the
    1 MiB bound with room to spare; one larger than it (valid JSON), one with NaN and one
    nested past the limit are refused with one line (exit 2), not parsed."""
    from reachbot.scenario.limits import MAX_FILE_BYTES

    assert (study / "campaign.json").stat().st_size < MAX_FILE_BYTES / 50
    rid = study_runs(study)[0].run_id[:12]
    manifest = json.loads((study / "campaign.json").read_text())
    cases = {"big": dict(manifest, padding="x" * (MAX_FILE_BYTES + 1)),
             "nan": '{"base_scenario": NaN}', "deep": "[" * 5000 + "]" * 5000}
    for name, content in cases.items():
        folder = tmp_path / name
        shutil.copytree(study, folder)
        text = content if isinstance(content, str) else json.dumps(content)
        (folder / "campaign.json").write_text(text)
        line = _one_error_line(cli("export-html", folder, "--run", rid, "-o",
                                   tmp_path / f"{name}.html"))
        assert "campaign" in line, line
        assert {"big": "limit", "nan": "NaN", "deep": "nested"}[name] in line, line
        assert not (tmp_path / f"{name}.html").exists()
