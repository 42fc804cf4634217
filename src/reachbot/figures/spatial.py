"""The 3D drawing of the overview (``overview.png`` of a 3D run) and the 3D figures' helpers.

:func:`draw_overview3` is the part of :func:`reachbot.figures.overview.plot_overview` whose
geometry is the space's: seen from a chosen view (``elev``, ``azim`` in degrees, matplotlib's
convention), the terrain about the robot's path (faint mesh) and its anchors, the nominal and
the actual paths of the body and of the moving end-effectors, and the robot (body box and
booms) at a few instants labelled with their times. The tracking, efforts and safety figures of
a 3D run are those of the plane (:func:`reachbot.figures.plot_errors`,
:func:`reachbot.figures.plot_efforts`, :func:`reachbot.figures.plot_safety`).

Built without pyplot on an Agg canvas, like :mod:`reachbot.figures`.
"""

from __future__ import annotations

import numpy as np

from reachbot.figures._style import (
    ANCHOR_COLOR, BODY_COLOR, BODY_DARK, DPI, boom_color, new_figure, stride,
)
from reachbot.model.rotations import quat_to_matrix

#: Most terrain triangles drawn (a finer mesh is drawn with every k-th face).
MAX_DRAWN_FACES = 6000
#: How far the overview reaches beyond the body and tip paths, m.
OVERVIEW_MARGIN = 0.5
#: Least distance between the time labels of the robot's instants on the page, points: across
#: (about the width of ``"1234 s"``) or, failing that, up (about a line of text).
LABEL_SPACING = (30.0, 10.0)


def _box_edges(p, q, size):
    """The 12 edges of the body box at pose ``(p, q)``, each (2, 3)."""
    R = quat_to_matrix(q)
    h = 0.5 * np.asarray(size, float)
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
    world = p + corners @ R.T
    edges = []
    for a in range(8):
        for b in range(a + 1, 8):
            if np.sum(np.abs(corners[a] - corners[b]) > 1e-12) == 1:
                edges.append(world[[a, b]])
    return edges


def thin_labels(points, spacing=LABEL_SPACING) -> list[int]:
    """Indices of the labels to keep so that no two kept ones overlap, in order: a label is
    kept if it lies at least ``spacing[0]`` across or ``spacing[1]`` up from every label kept
    before it.

    Parameters
    ----------
    points : array_like, shape (n, 2)
        Where the labels sit on the page, points (or any unit of ``spacing``).
    spacing : (float, float)

    Returns
    -------
    list of int
    """
    pts = np.asarray(points, float).reshape(-1, 2)
    kept: list[int] = []
    for k, p in enumerate(pts):
        if not np.all(np.isfinite(p)):
            continue
        if all(abs(p[0] - pts[j, 0]) >= spacing[0] or abs(p[1] - pts[j, 1]) >= spacing[1]
               for j in kept):
            kept.append(k)
    return kept


def _page_points(ax, xyz: np.ndarray) -> np.ndarray:
    """Where 3D points ``xyz`` (n, 3) fall on the page of ``ax``'s figure, points (1/72 in)."""
    from mpl_toolkits.mplot3d import proj3d

    x, y, _ = proj3d.proj_transform(*np.asarray(xyz, float).T, ax.get_proj())
    pixels = ax.transData.transform(np.column_stack([x, y]))
    return pixels * 72.0 / ax.figure.dpi


