"""The animated GIF of a 3D run (reachbot.figures.animation.save_animation, its 3D scene
reachbot.figures.animation3d.scene3)."""

from __future__ import annotations

import numpy as np
from PIL import Image

from reachbot.figures.animation import MAX_FRAMES, save_animation
from reachbot.figures.animation3d import terrain_in_view, view_box
from reachbot.figures._style import BODY_COLOR


def _frames(path):
    out = []
    with Image.open(path) as im:
        for k in range(im.n_frames):
            im.seek(k)
            out.append(np.asarray(im.convert("RGB")).astype(int))
    return out


def test_gif_of_a_3d_run(result3, tmp_path):
    path = save_animation(result3, tmp_path / "animation.gif")
    assert path == tmp_path / "animation.gif" and 20_000 < path.stat().st_size < 2_000_000
    with Image.open(path) as im:
        assert im.format == "GIF" and 1 < im.n_frames <= MAX_FRAMES
        assert im.info["loop"] == 0 and im.info["duration"] == 100
        assert im.size == (512, 448)
    frames = _frames(path)
    assert np.mean(np.any(frames[0] != frames[-1], axis=2)) > 0.002  # the robot moved
    body = np.array([int(BODY_COLOR[j:j + 2], 16) for j in (1, 3, 5)])
    for img in (frames[0], frames[len(frames) // 2], frames[-1]):  # the body in every frame
        assert np.sum(np.abs(img - body).max(axis=2) <= 12) >= 40


def test_gif_frames_are_bounded(result3, tmp_path):
    path = save_animation(result3, tmp_path / "few.gif", frames=12, fps=4)
    with Image.open(path) as im:
        assert 1 < im.n_frames <= 12 and im.info["duration"] == 250


def test_view_about_the_robot(result3):
    terrain = result3.scenario.world.surface()
    d = result3.data
    pts = np.concatenate([np.column_stack([d[f"{c}_x"], d[f"{c}_y"], d[f"{c}_z"]])
                          for c in ("body", "tip0", "tip1", "tip2", "tip3")])
    centre, edge = view_box(pts, terrain.bounds, margin=0.5)
    assert np.all(np.abs(pts - centre) <= edge / 2 + 1e-9)  # the robot is in view
    lo, hi = terrain.bounds
    assert edge <= np.max(hi - lo) + 1e-9  # no larger than the terrain
    v, f = terrain_in_view(terrain, centre, edge, max_faces=500)
    assert 0 < len(f) <= 500 and f.max() < len(v)


def test_spatial_save_writes_the_gif(result3, tmp_path):
    """A 3D result's ``save(animate="gif")`` writes the animation (:func:`save_animation`)."""
    out = result3.save(tmp_path / "run", figures=False, animate="gif")
    with Image.open(out / "animation.gif") as im:
        assert im.n_frames > 1
