"""What both compiled closed loops promise, tested once over the dimension: the same bits
however a run is chunked, one seed one log (another seed another log)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import reachbot
from reachbot.scenario.loader import load_data, validate
from reachbot.simulation.runner import KernelState, drive
from reachbot.simulation.runner3d import KernelState3

DATA = Path(__file__).resolve().parents[1] / "data"


def planar(**sim):
    return reachbot.load_scenario(DATA / "short.toml", **{f"sim.{k}": v for k, v in sim.items()})


def spatial(**sim):
    # the module's first two waypoints
    data = load_data("module")
    data["waypoint"] = data["waypoint"][:2]
    data["sim"] = {"max_time": 200.0, **sim}
    return validate(data)


DIMENSIONS = [pytest.param(planar, KernelState, id="planar"),
              pytest.param(spatial, KernelState3, id="3d")]


def run(state_class, scenario, chunk_steps=10**9):
    return drive(state_class(scenario), scenario.sim.dt, chunk_steps=chunk_steps)


@pytest.mark.parametrize("scenario, state_class", DIMENSIONS)
def test_chunking_does_not_change_a_bit(scenario, state_class):
    sc = scenario(noise_std=0.05, seed=3)
    whole = run(state_class, sc)
    for chunk in (777, 7777):
        pieces = run(state_class, sc, chunk)
        assert np.array_equal(whole.log, pieces.log, equal_nan=True), chunk
        assert np.array_equal(whole.clip_count, pieces.clip_count)
        assert np.array_equal(whole.reached_step, pieces.reached_step)
        assert (whole.status, whole.steps, whole.target) == \
            (pieces.status, pieces.steps, pieces.target)


@pytest.mark.parametrize("scenario, state_class", DIMENSIONS)
def test_same_seed_same_bits_other_seed_other_bits(scenario, state_class):
    sc = scenario(noise_std=0.05, seed=11)
    a, b = run(state_class, sc), run(state_class, sc)
    assert np.array_equal(a.log, b.log, equal_nan=True)
    c = run(state_class, sc.with_overrides(**{"sim.seed": 12}))
    n = min(len(a.log), len(c.log))
    assert not np.array_equal(a.log[:n], c.log[:n])


@pytest.mark.parametrize("scenario, state_class", DIMENSIONS)
def test_one_model_serves_many_runs(scenario, state_class):
    """A run leaves its model as it was, and a fresh run of that model (its data built anew)
    gives the log of a run built from the scenario."""
    sc = scenario(noise_std=0.05, seed=5)
    first = state_class(sc)
    before = [None if a is None else np.copy(a) for a in first.model]
    ran = drive(first, sc.sim.dt)
    for a, b in zip(first.model, before):
        assert (a is None and b is None) or np.array_equal(a, b, equal_nan=True)
    again = drive(state_class(sc, first.plan, model=first.model), sc.sim.dt)
    assert np.array_equal(again.log, ran.log, equal_nan=True)
    assert again.steps == ran.steps