def draw_overview3(result, ax, paths, rows, figsize=None, dpi: float = DPI,
                   elev: float = 25.0, azim: float = -60.0, margin: float = OVERVIEW_MARGIN):
    """The 3D drawing of :func:`reachbot.figures.overview.plot_overview` (see the module
    docstring).

    The view is the cube about the bounding box of the body's and the tips' logged positions
    and the nominal body path, ``margin`` beyond them
    (:func:`reachbot.figures.animation3d.view_box`), not the whole world: the terrain faces and
    the anchors in it are drawn. The robot's instants are labelled with their times, thinned
    (:func:`thin_labels`) so that none overlaps another on the page.

    Parameters
    ----------
    result : reachbot.api.SimulationResult
        A 3D run.
    ax : mpl_toolkits.mplot3d.axes3d.Axes3D or None
        Draw into these axes; ``None``: a new figure.
    paths : dict
        :func:`reachbot.figures.overview.overview_paths` of the run.
    rows : list of int
        Log rows at which the robot is drawn.
    figsize : tuple of float, optional
    dpi : float
    elev, azim : float
        The view, degrees (matplotlib's convention).
    margin : float
        How far the view reaches beyond the paths, m.

    Returns
    -------
    fig : matplotlib.figure.Figure
    ax : mpl_toolkits.mplot3d.axes3d.Axes3D
    own : bool
        Whether the figure is new.
    """
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    from reachbot.figures._style import root_figure
    from reachbot.figures.animation3d import frame_view3, terrain_in_view, view_box

    sc, d = result.scenario, result.data
    n = len(d["t"])
    nb = sc.n_booms
    terrain = sc.world.surface()
    anchors = np.asarray(sc.world.anchors, float).reshape(-1, 3)
    nominal, body = paths["nominal_body"], paths["body"]
    tips = [np.column_stack([d[f"tip{i}_{a}"] for a in "xyz"]) for i in range(nb)]
    idx = stride(n)
    centre, edge = view_box(np.concatenate([body, nominal] + [t[idx] for t in tips]),
                            terrain.bounds, margin=margin)
    lo, hi = centre - 0.5 * edge, centre + 0.5 * edge
    if ax is None:
        fig = new_figure(figsize or (8.6, 6.2), dpi=dpi)
        ax = fig.add_axes((0.0, 0.02, 0.76, 0.9), projection="3d")
        own = True
    else:
        fig, own = root_figure(ax), False
    vertices, faces = terrain_in_view(terrain, centre, edge, MAX_DRAWN_FACES)
    if len(faces):
        ax.add_collection3d(Poly3DCollection(vertices[faces], facecolor="#d9d9d9",
                                             edgecolor="#b0b0b0", linewidths=0.15, alpha=0.12))
    near = np.all((anchors >= lo) & (anchors <= hi), axis=1)
    ax.scatter(*anchors[near].T, s=8, color=ANCHOR_COLOR, depthshade=False)
    ax.plot(*nominal.T, color=BODY_COLOR, lw=2.0, ls=(0, (4, 2.5)))
    ax.plot(*nominal[1:].T, marker="D", markersize=4.5, color=BODY_COLOR,
            markeredgecolor=BODY_DARK, markeredgewidth=0.6, ls="none")
    ax.plot(*body.T, color=BODY_DARK, lw=1.0, gid="body")
    if paths["pulls"]:          # a pull: an arrow from its target along the surface normal
        from reachbot.figures.overview import PULL_ARROW
        from reachbot.planning.waypoints import scenario_anchor_normals

        normals = scenario_anchor_normals(sc)
        for w, force in paths["pulls"]:
            a, nrm = anchors[w.anchor], normals[w.anchor]
            ax.quiver(*a, *(PULL_ARROW * nrm), color=boom_color(w.boom), lw=1.6, gid="pull")
            ax.text(*(a + 1.2 * PULL_ARROW * nrm), f"{w.number}: pull {force:g} N",
                    fontsize=7.5, color=boom_color(w.boom))
    for i in range(nb):
        if len(paths["nominal_tips"][i]):
            ax.plot(*paths["nominal_tips"][i].T, color=boom_color(i), lw=2.0, alpha=0.6,
                    ls=(3.5 * (i % 2), (3.5, 3.5)))
        if len(paths["tips"][i]):
            ax.plot(*paths["tips"][i].T, color=boom_color(i), lw=0.8, gid=f"tip{i}")
    # the robot at a few instants
    size = sc.robot.body_size
    shoulders = np.array([b.shoulder for b in sc.robot.booms], float)
    for r in rows:
        p = np.array([d["body_x"][r], d["body_y"][r], d["body_z"][r]])
        q = np.array([d["body_qw"][r], d["body_qx"][r], d["body_qy"][r], d["body_qz"][r]])
        ax.add_collection3d(Line3DCollection(_box_edges(p, q, size), colors=BODY_DARK,
                                             linewidths=0.8))
        R = quat_to_matrix(q)
        for i in range(nb):
            ax.plot(*np.stack([p + R @ shoulders[i], tips[i][r]]).T, color=boom_color(i),
                    lw=0.9)
    frame_view3(ax, lo, hi, elev, azim)
    # time labels over the body, thinned on the page so that none overlaps another
    if len(rows):
        where = np.array([[d["body_x"][r], d["body_y"][r], d["body_z"][r]] for r in rows])
        where = where + [0.0, 0.0, 0.04 * edge]
        for k in thin_labels(_page_points(ax, where)):
            ax.text(*where[k], f"{d['t'][rows[k]]:.0f} s", fontsize=7, gid="time")
    return fig, ax, own
