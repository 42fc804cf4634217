"""A small GIF of the traversal, either dimension (:func:`save_animation`): the robot moving
through the world, its path drawn behind it.

The world is drawn once; each frame restores that background and draws only the moving artists
(blitting), and every frame is mapped onto one shared 96-colour palette. The GIF is written by
Pillow exactly as :class:`matplotlib.animation.PillowWriter` writes it (``save_all``, frame
``duration``, ``loop=0``), but a 150-frame animation takes about a second instead of several.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from reachbot.figures._style import (
    ANCHOR_COLOR,
    BODY_COLOR,
    BODY_DARK,
    WALL_COLOR,
    boom_color,
    grid,
    new_figure,
    stride,
    style,
)
from reachbot.figures.overview import RobotArtist, _bounds, robot_state
from reachbot.planning.waypoints import BODY, STAGE_NAMES

#: Frames per second and largest number of frames of the animation.
FPS = 10
MAX_FRAMES = 150
#: Resolution and width of the animation frames.
ANIMATION_DPI = 80
ANIMATION_WIDTH = 6.4
#: Colours in the palette shared by all frames.
PALETTE_COLORS = 96


def frame_rows(n: int, frames: int = MAX_FRAMES) -> np.ndarray:
    """Log rows shown in the animation: evenly spaced, first and last included.

    Parameters
    ----------
    n : int
        Number of log rows.
    frames : int
        Largest number of frames.

    Returns
    -------
    numpy.ndarray of int
    """
    if n == 0:
        return np.empty(0, int)
    frames = max(1, min(frames, n))
    return np.unique(np.round(np.linspace(0, n - 1, frames)).astype(int))


def save_animation(result, path: Path, *, frames: int = MAX_FRAMES, fps: int = FPS,
                   dpi: float = ANIMATION_DPI, width: float = ANIMATION_WIDTH, size=None,
                   elev: float = 25.0, azim: float = -60.0) -> Path:
    """Write an animated GIF of a run of either dimension.

    The frames are log rows spread evenly over the run (:func:`frame_rows`), each titled with
    its time, waypoint and stage; the scene is drawn per dimension (:func:`_scene2`: the walls,
    anchors and nominal paths of the plane with the planar robot; in 3D
    :func:`reachbot.figures.animation3d.scene3`: the terrain about the robot seen from
    ``elev``, ``azim``, with the body box and its booms), and written by
    :func:`write_blitted_gif`.

    Parameters
    ----------
    result : reachbot.api.SimulationResult
    path : pathlib.Path
        Output ``.gif`` file.
    frames : int
        Largest number of frames, spread evenly over the run (default 150).
    fps : int
        Frames per second (default 10).
    dpi : float
        Resolution of the frames.
    width : float
        Width of the planar frames, inches (their height follows the world's extent).
    size : (float, float), optional
        Width and height of the 3D frames, inches (default
        :data:`reachbot.figures.animation3d.ANIMATION_SIZE3`).
    elev, azim : float
        The view of a 3D run, degrees.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    ValueError
        If the result holds no logged rows.
    """
    path = Path(path)
    sc, data = result.scenario, result.data
    n = len(data["t"])
    rows = frame_rows(n, frames)
    if len(rows) == 0:
        raise ValueError("the result holds no logged rows to animate")
    idx = stride(n, 2000)
    with style():
        if result.dimension == 3:
            from reachbot.figures.animation3d import ANIMATION_SIZE3, scene3

            fig, title, moving, draw, keys = scene3(result, idx, dpi, size or ANIMATION_SIZE3,
                                                    elev, azim)
        else:
            fig, title, moving, draw, keys = _scene2(result, idx, dpi, width)

        def update(r: int) -> None:
            draw(r)
            stage = STAGE_NAMES[int(data["stage"][r])].replace("_", "-")
            title.set_text(f"{sc.name}    t = {data['t'][r]:.1f} s    "
                           f"waypoint {int(data['waypoint'][r])} ({stage})")

        write_blitted_gif(fig, [*moving, title], update, rows, path, fps, keys)
    return path


def _scene2(result, idx: np.ndarray, dpi: float, width: float):
    """The planar scene of :func:`save_animation`, framed on the robot (its body path, the
    nominal path and its booms' tips over the run, 0.5 m around; anchors and walls beyond are
    cut off): the background (walls, anchors, the nominal body and end-effector paths) and the moving artists (the body path so far through the log
    rows ``idx``, the planar robot). Returns the figure, the title, the moving artists, their
    ``draw(r)`` for a log row and the palette's key colours (none)."""
    sc, data, plan = result.scenario, result.data, result.plan
    anchors = np.asarray(sc.world.anchors, float)
    start = np.asarray(sc.start.body, float)
    nominal_body = np.array([start[:2]] + [w.end[:2] for w in plan.waypoints if w.kind == BODY])
    body_path = np.column_stack([data["body_x"][idx], data["body_y"][idx]])
    tips = [np.column_stack([data[f"tip{i}_x"][idx], data[f"tip{i}_y"][idx]])
            for i in range(sc.n_booms)]
    # framed on the robot: its path and its booms' tips over the run, not every anchor
    lo, hi = _bounds([nominal_body, body_path, *tips], margin=0.5)
    left, right, bottom, top = 0.5, 0.1, 0.42, 0.28
    aspect = (hi[1] - lo[1]) / max(hi[0] - lo[0], 1e-9)
    figsize = (width, float(np.clip((width - left - right) * aspect + bottom + top, 1.5, 8.0)))

    fig = new_figure(figsize, dpi)
    ax = fig.add_subplot(fig.add_gridspec(**grid(fig, left=left, right=right, bottom=bottom,
                                                 top=top))[0, 0])
    ax.grid(False)
    ax.set_aspect("equal", adjustable="box")
    for (x0, y0), (x1, y1) in np.asarray(sc.world.walls, float).reshape(-1, 2, 2):
        ax.plot([x0, x1], [y0, y1], color=WALL_COLOR, linewidth=3, zorder=1)
    ax.plot(anchors[:, 0], anchors[:, 1], "o", markersize=3, color=ANCHOR_COLOR, zorder=2)
    ax.plot(nominal_body[:, 0], nominal_body[:, 1], color=BODY_COLOR, linewidth=1.6,
            linestyle=(0, (4, 2.5)), zorder=3)
    for w in plan.waypoints:
        if w.kind != BODY:
            ax.plot([w.start[0], w.end[0]], [w.start[1], w.end[1]],
                    color=boom_color(w.boom), linewidth=1.6, alpha=0.4,
                    linestyle=(3.5 * (w.boom % 2), (3.5, 3.5)), zorder=3)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    # Moving artists are "animated": left out of the background, drawn per frame.
    (trail,) = ax.plot([], [], color=BODY_DARK, linewidth=1.0, zorder=4, animated=True)
    robot = RobotArtist(ax, *sc.robot.body_size, zorder=6,
                        shoulders=None if sc.robot.booms is None else sc.robot.shoulders())
    numbers = boom_numbers(ax, sc.n_booms)
    title = ax.set_title(" ", fontsize=8.5)

    def draw(r: int) -> None:
        k = int(np.searchsorted(idx, r, side="right"))
        trail.set_data(np.append(body_path[:k, 0], data["body_x"][r]),
                       np.append(body_path[:k, 1], data["body_y"][r]))
        pose, tips, attached = robot_state(data, r)
        robot.update(pose, tips, attached)
        place_numbers(numbers, robot.shoulders(pose), tips)

    return fig, title, [trail, *robot.artists(), *numbers], draw, ()


def boom_numbers(ax, n: int) -> list:
    """Each boom's number (from 0, the order of ``[[robot.booms]]`` and of the summaries) as a
    text artist in the boom's colour with a white halo, in a 2D or a 3D axes; placed by
    :func:`place_numbers`."""
    from reachbot.figures.overview import _HALO

    three_d = hasattr(ax, "get_zlim")
    out = []
    for i in range(n):
        at = (0.0, 0.0, 0.0) if three_d else (0.0, 0.0)
        out.append(ax.text(*at, str(i), color=boom_color(i), fontsize=7.5, fontweight="bold",
                           ha="center", va="center", path_effects=_HALO, zorder=8))
    return out


def place_numbers(numbers, base, tips) -> None:
    """Put each boom's number :data:`reachbot.replay.scene.LABEL_AT` of the way from its
    shoulder ``base`` to its tip ``tips`` (m, shapes (n, 2) or (n, 3)), as the replays do."""
    from reachbot.replay.scene import LABEL_AT

    base, tips = np.asarray(base, float), np.asarray(tips, float)
    at = base + LABEL_AT * (tips - base)
    for text, p in zip(numbers, at):
        if p.shape[0] == 3:
            text.set_position_3d(tuple(p))
        else:
            text.set_position(tuple(p))


def write_blitted_gif(fig, moving, update, rows, path: Path, fps: int, keys=()) -> None:
    """The frame loop and the GIF of both animations (the plane's and the 3D one's).

    The figure is drawn once without the ``moving`` artists (they are marked animated) as the
    background; each frame ``update(r)`` sets the artists for log row ``r``, the background is
    restored and only they are drawn (blitting). One palette of :data:`PALETTE_COLORS` serves
    all frames: made from the first and the last frame (the full trail) and a band of each
    colour of ``keys`` (colours small on the page that it would otherwise merge away). Written
    by Pillow (``save_all``, frame ``duration``, ``loop=0``).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        With an Agg canvas.
    moving : list of matplotlib.artist.Artist
    update : callable
        ``update(r)`` for a log row ``r``.
    rows : numpy.ndarray of int
        The log rows of the frames, in order.
    path : pathlib.Path
    fps : int
    keys : sequence of colours (matplotlib), optional
    """
    from matplotlib.colors import to_rgb
    from PIL import Image

    for artist in moving:
        artist.set_animated(True)
    canvas = fig.canvas
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)

    def render(r: int) -> Image.Image:
        update(r)
        canvas.restore_region(background)
        for artist in moving:
            fig.draw_artist(artist)
        rgba = np.asarray(canvas.buffer_rgba())
        return Image.fromarray(np.ascontiguousarray(rgba[..., :3]), "RGB")

    first, last = render(rows[0]), render(rows[-1])
    band = 12
    both = Image.new("RGB", (first.width, 2 * first.height + band * len(keys)))
    both.paste(first, (0, 0))
    both.paste(last, (0, first.height))
    for j, c in enumerate(keys):
        rgb = tuple(int(round(255 * v)) for v in to_rgb(c))
        both.paste(rgb, (0, 2 * first.height + band * j, first.width,
                         2 * first.height + band * (j + 1)))
    palette = both.quantize(colors=PALETTE_COLORS)
    images = [render(r).quantize(palette=palette, dither=Image.Dither.NONE) for r in rows]
    images[0].save(path, format="gif", save_all=True, append_images=images[1:],
                   duration=int(1000 / fps), loop=0)
