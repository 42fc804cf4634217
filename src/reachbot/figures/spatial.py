"""The overview of a 3D run: the traversal over the terrain (``overview.png`` of a 3D run).

:func:`plot_overview3` draws, seen from a chosen view (``elev``, ``azim`` in degrees,
matplotlib's convention), the terrain about the robot's path (faint mesh) and its anchors, the
nominal and the actual body path, the end-effector paths while detached and the robot (body box
and booms) at a few instants labelled with their times. The tracking, efforts and safety
figures of a 3D run are those of the plane (:func:`reachbot.figures.plot_errors`,
:func:`reachbot.figures.plot_efforts`, :func:`reachbot.figures.plot_safety`).

Built without pyplot on an Agg canvas, like :mod:`reachbot.figures`.
"""

from __future__ import annotations

import numpy as np
from matplotlib.lines import Line2D

from reachbot.figures._style import (
    ANCHOR_COLOR, BODY_COLOR, BODY_DARK, DPI, boom_color, boom_label, new_figure, status_text,
    stride, style,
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


def plot_overview3(result, elev: float = 25.0, azim: float = -60.0, instants=None,
                   dpi: float = DPI, margin: float = OVERVIEW_MARGIN):
    """The traversal of a 3D run, framed on the robot's path (see the module docstring).

    The view is the cube about the bounding box of the body's and the tips' logged positions
    and the nominal body path, ``margin`` beyond them
    (:func:`reachbot.figures.animation3d.view_box`), not the whole world: the terrain faces and
    the anchors in it are drawn. The legend names the paths and each boom by its colour; the
    instants' time labels are thinned (:func:`thin_labels`) so that none overlaps another.

    Parameters
    ----------
    result : reachbot.api.SimulationResult
        A 3D run.
    elev, azim : float
        The view, degrees (matplotlib's convention).
    instants : int or None
        The robot is drawn at this many log rows spread evenly over the run; ``None`` (default)
        at the start, at each reached body waypoint and at the end, as in the planar overview
        (:func:`reachbot.figures.overview.snapshot_rows`).
    dpi : float
        Resolution.
    margin : float
        How far the view reaches beyond the paths, m.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    from reachbot.figures.animation3d import terrain_in_view, view_box
    from reachbot.figures.overview import snapshot_rows

    sc, d = result.scenario, result.data
    n = len(d["t"])
    nb = sc.n_booms
    terrain = sc.world.surface()
    anchors = np.asarray(sc.world.anchors, float).reshape(-1, 3)
    # nominal body path: start and every body waypoint's end
    nominal = [np.asarray(sc.start.body, float)[:3]]
    nominal += [np.asarray(w.end[:3], float) for w in result.plan.waypoints if w.kind == 0]
    nominal = np.array(nominal)
    idx = stride(n)
    body = np.column_stack([d[f"body_{a}"] for a in "xyz"])
    tips = [np.column_stack([d[f"tip{i}_{a}"] for a in "xyz"]) for i in range(nb)]
    centre, edge = view_box(np.concatenate([body[idx], nominal] + [t[idx] for t in tips]),
                            terrain.bounds, margin=margin)
    lo, hi = centre - 0.5 * edge, centre + 0.5 * edge
    with style():
        fig = new_figure((8.6, 6.2), dpi=dpi)
        ax = fig.add_axes((0.0, 0.02, 0.76, 0.9), projection="3d")
        vertices, faces = terrain_in_view(terrain, centre, edge, MAX_DRAWN_FACES)
        if len(faces):
            ax.add_collection3d(Poly3DCollection(vertices[faces], facecolor="#d9d9d9",
                                                 edgecolor="#b0b0b0", linewidths=0.15,
                                                 alpha=0.12))
        near = np.all((anchors >= lo) & (anchors <= hi), axis=1)
        ax.scatter(*anchors[near].T, s=8, color=ANCHOR_COLOR, depthshade=False)
        ax.plot(*nominal.T, "--", color=BODY_COLOR, lw=1.2)
        ax.plot(*body[idx].T, color=BODY_DARK, lw=1.0, gid="body")
        for i in range(nb):
            free = d[f"attached{i}"] < 0.5
            if free.any():
                ax.plot(*np.where(free[:, None], tips[i], np.nan)[idx].T, color=boom_color(i),
                        lw=0.8, alpha=0.8, gid=f"tip{i}")
        # the robot at a few instants
        if instants is None:
            rows = snapshot_rows(result)
        else:
            rows = list(np.unique(np.linspace(0, n - 1, max(int(instants), 1)).astype(int))) \
                if n else []
        size = sc.robot.body_size
        shoulders = np.array([b.shoulder for b in sc.robot.booms], float)
        for r in rows:
            q = np.array([d["body_qw"][r], d["body_qx"][r], d["body_qy"][r], d["body_qz"][r]])
            ax.add_collection3d(Line3DCollection(_box_edges(body[r], q, size), colors=BODY_DARK,
                                                 linewidths=0.8))
            R = quat_to_matrix(q)
            for i in range(nb):
                ax.plot(*np.stack([body[r] + R @ shoulders[i], tips[i][r]]).T,
                        color=boom_color(i), lw=0.9)
        for setter, a, b in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), lo, hi):
            setter(a, b)
        ax.set_box_aspect((1, 1, 1))
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("z (m)")
        ax.view_init(elev=elev, azim=azim)
        # time labels over the body, thinned on the page so that none overlaps another
        where = np.array([body[r] for r in rows]).reshape(-1, 3) + [0.0, 0.0, 0.04 * edge]
        for k in thin_labels(_page_points(ax, where)) if len(rows) else []:
            ax.text(*where[k], f"{d['t'][rows[k]]:.0f} s", fontsize=7, gid="time")
        ax.set_title(f"{sc.name}: {status_text(result)}")
        handles = [
            Line2D([], [], color=BODY_COLOR, lw=1.2, ls="--", label="nominal body path"),
            Line2D([], [], color=BODY_DARK, lw=1.0, label="actual body path"),
            Line2D([], [], color=BODY_DARK, lw=0.8, marker="s", markerfacecolor="none",
                   ls="none", label="body at the labelled times"),
            Line2D([], [], color=ANCHOR_COLOR, marker="o", ls="none", markersize=3,
                   label="anchors"),
            Line2D([], [], color="#555555", lw=0.8, alpha=0.8,
                   label="end-effector path (detached)"),
        ]
        handles += [Line2D([], [], color=boom_color(i), lw=1.4,
                           label=boom_label(sc.robot, i, short=True)) for i in range(nb)]
        fig.legend(handles=handles, loc="center left", bbox_to_anchor=(0.76, 0.5),
                   fontsize=7, ncols=1 if nb <= 8 else 2)
    return fig
