"""Figures of the studies, in the style of :mod:`reachbot.figures` (no pyplot, Agg canvas).

Each function takes plain NumPy data prepared by :mod:`reachbot.campaign.studies` and returns a
:class:`matplotlib.figure.Figure`.
"""

from __future__ import annotations

import warnings

import numpy as np

from reachbot.figures._style import COMPONENT_COLORS, DPI, grid, new_figure, style

#: Colours of up to six overlaid series (Okabe-Ito, colour-blind safe).
SERIES_COLORS = ("#0072b2", "#d55e00", "#009e73", "#cc79a7", "#e69f00", "#56b4e9")
NOMINAL_COLOR = "#262626"
PAPER_COLOR = "#8c8c8c"
#: The error panels of a run, by dimension: in the plane x, y and heading; in 3D the position
#: error in x, y, z and the attitude error's rotation angle.
COMPONENTS = {2: (("x", "x error (m)"), ("y", "y error (m)"), ("phi", "φ error (rad)")),
              3: (("x", "x error (m)"), ("y", "y error (m)"), ("z", "z error (m)"),
                  ("att", "attitude error (rad)"))}


def _height(base: float, n: int) -> float:
    """Figure height for ``n`` stacked panels (``base`` for the planar three)."""
    return base if n == 3 else base * (n + 0.5) / 3.5


def column_percentiles(matrix: np.ndarray, q: float) -> np.ndarray:
    """The ``q``-th percentile of each column of ``matrix``, ignoring NaN: NumPy's
    ``nanpercentile(matrix, q, axis=0)`` (its default ``linear`` method: between the order
    statistics ``floor(h)`` and ``floor(h) + 1`` of a column's ``n`` finite values, ``h = (n - 1)
    q / 100``, interpolated as NumPy does), for all columns at once instead of one at a time.

    Parameters
    ----------
    matrix : numpy.ndarray, shape (runs, n)
    q : float
        Percentile, 0 to 100.

    Returns
    -------
    numpy.ndarray, shape (n,)
        NaN for a column without a finite value.
    """
    a = np.sort(np.asarray(matrix, float), axis=0)          # NaN sorts last
    count = np.sum(~np.isnan(a), axis=0)
    h = (np.maximum(count, 1) - 1) * (q / 100.0)
    below = np.floor(h)
    t = h - below
    i = below.astype(np.int64)
    j = np.minimum(i + 1, np.maximum(count - 1, 0))
    x0 = np.take_along_axis(a, i[None, :], axis=0)[0]
    x1 = np.take_along_axis(a, j[None, :], axis=0)[0]
    diff = x1 - x0
    out = np.where(t >= 0.5, x1 - diff * (1.0 - t), x0 + diff * t)
    out[count == 0] = np.nan
    return out


#: Fewer finite values than this in a group: a strip plot (one mark per run) instead of a
#: histogram, whose bins would say nothing about so few samples.
STRIP_BELOW = 20


def say_empty(ax, text: str) -> None:
    """Write ``text`` (why there is nothing to draw) across an axes that has no data, so that a
    figure never shows empty axes without a word."""
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", wrap=True,
            fontsize=8, color="#555555", gid="empty")
    ax.set_xticks([])
    ax.set_yticks([])


def _quiet(fn, values: np.ndarray, axis: int = 0) -> np.ndarray:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return fn(values, axis=axis)


def band_stats(matrix: np.ndarray, lo: float = 5.0, hi: float = 95.0) -> dict:
    """Per-column median, ``lo``/``hi`` percentiles, minimum and maximum over runs (rows),
    ignoring NaN (:func:`column_percentiles`)."""
    return {"median": column_percentiles(matrix, 50.0), "lo": column_percentiles(matrix, lo),
            "hi": column_percentiles(matrix, hi), "min": _quiet(np.nanmin, matrix),
            "max": _quiet(np.nanmax, matrix)}


