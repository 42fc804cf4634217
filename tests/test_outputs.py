"""reachbot.outputs: slugs, checks of output places, atomic replacement, strict JSON."""

from __future__ import annotations

import json
import math
import os
import signal
import tempfile
import threading

import numpy as np
import pytest

from reachbot import outputs
from reachbot.errors import OutputError
from reachbot.outputs import (
    MARKER,
    check_file,
    check_folder,
    is_ours,
    json_text,
    prepare_folder,
    remove_created,
    replace_folder,
    slug,
    write_file,
)


@pytest.mark.parametrize("name", ["", ".", "..", "../x", "/abs/path", "x" * 300, "a\x00b",
                                  "[red]x[/]", "..\\..\\win", "-rf", " ", "...", "a/../../b",
                                  "\udcff", "ünïcödé", "con\n\t"])
def test_slug_is_one_safe_bounded_name(name):
    s = slug(name)
    assert s and s not in (".", "..")
    assert len(s) <= outputs.SLUG_MAX
    assert not s.startswith((".", "-"))
    assert set(s) <= set("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789._-")


def test_slug_keeps_ordinary_names_and_separates_long_ones():
    assert slug("hallway") == "hallway"
    assert slug("short_2.b") == "short_2.b"
    assert slug("../x") == "x"
    assert slug("[red]x[/]") == "red-x"
    assert slug("") == "unnamed" and slug("..") == "unnamed"
    a, b = slug("a" * 300), slug("a" * 299)
    assert a != b and len(a) == len(b) == outputs.SLUG_MAX


def _marked(folder, kind="run"):
    folder.mkdir(parents=True)
    outputs.write_marker(folder, kind)
    (folder / "metrics.json").write_text("{}")
    return folder


def test_check_folder_accepts_new_empty_and_own_folders(tmp_path):
    assert check_folder(tmp_path / "new" / "deeper", "run") == tmp_path / "new" / "deeper"
    assert not (tmp_path / "new").exists()  # checking creates nothing
    (tmp_path / "empty").mkdir()
    check_folder(tmp_path / "empty", "run")
    check_folder(_marked(tmp_path / "old"), "run")
    # a folder reachbot fos made to hold its fos/ (only marked folders inside)
    _marked(tmp_path / "holder" / "fos", "fos")
    check_folder(tmp_path / "holder", "run")
    assert sorted(os.listdir(tmp_path)) == ["empty", "holder", "old"]


def test_check_folder_refuses_foreign_places(tmp_path, monkeypatch):
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    afile = tmp_path / "afile"
    afile.write_text("x")
    (tmp_path / "dangling").symlink_to(tmp_path / "nowhere")
    (tmp_path / "linkdir").symlink_to(foreign)
    (tmp_path / "linkfile").symlink_to(afile)
    fos = _marked(tmp_path / "fosdir", "fos")
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    cases = {
        foreign: "not a reachbot run folder", afile: "not a folder",
        tmp_path / "dangling": "dangling symbolic link", tmp_path / "linkdir": "symbolic link",
        tmp_path / "linkfile": "symbolic link", afile / "sub": "under",
        fos: "fos folder", ".": "working folder", "": "working folder", "..": "working folder",
        tmp_path: "working folder", "/": "root", "/proc/reachbot-test/x": "not writable",
        "a\x00b": "NUL", "x" * 300: "longer than",
    }
    for place, why in cases.items():
        with pytest.raises(OutputError) as info:
            check_folder(place, "run", field="--out")
        assert why in str(info.value), (place, str(info.value))
        assert info.value.field == "--out" and "\n" not in str(info.value)
    assert (foreign / "notes.txt").read_text() == "mine" and afile.read_text() == "x"
    assert isinstance(OutputError("out", "x", "y"), ValueError)


def test_study_folders_resume_and_refuse_other_kinds(tmp_path):
    full, created = prepare_folder(tmp_path / "a" / "study", "study")
    assert created == [tmp_path / "a", tmp_path / "a" / "study"]
    assert outputs.marker_kind(full) == "study"
    (full / "campaign.json").write_text("{}")
    check_folder(full, "study")                      # resumed
    with pytest.raises(OutputError):
        check_folder(full, "run")                    # never replaced by a run
    legacy = tmp_path / "legacy"
    legacy.mkdir()
    (legacy / "campaign.json").write_text("{}")
    check_folder(legacy, "study")                    # a study folder from before markers
    (full / "campaign.json").unlink()
    remove_created(created)
    assert not (tmp_path / "a").exists()


def test_replace_folder_replaces_only_its_own_and_cleans_up(tmp_path):
    target = tmp_path / "runs" / "r"
    with replace_folder(target, "run") as tmp:
        assert tmp.parent == target.parent and tmp.name.startswith(".")
        (tmp / "a.txt").write_text("1")
    assert sorted(os.listdir(target)) == [MARKER, "a.txt"]
    with replace_folder(target, "run") as tmp:
        (tmp / "b.txt").write_text("2")
    assert sorted(os.listdir(target)) == [MARKER, "b.txt"]
    assert os.listdir(target.parent) == ["r"]        # the old one is gone, no temporary left
    for exc in (KeyboardInterrupt, RuntimeError):
        with pytest.raises(exc):
            with replace_folder(target, "run") as tmp:
                (tmp / "c.txt").write_text("3")
                raise exc()
        assert sorted(os.listdir(target)) == [MARKER, "b.txt"]
        assert os.listdir(target.parent) == ["r"]
    # a failed first write leaves not even the parent folders it created
    with pytest.raises(KeyboardInterrupt):
        with replace_folder(tmp_path / "x" / "y" / "z", "run"):
            raise KeyboardInterrupt
    assert not (tmp_path / "x").exists()


