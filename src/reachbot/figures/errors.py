"""Body and end-effector tracking over time, for a run of either dimension.

Two different questions, drawn on different axes:

- How far is the robot from where the plan says it should be? The *deviation from the nominal
  path*: the distance of the body centre to the waypoint's nominal segment (the straight
  segment from the previous to the current body waypoint, in the plane and in 3D), the angle of
  the body's heading (plane) or attitude (3D) to the nominal arc between the two waypoints'
  headings (linear in the plane) or attitudes (slerp in 3D), and the distance of the moving
  end-effector to its nominal path (the straight segment from the anchor it left to its new
  anchor; in 3D with ``planner.ee_lift > 0``, the lift-off, crossing and approach of the plan).
- How far is it from the *active intermediate target*, the point of that path the controller
  is tracking? This is the paper's sawtooth (Figure nominal): it jumps by about one planner step
  whenever the target moves on and decays as the robot catches up.

The active target always lies on the nominal path, so the deviation from the path is never
larger than the distance to the target; where the robot sits on its path the deviation is 0
while the distance to the target need not be.

:func:`tracking` computes both per log row; :func:`plot_body_error` and :func:`plot_ee_error`
draw the body's and the moving end-effector's panels (the planar run folder's ``body_error.png``
and ``ee_error.png``), :func:`plot_errors` both in one figure (``errors.png`` of a 3D run,
``result.plot("errors")`` in both dimensions). By default the figures cover the whole run.
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib import transforms

from reachbot.analysis.metrics import point_segment_distance
from reachbot.figures._style import (
    BODY_DARK,
    DPI,
    MAX_POINTS,
    SWITCH_COLOR,
    boom_color,
    boom_label,
    envelope,
    grid,
    new_figure,
    root_figure,
    shade_stages,
    style,
    switch_times,
    time_mask,
    window_bounds,
)
from reachbot.planning.waypoints import BODY, END_EFFECTOR

#: Shortest ``window="auto"``: the first minute, like the paper.
WINDOW = 60.0

#: The per-row series of :func:`tracking`, by key: what each is, in words.
SERIES = {
    "body_path": "distance of the body centre to its nominal path, m",
    "body_attitude": "angle of the body's heading (plane) or attitude (3D) to the nominal, rad",
    "body_target": "distance of the body centre to the active intermediate target, m",
    "tip_path": "distance of the moving end-effector to its nominal path, m",
    "tip_target": "distance of the moving end-effector to the active intermediate target, m",
}


def _heading_quat(phi) -> np.ndarray:
    """Planar headings (rad) as attitudes: unit quaternions ``(w, x, y, z)`` of the turn by
    ``phi`` about the plane's normal ``z``, shape (..., 4)."""
    phi = np.asarray(phi, float)
    zero = np.zeros_like(phi)
    return np.stack([np.cos(0.5 * phi), zero, zero, np.sin(0.5 * phi)], axis=-1)