def plot_error_bands(t: np.ndarray, series: list[dict], *, nominal: dict | None = None,
                     title: str = "", xlabel: str = "time (s)", band: tuple = (5.0, 95.0),
                     dpi: float = DPI, components=COMPONENTS[2], empty: str = ""):
    """Body error components versus time: median, percentile band and extremes over runs.

    Parameters
    ----------
    t : numpy.ndarray, shape (n,)
        Sample times, s.
    series : list of dict
        One per group of runs: ``label`` and ``x``, ``y``, ``phi`` matrices of shape
        ``(runs, n)`` (m, m, rad), NaN where a run has no sample.
    nominal : dict, optional
        ``label`` and ``x``, ``y``, ``phi`` vectors of a reference run, drawn in black.
    title : str
    xlabel : str
    band : tuple of float
        Percentiles of the shaded band.
    dpi : float
    components : sequence of (str, str)
        Key and axis label of each panel (:data:`COMPONENTS` of the run's dimension; a 3D
        study passes ``COMPONENTS[3]``, whose keys the series then carry).
    empty : str
        Why there is no run to draw, written across the panels when ``series`` is empty and
        there is no ``nominal`` (default: "no run to show").

    Returns
    -------
    matplotlib.figure.Figure
    """
    n = len(components)
    with style():
        fig = new_figure((7.0, _height(6.4, n)), dpi)
        axes = fig.subplots(n, 1, sharex=True,
                            gridspec_kw=grid(fig, n, 1, left=0.8, right=1.75, bottom=0.5,
                                             top=0.5 if title else 0.25, hgap=0.15))
        for ax, (key, ylabel) in zip(axes, components):
            if nominal is not None:
                ax.plot(t[: len(nominal[key])], nominal[key][: len(t)], color=NOMINAL_COLOR,
                        linewidth=0.9, label=nominal["label"], gid="nominal", zorder=4)
            for k, s in enumerate(series):
                color = SERIES_COLORS[k % len(SERIES_COLORS)]
                st = band_stats(s[key], *band)
                ax.fill_between(t, st["lo"], st["hi"], color=color, alpha=0.28, linewidth=0,
                                label=f"{s['label']}: {band[0]:g}–{band[1]:g}th pct",
                                gid="band")
                ax.plot(t, st["median"], color=color, linewidth=0.9,
                        label=f"{s['label']}: median", gid="median", zorder=3)
                ax.plot(t, st["min"], color=color, linewidth=0.5, alpha=0.7, linestyle=":",
                        label=f"{s['label']}: min / max", gid="extreme")
                ax.plot(t, st["max"], color=color, linewidth=0.5, alpha=0.7, linestyle=":",
                        gid="extreme")
            ax.axhline(0.0, color="#404040", linewidth=0.6, zorder=1, gid="zero")
            ax.set_ylabel(ylabel)
            if not series and nominal is None:
                say_empty(ax, empty or "no run to show")
        if series or nominal is not None:
            axes[0].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0,
                           handlelength=1.6)
        axes[-1].set_xlabel(xlabel)
        if len(t):
            axes[-1].set_xlim(float(t[0]), float(t[-1]))
        if title:
            fig.suptitle(title)
    return fig


def plot_norm_bands(t: np.ndarray, series: list[dict], *, nominal: dict | None = None,
                    title: str = "", band: tuple = (5.0, 95.0), dpi: float = DPI):
    """Body position error norm over the whole traversal: median, band and maximum over runs.

    Parameters
    ----------
    t : numpy.ndarray, shape (n,)
        Sample times, s.
    series : list of dict
        ``label`` and ``norm`` matrix ``(runs, n)``, m.
    nominal : dict, optional
        ``label`` and ``norm`` vector of a reference run.
    title : str
    band : tuple of float
    dpi : float

    Returns
    -------
    matplotlib.figure.Figure
    """
    with style():
        fig = new_figure((7.0, 3.0), dpi)
        ax = fig.subplots(gridspec_kw=grid(fig, left=0.8, right=1.75, bottom=0.5,
                                           top=0.35 if title else 0.2))
        if nominal is not None:
            n = min(len(t), len(nominal["norm"]))
            ax.plot(t[:n], nominal["norm"][:n], color=NOMINAL_COLOR, linewidth=0.7,
                    label=nominal["label"], gid="nominal", zorder=4)
        for k, s in enumerate(series):
            color = SERIES_COLORS[k % len(SERIES_COLORS)]
            st = band_stats(s["norm"], *band)
            ax.fill_between(t, st["lo"], st["hi"], color=color, alpha=0.3, linewidth=0,
                            label=f"{s['label']}: {band[0]:g}–{band[1]:g}th pct", gid="band")
            ax.plot(t, st["max"], color=color, linewidth=0.5, linestyle=":",
                    label=f"{s['label']}: max", gid="extreme")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("body position error (m)")
        if len(t):
            ax.set_xlim(float(t[0]), float(t[-1]))
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
        if title:
            ax.set_title(title)
    return fig


