"""What the replays import, and the boom colours they share with the figures.

The replays (``view``, ``export-html``, ``animate``) start in a fresh process each time, so what
they import is paid on every call: matplotlib (more than a second) is the figures', not theirs.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import reachbot
from reachbot import palette
from reachbot.replay import style

SRC = str(Path(reachbot.__file__).resolve().parents[1])
REPLAY_MODULES = ("reachbot.replay.cli", "reachbot.replay.scene", "reachbot.replay.style",
                  "reachbot.replay.html", "reachbot.replay.video", "reachbot.replay.viewer",
                  "reachbot.replay.study")


def _modules_after(code: str) -> set:
    """Names in ``sys.modules`` after running ``code`` in a fresh interpreter (this checkout's
    package first on the path)."""
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
    code += "\nimport json, sys\nprint(json.dumps(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         timeout=120, check=True)
    return set(json.loads(out.stdout.splitlines()[-1]))


def _matplotlib(modules: set) -> list:
    return sorted(m for m in modules if m == "matplotlib" or m.startswith("matplotlib."))


@pytest.mark.parametrize("module", REPLAY_MODULES)
def test_replay_module_imports_no_matplotlib(module):
    assert _matplotlib(_modules_after(f"import {module}")) == []


def test_palette_imports_no_matplotlib():
    assert _matplotlib(_modules_after("import reachbot.palette")) == []


def test_exporting_a_replay_imports_no_matplotlib(short_run, tmp_path):
    """Reading a run folder (its scenario through the package's schema) and writing the HTML
    replay, as ``reachbot export-html`` does, loads no matplotlib."""
    out = tmp_path / "replay.html"
    modules = _modules_after(
        "from reachbot.replay.scene import load_scene\n"
        "from reachbot.replay.html import export_html\n"
        f"export_html(load_scene({str(short_run)!r}), {str(out)!r})")
    assert out.stat().st_size > 0
    assert _matplotlib(modules) == []
    assert "reachbot.scenario.schema" in modules   # the scenario is read through the schema


def test_figures_and_replays_share_boom_colors():
    """Boom i has one colour in the planar and 3D figures, the MuJoCo comparison and the
    replays, for as many booms as a robot has."""
    from reachbot.figures import _style, spatial
    from reachbot.mujoco import figure as mujoco_figure

    n = 2 * len(palette.PALETTE) + 1
    replay = style.boom_identity_colors(n)
    assert replay == _style.boom_colors(n)
    for i in range(n):
        assert _style.boom_color(i) == spatial.boom_color(i) == mujoco_figure.boom_color(i) \
            == replay[i]
    assert len(set(palette.PALETTE)) == len(palette.PALETTE)   # distinct colours
    assert all(len(style.hex_rgb(c)) == 3 for c in palette.PALETTE)


def test_a_run_folder_is_no_study_without_the_campaign_engine(short_run):
    """The replay commands ask first whether they were given a study folder; for a run folder
    the answer needs no campaign engine."""
    modules = _modules_after(
        "from reachbot.replay.study import is_study_folder\n"
        f"assert not is_study_folder({str(short_run)!r})\n"
        f"assert not is_study_folder({str(short_run / 'scenario.toml')!r})")
    assert "reachbot.campaign.engine" not in modules


def test_a_study_folder_is_still_found(tmp_path):
    from reachbot.campaign.engine import MANIFEST, PARTS
    from reachbot.replay.study import is_study_folder

    (tmp_path / PARTS).mkdir()
    assert not is_study_folder(tmp_path)
    (tmp_path / MANIFEST).write_text("{}")
    assert is_study_folder(tmp_path)
