"""Every bad option value, option without its value, unknown option or unknown command is one
``error:`` line on standard error and exit 2 (reformatted in one place, the ``reachbot`` group),
whichever command or sub-command it is given to; help and success are unchanged."""

from __future__ import annotations

import pytest

from cli_helpers import invoke, one_line_error, reachbot_cli
from reachbot.cli import app

BAD = [
    ("integer option given a word", ["view", "hallway", "--port", "abc"], "--port"),
    ("option without its value", ["plan", "hallway", "--goal"], "--goal"),
    ("float option given a word", ["run", "hallway", "--dt", "fast"], "--dt"),
    ("unknown option", ["run", "--bogus"], "--bogus"),
    ("unknown command", ["nocommand"], "nocommand"),
    ("sub-command's option", ["study", "noise", "hallway", "--seeds", "x"], "--seeds"),
    ("too many arguments", ["check", "hallway", "extra"], "extra"),
]


@pytest.mark.parametrize("args,named", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_usage_errors_are_one_error_line_exit_2(args, named):
    res = invoke(app, *args)
    assert res.exit_code == 2, res.output
    line = one_line_error(res)
    assert line.startswith("error: ") and named in line, line


def test_help_and_the_bare_command_are_unchanged():
    res = invoke(app, "run", "--help")
    assert res.exit_code == 0 and "Usage" in res.stdout and not res.stderr.strip()
    bare = invoke(app)
    assert bare.exit_code == 2 and "Usage" in bare.stdout


def test_the_console_script_prints_the_same_one_line():
    proc = reachbot_cli("view", "hallway", "--port", "abc", timeout=60)
    assert proc.returncode == 2
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and "--port" in lines[0], \
        proc.stderr
