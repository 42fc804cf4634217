"""Joint efforts: per boom, the prismatic force and revolute torque against their limits."""

from __future__ import annotations

import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import FuncFormatter, MaxNLocator

from reachbot.figures._style import (
    DPI,
    MAX_POINTS,
    boom_color,
    boom_label,
    envelope,
    grid,
    new_figure,
    root_figure,
    status_text,
    style,
    time_mask,
    window_bounds,
)


def _intervals(t: np.ndarray, flag: np.ndarray):
    """``(start, end)`` times of the runs where ``flag`` is true."""
    if not len(flag):
        return []
    f = np.concatenate([[False], flag.astype(bool), [False]])
    edges = np.flatnonzero(np.diff(f.astype(np.int8)))
    starts, ends = edges[::2], edges[1::2] - 1
    return [(float(t[a]), float(t[b])) for a, b in zip(starts, ends)]


def _tick_label(value: float, _pos=None) -> str:
    """Shortest form of a tick value, with a true minus sign."""
    return f"{value:g}".replace("-", "\u2212")


def _ylim(limit: float, applied: np.ndarray, commanded: np.ndarray) -> float:
    peak = max(float(np.nanmax(np.abs(applied), initial=0.0)),
               float(np.nanmax(np.abs(commanded), initial=0.0)))
    return 1.08 * max(1.2 * limit, min(peak, 3.0 * limit))


def plot_efforts(result, axes=None, *, window=None, title: bool = True, figsize=None,
                 dpi: float = DPI, max_points: int = MAX_POINTS, detached: bool = True):
    """Applied and commanded joint efforts of every boom versus time, with the actuator limits.

    One row per boom: the prismatic force (N, left) and revolute torque (N m, right). Solid
    lines are the applied efforts, faint lines the commands before clipping, dashed lines the
    limits ``±robot.prismatic_force_limit`` and ``±robot.revolute_torque_limit``; shaded spans
    show when the boom is detached and moving its end-effector.

    Parameters
    ----------
    result : reachbot.api.SimulationResult
    axes : numpy.ndarray of matplotlib.axes.Axes, shape (n_booms, 2), optional
        Draw into these axes; by default a new figure is made.
    window : float, tuple of float or None
        The first ``window`` seconds, a ``(t0, t1)`` pair, or ``None`` (default) for the whole
        run.
    title : bool
        Add a title.
    figsize : tuple of float, optional
        Size of a new figure, inches.
    dpi : float
        Resolution of a new figure.
    max_points : int
        Largest number of points drawn per line.
    detached : bool
        Shade the spans during which each boom is detached.

    Returns
    -------
    matplotlib.figure.Figure
    """
    data = result.data
    robot = result.scenario.robot
    n_booms = result.scenario.n_booms
    t = data["t"]
    mask = time_mask(t, window)
    tm = t[mask]
    limits = (robot.prismatic_force_limit, robot.revolute_torque_limit)
    with style():
        if axes is None:
            # 1.7 in per boom row beyond the default four (7.6 in for four)
            fig = new_figure(figsize or (10.0, 7.6 + 1.7 * (n_booms - 4)), dpi)
            axes = fig.subplots(n_booms, 2, sharex=True,
                                gridspec_kw=grid(fig, n_booms, 2, left=1.0, right=0.15,
                                                 bottom=0.85, top=0.62 if title else 0.35,
                                                 wgap=0.8, hgap=0.15))
            own = True
        else:
            fig = root_figure(np.asarray(axes).flat[0])
            own = False
        axes = np.asarray(axes).reshape(n_booms, 2)
        if window is None:
            tlim = (float(t[0]), float(t[-1])) if len(t) > 1 else (0.0, 1.0)
        else:
            tlim = window_bounds(window)
        for i in range(n_booms):
            color = boom_color(i)
            spans = _intervals(tm, data[f"attached{i}"][mask] < 0.5) if detached else []
            for j, (name, unit, limit) in enumerate((("force", "N", limits[0]),
                                                     ("torque", "N m", limits[1]))):
                ax = axes[i, j]
                for a, b in spans:
                    ax.axvspan(a, b, color=color, alpha=0.08, linewidth=0, zorder=0,
                               gid="detached")
                applied = data[f"{name}{i}"][mask]
                commanded = data[f"{name}_cmd{i}"][mask]
                tc, yc = envelope(tm, commanded, max_points)
                ax.plot(tc, yc, color=color, alpha=0.3, linewidth=0.7, zorder=2,
                        gid=f"{name}_cmd")
                ta, ya = envelope(tm, applied, max_points)
                ax.plot(ta, ya, color=color, linewidth=0.8, zorder=3, gid=name)
                for s in (1.0, -1.0):
                    ax.axhline(s * limit, color="#333333", linewidth=0.8,
                               linestyle=(0, (4, 3)), zorder=4, gid="limit")
                top = _ylim(limit, applied, commanded)
                ax.set_ylim(-top, top)
                ax.set_xlim(*tlim)
                # Ticks at multiples of the limit; few ticks also keep eight panels fast to draw.
                ax.set_yticks(limit * np.arange(-int(top // limit), int(top // limit) + 1))
                ax.yaxis.set_major_formatter(FuncFormatter(_tick_label))
                ax.xaxis.set_major_locator(MaxNLocator(6, steps=[1, 2, 5, 10]))
                ax.set_ylabel(f"{boom_label(robot, i, short=True)}\nforce (N)" if j == 0
                              else "torque (N m)")
                if i == 0:
                    ax.set_title("prismatic force" if j == 0 else "revolute torque")
            axes[i, 0].yaxis.label.set_color(color)
        for ax in axes[-1]:
            ax.set_xlabel("time (s)")
        if own:
            handles = [Line2D([], [], color="#333333", linewidth=0.9, label="applied"),
                       Line2D([], [], color="#333333", alpha=0.3, linewidth=0.9,
                              label="commanded (before clipping)"),
                       Line2D([], [], color="#333333", linewidth=0.8, linestyle=(0, (4, 3)),
                              label="actuator limit")]
            if detached:
                handles.append(Patch(color="#333333", alpha=0.12, linewidth=0,
                                     label="boom detached (moving)"))
            fig.legend(handles=handles, loc="lower center", bbox_to_anchor=(0.5, 0.005),
                       ncols=len(handles))
            if title:
                fig.suptitle(f"{result.scenario.name}: joint efforts ({status_text(result)})")
    return fig
