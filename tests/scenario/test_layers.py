"""The scenario layer sits at the bottom: read from the source (every import, at module level or
inside a function), it imports no planner nor anything above, and at module level nothing but
itself and the errors; the published stance program is imported by no other module."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import reachbot

SRC = Path(reachbot.__file__).parent
#: Everything above the model layer (scenario < model < control = planning < simulation < ...).
ABOVE_MODEL = ("control", "planning", "simulation", "analysis", "figures", "replay", "campaign",
               "mujoco", "api", "cli", "stance_program")


def _imports(path: Path):
    """``(module imported, at module level?)`` for every absolute ``reachbot`` import."""
    tree = ast.parse(path.read_text(), str(path))
    top = {id(n) for n in tree.body}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        else:
            continue
        for name in names:
            if name.startswith("reachbot"):
                yield name, id(node) in top


def _unit(name: str) -> str:
    parts = name.split(".")
    return parts[1] if len(parts) > 1 else ""


SCENARIO = sorted((SRC / "scenario").glob("*.py"))


@pytest.mark.parametrize("path", SCENARIO, ids=lambda p: p.name)
def test_scenario_modules_import_nothing_above_the_model(path):
    bad = sorted({n for n, _ in _imports(path) if _unit(n) in ABOVE_MODEL})
    assert not bad, f"{path.name} imports {bad}"


@pytest.mark.parametrize("path", SCENARIO, ids=lambda p: p.name)
def test_scenario_modules_import_only_the_base_at_module_level(path):
    bad = sorted({n for n, top in _imports(path) if top and _unit(n) not in ("scenario", "errors")})
    assert not bad, f"{path.name} imports {bad} at module level"


def test_the_stance_program_is_imported_by_no_other_module():
    users = [p.relative_to(SRC) for p in SRC.rglob("*.py")
             if "stance_program" not in p.parts
             and any(_unit(n) == "stance_program" for n, _ in _imports(p))]
    assert users == []


def test_the_imports_are_read(tmp_path):
    """The reader above sees both kinds of import (so that the tests cannot pass blind)."""
    f = tmp_path / "m.py"
    f.write_text("from reachbot.planning import planner\n\ndef g():\n    import reachbot.api\n")
    assert sorted(_imports(f)) == [("reachbot.api", False), ("reachbot.planning", True),
                                   ("reachbot.planning.planner", True)]
