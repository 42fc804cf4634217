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


def invoke(app, *args):
    """The Typer application ``app`` run in this process (typer's ``CliRunner``)."""
    from typer.testing import CliRunner

    return CliRunner().invoke(app, [str(a) for a in args])


def one_line_error(result) -> str:
    """The one line an in-process command refused with (no traceback, no exception but the
    exit): :func:`one_line` for a ``CliRunner`` result."""
    text = result.stderr
    assert "Traceback" not in text + result.stdout, text
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    lines = [ln for ln in text.splitlines() if ln.strip()]
    assert len(lines) == 1, text
    return lines[0]


def markdown_tables(text: str) -> list[list[list[str]]]:
    """Every Markdown (GitHub) table in ``text``, each as its rows of cells (header first,
    without the delimiter row), asserted well formed: a header row, a delimiter row of as many
    cells, each ``---``, ``:---``, ``---:`` or ``:---:``, and body rows of as many cells."""
    import re

    def cells(line: str) -> list[str]:
        inner = line.strip()
        assert inner.startswith("|") and inner.endswith("|"), line
        return [c.strip() for c in re.split(r"(?<!\\)\|", inner[1:-1])]

    tables, block = [], []
    for line in text.splitlines() + [""]:
        if line.lstrip().startswith("|"):
            block.append(line)
            continue
        if block:
            assert len(block) >= 2, block
            head, delim, *body = (cells(b) for b in block)
            assert len(delim) == len(head), (head, delim)
            assert all(re.fullmatch(r":?-{3,}:?", c) for c in delim), delim
            for row in body:
                assert len(row) == len(head), (head, row)
            tables.append([head, *body])
            block = []
    return tables