def plot_distributions(panels: list[dict], *, title: str = "", dpi: float = DPI,
                       empty: str = ""):
    """Per-run quantities with their median, 95th percentile and worst value: a histogram per
    group of at least :data:`STRIP_BELOW` runs, a strip plot (one mark per run, a row per
    group) below that.

    Parameters
    ----------
    panels : list of dict
        ``label`` (axis label with unit), ``groups`` (list of ``(name, values)``) and optionally
        ``paper`` (``(value, text)``: the paper's figure, shown as the panel's title).
    title : str
    dpi : float
    empty : str
        Why a panel has no finite value to show, written across it (default: "no run to show").

    Returns
    -------
    matplotlib.figure.Figure
    """
    n = len(panels)
    with style():
        fig = new_figure((3.0 * n + 0.6, 3.0), dpi)
        axes = np.atleast_1d(fig.subplots(1, n, gridspec_kw=grid(
            fig, 1, n, left=0.6, right=0.2, bottom=0.55, top=0.75 if title else 0.4, wgap=0.55)))
        for ax, panel in zip(axes, panels):
            groups = [(name, np.asarray(values, float)) for name, values in panel["groups"]]
            groups = [(name, v[np.isfinite(v)]) for name, v in groups]
            strip = any(0 < v.size < STRIP_BELOW for _, v in groups)
            drawn = 0
            for k, (name, values) in enumerate(groups):
                if not values.size:
                    continue
                drawn += 1
                color = SERIES_COLORS[k % len(SERIES_COLORS)]
                if strip:
                    # one mark per run on the group's row, spread a little so equal values show
                    spread = np.linspace(-0.15, 0.15, values.size) if values.size > 1 else [0.0]
                    ax.scatter(values, k + np.asarray(spread), s=14, color=color, alpha=0.8,
                               label=f"{name}: one mark per run", gid="strip", zorder=3)
                else:
                    bins = min(30, max(5, int(np.sqrt(values.size)) + 1))
                    span = values.max() - values.min()
                    if span <= 0:
                        bins = 1
                    ax.hist(values, bins=bins, color=color, alpha=0.55, label=name, gid="hist")
                for q, ls in ((50.0, "-"), (95.0, "--")):
                    ax.axvline(np.percentile(values, q), color=color, linestyle=ls,
                               linewidth=0.9, gid=f"p{q:g}")
                ax.axvline(values.max(), color=color, linestyle=":", linewidth=0.9, gid="worst")
            if panel.get("paper") is not None:
                ax.set_title(panel["paper"][1], fontsize=8, color="#555555")
            ax.set_xlabel(panel["label"])
            if not drawn:
                say_empty(ax, empty or "no run to show")
            elif strip:
                ax.set_yticks(range(len(groups)), [name for name, _ in groups])
                ax.set_ylim(-0.5, len(groups) - 0.5)
            else:
                ax.set_ylabel("runs")
            ax.ticklabel_format(axis="x", useOffset=False)
        axes[0].plot([], [], color="#555555", linestyle="-", label="median")
        axes[0].plot([], [], color="#555555", linestyle="--", label="95th pct")
        axes[0].plot([], [], color="#555555", linestyle=":", label="worst")
        axes[0].legend(loc="best", fontsize=7)
        if title:
            fig.suptitle(title)
    return fig


