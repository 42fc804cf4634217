"""3D runs end to end: the built-in traversals, the run folder, reproducibility, any boom count."""

from __future__ import annotations

import json
import tomllib

import numpy as np
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

import reachbot
from reachbot.cli import app
from reachbot.errors import ScenarioError
from reachbot.scenario.loader import load_data, load_scenario, validate
from reachbot.simulation import layout3d as L3
from reachbot.simulation.runner import KernelState


@pytest.fixture(scope="module")
def module_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "module"
    res = CliRunner().invoke(app, ["run", "module", "--out", str(out), "--quiet"])
    return res, out


def test_reachbot_run_module_reaches_every_waypoint(module_run):
    res, out = module_run
    assert res.exit_code == 0, res.output
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["dimension"] == 3 and metrics["status"] == "done"
    assert all(w["reached"] for w in metrics["waypoints"])
    assert metrics["totals"]["waypoints_reached"] == len(load_scenario("module").waypoint)
    for name in ("overview.png", "errors.png", "efforts.png", "safety.png", "scenario.toml",
                 "trajectory.parquet", ".reachbot.json"):
        assert (out / name).is_file(), name


def test_run_folder_log_has_the_declared_columns_and_reruns_bit_for_bit(module_run, tmp_path):
    _, out = module_run
    table = pq.read_table(out / "trajectory.parquet")
    assert table.column_names == L3.columns(4)
    text = (out / "scenario.toml").read_text()
    assert "dimension = 3" in text
    # the resolved scenario runs again as it is and gives the same bits
    again = reachbot.simulate(validate(tomllib.loads(text)))
    for name in ("body_x", "body_qw", "tip0_z", "torque_az2", "force3"):
        assert np.array_equal(again.data[name], table.column(name).to_numpy()), name


def test_logged_factors_of_safety_are_the_sections_under_the_logged_loads(module_run):
    """``fos{i}`` of a 3D log: never above the closed-form yield ``sigma_y A / |N|`` and buckling
    ``k pi^2 E I_min / (K b)^2 / P`` factors of the row's loads (equal to the lesser where the
    boom carries no lateral load), ``inf`` unloaded; ``fos`` the least over the booms, with its
    boom and mode."""
    import math

    from reachbot.model.structure import MODE_BUCKLING, MODE_COMBINED, MODE_YIELD

    _, out = module_run
    table = pq.read_table(out / "trajectory.parquet")
    d = {name: table.column(name).to_numpy() for name in table.column_names}
    sec = load_scenario("module").robot.boom.section()
    fos = np.stack([d[f"fos{i}"] for i in range(4)], axis=1)
    for i in range(4):
        b, n, v = d[f"b{i}"], d[f"tension{i}"], d[f"lateral{i}"]
        with np.errstate(divide="ignore"):
            yield_f = np.where(n != 0, sec.yield_strength * sec.area / np.abs(n), np.inf)
            p_cr = (sec.buckling_knockdown * math.pi ** 2 * sec.bending_stiffness
                    / (sec.k_factor * b) ** 2)
            buck_f = np.where(n < 0, p_cr / np.maximum(-n, 0.0), np.inf)
        closed = np.minimum(yield_f, buck_f)
        assert np.all(fos[:, i] <= closed * (1 + 1e-12)), i
        straight = v == 0
        assert np.allclose(fos[straight, i], closed[straight], rtol=1e-12)
        assert np.all(np.isinf(fos[(n == 0) & straight, i]))
        assert np.all(fos[:, i] > 0)
    loaded = np.isfinite(fos).any(axis=1)
    assert loaded.mean() > 0.9       # the booms pull the body along the module
    assert np.array_equal(d["fos"], fos.min(axis=1))
    assert np.array_equal(d["fos_boom"][loaded], fos[loaded].argmin(axis=1))
    assert set(np.unique(d["fos_mode"][loaded])) <= {MODE_BUCKLING, MODE_YIELD, MODE_COMBINED}


