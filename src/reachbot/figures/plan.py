"""A planned route over its world, of either dimension: anchors (coloured by strength when the
world has a strength model), the robot at each stance in order, the body path and the goal, and
below the quality of each stance along the route (:func:`plot_plan`). The map is drawn per
dimension (:func:`_draw_map2`: walls in the plane; :func:`_draw_map3`: the terrain about the
route in 3D), the rest is shared."""

from __future__ import annotations

import numpy as np

from reachbot.figures._style import BODY_COLOR, BODY_DARK, DPI, grid, new_figure, style
from reachbot.figures.overview import RobotArtist, _bounds, draw_world

#: Written into the PNG's text chunk: an existing ``--figure`` file is replaced only if it
#: carries it.
PNG_SIGNATURE = "plan figure written by reachbot"


def plot_plan(result, ax=None, *, elev: float = 25.0, azim: float = -60.0, figsize=None,
              dpi: float = DPI):
    """Draw a plan of either dimension: the world, the robot at each stance with the stance
    numbers, the body path, the goal, and the stances' qualities below.

    The quality panel shows each stance's hold capability (the booms holding while the next
    one moves) and wrench capability (:attr:`PlanResult.stances`; N, in 3D under gravity in
    times the body's weight) and, on a second axis, in the plane its probability of no grip
    failure (a strength model) or else its least boom factor of safety, in 3D the largest share
    of a joint's limit holding takes (and the probability of no grip failure with a strength
    model).

    Parameters
    ----------
    result : reachbot.planning.result.PlanResult
    ax : sequence of two matplotlib.axes.Axes, optional
        A planar plan only: axes for the map and for the quality panel; by default a new
        figure (a 3D plan always draws its own, its map on 3D axes).
    elev, azim : float
        The view of a 3D map, degrees (matplotlib's convention).
    figsize : tuple of float, optional
    dpi : float

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    ValueError
        ``ax`` given for a 3D plan.
    """
    sc = result.scenario
    stances = result.stances
    poses = np.array([s["pose"] for s in stances] + [list(result.route.goal_pose)], float)
    anchors = np.asarray(sc.world.anchors, float)
    three = sc.dimension == 3
    if three and ax is not None:
        raise ValueError("ax: a 3D plan draws its own 3D axes")
    with style():
        if three:
            fig, ax_map, ax_q = _draw_map3(result, poses, anchors, elev, azim, figsize, dpi)
        else:
            fig, ax_map, ax_q = _draw_map2(result, poses, anchors, ax, figsize, dpi)
        ax_map.set_title(f"{sc.name}: {len(result.route.moves)} end-effector moves to "
                         f"({', '.join(f'{v:g}' for v in result.goal)}), objective "
                         f"{result.objective}")
        _plan_qualities(ax_q, result)
    return fig


def _draw_map2(result, poses, anchors, ax, figsize, dpi):
    """The planar map of :func:`plot_plan`: walls and anchors, the robot at each stance and at
    the goal. Returns the figure, the map's and the quality panel's axes."""
    sc = result.scenario
    route = result.route
    stances = result.stances
    strength = sc.world.anchor_strength
    lo, hi = _bounds([anchors, poses[:, :2]], margin=0.6)
    if ax is None:
        aspect = (hi[1] - lo[1]) / max(hi[0] - lo[0], 1e-9)
        w_in = 10.0
        h_map = float(np.clip((w_in - 1.4) * aspect, 2.0, 6.5))
        fig = new_figure(figsize or (w_in, h_map + 3.2), dpi)
        gs = fig.add_gridspec(2, 1, height_ratios=[h_map, 1.9],
                              **grid(fig, 2, 1, left=0.75, right=0.9, top=0.4, bottom=0.55,
                                     hgap=0.75))
        ax_map, ax_q = fig.add_subplot(gs[0]), fig.add_subplot(gs[1])
    else:
        ax_map, ax_q = ax
        fig = ax_map.get_figure()
    ax_map.grid(False)
    ax_map.set_aspect("equal", adjustable="box")
    centre = poses[:, :2].mean(axis=0)
    if strength is not None:
        st = np.asarray(strength, float)
        dots = draw_world(ax_map, sc, centre, anchor_color=st[:, 0], cmap="viridis")
        fig.colorbar(dots, ax=ax_map, fraction=0.03, pad=0.01,
                     label="mean normal strength (N)")
    else:
        draw_world(ax_map, sc, centre)
    ax_map.plot(poses[:, 0], poses[:, 1], color=BODY_COLOR, linewidth=1.6,
                linestyle=(0, (4, 2.5)), zorder=3, label="body path")
    length, width = sc.robot.body_size
    shoulders = sc.robot.shoulders()
    every = [True] * len(shoulders)
    labels: dict = {}
    for k, s in enumerate(stances):
        robot = RobotArtist(ax_map, length, width, alpha=1.0 if k == 0 else 0.45,
                            zorder=6 if k == 0 else 5, shoulders=shoulders)
        robot.update(s["pose"], anchors[s["stance"]], every)
        labels.setdefault(tuple(np.round(s["pose"][:2], 3)), []).append(str(k))
    for where, ks in labels.items():       # stances taken at one pose share a label
        ax_map.annotate(",".join(ks), where, xytext=(0, 9), textcoords="offset points",
                        ha="center", fontsize=8, fontweight="bold", color=BODY_DARK,
                        zorder=8)
    g = route.goal_pose
    RobotArtist(ax_map, length, width, zorder=6, shoulders=shoulders).update(
        g, anchors[stances[-1]["stance"]], every)
    ax_map.plot(g[0], g[1], marker="*", markersize=10, color="#d62728", linestyle="none",
                zorder=9, label="goal")
    ax_map.set_xlim(lo[0], hi[0])
    ax_map.set_ylim(lo[1], hi[1])
    ax_map.set_xlabel("x (m)")
    ax_map.set_ylabel("y (m)")
    ax_map.legend(loc="upper right", fontsize=7, frameon=True)
    return fig, ax_map, ax_q