def arc_angle(q: np.ndarray, q0, q1) -> np.ndarray:
    """Angle of the rotation from each attitude ``q`` to the nearest attitude on the shorter arc
    from ``q0`` to ``q1`` (the attitudes slerp passes through, ``quat_slerp(q0, q1, s)`` for
    ``s`` in ``[0, 1]``).

    The arc is a piece of a great circle of the unit quaternions, ``cos(x) e0 + sin(x) e1`` for
    ``x`` in ``[0, alpha]`` (``e0 = q0``, ``alpha`` half the turn from ``q0`` to ``q1``); the
    nearest of its points to ``±q`` maximises ``|q . p|``: the projection of ``q`` on the
    circle's plane if it falls within the arc, else an end. The angle is taken from the chord,
    ``4 asin(|q - p| / 2)`` (accurate near 0, where ``2 acos`` is not).

    Parameters
    ----------
    q : numpy.ndarray, shape (n, 4)
        Attitudes, unit quaternions ``(w, x, y, z)`` (either sign).
    q0, q1 : array_like, shape (4,)
        The ends of the arc.

    Returns
    -------
    numpy.ndarray, shape (n,)
        Angles in ``[0, pi]``, rad; 0 on the arc.
    """
    q = np.asarray(q, float).reshape(-1, 4)
    q0 = np.asarray(q0, float) / np.linalg.norm(q0)
    q1 = np.asarray(q1, float) / np.linalg.norm(q1)
    if q0 @ q1 < 0.0:
        q1 = -q1
    c = float(min(q0 @ q1, 1.0))
    alpha = math.acos(c)
    e1 = (q1 - c * q0) / math.sin(alpha) if alpha > 1e-12 else np.zeros(4)
    a, b = q @ q0, q @ e1
    x = np.clip(np.mod(np.arctan2(b, a), np.pi), 0.0, alpha)
    best = None
    for cand in (np.zeros_like(x), np.full_like(x, alpha), x):
        dot = a * np.cos(cand) + b * np.sin(cand)
        if best is None:
            best, where = np.abs(dot), cand
        else:
            better = np.abs(dot) > best
            best, where = np.where(better, np.abs(dot), best), np.where(better, cand, where)
    p = np.cos(where)[:, None] * q0 + np.sin(where)[:, None] * e1
    sign = np.where(np.einsum("ij,ij->i", q, p) < 0.0, -1.0, 1.0)
    chord = np.linalg.norm(q - sign[:, None] * p, axis=1)
    return 4.0 * np.arcsin(np.minimum(0.5 * chord, 1.0))


