"""Body and end-effector tracking errors over time, as in the paper's Figure nominal.

(a) During body movement: body pose minus the active intermediate target, in x, y (m) and
heading phi (rad). (b) During end-effector movement: the moving tip minus its active target, in
x and y (m). Rows of the other stage are NaN, so the lines break between stages.
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib import transforms

from reachbot.figures._style import (
    COMPONENT_COLORS,
    DPI,
    MAX_POINTS,
    SWITCH_COLOR,
    envelope,
    grid,
    new_figure,
    root_figure,
    style,
    switch_times,
    time_mask,
    window_bounds,
)
from reachbot.planning.waypoints import BODY, END_EFFECTOR
from reachbot.figures._style import n_booms_of

#: Default window of the error plots: the first minute, like the paper.
WINDOW = 60.0


def body_error(data: dict) -> dict:
    """Body tracking error per log row, NaN outside body movement.

    Parameters
    ----------
    data : dict of numpy.ndarray
        Trajectory columns.

    Returns
    -------
    dict
        ``"x"`` and ``"y"`` (m) and ``"phi"`` (rad, wrapped to ``(-pi, pi]``).
    """
    body = data["stage"] == BODY
    ex = np.where(body, data["body_x"] - data["ref_x"], np.nan)
    ey = np.where(body, data["body_y"] - data["ref_y"], np.nan)
    dphi = data["body_phi"] - data["ref_phi"]
    ephi = np.where(body, np.arctan2(np.sin(dphi), np.cos(dphi)), np.nan)
    return {"x": ex, "y": ey, "phi": ephi}


def ee_error(data: dict) -> dict:
    """Tracking error of the moving end-effector per log row, NaN outside end-effector movement.

    Parameters
    ----------
    data : dict of numpy.ndarray
        Trajectory columns.

    Returns
    -------
    dict
        ``"x"`` and ``"y"``: ``tip{b}_x - ee_ref_x`` and ``tip{b}_y - ee_ref_y`` for the moving
        boom ``b = ee_boom`` (m).
    """
    n = len(data["t"])
    n_booms = n_booms_of(data)
    boom = data["ee_boom"].astype(int)
    moving = (data["stage"] == END_EFFECTOR) & (boom >= 0) & (boom < n_booms)
    b = np.where(moving, boom, 0)
    rows = np.arange(n)
    tip_x = np.stack([data[f"tip{i}_x"] for i in range(n_booms)]) if n else np.empty((n_booms, 0))
    tip_y = np.stack([data[f"tip{i}_y"] for i in range(n_booms)]) if n else np.empty((n_booms, 0))
    ex = np.where(moving, tip_x[b, rows] - data["ee_ref_x"], np.nan)
    ey = np.where(moving, tip_y[b, rows] - data["ee_ref_y"], np.nan)
    return {"x": ex, "y": ey}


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


def _draw_components(ax, t, errors, labels, mask, max_points):
    finite = False
    for (key, lab), color in zip(labels, COMPONENT_COLORS):
        tt, yy = envelope(t[mask], errors[key][mask], max_points)
        ax.plot(tt, yy, color=color, linewidth=0.9, label=lab, gid=key)
        finite = finite or bool(np.isfinite(yy).any())
    return finite


def _finish(ax, t, window, has_data: bool, what: str, ylabel: str) -> None:
    ax.set_xlim(*_time_limits(t, window))
    ax.axhline(0.0, color="#404040", linewidth=0.6, zorder=1, gid="zero")
    ax.set_ylabel(ylabel)
    if has_data:
        ax.margins(y=0.14)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), handlelength=1.6,
                  borderaxespad=0.0)
    else:
        ax.set_ylim(-1.0, 1.0)
        ax.set_yticks([])
        ax.text(0.5, 0.5, f"no {what} movement in this time window", transform=ax.transAxes,
                ha="center", va="center", fontsize=8.5, color="#666666")


def draw_body_error(ax, result, window=WINDOW, max_points: int = MAX_POINTS,
                    switches: bool = True) -> None:
    """Draw the body error panel into ``ax`` (see :func:`plot_body_error`)."""
    data = result.data
    t = data["t"]
    window = resolve_window(result, window)
    mask = time_mask(t, window)
    err = body_error(data)
    if switches:
        _switch_lines(ax, data, mask)
    has = _draw_components(ax, t, err, [("x", "x (m)"), ("y", "y (m)"), ("phi", "φ (rad)")],
                           mask, max_points)
    _finish(ax, t, window, has, "body", "body error (m, rad)")


def draw_ee_error(ax, result, window=WINDOW, max_points: int = MAX_POINTS,
                  switches: bool = True) -> None:
    """Draw the end-effector error panel into ``ax`` (see :func:`plot_ee_error`)."""
    data = result.data
    t = data["t"]
    window = resolve_window(result, window)
    mask = time_mask(t, window)
    err = ee_error(data)
    if switches:
        _switch_lines(ax, data, mask)
    has = _draw_components(ax, t, err, [("x", "x (m)"), ("y", "y (m)")], mask, max_points)
    _finish(ax, t, window, has, "end-effector", "end-effector error (m)")


def _window_text(result, window) -> str:
    window = resolve_window(result, window)
    if window is None:
        return "whole run"
    t0, t1 = window_bounds(window)
    return f"first {t1:g} s" if t0 == 0.0 else f"{t0:g}–{t1:g} s"


def _single(draw, result, ax, window, title, figsize, dpi, max_points, switches):
    with style():
        if ax is None:
            fig = new_figure(figsize or (7.0, 2.8), dpi)
            ax = fig.subplots(gridspec_kw=grid(fig, left=0.75, right=0.95, bottom=0.5,
                                               top=0.32))
        else:
            fig = root_figure(ax)
        draw(ax, result, window=window, max_points=max_points, switches=switches)
        ax.set_xlabel("time (s)")
        if title:
            ax.set_title(f"{title}, {_window_text(result, window)}")
    return fig


def plot_body_error(result, ax=None, *, window=WINDOW, title: bool = True, figsize=None,
                    dpi: float = DPI, max_points: int = MAX_POINTS, switches: bool = True):
    """Body position and heading error versus time (paper Figure nominal a).

    Parameters
    ----------
    result : reachbot.api.SimulationResult
    ax : matplotlib.axes.Axes, optional
        Draw into these axes; by default a new figure is made.
    window : float, tuple of float, None or "auto"
        The first ``window`` seconds (default 60 s, like the paper), a ``(t0, t1)`` pair,
        ``None`` for the whole run, or ``"auto"`` (see :func:`resolve_window`).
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
    return _single(draw_body_error, result, ax, window,
                   "Body position error during body movement" if title else None,
                   figsize, dpi, max_points, switches)


