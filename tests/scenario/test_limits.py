"""Hostile input through the Python API: every refusal is a package error naming the field, the
value and the limit, and comes fast (the limits themselves: :mod:`reachbot.scenario.limits`)."""

from __future__ import annotations

import math
import os
import re
import time
import tomllib
from pathlib import Path

import pytest

import reachbot
from reachbot.errors import InputError, LimitError, ScenarioError
from reachbot.scenario import limits as LIM
from reachbot.scenario.loader import load_scenario, loads, validate
from reachbot.scenario.schema import Scenario

DATA = Path(__file__).parents[1] / "data"
SHORT = (DATA / "short.toml").read_text()
HANG_GUARD = 10.0   # s: generous, only to catch a hang


def waypoints(n: int) -> str:
    """The short scenario with ``n`` tiny alternating body moves."""
    head = SHORT.split("[[waypoint]]")[0]
    return head + "".join(f"[[waypoint]]\nbody = [{0.001 * (k % 2)}, 2.0, 0.0]\n"
                          for k in range(n))


def nested(opening: str, closing: str, depth: int, inner: str = "") -> str:
    return opening * depth + inner + closing * depth


# (id, TOML text, field named, pattern the reason must contain)
HOSTILE = [
    ("denormal dt", SHORT + "[sim]\ndt = 5e-324\n", "sim.dt", "at least 1e-06 s"),
    ("dt 1e-9", SHORT + "[sim]\ndt = 1e-9\n", "sim.dt", "at least 1e-06"),
    ("dt 1 s", SHORT + "[sim]\ndt = 1.0\n", "sim.dt", "at most 0.1"),
    ("dt 1e-6 at the default max_time", SHORT + "[sim]\ndt = 1e-6\n", "sim.max_time",
     "1.2e\\+09 steps, more than the limit of 1e\\+08"),
    ("denormal step", SHORT + "[planner]\nstep = 5e-324\n", "planner.step", "at least 1e-06 m"),
    ("denormal angle_step", SHORT + "[planner]\nangle_step = 5e-324\n", "planner.angle_step",
     "at least 1e-06 rad"),
    ("tiny step", SHORT + "[planner]\nstep = 1e-5\n", "planner.step",
     "intermediate targets, more than the limit of 20,000"),
    ("tiny angle_step", SHORT + "[planner]\nangle_step = 1e-6\n", "planner.angle_step",
     "intermediate targets, more than the limit"),
    ("huge max_time", SHORT + "[sim]\nmax_time = 1e300\n", "sim.max_time", "at most 1e\\+06 s"),
    ("max_time past the step limit", SHORT + "[sim]\nmax_time = 5e5\n", "sim.max_time",
     "5e\\+08 steps"),
    ("huge log_interval", SHORT + "[sim]\nlog_interval = 1e299\n", "sim.log_interval",
     "at most 1e\\+06 s"),
    ("log_interval past max_time", SHORT + "[sim]\nmax_time = 10.0\nlog_interval = 20.0\n",
     "sim.log_interval", "at most sim.max_time"),
    ("log rows", SHORT + "[sim]\nmax_time = 3000.0\nlog_interval = 0.001\n", "sim.log_interval",
     "3e\\+06 log rows, more than the limit of 2,000,000"),
    ("huge boom radius", SHORT + "[robot.boom]\nradius = 1e200\n", "robot.boom.radius",
     "at most 1e\\+06 m"),
    ("denormal thickness", SHORT + "[robot.boom]\nthickness = 5e-324\n", "robot.boom.thickness",
     "at least 1e-06 m"),
    ("wall too thin for the radius", SHORT + "[robot.boom]\nradius = 1e6\nthickness = 1e-6\n",
     "robot.boom", "at least 5e-05 times the radius"),
    ("denormal boom angle", SHORT + "[robot.boom]\nangle = 5e-324\n", "robot.boom.angle",
     "at least 0.01 rad"),
    ("huge mass", SHORT.replace('name = "short"', 'name = "short"\n[robot]\nbody_mass = 1e300'),
     "robot.body_mass", "at most 1e\\+06 kg"),
    ("huge coordinate", SHORT.replace("body = [0.3, 2.1, 0.02]", "body = [1e300, 2.1, 0.02]"),
     "waypoint[1].body[0]", "at most 1e\\+06"),
    ("huge gain", SHORT + "[controller]\nbody_kp = [4.0, 1e300, 4.0]\n", "controller.body_kp[1]",
     "at most 1e\\+09"),
    ("5000-digit integer", SHORT + "[sim]\nseed = " + "9" * 5000 + "\n", "sim.seed",
     "64-bit range"),
    ("5000-digit integer for a float", SHORT + "[sim]\nmax_time = " + "9" * 5000 + "\n",
     "sim.max_time", "64-bit range"),
    ("4000-digit integer", SHORT + "[sim]\nseed = " + "9" * 4000 + "\n", "sim.seed",
     "4,000 digits"),
    ("65-bit integer", SHORT.replace("boom = 3", f"boom = {2**64}"), "waypoint[2].boom",
     "64-bit range"),
    ("arrays 10,000 deep", SHORT + "[sim]\nseed = " + nested("[", "]", 10_000) + "\n",
     "sim.seed", "nested more than 20 deep"),
    ("inline tables 10,000 deep", SHORT + "[sim]\nseed = " + nested("{a=", "}", 10_000, "1")
     + "\n", "sim.seed", "nested more than 20 deep"),
    ("top-level arrays 10,000 deep", "x = " + nested("[", "]", 10_000) + "\n" + SHORT, "x",
     "nested more than 20 deep"),
    ("arrays 200 deep", SHORT.replace("body = [0.3, 2.1, 0.02]", "body = "
                                      + nested("[", "]", 200)), "waypoint[1].body",
     "nested more than 20 deep"),
    ("20,000 waypoints", waypoints(20_000), "waypoint", "20,000 items, more than the limit of 1,000"),
    ("2,000 anchors", SHORT.replace("[3.0, 0.0]]", "[3.0, 0.0]" + ", [5.0, 0.0]" * 2000 + "]"),
     "world.anchors", "more than the limit of 1,000"),
]


