"""What the replays say about their colours and numbers, and what their first view shows, in
both dimensions: the colour bar's range is the run's largest load (or the force limit, by
choice), each boom's number sits on its boom, each anchor's number is its index in the
scenario's anchor list, and the first view of every replay holds every boom tip of the first
frame. Each expected value is computed here from the run folder's own files."""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest
from replay_helpers import DATA, force_limit, free_port, largest_load, page_data, point_segment
from replay_helpers import reachbot

from reachbot.replay import style
from reachbot.replay.scene import load_scene


# --- the load scale: the run's by default, the limit by choice -----------------------------------

@pytest.mark.parametrize("which", ["short_run", "module3_run"])
def test_colour_bar_range_is_the_runs_largest_load(which, request, tmp_path):
    run = request.getfixturevalue(which)
    peak, limit = largest_load(run), force_limit(run)
    assert 0 < peak < limit  # a run whose loads stay under the limit: the scales differ
    sc = load_scene(run)
    bar = style.color_scale(sc)
    assert bar.range == pytest.approx((-peak, peak), rel=1e-12)
    assert f"{peak:.3g} N" in bar.note and "N" in bar.title
    assert style.color_scale(sc, basis="limit").range == pytest.approx((-limit, limit))
    assert style.color_scale(sc, "fos").range == (1.0, 4.0)
    # the HTML file: the run's scale (of the whole run, not of the decimated frames) first
    out = tmp_path / "r.html"
    assert reachbot("export-html", run, "-o", out).returncode == 0
    data = page_data(out)
    assert data["load_scale"] == "run"
    assert data["scales"]["run"]["range"] == pytest.approx([-peak, peak], rel=1e-12)
    assert data["scales"]["limit"]["range"] == pytest.approx([-limit, limit])
    # --load-scale limit: the limit first
    proc = reachbot("export-html", run, "-o", out, "--load-scale", "limit")
    assert proc.returncode == 0, proc.stderr
    assert page_data(out)["load_scale"] == "limit"
    # the video's colours
    from reachbot.replay.video import FrameRenderer

    assert FrameRenderer(sc, (320, 176)).colors.range == pytest.approx((-peak, peak))
    assert FrameRenderer(sc, (320, 176), load_scale="limit").colors.scale == pytest.approx(limit)


def test_sub_newton_loads_are_not_all_grey(short_run):
    """Loads a tenth of the run's (all under 1 N on a 5 N limit): on the run's scale the most
    loaded boom is in full colour; on the limit's they are all near grey."""
    sc = load_scene(short_run)
    sc.tension = sc.tension * 0.1
    peak = float(np.nanmax(np.abs(sc.tension)))
    assert peak < 1.0 < force_limit(short_run)
    k, i = np.unravel_index(np.nanargmax(np.abs(sc.tension)), sc.tension.shape)
    full = style.color_scale(sc).scale
    assert style.boom_color(sc, k, i, "load", full) in (style.TENSION, style.COMPRESSION)
    limit = style.color_scale(sc, basis="limit").scale
    grey = np.array(style.UNLOADED)
    on_limit = np.array(style.boom_color(sc, k, i, "load", limit))
    on_run = np.array(style.boom_color(sc, k, i, "load", full))
    assert np.abs(on_run - grey).max() > 2 * np.abs(on_limit - grey).max()


def test_bad_load_scale_is_one_line(short_run, tmp_path):
    for command in (("export-html", short_run, "-o", tmp_path / "x.html"),
                    ("animate", short_run, "-o", tmp_path / "x.gif")):
        proc = reachbot(*command, "--load-scale", "peak")
        assert proc.returncode == 2
        assert proc.stderr.strip().splitlines() == [
            "error: --load-scale: must be run or limit (got 'peak')"]
        assert not list(tmp_path.glob("x.*"))


# --- the video: boom numbers on the booms, anchor numbers in a preview, the robot in view -------

def _near_color(img, x, y, color, half=9, tol=40) -> int:
    h, w, _ = img.shape
    patch = img[max(int(y) - half, 0):min(int(y) + half + 1, h),
                max(int(x) - half, 0):min(int(x) + half + 1, w)].astype(int)
    return int(np.sum(np.abs(patch - np.array(color)).max(axis=2) <= tol))


