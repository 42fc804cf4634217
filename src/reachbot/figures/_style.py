"""Shared look and helpers of the figures: colours, figure creation, decimation, saving.

Figures are built on :class:`matplotlib.figure.Figure` with an Agg canvas attached, never through
:mod:`matplotlib.pyplot`, so drawing them changes no global state and needs no display.
"""

from __future__ import annotations

import math
from contextlib import contextmanager
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from reachbot.palette import BOOM_COLORS, boom_color, boom_colors  # noqa: F401 (the figures' colours)
from reachbot.simulation.layout import N_BOOMS

#: Resolution of the saved PNG figures, dots per inch.
DPI = 120
#: Largest number of points drawn per line; longer series are decimated.
MAX_POINTS = 4000

#: Body colour (the paper's yellow), a darker shade for the actual path, and the fill of the body.
BODY_COLOR = "#e0a800"
BODY_DARK = "#7a5c00"
BODY_FILL = "#f6dc8a"
#: Where each boom sits on the body (booms count counter-clockwise from the front-left corner).
BOOM_NAMES = ("front-left", "rear-left", "rear-right", "front-right")
WALL_COLOR = "#8c8c8c"
WALL_FILL = "#cfcfcf"
ANCHOR_COLOR = "#262626"
#: Colours of the x, y and heading components in error plots.
COMPONENT_COLORS = ("#1f4e9c", "#c0392b", "#2e8b57")
#: Faint vertical lines at waypoint switches.
SWITCH_COLOR = "#8c8c8c"

assert len(BOOM_COLORS) == N_BOOMS


def n_booms_of(data: dict) -> int:
    """Number of booms of a planar log (its ``tip{i}_x`` columns)."""
    n = 0
    while f"tip{n}_x" in data:
        n += 1
    return n


def boom_label(robot, i: int, short: bool = False) -> str:
    """Legend label of boom ``i`` of a planar robot: its corner for the default four booms
    (``"boom 0 (front-left)"``), else its shoulder in the body frame (``short``: just
    ``"boom 5"``)."""
    if getattr(robot, "booms", None) is None:
        return f"boom {i} ({BOOM_NAMES[i]})"
    if short:
        return f"boom {i}"
    x, y = robot.booms[i].shoulder
    return f"boom {i} (at {x:+.2f}, {y:+.2f} m)"

STYLE = {
    "font.size": 9,
    "axes.titlesize": 10,
    "axes.labelsize": 9,
    "xtick.labelsize": 8,
    "ytick.labelsize": 8,
    "legend.fontsize": 8,
    "legend.frameon": False,
    "axes.linewidth": 0.8,
    "axes.grid": True,
    "grid.color": "#d9d9d9",
    "grid.linewidth": 0.5,
    "lines.linewidth": 1.0,
    "lines.solid_capstyle": "butt",
    "path.simplify": True,
    "figure.facecolor": "white",
    "axes.facecolor": "white",
    "savefig.facecolor": "white",
}


@contextmanager
def style():
    """Temporarily apply :data:`STYLE` while artists are created (restored afterwards)."""
    with matplotlib.rc_context(STYLE):
        yield


