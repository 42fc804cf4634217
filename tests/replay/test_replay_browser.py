"""In a real browser: ``reachbot view`` and the exported HTML file in headless Chromium.

Debian's ``chromium`` driven by Playwright (``executable_path``; ``.ci/run`` installs both), WebGL
through SwiftShader. Each page loads with no console error, a screenshot shows the body's colour
where the body is, and moving the timeline changes the picture. The HTML file is opened from
``file://`` with every other request blocked.
"""

from __future__ import annotations

import io
import os
import shutil
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
from replay_helpers import free_port, reachbot

from reachbot.replay.scene import load_scene

CHROMIUM = shutil.which("chromium") or ("/usr/bin/chromium" if os.path.exists("/usr/bin/chromium")
                                        else None)
if CHROMIUM is None and os.environ.get("CI"):
    raise RuntimeError("CI must run the browser tests, but chromium is not installed: .ci/run "
                       "installs it with make chromium")
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed "
                                "(make chromium, or apt-get install -y chromium; .ci/run does)")
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync",
        "--use-gl=swiftshader", "--enable-unsafe-swiftshader"]
BODY = np.array([0xE0, 0xA8, 0x00])


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:  # a fresh profile folder: Playwright's user_data_dir
        context = p.chromium.launch_persistent_context(
            str(tmp_path_factory.mktemp("chromium-profile")), executable_path=CHROMIUM,
            headless=True, args=ARGS)
        yield context
        context.close()


class Page:
    """A page with its console errors collected."""

    def __init__(self, browser, width=1200, height=700):
        self.page = browser.new_page()
        self.page.set_viewport_size({"width": width, "height": height})
        self.errors = []
        self.requests = []
        self.page.on("console", lambda m: m.type == "error" and self.errors.append(m.text))
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))

    def shot(self, path=None) -> np.ndarray:
        from PIL import Image

        png = self.page.screenshot(path=path)
        return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)


def body_pixels(img, x, y, half, tol) -> int:
    h, w, _ = img.shape
    x0, x1 = max(int(x - half), 0), min(int(x + half), w)
    y0, y1 = max(int(y - half), 0), min(int(y + half), h)
    patch = img[y0:y1, x0:x1]
    return int(np.sum(np.all(np.abs(patch - BODY) <= tol, axis=2)))


def yellow_pixels(img, x, y, half) -> int:
    """Pixels of the body's hue (its yellow, lit or not) in a square about (x, y): red high,
    green a little below it, blue well below both (walls and grid are grey, the booms blue or
    red, the background white)."""
    h, w, _ = img.shape
    patch = img[max(int(y - half), 0):min(int(y + half), h),
                max(int(x - half), 0):min(int(x + half), w)]
    r, g, b = patch[..., 0], patch[..., 1], patch[..., 2]
    return int(np.sum((r >= 180) & (g >= 0.6 * r) & (g <= 0.97 * r) & (b <= 0.6 * r)
                      & (r - b >= 100)))


# --- the exported HTML file, offline --------------------------------------------------------

def test_html_replay_offline(browser, short_run, tmp_path):
    out = tmp_path / "replay.html"
    proc = reachbot("export-html", short_run, "-o", out)
    assert proc.returncode == 0, proc.stderr
    url = out.as_uri()
    pg = Page(browser)
    blocked = []

    def route(r):
        if r.request.url.split("#")[0] == url:
            r.continue_()
        else:
            blocked.append(r.request.url)
            r.abort()

    pg.page.route("**/*", route)
    pg.page.goto(url + "#t=30")
    pg.page.wait_for_function("window.replay && window.replay.ready")
    assert pg.page.evaluate("window.replay.playing") is False
    t = pg.page.evaluate("window.replay.time")
    assert 29.9 <= t <= 30.0 + 1e-6  # opens paused at 30 s
    x, y = pg.page.evaluate("window.replay.project(...window.replay.body().slice(0, 2))")
    img = pg.shot(str(tmp_path / "html_30s.png"))
    assert body_pixels(img, x, y, 6, 8) >= 50, "no body colour where the body is"
    # move the timeline with the slider: the picture changes
    pg.page.locator("#slider").fill("0")
    pg.page.wait_for_function("window.replay.frame === 0")
    img0 = pg.shot(str(tmp_path / "html_0s.png"))
    assert np.mean(np.any(img0 != img, axis=2)) > 0.001
    x0, y0 = pg.page.evaluate("window.replay.project(...window.replay.body().slice(0, 2))")
    assert body_pixels(img0, x0, y0, 6, 8) >= 50
    # the page colours booms as the viewer and the video do
    from reachbot.replay import style

    for tension in (-7.0, -2.0, -0.1, 0.0, 0.3, 2.5, 5.0, float("nan")):
        js = pg.page.evaluate(f"window.replay.loadColor({tension if tension == tension else 'NaN'}, 5)")
        assert tuple(js) == style.load_color(tension, 5.0), tension
    for fos in (0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 99.0):
        assert tuple(pg.page.evaluate(f"window.replay.fosColor({fos})")) == style.fos_color(fos)
    # jump to a waypoint
    pg.page.select_option("#wp", "3")
    start3 = pg.page.evaluate("window.replay.time")
    assert start3 == pytest.approx(load_scene(short_run).waypoints[2]["start"], abs=0.02)
    # play runs the time forward
    pg.page.click("#play")
    pg.page.wait_for_function("window.replay.time > 1")
    assert pg.errors == [] and blocked == []


