"""The traversal overview of either dimension, in the style of the paper's Figure
full_trajectory (:func:`plot_overview`).

The world (walls in the plane, the terrain about the robot's path in 3D), anchors, nominal
(dashed) and actual (solid) paths of the body and of each end-effector, the body waypoints and
the robot drawn at a few instants. The planar drawing is here (:func:`_draw_overview2`, with the
planar robot :class:`RobotArtist` the plan figure and the animation share), the 3D one in
:func:`reachbot.figures.spatial.draw_overview3`.
"""

from __future__ import annotations

import numpy as np
from matplotlib import patheffects
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Polygon

from reachbot.figures._style import (
    ANCHOR_COLOR,
    BODY_COLOR,
    BODY_DARK,
    BODY_FILL,
    DPI,
    MAX_POINTS,
    WALL_COLOR,
    WALL_FILL,
    boom_colors,
    boom_label,
    grid,
    n_booms_of,
    new_figure,
    root_figure,
    status_text,
    stride,
    style,
)
from reachbot.model.kinematics import body_corners
from reachbot.planning.waypoints import BODY, END_EFFECTOR, PULL

#: Drawn thickness of the walls behind their surface, m.
WALL_DEPTH = 0.1

_HALO = [patheffects.withStroke(linewidth=2.2, foreground="white")]


class RobotArtist:
    """The planar robot as updatable artists: body rectangle, its booms and end-effectors.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    length, width : float
        Body size, m.
    alpha : float
        Opacity of the whole drawing.
    zorder : float
    shoulders : numpy.ndarray, shape (n, 2), optional
        Shoulders in the body frame (:meth:`reachbot.scenario.schema.RobotConfig.shoulders`);
        default the four body corners.
    """

    def __init__(self, ax, length: float, width: float, alpha: float = 1.0, zorder: float = 6,
                 shoulders=None):
        self.outline = body_corners(length, width)
        self.corners = self.outline if shoulders is None else np.asarray(shoulders, float)
        self.body = Polygon(self.outline, closed=True, facecolor=BODY_FILL, edgecolor=BODY_DARK,
                            linewidth=0.9, alpha=alpha, zorder=zorder + 0.2)
        ax.add_patch(self.body)
        self.booms = []
        self.tips = []
        self.colors = boom_colors(len(self.corners))
        for i in range(len(self.corners)):
            (boom,) = ax.plot([], [], color=self.colors[i], linewidth=0.9, alpha=alpha,
                              zorder=zorder, solid_capstyle="round")
            (tip,) = ax.plot([], [], linestyle="none", marker="o", markersize=4.2,
                             markeredgewidth=0.8, markeredgecolor=self.colors[i],
                             markerfacecolor=self.colors[i], alpha=alpha, zorder=zorder + 0.4)
            self.booms.append(boom)
            self.tips.append(tip)

    def shoulders(self, pose, corners=None) -> np.ndarray:
        """Shoulder positions in the world, shape (n, 2), m (``corners``: other body-frame
        points, such as the body outline)."""
        from reachbot.model.rotations import planar_rotation

        x, y, phi = pose
        rot = planar_rotation(phi)
        return np.array([x, y]) + (self.corners if corners is None else corners) @ rot.T

    def update(self, pose, tips, attached) -> None:
        """Move the drawing to a new state.

        Parameters
        ----------
        pose : sequence of float
            Body ``(x, y, phi)``, m and rad.
        tips : numpy.ndarray, shape (n, 2)
            End-effector positions, m.
        attached : sequence of bool
            Anchored end-effectors are drawn filled, free ones hollow.
        """
        sh = self.shoulders(pose)
        self.body.set_xy(sh if self.corners is self.outline
                         else self.shoulders(pose, self.outline))
        for i in range(len(self.corners)):
            self.booms[i].set_data([sh[i, 0], tips[i, 0]], [sh[i, 1], tips[i, 1]])
            self.tips[i].set_data([tips[i, 0]], [tips[i, 1]])
            self.tips[i].set_markerfacecolor(self.colors[i] if attached[i] else "white")

    def artists(self) -> list:
        """All artists of the drawing."""
        return [self.body, *self.booms, *self.tips]