def _plan_qualities(ax_q, result) -> None:
    """The quality panel of :func:`plot_plan` (see there), either dimension."""
    sc = result.scenario
    stances = result.stances
    if sc.dimension == 3:
        strength = sc.world.anchor_strength
        use = [s["hold_use"] for s in stances]
        right = (use, "holding: largest share of a limit",
                 "share of a limit" if strength is None else "share of a limit, probability",
                 (0.0, max(1.0 if strength is None else 1.05, 1.05 * max(use))))
        more = () if strength is None else (([s["grip_probability"] for s in stances],
                                             "P(no grip fails)"),)
        if float(np.linalg.norm(sc.world.gravity)) > 0.0:
            _draw_qualities(ax_q, stances, "times the weight", "hold capability: booms "
                            "holding while the next moves", "all booms of the stance", right,
                            more)
            return
    else:
        more = ()
        p = [s["grip_probability"] for s in stances]
        if None in p:     # no strength model: the stances' least factor of safety instead
            f = [np.nan if s["least_fos"] is None else s["least_fos"] for s in stances]
            top = np.nanmax(f) if np.isfinite(f).any() else 1.0
            right = (f, "least boom factor of safety (controller's distribution)",
                     "factor of safety", (0.0, 1.05 * max(1.0, top)))
        else:
            right = (p, "P(no grip fails)", "probability", (min(0.9, min(p) - 0.02), 1.005))
    _draw_qualities(ax_q, stances, "N", "hold capability (N): booms holding while the next "
                    "moves", "wrench capability of the stance (N)", right, more)


def _draw_qualities(ax, stances, unit: str, hold_label: str, wrench_label: str,
                    right, more_right=()) -> None:
    """The quality panel under a plan: hold and wrench capability of each stance in order, and
    ``right = (values, label, ylabel, ylim)`` on a second axis (with ``more_right``, more
    ``(values, label)`` on it), one legend for all."""
    idx = np.arange(len(stances))
    ax.plot(idx, [s["hold_capability"] for s in stances], marker="o", color=BODY_DARK,
            label=hold_label)
    ax.plot(idx, [s["wrench_capability"] for s in stances], marker="s", color=BODY_COLOR,
            label=wrench_label)
    ax.set_xticks(idx)
    ax.set_xlabel("stance (0: start)")
    ax.set_ylabel(unit)
    ax.set_ylim(bottom=0.0)
    values, label, ylabel, ylim = right
    ax_r = ax.twinx()
    ax_r.plot(idx, values, marker="^", color="#d62728", linestyle=":", label=label)
    for extra, extra_label in more_right:
        ax_r.plot(idx, extra, marker="v", color="#6a3d9a", linestyle="-.", label=extra_label)
    ax_r.set_ylim(*ylim)
    ax_r.set_ylabel(ylabel)
    ax_r.grid(False)
    lines = ax.get_legend_handles_labels()
    more = ax_r.get_legend_handles_labels()
    ax.legend(lines[0] + more[0], lines[1] + more[1], fontsize=6.5, loc="lower left")


