"""The 3D scene of the GIF of a traversal (:func:`reachbot.figures.animation.save_animation`):
the robot moving over the terrain, its path drawn behind it.

:func:`scene3` draws, from a fixed view (``elev``, ``azim`` in degrees, matplotlib's
convention, as the 3D :func:`reachbot.figures.overview.plot_overview`), the terrain faint (the
faces about the robot, simplified to at most :data:`MAX_FACES`), the anchors and the nominal
body path once, and returns the moving artists: the actual body path so far, the body box at
its attitude, the booms from their shoulders to their tips, each boom's number on it and the
grippers (filled: closed, hollow: open). The frames, the title and the GIF are :func:`save_animation`'s, the same in both
dimensions.
"""

from __future__ import annotations

import numpy as np

from reachbot.figures._style import ANCHOR_COLOR, BODY_COLOR, BODY_DARK, new_figure

#: Width and height of the frames, inches.
ANIMATION_SIZE3 = (6.4, 5.6)
#: Most terrain faces drawn (the faces about the robot, simplified beyond).
MAX_FACES = 4000
#: How far the view reaches beyond the body path, the tips and the nominal path, m.
VIEW_MARGIN = 0.6


def view_box(points, terrain_bounds, margin: float = VIEW_MARGIN):
    """Centre and edge of the cube shown: about the finite ``points`` (N, 3) with ``margin``,
    no larger than the terrain's box."""
    p = np.asarray(points, float).reshape(-1, 3)
    p = p[np.all(np.isfinite(p), axis=1)]
    lo, hi = p.min(axis=0) - margin, p.max(axis=0) + margin
    tlo, thi = np.asarray(terrain_bounds, float)
    lo, hi = np.maximum(lo, np.minimum(tlo, p.min(axis=0))), np.minimum(hi, np.maximum(
        thi, p.max(axis=0)))
    return 0.5 * (lo + hi), float(np.max(hi - lo))


def frame_view3(ax, lo, hi, elev: float, azim: float, labelpad: float | None = None) -> None:
    """A 3D axes framed on the box ``lo``..``hi`` (m, shapes (3,)), drawn to equal scale on the
    three axes, labelled ``x (m)``, ``y (m)``, ``z (m)`` and seen from ``elev``, ``azim``
    (degrees): the view of every 3D figure (overview, plan, animation)."""
    for setter, a, b in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), lo, hi):
        setter(a, b)
    ax.set_box_aspect((1, 1, 1))
    pad = {} if labelpad is None else {"labelpad": labelpad}
    ax.set_xlabel("x (m)", **pad)
    ax.set_ylabel("y (m)", **pad)
    ax.set_zlabel("z (m)", **pad)
    if labelpad is not None:
        ax.tick_params(labelsize=7, pad=0)
    ax.view_init(elev=elev, azim=azim)


def terrain_in_view(terrain, centre, edge: float, max_faces: int = MAX_FACES):
    """Vertices and faces of the terrain whose centroids lie in the cube, simplified to at most
    ``max_faces`` (:func:`reachbot.replay.scene.simplify_mesh`)."""
    from reachbot.replay.scene import simplify_mesh

    tri = terrain.triangles
    inside = np.all(np.abs(tri.mean(axis=1) - centre) <= 0.5 * edge, axis=1)
    faces = terrain.faces[inside]
    if len(faces) == 0:
        return np.zeros((0, 3)), np.zeros((0, 3), int)
    used, local = np.unique(faces, return_inverse=True)
    return simplify_mesh(terrain.vertices[used], local.reshape(-1, 3), max_faces)


