"""Helpers of the campaign tests: a small campaign, row comparison, process groups."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from matplotlib.figure import Figure

DATA = Path(__file__).parents[1] / "data"
SHORT = DATA / "short.toml"
#: A campaign of short runs that last long enough (about 0.2 s each) to be interrupted.
RUNS = [{"sim.noise_std": 0.05, "sim.seed": s, "sim.dt": 0.0002} for s in range(12)]
PYTHON = sys.executable


def make_campaign():
    from reachbot.campaign import Campaign

    return Campaign(SHORT, RUNS)


def rows(table):
    """The deterministic content of a run table: column name -> list, sorted by run id."""
    from reachbot.campaign.engine import drop_nondeterministic

    table = drop_nondeterministic(table)
    ids = table.column("run_id").to_pylist()
    assert ids == sorted(ids)
    return table.to_pydict()


def start_group(args, **kwargs) -> subprocess.Popen:
    """Start a process in its own session, so that it and its children can be ended together."""
    return subprocess.Popen(args, start_new_session=True, **kwargs)


def end_group(proc: subprocess.Popen, sig=signal.SIGTERM, timeout: float = 10.0) -> None:
    """End a process started by :func:`start_group` and every process of its group."""
    if proc.poll() is None or _group_alive(proc.pid):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            pass
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            pass
    deadline = time.monotonic() + timeout
    while _group_alive(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    if _group_alive(proc.pid):
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    if proc.poll() is None:
        proc.wait(timeout=timeout)


def _group_alive(pgid: int) -> bool:
    """Whether a process of group ``pgid`` still runs (zombies waiting to be reaped do not)."""
    import psutil

    for proc in psutil.process_iter(["status"]):
        try:
            if os.getpgid(proc.pid) == pgid and proc.info["status"] != psutil.STATUS_ZOMBIE:
                return True
        except (ProcessLookupError, psutil.Error):
            continue
    return False


def die(items, traces=False, trace_dt=0.1):
    """A task that kills its worker process (stands in for a run that crashes the worker)."""
    os._exit(3)


def invoke(app, *args):
    """``reachbot study ARGS`` through Typer's test runner."""
    from typer.testing import CliRunner

    return CliRunner().invoke(app, ["study", *map(str, args)], catch_exceptions=False)


def one_line_error(result, code=2):
    """The one stderr line of a failed command, after checking its exit code and no traceback."""
    assert result.exit_code == code, (result.stdout, result.stderr)
    lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, result.stderr
    assert "Traceback" not in result.stderr + result.stdout
    return lines[0]


def unsafe_count(table, ids=None) -> int:
    """Runs of a campaign ``table`` (those of ``ids``, default all) whose ``safety.unsafe`` is
    true, counted from the table itself."""
    rows = dict(zip(table.column("run_id").to_pylist(),
                    table.column("safety.unsafe").to_pylist()))
    return sum(bool(rows[rid]) for rid in (rows if ids is None else ids))


def _says(ax):
    return [t.get_text() for t in ax.texts if t.get_gid() == "empty"]


def assert_no_empty_axes(fig: Figure):
    """Every axes holds a drawn artist with data, or a text saying why not."""
    for ax in fig.axes:
        drawn = [ln for ln in ax.lines if len(ln.get_xdata())] + \
            [c for c in ax.collections if len(c.get_offsets()) or c.get_paths()] + \
            [p for p in ax.patches if p.get_height() > 0]
        assert drawn or _says(ax), ax.get_xlabel() or ax.get_ylabel()