@pytest.mark.parametrize("text,field,reason", [h[1:] for h in HOSTILE], ids=[h[0] for h in HOSTILE])
def test_hostile_scenarios_are_refused_naming_the_field(text, field, reason):
    started = time.perf_counter()
    with pytest.raises(ScenarioError) as info:
        loads(text)
    assert time.perf_counter() - started < HANG_GUARD
    exc = info.value
    assert exc.field == field, str(exc)
    assert re.search(reason, exc.reason), exc.reason
    assert "\n" not in str(exc) and len(str(exc)) < 400


def test_the_limits_themselves_are_accepted():
    # at the edges: the smallest dt with a max_time inside the step limit, log every step
    sc = loads(SHORT + "[sim]\ndt = 1e-6\nmax_time = 100.0\nlog_interval = 1e-4\n")
    assert LIM.steps_of(sc.sim.max_time, sc.sim.dt) == LIM.MAX_SIM_STEPS
    assert LIM.log_rows_of(100.0, 1e-6, 1e-4) == 1_000_003
    loads(SHORT + "[sim]\nmax_time = 1200.0\nlog_interval = 0.001\n")   # 1.2 M rows: allowed
    loads(SHORT + "[robot.boom]\nradius = 1.0\nthickness = 5e-5\nangle = 0.01\n")
    # the schema takes exactly MAX_WAYPOINTS (physical checks not run: 1.7 ms per target)
    data = tomllib.loads(waypoints(LIM.MAX_WAYPOINTS))
    assert len(Scenario.model_validate(data).waypoint) == LIM.MAX_WAYPOINTS


def test_target_count_is_bounded_before_any_array_is_built():
    from reachbot.planning.waypoints import count_targets, plan_waypoints

    from reachbot.scenario.loader import builtin_path

    for path in (builtin_path(), DATA / "short.toml"):   # the schema only: no stance checks
        data = tomllib.loads(path.read_text())
        data["planner"] = {"step": 0.01, "angle_step": 0.001}
        sc = Scenario.model_validate(data)
        assert count_targets(sc) == len(plan_waypoints(sc).kind) > 100
    # the hallway at 1 mm needs some 33,000 targets: refused, naming the step and the limit
    with pytest.raises(ScenarioError, match="more than the limit of 20,000") as info:
        load_scenario(None, **{"planner.step": 0.001})
    assert info.value.field == "planner.step"


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
@pytest.mark.parametrize("kind", ["dev_zero", "fifo", "directory", "50 MB", "growing text"])
def test_files_that_are_not_small_regular_files_are_refused_fast(tmp_path, kind):
    if kind == "dev_zero":
        path, match = Path("/dev/zero"), "is a device, not a regular scenario file"
        if not path.exists():
            pytest.skip("no /dev/zero")
    elif kind == "fifo":
        path, match = tmp_path / "pipe.toml", "is a FIFO"
        os.mkfifo(path)            # nobody writes: opening it normally would block for ever
    elif kind == "directory":
        path, match = tmp_path, "is a directory"
    elif kind == "50 MB":
        path, match = tmp_path / "big.toml", "larger than the limit of 1,048,576 bytes"
        with open(path, "wb") as f:
            f.truncate(50 * 2**20)
    else:
        path, match = tmp_path / "long.toml", "larger than the limit"
        path.write_text(SHORT + "#" * (LIM.MAX_FILE_BYTES + 10))
    started = time.perf_counter()
    with pytest.raises(ScenarioError, match=match) as info:
        load_scenario(path)
    assert time.perf_counter() - started < HANG_GUARD
    assert info.value.field == ""