def scene3(result, idx: np.ndarray, dpi: float, size=ANIMATION_SIZE3, elev: float = 25.0,
           azim: float = -60.0):
    """The 3D scene of :func:`reachbot.figures.animation.save_animation`: the background (the
    terrain about the robot, simplified to :data:`MAX_FACES`, the anchors in view, the nominal
    body path) and the moving artists (the body path so far, the body box at its attitude, the
    booms and the grippers: filled closed, hollow open).

    Parameters
    ----------
    result : reachbot.api.SimulationResult
        A 3D run.
    idx : numpy.ndarray of int
        The log rows the trail is drawn through (decimated).
    dpi : float
    size : (float, float)
        Width and height of the frames, inches.
    elev, azim : float
        The view, degrees.

    Returns
    -------
    fig : matplotlib.figure.Figure
    title : matplotlib.text.Text
        Where each frame's time and waypoint are written.
    moving : list of matplotlib.artist.Artist
        The robot's artists.
    draw : callable
        ``draw(r)`` moves them to log row ``r``.
    keys : list of str
        The robot's colours, small on the page: each gets a band in the GIF's palette.
    """
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    from reachbot.palette import boom_color
    from reachbot.model.rotations import quat_to_matrix
    from reachbot.replay.scene import BOX_CORNERS, BOX_FACES

    sc, data = result.scenario, result.data
    nb = sc.n_booms
    terrain = sc.world.surface()
    anchors = np.asarray(sc.world.anchors, float).reshape(-1, 3)
    nominal = [np.asarray(sc.start.body, float)[:3]]
    nominal += [np.asarray(w.end[:3], float) for w in result.plan.waypoints if w.kind == 0]
    nominal = np.array(nominal)
    body = np.column_stack([data[f"body_{a}"] for a in "xyz"])
    quat = np.column_stack([data[f"body_q{a}"] for a in "wxyz"])
    tips = np.stack([np.column_stack([data[f"tip{i}_{a}"] for a in "xyz"]) for i in range(nb)],
                    axis=1)
    centre, edge = view_box(np.concatenate([body[idx], tips[idx].reshape(-1, 3), nominal]),
                            terrain.bounds)
    vertices, faces = terrain_in_view(terrain, centre, edge)
    shoulders = np.array([b.shoulder for b in sc.robot.booms], float).reshape(-1, 3)
    half = 0.5 * np.asarray(sc.robot.body_size, float)

    fig = new_figure(tuple(size), dpi)
    ax = fig.add_axes((0.0, 0.0, 1.0, 0.93), projection="3d")
    if len(faces):
        ax.add_collection3d(Poly3DCollection(vertices[faces], facecolor="#d9d9d9",
                                             edgecolor="#b0b0b0", linewidths=0.15,
                                             alpha=0.12))
    near = np.all(np.abs(anchors - centre) <= 0.5 * edge, axis=1)
    if near.any():
        ax.scatter(*anchors[near].T, s=8, color=ANCHOR_COLOR, depthshade=False)
    ax.plot(*nominal.T, "--", color=BODY_COLOR, lw=1.2)
    frame_view3(ax, centre - 0.5 * edge, centre + 0.5 * edge, elev, azim, labelpad=-2)
    # Moving artists are "animated": left out of the background, drawn per frame.
    (trail,) = ax.plot([], [], [], color=BODY_DARK, lw=1.0)
    box = Poly3DCollection(np.zeros((6, 4, 3)), facecolor=BODY_COLOR, edgecolor=BODY_DARK,
                           linewidths=0.8)
    ax.add_collection3d(box)
    booms = [ax.plot([], [], [], color=boom_color(i), lw=1.6)[0] for i in range(nb)]
    grips = [ax.plot([], [], [], "o", ms=4, mec="#222222", mew=0.8)[0] for i in range(nb)]
    from reachbot.figures.animation import boom_numbers, place_numbers

    numbers = boom_numbers(ax, nb)
    title = fig.suptitle(" ", fontsize=8.5, y=0.975)

    def draw(r: int) -> None:
        k = int(np.searchsorted(idx, r, side="right"))
        path_so_far = np.vstack([body[idx[:k]], body[r]])
        trail.set_data_3d(*path_so_far.T)
        R = quat_to_matrix(quat[r])
        corners = body[r] + (BOX_CORNERS * half) @ R.T
        box.set_verts([corners[list(f)] for f in BOX_FACES])
        base = body[r] + shoulders @ R.T
        for i in range(nb):
            booms[i].set_data_3d(*np.stack([base[i], tips[r, i]]).T)
            grips[i].set_data_3d([tips[r, i, 0]], [tips[r, i, 1]], [tips[r, i, 2]])
            grips[i].set_markerfacecolor("#222222" if data[f"attached{i}"][r] > 0.5
                                         else "white")
        place_numbers(numbers, base, tips[r])
        box.do_3d_projection()

    keys = [BODY_COLOR, BODY_DARK, ANCHOR_COLOR, "#222222"] + [boom_color(i) for i in range(nb)]
    return fig, title, [trail, box, *booms, *grips, *numbers], draw, keys


__all__ = ["ANIMATION_SIZE3", "MAX_FACES", "scene3", "terrain_in_view", "view_box"]
