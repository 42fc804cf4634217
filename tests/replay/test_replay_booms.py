"""Replays of a planar robot of other than four booms (``tests/data/six_booms.toml``): the
scene, the panel, the viewer, the HTML file and the video all hold six booms on the shoulders
of the run's scenario, each in its own colour."""

from __future__ import annotations


import numpy as np
import pyarrow.parquet as pq
from replay_helpers import free_port, reachbot

from reachbot.replay import style
from reachbot.replay.scene import load_scene


def test_six_boom_scene(six_run):
    from reachbot.model.kinematics import shoulder_position
    from reachbot.scenario.loader import load_scenario

    sc = load_scene(six_run)
    table = pq.read_table(six_run / "trajectory.parquet")
    shoulders = load_scenario(six_run / "scenario.toml").robot.shoulders()
    assert sc.n_booms == 6 and sc.tips.shape == (sc.n_frames, 6, 3) and sc.fos_logged
    np.testing.assert_array_equal(sc.shoulders[:, :2], shoulders)
    for i in range(6):
        np.testing.assert_array_equal(sc.tips[:, i, 0], table.column(f"tip{i}_x").to_numpy())
        np.testing.assert_array_equal(sc.fos[:, i], table.column(f"fos{i}").to_numpy())
    phi = table.column("body_phi").to_numpy()
    k = sc.n_frames // 2
    x, y = sc.body[k, :2]
    np.testing.assert_allclose(sc.base_points(k)[:, :2],
                               [shoulder_position(x, y, phi[k], cx, cy) for cx, cy in shoulders],
                               atol=1e-12)
    # booms 4 and 5 (the middles of the long sides) hold their anchors throughout
    grip = sc.attached[k]
    d = np.min(np.linalg.norm(sc.tips[k][grip][:, None] - sc.anchors[None], axis=2), axis=1)
    assert grip[4] and grip[5] and np.all(d < 1e-6)


def test_six_boom_panel_and_viewer(six_run):
    from reachbot.replay.viewer import Replay, panel_markdown

    sc = load_scene(six_run)
    text = panel_markdown(sc, sc.n_frames // 2)
    assert sum(line.startswith(tuple(f"| {i} |" for i in range(6)))
               for line in text.splitlines()) == 6
    replay = Replay(sc, port=free_port()).start()
    try:
        replay.seek(sc.duration / 2)
        k, small = replay.frame, replay.scene
        pts = np.asarray(replay.h_booms.points)
        assert pts.shape == (6, 2, 3) and len(replay.h_grips) == 6
        np.testing.assert_allclose(pts[:, 0], small.base_points(k), atol=1e-6)
        np.testing.assert_allclose(pts[:, 1], small.tips[k], atol=1e-6)
        # each shoulder marked in its boom's colour
        np.testing.assert_allclose([h.position for h in replay.h_shoulders],
                                   small.base_points(k), atol=1e-6)
        assert [tuple(h.color) for h in replay.h_shoulders] == [
            style.hex_rgb(c) for c in style.boom_identity_colors(6)]
    finally:
        replay.stop()


def test_six_boom_html(six_run, tmp_path):
    import json
    import re

    out = tmp_path / "six.html"
    proc = reachbot("export-html", six_run, "-o", out)
    assert proc.returncode == 0, proc.stderr
    text = out.read_text()
    data = json.loads(re.search(r'<script id="scene-data" type="application/json">(.*?)'
                                r"</script>", text, re.S).group(1))
    assert data["n_booms"] == 6 and len(data["shoulders"]) == 6
    assert data["boom_colors"] == list(style.boom_identity_colors(6))
    assert len(set(data["boom_colors"])) == 6
    assert all(f"tip{i}_x" in data["channels"] and f"fos{i}" in data["channels"]
               for i in range(6))


def _ring_pixels(img, x, y, color, half=14, tol=45) -> int:
    patch = img[max(int(y - half), 0):int(y + half), max(int(x - half), 0):int(x + half)]
    return int(np.sum(np.abs(patch.astype(int) - np.array(color)).max(axis=2) <= tol))


def test_six_boom_video(six_run, tmp_path):
    """The video of six booms: the frame count of its timing, and in a frame each boom's tip
    ringed in that boom's own colour."""
    import imageio.v3 as iio

    from reachbot.replay.video import FrameRenderer, frame_times

    out = tmp_path / "six.mp4"
    proc = reachbot("animate", six_run, "-o", out, "--fps", "10", "--speed", "20", "-q")
    assert proc.returncode == 0, proc.stderr
    sc = load_scene(six_run)
    frames = iio.imread(out, plugin="FFMPEG", index=None)
    assert frames.shape[0] == len(frame_times(sc, 10, 20))
    r = FrameRenderer(sc, (640, 368))
    k = sc.n_frames // 2
    img = r.render(k)
    colors = [style.hex_rgb(c) for c in style.boom_identity_colors(6)]
    for i in range(6):
        x, y = (v / 2 for v in r.px(*sc.tips[k, i]))  # drawn at twice the size, halved
        assert _ring_pixels(img, x, y, colors[i]) >= 8, f"boom {i}'s colour not at its tip"
    assert len(set(colors)) == 6
