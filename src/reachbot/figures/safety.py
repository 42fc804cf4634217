"""Safety over a whole run, in either dimension and from either plant (``safety.png``).

:func:`plot_safety` draws, against time and one line per boom,

1. the boom's factor of safety (``fos{i}``, :func:`reachbot.model.structure.boom_fos`: the least
   of Euler buckling, axial yield and combined axial plus bending) on a log scale, with a line at
   1 (below it the structure model says the boom fails) and one at the design factor
   ``controller.fos`` (what the ``qp`` distribution keeps);
2. its axial tension (``tension{i}``, N; negative is compression);
3. its grip margin (``grip_margin{i}``, N: the spare tangential capacity of its embedded-cone
   grip, :func:`reachbot.model.gripper.grip_margin` or ``grip_margin3``; below 0 the grip
   slips), while anchored;

with the end-effector stages shaded. Each boom's lines carry the gid of their log column
(``fos0``, ``tension0``, ``grip_margin0``, ...), the bounds the gids ``limit`` (1, and a margin
of 0), ``design`` and ``zero``. The columns are the same in the planar and the 3D log
(:mod:`reachbot.simulation.layout`, :mod:`reachbot.simulation.layout3d`), so one function
serves both.
"""

from __future__ import annotations

import numpy as np

from reachbot.figures._style import (
    DPI, boom_color, envelope, new_figure, shade_stages, style, time_mask,
)

#: Colour of the line at a factor of safety of 1 and at a grip margin of 0 (the failure bounds).
LIMIT_COLOR = "#c0392b"
#: Colour of the line at the design factor of safety.
DESIGN_COLOR = "#333333"


def _finite(values: np.ndarray) -> np.ndarray:
    """``values`` as float with NaN for non-finite entries (an unloaded boom's infinite factor
    of safety is not drawn)."""
    v = np.asarray(values, float)
    return np.where(np.isfinite(v), v, np.nan)


def fos_limits(fos: np.ndarray, design: float) -> tuple[float, float]:
    """Bounds of the log-scale factor-of-safety axis: the least logged factor (or 1) over 1.5,
    at most 0.5, and at least 4 times the design factor, at most 1000 or the largest logged
    factor times 1.5 if that is smaller.

    Parameters
    ----------
    fos : numpy.ndarray
        Logged factors of safety, NaN where a boom is unloaded.
    design : float
        ``controller.fos``.

    Returns
    -------
    tuple of float
    """
    finite = fos[np.isfinite(fos)]
    least = float(finite.min()) if finite.size else 1.0
    most = float(finite.max()) if finite.size else 1.0
    bottom = min(0.5, least / 1.5)
    top = max(4.0 * design, min(1000.0, 1.5 * most))
    return bottom, top


def plot_safety(result, window=None, dpi: float = DPI):
    """Each boom's factor of safety, tension and grip margin over the whole run (see the module
    docstring).

    Parameters
    ----------
    result : reachbot.api.SimulationResult
        A run of either dimension, from our plant or MuJoCo.
    window : float, tuple of float or None
        The first ``window`` seconds, a ``(t0, t1)`` pair, or ``None`` (default) for the whole
        run (:func:`reachbot.figures._style.time_mask`).
    dpi : float
        Resolution of the figure.

    Returns
    -------
    matplotlib.figure.Figure
    """
    sc = result.scenario
    sf = result.metrics["safety"]
    mask = time_mask(result.data["t"], window)
    d = {name: result.data[name][mask] for name in
         ("t", "stage", *(f"{c}{i}" for c in ("fos", "tension", "grip_margin", "attached")
                          for i in range(sc.n_booms)))}
    t = d["t"]
    n_booms = sc.n_booms
    design = float(sc.controller.fos)
    fos = np.array([_finite(d[f"fos{i}"]) for i in range(n_booms)])
    with style():
        fig = new_figure((7.5, 7.0), dpi=dpi)
        axes = fig.subplots(3, 1, sharex=True)
        for ax in axes:
            shade_stages(ax, t, d["stage"])
        for i in range(n_booms):
            color = boom_color(i)
            axes[0].plot(*envelope(t, fos[i]), color=color, lw=0.8, label=f"boom {i}",
                         gid=f"fos{i}")
            axes[1].plot(*envelope(t, d[f"tension{i}"]), color=color, lw=0.8,
                         gid=f"tension{i}")
            margin = np.where(d[f"attached{i}"] > 0.5, _finite(d[f"grip_margin{i}"]), np.nan)
            axes[2].plot(*envelope(t, margin), color=color, lw=0.8, gid=f"grip_margin{i}")
        ax = axes[0]
        ax.set_yscale("log")
        ax.set_ylim(*fos_limits(fos, design))
        ax.axhline(1.0, color=LIMIT_COLOR, lw=1.0, label="1: the boom fails", gid="limit")
        ax.axhline(design, color=DESIGN_COLOR, lw=0.8, ls=(0, (4, 3)),
                   label=f"controller.fos = {design:g}", gid="design")
        ax.set_ylabel("factor of safety\n(log scale)")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), handlelength=1.6,
                  borderaxespad=0.0)
        axes[1].axhline(0.0, color=DESIGN_COLOR, lw=0.6, gid="zero")
        axes[1].set_ylabel("tension (N)\n(< 0: compression)")
        axes[2].axhline(0.0, color=LIMIT_COLOR, lw=1.0, gid="limit")
        axes[2].set_ylabel("grip margin (N)\n(< 0: slips)")
        axes[2].set_xlabel("time (s) (shaded: end-effector stages)")
        if len(t) > 1:
            axes[2].set_xlim(float(t[0]), float(t[-1]))
        if sf["least_fos"] is None:
            verdict = "no boom loaded"
        else:
            verdict = f"least factor of safety {sf['least_fos']:.2f} (boom {sf['least_fos_boom']})"
        if sf["first_slip_time"] is not None:
            verdict += f", grip of boom {sf['first_slip_boom']} slipped"
        axes[0].set_title(f"{sc.name}: {verdict}")
        fig.subplots_adjust(left=0.13, right=0.78, top=0.95, bottom=0.08, hspace=0.12)
    return fig


__all__ = ["fos_limits", "plot_safety"]