def test_six_booms_hold_and_move_the_body():
    """Any number of booms: the module's robot with two more booms on the body's top and bottom
    faces (shoulder axes given by ``up``) holds the body on six anchors and moves it. (Boom 5
    steps back along its rail: forward, to anchor 14, it would sweep past boom 3's grip on
    anchor 10, which the scenario check refuses.)"""
    data = load_data("module")
    booms = [b.model_dump(exclude_none=True) for b in load_scenario("module").robot.booms]
    booms += [{"shoulder": [0.0, 0.0, 0.1], "direction": [0.0, 1.0, 1.0]},
              {"shoulder": [0.0, 0.0, -0.1], "direction": [0.0, -1.0, -1.0]}]
    data["robot"] = {"booms": booms}
    data["start"]["grasp"] = [8, 7, 5, 10, 4, 6]
    data["waypoint"] = [{"body": [2.3, 0.0, 0.05]}, {"boom": 5, "anchor": 2}]
    sc = validate(data)
    assert sc.n_booms == 6
    with pytest.raises(ScenarioError, match="booms 3 and 5 would come within"):
        validate({**data, "waypoint": [{"body": [2.3, 0.0, 0.05]}, {"boom": 5, "anchor": 14}]})
    res = reachbot.simulate(sc)
    assert res.ok, res.message
    assert len(res.data) == len(L3.columns(6))
    assert abs(res.data["body_x"][-1] - 2.3) < 0.01


def test_lava_tube_reaches_every_waypoint_under_mars_gravity():
    res = reachbot.simulate("lava-tube")
    assert res.ok, res.message
    # holding against gravity at every planned stance: at most 60 % of a limit (the
    # scenario's design rule) with the distribution it runs
    use = [h["weighted_use"] for h in res.metrics["holding"] if "moving" not in h["stance"]]
    assert len(use) == 1 + sum(w.body is not None for w in res.scenario.waypoint)
    assert max(use) <= 0.6


def test_kernel_state_starts_on_a_move_when_the_first_waypoint_is_one():
    data = load_data("module")
    data["waypoint"] = [{"boom": 0, "anchor": 12}]
    st = KernelState(validate(data))
    assert st.attached[0]                   # the loop enters the first target on its first step
    st.advance(1)
    assert not st.attached[0] and st.istate[L3.S3_MOVING] == 0
    # its end-effector started at rest at the grip: one step (1 ms) moves it by micrometres
    assert np.linalg.norm(st.z[L3.Y_TIP:L3.Y_TIP + 3] - st.grips[0]) < 1e-4


@pytest.mark.slow
@pytest.mark.parametrize("method", ["pretension", "qp"])
def test_pretension_and_qp_hold_the_lava_tube_robot(method):
    """The 3D QPs in the loop (:mod:`reachbot.control.distribution3d`): a short lava-tube run
    reaches its waypoints with an optimal distribution on every step; ``pretension`` keeps every
    anchored boom at or above its floor, ``qp`` keeps every anchored boom's factor of safety at
    or above ``controller.fos`` (today's structure model, from the logged loads).

    Slow: compiling the 3D loop with the QP distributions takes about two minutes on a cold
    cache. The default suite tests the same QPs outside the loop
    (``tests/control/test_distribution3d.py``, against Clarabel and references)."""
    from reachbot.model.structure import boom_fos

    data = load_data("lava-tube")
    data["waypoint"] = data["waypoint"][:3]
    data["controller"].update(distribution=method, pretension=4.0, fos=2.0)
    sc = validate(data)
    res = reachbot.simulate(sc)
    assert res.ok, res.message
    assert res.metrics["safety"]["distribution"]["nonoptimal_steps"] == 0
    d = res.data
    args = sc.robot.boom.section().fos_args()
    for i in range(4):
        rows = (d[f"attached{i}"] > 0.5) & (d["t"] > 0.0)   # (row 0 has no command yet)
        if method == "pretension":
            assert d[f"tension{i}"][rows].min() >= 4.0 - 1e-6
        else:
            fos = [boom_fos(b, t, lat, *args)[0] for b, t, lat in
                   zip(d[f"b{i}"][rows], d[f"tension{i}"][rows], d[f"lateral{i}"][rows])]
            assert min(fos) >= 2.0 * (1.0 - 1e-2)
