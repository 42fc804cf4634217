"""Joint efforts of either dimension: per boom and joint, the applied and commanded effort
against the actuator limit (``efforts.png``).

One row per boom and one column per joint kind, the revolute joints first: in the plane the
revolute torque (N m) and the prismatic force (N); in 3D the azimuth and elevation torques
(N m) and the prismatic force (N). What differs between the dimensions is only which joints a
boom has and where their limits live (:data:`JOINTS`, :func:`effort_limits`); the log columns
carry the same names (``torque{i}`` or ``torque_az{i}``, ``torque_el{i}``, and ``force{i}``,
each with its ``*_cmd{i}`` command before clipping) in both logs.
"""

from __future__ import annotations

from typing import NamedTuple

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


class Joint(NamedTuple):
    """One joint kind of a boom, a column of the efforts figure.

    Attributes
    ----------
    column : str
        Its effort's log column without the boom number (``"torque_az"``; the command is
        ``column + "_cmd"``).
    title : str
        Its name in words.
    unit : str
        ``"N m"`` for a revolute joint, ``"N"`` for the prismatic one.
    """

    column: str
    title: str
    unit: str


#: The joints of a boom by dimension, revolute first (the columns of :func:`plot_efforts`).
JOINTS = {2: (Joint("torque", "revolute torque", "N m"),
              Joint("force", "prismatic force", "N")),
          3: (Joint("torque_az", "azimuth torque", "N m"),
              Joint("torque_el", "elevation torque", "N m"),
              Joint("force", "prismatic force", "N"))}


def effort_limits(scenario) -> np.ndarray:
    """Each boom's actuator limits, in the order of :data:`JOINTS`.

    Parameters
    ----------
    scenario : reachbot.scenario.Scenario or reachbot.scenario.spatial.Scenario3D

    Returns
    -------
    numpy.ndarray, shape (n_booms, n_joints)
        In the plane every boom has the robot-wide ``(robot.revolute_torque_limit,
        robot.prismatic_force_limit)``; in 3D each boom its own ``effort``
        ``(tau_azimuth, tau_elevation, f_length)``. N m and N.
    """
    robot = scenario.robot
    if scenario.dimension == 3:
        return np.array([b.effort for b in robot.booms], float).reshape(-1, 3)
    return np.tile([robot.revolute_torque_limit, robot.prismatic_force_limit],
                   (scenario.n_booms, 1)).astype(float)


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
    """Applied and commanded joint efforts of every boom versus time, with the actuator limits,
    for a run of either dimension.

    One row per boom, one column per joint (:data:`JOINTS`: in the plane the revolute torque,
    N m, and the prismatic force, N; in 3D the azimuth and elevation torques, N m, and the
    prismatic force, N). Solid lines are the applied efforts (gid the joint's column name,
    ``"torque"``, ``"torque_az"``, ...), faint lines the commands before clipping (gid
    ``"<column>_cmd"``), dashed lines the limits ``±`` :func:`effort_limits` (gid ``"limit"``);
    shaded spans (gid ``"detached"``) show when the boom is detached and moving its end-effector.

    Parameters
    ----------
    result : reachbot.api.SimulationResult
    axes : numpy.ndarray of matplotlib.axes.Axes, shape (n_booms, n_joints), optional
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
    sc = result.scenario
    robot = sc.robot
    n_booms = sc.n_booms
    joints = JOINTS[sc.dimension]
    n_joints = len(joints)
    limits = effort_limits(sc)
    t = data["t"]
    mask = time_mask(t, window)
    tm = t[mask]
    with style():
        if axes is None:
            # 1.7 in per boom row beyond the default four (7.6 in for four); 10 in wide for
            # two joints, 2.2 in more per further joint
            fig = new_figure(figsize or (10.0 + 2.2 * (n_joints - 2), 7.6 + 1.7 * (n_booms - 4)),
                             dpi)
            axes = fig.subplots(n_booms, n_joints, sharex=True,
                                gridspec_kw=grid(fig, n_booms, n_joints, left=1.0, right=0.15,
                                                 bottom=0.85, top=0.62 if title else 0.35,
                                                 wgap=0.8, hgap=0.15))
            own = True
        else:
            fig = root_figure(np.asarray(axes).flat[0])
            own = False
        axes = np.asarray(axes).reshape(n_booms, n_joints)
        if window is None:
            tlim = (float(t[0]), float(t[-1])) if len(t) > 1 else (0.0, 1.0)
        else:
            tlim = window_bounds(window)
        for i in range(n_booms):
            color = boom_color(i)
            spans = _intervals(tm, data[f"attached{i}"][mask] < 0.5) if detached else []
            for j, joint in enumerate(joints):
                name, limit = joint.column, float(limits[i, j])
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
                # Ticks at multiples of the limit; few ticks also keep many panels fast to draw.
                ax.set_yticks(limit * np.arange(-int(top // limit), int(top // limit) + 1))
                ax.yaxis.set_major_formatter(FuncFormatter(_tick_label))
                ax.xaxis.set_major_locator(MaxNLocator(6, steps=[1, 2, 5, 10]))
                what = "force" if joint.unit == "N" else "torque"
                ax.set_ylabel(f"{boom_label(robot, i, short=True)}\n{what} ({joint.unit})"
                              if j == 0 else f"{what} ({joint.unit})")
                if i == 0:
                    ax.set_title(joint.title)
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
                fig.suptitle(f"{sc.name}: joint efforts ({status_text(result)})")
    return fig
