"""The overlay figure of a cross-validation: both traversals, and their differences over time."""

from __future__ import annotations

import numpy as np
from matplotlib.lines import Line2D

from reachbot.figures._style import (
    BODY_DARK,
    COMPONENT_COLORS,
    DPI,
    SWITCH_COLOR,
    boom_color,
    envelope,
    grid,
    new_figure,
    stride,
    style,
    switch_times,
)
from reachbot.figures.overview import plot_overview
from reachbot.planning.waypoints import BODY

#: Values below this are drawn at it on the logarithmic axes (exact agreement).
FLOOR = 1e-12


def _log_series(ax, t, y, scale, **kw):
    y = np.asarray(y, float) * scale
    y = np.where(np.isfinite(y), np.maximum(y, FLOOR * scale), np.nan)
    tt, yy = envelope(t, y)
    ax.plot(tt, yy, **kw)


def _grip_marks(axes, result):
    """Mark on each time axis where our run's grip let go and where it was gripped again (the
    MuJoCo run's are the same steps when ``result.compared["grip_events"]["same"]``)."""
    g = result.analytic.run.grips
    dt = result.scenario.sim.dt
    for step, color, label in ((g["release_step"], "#d62728", f"boom {g['release_boom']} lets go"),
                               (g["regrasp_step"], "#2ca02c", "re-gripped")):
        if step < 0:
            continue
        for k, ax in enumerate(axes):
            ax.axvline(step * dt, color=color, lw=0.9, ls="--", zorder=1,
                       label=label if k == 0 else None)


def _wrapped(text: str, width: int = 110) -> str:
    import textwrap

    return "\n".join(textwrap.wrap(text, width))


def _paths_in_the_plane(fig, cell, result) -> None:
    """The planar top panel: our traversal (world, nominal and actual paths, as in the overview
    figure) with MuJoCo's body and end-effector paths drawn over it in dotted black."""
    a, b = result.analytic, result.mujoco
    top = fig.add_subplot(cell)
    plot_overview(a, ax=top, snapshots=[], legend=False, title=False)
    mb = b.data
    idx = stride(len(mb["t"]))
    top.plot(mb["body_x"][idx], mb["body_y"][idx], ":", color="black", lw=1.2, zorder=9)
    for w in b.plan.waypoints:
        if w.kind == BODY:
            continue
        rows = np.flatnonzero(mb["waypoint"] == w.number)
        rows = rows[stride(len(rows), 500)]
        top.plot(mb[f"tip{w.boom}_x"][rows], mb[f"tip{w.boom}_y"][rows], ":", color="black",
                 lw=1.0, zorder=9)
    top.legend(handles=_path_legend(result), loc="upper left", bbox_to_anchor=(1.0, 1.0),
               fontsize=7)


def _paths_in_space(fig, cells, result) -> None:
    """The 3D top panels: the traversal from above (x, y) and from the side (x, z), the anchors,
    our body path and the moving tips' paths, with MuJoCo's drawn over them in dotted black."""
    a, b = result.analytic, result.mujoco
    anchors = np.asarray(result.scenario.world.anchors, float)
    views = (fig.add_subplot(cells[0]), fig.add_subplot(cells[1]))
    for ax, (u, v, label) in zip(views, ((0, 1, "y (m)"), (0, 2, "z (m)"))):
        ax.plot(anchors[:, u], anchors[:, v], "o", color="0.35", ms=3, zorder=1)
        for res, kw in ((a, dict(lw=1.2, zorder=5)),
                        (b, dict(ls=":", color="black", lw=1.2, zorder=9))):
            md = res.data
            idx = stride(len(md["t"]))
            ax.plot(md[f"body_{'xyz'[u]}"][idx], md[f"body_{'xyz'[v]}"][idx],
                    **({"color": BODY_DARK, **kw} if res is a else kw))
            for w in res.plan.waypoints:
                if w.kind == BODY:
                    continue
                rows = np.flatnonzero(md["waypoint"] == w.number)
                rows = rows[stride(len(rows), 500)]
                color = boom_color(w.boom) if res is a else "black"
                cu, cv = "xyz"[u], "xyz"[v]
                ax.plot(md[f"tip{w.boom}_{cu}"][rows], md[f"tip{w.boom}_{cv}"][rows],
                        **{**kw, "color": color, "lw": 1.0})
        ax.set_xlabel("x (m)")
        ax.set_ylabel(label)
        ax.set_aspect("equal", adjustable="datalim")
    views[0].set_title("from above")
    views[1].set_title("from the side")
    views[1].legend(handles=_path_legend(result), loc="upper left", bbox_to_anchor=(1.0, 1.0),
                    fontsize=7)