def robot_state(data: dict, row: int):
    """Body pose, tip positions and attachment flags at one log row.

    Returns
    -------
    pose : numpy.ndarray, shape (3,)
    tips : numpy.ndarray, shape (n_booms, 2)
    attached : numpy.ndarray of bool, shape (n_booms,)
    """
    n = n_booms_of(data)
    pose = np.array([data["body_x"][row], data["body_y"][row], data["body_phi"][row]])
    tips = np.array([[data[f"tip{i}_x"][row], data[f"tip{i}_y"][row]] for i in range(n)])
    attached = np.array([data[f"attached{i}"][row] > 0.5 for i in range(n)])
    return pose, tips, attached


def snapshot_rows(result) -> list[int]:
    """Default instants at which the overview draws the robot.

    The start, the moment each body waypoint is reached (the body then stands at a new place
    along the path) and the end of the run.

    Returns
    -------
    list of int
        Sorted, distinct log rows.
    """
    data = result.data
    n = len(data["t"])
    if n == 0:
        return []
    rows = {0, n - 1}
    wp = data["waypoint"]
    for w in result.plan.waypoints:
        if w.kind == BODY:
            k = int(np.searchsorted(wp, w.number, side="right"))
            if k < n:
                rows.add(k)
    return sorted(rows)


#: m: length of a pull's arrow in the overview.
PULL_ARROW = 0.5