def plot_overlay(t_list: list[np.ndarray], series: list[dict], *, title: str = "",
                 xlabel: str = "time (s)", dpi: float = DPI, components=COMPONENTS[2]):
    """Body error components of a few runs overlaid (the paper's Figure model_error).

    Parameters
    ----------
    t_list : list of numpy.ndarray
        Sample times of each run, s.
    series : list of dict
        ``label``, ``color`` (optional) and ``x``, ``y``, ``phi`` vectors (m, m, rad).
    title, xlabel : str
    dpi : float
    components : sequence of (str, str)
        Key and axis label of each panel (:data:`COMPONENTS` of the dimension).

    Returns
    -------
    matplotlib.figure.Figure
    """
    n = len(components)
    with style():
        fig = new_figure((7.0, _height(6.0, n)), dpi)
        axes = fig.subplots(n, 1, sharex=True,
                            gridspec_kw=grid(fig, n, 1, left=0.8, right=1.55, bottom=0.5,
                                             top=0.5 if title else 0.25, hgap=0.15))
        t_end = 0.0
        for k, (t, s) in enumerate(zip(t_list, series)):
            color = s.get("color", SERIES_COLORS[k % len(SERIES_COLORS)])
            for ax, (key, _) in zip(axes, components):
                ax.plot(t, s[key], color=color, linewidth=0.9, label=s["label"], gid="run")
            if len(t):
                t_end = max(t_end, float(t[-1]))
        for ax, (_, ylabel) in zip(axes, components):
            ax.axhline(0.0, color="#404040", linewidth=0.6, zorder=1, gid="zero")
            ax.set_ylabel(ylabel)
        axes[0].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
        axes[-1].set_xlabel(xlabel)
        axes[-1].set_xlim(0.0, t_end if t_end > 0 else 1.0)
        if title:
            fig.suptitle(title)
    return fig


def plot_model_error_traversal(t_list, norms, labels, colors, waypoints, reach, *,
                               title: str = "", dpi: float = DPI):
    """Body error norm over the whole traversal per run, and each waypoint's reach time
    relative to the nominal run.

    Parameters
    ----------
    t_list, norms : list of numpy.ndarray
        Sample times (s) and body position error norm (m) of each run.
    labels, colors : list of str
    waypoints : numpy.ndarray of int
        Waypoint numbers.
    reach : list of numpy.ndarray
        Reach time of each waypoint minus the nominal run's, per run, s (NaN if not reached).
    title : str
    dpi : float

    Returns
    -------
    matplotlib.figure.Figure
    """
    with style():
        fig = new_figure((7.0, 5.2), dpi)
        ax, bx = fig.subplots(2, 1, gridspec_kw=grid(fig, 2, 1, left=0.8, right=1.55, bottom=0.5,
                                                     top=0.5 if title else 0.25, hgap=0.6))
        for t, n, lab, c in zip(t_list, norms, labels, colors):
            ax.plot(t, n, color=c, linewidth=0.6, label=lab, gid="run")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("body position error (m)")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
        width = 0.8 / max(len(reach), 1)
        for k, (r, lab, c) in enumerate(zip(reach, labels, colors)):
            bx.bar(waypoints + (k - (len(reach) - 1) / 2) * width, r, width=width, color=c,
                   label=lab, gid="reach")
        bx.axhline(0.0, color="#404040", linewidth=0.6)
        bx.set_xticks(waypoints)
        bx.set_xlabel("waypoint")
        bx.set_ylabel("reach time − nominal (s)")
        if title:
            fig.suptitle(title)
    return fig


