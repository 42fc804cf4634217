"""Run folders made once per session for the replay tests (``reachbot run`` from the command
line, as a user makes them)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from replay_helpers import DATA, reachbot


@pytest.fixture(scope="session")
def short_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("replay") / "short"
    proc = reachbot("run", DATA / "short.toml", "--out", out, "--no-figures", "--quiet")
    assert proc.returncode == 0, proc.stderr
    return out


@pytest.fixture()
def short_copy(short_run, tmp_path) -> Path:
    """A copy of the short run folder that a test may break."""
    dst = tmp_path / "copy"
    shutil.copytree(short_run, dst)
    return dst
