"""The animated GIF of a 3D run (reachbot.figures.animation.save_animation, its 3D scene
reachbot.figures.animation3d.scene3)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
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


def _numbers_on_booms(fig, numbers, booms, nb):
    """Each number's text is its boom's index, in its boom's colour, and its place on the
    picture (display pixels, projected as the axes draws) lies on its boom's drawn line, away
    from both ends."""
    from reachbot.palette import boom_color

    fig.canvas.draw()
    assert [t.get_text() for t in numbers] == [str(i) for i in range(nb)]
    for i, (text, line) in enumerate(zip(numbers, booms)):
        assert text.get_color() == boom_color(i)
        if hasattr(line, "get_data_3d"):
            c = _projected(line.axes, [text.get_position_3d()])[0]
            a, b = _projected(line.axes, np.column_stack(line.get_data_3d()))[:2]
        else:
            c = line.axes.transData.transform([text.get_position()])[0]
            a, b = line.axes.transData.transform(np.column_stack(line.get_data()))[:2]
        s = np.clip(np.dot(c - a, b - a) / np.dot(b - a, b - a), 0, 1)
        assert np.linalg.norm(c - (a + s * (b - a))) < 1.0, i  # pixels
        assert 0.2 < s < 0.8, i


def _projected(ax, points):
    from mpl_toolkits.mplot3d import proj3d

    p = np.asarray(points, float)
    px, py, _ = proj3d.proj_transform(p[:, 0], p[:, 1], p[:, 2], ax.get_proj())
    return ax.transData.transform(np.column_stack([px, py]))


def test_gif_numbers_each_boom_on_it(result3):
    """The 3D GIF's scene: each boom's number on its boom, in its colour."""
    from reachbot.figures.animation import stride
    from reachbot.figures.animation3d import scene3

    n = len(result3.data["t"])
    fig, title, moving, draw, keys = scene3(result3, stride(n, 2000), 80)
    nb = result3.scenario.n_booms
    fig.canvas.draw()  # the projection the frames are drawn with (write_blitted_gif's first draw)
    draw(n // 2)
    numbers = [a for a in moving if hasattr(a, "get_text")]
    _numbers_on_booms(fig, numbers, moving[2:2 + nb], nb)  # after the trail and the box


@pytest.fixture(scope="module")
def short_result():
    """The planar short traversal of the tests' data (tests/data/short.toml)."""
    import reachbot

    res = reachbot.simulate(reachbot.load_scenario(
        str(Path(__file__).parents[1] / "data" / "short.toml")))
    assert res.ok, res.message
    return res


def test_planar_gif_numbers_each_boom_on_it(short_result):
    from reachbot.figures.animation import _scene2, stride

    n = len(short_result.data["t"])
    fig, title, moving, draw, keys = _scene2(short_result, stride(n, 2000), 80, 6.4)
    draw(n // 2)
    numbers = [a for a in moving if hasattr(a, "get_text")]
    nb = short_result.scenario.n_booms
    _numbers_on_booms(fig, numbers, moving[2:2 + nb], nb)  # after the trail and the body


def test_planar_gif_is_framed_on_the_robot(tmp_path):
    """The planar GIF holds every boom tip of every frame, and not an anchor 5 m beyond them
    (the world is not framed, the robot is)."""
    import tomllib

    import tomli_w

    import reachbot
    from reachbot.figures.animation import _scene2, stride

    data = tomllib.loads((Path(__file__).parents[1] / "data" / "short.toml").read_text())
    data["world"]["anchors"].append([8.0, 4.0])
    path = tmp_path / "far.toml"
    path.write_bytes(tomli_w.dumps(data).encode())
    res = reachbot.simulate(reachbot.load_scenario(str(path)))
    d, n = res.data, len(res.data["t"])
    fig, *_ = _scene2(res, stride(n, 2000), 80, 6.4)
    ax = fig.axes[0]
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    for i in range(res.scenario.n_booms):
        x, y = d[f"tip{i}_x"], d[f"tip{i}_y"]
        assert np.all((x0 <= x) & (x <= x1) & (y0 <= y) & (y <= y1)), i
    assert x1 < 8.0 - 1.0