def _polyline_distance(points: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Distance of ``points`` (n, d) to the polyline through ``corners`` (k, d), m."""
    if len(corners) == 1:
        return np.linalg.norm(points - corners[0], axis=1)
    return np.min([point_segment_distance(points, a, b) for a, b in zip(corners[:-1], corners[1:])],
                  axis=0)


def nominal_path(plan, wp, dimension: int) -> np.ndarray:
    """Corners of waypoint ``wp``'s nominal path: its start and its intermediate targets'
    positions, shape (k, dimension), m. Body waypoints and planar moves run straight (every
    target lies on the segment ``wp.start -> wp.end``); a 3D move with ``planner.ee_lift``
    lifts off, crosses and approaches (:func:`reachbot.planning.waypoints.move_path`)."""
    targets = plan.target[wp.first_target:wp.first_target + wp.n_targets, :dimension]
    return np.vstack([np.asarray(wp.start, float)[:dimension], targets])


def _body_poses(data: dict, dimension: int, prefix: str):
    """Body positions (n, dimension) and attitudes (n, 4) of the log columns ``prefix`` (``body``
    or ``ref``)."""
    pos = np.column_stack([data[f"{prefix}_{c}"] for c in "xyz"[:dimension]])
    if dimension == 3:
        att = np.column_stack([data[f"{prefix}_q{c}"] for c in "wxyz"])
    else:
        att = _heading_quat(data[f"{prefix}_phi"])
    return pos, att


def tracking(result) -> dict:
    """The tracking of a run (either dimension) per log row: deviations from the nominal path
    and distances to the active intermediate target (see the module docstring).

    Each row belongs to the waypoint of its active target (the log's ``waypoint`` column); body
    series are NaN outside body movement, end-effector series outside end-effector movement.

    Parameters
    ----------
    result : reachbot.api.SimulationResult

    Returns
    -------
    dict of str to numpy.ndarray, shape (n_rows,)
        The keys of :data:`SERIES` (m and rad, world frame), and ``"tip_boom"``: the moving
        boom (-1 in a body stage).
    """
    data, plan, dim = result.data, result.plan, result.dimension
    n = len(data["t"])
    out = {key: np.full(n, np.nan) for key in SERIES}
    n_booms = result.scenario.n_booms
    boom = data["ee_boom"].astype(int)
    moving = (data["stage"] == END_EFFECTOR) & (boom >= 0) & (boom < n_booms)
    out["tip_boom"] = np.where(moving, boom, -1)
    body = data["stage"] == BODY
    pos, att = _body_poses(data, dim, "body")
    ref, ref_att = _body_poses(data, dim, "ref")
    out["body_target"][body] = np.linalg.norm(pos[body] - ref[body], axis=1)
    tips = np.stack([np.column_stack([data[f"tip{i}_{c}"] for c in "xyz"[:dim]])
                     for i in range(n_booms)]) if n else np.empty((n_booms, 0, dim))
    tip = tips[np.where(moving, boom, 0), np.arange(n)]
    ee_ref = np.column_stack([data[f"ee_ref_{c}"] for c in "xyz"[:dim]])
    out["tip_target"][moving] = np.linalg.norm(tip[moving] - ee_ref[moving], axis=1)
    wp_col = data["waypoint"]
    for wp in plan.waypoints:
        if wp.kind == BODY:
            rows = (wp_col == wp.number) & body
        else:
            rows = (wp_col == wp.number) & moving & (boom == wp.boom)
        if not rows.any():
            continue
        corners = nominal_path(plan, wp, dim)
        if wp.kind == BODY:
            out["body_path"][rows] = _polyline_distance(pos[rows], corners)
            if dim == 3:
                q0, q1 = wp.start[3:7], wp.end[3:7]
            else:
                q0, q1 = _heading_quat(wp.start[2]), _heading_quat(wp.end[2])
            out["body_attitude"][rows] = arc_angle(att[rows], q0, q1)
        else:
            out["tip_path"][rows] = _polyline_distance(tip[rows], corners)
    return out


def resolve_window(result, window):
    """Turn ``window`` into ``None``, a duration or a pair.

    ``"auto"`` is the paper's segment, "up to the first body waypoint": from the start until the
    first waypoint of each stage has been reached, rounded up to 10 s and at least
    :data:`WINDOW`; the whole run if neither was reached.

    Parameters
    ----------
    result : reachbot.api.SimulationResult
    window : float, tuple, None or "auto"

    Returns
    -------
    float, tuple or None
    """
    if not isinstance(window, str):
        return window
    if window != "auto":
        raise ValueError(f"window must be a number, a pair, None or 'auto', got {window!r}")
    ends = []
    for kind in (BODY, END_EFFECTOR):
        first = next((w for w in result.metrics["waypoints"]
                      if (w["kind"] == "body") == (kind == BODY)), None)
        if first is not None and first["reached"]:
            ends.append(first["reach_time"])
    if not ends:
        return None
    return max(WINDOW, 10.0 * math.ceil(max(ends) / 10.0 + 1e-9))


def _time_limits(t: np.ndarray, window):
    if window is None:
        return (float(t[0]), float(t[-1])) if len(t) > 1 else (0.0, 1.0)
    t0, t1 = window_bounds(window)
    if len(t):
        t1 = min(t1, max(float(t[-1]), t0 + 1e-6))
    return t0, t1


def _switch_lines(ax, data: dict, mask: np.ndarray, label: bool = True) -> None:
    """Faint vertical lines, tagged ``gid="switch"``, where the waypoint changes."""
    times, numbers = switch_times(data["t"][mask], data["waypoint"][mask])
    trans = transforms.blended_transform_factory(ax.transData, ax.transAxes)
    prefix = "wp " if len(times) <= 8 else ""
    for tt, k in zip(times, numbers):
        ax.axvline(tt, color=SWITCH_COLOR, linewidth=0.6, alpha=0.5, zorder=1, gid="switch")
        if label:
            ax.text(tt, 0.985, f" {prefix}{k}", transform=trans, ha="left", va="top", fontsize=6.5,
                    color="#666666", gid="switch")


#: The panels of each stage: ``(series, y label, title)``; ``{turn}`` is "heading" in the plane
#: and "attitude" in 3D.
BODY_PANELS = (
    ("body_path", "distance to the\nnominal path (m)",
     "body: deviation from the nominal path (the straight segment between body waypoints)"),
    ("body_attitude", "{turn} from the\nnominal (rad)",
     "body: {turn} deviation from the nominal ({how} between the waypoints)"),
    ("body_target", "distance to the\nactive target (m)",
     "body: distance to the active intermediate target"),
)
EE_PANELS = (
    ("tip_path", "distance to the\nnominal path (m)",
     "moving end-effector: deviation from the nominal path (anchor to anchor)"),
    ("tip_target", "distance to the\nactive target (m)",
     "moving end-effector: distance to the active intermediate target"),
)


def _draw(axes, result, panels, stage: int, window, max_points: int, switches: bool,
          letters: str, series=None) -> None:
    """Draw ``panels`` (of :data:`BODY_PANELS` or :data:`EE_PANELS`) into ``axes``."""
    data = result.data
    t = data["t"]
    window = resolve_window(result, window)
    mask = time_mask(t, window)
    series = tracking(result) if series is None else series
    words = {"turn": "heading", "how": "interpolated"} if result.dimension == 2 \
        else {"turn": "attitude", "how": "slerped"}
    what = "body" if stage == BODY else "end-effector"
    for ax, (key, ylabel, title), letter in zip(axes, panels, letters):
        shade_stages(ax, t[mask], data["stage"][mask])
        if switches:
            _switch_lines(ax, data, mask)
        values = series[key][mask]
        if stage == BODY:
            tt, yy = envelope(t[mask], values, max_points)
            ax.plot(tt, yy, color=BODY_DARK, linewidth=0.9, gid=key)
        else:
            moving = series["tip_boom"][mask]
            for i in range(result.scenario.n_booms):
                if not (moving == i).any():
                    continue
                tt, yy = envelope(t[mask], np.where(moving == i, values, np.nan), max_points)
                ax.plot(tt, yy, color=boom_color(i), linewidth=0.9, gid=f"{key}{i}",
                        label=boom_label(result.scenario.robot, i, short=True))
        ax.set_xlim(*_time_limits(t, window))
        ax.set_ylabel(ylabel.format(**words))
        ax.set_title(f"({letter}) {title.format(**words)}", loc="left", fontsize=8.5)
        if np.isfinite(values).any():
            ax.set_ylim(0.0, 1.12 * float(np.nanmax(values)) or 1.0)
            if stage != BODY and key == panels[0][0]:
                ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), handlelength=1.6,
                          borderaxespad=0.0)
        else:
            ax.set_ylim(0.0, 1.0)
            ax.set_yticks([])
            ax.text(0.5, 0.5, f"no {what} movement in this time window", transform=ax.transAxes,
                    ha="center", va="center", fontsize=8.5, color="#666666")


def draw_body_error(axes, result, window=None, max_points: int = MAX_POINTS,
                    switches: bool = True, series=None) -> None:
    """Draw the body's three panels into ``axes`` (see :func:`plot_body_error`)."""
    _draw(axes, result, BODY_PANELS, BODY, window, max_points, switches, "abc", series)


def draw_ee_error(axes, result, window=None, max_points: int = MAX_POINTS,
                  switches: bool = True, series=None, letters: str = "ab") -> None:
    """Draw the moving end-effector's two panels into ``axes`` (see :func:`plot_ee_error`)."""
    _draw(axes, result, EE_PANELS, END_EFFECTOR, window, max_points, switches, letters, series)


def _window_text(result, window) -> str:
    window = resolve_window(result, window)
    if window is None:
        return "whole run"
    t0, t1 = window_bounds(window)
    return f"first {t1:g} s" if t0 == 0.0 else f"{t0:g}–{t1:g} s"


def _figure(result, axes, n: int, title: str | None, window, figsize, dpi):
    """A new figure of ``n`` stacked panels sharing time, or the figure of ``axes``."""
    if axes is not None:
        axes = list(np.asarray(axes).flat)
        if len(axes) != n:
            raise ValueError(f"axes: {n} axes needed, got {len(axes)}")
        return root_figure(axes[0]), axes
    fig = new_figure(figsize or (8.0, 0.9 + 1.75 * n), dpi)
    axes = fig.subplots(n, 1, sharex=True,
                        gridspec_kw=grid(fig, n, 1, left=0.95, right=1.55, bottom=0.5,
                                         top=0.62 if title else 0.32, hgap=0.38))
    axes = list(np.atleast_1d(axes))
    if title:
        fig.suptitle(f"{result.scenario.name}: {title}, {_window_text(result, window)}")
    return fig, axes


def plot_body_error(result, axes=None, *, window=None, title: bool = True, figsize=None,
                    dpi: float = DPI, max_points: int = MAX_POINTS, switches: bool = True):
    """The body's tracking versus time, either dimension (``body_error.png`` of a planar run):
    (a) its distance to the nominal path, (b) its heading (plane) or attitude (3D) deviation
    from the nominal, (c) its distance to the active intermediate target (the paper's Figure
    nominal a). End-effector stages are shaded, waypoint switches marked.

    Parameters
    ----------
    result : reachbot.api.SimulationResult
    axes : sequence of three matplotlib.axes.Axes, optional
        Draw into these axes; by default a new figure is made.
    window : float, tuple of float, None or "auto"
        ``None`` (default) for the whole run, the first ``window`` seconds, a ``(t0, t1)`` pair
        or ``"auto"`` (see :func:`resolve_window`).
    title : bool
        Add a title.
    figsize : tuple of float, optional
        Size of a new figure, inches.
    dpi : float
        Resolution of a new figure.
    max_points : int
        Largest number of points drawn per line.
    switches : bool
        Mark waypoint switches with faint numbered vertical lines.

    Returns
    -------
    matplotlib.figure.Figure
    """
    with style():
        fig, axes = _figure(result, axes, 3, "body tracking" if title else None, window,
                            figsize, dpi)
        draw_body_error(axes, result, window=window, max_points=max_points, switches=switches)
        axes[-1].set_xlabel("time (s) (shaded: end-effector stages)")
    return fig


def plot_ee_error(result, axes=None, *, window=None, title: bool = True, figsize=None,
                  dpi: float = DPI, max_points: int = MAX_POINTS, switches: bool = True):
    """The moving end-effector's tracking versus time, either dimension (``ee_error.png`` of a
    planar run): (a) its distance to the nominal path, (b) its distance to the active
    intermediate target (the paper's Figure nominal b), one colour per boom.

    Parameters are those of :func:`plot_body_error` (``axes``: two).

    Returns
    -------
    matplotlib.figure.Figure
    """
    with style():
        fig, axes = _figure(result, axes, 2, "end-effector tracking" if title else None,
                            window, figsize, dpi)
        draw_ee_error(axes, result, window=window, max_points=max_points, switches=switches)
        axes[-1].set_xlabel("time (s) (shaded: end-effector stages)")
    return fig


def plot_errors(result, axes=None, *, window=None, title: bool = True, figsize=None,
                dpi: float = DPI, max_points: int = MAX_POINTS, switches: bool = True):
    """The body's and the moving end-effector's tracking in one figure sharing the time axis,
    either dimension (``errors.png`` of a 3D run): the panels of :func:`plot_body_error`, then
    those of :func:`plot_ee_error`.

    Parameters
    ----------
    result : reachbot.api.SimulationResult
    axes : sequence of five matplotlib.axes.Axes, optional
        By default a new five-panel figure is made.
    window, title, figsize, dpi, max_points, switches
        See :func:`plot_body_error`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    with style():
        fig, axes = _figure(result, axes, 5, "tracking" if title else None, window, figsize,
                            dpi)
        series = tracking(result)
        draw_body_error(axes[:3], result, window=window, max_points=max_points,
                        switches=switches, series=series)
        draw_ee_error(axes[3:], result, window=window, max_points=max_points,
                      switches=switches, series=series, letters="de")
        axes[-1].set_xlabel("time (s) (shaded: end-effector stages)")
    return fig