@pytest.mark.parametrize("which", ["short_run", "module3_run"])
def test_video_frame_numbers_booms_and_shows_every_tip(which, request):
    from reachbot.replay.video import BAR, TOP, FrameRenderer

    run = request.getfixturevalue(which)
    sc = load_scene(run)
    w, h = 640, 368
    r = FrameRenderer(sc, (w, h))
    rings = [style.hex_rgb(c) for c in style.boom_identity_colors(sc.n_booms)]
    for k in (0, sc.n_frames // 2, sc.n_frames - 1):
        img = r.render(k)
        base = sc.base_points(k)
        # every tip and shoulder inside the picture, between the caption and the colour bar
        for p in r.frame_px(k, np.concatenate([sc.tips[k], base])):
            assert 0 <= p[0] < w and TOP / 2 <= p[1] < h - BAR / 2, (k, p)
        labels = sc.boom_label_points(k)
        for i in range(sc.n_booms):
            # the number sits on its boom, between its shoulder and its tip
            assert point_segment(labels[i], base[i], sc.tips[k, i]) < 1e-9
            assert 0.2 < np.linalg.norm(labels[i] - base[i]) / np.linalg.norm(
                sc.tips[k, i] - base[i]) < 0.8
            x, y = r.frame_px(k, labels[i])[0]
            assert _near_color(img, x, y, rings[i]) >= 6, f"boom {i}'s number not on it"
            tx, ty = r.frame_px(k, sc.tips[k, i])[0]
            assert _near_color(img, tx, ty, rings[i]) >= 6, f"boom {i}'s ring not at its tip"


def test_video_preview_numbers_the_anchors():
    """A planned scenario's video numbers each anchor by its index in world.anchors, drawn
    beside the anchor the scenario file lists under that index."""
    from reachbot.replay.video import FrameRenderer

    listed = tomllib.loads((DATA / "short.toml").read_text())["world"]["anchors"]
    sc = load_scene(DATA / "short.toml")
    r = FrameRenderer(sc, (640, 368))
    assert [j for j, _, _ in r.anchor_labels] == list(range(len(listed)))
    img = r.render(0)
    for j, a in enumerate(listed):
        x, y = r.frame_px(0, [a[0], a[1], 0.0])[0]
        assert _near_color(img, x, y, style.ANCHOR, half=3, tol=30) >= 4, j
        # the number's ink just above and to the right of the anchor
        assert _near_color(img, x + 9, y - 9, style.ANCHOR, half=7, tol=60) >= 4, j
    # a run does not number its anchors unless asked
    assert FrameRenderer(sc, (320, 176), anchor_numbers=False).anchor_labels == []


# --- the viewer: the same numbers and a first camera that holds the robot -----------------------

def _in_view(points, cam) -> np.ndarray:
    """Whether world points are inside the viewer's first view (a pinhole camera at
    ``position`` looking at ``look_at``, z up, vertical field of view ``fov``; the page at
    least as wide as it is high)."""
    eye, at = np.array(cam.position), np.array(cam.look_at)
    f = (at - eye) / np.linalg.norm(at - eye)
    r = np.cross(f, [0.0, 0.0, 1.0])
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    d = np.asarray(points, float) - eye
    depth = d @ f
    t = math.tan(cam.fov / 2)
    return (depth > 0) & (np.abs(d @ r) <= t * depth) & (np.abs(d @ u) <= t * depth)


@pytest.mark.parametrize("which", ["short_run", "module3_run"])
def test_viewer_labels_colour_bar_and_camera(which, request):
    from reachbot.replay.viewer import Replay

    run = request.getfixturevalue(which)
    peak = largest_load(run)
    replay = Replay(load_scene(run), port=free_port()).start()
    try:
        sc = replay.scene
        cam = replay.server.initial_camera
        assert _in_view(np.concatenate([sc.tips[0], sc.base_points(0)]), cam).all()
        # the whole world is not in view: the camera is on the robot
        lo, hi = sc.bounds()
        assert np.linalg.norm(np.array(cam.position) - np.array(cam.look_at)) < \
            2 * np.linalg.norm(hi - lo)
        assert f"{peak:.3g} N" in replay.g_bar.content and "axial load (N)" in \
            replay.g_bar.content
        replay.seek(float(sc.t[sc.n_frames // 2]))
        k = replay.frame
        for i, h in enumerate(replay.h_boom_labels):
            assert h.text == str(i)
            assert point_segment(np.array(h.position), sc.base_points(k)[i],
                                 sc.tips[k, i]) < 1e-5
        assert not any(h.visible for h in replay.h_anchor_labels)  # a run: off until asked
        replay.g_scale.value = "limit"
        assert f"{force_limit(run):.3g} N, the force limit" in replay.g_bar.content
        if sc.fos_logged:
            replay.g_mode.value = "fos"
            assert "factor of safety" in replay.g_bar.content
    finally:
        replay.stop()


@pytest.mark.parametrize("source", [DATA / "short.toml", "module"])
def test_viewer_preview_numbers_the_anchors(source):
    from reachbot.replay.viewer import Replay
    from reachbot.scenario.loader import load_scenario

    anchors = np.array(load_scenario(source).world.anchors, float)
    anchors = np.column_stack([anchors, np.zeros((len(anchors), 3 - anchors.shape[1]))])
    replay = Replay(load_scene(source), port=free_port()).start()
    try:
        labels = replay.h_anchor_labels
        assert len(labels) == len(anchors)
        for j, h in enumerate(labels):
            assert h.text == str(j) and h.visible
            np.testing.assert_allclose(h.position, anchors[j], atol=1e-6)
        sc = replay.scene
        assert _in_view(sc.tips[0], replay.server.initial_camera).all()
    finally:
        replay.stop()


# --- the HTML page's first camera -----------------------------------------------------------

@pytest.mark.parametrize("which", ["short_run", "module3_run"])
def test_html_first_camera_holds_every_tip(which, request):
    """The page's camera (its own projection, written again here from its data: an orbit of
    yaw and pitch about the body at ``dist``, focal length ``min(W, H) / (2 half_view)``)
    puts every boom tip of frame 0 inside any page at least as large as its smaller side."""
    from reachbot.replay.html import payload

    sc = load_scene(request.getfixturevalue(which))
    cam = payload(sc.select([0]), full=sc)["camera"]
    yaw, pitch, dist, t = cam["yaw"], cam["pitch"], cam["dist"], cam["half_view"]
    eye_dir = np.array([math.cos(pitch) * math.cos(yaw), math.cos(pitch) * math.sin(yaw),
                        math.sin(pitch)])
    centre = sc.body[0, :3]
    eye = centre + dist * eye_dir
    f = -eye_dir
    r = np.array([f[1], -f[0], 0.0]) / np.hypot(f[0], f[1])
    u = np.cross(r, f)
    d = np.concatenate([sc.tips[0], sc.base_points(0)]) - eye
    depth = d @ f
    assert np.all(depth > 0)
    assert np.all(np.abs(d @ r) <= t * depth) and np.all(np.abs(d @ u) <= t * depth)
    # and it is framed on the robot: the tips fill a good part of the view
    assert np.max(np.maximum(np.abs(d @ r), np.abs(d @ u)) / depth) > 0.5 * t


def test_preview_numbers_sampled_anchors_as_start_grasp_takes_them(tmp_path):
    """Sampled anchors ([world.sample]) exist only once sampled: the preview numbers them, and
    the anchor numbered start.grasp[i] is where the simulator puts boom i's tip at t = 0."""
    import tomli_w

    import reachbot
    from reachbot.replay.video import FrameRenderer
    from reachbot.replay.viewer import Replay
    from reachbot.scenario.loader import load_data, load_scenario

    data = load_data("module")
    data["world"].pop("anchors")
    data["world"].pop("strength", None)
    data["world"]["sample"] = {"count": 40, "seed": 3}
    data["start"]["grasp"] = "auto"
    data["waypoint"] = [w for w in data["waypoint"] if "body" in w][:1]
    data.setdefault("sim", {})["max_time"] = 0.05
    path = tmp_path / "sampled.toml"
    path.write_bytes(tomli_w.dumps(data).encode())
    sc = load_scenario(path)
    grasp = list(sc.start.grasp)
    log = reachbot.simulate(sc).data
    tips0 = np.array([[log[f"tip{i}_{a}"][0] for a in "xyz"] for i in range(len(grasp))])
    replay = Replay(load_scene(path), port=free_port()).start()
    try:
        by_text = {h.text: np.array(h.position) for h in replay.h_anchor_labels}
        assert len(by_text) == 40
        for i, j in enumerate(grasp):
            np.testing.assert_allclose(by_text[str(j)], tips0[i], atol=1e-6)
    finally:
        replay.stop()
    r = FrameRenderer(load_scene(path), (320, 176))
    drawn = {j: (x, y) for j, x, y in r.anchor_labels}
    for i, j in enumerate(grasp):
        if j in drawn:  # on a face the view sees
            np.testing.assert_allclose(drawn[j], r.px(*tips0[i]), atol=1e-6)
