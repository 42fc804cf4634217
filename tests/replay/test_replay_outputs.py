"""The HTML file and the video: contents, sizes, timing, output places."""

from __future__ import annotations

import json
import re
from html.parser import HTMLParser

import pytest
from replay_helpers import DATA, reachbot

from reachbot.replay.html import render_html
from reachbot.replay.scene import load_scene
from reachbot.replay.video import frame_times


def test_export_html(short_run, tmp_path):
    out = tmp_path / "replay.html"
    proc = reachbot("export-html", short_run, "-o", out)
    assert proc.returncode == 0, proc.stderr
    text = out.read_text()
    assert "written by reachbot" in text[:4096]
    # nothing to fetch: no external scripts, styles, images or URLs at all
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:|//)""", text)
    assert "http://" not in text and "https://" not in text
    assert "<script src" not in text
    # replaced as a file of ours, a file of someone else's is refused
    assert reachbot("export-html", short_run, "-o", out).returncode == 0
    other = tmp_path / "notes.html"
    other.write_text("<p>mine</p>")
    proc = reachbot("export-html", short_run, "-o", other)
    assert proc.returncode == 2 and "not overwriting" in proc.stderr
    assert other.read_text() == "<p>mine</p>"


def test_hostile_name_is_escaped(short_copy):
    sc = load_scene(short_copy)
    sc.name = "</script><script>alert(1)</script>"
    text = render_html(sc)
    assert "<script>alert" not in text


class _Page(HTMLParser):
    """The title, the scripts and the JSON data of a page, as a browser's parser reads them."""

    def __init__(self):
        super().__init__()
        self.title, self.scripts, self._in = "", [], None

    def handle_starttag(self, tag, attrs):
        if tag in ("title", "script"):
            self._in = (tag, dict(attrs).get("id"))
            if tag == "script":
                self.scripts.append([self._in[1], ""])

    def handle_endtag(self, tag):
        self._in = None

    def handle_data(self, data):
        if self._in and self._in[0] == "title":
            self.title += data
        elif self._in:
            self.scripts[-1][1] += data


HOSTILE_NAMES = ["__SCRIPT__", "__DATA__ __TITLE__ __SIGNATURE__ __PLAYBACK__",
                 "</script><script>alert(1)</script>", "</title><b>x</b>", "<!-- a -->",
                 "&amp; &lt; \\u003c $& \\1 \\g<0>", "name \"quoted\" 'single'"]


@pytest.mark.parametrize("name", HOSTILE_NAMES)
def test_any_name_renders_as_itself(short_copy, name):
    """One escaping fill: whatever the name holds, the page's title and its data carry it as
    text, and the page has exactly its own two scripts (data and code)."""
    sc = load_scene(short_copy)
    plain = _Page()
    plain.feed(render_html(sc))
    sc.name = name
    page = _Page()
    page.feed(render_html(sc))
    assert page.title == f"reachbot replay: {name}"
    assert [s[0] for s in page.scripts] == ["scene-data", None]
    assert json.loads(page.scripts[0][1])["name"] == name
    assert page.scripts[1][1] == plain.scripts[1][1]     # the code untouched by the name


def test_hallway_html_under_10_mb(tmp_path):
    run = tmp_path / "hallway"
    proc = reachbot("run", "--out", run, "--no-figures", "--quiet")
    assert proc.returncode == 0, proc.stderr
    out = tmp_path / "hallway.html"
    proc = reachbot("export-html", run, "-o", out)
    assert proc.returncode == 0, proc.stderr
    size = out.stat().st_size
    assert size <= 10 * 1024 * 1024, size
    print(f"hallway replay.html: {size / 1e6:.2f} MB; {proc.stderr.strip()}")


def test_animate_mp4_duration_and_frames(short_run, tmp_path):
    import imageio.v3 as iio

    out = tmp_path / "run.mp4"
    # 20 fps at 40x: 29 frames of the 58 s run (a speed unlike the fps also tells the two apart)
    proc = reachbot("animate", short_run, "-o", out, "--fps", "20", "--speed", "40", "-q")
    assert proc.returncode == 0, proc.stderr
    sc = load_scene(short_run)
    expected = len(frame_times(sc, 20, 40))
    assert expected == int(sc.duration * 20 / 40) + 1
    meta = iio.immeta(out, plugin="FFMPEG")
    assert meta["codec"] == "h264" and meta["fps"] == 20
    assert meta["duration"] == pytest.approx(expected / 20, abs=0.06)
    frames = iio.imread(out, plugin="FFMPEG", index=None)
    assert frames.shape == (expected, 720, 1280, 3)
    # a file not written by reachbot is not overwritten
    other = tmp_path / "holiday.mp4"
    other.write_bytes(b"\x00\x00\x00\x18ftypisom" + bytes(100))
    proc = reachbot("animate", short_run, "-o", other, "-q")
    assert proc.returncode == 2 and "not overwriting" in proc.stderr


def one_body_move(tmp_path):
    """The short scenario cut to its first waypoint (one body move, about 9 s simulated)."""
    text = (DATA / "short.toml").read_text()
    path = tmp_path / "one_move.toml"
    path.write_text(text[:text.index("[[waypoint]]", text.index("[[waypoint]]") + 1)])
    return path


# `run --animate mp4` draws 30 fps at 10x: 27 frames for the one body move, 174 for the whole
# short traversal (under -m slow); the animate test above decodes the frames of the short run
@pytest.mark.parametrize("name", ["one_body_move", pytest.param("short", marks=pytest.mark.slow)])
def test_run_animate_mp4(tmp_path, name):
    import imageio.v3 as iio

    scenario = DATA / "short.toml" if name == "short" else one_body_move(tmp_path)
    out = tmp_path / "run"
    proc = reachbot("run", scenario, "--out", out, "--no-figures", "--quiet",
                    "--animate", "mp4")
    assert proc.returncode == 0, proc.stderr
    assert not (out / "animation.gif").exists()
    meta = iio.immeta(out / "animation.mp4", plugin="FFMPEG")
    sc = load_scene(out)
    assert meta["duration"] == pytest.approx(len(frame_times(sc, 30, 10)) / 30, abs=0.06)
    proc = reachbot("run", DATA / "short.toml", "--out", tmp_path / "x", "--animate", "avi")
    assert proc.returncode == 2 and "--animate" in proc.stderr
    assert not (tmp_path / "x").exists()


def test_animate_gif_and_plan(tmp_path):
    from PIL import Image

    out = tmp_path / "new" / "sub" / "plan.gif"     # missing folders made, as export-html does
    proc = reachbot("animate", DATA / "short.toml", "-o", out, "--fps", "2", "--speed", "1",
                    "-q")
    assert proc.returncode == 0, proc.stderr
    with Image.open(out) as im:  # 3 stance changes at 2 frames each, plus the last: 7 frames
        total = 0
        for k in range(im.n_frames):  # Pillow merges repeated frames into longer ones
            im.seek(k)
            total += im.info["duration"]
        assert im.n_frames == 4 and total == 7 * 500