def test_html_plan(browser, tmp_path):
    from replay_helpers import DATA

    out = tmp_path / "plan.html"
    assert reachbot("export-html", DATA / "short.toml", "-o", out).returncode == 0
    pg = Page(browser)
    pg.page.goto(out.as_uri() + "#t=2")
    pg.page.wait_for_function("window.replay && window.replay.ready")
    assert pg.page.evaluate("window.replay.frame") == 2
    x, y = pg.page.evaluate("window.replay.project(...window.replay.body().slice(0, 2))")
    assert body_pixels(pg.shot(), x, y, 6, 8) >= 50
    assert pg.errors == []


# --- the live viewer ------------------------------------------------------------------------

def _start_view(run, port):
    proc = subprocess.Popen([sys.executable, "-m", "reachbot.cli", "view", str(run), "--port",
                             str(port), "--no-browser"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    line = ""
    while time.monotonic() < deadline:
        line = proc.stderr.readline()
        if f"127.0.0.1:{port}" in line or proc.poll() is not None:
            break
    assert f"127.0.0.1:{port}" in line, (line, proc.poll())
    return proc


def _stop(proc):
    proc.terminate()
    try:
        proc.wait(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def test_view_in_browser(browser, short_run, tmp_path):
    port = free_port()
    proc = _start_view(short_run, port)
    try:
        pg = Page(browser)
        pg.page.goto(f"http://127.0.0.1:{port}/")
        pg.page.wait_for_selector("canvas", timeout=30000)
        slider = pg.page.get_by_role("slider").first
        slider.wait_for(timeout=30000)
        img = None
        for _ in range(40):  # until the scene has arrived and been drawn
            pg.page.wait_for_timeout(250)
            img = pg.shot()
            h, w, _ = img.shape
            if yellow_pixels(img, w / 2, h / 2, 60) >= 800:
                break
        pg.shot(str(tmp_path / "view_start.png"))
        h, w, _ = img.shape
        assert yellow_pixels(img, w / 2, h / 2, 60) >= 800, "no body at the centre of view"
        slider.focus()
        pg.page.keyboard.press("End")  # the timeline to its end: the body moves on
        after = img
        for _ in range(40):
            pg.page.wait_for_timeout(250)
            after = pg.shot()
            if yellow_pixels(after, w / 2, h / 2, 60) < 800:
                break
        pg.shot(str(tmp_path / "view_end.png"))
        assert np.mean(np.any(after != img, axis=2)) > 0.002
        assert yellow_pixels(after, w / 2, h / 2, 60) < 800
        assert pg.errors == [], pg.errors
    finally:
        _stop(proc)


def test_view_busy_port(short_run):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        proc = reachbot("view", short_run, "--port", port, "--no-browser", timeout=60)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "in use" in lines[0], proc.stderr


def test_html_replay_3d(browser, module3_run, tmp_path):
    """A 3D run's page: the terrain mesh drawn (its near side left out), the body where it is,
    the timeline moving it, nothing fetched."""
    out = tmp_path / "replay3.html"
    proc = reachbot("export-html", module3_run, "-o", out)
    assert proc.returncode == 0, proc.stderr
    url = out.as_uri()
    pg = Page(browser)
    blocked = []

    def route(r):
        if r.request.url.split("#")[0] == url:
            r.continue_()
        else:
            blocked.append(r.request.url)
            r.abort()

    pg.page.route("**/*", route)
    pg.page.goto(url + "#t=30")
    pg.page.wait_for_function("window.replay && window.replay.ready")
    assert pg.page.evaluate("window.replay.dimension") == 3
    assert 29.9 <= pg.page.evaluate("window.replay.time") <= 30.0 + 1e-6
    faces, drawn = pg.page.evaluate("[window.replay.faces, window.replay.drawnFaces]")
    assert faces == 5194 and 0.2 * faces < drawn < faces  # the near wall is left out
    body = pg.page.evaluate("window.replay.body()")
    assert len(body) == 7
    x, y = pg.page.evaluate("window.replay.project(...window.replay.body().slice(0, 3))")
    img = pg.shot(str(tmp_path / "html3_30s.png"))
    assert yellow_pixels(img, x, y, 12) >= 40, "no body colour where the body is"
    pg.page.locator("#slider").fill(str(pg.page.evaluate("window.replay.n") - 1))
    pg.page.wait_for_function("window.replay.frame === window.replay.n - 1")
    end = pg.shot(str(tmp_path / "html3_end.png"))
    assert np.mean(np.any(end != img, axis=2)) > 0.001
    x1, y1 = pg.page.evaluate("window.replay.project(...window.replay.body().slice(0, 3))")
    assert yellow_pixels(end, x1, y1, 12) >= 40
    # a factor of safety per boom in the panel, the log's, and the least of them
    sc = load_scene(module3_run).decimate(20.0)
    k = int(np.argmin(sc.least_fos()))  # the most loaded frame: a factor below the cap
    assert sc.least_fos()[k] < 99
    pg.page.evaluate(f"window.replay.setFrame({k})")
    cells = pg.page.locator("#booms td.fos").all_inner_texts()
    assert len(cells) == 4
    for i, cell in enumerate(cells):
        f = sc.fos[k, i]
        if np.isinf(f):
            assert cell == "\u221e"
        elif f >= 99:
            assert cell == "\u2265 99"
        else:
            assert float(cell) == pytest.approx(f, abs=0.011)
    least = pg.page.locator("#least-fos").inner_text()
    assert least.endswith(f"(boom {int(np.argmin(sc.fos[k]))})")
    # colouring by factor of safety changes the booms' colours (and the picture)
    by_load = pg.page.evaluate("[0, 1, 2, 3].map(i => window.replay.boomColor(i))")
    before = pg.shot()
    pg.page.select_option("#mode", "fos")
    by_fos = pg.page.evaluate("[0, 1, 2, 3].map(i => window.replay.boomColor(i))")
    from reachbot.replay import style

    assert [tuple(c) for c in by_fos] == [style.fos_color(f) for f in sc.fos[k]]
    assert by_fos != by_load
    assert np.mean(np.any(pg.shot() != before, axis=2)) > 0.0005
    assert pg.errors == [] and blocked == []


def test_html_six_booms(browser, six_run, tmp_path):
    """A six-boom planar run's page: six booms from the scenario's shoulders to their tips,
    six gripper rings each in its boom's colour, six rows in the panel."""
    out = tmp_path / "six.html"
    proc = reachbot("export-html", six_run, "-o", out)
    assert proc.returncode == 0, proc.stderr
    pg = Page(browser)
    pg.page.goto(out.as_uri() + "#t=5")
    pg.page.wait_for_function("window.replay && window.replay.ready")
    assert pg.page.evaluate("[window.replay.booms, window.replay.dimension]") == [6, 2]
    sc = load_scene(six_run).decimate(20.0)
    k = pg.page.evaluate("window.replay.frame")
    np.testing.assert_allclose(pg.page.evaluate("window.replay.shoulders()"),
                               sc.base_points(k), atol=2e-3)
    np.testing.assert_allclose(pg.page.evaluate("window.replay.tips()"), sc.tips[k], atol=2e-3)
    assert len(pg.page.locator("#booms tr").all()) == 1 + 6
    pg.page.mouse.move(450, 350)
    pg.page.mouse.wheel(0, 700)  # zoom out: every tip in view
    pg.page.wait_for_timeout(300)
    img = pg.shot(str(tmp_path / "six.png"))
    from reachbot.replay import style

    for i, color in enumerate(style.boom_identity_colors(6)):
        x, y = pg.page.evaluate(f"window.replay.project(...window.replay.tips()[{i}])")
        assert 12 <= x < img.shape[1] - 12 and 12 <= y < img.shape[0] - 12, (i, x, y)
        patch = img[int(y) - 12:int(y) + 13, int(x) - 12:int(x) + 13]
        near = np.abs(patch - np.array(style.hex_rgb(color))).max(axis=2) <= 40
        assert near.sum() >= 8, f"boom {i}'s colour not at its tip"
    assert pg.errors == []


# --- the colour bar, the numbers and the first view, in the page ------------------------------

def _open(browser, path, fragment=""):
    pg = Page(browser)
    pg.page.goto(path.as_uri() + fragment)
    pg.page.wait_for_function("window.replay && window.replay.ready")
    return pg


def _ticks(pg):
    return pg.page.locator("#cb-ticks span").all_inner_texts()


@pytest.mark.parametrize("which", ["short_run", "module3_run"])
def test_html_colour_bar_numbers_and_first_view(browser, which, request, tmp_path):
    """The page's colour bar gives the quantity, its unit and the run's largest load (read here
    from trajectory.parquet), or the limit when asked; each boom's number is drawn on its boom
    in its colour; the first view holds every shoulder and boom tip of frame 0."""
    from replay_helpers import force_limit, largest_load, point_segment

    from reachbot.replay import style

    run = request.getfixturevalue(which)
    out = tmp_path / "replay.html"
    assert reachbot("export-html", run, "-o", out).returncode == 0
    peak, limit = largest_load(run), force_limit(run)
    pg = _open(browser, out)
    assert pg.page.evaluate("window.replay.frame") == 0
    w, h = pg.page.evaluate("window.replay.size")
    pts = pg.page.evaluate("window.replay.tips().concat(window.replay.shoulders())"
                           ".map(p => window.replay.project(...p))")
    for x, y in pts:
        assert 0 <= x <= w and 0 <= y <= h, (x, y, w, h)
    assert "axial load (N)" in pg.page.locator("#cb-title").inner_text()
    assert _ticks(pg) == [f"{-peak:.3g}", "0", f"+{peak:.3g}"]
    assert f"{peak:.3g} N" in pg.page.locator("#cb-note").inner_text()
    img = pg.shot(str(tmp_path / "labels.png"))
    labels = pg.page.evaluate("window.replay.boomLabels")
    shoulders = pg.page.evaluate("window.replay.shoulders().map(p => window.replay.project(...p))")
    tips = pg.page.evaluate("window.replay.tips().map(p => window.replay.project(...p))")
    colors = style.boom_identity_colors(len(tips))
    assert [lb["text"] for lb in labels] == [str(i) for i in range(len(tips))]
    for i, lb in enumerate(labels):
        p = np.array([lb["x"], lb["y"]])
        assert point_segment(p, np.array(shoulders[i]), np.array(tips[i])) < 1.0, i
        patch = img[int(p[1]) - 8:int(p[1]) + 9, int(p[0]) - 8:int(p[0]) + 9]
        ink = np.abs(patch - np.array(style.hex_rgb(colors[i]))).max(axis=2) <= 40
        assert ink.sum() >= 6, f"boom {i}'s number not drawn in its colour"
    # the limit, chosen in the page (as --load-scale limit chooses it first)
    pg.page.select_option("#scale", "limit")
    assert _ticks(pg) == [f"{-limit:.3g}", "0", f"+{limit:.3g}"]
    assert "force limit" in pg.page.locator("#cb-note").inner_text()
    pg.page.select_option("#mode", "fos")
    assert "factor of safety" in pg.page.locator("#cb-title").inner_text()
    assert _ticks(pg)[0].startswith("1") and _ticks(pg)[-1].startswith("4")
    assert pg.errors == []
    assert reachbot("export-html", run, "-o", out, "--load-scale", "limit").returncode == 0
    pg = _open(browser, out)
    assert _ticks(pg) == [f"{-limit:.3g}", "0", f"+{limit:.3g}"]
    assert pg.page.locator("#scale").input_value() == "limit"


@pytest.mark.parametrize("source", ["short.toml", "module"])
def test_html_preview_numbers_the_anchors(browser, source, tmp_path):
    """A planned scenario's page numbers each anchor it draws by its index in the scenario's
    world.anchors (the numbers start.grasp takes), beside that anchor."""
    from replay_helpers import DATA

    from reachbot.scenario.loader import load_scenario

    src = DATA / source if source.endswith(".toml") else source
    anchors = np.array(load_scenario(src).world.anchors, float)
    out = tmp_path / "plan.html"
    assert reachbot("export-html", src, "-o", out).returncode == 0
    pg = _open(browser, out)
    labels = pg.page.evaluate("window.replay.anchorLabels")
    assert len(labels) >= min(len(anchors), 4)
    if anchors.shape[1] == 2:  # the plane: every anchor is seen
        assert sorted(lb["index"] for lb in labels) == list(range(len(anchors)))
    for lb in labels:
        j = lb["index"]
        assert lb["text"] == str(j)
        a = list(anchors[j]) + [0.0] * (3 - anchors.shape[1])
        x, y = pg.page.evaluate(f"window.replay.project({a[0]}, {a[1]}, {a[2]})")
        assert abs(x - lb["x"]) < 1e-6 and abs(y - lb["y"]) < 1e-6
    # the numbers can be hidden
    pg.page.uncheck("#anchor-numbers")
    assert pg.page.evaluate("window.replay.anchorLabels") == []
    assert pg.errors == []
