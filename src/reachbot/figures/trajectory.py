"""The timed paths of :mod:`reachbot.trajectory` (``trajectory.png``), in either dimension.

:func:`plot_trajectory_plan` draws against time, over the whole traversal:

1. the speed along the path: the body's speed (m/s) in body pieces, the moving tip's in moves,
   with their bounds dashed;
2. when a check is given (:func:`reachbot.trajectory.check.check_plan`), the use of the robot's
   limits at every checked sample (the largest of every joint effort over its limit, the
   required boom factor of safety over the boom's, and every grip's use of its cone; 1 is a
   limit reached), with the line ``1 - margin`` the optimiser keeps.

End-effector moves are shaded.
"""

from __future__ import annotations

import numpy as np

from reachbot.figures._style import DPI, new_figure, style

SPEED_COLOR = "#1f4e9c"
USE_COLOR = "#c0392b"
MOVE_FILL = "#ececec"


def plot_trajectory_plan(plan, check=None, ax=None):
    """Speed (and, with ``check``, the use of the limits) over the traversal (module notes);
    returns the figure."""
    three = plan.scenario.dimension == 3
    with style():
        rows = 2 if check is not None else 1
        fig = new_figure((8.0, 2.4 * rows + 0.6), DPI, layout="constrained")
        axes = fig.subplots(rows, 1, sharex=True, squeeze=False)[:, 0]
        top = axes[0]
        t0 = 0.0
        for i, t, _, q, qd, _ in plan.samples(per_grid=2):
            p = plan.pieces[int(i[0])]
            pos = qd[:, :3] if (three or p.kind != "body") else qd[:, :2]
            v = np.linalg.norm(pos, axis=1)
            if p.kind != "body":
                for a in axes:
                    a.axvspan(t[0], t[-1], color=MOVE_FILL, lw=0, zorder=0)
            top.plot(t, v, color=SPEED_COLOR, lw=1.2)
            t0 = t[-1]
        top.axhline(plan.bounds.body, color=SPEED_COLOR, lw=0.8, ls="--", label="body speed bound")
        top.axhline(plan.bounds.tip, color="#555555", lw=0.8, ls=":", label="tip speed bound")
        top.set_ylabel("speed along the path [m/s]")
        top.set_title(f"{plan.scenario.name}: optimised timing, {plan.duration:.0f} s "
                      f"(moves shaded)")
        top.legend(loc="upper right", fontsize="small")
        if check is not None:
            ax2 = axes[1]
            ax2.plot(check.t, check.use, color=USE_COLOR, lw=1.0,
                     label="use of the limits (efforts, boom FoS, grips)")
            ax2.axhline(1.0 - plan.margin, color="#333333", lw=0.8, ls="--",
                        label=f"kept: 1 - margin = {1.0 - plan.margin:.2f}")
            ax2.axhline(1.0, color=USE_COLOR, lw=0.8, ls=":", label="a limit reached")
            ax2.set_ylim(0.0, 1.1)
            ax2.set_ylabel("use [-]")
            ax2.legend(loc="lower right", fontsize="small")
        axes[-1].set_xlabel("time [s]")
        axes[-1].set_xlim(0.0, max(t0, 1e-9))
    return fig
