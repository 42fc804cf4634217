"""Issue 12: a run writes only its own folder.

Hostile names and output places never make a command write or delete outside its target, are
refused with one line and exit 2 before anything is simulated, and interrupts exit 130 / 143
with one line and no temporary folder left behind.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import tomli_w
from cli_helpers import invoke
from cli_helpers import one_line_error as one_line

DATA = Path(__file__).parents[1] / "data"
SHORT = DATA / "short.toml"
RUN_FILES = {".reachbot.json", "metrics.json", "scenario.toml", "trajectory.parquet"}


@pytest.fixture(scope="module")
def app():
    from reachbot.cli import app

    return app



def snapshot(root: Path) -> dict:
    """Every path under ``root`` with its type, and for files their size and modification
    time (a folder's own time changes with any probe of its entries)."""
    import stat

    out = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for name in dirnames + filenames:
            p = Path(dirpath) / name
            st = p.lstat()
            key = str(p.relative_to(root))
            out[key] = (st.st_mode,) if stat.S_ISDIR(st.st_mode) else (
                st.st_mode, st.st_size, st.st_mtime_ns)
    return out


@pytest.fixture
def world(tmp_path, monkeypatch):
    """A working folder inside a parent, both holding files that are not ours, and a sibling
    run folder of reachbot's."""
    parent = tmp_path / "parent"
    cwd = parent / "cwd"
    cwd.mkdir(parents=True)
    (parent / "precious.txt").write_text("parent")
    (cwd / "notes.txt").write_text("cwd")
    sibling = parent / "sibling"
    sibling.mkdir()
    (sibling / ".reachbot.json").write_text('{"kind": "run"}')
    (sibling / "metrics.json").write_text("{}")
    monkeypatch.chdir(cwd)
    return parent


@pytest.fixture
def no_simulation(monkeypatch):
    """Fail loudly if anything starts simulating."""
    import reachbot.api

    def simulate(*args, **kwargs):
        raise AssertionError("simulated")

    monkeypatch.setattr(reachbot.api, "simulate", simulate)


def scenario_named(folder: Path, name: str) -> Path:
    import tomllib

    data = tomllib.loads(SHORT.read_text())
    data["name"] = name
    path = folder / "named.toml"
    path.write_text(tomli_w.dumps(data))
    return path


HOSTILE_NAMES = ["", ".", "..", "../x", "../../precious", "/abs/path", "y" * 300, "a\x00b",
                 "[red]x[/]", "[/]"]


def test_hostile_names_land_in_a_slug_under_runs(app, world, tmp_path):
    from reachbot.outputs import slug

    sc = scenario_named(tmp_path, "x")
    for name in HOSTILE_NAMES:
        sc = scenario_named(tmp_path, name)
        before = snapshot(world)
        result = invoke(app, "run", sc, "--no-figures", "--quiet")
        after = snapshot(world)
        assert "Traceback" not in result.stderr + result.stdout, result.stderr
        if result.exit_code == 2:         # a scenario that refuses the name: one line
            one_line(result)
            assert after == before
            continue
        assert result.exit_code == 0, (name, result.stderr)
        folder = Path("cwd") / "runs" / slug(name)

        def outside(tree):  # everything but the run folder and the runs/ that holds it
            return {k: v for k, v in tree.items() if k != str(folder.parent)
                    and Path(k) != folder and folder not in Path(k).parents}

        assert outside(after) == outside(before), (name, set(after) ^ set(before))
        assert set(os.listdir(world / folder)) == RUN_FILES
        json.loads((world / folder / "metrics.json").read_text(),
                   parse_constant=lambda c: pytest.fail(f"metrics.json holds {c}"))


def test_refusals_are_one_line_before_simulating(app, world, tmp_path, no_simulation):
    foreign = world / "cwd" / "[red]mine"
    foreign.mkdir()
    (foreign / "keep.txt").write_text("keep")
    afile = world / "cwd" / "afile"
    afile.write_text("x")
    (world / "cwd" / "dangling").symlink_to(world / "nowhere")
    (world / "cwd" / "linkdir").symlink_to(world / "sibling")
    fos = world / "cwd" / "fosdir"
    fos.mkdir()
    (fos / ".reachbot.json").write_text('{"kind": "fos"}')
    places = {foreign: "[red]mine", ".": "working folder", "": "working folder",
              "..": "working folder", world: "working folder", afile: "not a folder",
              afile / "sub": "under", world / "cwd" / "dangling": "dangling",
              world / "cwd" / "linkdir": "symbolic link", fos: "fos folder",
              "/proc/reachbot-test/run": "not writable", "/dev/null": "not a folder",
              "z" * 300: "longer"}
    before = snapshot(world)
    for place, why in places.items():
        started = time.perf_counter()
        result = invoke(app, "run", SHORT, "--out", place, "--no-figures", "--quiet")
        assert result.exit_code == 2, (place, result.stderr, result.exception)
        line = one_line(result)
        assert line.startswith("error: --out") and why in line, (place, line)
        assert time.perf_counter() - started < 10
    assert snapshot(world) == before


def test_rerun_replaces_its_own_run_folder(app, world):
    out = world / "cwd" / "run"
    assert invoke(app, "run", SHORT, "--out", out, "--no-figures", "-q").exit_code == 0
    first = (out / "metrics.json").read_text()
    (out / "fos").mkdir()                       # a report of ours inside is ours too
    (out / "fos" / ".reachbot.json").write_text('{"kind": "fos"}')
    result = invoke(app, "run", SHORT, "--out", out, "--no-figures", "-q", "--noise-std",
                    "0.05", "--seed", "2")
    assert result.exit_code == 0, result.stderr
    assert set(os.listdir(out)) == RUN_FILES
    assert (out / "metrics.json").read_text() != first
    assert sorted(os.listdir(out.parent)) == ["afile", "notes.txt", "run"] or \
        sorted(os.listdir(out.parent)) == ["notes.txt", "run"]


def test_save_refuses_and_cleans_up_in_python(world):
    import reachbot
    from reachbot import figures
    from reachbot.errors import OutputError, Terminated

    result = reachbot.simulate(SHORT)
    (world / "cwd" / "theirs").mkdir()
    (world / "cwd" / "theirs" / "a.txt").write_text("a")
    with pytest.raises(OutputError) as info:
        result.save(world / "cwd" / "theirs", figures=False)
    assert info.value.field == "out" and (world / "cwd" / "theirs" / "a.txt").exists()
    out = world / "cwd" / "r"
    result.save(out, figures=False)
    before = snapshot(world)

    def boom(*args, **kwargs):
        raise Terminated()

    orig = figures.save_all
    figures.save_all = boom
    try:
        with pytest.raises(Terminated):
            result.save(out)                     # interrupted while writing the figures
    finally:
        figures.save_all = orig
    assert snapshot(world) == before             # the old run is intact, no temporary left


def reachbot(*args, **kwargs):
    return subprocess.Popen([sys.executable, "-m", "reachbot.cli", *map(str, args)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kwargs)


def test_two_runs_racing_on_one_out_both_finish(tmp_path):
    out = tmp_path / "race"
    procs = [reachbot("run", SHORT, "--out", out, "--no-figures", "-q", "--seed", k,
                      "--noise-std", "0.01") for k in range(3)]
    for p in procs:
        _, err = p.communicate(timeout=120)
        assert p.returncode == 0, err
    assert set(os.listdir(out)) == RUN_FILES
    seed = json.loads((out / "metrics.json").read_text())
    assert seed["status"] == "done"
    assert os.listdir(tmp_path) == ["race"]


@pytest.mark.parametrize("sig,code,word", [(signal.SIGTERM, 143, "terminated"),
                                           (signal.SIGINT, 130, "interrupted")])
def test_signals_mid_run_exit_with_one_line_and_no_temporary(tmp_path, sig, code, word):
    out = tmp_path / "r"
    # the hallway at a 20 us step: 60 M steps, well over ten seconds of simulating
    proc = reachbot("run", "--out", out, "--max-time", "1200", "--dt", "0.00002", "--no-figures",
                    "-q")
    time.sleep(2.5)
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    assert [ln for ln in err.splitlines() if ln.strip()] == [word], err
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("delay", [0.15, 0.5])
def test_sigint_at_start_up_is_one_line_exit_130(tmp_path, delay):
    proc = reachbot("run", SHORT, "--out", tmp_path / "r", "-q", cwd=tmp_path)
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert [ln for ln in err.splitlines() if ln.strip()] == ["interrupted"], err
    assert os.listdir(tmp_path) == []


# --- studies ---------------------------------------------------------------------------------

@pytest.fixture
def no_cluster(monkeypatch):
    from reachbot.campaign import engine

    def open_client(**kwargs):
        raise AssertionError("a cluster was started")

    monkeypatch.setattr(engine, "open_client", open_client)


def test_study_out_refusals(app, world, no_cluster):
    foreign = world / "cwd" / "foreign"
    foreign.mkdir()
    (foreign / "keep.txt").write_text("keep")
    afile = world / "cwd" / "afile"
    afile.write_text("x")
    before = snapshot(world)
    for place, why in {foreign: "not a reachbot study folder", ".": "working folder",
                       afile: "not a folder", world / "sibling": "run folder",
                       "/proc/reachbot-test": "not writable"}.items():
        result = invoke(app, "study", "noise", SHORT, "--seeds", 1, "--out", place)
        assert result.exit_code == 2, (place, result.stderr)
        assert why in one_line(result), place
    assert snapshot(world) == before


def test_sweep_name_lands_under_runs_and_a_failed_start_leaves_nothing(app, world, tmp_path,
                                                                       monkeypatch):
    from reachbot.campaign import engine
    from reachbot.campaign.engine import CampaignError

    seen = []
    real_run = engine.Campaign.run

    def run(self, folder, **kwargs):
        seen.append(Path(folder).resolve())
        monkeypatch.setattr(engine, "open_client", fail_to_connect)
        return real_run(self, folder, **kwargs)

    def fail_to_connect(**kwargs):
        raise CampaignError("cannot connect to the Dask scheduler at nowhere")

    monkeypatch.setattr(engine.Campaign, "run", run)
    cfg = tmp_path / "sweep.toml"
    cfg.write_text('name = "../../../evil [x]"\n[grid]\n"sim.seed" = [1, 2]\n')
    before = snapshot(world)
    result = invoke(app, "study", "sweep", cfg, SHORT, "--no-figures")
    assert result.exit_code == 2
    assert "cannot connect" in one_line(result)
    assert seen and seen[0].parent == (world / "cwd" / "runs").resolve()
    assert not seen[0].name.startswith(".") and "/" not in seen[0].name
    assert snapshot(world) == before             # no study folder, no runs/ left behind


def test_unreachable_scheduler_leaves_no_folder(app, world, monkeypatch):
    from reachbot.campaign import engine

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    real = engine.open_client
    monkeypatch.setattr(engine, "open_client", lambda **kw: real(**kw, timeout=1.0))
    before = snapshot(world)
    for extra in ([], ["--out", "new/nested/study"]):
        result = invoke(app, "study", "noise", SHORT, "--seeds", 1, "--scheduler",
                        f"tcp://127.0.0.1:{port}", *extra)
        assert result.exit_code == 2
        assert "cannot connect to the Dask scheduler" in one_line(result)
        assert snapshot(world) == before


# --- export-mjcf, fos, validate ------------------------------------------------------------

def test_export_mjcf_refusals_and_own_file(app, world):
    cwd = world / "cwd"
    theirs = cwd / "theirs.xml"
    theirs.write_text("<mujoco/>")
    (cwd / "dangling.xml").symlink_to(cwd / "nowhere.xml")
    (cwd / "link.xml").symlink_to(theirs)
    sc = cwd / "short.toml"
    sc.write_text(SHORT.read_text())
    (cwd / "sub").mkdir()
    before = snapshot(world)
    for place, why in {theirs: "not written by reachbot", cwd / "sub": "is a folder",
                       cwd / "dangling.xml": "dangling", cwd / "link.xml": "symbolic link",
                       cwd / "notes.txt" / "x.xml": "under", sc: "reachbot",
                       "/proc/reachbot-test.xml": "not writable"}.items():
        result = invoke(app, "export-mjcf", sc, "-o", place)
        assert result.exit_code == 2, (place, result.stderr)
        assert why in one_line(result), place
    assert snapshot(world) == before
    out = cwd / "models" / "robot.xml"
    for _ in range(2):                           # its own file is replaced
        result = invoke(app, "export-mjcf", SHORT, "-o", out)
        assert result.exit_code == 0, result.stderr
    assert os.listdir(out.parent) == ["robot.xml"]


def test_fos_and_validate_refuse_before_computing(app, world, monkeypatch):
    import reachbot.analysis.fos as fos
    import reachbot.mujoco.validate as validate

    def never(*args, **kwargs):
        raise AssertionError("computed")

    monkeypatch.setattr(fos, "fos_map", never)
    monkeypatch.setattr(validate, "validate", never)
    foreign = world / "cwd" / "foreign"
    foreign.mkdir()
    (foreign / "keep.txt").write_text("keep")
    before = snapshot(world)
    for command in (["fos", "--grid", "5"], ["validate", SHORT]):
        for place in (foreign, ".", world / "cwd" / "notes.txt"):
            result = invoke(app, *command, "--out", place)
            assert result.exit_code == 2, (command, place, result.stderr)
            assert one_line(result).startswith("error: --out"), (command, place)
    assert snapshot(world) == before