def _path_legend(result) -> list:
    return [Line2D([], [], color=BODY_DARK, lw=1.2, label="ours: body"),
            *[Line2D([], [], color=boom_color(i), lw=1.0, label=f"ours: tip {i}")
              for i in range(result.scenario.n_booms)],
            Line2D([], [], color="black", ls=":", lw=1.2, label="MuJoCo")]


def plot_validation(result, dpi: float = DPI):
    """Draw a :class:`reachbot.mujoco.validate.ValidationResult` of either dimension.

    Top: the traversal with MuJoCo's paths drawn over ours in dotted black (planar: the overview
    figure's world, nominal and actual paths; 3D: views from above and from the side). Below,
    against time, the same panels in both dimensions: the body position and attitude
    differences (the attitude difference is the rotation angle between the two attitudes: the
    heading difference in the plane), the tip difference and MuJoCo's constraint drift, and the
    commanded-effort differences, on logarithmic axes, with the waypoint switches of our run
    and the grip events.

    Returns
    -------
    matplotlib.figure.Figure
    """
    a, b = result.analytic, result.mujoco
    d = result.diff
    sc = result.scenario
    planar = sc.dimension == 2
    cols = 1 if planar else 2
    with style():
        fig = new_figure((10.0, 10.0), dpi)
        gs = fig.add_gridspec(4, cols, height_ratios=[2.2 if planar else 1.8, 1, 1, 1],
                              **grid(fig, 4, cols, left=0.8, right=1.9,
                                     top=0.4 if planar else 1.0, bottom=0.55,
                                     hgap=0.45 if planar else 0.5,
                                     **({} if planar else {"wgap": 0.7})))
        title = (f"{sc.name}: our plant and MuJoCo ("
                 + (f"end-effector stage {sc.sim.end_effector_stage}, " if planar else "")
                 + f"booms {result.boom_mass:g} kg) - body agreement "
                 f"{1e3 * result.max_body_difference:.3g} mm\n"
                 + _wrapped(result.compared_text()))
        if planar:
            _paths_in_the_plane(fig, gs[0], result)
            fig.axes[0].set_title(title, fontsize=8)
        else:
            _paths_in_space(fig, (gs[0, 0], gs[0, 1]), result)
            fig.suptitle(title, fontsize=9)

        t = d["t"]
        ax1 = fig.add_subplot(gs[1, :])
        _log_series(ax1, t, d["body_position"], 1e3, color=COMPONENT_COLORS[0],
                    label="body position (mm)")
        _log_series(ax1, t, d["body_attitude"], 1e3, color=COMPONENT_COLORS[2],
                    label="body heading (mrad)" if planar else "body attitude (mrad)")
        ax1.axhline(1e3 * result.tolerance, color="black", lw=0.7, ls="--",
                    label=f"{1e3 * result.tolerance:g} mm")
        ax1.set_ylabel("|ours - MuJoCo|")

        ax2 = fig.add_subplot(gs[2, :], sharex=ax1)
        _log_series(ax2, t, d["tip_position"], 1e3, color=COMPONENT_COLORS[1],
                    label="tips, largest (mm)")
        drift = b.data.get("mj_constraint_drift")
        if drift is not None:
            _log_series(ax2, b.data["t"], drift, 1e3, color="black", lw=0.8,
                        label="MuJoCo grip drift (mm)")
        ax2.set_ylabel("mm")

        ax3 = fig.add_subplot(gs[3, :], sharex=ax1)
        _log_series(ax3, t, d["force_cmd"], 1.0, color=COMPONENT_COLORS[0],
                    label="commanded force (N)")
        _log_series(ax3, t, d["torque_cmd"], 1.0, color=COMPONENT_COLORS[2],
                    label="commanded torque (N m)" if planar else "commanded torques (N m)")
        ax3.set_ylabel("|ours - MuJoCo|")
        ax3.set_xlabel("time (s)")
        times, _ = switch_times(a.data["t"], a.data["waypoint"])
        _grip_marks((ax1, ax2, ax3), result)
        for ax in (ax1, ax2, ax3):
            ax.set_yscale("log")
            for ts in times:
                ax.axvline(ts, color=SWITCH_COLOR, lw=0.5, alpha=0.5, zorder=0)
            ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7)
        if len(t):
            ax1.set_xlim(t[0], t[-1])
    return fig