def _inward_normals(scenario, anchors: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """Unit vector per anchor pointing off its wall into the free space (towards ``centre``)."""
    out = np.zeros_like(anchors)
    walls = [np.asarray(w, float) for w in scenario.world.walls]
    for j, p in enumerate(anchors):
        best, normal = np.inf, None
        for a, b in walls:
            d = b - a
            den = float(d @ d)
            s = 0.0 if den == 0.0 else float(np.clip((p - a) @ d / den, 0.0, 1.0))
            dist = float(np.hypot(*(a + s * d - p)))
            if dist < best and den > 0.0:
                best, normal = dist, np.array([-d[1], d[0]]) / np.sqrt(den)
        if normal is None or best > 0.1:
            normal = centre - p
            norm = float(np.hypot(*normal))
            normal = normal / norm if norm > 0 else np.array([0.0, 1.0])
        elif normal @ (centre - p) < 0:
            normal = -normal
        out[j] = normal
    return out


def draw_world(ax, scenario, centre, anchor_color=None, **scatter):
    """Walls (a grey band behind each surface line) and numbered anchors.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    scenario : reachbot.scenario.Scenario
    centre : numpy.ndarray, shape (2,)
        A point in the free space: bands go behind the walls, labels off them.
    anchor_color : array_like, optional
        One value per anchor, coloured through ``scatter``'s ``cmap`` and ``norm``; by default
        every anchor in :data:`ANCHOR_COLOR`.

    Returns
    -------
    matplotlib.artist.Artist
        The anchors (a ``PathCollection`` when coloured, else a ``Line2D``).
    """
    anchors = np.asarray(scenario.world.anchors, float)
    walls = np.asarray(scenario.world.walls, float).reshape(-1, 2, 2)
    for a, b in walls:
        d = b - a
        length = float(np.hypot(*d))
        if length == 0.0:
            continue
        nrm = np.array([-d[1], d[0]]) / length
        if nrm @ (centre - 0.5 * (a + b)) < 0:
            nrm = -nrm
        back = -nrm * WALL_DEPTH
        ax.add_patch(Polygon([a, b, b + back, a + back], closed=True, facecolor=WALL_FILL,
                             edgecolor="none", zorder=1))
        ax.plot([a[0], b[0]], [a[1], b[1]], color=WALL_COLOR, linewidth=1.2, zorder=1.5)
    if anchor_color is None:
        (dots,) = ax.plot(anchors[:, 0], anchors[:, 1], linestyle="none", marker="o",
                          markersize=3.6, color=ANCHOR_COLOR, zorder=2)
    else:
        dots = ax.scatter(anchors[:, 0], anchors[:, 1], c=anchor_color, s=22.0, zorder=2,
                          edgecolors="#333333", linewidths=0.4, **scatter)
    normals = _inward_normals(scenario, anchors, centre)
    for j, (p, nrm) in enumerate(zip(anchors, normals)):
        ax.annotate(str(j), p, xytext=-nrm * 11.0, textcoords="offset points",
                    ha="center", va="center", fontsize=6.5, color="#4d4d4d", zorder=2)
    return dots


def _bounds(points: list[np.ndarray], margin: float):
    pts = np.concatenate([p.reshape(-1, 2) for p in points if p.size])
    pts = pts[np.isfinite(pts).all(axis=1)]
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = np.maximum(margin, 0.06 * (hi - lo))
    return lo - pad, hi + pad


def _path_with_breaks(segments: list[np.ndarray], width: int = 2) -> np.ndarray:
    """Join (m, width) polylines with NaN rows so they draw as one broken line."""
    parts = []
    for seg in segments:
        if len(seg):
            parts += [seg, np.full((1, width), np.nan)]
    return np.concatenate(parts) if parts else np.empty((0, width))


def overview_paths(result, max_points: int = MAX_POINTS) -> dict:
    """What the overview draws of a run of either dimension, in world coordinates (m).

    Returns
    -------
    dict
        ``nominal_body`` (k, d): the start and each body waypoint's end (the straight nominal
        path); ``body`` (m, d): the logged body centre, decimated; ``tips``: per boom its logged
        tip while it moves (the rows of its end-effector waypoints), polylines joined by NaN rows
        (:func:`_path_with_breaks`); ``nominal_tips``: per boom its moves' nominal paths
        (:func:`reachbot.figures.errors.nominal_path`), likewise; ``body_waypoints`` and
        ``ee_waypoints``, the plan's waypoints of each kind; ``pulls``, ``(waypoint, force N)``
        of each pull (its ``anchor`` the target). ``d`` is the dimension.
    """
    from reachbot.figures.errors import nominal_path

    sc, data, plan = result.scenario, result.data, result.plan
    dim = result.dimension
    n = len(data["t"])
    axes = "xyz"[:dim]
    body_wps = [w for w in plan.waypoints if w.kind == BODY]
    ee_wps = [w for w in plan.waypoints if w.kind == END_EFFECTOR]
    pull_wps = [w for w in plan.waypoints if w.kind == PULL]
    start = np.asarray(sc.start.body, float)
    nominal_body = np.array([start[:dim]] + [w.end[:dim] for w in body_wps])
    idx = stride(n, max_points)
    body = np.column_stack([data[f"body_{c}"][idx] for c in axes])
    tips, nominal_tips = [], []
    for i in range(sc.n_booms):
        segs, noms = [], []
        for w in ee_wps:
            if w.boom != i:
                continue
            noms.append(nominal_path(plan, w, dim))
            rows = np.flatnonzero(data["waypoint"] == w.number)
            if len(rows) == 0:
                continue
            rows = rows[stride(len(rows), max(max_points // 8, 50))]
            segs.append(np.column_stack([data[f"tip{i}_{c}"][rows] for c in axes]))
        tips.append(_path_with_breaks(segs, dim))
        nominal_tips.append(_path_with_breaks(noms, dim))
    return {"nominal_body": nominal_body, "body": body, "tips": tips,
            "nominal_tips": nominal_tips, "body_waypoints": body_wps, "ee_waypoints": ee_wps,
            "pulls": [(w, sc.waypoint[w.number - 1].pull.force) for w in pull_wps]}


def _rows_of(result, snapshots) -> list[int]:
    """Log rows of the instants at which the robot is drawn: ``snapshots`` (times, s) or the
    default :func:`snapshot_rows`."""
    if snapshots is None:
        return snapshot_rows(result)
    t = result.data["t"]
    n = len(t)
    times = np.asarray(list(snapshots), float)
    return sorted({int(min(np.searchsorted(t, s), n - 1)) for s in times}) \
        if n and len(times) else []


def legend_handles(result) -> list:
    """The overview's legend, either dimension: the body's nominal and actual path and its
    waypoints, each boom by its colour, the end-effectors' nominal and actual paths, the
    anchors and the world (walls in the plane, the terrain in 3D)."""
    sc = result.scenario
    three = result.dimension == 3
    handles = [
        Line2D([], [], color=BODY_COLOR, linewidth=2.2, linestyle=(0, (4, 2.5)),
               label="body, nominal"),
        Line2D([], [], color=BODY_DARK, linewidth=0.9, label="body, actual"),
        Line2D([], [], color=BODY_COLOR, marker="D", markeredgecolor=BODY_DARK,
               linestyle="none", markersize=4.5, label="body waypoint"),
    ]
    handles += [Line2D([], [], color=c, linewidth=1.4, label=boom_label(sc.robot, i, short=three))
                for i, c in enumerate(boom_colors(sc.n_booms))]
    handles += [
        Line2D([], [], color="#555555", linewidth=2.4, alpha=0.6,
               linestyle=(0, (3.5, 3.5)), label="nominal end-effector path"),
        Line2D([], [], color="#555555", linewidth=0.9, label="actual end-effector path"),
        Line2D([], [], color=ANCHOR_COLOR, marker="o", linestyle="none", markersize=3.6,
               label="anchor" if three else "anchor (index)"),
        Patch(facecolor="#d9d9d9", edgecolor="#b0b0b0", linewidth=0.8, label="terrain")
        if three else
        Patch(facecolor=WALL_FILL, edgecolor=WALL_COLOR, linewidth=0.8, label="wall"),
    ]
    return handles


def plot_overview(result, ax=None, *, snapshots=None, legend: bool = True, title: bool = True,
                  figsize=None, dpi: float = DPI, max_points: int = MAX_POINTS,
                  elev: float = 25.0, azim: float = -60.0):
    """Draw the whole traversal of a run of either dimension: the world, the nominal (dashed)
    and actual (solid) paths of the body and of each moving end-effector, the body waypoints
    and the robot at a few instants.

    What is common (the paths, :func:`overview_paths`; the instants; the title; the legend,
    :func:`legend_handles`) is here; the drawing differs where the geometry does: in the plane
    (:func:`_draw_overview2`) walls with their numbered anchors, the waypoint numbers and the
    robot in its plane, on equal axes framing the world; in 3D
    (:func:`reachbot.figures.spatial.draw_overview3`) the terrain about the robot's path, seen
    from ``elev``, ``azim``, the body box and booms at each instant, their times labelled.

    Parameters
    ----------
    result : reachbot.api.SimulationResult
    ax : matplotlib.axes.Axes, optional
        Draw into these axes (3D axes for a 3D run); by default a new figure is made.
    snapshots : sequence of float, optional
        Times (s) at which to draw the robot; by default the start, each reached body waypoint
        and the end (see :func:`snapshot_rows`). An empty sequence draws no robot.
    legend, title : bool
        Add the legend and the title (scenario name and whether all waypoints were reached).
    figsize : tuple of float, optional
        Figure size in inches when a new figure is made; by default from the world's extent
        (plane).
    dpi : float
        Resolution of a new figure.
    max_points : int
        Largest number of points drawn per path.
    elev, azim : float
        The view of a 3D run, degrees (matplotlib's convention).

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    ValueError
        2D axes given for a 3D run.
    """
    three = result.dimension == 3
    if three and ax is not None and getattr(ax, "name", "") != "3d":
        raise ValueError("ax: a 3D run's overview needs 3D axes (projection='3d')")
    paths = overview_paths(result, max_points)
    rows = _rows_of(result, snapshots)
    with style():
        if three:
            from reachbot.figures.spatial import draw_overview3

            fig, ax, own = draw_overview3(result, ax, paths, rows, figsize, dpi, elev, azim)
        else:
            fig, ax, own = _draw_overview2(result, ax, paths, rows, legend, figsize, dpi)
        if title:
            ax.set_title(f"{result.scenario.name}: {status_text(result)}")
        if legend:
            handles = legend_handles(result)
            if own and three:
                fig.legend(handles=handles, loc="center left", bbox_to_anchor=(0.76, 0.5),
                           fontsize=7, ncols=1 if result.scenario.n_booms <= 8 else 2)
            elif own:
                fig.legend(handles=handles, loc="lower center", bbox_to_anchor=(0.5, 0.005),
                           ncols=4, handlelength=2.6, columnspacing=1.6)
            else:
                ax.legend(handles=handles, loc="best", ncols=2)
    return fig


def _draw_overview2(result, ax, paths, rows, legend, figsize, dpi):
    """The planar drawing of :func:`plot_overview`. Returns the figure, the axes and whether
    the figure is new."""
    sc, data = result.scenario, result.data
    n = len(data["t"])
    anchors = np.asarray(sc.world.anchors, float)
    nominal_body, body_path = paths["nominal_body"], paths["body"]
    tip_paths, nominal_tips = paths["tips"], paths["nominal_tips"]
    n_booms = sc.n_booms
    colors = boom_colors(n_booms)
    lo, hi = _bounds([anchors, nominal_body, body_path, *tip_paths], margin=0.6)
    if ax is None:
        left, right, top, bottom = 0.62, 0.15, 0.36, 1.08 if legend else 0.5
        if figsize is None:
            w_in = 10.0
            aspect = (hi[1] - lo[1]) / max(hi[0] - lo[0], 1e-9)
            h_ax = (w_in - left - right) * aspect
            figsize = (w_in, float(np.clip(h_ax + top + bottom, 3.0, 9.0)))
        fig = new_figure(figsize, dpi)
        ax = fig.add_subplot(fig.add_gridspec(**grid(fig, left=left, right=right, top=top,
                                                     bottom=bottom))[0, 0])
        own = True
    else:
        fig = root_figure(ax)
        own = False
    ax.grid(False)
    ax.set_aspect("equal", adjustable="box")

    centre = nominal_body.mean(axis=0)
    draw_world(ax, sc, centre)
    normals = _inward_normals(sc, anchors, centre)

    # Nominal (light, dashed, wide) under actual (dark, solid, thin) paths.
    ax.plot(nominal_body[:, 0], nominal_body[:, 1], color=BODY_COLOR, linewidth=2.2,
            linestyle=(0, (4, 2.5)), zorder=3)
    ax.plot(body_path[:, 0], body_path[:, 1], color=BODY_DARK, linewidth=0.9, zorder=4)
    for i in range(n_booms):
        nom = nominal_tips[i]
        if len(nom):
            # Dashes of neighbouring booms interleave where their paths coincide.
            ax.plot(nom[:, 0], nom[:, 1], color=colors[i], linewidth=2.4, alpha=0.6,
                    linestyle=(3.5 * (i % 2), (3.5, 3.5)), zorder=3)
        if len(tip_paths[i]):
            ax.plot(tip_paths[i][:, 0], tip_paths[i][:, 1], color=colors[i],
                    linewidth=0.9, zorder=4)

    # Robot snapshots: start and end opaque, the others faded.
    length, width = sc.robot.body_size
    for r in rows:
        edge = r in (0, n - 1)
        robot = RobotArtist(ax, length, width, alpha=1.0 if edge else 0.5,
                            zorder=6 if edge else 5,
                            shoulders=None if sc.robot.booms is None
                            else sc.robot.shoulders())
        robot.update(*robot_state(data, r))
    if n:
        for r, text in ((0, "start"), (n - 1, "end")):
            if r == n - 1 and n == 1:
                continue
            ax.annotate(text, (data["body_x"][r], data["body_y"][r]), xytext=(0, -13),
                        textcoords="offset points", ha="center", va="top", fontsize=7.5,
                        color="#333333", zorder=8, path_effects=_HALO)

    # Waypoint numbers: body waypoints at their pose, end-effector ones beside the anchor,
    # stacked off the wall when several waypoints share an anchor.
    for w in paths["body_waypoints"]:
        ax.plot(w.end[0], w.end[1], marker="D", markersize=4.5, color=BODY_COLOR,
                markeredgecolor=BODY_DARK, markeredgewidth=0.6, linestyle="none", zorder=7)
        ax.annotate(str(w.number), w.end[:2], xytext=(0, 11), textcoords="offset points",
                    ha="center", va="bottom", fontsize=8.5, fontweight="bold",
                    color=BODY_DARK, zorder=8, path_effects=_HALO)
    stack: dict[int, int] = {}
    for w in paths["ee_waypoints"]:
        k = stack.get(w.anchor, 0)
        stack[w.anchor] = k + 1
        nrm = normals[w.anchor]
        ax.annotate(str(w.number), anchors[w.anchor], xytext=nrm * (10.0 + 10.5 * k),
                    textcoords="offset points", ha="center", va="center", fontsize=8.5,
                    fontweight="bold", color=colors[w.boom], zorder=8,
                    path_effects=_HALO)

    # pulls: an arrow from the target along its normal, away from the wall, and the force
    for w, force in paths["pulls"]:
        a = anchors[w.anchor]
        nrm = normals[w.anchor]
        ax.annotate("", xy=a + PULL_ARROW * nrm, xytext=a, zorder=8,
                    arrowprops={"arrowstyle": "-|>", "color": colors[w.boom], "lw": 1.6})
        ax.annotate(f"{w.number}: pull {force:g} N", a + PULL_ARROW * nrm, xytext=nrm * 8.0,
                    textcoords="offset points", ha="center", va="center", fontsize=8,
                    fontweight="bold", color=colors[w.boom], zorder=8, path_effects=_HALO)

    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    return fig, ax, own