def _draw_map3(result, poses, anchors, elev, azim, figsize, dpi):
    """The 3D map of :func:`plot_plan`: the terrain and the anchors about the route (the poses
    and the anchors gripped, 0.75 m around, a cube), the robot at each stance and at the goal
    (body box and booms to their anchors), the anchors coloured by mean normal strength with a
    strength model. Returns the figure, the map's and the quality panel's axes."""
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    from reachbot.figures._style import ANCHOR_COLOR
    from reachbot.figures.animation3d import frame_view3
    from reachbot.figures.spatial import MAX_DRAWN_FACES, _box_edges
    from reachbot.palette import boom_color
    from reachbot.model.rotations import quat_to_matrix

    sc, route, stances = result.scenario, result.route, result.stances
    shoulders = np.array([b.shoulder for b in sc.robot.booms], float)
    fig = new_figure(figsize or (8.0, 8.6), dpi)
    gs = fig.add_gridspec(2, 1, height_ratios=[3.2, 1.0], left=0.08, right=0.9, top=0.95,
                          bottom=0.07, hspace=0.12)
    ax = fig.add_subplot(gs[0], projection="3d")
    ax_q = fig.add_subplot(gs[1])
    # the region of the route: the poses and the anchors gripped, 0.75 m around, a cube
    used = sorted({a for s in stances for a in s["stance"]})
    pts = np.vstack([poses[:, :3], anchors[used]])
    mid = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    half = 0.5 * float(np.max(pts.max(axis=0) - pts.min(axis=0))) + 0.75
    lo, hi = mid - half, mid + half
    faces = sc.world.surface().triangles
    inside = np.all((faces.min(axis=1) <= hi) & (faces.max(axis=1) >= lo), axis=1)
    faces = faces[inside]
    k = max(1, int(np.ceil(len(faces) / MAX_DRAWN_FACES)))
    ax.add_collection3d(Poly3DCollection(faces[::k], facecolor="#d9d9d9",
                                         edgecolor="#b0b0b0", linewidths=0.15, alpha=0.1))
    near = np.all((anchors >= lo) & (anchors <= hi), axis=1)
    strength = sc.world.anchor_strength
    if strength is None:
        ax.scatter(*anchors[near].T, s=6, color=ANCHOR_COLOR, alpha=0.5, depthshade=False,
                   label="anchors")
        ax.scatter(*anchors[used].T, s=18, color=ANCHOR_COLOR, depthshade=False,
                   label="anchors gripped")
    else:  # coloured by mean normal strength, one scale for all
        mu = np.asarray(strength, float)[:, 0]
        kw = dict(cmap="viridis", vmin=float(mu.min()), vmax=float(mu.max()), depthshade=False)
        dots = ax.scatter(*anchors[near].T, s=6, c=mu[near], alpha=0.6, label="anchors", **kw)
        ax.scatter(*anchors[used].T, s=22, c=mu[used], edgecolors="k", linewidths=0.4,
                   label="anchors gripped", **kw)
        fig.colorbar(dots, ax=ax, shrink=0.5, pad=0.08, label="mean normal strength (N)")
    ax.plot(*poses[:, :3].T, "--", color=BODY_COLOR, lw=1.4, label="body path")
    entries = [(s["pose"], s["stance"], str(k)) for k, s in enumerate(stances)]
    entries.append((list(route.goal_pose), stances[-1]["stance"], None))
    for pose, stance, label in entries:
        p, q = np.asarray(pose[:3], float), np.asarray(pose[3:], float)
        ax.add_collection3d(Line3DCollection(_box_edges(p, q, sc.robot.body_size),
                                             colors=BODY_DARK, linewidths=0.8))
        R = quat_to_matrix(q)
        for i, a in enumerate(stance):
            ax.plot(*np.stack([p + R @ shoulders[i], anchors[a]]).T, color=boom_color(i),
                    lw=0.8, alpha=0.8)
        if label is not None:
            ax.text(*(p + np.array([0.0, 0.0, 0.3])), label, fontsize=8,
                    fontweight="bold", color=BODY_DARK)
    g = np.asarray(route.goal_pose[:3], float)
    ax.scatter(*g, marker="*", s=90, color="#d62728", depthshade=False, label="goal")
    frame_view3(ax, lo, hi, elev, azim)
    ax.legend(loc="upper left", fontsize=7)
    return fig, ax, ax_q


def save_plan_figure(result, path, field: str = "--figure", check: bool = True):
    """Draw :func:`plot_plan` into a PNG file carrying :data:`PNG_SIGNATURE`, atomically
    (:func:`reachbot.outputs.write_file`; ``check=False`` inside a run folder being written).
    """
    import io

    from PIL import Image, PngImagePlugin

    from reachbot.outputs import write_file

    fig = plot_plan(result)
    fig.canvas.draw()
    w, h = fig.canvas.get_width_height(physical=True)
    image = Image.frombuffer("RGBA", (w, h), fig.canvas.buffer_rgba(), "raw", "RGBA", 0, 1)
    info = PngImagePlugin.PngInfo()
    info.add_text("Software", PNG_SIGNATURE)
    buf = io.BytesIO()
    res = round(float(fig.dpi))
    image.convert("RGB").save(buf, format="png", compress_level=3, dpi=(res, res), pnginfo=info)
    if check:
        return write_file(path, buf.getvalue(), field=field, signature=PNG_SIGNATURE)
    from pathlib import Path

    Path(path).write_bytes(buf.getvalue())
    return Path(path)
