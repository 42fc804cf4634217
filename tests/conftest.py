"""Shared by every test folder: ``tests/`` on the import path, so that helper modules written
once here (:mod:`cli_helpers`) serve the tests of every layer."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