def test_loads_refuses_huge_text():
    with pytest.raises(ScenarioError, match="more than the limit of 1,048,576"):
        loads(SHORT + " " * (2 * LIM.MAX_FILE_BYTES))


def test_overrides_and_python_data_raise_only_scenario_errors():
    sc = load_scenario(DATA / "short.toml")
    for key, value in [("sim.dt", 5e-324), ("sim.max_time", 1e300), ("robot.boom.radius", 1e200),
                       ("robot.boom.thickness", 5e-324), ("planner.step", 5e-324),
                       ("sim.seed", 10**5000)]:
        with pytest.raises(ScenarioError) as info:
            sc.with_overrides(**{key: value})
        assert info.value.field == key, str(info.value)
    with pytest.raises(ScenarioError) as info:
        reachbot.simulate(DATA / "short.toml", **{"sim.log_interval": 1e299})
    assert info.value.field == "sim.log_interval"
    deep: list = []
    for _ in range(5000):              # deeper than Python's recursion limit
        deep = [deep]
    data = tomllib.loads(SHORT)
    data["sim"] = {"seed": deep}
    with pytest.raises(ScenarioError, match="nested more than 20 deep") as info:
        validate(data)
    assert info.value.field == "sim.seed"


@pytest.mark.parametrize("error", [OverflowError, ZeroDivisionError, RecursionError, MemoryError])
def test_an_unexpected_error_in_validation_becomes_a_scenario_error(monkeypatch, error):
    from reachbot.model import structure

    def fail(self):
        raise error("from deep inside")

    monkeypatch.setattr(structure.BoomSection, "_compute", fail)
    with pytest.raises(ScenarioError, match="comput") as info:
        loads(SHORT + "[robot.boom]\nradius = 0.0127\n")
    assert info.value.field == "robot.boom", str(info.value)


def test_boom_sections_out_of_range_raise_value_errors():
    from reachbot.model.structure import BoomSection

    for kw in (dict(radius=1e200, thickness=1.0), dict(thickness=5e-324),
               dict(radius=1e6, thickness=1e-6), dict(angle=1e-6)):
        with pytest.raises(ValueError):
            BoomSection(**kw)


def test_the_runner_bounds_the_log_before_allocating(monkeypatch):
    from reachbot.simulation.runner import KernelState

    sc = load_scenario(DATA / "short.toml")
    monkeypatch.setattr(LIM, "MAX_LOG_ROWS", 1000)
    with pytest.raises(ScenarioError, match="more than the limit of 1,000") as info:
        KernelState(sc)
    assert info.value.field == "sim.log_interval"
    monkeypatch.setattr(LIM, "MAX_SIM_STEPS", 1000)
    with pytest.raises(ScenarioError) as info:
        KernelState(sc)
    assert info.value.field == "sim.max_time"


def test_limit_helpers_never_overflow():
    assert LIM.steps_of(1e300, 5e-324) == math.inf
    assert LIM.log_rows_of(1e300, 1e-300, 1.0) == math.inf
    assert LIM.log_every_of(1e300, 5e-324) > LIM.MAX_LOG_ROWS
    assert "digits" in LIM.show(10**5000) and len(LIM.show(10**5000)) < 80
    assert len(LIM.show("x" * 10**6)) < 120


def test_plot_of_an_unknown_kind_is_a_package_error():
    from reachbot.api import SimulationResult

    for cls in (SimulationResult,):    # (no run needed: the kind is checked first)
        with pytest.raises(InputError) as info:
            cls.__new__(cls).plot("nope")
        assert isinstance(info.value, ValueError)
        assert info.value.field == "kind"
        assert all(k in str(info.value) for k in ("'overview'", "'errors'", "'efforts'", "'nope'"))


# --- analyses and campaigns -------------------------------------------------------------------

def test_fos_grid_is_bounded():
    from reachbot.analysis.fos import check_grid, fos_map

    assert check_grid(LIM.FOS_GRID_MAX) == LIM.FOS_GRID_MAX
    for grid, match in [(100_000, "more than the limit of 2,001"), (float("inf"), "integer"),
                        (10**400, "more than the limit"), (2.5, "integer"), (2, ">= 3")]:
        with pytest.raises(LimitError, match=match):
            fos_map(None, grid=grid)
    with pytest.raises(LimitError, match="map cells"):
        fos_map(None, pretension=[0, 1, 2, 3, 4], grid=2001)
    with pytest.raises(ValueError, match="limit of 16"):
        fos_map(None, pretension=list(range(17)))


