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
    # the factor-of-safety line warns exactly when the least factor is below 1
    import json

    least = json.loads((tmp_path / "run" / "metrics.json").read_text())["safety"]["least_fos"]
    assert any(line.startswith("  BELOW 1: boom") for line in lines) == (least < 1.0)
    # one sentence per line: no line continues a number or unit from the one before
    assert not any(line[:1].isdigit() for line in lines if not line.startswith(" "))


def test_3d_summary_says_the_safety_lines_of_the_plane(tmp_path):
    """A 3D run whose factor of safety falls below 1 says so in its summary as a planar run
    does: the least factor of safety (boom, time, failure mode) and the least grip margin, from
    its ``metrics.json`` ``safety``."""
    import json

    import tomli_w

    from reachbot.scenario.loader import load_data

    data = load_data("module")
    data["waypoint"] = data["waypoint"][:2]
    data["sim"] = {"max_time": 120.0}
    path = tmp_path / "module2.toml"
    path.write_text(tomli_w.dumps(data))
    env = dict(os.environ, COLUMNS="80", LINES="50")
    proc = subprocess.run([sys.executable, "-m", "reachbot.cli", "run", str(path),
                           "--out", str(tmp_path / "run"), "--no-figures"],
                          capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr
    sf = json.loads((tmp_path / "run" / "metrics.json").read_text())["safety"]
    lines = proc.stdout.splitlines()
    assert sf["least_fos"] < 1.0 and sf["least_grip_margin"] is not None   # a limit crossed
    assert (f"distribution {sf['distribution']['method']}: least factor of safety "
            f"{sf['least_fos']:.2f} (boom {sf['least_fos_boom']}, t = "
            f"{sf['least_fos_time']:.1f} s)") in lines
    assert f"  set by {sf['least_fos_mode']}" in lines
    assert (f"  BELOW 1: boom {sf['least_fos_boom']} would fail; "
            f"{100 * sf['fos_below_one']:.1f}% of logged rows below 1") in lines
    assert any(line.startswith(f"least grip margin {sf['least_grip_margin']:.1f} N")
               for line in lines)
    assert max(len(line) for line in lines) <= 80
