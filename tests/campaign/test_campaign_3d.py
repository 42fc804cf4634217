"""3D scenarios in the studies: rows with the 3D metrics, 3D summaries and figures, sweeps over
the number and placement of the booms, grasp failure in 3D, and the refusals (bad layouts)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from campaign_helpers import assert_no_empty_axes, invoke, one_line_error
from cli_helpers import markdown_tables

import reachbot
from reachbot.campaign import mass_trade_study, model_error_study, noise_study
from reachbot.campaign.layout import LayoutExpander, auto_grasp, grasp_costs, places
from reachbot.campaign.studies import MOVEMENTS, _movement_runs
from reachbot.campaign.sweep import SweepConfigError, parse_sweep
from reachbot.planning.waypoints import BODY
from reachbot.scenario.loader import load_scenario

#: A body waypoint of the module that moves 0.3 m and turns 0.2 rad about z.
TURN = [{"body": [2.3, 0.0, 0.0], "attitude": [math.cos(0.1), 0.0, 0.0, math.sin(0.1)]}]


@pytest.fixture(scope="module")
def module3():
    return load_scenario("module")


@pytest.fixture(scope="module")
def short3(module3):
    """The module cut to its first two waypoints (a body move and a boom move, ~0.5 s a run)."""
    wps = [w.model_dump(exclude_none=True) for w in module3.waypoint[:2]]
    sc = module3.with_overrides(**{"name": "module-short", "waypoint": wps,
                                   "sim.max_time": 120.0})
    reachbot.simulate(sc, **{"sim.max_time": 0.5})  # the 3D simulator compiled or loaded once
    return sc


@pytest.fixture(scope="module")
def noise3(tmp_path_factory, short3, client):
    return noise_study(short3, seeds=2, out=tmp_path_factory.mktemp("noise3"), client=client)


def test_noise_study_rows_have_the_3d_metrics(noise3, short3):
    t = noise3.table
    assert t.num_rows == 3 and noise3.failed == 0 and noise3.dimension == 3
    names = set(t.column_names)
    assert {"dimension", "n_booms", "body.attitude_max", "wp1.peak_attitude_error",
            "wp1.attitude_overshoot", "hold.best_use", "safety.least_fos", "trace.body_ez",
            "trace.body_eatt", "trace.body_z"} <= names
    assert not {"body.heading_max", "trace.body_ephi", "wp1.heading_overshoot", "grips.slips",
                "safety.least_grip_margin"} & names
    assert set(t.column("dimension").to_pylist()) == {3}
    assert set(t.column("n_booms").to_pylist()) == {4}
    rows = {r["run_id"]: r for r in t.to_pylist()}
    nom = rows[noise3.nominal_id]
    # the noise-free row is a plain run of the scenario, its columns the run's own numbers
    plain = reachbot.simulate(short3, **{"sim.noise_std": 0.0})
    m, d = plain.metrics, plain.data
    body = d["stage"] == BODY
    assert nom["traversal_time"] == m["totals"]["traversal_time"]
    assert nom["wp1.peak_attitude_error"] == m["waypoints"][0]["peak_attitude_error"]
    assert nom["body.track_max"] == pytest.approx(d["pos_error"][body].max(), rel=1e-9)
    assert nom["body.attitude_max"] == pytest.approx(d["att_error"][body].max(), rel=1e-12)
    assert nom["body.path_dev_max"] == pytest.approx(m["waypoints"][0]["peak_path_deviation"],
                                                     rel=1e-9)
    assert nom["safety.least_fos"] == m["safety"]["least_fos"]
    cf = m["clipped_fraction"]
    assert nom["clip.torque"] == max(v for k, v in cf.items() if k.startswith("torque"))
    assert nom["clip.force"] == max(v for k, v in cf.items() if k.startswith("force"))
    assert nom["hold.best_use"] == 0.0  # zero gravity
    assert 0.0 < nom["body.track_mean"] < nom["body.track_max"] <= 0.101  # 0.1 m targets
    n = round(nom["sim_time"] / nom["trace.dt"]) + 1
    assert abs(len(nom["trace.body_ez"]) - n) <= 1
    # the seeds change the run
    assert len({r["body.track_mean"] for r in rows.values()}) == 3


def test_noise_study_summary_and_figures_3d(noise3):
    names = {p.name for p in noise3.folder.iterdir()}
    assert {"runs", "summary.md", "summary.json", "campaign.json", "noise.png",
            "noise_traversal.png", "noise_distributions.png"} <= names
    s = json.loads((noise3.folder / "summary.json").read_text())
    assert s["dimension"] == 3 and s["sigmas"][0]["finished"] == 2
    assert "body.attitude_max" in s["sigmas"][0]["metrics"]
    md = noise3.summary_markdown()
    assert "max attitude error from the active target (mrad)" in md
    markdown_tables(md)
    assert "paper (planar hallway, σ = 0.05)" in md and "heading" not in md
    axes = noise3.plot().axes
    assert [ax.get_ylabel() for ax in axes] == ["x error (m)", "y error (m)", "z error (m)",
                                                "attitude error (rad)"]
    assert [c for c in axes[2].collections if c.get_gid() == "band"]
    for f in noise3.figures().values():
        assert_no_empty_axes(f)


def test_model_error_study_3d(tmp_path, short3, client):
    sc = short3.with_overrides(**{"waypoint": TURN, "sim.max_time": 60.0})
    res = model_error_study(sc, scales=[1.0, 2.0], out=tmp_path, client=client)
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["dimension"] == 3 and [r["status"] for r in s["runs"]] == ["done", "done"]
    one, two = (r["first_stage"] for r in s["runs"])
    assert "heading_overshoot_rad" not in one
    # a heavier true body than modelled overshoots the turn and the move further
    assert 0.0 < one["attitude_overshoot_rad"] < two["attitude_overshoot_rad"]
    assert 0.0 < one["overshoot_m"] < two["overshoot_m"]
    plain = reachbot.simulate(sc)
    assert one["reach_time_s"] == plain.metrics["waypoints"][0]["reach_time"]
    assert one["peak_attitude_error_rad"] == plain.metrics["waypoints"][0]["peak_attitude_error"]
    assert "attitude overshoot (mrad)" in res.summary_markdown()
    axes = res.plot().axes
    assert len(axes) == 4 and len([ln for ln in axes[3].get_lines() if ln.get_gid() == "run"]) == 2
    assert (tmp_path / "model_error_traversal.png").exists()


def test_mass_trade_3d_records_masses_it_cannot_hold(tmp_path, client):
    lava = load_scenario("lava-tube")
    res = mass_trade_study(lava, masses=[40.0, 12.0], max_time=60.0, out=tmp_path,
                           client=client)
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["dimension"] == 3 and set(s["movements"]) == set(MOVEMENTS[3])
    status = res.table.column("status").to_pylist()
    assert status.count("done") == 5 and status.count("invalid") == 5
    # Mars gravity: 12 kg is held within the limits, 40 kg is not (refused before running)
    assert {r["mass_kg"] for r in s["refused"]} == {40.0}
    assert all("cannot hold the body against gravity" in r["message"] for r in s["refused"])
    for entry in s["movements"].values():
        assert entry["response_time_s"][0] is not None and entry["response_time_s"][1] is None
        assert entry["fastest_kg"] == 12.0 and entry["slowed_from_kg"] == 40.0
    (name, ov), = [(n, o) for n, o in _movement_runs(lava, [12.0], MOVEMENTS[3], True, 60.0)
                   if n == "+z 0.3 m"]
    direct = reachbot.simulate(lava, **ov)
    assert s["movements"][name]["response_time_s"][0] == direct.metrics["waypoints"][0][
        "reach_time"]
    md = res.summary_markdown()
    assert "for 5 step movements" in md and "Refused before running" in md
    markdown_tables(md)
    assert "**mean of the 5**" in md


LAYOUTS = """
name = "layouts"
scenario = "module"
metric = "body.track_max"
[fixed]
"sim.max_time" = 60.0
"layout.placement" = "ring"
waypoint = [{ body = [2.3, 0.0, 0.05] }]
[grid]
"layout.booms" = [4, 5, 6]
"""


def test_sweep_over_the_number_of_booms(app, tmp_path, client):
    from reachbot.campaign.engine import BASE_KEY, run_id
    from reachbot.scenario.spatial import Scenario3D

    cfg = tmp_path / "layouts.toml"
    cfg.write_text(LAYOUTS)
    out = tmp_path / "out"
    result = invoke(app, "sweep", cfg, "--out", out, "--scheduler", client.scheduler.address)
    assert result.exit_code == 0, result.stderr
    assert "# Sweep layouts: module" in result.stdout and "holding (% of a limit)" in result.stdout
    s = json.loads((out / "summary.json").read_text())
    assert s["dimension"] == 3 and [r["overrides"]["layout.booms"] for r in s["runs"]] == [4, 5, 6]
    assert [r["n_booms"] for r in s["runs"]] == [4, 5, 6]
    assert all(r["status"] == "done" and r["body.track_max"] > 0 for r in s["runs"])
    import pyarrow.parquet as pq

    table = pq.read_table(out / "runs")
    rows = sorted(table.to_pylist(), key=lambda r: r["param.layout.booms"])
    assert [r["param.layout.booms"] for r in rows] == [4, 5, 6]
    assert [r["n_booms"] for r in rows] == [4, 5, 6]
    assert all(r["param.layout.placement"] == "ring" for r in rows)
    assert [len(r["param.start.grasp"]) for r in rows] == [4, 5, 6]
    # every row is rebuilt from the recorded base scenario and its overrides (reachbot view)
    base = Scenario3D.model_validate(json.loads((out / "campaign.json").read_text())[BASE_KEY])
    for r in rows:
        sc = base.with_overrides(**json.loads(r["overrides"]))
        assert sc.n_booms == r["n_booms"] and run_id(sc) == r["run_id"]
    assert (out / "sweep.png").exists()


def test_layout_geometry():
    size = [0.30, 0.20, 0.20]
    ring = places("ring", 6, size)
    angles = [math.atan2(d[1], d[0]) for _, d in ring]
    assert np.allclose(np.diff(np.unwrap(angles)), math.pi / 3) and angles[0] == \
        pytest.approx(math.pi / 6)
    for shoulder, d in ring:
        assert shoulder[2] == 0.0 and np.linalg.norm(d) == pytest.approx(1.0)
        # on the body box's side, pointing out of it along the ray from the centre
        assert max(abs(shoulder[0]) / 0.15, abs(shoulder[1]) / 0.10) == pytest.approx(1.0)
        assert shoulder[0] * d[1] - shoulder[1] * d[0] == pytest.approx(0.0, abs=1e-12)
    zig = places("ring", 4, size, tilt=0.3, zigzag=True)
    assert [round(d[2], 12) for _, d in zig] == [round(s * math.sin(0.3), 12)
                                                  for s in (1, -1, 1, -1)]
    corners = places("corners", 4, size)
    signs = [tuple(int(np.sign(v)) for v in p) for p, _ in corners]
    assert len(set(signs)) == 4 and all(np.prod(sg) == 1 for sg in signs)  # a tetrahedron
    assert len({tuple(d) for _, d in places("faces", 6, size)}) == 6
    with pytest.raises(ValueError, match="8 places, not 9"):
        places("corners", 9, size)


def test_auto_grasp_is_a_least_cost_assignment(module3):
    sc = module3
    grasp, why = auto_grasp(sc.robot, sc.world, sc.start.body, sc.start.attitude)
    assert why is None and len(set(grasp)) == 4
    cost = grasp_costs(sc.robot, sc.world, sc.start.body, sc.start.attitude)
    ours = sum(cost[i, a] for i, a in enumerate(grasp))
    # no worse than the scenario's own stance, and every boom within its ranges
    assert ours <= sum(cost[i, a] for i, a in enumerate(sc.start.grasp)) + 1e-12
    assert all(cost[i, a] < 1.0 for i, a in enumerate(grasp))


def test_layouts_that_cannot_be_made_are_invalid_runs(module3):
    from reachbot.campaign import Campaign

    runs = [{"layout.booms": 8, "layout.placement": "faces"},
            {"layout.booms": 4, "layout.placement": "corners"},
            {"layout.booms": 4, "layout.waypoints": "keep"},
            {"layout.booms": 4, "layout.waypoints": "body"}]
    camp = Campaign(module3, runs, invalid="record", prepare=LayoutExpander(module3))
    faces, corners, keep, body = camp.specs
    assert faces.error == "layout.booms: faces has 6 places, not 8" and faces.scenario is None
    assert faces.labels == runs[0]
    assert corners.error is None and len(corners.overrides["robot.booms"]) == 4
    assert corners.overrides["waypoint"] == [module3.waypoint[0].model_dump(exclude_none=True)]
    # the whole crossing, its moves naming booms 0-3 of the ring: possible
    assert keep.error is None and "waypoint" not in keep.overrides
    assert len(keep.scenario["waypoint"]) == len(module3.waypoint)
    # every body waypoint without the moves: the body leaves the start stance's reach
    assert body.error.startswith("waypoint[") and "cannot reach anchor" in body.error
    lava = load_scenario("lava-tube")  # its first waypoint moves a boom
    _, _, why = LayoutExpander(lava)({"layout.booms": 6})
    assert why.startswith("layout.waypoints: the scenario has no body waypoint before its "
                          "first end-effector move")
    _, _, why = LayoutExpander(lava)({"layout.booms": 6, "layout.placement": "faces",
                                      "waypoint": [{"body": [4.2, 0.0, -0.4]}]})
    assert why.startswith("layout.grasp: boom 5") and "reaches no anchor" in why


@pytest.mark.parametrize("text,match", [
    ('[grid]\n"layout.booms" = [2, 4]', "grid.layout.booms: 2 booms"),
    ('[grid]\n"layout.booms" = [17]', "grid.layout.booms: 17 booms"),
    ('[fixed]\n"layout.placement" = "star"\n[grid]\n"layout.booms" = [4]',
     "fixed.layout.placement: 'star'"),
    ('[random]\nsamples = 2\n"layout.booms" = { integers = [3, 6] }', "random.layout.booms: 3"),
    ('[grid]\n"layout.tilt" = [2.0]', "grid.layout.tilt"),
    ('[grid]\n"layout.colour" = [1]', "layout.colour: unknown layout key"),
    ('[grid]\n"layout.booms" = [4]\n"robot.booms" = [[]]', "either as lists"),
])
def test_bad_layout_values_are_sweep_errors(text, match):
    import tomllib

    with pytest.raises(SweepConfigError, match=match):
        parse_sweep(tomllib.loads(text))


@pytest.mark.parametrize("sweep,scenario,text", [
    ('[grid]\n"layout.booms" = [2, 4]', "module", "grid.layout.booms: 2 booms"),
    ('[grid]\n"layout.booms" = [4, 6]', "hallway", "3D scenarios only"),
    ('[fixed]\n"layout.placement" = "faces"\n[grid]\n"layout.booms" = [7, 8]', "module",
     "faces has 6 places, not 7"),
    ('[grid]\n"world.walls" = [[]]', "module", "world.walls"),
    ('[grid]\n"world.gravity" = [[0.0, 0.0, -1.0]]', "hallway", "is planar"),
])
def test_bad_3d_sweeps_exit_2_before_anything_runs(app, tmp_path, sweep, scenario, text):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(sweep)
    out = tmp_path / "out"
    line = one_line_error(invoke(app, "sweep", cfg, scenario, "--out", out, "--workers", 1))
    assert line.startswith("error:") and text in line
    assert not out.exists()


def test_grasp_failure_study_3d(app, tmp_path, short3, client):
    """The study on a 3D scenario: boom 0 lets go 5 s into the module's first body move; the
    case recovers (re-grasp, then the boom move), and its peak path deviation is the one of a
    direct run of the same case, measured in space from the release to the waypoint's end."""
    from reachbot.campaign import grasp_failure_study

    fail = {"boom": 0, "waypoint": 1, "delay": 5.0}
    # the effort-weighted distribution: with H^dagger three booms spin the module's body at the
    # next body target and the held boom leaves its range (tests/simulation/test_grips3d.py)
    res = grasp_failure_study(short3, **fail, distributions=("weighted",), out=tmp_path / "gf",
                              client=client)
    s = json.loads((tmp_path / "gf" / "summary.json").read_text())
    assert s["dimension"] == 3 and s["failure"]["boom"] == 0
    c = s["cases"][0]
    assert c["release_time"] == pytest.approx(5.0) and c["release_cause"] == "forced"
    assert c["recovered"] and c["completed"] and c["grips_held"]
    assert c["regrasp_time"] > c["release_time"] and c["recovery_delay"] > 0.0
    # three booms carry what four did: the robot's least factor of safety after the release is
    # below the baseline's over the same window (the module's slender booms are under 1 even
    # without a failure)
    assert 0.0 < c["least_fos"] < c["baseline_least_fos"]
    direct = reachbot.simulate(short3, **{"sim.grip_release": True, "failure": fail,
                                          "controller.distribution": "weighted"})
    d = direct.data
    wp = direct.run.plan.waypoints[0]
    end = direct.metrics["waypoints"][0]["reach_time"]
    rows = (d["t"] >= 5.0 - 1e-9) & (d["t"] <= end + 1e-9)
    pts = np.column_stack([d["body_x"][rows], d["body_y"][rows], d["body_z"][rows]])
    a, b = np.asarray(wp.start[:3]), np.asarray(wp.end[:3])
    u = np.clip((pts - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)
    dev = np.linalg.norm(pts - (a + u[:, None] * (b - a)), axis=1)
    # the study reads the float32 traces: metre-scale positions to about 2.4e-7 m
    assert c["peak_deviation"] == pytest.approx(float(dev.max()), rel=0.0, abs=1e-6)
    assert c["peak_deviation"] != c["baseline_peak_deviation"]
    assert c["peak_heading_error"] == pytest.approx(
        float(d["att_error"][rows & (d["stage"] == BODY)].max()), rel=1e-5, abs=1e-8)
    assert "peak attitude error (mrad)" in res.summary_markdown()
    assert (tmp_path / "gf" / "grasp_failure.png").exists()
    # a boom the 3D robot does not have: one line, exit 2, nothing written
    line = one_line_error(invoke(app, "grasp-failure", "module", "--boom", 4, "--out",
                                 tmp_path / "gf2"))
    assert "--boom: must be 0 to 3 (the robot has 4 booms)" in line
    assert not (tmp_path / "gf2").exists()


def test_sweep_help_documents_the_layouts(app):
    result = invoke(app, "sweep", "--help")
    assert result.exit_code == 0
    text = " ".join(result.stdout.split())
    for word in ("layout.booms", "layout.placement", "ring", "corners", "faces", "layout.grasp",
                 "layout.waypoints"):
        assert word in text
