"""The studies' fast paths: files written, summaries, plausible and self-consistent numbers."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from campaign_helpers import SHORT, assert_no_empty_axes, unsafe_count
from cli_helpers import markdown_tables
from matplotlib.figure import Figure
from PIL import Image

import reachbot
from reachbot.campaign import (
    SweepConfigError,
    load_sweep,
    mass_trade_study,
    model_error_study,
    noise_study,
    sweep_study,
)
from reachbot.campaign.studies import MOVEMENTS, column, slow_onset
from reachbot.campaign.sweep import check_key, parse_sweep
from reachbot.errors import ScenarioError


def check_files(folder, figures):
    names = {p.name for p in folder.iterdir()}
    assert {"runs", "summary.md", "summary.json", "campaign.json"} <= names
    for fig in figures:
        assert f"{fig}.png" in names
        with Image.open(folder / f"{fig}.png") as im:
            assert im.width > 400 and im.height > 200
    assert list((folder / "runs").glob("part-*.parquet"))
    return json.loads((folder / "summary.json").read_text())


@pytest.fixture(scope="module")
def noise(tmp_path_factory, client):
    return noise_study(SHORT, seeds=4, out=tmp_path_factory.mktemp("noise"), client=client)


def test_noise_study(noise):
    s = check_files(noise.folder, noise.FIGURES)
    assert noise.table.num_rows == 5 and noise.failed == 0
    (entry,) = s["sigmas"]
    assert entry["sigma"] == 0.05 and entry["runs"] == 4 and entry["finished"] == 4
    m = entry["metrics"]
    # the error from the active target is bounded by the 0.1 m target spacing; its mean is a
    # few centimetres; deviation from the straight path is millimetres
    assert 0.05 < m["body.track_max"]["median"] <= m["body.track_max"]["worst"] < 0.15
    assert 0.005 < m["body.track_mean"]["median"] < m["body.track_max"]["median"]
    assert m["body.path_dev_max"]["worst"] < 0.01
    for d in m.values():
        assert d["n"] == 4 and d["median"] <= d["p95"] <= d["worst"]
    # the noise-free run is a plain run of the scenario
    plain = reachbot.simulate(SHORT, **{"sim.noise_std": 0.0})
    assert s["nominal"]["traversal_time"] == plain.metrics["totals"]["traversal_time"]
    # seeds differ from each other and from the noise-free run
    times = [noise.table.column("traversal_time").to_pylist()[i] for i in range(5)]
    assert len(set(times)) > 1
    md = noise.summary_markdown()
    unsafe = unsafe_count(noise.table, noise.ids[0.05])
    assert s["sigmas"][0]["unsafe_runs"] == unsafe
    assert f"## σ = 0.05 (4 runs, 4 reached every waypoint, {unsafe} unsafe)" in md
    assert f"{unsafe_count(noise.table)} unsafe" in md
    markdown_tables(md)
    assert "at most 20 cm" in md and "under 5 cm" in md
    assert md.count("\n| ") >= 8


def test_noise_figures(noise):
    figs = noise.figures()
    assert set(figs) == set(noise.FIGURES)
    assert all(isinstance(f, Figure) for f in figs.values())
    for f in figs.values():
        assert_no_empty_axes(f)
    ax = noise.plot().axes[0]
    assert [c for c in ax.collections if c.get_gid() == "band"]
    assert [ln for ln in ax.get_lines() if ln.get_gid() == "nominal"]
    with pytest.raises(ValueError, match="unknown figure"):
        noise.plot("nope")


def test_noise_study_resumes_with_more_seeds(noise, client):
    more = noise_study(SHORT, seeds=6, out=noise.folder, client=client, save=False)
    assert more.report.skipped == 5 and more.report.completed == 2
    a = dict(zip(noise.table.column("run_id").to_pylist(),
                 noise.table.column("body.track_max").to_pylist()))
    b = dict(zip(more.table.column("run_id").to_pylist(),
                 more.table.column("body.track_max").to_pylist()))
    assert all(b[k] == v for k, v in a.items())


def test_model_error_study(tmp_path, client):
    res = model_error_study(SHORT, out=tmp_path, client=client)
    s = check_files(tmp_path, res.FIGURES)
    assert [r["scale"] for r in s["runs"]] == [0.7, 1.0, 2.0]
    assert all(r["status"] == "done" for r in s["runs"])
    # the 100 % run is a plain run of the scenario
    plain = reachbot.simulate(SHORT).metrics
    nominal = s["runs"][1]
    assert nominal["traversal_time_s"] == plain["totals"]["traversal_time"]
    assert nominal["reach_times_s"] == [w["reach_time"] for w in plain["waypoints"]]
    assert nominal["first_stage"]["peak_error_m"] == plain["waypoints"][0]["peak_tracking_error"]
    # model error changes the response; a heavier true body overshoots more
    assert len({r["first_stage"]["reach_time_s"] for r in s["runs"]}) == 3
    assert s["runs"][2]["first_stage"]["overshoot_m"] > nominal["first_stage"]["overshoot_m"]
    assert {c["paper"] for c in s["paper"]} >= {"minor overshoot",
                                               "still converges to the waypoints"}
    md = res.summary_markdown()
    for text in ("## First body-movement stage (waypoint 1)", "## Whole traversal",
                 "## Time to reach each waypoint (s)", "| 200 % |", "boom 3 → anchor 4"):
        assert text in md
    whole = next(t for t in markdown_tables(md) if t[0][1] == "status")
    assert whole[0][-1] == "unsafe runs"
    assert [int(row[-1]) for row in whole[1:]] == [unsafe_count(res.table, [rid])
                                                   for rid in res.ids]
    lines = [ln for ln in res.plot().axes[0].get_lines() if ln.get_gid() == "run"]
    assert len(lines) == 3


def test_mass_trade_study(tmp_path, client):
    res = mass_trade_study(None, masses=[60, 10, 30], out=tmp_path, client=client)
    s = check_files(tmp_path, res.FIGURES)
    assert s["masses_kg"] == [10.0, 30.0, 60.0] and res.table.num_rows == 12
    assert set(s["movements"]) == set(MOVEMENTS[2])
    for entry in s["movements"].values():
        times = entry["response_time_s"]
        assert all(t is not None and 0.5 < t < 60 for t in times)
        assert entry["fastest_kg"] in s["masses_kg"]
        assert entry["slowed_from_kg"] is None or entry["slowed_from_kg"] > entry["fastest_kg"]
    # the response time is the reach time of the one-waypoint step scenario
    base = reachbot.load_scenario()
    x, y, phi = base.start.body
    dx, dy, dphi = MOVEMENTS[2]["+x 0.5 m"]
    direct = reachbot.simulate(base, **{"robot.body_mass": 60.0, "sim.max_time": 120.0,
                                        "waypoint": [{"body": [x + dx, y + dy, phi + dphi]}],
                                        "planner.step": 10.0, "planner.angle_step": 10.0})
    assert s["movements"]["+x 0.5 m"]["response_time_s"][2] == \
        direct.metrics["waypoints"][0]["reach_time"]
    mean = np.mean([[e["response_time_s"][i] for e in s["movements"].values()]
                    for i in range(3)], axis=1)
    assert s["mean"]["response_time_s"] == pytest.approx(list(mean))
    md = res.summary_markdown()
    assert "| 30 |" in md and "about 30 kg" in md and "about 60 kg" in md
    times = markdown_tables(md)[0]
    assert times[0][-1] == "unsafe runs"
    assert [int(row[-1]) for row in times[1:]] == [
        unsafe_count(res.table, [ids[i] for ids in res.ids.values()])
        for i in range(len(res.masses))]


def test_slow_onset():
    assert slow_onset([10, 20, 30, 40], [5.0, 4.0, 4.2, 4.5]) == (20.0, 40.0)
    assert slow_onset([10, 20, 30], [4.0, 4.1, 4.3]) == (10.0, None)
    assert slow_onset([10, 20, 30], [4.0, np.nan, 4.0]) == (10.0, 20.0)
    assert slow_onset([10, 20], [np.nan, np.nan]) == (None, None)


def test_column_percentiles_are_numpys_nanpercentile():
    """The bands' percentiles, all columns at once, equal NumPy's column-by-column
    ``nanpercentile`` (NaN ignored; an all-NaN column NaN), on random matrices."""
    import warnings

    from reachbot.campaign.plots import column_percentiles

    rng = np.random.default_rng(7)
    for trial in range(60):
        m = rng.normal(size=(int(rng.integers(1, 25)), int(rng.integers(1, 40))))
        m[rng.random(m.shape) < 0.3] = np.nan
        if trial % 3 == 0:
            m[:, 0] = np.nan
        for q in (0.0, 5.0, 33.3, 50.0, 95.0, 100.0):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                want = np.nanpercentile(m, q, axis=0)
            np.testing.assert_array_equal(column_percentiles(m, q), want)


SWEEP = """
name = "tiny"
metric = "wp1.reach_time"
[fixed]
"sim.max_time" = 200.0
[grid]
"sim.mass_scale" = [0.7, 2.0]
"robot.body_mass" = [30.0, -1.0]
[random]
samples = 2
seed = 3
sim.noise_std = { uniform = [0.0, 0.1] }
"""


def test_sweep_study(tmp_path, client):
    cfg_path = tmp_path / "tiny.toml"
    cfg_path.write_text(SWEEP)
    cfg = load_sweep(cfg_path)
    runs = cfg.runs()
    assert len(runs) == 8 and runs == load_sweep(cfg_path).runs()  # reproducible draws
    assert {r["sim.mass_scale"] for r in runs} == {0.7, 2.0}
    assert len({r["sim.noise_std"] for r in runs}) == 2
    res = sweep_study(cfg_path, SHORT, out=tmp_path / "out", client=client)
    s = check_files(tmp_path / "out", res.FIGURES)
    assert len(s["runs"]) == 8 and s["metric"] == "wp1.reach_time"
    status = [r["status"] for r in s["runs"]]
    assert status.count("invalid") == 4 and status.count("done") == 4
    for r in s["runs"]:
        if r["status"] == "invalid":
            assert "robot.body_mass" in r["message"]
        else:
            assert 5.0 < r["wp1.reach_time"] < 30.0
    table = res.table
    assert "param.sim.noise_std" in table.column_names
    assert np.isfinite(column(table, "wp1.reach_time")).sum() == 4
    md = res.summary_markdown()
    assert md.count("| invalid |") == 4 and "Failed runs:" in md
    (runs,) = markdown_tables(md)
    assert [int(row[-1]) for row in runs[1:]] == [unsafe_count(table, [rid]) for rid in res.ids]
    ax = res.plot().axes[0]
    assert ax.get_ylabel() == "wp1.reach_time"


@pytest.mark.parametrize("text,match", [
    ('[grid]\n"sim.colour" = [1]', "sim.colour: unknown scenario key"),
    ('[grid]\n"sim.seed.x" = [1]', "is a value, not a table"),
    ('[grid]\n"sim.seed" = 3', "non-empty list"),
    ('[random]\nsamples = 2\n"sim.seed" = { poisson = [1, 2] }', "distribution table"),
    ('[random]\n"sim.noise_std" = { uniform = [0.1, 0.0] }', "low < high"),
    ('[random]\n"sim.noise_std" = { uniform = [0.0, 0.1] }', "random.samples"),
    ('metric = "speed"\n[grid]\n"sim.seed" = [1]', "unknown metric"),
    ('colour = 1\n[grid]\n"sim.seed" = [1]', "colour: unknown key"),
    ('name = "x"', r"needs a \[grid\] or a \[random\]"),
])
def test_bad_sweep_files(text, match):
    import tomllib

    with pytest.raises(SweepConfigError, match=match):
        parse_sweep(tomllib.loads(text))


def test_sweep_keys_and_all_invalid(tmp_path):
    assert check_key("controller.body_kp") == "controller.body_kp"
    assert check_key("waypoint") == "waypoint"
    cfg = parse_sweep({"grid": {"robot": {"body_mass": [-1.0, -2.0]}}})
    assert cfg.keys == ["robot.body_mass"]
    with pytest.raises(ScenarioError, match="no run of the sweep"):
        sweep_study(cfg, SHORT, out=tmp_path)
    with pytest.raises(SweepConfigError, match="cannot read"):
        load_sweep(tmp_path / "missing.toml")


def test_bad_study_arguments(tmp_path):
    with pytest.raises(ValueError, match="scales"):
        model_error_study(SHORT, scales=[1.0, -2.0])
    with pytest.raises(ValueError, match="seeds"):
        noise_study(SHORT, seeds=0)
    with pytest.raises(ValueError, match="masses"):
        mass_trade_study(SHORT, masses=[])
    with pytest.raises(ValueError, match="sigmas"):
        noise_study(SHORT, sigmas=[-0.05], seeds=1, out=tmp_path)
    with pytest.raises(ScenarioError, match="sim.max_time"):
        mass_trade_study(SHORT, masses=[30.0], max_time=-1.0, out=tmp_path)
    assert not (tmp_path / "runs").exists()  # nothing was started


@pytest.mark.slow
def test_hallway_studies_beside_the_paper(tmp_path):
    """The default traversal: the 100-seed noise study in under two minutes, and the paper's
    model-error and mass-trade studies (run with ``-m slow``)."""
    import time

    started = time.perf_counter()
    res = noise_study(None, seeds=100, out=tmp_path / "noise")
    wall = time.perf_counter() - started
    assert res.failed == 0 and res.table.num_rows == 101
    assert wall < 120.0, f"100-seed noise study took {wall:.1f} s"
    m = res.summary()["sigmas"][0]["metrics"]
    assert m["body.track_max"]["worst"] < 0.20 and m["body.track_mean"]["worst"] < 0.05
    me = model_error_study(None, out=tmp_path / "me").summary()
    assert all(r["status"] == "done" and r["waypoints_reached"] == 14 for r in me["runs"])
    mt = mass_trade_study(None, out=tmp_path / "mt").summary()
    assert all(math.isfinite(t) for e in mt["movements"].values()
               for t in e["response_time_s"])


def test_markdown_tables_have_as_many_cells_as_their_header():
    from reachbot.campaign.studies import _md_table

    text = _md_table(["case", "least FoS"], [["pinv", "0.52"], ["qp", "2.00"]])
    assert markdown_tables(text) == [[["case", "least FoS"], ["pinv", "0.52"], ["qp", "2.00"]]]
    assert text.splitlines()[1] == "| --- | ---: |"
    with pytest.raises(ValueError, match="2 columns given 3 alignments"):
        _md_table(["case", "least FoS"], [["pinv", "0.52"]], "lrl")
    with pytest.raises(ValueError, match=r"rows of \[1\] cells"):
        _md_table(["case", "least FoS"], [["pinv"]])