def plot_trade(masses: np.ndarray, curves: list[dict], *, mean: np.ndarray | None = None,
               marks: dict | None = None, paper: dict | None = None, ylabel: str,
               title: str = "", dpi: float = DPI):
    """A quantity versus body mass, one line per movement (the paper's Figure trade_study).

    Parameters
    ----------
    masses : numpy.ndarray
        Body masses, kg.
    curves : list of dict
        ``label`` and ``values`` (same length as ``masses``; NaN for failed runs).
    mean : numpy.ndarray, optional
        Mean over the movements, drawn dashed.
    marks : dict, optional
        ``{text: mass}`` vertical markers of our results.
    paper : dict, optional
        ``{text: mass}`` vertical markers of the paper's values.
    ylabel, title : str
    dpi : float

    Returns
    -------
    matplotlib.figure.Figure
    """
    with style():
        fig = new_figure((7.0, 3.6), dpi)
        ax = fig.subplots(gridspec_kw=grid(fig, left=0.75, right=1.9, bottom=0.5,
                                           top=0.35 if title else 0.2))
        for k, c in enumerate(curves):
            ax.plot(masses, c["values"], color=SERIES_COLORS[k % len(SERIES_COLORS)],
                    marker="o", markersize=3, label=c["label"], gid="curve")
        if mean is not None:
            ax.plot(masses, mean, color=NOMINAL_COLOR, linestyle="--", linewidth=1.2,
                    label="mean", gid="mean")
        for text, m in (marks or {}).items():
            if m is not None:
                ax.axvline(m, color=NOMINAL_COLOR, linewidth=0.8, alpha=0.7, gid="mark")
                ax.text(m, 0.02, f" {text}", transform=ax.get_xaxis_transform(), rotation=90,
                        ha="right", va="bottom", fontsize=7)
        for text, m in (paper or {}).items():
            ax.axvline(m, color=PAPER_COLOR, linewidth=1.0, linestyle="-.", gid="paper")
            ax.text(m, 0.98, f" {text}", transform=ax.get_xaxis_transform(), rotation=90,
                    ha="left", va="top", fontsize=7, color="#555555")
        ax.set_xlabel("body mass (kg)")
        ax.set_ylabel(ylabel)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
        if title:
            ax.set_title(title)
    return fig


def plot_sweep(params: list[dict], metric: str, values: np.ndarray, ok: np.ndarray, *,
               title: str = "", dpi: float = DPI):
    """A metric versus each swept parameter; failed runs as crosses on the top edge.

    Parameters
    ----------
    params : list of dict
        ``name`` and ``values`` (numeric, one per run) of each scalar swept parameter.
    metric : str
        Column name of the metric.
    values : numpy.ndarray
        Metric per run (NaN where missing).
    ok : numpy.ndarray of bool
        Whether each run finished.
    title : str
    dpi : float

    Returns
    -------
    matplotlib.figure.Figure
    """
    n = max(len(params), 1)
    cols = min(n, 3)
    rows = -(-n // cols)
    with style():
        fig = new_figure((2.6 * cols + 0.8, 2.4 * rows + 0.5), dpi)
        axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False, gridspec_kw=grid(
            fig, rows, cols, left=0.75, right=0.15, bottom=0.5, top=0.45 if title else 0.2,
            wgap=0.35, hgap=0.6))).ravel()
        finite = np.isfinite(values)
        for ax, p in zip(axes, params):
            x = np.asarray(p["values"], float)
            good = ok & finite
            ax.scatter(x[good], values[good], s=12, color=SERIES_COLORS[0], gid="ok",
                       label="finished")
            bad = ~ok
            if bad.any():
                ax.scatter(x[bad], np.full(bad.sum(), 1.0), s=18, marker="x",
                           color=SERIES_COLORS[1], transform=ax.get_xaxis_transform(),
                           clip_on=False, gid="failed", label="failed")
            ax.set_xlabel(p["name"])
            ax.set_ylabel(metric)
        if not params:
            axes[0].text(0.5, 0.5, "no scalar numeric parameter to plot against",
                         transform=axes[0].transAxes, ha="center", va="center")
        for ax in axes[len(params):]:
            if params:
                ax.set_visible(False)
        if title:
            fig.suptitle(title)
    return fig


__all__ = [
    "COMPONENTS",
    "COMPONENT_COLORS",
    "band_stats",
    "plot_distributions",
    "plot_error_bands",
    "plot_model_error_traversal",
    "plot_norm_bands",
    "plot_overlay",
    "plot_sweep",
    "plot_trade",
]
