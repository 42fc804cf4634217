"""Helpers of the replay tests."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

DATA = Path(__file__).parents[1] / "data"


def reachbot(*args, cwd=None, timeout=300):
    return subprocess.run([sys.executable, "-m", "reachbot.cli", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd, timeout=timeout)
