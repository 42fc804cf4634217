"""Helpers of the replay tests."""

from __future__ import annotations

import socket
import subprocess
import sys
from pathlib import Path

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