def test_replace_folder_refuses_a_folder_filled_by_someone_else(tmp_path):
    target = tmp_path / "r"
    with pytest.raises(OutputError):
        with replace_folder(target, "run") as tmp:
            target.mkdir()
            (target / "theirs.txt").write_text("keep")
            (tmp / "ours.txt").write_text("x")
    assert os.listdir(target) == ["theirs.txt"]
    assert os.listdir(tmp_path) == ["r"]


def test_concurrent_writers_both_finish_and_one_whole_result_stays(tmp_path):
    target = tmp_path / "r"
    for _ in range(15):
        barrier = threading.Barrier(3)
        errors = []

        def write(k):
            try:
                with replace_folder(target, "run") as tmp:
                    for j in range(5):
                        (tmp / f"part{j}").write_text(str(k))
                    barrier.wait(timeout=10)
            except BaseException as exc:  # noqa: BLE001
                errors.append(exc)

        threads = [threading.Thread(target=write, args=(k,)) for k in range(3)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert errors == []
        contents = {(target / f"part{j}").read_text() for j in range(5)}
        assert len(contents) == 1                          # one writer's whole result
        assert sorted(os.listdir(target)) == [MARKER] + [f"part{j}" for j in range(5)]
        assert os.listdir(tmp_path) == ["r"]


def test_check_file_and_write_file(tmp_path):
    out = tmp_path / "sub" / "robot.xml"
    write_file(out, "<mujoco><!-- written by reachbot --></mujoco>\n")
    write_file(out, "<mujoco><!-- written by reachbot, again --></mujoco>\n")  # our own file
    assert "again" in out.read_text()
    assert sorted(os.listdir(out.parent)) == ["robot.xml"]
    theirs = tmp_path / "theirs.xml"
    theirs.write_text("<mujoco/>")
    (tmp_path / "dangling.xml").symlink_to(tmp_path / "nowhere.xml")
    (tmp_path / "link.xml").symlink_to(out)
    for place, why in {theirs: "not written by reachbot", tmp_path: "is a folder",
                       tmp_path / "dangling.xml": "dangling", tmp_path / "link.xml": "symbolic",
                       theirs / "x.xml": "under", "/proc/reachbot-test.xml": "not writable",
                       "/dev/null": "not a regular file"}.items():
        with pytest.raises(OutputError) as info:
            check_file(place)
        assert why in str(info.value), (place, str(info.value))
    assert theirs.read_text() == "<mujoco/>"
    assert not (tmp_path / "nowhere.xml").exists()


def test_is_ours():
    assert not is_ours("/proc/self/status", "run")
    assert not is_ours("/nonexistent-reachbot", "run")


def test_json_text_is_strict():
    data = {"a": math.nan, "b": [1.0, math.inf, -math.inf], "c": np.float64("nan"),
            "d": np.arange(3), "e": (np.int64(2), np.bool_(True)), "f": {"g": np.float32(1.5)}}
    text = json_text(data)
    assert "NaN" not in text and "Infinity" not in text
    back = json.loads(text)
    assert back == {"a": None, "b": [1.0, None, None], "c": None, "d": [0, 1, 2],
                    "e": [2, True], "f": {"g": 1.5}}
    json.loads(text, parse_constant=lambda c: pytest.fail(f"non-strict constant {c}"))


def _raise_terminated(signum, frame):
    from reachbot.errors import Terminated

    raise Terminated(signum)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("when", ["after mkdtemp", "after rmdir"])
def test_a_signal_during_the_writability_probe_leaves_no_probe_folder(tmp_path, monkeypatch,
                                                                       sig, when):
    """The probe of every output place (check_file, check_folder) creates and removes a folder:
    a signal arriving between the two is held back until the folder is gone, then raised."""
    from reachbot.errors import Terminated

    real_mkdtemp, real_rmdir = tempfile.mkdtemp, os.rmdir

    def mkdtemp(*args, **kwargs):
        made = real_mkdtemp(*args, **kwargs)
        if when == "after mkdtemp":
            os.kill(os.getpid(), sig)
        return made

    def rmdir(path, *args, **kwargs):
        real_rmdir(path, *args, **kwargs)
        if when == "after rmdir":
            os.kill(os.getpid(), sig)

    monkeypatch.setattr(tempfile, "mkdtemp", mkdtemp)
    monkeypatch.setattr(os, "rmdir", rmdir)
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        with pytest.raises(KeyboardInterrupt if sig == signal.SIGINT else Terminated):
            check_file(tmp_path / "replay.html", signature="x")
    finally:
        signal.signal(signal.SIGTERM, previous)
    assert os.listdir(tmp_path) == []


def test_atomic_file_makes_the_missing_folders_and_removes_them_on_failure(tmp_path):
    from reachbot.outputs import atomic_file

    out = tmp_path / "new" / "sub" / "x.gif"
    with atomic_file(out, signature="") as tmp:
        assert tmp.parent == out.parent and tmp.name.startswith(".x.gif.tmp-")
        tmp.write_bytes(b"GIF89a")
    assert out.read_bytes() == b"GIF89a" and os.listdir(out.parent) == ["x.gif"]
    other = tmp_path / "other" / "deeper" / "y.gif"
    with pytest.raises(RuntimeError):
        with atomic_file(other, signature="") as tmp:
            tmp.write_bytes(b"half")
            raise RuntimeError("the writer failed")
    assert sorted(os.listdir(tmp_path)) == ["new"]          # nothing half-written is left
    with pytest.raises(OutputError, match="could not be written"):
        with atomic_file(other, signature="") as tmp:
            raise OSError(28, "No space left on device")
    assert sorted(os.listdir(tmp_path)) == ["new"]