def plot_ee_error(result, ax=None, *, window=WINDOW, title: bool = True, figsize=None,
                  dpi: float = DPI, max_points: int = MAX_POINTS, switches: bool = True):
    """Moving end-effector position error versus time (paper Figure nominal b).

    Parameters are those of :func:`plot_body_error`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    return _single(draw_ee_error, result, ax, window,
                   "End-effector position error during end-effector movement" if title else None,
                   figsize, dpi, max_points, switches)


def plot_errors(result, axes=None, *, window=WINDOW, title: bool = True, figsize=None,
                dpi: float = DPI, max_points: int = MAX_POINTS, switches: bool = True):
    """Both panels of the paper's Figure nominal, sharing the time axis.

    Parameters
    ----------
    result : reachbot.api.SimulationResult
    axes : pair of matplotlib.axes.Axes, optional
        Body and end-effector axes; by default a new two-panel figure is made.
    window, title, figsize, dpi, max_points, switches
        See :func:`plot_body_error`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    with style():
        if axes is None:
            fig = new_figure(figsize or (7.0, 5.2), dpi)
            axes = fig.subplots(2, 1, sharex=True,
                                gridspec_kw=grid(fig, 2, 1, left=0.75, right=0.95, bottom=0.5,
                                                 top=0.62 if title else 0.32, hgap=0.42))
        else:
            fig = root_figure(axes[0])
        ax_body, ax_ee = axes
        draw_body_error(ax_body, result, window=window, max_points=max_points,
                        switches=switches)
        draw_ee_error(ax_ee, result, window=window, max_points=max_points, switches=switches)
        ax_ee.set_xlabel("time (s)")
        ax_body.set_title("(a) body position error during body movement", loc="left")
        ax_ee.set_title("(b) end-effector position error during end-effector movement",
                        loc="left")
        if title:
            fig.suptitle(f"{result.scenario.name}: tracking errors, "
                         f"{_window_text(result, window)}")
    return fig
