"""Count the planar/3D twins in ``src/``: top-level definitions whose name has a twin named with a
``3``/``3d``/``3D``/``_3d`` suffix or a ``Spatial`` prefix, and module files with a ``3d`` twin.

    python tools/count_twins.py          # the count and every pair, with where each half lives

The measure of issue 19 ("one robot, one loop"): a pair that remains should be physics that
really differs between the dimensions.
"""

from __future__ import annotations

import ast
import sys
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1] / "src"
SUFFIXES = ("3", "3d", "3D", "_3d", "_3D")


def top_level_names(path: Path) -> list[str]:
    """Names a module defines at its top level (functions, classes, assignments)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    names = []
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.append(node.name)
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            for t in targets:
                if isinstance(t, ast.Name):
                    names.append(t.id)
    return names


def twins(root: Path = ROOT):
    """``(name pairs, file pairs)``: each name pair ``(planar, 3D, where)``."""
    where = defaultdict(set)
    for path in sorted(root.rglob("*.py")):
        for name in top_level_names(path):
            if name.isupper() and len(name) <= 3:
                continue                      # offset constants such as P_X are not concepts
            where[name].add(str(path.relative_to(root)))
    pairs = []
    for name in sorted(where):
        for twin in [name + s for s in SUFFIXES] + ["Spatial" + name]:
            if twin in where and twin != name:
                pairs.append((name, twin, sorted(where[name] | where[twin])))
    files = []
    for path in sorted(root.rglob("*.py")):
        stem = path.stem
        for s in SUFFIXES:
            twin = path.with_name(stem + s + ".py")
            if twin.exists():
                files.append((str(path.relative_to(root)), str(twin.relative_to(root))))
    return pairs, files


def main() -> int:
    pairs, files = twins()
    print(f"{len(pairs)} top-level definitions with a 3D twin:")
    for a, b, where in pairs:
        print(f"  {a:32s} {b:34s} {', '.join(where)}")
    print(f"{len(files)} module files with a 3D twin:")
    for a, b in files:
        print(f"  {a:40s} {b}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