def new_figure(figsize, dpi: float = DPI, layout: str | None = None) -> Figure:
    """A stand-alone figure with an Agg canvas (no pyplot, no global figure manager).

    Parameters
    ----------
    figsize : tuple of float
        Width and height, inches.
    dpi : float
        Resolution, dots per inch.
    layout : str or None
        Layout engine; ``None`` (default) for the fixed margins of :func:`grid`, which are much
        cheaper to draw than ``"constrained"``.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = Figure(figsize=figsize, dpi=dpi, layout=layout)
    FigureCanvasAgg(fig)
    return fig


def grid(fig: Figure, nrows: int = 1, ncols: int = 1, *, left: float = 0.7,
         right: float = 0.15, bottom: float = 0.5, top: float = 0.35, wgap: float = 0.0,
         hgap: float = 0.0) -> dict:
    """Grid-spec keywords for fixed margins and gaps given in inches.

    Fixed margins make drawing a figure about twice as fast as a layout engine; the figure
    functions size them for their labels.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    nrows, ncols : int
    left, right, bottom, top : float
        Margins, inches.
    wgap, hgap : float
        Space between columns and between rows, inches.

    Returns
    -------
    dict
        For ``fig.subplots(..., gridspec_kw=...)`` or ``fig.add_gridspec(**...)``.
    """
    w, h = fig.get_size_inches()
    axw = max((w - left - right - (ncols - 1) * wgap) / ncols, 1e-3)
    axh = max((h - top - bottom - (nrows - 1) * hgap) / nrows, 1e-3)
    return {"left": left / w, "right": 1.0 - right / w, "bottom": bottom / h,
            "top": 1.0 - top / h, "wspace": wgap / axw, "hspace": hgap / axh}


def root_figure(ax) -> Figure:
    """The top-level figure that holds ``ax`` (also when ``ax`` sits in a sub-figure)."""
    try:
        return ax.get_figure(root=True)
    except TypeError:  # matplotlib < 3.10
        fig = ax.figure
        while getattr(fig, "figure", fig) is not fig:
            fig = fig.figure
        return fig


def save_figure(fig: Figure, path: Path, dpi: float | None = None) -> Path:
    """Write ``fig`` as an RGB PNG that is byte-for-byte the same for the same figure.

    The figure is rendered by its Agg canvas and encoded by Pillow without any metadata (no
    software version, no date), at a moderate compression level that keeps saving fast.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : pathlib.Path
    dpi : float, optional
        Resolution; by default the figure's own.

    Returns
    -------
    pathlib.Path
    """
    from PIL import Image

    path = Path(path)
    if dpi is not None and dpi != fig.dpi:
        fig.set_dpi(dpi)
    canvas = fig.canvas
    if not isinstance(canvas, FigureCanvasAgg):
        fig.savefig(path, dpi=fig.dpi, format="png", metadata={"Software": None},
                    facecolor="white")
        return path
    canvas.draw()
    width, height = canvas.get_width_height(physical=True)
    image = Image.frombuffer("RGBA", (width, height), canvas.buffer_rgba(), "raw", "RGBA", 0, 1)
    resolution = round(float(fig.dpi))
    image.convert("RGB").save(path, format="png", compress_level=3,
                              dpi=(resolution, resolution))
    return path


def stride(n: int, max_points: int = MAX_POINTS) -> np.ndarray:
    """Row indices that keep at most about ``max_points`` of ``n`` rows, first and last included.

    Parameters
    ----------
    n : int
        Number of rows.
    max_points : int

    Returns
    -------
    numpy.ndarray of int
    """
    if n <= max_points:
        return np.arange(n)
    k = math.ceil(n / max_points)
    idx = np.arange(0, n, k)
    if idx[-1] != n - 1:
        idx = np.append(idx, n - 1)
    return idx


def envelope(t: np.ndarray, y: np.ndarray, max_points: int = MAX_POINTS):
    """Decimate a time series for drawing, keeping every bucket's minimum and maximum.

    Rows are grouped in buckets of ``k`` consecutive samples; each bucket contributes its
    smallest and largest value in time order, so peaks (spikes at target switches, clipped
    efforts) survive. NaN marks gaps: an all-NaN bucket stays a gap, and a bucket that starts or
    ends with NaN keeps a NaN point there so that the line still breaks.

    Parameters
    ----------
    t, y : numpy.ndarray, shape (n,)
        Times and values; ``y`` may hold NaN.
    max_points : int
        Target number of points (about two per bucket).

    Returns
    -------
    t, y : numpy.ndarray
        The decimated series (the input itself if it is short enough).
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    n = len(y)
    if n <= max_points:
        return t, y
    k = math.ceil(n / max(max_points // 2, 1))
    nb = math.ceil(n / k)
    pad = nb * k - n
    tp = np.concatenate([t, np.full(pad, t[-1])]).reshape(nb, k)
    yp = np.concatenate([y, np.full(pad, np.nan)]).reshape(nb, k)
    finite = np.isfinite(yp)
    lo = np.where(finite, yp, np.inf).argmin(axis=1)
    hi = np.where(finite, yp, -np.inf).argmax(axis=1)
    rows = np.arange(nb)
    first, second = np.minimum(lo, hi), np.maximum(lo, hi)
    some = finite.any(axis=1)
    last_real = np.full(nb, k - 1)
    if pad:
        last_real[-1] = k - 1 - pad
    pre = some & ~finite[:, 0]
    post = some & ~finite[rows, last_real]
    tt = np.stack([tp[:, 0], tp[rows, first], tp[rows, second], tp[rows, last_real]], axis=1)
    yy = np.stack([np.full(nb, np.nan), yp[rows, first], yp[rows, second],
                   np.full(nb, np.nan)], axis=1)
    keep = np.stack([pre, np.ones(nb, bool), first != second, post], axis=1)
    return tt[keep], yy[keep]


def time_mask(t: np.ndarray, window) -> np.ndarray:
    """Rows inside a time window.

    Parameters
    ----------
    t : numpy.ndarray
        Times, s.
    window : float, tuple of float or None
        ``None`` for all rows, a duration ``T`` for ``0 <= t <= T`` (the first ``T`` seconds), or
        ``(t0, t1)``.

    Returns
    -------
    numpy.ndarray of bool
    """
    if window is None:
        return np.ones(len(t), bool)
    t0, t1 = window_bounds(window)
    return (t >= t0) & (t <= t1)


def window_bounds(window) -> tuple[float, float]:
    """``(t0, t1)`` of a window given as a duration or a pair (see :func:`time_mask`)."""
    if np.ndim(window) == 0:
        window = float(window)
        if not window > 0.0:
            raise ValueError(f"window must be positive, got {window!r}")
        return 0.0, window
    t0, t1 = (float(v) for v in window)
    if not t1 > t0:
        raise ValueError(f"window must have t1 > t0, got {window!r}")
    return t0, t1


def switch_times(t: np.ndarray, waypoint: np.ndarray):
    """Times at which the active waypoint changes and the waypoint that starts there.

    Parameters
    ----------
    t, waypoint : numpy.ndarray
        Time and 1-based waypoint columns.

    Returns
    -------
    times : numpy.ndarray
    numbers : numpy.ndarray of int
    """
    if len(t) < 2:
        return np.empty(0), np.empty(0, int)
    idx = np.flatnonzero(np.diff(waypoint) != 0) + 1
    return t[idx], waypoint[idx].astype(int)


def shade_stages(ax, t: np.ndarray, stage: np.ndarray) -> None:
    """Shade the spans of the end-effector stages (``stage`` 1) on ``ax`` in light grey.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    t, stage : numpy.ndarray, shape (n,)
        The log's times (s) and ``stage`` column (0 body, 1 end-effector movement).
    """
    if len(t) < 2:
        return
    on = stage > 0.5
    edges = np.flatnonzero(np.diff(on.astype(int))) + 1
    starts = ([0] if on[0] else []) + [e for e in edges if on[e]]
    for s0 in starts:
        after = edges[edges > s0]
        s1 = after[0] if len(after) else len(t) - 1
        ax.axvspan(t[s0], t[s1], color="#eeeeee", lw=0, gid="end-effector stage")


def status_text(result) -> str:
    """``"all 14 waypoints reached in 762.9 s"`` or what was reached before the run stopped."""
    from reachbot.console import counted

    totals = result.metrics["totals"]
    n, k = totals["waypoints"], totals["waypoints_reached"]
    if result.ok:
        what = "the only waypoint" if n == 1 else f"all {n} waypoints"
        return f"{what} reached in {result.metrics['sim_time']:.1f} s"
    return (f"{k} of {counted(n, 'waypoint')} reached, {result.metrics['status']} "
            f"at t = {result.metrics['sim_time']:.1f} s")
