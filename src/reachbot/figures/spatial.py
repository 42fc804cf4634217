"""Figures of a 3D run: the traversal over the terrain, body errors, efforts against limits.

- :func:`plot_overview3`: terrain (faint mesh), anchors, the nominal and the actual body path,
  the end-effector paths and the robot (body box and booms) at a few instants, seen from a
  chosen view (``elev``, ``azim`` in degrees, matplotlib's convention).
- :func:`plot_errors3`: body position error and attitude error angle against time, with the
  end-effector stages shaded, and each moving tip's distance to its target.
- :func:`plot_efforts3`: every joint's applied effort against its limit.

Built without pyplot on an Agg canvas, like :mod:`reachbot.figures`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from reachbot.figures._style import (
    ANCHOR_COLOR, BODY_COLOR, BODY_DARK, DPI, boom_color, envelope, new_figure, save_figure,
    shade_stages, stride, style,
)
from reachbot.figures.safety import plot_safety
from reachbot.model.rotations import quat_to_matrix

#: Most terrain triangles drawn (a finer mesh is drawn with every k-th face).
MAX_DRAWN_FACES = 6000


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


def plot_overview3(result, elev: float = 25.0, azim: float = -60.0, instants: int = 4,
                   dpi: float = DPI):
    """The traversal in 3D (see the module docstring). Returns a Figure."""
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    sc, d = result.scenario, result.data
    terrain = sc.world.surface()
    anchors = np.asarray(sc.world.anchors, float)
    with style():
        fig = new_figure((7.5, 6.0), dpi=dpi)
        ax = fig.add_subplot(projection="3d")
        faces = terrain.triangles
        k = max(1, int(np.ceil(len(faces) / MAX_DRAWN_FACES)))
        mesh = Poly3DCollection(faces[::k], facecolor="#d9d9d9", edgecolor="#b0b0b0",
                                linewidths=0.15, alpha=0.12)
        ax.add_collection3d(mesh)
        ax.scatter(*anchors.T, s=8, color=ANCHOR_COLOR, depthshade=False, label="anchors")
        # nominal body path: start and every body waypoint's end
        nominal = [np.asarray(sc.start.body, float)]
        for wp in result.plan.waypoints:
            if wp.kind == 0:
                nominal.append(wp.end[:3])
        nominal = np.array(nominal)
        ax.plot(*nominal.T, "--", color=BODY_COLOR, lw=1.2, label="nominal body path")
        idx = stride(len(d["t"]))
        ax.plot(d["body_x"][idx], d["body_y"][idx], d["body_z"][idx], color=BODY_DARK, lw=1.0,
                label="actual body path")
        for i in range(sc.n_booms):
            free = d[f"attached{i}"] < 0.5
            if free.any():
                x = np.where(free, d[f"tip{i}_x"], np.nan)[idx]
                y = np.where(free, d[f"tip{i}_y"], np.nan)[idx]
                z = np.where(free, d[f"tip{i}_z"], np.nan)[idx]
                ax.plot(x, y, z, color=boom_color(i), lw=0.8, alpha=0.8)
        # the robot at a few instants
        n = len(d["t"])
        rows = np.unique(np.linspace(0, n - 1, max(instants, 1)).astype(int)) if n else []
        size = sc.robot.body_size
        shoulders = np.array([b.shoulder for b in sc.robot.booms], float)
        for r in rows:
            p = np.array([d["body_x"][r], d["body_y"][r], d["body_z"][r]])
            q = np.array([d["body_qw"][r], d["body_qx"][r], d["body_qy"][r], d["body_qz"][r]])
            ax.add_collection3d(Line3DCollection(_box_edges(p, q, size), colors=BODY_DARK,
                                                 linewidths=0.8))
            R = quat_to_matrix(q)
            for i in range(sc.n_booms):
                s = p + R @ shoulders[i]
                t = np.array([d[f"tip{i}_x"][r], d[f"tip{i}_y"][r], d[f"tip{i}_z"][r]])
                ax.plot(*np.stack([s, t]).T, color=boom_color(i), lw=0.9)
            ax.text(*(p + np.array([0, 0, 0.25])), f"{d['t'][r]:.0f} s", fontsize=7)
        lo, hi = terrain.bounds
        span = float(np.max(hi - lo))
        mid = 0.5 * (lo + hi)
        for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), mid):
            setter(c - 0.5 * span, c + 0.5 * span)
        ax.set_box_aspect((1, 1, 1))
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
        ax.view_init(elev=elev, azim=azim)
        status = "all waypoints reached" if result.ok else "run failed"
        ax.set_title(f"{sc.name}: {status} in {result.metrics['sim_time']:.1f} s")
        ax.legend(loc="upper left", fontsize=7)
    return fig


def plot_errors3(result, dpi: float = DPI):
    """Body position and attitude errors and moving-tip errors against time."""
    d = result.data
    t = d["t"]
    with style():
        fig = new_figure((7.5, 6.0), dpi=dpi)
        axes = fig.subplots(3, 1, sharex=True)
        for ax in axes:
            shade_stages(ax, t, d["stage"])
        axes[0].plot(*envelope(t, 1e3 * d["pos_error"]), color=BODY_DARK)
        axes[0].set_ylabel("body position\nerror [mm]")
        axes[1].plot(*envelope(t, np.degrees(d["att_error"])), color=BODY_DARK)
        axes[1].set_ylabel("attitude error\nangle [deg]")
        for i in range(result.scenario.n_booms):
            rows = d["ee_boom"] == i
            if not rows.any():
                continue
            e = np.sqrt((d[f"tip{i}_x"] - d["ee_ref_x"]) ** 2 + (d[f"tip{i}_y"] - d["ee_ref_y"])
                        ** 2 + (d[f"tip{i}_z"] - d["ee_ref_z"]) ** 2)
            axes[2].plot(*envelope(t, np.where(rows, 1e3 * e, np.nan)), color=boom_color(i),
                         label=f"boom {i}")
        axes[2].set_ylabel("tip error to its\ntarget [mm]")
        axes[2].set_xlabel("time [s] (shaded: end-effector stages)")
        if axes[2].lines:
            # outside the axes, on the right: inside, it hid the peaks of the tip errors
            axes[2].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), handlelength=1.6,
                           borderaxespad=0.0)
        fig.subplots_adjust(left=0.12, right=0.85, top=0.96, bottom=0.09, hspace=0.12)
    return fig


def plot_efforts3(result, dpi: float = DPI):
    """Applied efforts of every joint with its limits (dashed)."""
    d, sc = result.data, result.scenario
    t = d["t"]
    names = (("torque_az", "azimuth torque [N m]", 0), ("torque_el", "elevation torque [N m]", 1),
             ("force", "length force [N]", 2))
    with style():
        fig = new_figure((7.5, 6.0), dpi=dpi)
        axes = fig.subplots(3, 1, sharex=True)
        for ax, (col, label, j) in zip(axes, names):
            lim = 0.0
            for i, boom in enumerate(sc.robot.booms):
                ax.plot(*envelope(t, d[f"{col}{i}"]), color=boom_color(i), lw=0.7,
                        label=f"boom {i}")
                lim = max(lim, boom.effort[j])
                ax.axhline(boom.effort[j], color=boom_color(i), ls="--", lw=0.6)
                ax.axhline(-boom.effort[j], color=boom_color(i), ls="--", lw=0.6)
            ax.set_ylim(-1.25 * lim, 1.25 * lim)
            ax.set_ylabel(label)
        axes[0].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), handlelength=1.6,
                       borderaxespad=0.0)
        axes[2].set_xlabel("time [s] (dashed: effort limits)")
        fig.subplots_adjust(left=0.1, right=0.85, top=0.96, bottom=0.09, hspace=0.12)
    return fig
