"""Running the command line as a user does, and reading its one-line errors."""

from __future__ import annotations

import subprocess
import sys


def reachbot_cli(*args, cwd=None, timeout: float = 300) -> subprocess.CompletedProcess:
    """``python -m reachbot.cli ARGS`` in a subprocess (paths and numbers as strings)."""
    return subprocess.run([sys.executable, "-m", "reachbot.cli", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd, timeout=timeout)


def one_line(proc) -> str:
    """The one non-blank line a refused command writes on standard error (asserted one)."""
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, proc.stderr
    return lines[0]
