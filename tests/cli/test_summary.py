"""The end-of-run summary reads whole in an 80-column terminal."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

DATA = Path(__file__).parents[1] / "data"


def test_summary_fits_80_columns(tmp_path):
    env = dict(os.environ, COLUMNS="80", LINES="50")
    # a frozen run prints every line the summary has (the held-body lines too)
    proc = subprocess.run([sys.executable, "-m", "reachbot.cli", "run", str(DATA / "short.toml"),
                           "--out", str(tmp_path / "run"), "--no-figures",
                           "--end-effector-stage", "frozen"],
                          capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert len(lines) > 8
    assert max(len(line) for line in lines) <= 80
    assert "…" not in proc.stdout                          # no header or cell cut short
    for header in ("stage", "target / move", "took", "dev"):
        assert header in proc.stdout
    assert any(line.startswith("held body (frozen):") for line in lines)
    # one sentence per line: no line continues a number or unit from the one before
    assert not any(line[:1].isdigit() for line in lines if not line.startswith(" "))