def test_sweep_sizes_are_computed_and_bounded_before_any_run():
    from reachbot.campaign.sweep import SweepConfigError, parse_sweep

    cases = [
        ({"grid": {"sim.seed": list(range(1000)), "sim.mass_scale": [1.0] * 1000}}, "grid: ",
         "1,000,000 runs"),
        ({"random": {"samples": 10**15, "sim.noise_std": {"uniform": [0.0, 0.1]}}},
         "random.samples: ", "more than the limit of 100,000 runs"),
        ({"grid": {"sim.seed": list(range(1000))},
          "random": {"samples": 1000, "sim.noise_std": {"uniform": [0.0, 0.1]}}},
         "random.samples: ", "1,000,000 runs"),
        ({"trace_dt": "fast", "grid": {"sim.seed": [1]}}, "trace_dt: ", "finite number"),
        ({"random": {"samples": 2, "sim.seed": {"integers": [0, 1e300]}}}, "random.sim.seed: ",
         "64-bit"),
        ({"random": {"samples": 2, "sim.noise_std": {"uniform": [-1e308, 1e308]}}},
         "random.sim.noise_std: ", "finite"),
        ({"grid": {"sim.seed": [[[[[[[[[[[[[[[[[[[[[[[1]]]]]]]]]]]]]]]]]]]]]]]}}, "grid", "nested"),
    ]
    for data, field, reason in cases:
        started = time.perf_counter()
        with pytest.raises(SweepConfigError) as info:
            parse_sweep(data)
        assert time.perf_counter() - started < HANG_GUARD
        assert str(info.value).startswith(field) and reason in str(info.value), str(info.value)


def test_sweep_files_are_read_bounded(tmp_path):
    from reachbot.campaign.sweep import SweepConfigError, load_sweep

    big = tmp_path / "big.toml"
    with open(big, "wb") as f:
        f.truncate(50 * 2**20)
    for path, match in [(Path("/dev/zero"), "is a device"), (big, "larger than the limit")]:
        with pytest.raises(SweepConfigError, match=match):
            load_sweep(path)
    deep = tmp_path / "deep.toml"
    deep.write_text('[grid]\n"sim.seed" = ' + nested("[", "]", 10_000) + "\n")
    with pytest.raises(SweepConfigError, match="nested"):
        load_sweep(deep)


def test_study_sizes_are_bounded_before_anything_is_built(tmp_path):
    from reachbot.campaign.engine import Campaign
    from reachbot.campaign.studies import mass_trade_study, model_error_study, noise_study

    sc = load_scenario(DATA / "short.toml")
    started = time.perf_counter()
    with pytest.raises(LimitError, match="more than the limit of 100,000") as info:
        noise_study(sc, seeds=10**12, out=tmp_path / "n")
    assert info.value.field == "seeds"
    with pytest.raises(LimitError) as info:
        model_error_study(sc, scales=[1.0] * 100_001, out=tmp_path / "m")
    assert info.value.field == "scales"
    with pytest.raises(LimitError) as info:
        mass_trade_study(sc, masses=[1.0 + k for k in range(30_000)], out=tmp_path / "t")
    assert info.value.field == "masses"
    with pytest.raises(LimitError) as info:
        Campaign(sc, ({"sim.seed": k} for k in range(10**12)))
    assert info.value.field == "runs"
    assert time.perf_counter() - started < HANG_GUARD
    assert not any(tmp_path.iterdir())


def test_hostile_keys_give_one_short_line():
    from reachbot.campaign.sweep import SweepConfigError, parse_sweep

    for text in (SHORT + '"a\\nb" = 1\n', SHORT + '[sim]\n"' + "k" * 100_000 + '" = 1\n'):
        with pytest.raises(ScenarioError, match="unknown key") as info:
            loads(text)
        assert "\n" not in str(info.value) and len(str(info.value)) < 300
    for data in ({"grid": {"a\nb": [1]}}, {"grid": {"k" * 100_000: [1]}}):
        with pytest.raises(SweepConfigError, match="unknown scenario key") as info:
            parse_sweep(data)
        assert "\n" not in str(info.value) and len(str(info.value)) <= 503


def test_hostile_file_names_are_scenario_errors():
    from reachbot.campaign.sweep import SweepConfigError, load_sweep, parse_sweep

    for name in ("x" * 100_000, "a\x00b"):
        with pytest.raises(ScenarioError, match="cannot read scenario file") as info:
            load_scenario(name)
        assert len(str(info.value)) < 400
        with pytest.raises(SweepConfigError, match="cannot read sweep file"):
            load_sweep(name)
        assert parse_sweep({"scenario": name, "grid": {"sim.seed": [1]}}).scenario == name
