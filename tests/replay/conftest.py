"""Run folders made once per session for the replay tests (``reachbot run`` from the command
line, as a user makes them)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from replay_helpers import DATA, cli_run


@pytest.fixture(scope="session")
def short_run(tmp_path_factory) -> Path:
    return cli_run(tmp_path_factory.mktemp("replay") / "short", DATA / "short.toml")


@pytest.fixture()
def short_copy(short_run, tmp_path) -> Path:
    """A copy of the short run folder that a test may break."""
    dst = tmp_path / "copy"
    shutil.copytree(short_run, dst)
    return dst


def short_module3(out: Path, waypoints: int = 3) -> Path:
    """A short 3D run folder: the built-in ``module`` crossing cut to its first waypoints (a
    body move and two end-effector moves, about 96 s simulated), run and saved by the API."""
    import reachbot
    from reachbot.scenario.loader import load_scenario

    sc = load_scenario("module")
    sc = sc.model_copy(update={"waypoint": sc.waypoint[:waypoints]})
    result = reachbot.simulate(sc)
    assert result.ok, result.message
    result.save(out, figures=False)
    return out


@pytest.fixture(scope="session")
def module3_run(tmp_path_factory) -> Path:
    """One short 3D run folder for the session (:func:`short_module3`)."""
    return short_module3(tmp_path_factory.mktemp("replay3") / "module3")


@pytest.fixture()
def module3_copy(module3_run, tmp_path) -> Path:
    """A copy of the short 3D run folder that a test may break."""
    dst = tmp_path / "copy3"
    shutil.copytree(module3_run, dst)
    return dst


@pytest.fixture(scope="session")
def six_run(tmp_path_factory) -> Path:
    """A run folder of the six-boom planar robot (``tests/data/six_booms.toml``)."""
    return cli_run(tmp_path_factory.mktemp("replay6") / "six", DATA / "six_booms.toml")
