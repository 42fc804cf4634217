"""Helpers of the replay tests."""

from __future__ import annotations

import json
import re
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

DATA = Path(__file__).parents[1] / "data"


def reachbot(*args, cwd=None, timeout=300):
    return subprocess.run([sys.executable, "-m", "reachbot.cli", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd, timeout=timeout)


def free_port() -> int:
    """A TCP port on 127.0.0.1 free at the moment."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def cli_run(folder: Path, scenario) -> Path:
    """``reachbot run SCENARIO --out FOLDER`` as a user runs it (no figures, quiet)."""
    proc = reachbot("run", scenario, "--out", folder, "--no-figures", "--quiet")
    assert proc.returncode == 0, proc.stderr
    return folder


def largest_load(run) -> float:
    """The largest |tension| of any boom at any logged row, from trajectory.parquet."""
    table = pq.read_table(run / "trajectory.parquet")
    cols = [c for c in table.column_names if re.fullmatch(r"tension\d+", c)]
    assert cols
    return max(float(np.nanmax(np.abs(table.column(c).to_numpy()))) for c in cols)


def force_limit(run) -> float:
    from reachbot.scenario.loader import load_scenario

    robot = load_scenario(run / "scenario.toml").robot
    booms = getattr(robot, "booms", None) or []
    if booms and hasattr(booms[0], "effort"):  # 3D: each boom's (azimuth, elevation, force)
        return max(float(b.effort[2]) for b in booms)
    return float(robot.prismatic_force_limit)


def page_data(path) -> dict:
    text = path.read_text()
    m = re.search(r'<script id="scene-data" type="application/json">(.*?)</script>', text, re.S)
    return json.loads(m.group(1))


def point_segment(p, a, b) -> float:
    ab = b - a
    s = np.clip(np.dot(p - a, ab) / max(np.dot(ab, ab), 1e-300), 0.0, 1.0)
    return float(np.linalg.norm(p - (a + s * ab)))
