"""Factor-of-safety maps of a stationary stance (the paper's Figure pretension).

For a stance held still, a grid of disturbance forces ``(F_x, F_y)`` on the body centre of mass
is added to gravity (``-y``); the anchored booms must supply the opposite wrench
``w = -(F_d + F_g)`` with no moment. The wrench is distributed

- without pretension (value 0) by the paper's minimum-norm ``H^dagger``
  (:func:`reachbot.model.grasp.min_norm_distribution`), and
- with pretension ``T > 0`` by :func:`reachbot.control.distribution.pretension_distribution`
  with floor ``T``: every anchored boom pulls with at least ``T`` newtons. The paper's Figure
  pretension used a uniform 100 N in all four booms under lunar gravity.

Each boom's axial tension ``u . x`` and lateral tip load ``u_perp . x`` at its current length give
its factor of safety (:func:`reachbot.model.structure.boom_fos`: Euler buckling, axial yield,
axial plus bending); the map shows the least over the booms. Failure is expected where it is
below 1; the *failure fraction* is the area fraction of the disturbance square where it is
(trapezoidal weights on the grid nodes).

The map is structural: it asks what the booms can carry and ignores the actuator limits (the
paper's 5 N prismatic and 2.5 N m revolute actuators could not produce these loads) and the grip
cones. The grips' embedded-cone margins are computed alongside (:attr:`FosResult.grip`) and
reported as the fraction of the square where some grip would slip, without entering the FoS.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from reachbot._jit import jit
from reachbot.control.distribution import OPTIMAL, PINV, PRETENSION, pretension_distribution
from reachbot.model.grasp import min_norm_distribution
from reachbot.model.gripper import Gripper, anchor_normals, grip_margin
from reachbot.model.kinematics import boom_axis
from reachbot.model.structure import MODE_NAMES, BoomSection, boom_fos
from reachbot.scenario import limits as LIM

#: Named gravity fields, m/s^2.
GRAVITY = {"lunar": 1.62, "moon": 1.62, "mars": 3.71, "earth": 9.81, "none": 0.0, "zero": 0.0}
#: Default half-width of the disturbance square, N.
DEFAULT_FORCE_RANGE = 100.0
#: FoS colour bands (the paper: orange and red below 1).
LEVELS = (0.0, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0, 1e300)
COLORS = ("#c0392b", "#f39c12", "#f7dc6f", "#d4e6a5", "#a9d18e", "#74b9a0", "#4a98b5",
          "#2e6e9e", "#1f4e79")


def gravity_value(gravity) -> float:
    """Gravity in m/s^2 from a name (``lunar``, ``mars``, ``earth``, ``none``) or a number."""
    if isinstance(gravity, str):
        key = gravity.strip().lower()
        if key in GRAVITY:
            return GRAVITY[key]
        try:
            value = float(key)
        except ValueError:
            raise ValueError(f"unknown gravity {gravity!r}: give lunar, mars, earth, none or a "
                             "number in m/s^2") from None
    else:
        value = float(gravity)
    if not (math.isfinite(value) and value >= 0.0):
        raise ValueError(f"gravity must be a finite number >= 0 m/s^2, got {gravity!r}")
    if value > LIM.GRAVITY_MAX:
        raise ValueError(f"gravity must be at most {LIM.GRAVITY_MAX:g} m/s^2, got {gravity!r}")
    return value


def check_grid(grid, panels: int = 1, field: str = "grid") -> int:
    """``grid`` as an int in ``[FOS_GRID_MIN, FOS_GRID_MAX]`` whose ``panels x grid^2`` cells stay
    within :data:`reachbot.scenario.limits.FOS_MAX_CELLS`.

    Raises
    ------
    reachbot.errors.LimitError
        Naming ``field`` (``"grid"``, or ``"--grid"`` on the command line).
    """
    from reachbot.errors import LimitError

    try:
        whole = not isinstance(grid, bool) and int(grid) == grid
    except (OverflowError, ValueError, TypeError):
        whole = False
    if not whole or grid < LIM.FOS_GRID_MIN:
        raise LimitError(field, f"must be an integer >= {LIM.FOS_GRID_MIN}, got {grid!r}")
    grid = int(grid)
    if grid > LIM.FOS_GRID_MAX:
        raise LimitError(field, f"{grid:,} nodes per axis, more than the limit of "
                         f"{LIM.FOS_GRID_MAX:,}")
    LIM.check_count(field, panels * grid * grid, LIM.FOS_MAX_CELLS,
                    f"map cells ({panels} panels x {grid:,}^2 nodes)")
    return grid


@jit
def fos_grid(fx, fy, gx, gy, r, u, b, normals, mask, method, t_min, area, ei, s_min, sigma_y,
             k_factor, knockdown, mu, f_adh, fos, mode, boom, grip, status):
    """Factor of safety over a grid of disturbance forces (compiled).

    Parameters
    ----------
    fx, fy : numpy.ndarray, shapes (nx,) and (ny,)
        Disturbance force components on the body, N.
    gx, gy : float
        Gravity force on the body, N (``(0, -m g)``).
    r, u : numpy.ndarray, shape (n_booms, 2)
        Grip points relative to the centre of mass (m) and unit boom axes.
    b : numpy.ndarray, shape (n_booms,)
        Boom lengths, m.
    normals : numpy.ndarray, shape (n_booms, 2)
        Wall normals at the grips.
    mask : numpy.ndarray of bool, shape (n_booms,)
        Anchored booms.
    method : int
        :data:`reachbot.control.distribution.PINV` (the paper's ``H^dagger``) or
        :data:`reachbot.control.distribution.PRETENSION`.
    t_min : float
        Pretension floor, N (``PRETENSION`` only).
    area, ei, s_min, sigma_y, k_factor, knockdown : float
        :meth:`reachbot.model.structure.BoomSection.fos_args`.
    mu, f_adh : float
        Grip cone.
    fos, grip : numpy.ndarray, shape (ny, nx)
        Receive the robot's factor of safety and the least grip margin (N).
    mode, boom, status : numpy.ndarray of int8, shape (ny, nx)
        Receive the governing failure mode, the governing boom and the distribution status.
    """
    x = np.zeros((r.shape[0], 2))
    for j in range(fy.shape[0]):
        for i in range(fx.shape[0]):
            wx = -(fx[i] + gx)
            wy = -(fy[j] + gy)
            st = OPTIMAL
            if method == PRETENSION:
                st = pretension_distribution(r, u, mask, wx, wy, 0.0, t_min, x)
            else:
                min_norm_distribution(r, mask, wx, wy, 0.0, x)
            least = math.inf
            md = 0
            which = -1
            gm = math.inf
            for k in range(r.shape[0]):
                if mask[k]:
                    ten = u[k, 0] * x[k, 0] + u[k, 1] * x[k, 1]
                    lat = -u[k, 1] * x[k, 0] + u[k, 0] * x[k, 1]
                    f, m = boom_fos(b[k], ten, lat, area, ei, s_min, sigma_y, k_factor,
                                    knockdown)
                    if f < least:
                        least = f
                        md = m
                        which = k
                    g = grip_margin(normals[k, 0], normals[k, 1], x[k, 0], x[k, 1], mu, f_adh)
                    if g < gm:
                        gm = g
            fos[j, i] = least
            mode[j, i] = md
            boom[j, i] = which
            grip[j, i] = gm
            status[j, i] = st


def _trapezoid_weights(n: int) -> np.ndarray:
    w = np.ones(n)
    w[0] = w[-1] = 0.5
    return w / w.sum()


@dataclass
class FosResult:
    """A set of factor-of-safety maps over the same disturbance square.

    Attributes
    ----------
    scenario : str
        Scenario name.
    pose : numpy.ndarray, shape (3,)
        Body pose of the stance, m and rad.
    grips : numpy.ndarray, shape (n_booms, 2)
        Held grip points, m.
    anchored : numpy.ndarray of bool, shape (n_booms,)
    lengths : numpy.ndarray, shape (n_booms,)
        Boom lengths, m.
    normals : numpy.ndarray, shape (n_booms, 2)
        Wall normals at the grips.
    fx, fy : numpy.ndarray
        Disturbance grid, N.
    pretension : tuple of float
        Pretension floor of each panel, N.
    methods : tuple of str
        Distribution of each panel, ``"pinv"`` or ``"pretension"``.
    fos : numpy.ndarray, shape (n_panels, ny, nx)
        Robot factor of safety (``inf`` where no boom is loaded).
    mode, boom, status : numpy.ndarray of int8, shape (n_panels, ny, nx)
        Governing failure mode (:data:`reachbot.model.structure.MODE_NAMES`), governing boom and
        distribution status.
    grip : numpy.ndarray, shape (n_panels, ny, nx)
        Least grip margin, N (negative: a grip would slip).
    gravity : float
        m/s^2. ``gravity_force`` (N) is the weight that the booms carry.
    mass : float
        Mass whose weight the booms carry, kg.
    section : BoomSection
    gripper : Gripper
    elapsed : float
        Wall time of the map computation (all panels, compilation excluded), s.
    """

    scenario: str
    pose: np.ndarray
    grips: np.ndarray
    anchored: np.ndarray
    lengths: np.ndarray
    normals: np.ndarray
    fx: np.ndarray
    fy: np.ndarray
    pretension: tuple
    methods: tuple
    fos: np.ndarray
    mode: np.ndarray
    boom: np.ndarray
    status: np.ndarray
    grip: np.ndarray
    gravity: float
    mass: float
    section: BoomSection = field(default_factory=BoomSection)
    gripper: Gripper = field(default_factory=Gripper)
    elapsed: float = 0.0

    @property
    def gravity_force(self) -> float:
        """Weight carried by the booms, N."""
        return self.mass * self.gravity

    @property
    def force_range(self) -> float:
        """Half-width of the disturbance square, N."""
        return float(self.fx[-1])

    def _weights(self) -> np.ndarray:
        return np.outer(_trapezoid_weights(len(self.fy)), _trapezoid_weights(len(self.fx)))

    @property
    def failure_fraction(self) -> np.ndarray:
        """Area fraction of the square where the FoS is below 1, per panel."""
        w = self._weights()
        return np.array([(w * (f < 1.0)).sum() for f in self.fos])

    @property
    def slip_fraction(self) -> np.ndarray:
        """Area fraction of the square where some grip's margin is negative, per panel."""
        w = self._weights()
        return np.array([(w * (g < 0.0)).sum() for g in self.grip])

    def label(self, k: int, tex: bool = True) -> str:
        """Panel title: ``"without pretension (H^dagger)"`` or ``"pretension 100 N"``."""
        if self.methods[k] == "pinv":
            return "without pretension (H$^\\dagger$)" if tex else "without pretension (H-dagger)"
        return f"pretension {self.pretension[k]:g} N"

    def fos_at(self, fx: float, fy: float) -> np.ndarray:
        """FoS of every panel at the grid node nearest to ``(fx, fy)``."""
        i = int(np.argmin(np.abs(self.fx - fx)))
        j = int(np.argmin(np.abs(self.fy - fy)))
        return self.fos[:, j, i].copy()

    def summary(self) -> dict:
        """Plain-data summary of the maps (JSON-ready; infinities as ``None``)."""

        def num(v):
            v = float(v)
            return v if math.isfinite(v) else None

        w = self._weights()
        panels = []
        for k, t in enumerate(self.pretension):
            f = self.fos[k]
            modes = {MODE_NAMES[m]: float((w * (self.mode[k] == m)).sum())
                     for m in range(len(MODE_NAMES)) if (self.mode[k] == m).any()}
            panels.append({
                "pretension": float(t),
                "distribution": self.methods[k],
                "failure_fraction": float(self.failure_fraction[k]),
                "min_fos": num(f.min()),
                "max_fos": num(f[np.isfinite(f)].max()) if np.isfinite(f).any() else None,
                "fos_without_disturbance": num(self.fos_at(0.0, 0.0)[k]),
                "governing_mode_fraction": modes,
                "grip_slip_fraction": float(self.slip_fraction[k]),
                "infeasible_fraction": float((w * (self.status[k] != OPTIMAL)).sum()),
            })
        return {
            "scenario": self.scenario,
            "pose": [float(v) for v in self.pose],
            "grips": self.grips.tolist(),
            "anchored": [bool(v) for v in self.anchored],
            "boom_lengths": [float(v) for v in self.lengths],
            "gravity": self.gravity,
            "gravity_mass": self.mass,
            "gravity_force": self.gravity_force,
            "force_range": self.force_range,
            "grid": [len(self.fx), len(self.fy)],
            "section": {k: (float(v) if not isinstance(v, str) else v)
                        for k, v in self.section.summary().items()},
            "gripper": {"mu": self.gripper.mu, "adhesion": self.gripper.adhesion},
            "elapsed_s": self.elapsed,
            "panels": panels,
        }

    def plot(self, figsize=None):
        """The paper's contour panels, one per pretension value, FoS = 1 outlined.

        Returns
        -------
        matplotlib.figure.Figure
        """
        from matplotlib.colors import BoundaryNorm, ListedColormap

        from reachbot.figures._style import new_figure, style

        n = len(self.pretension)
        figsize = figsize or (3.3 * n + 1.0, 3.7)
        with style():
            fig = new_figure(figsize)
            left, right, bottom, top, gap = 0.65, 0.95, 0.5, 0.75, 0.45
            w_in, h_in = figsize
            cmap = ListedColormap(COLORS)
            norm = BoundaryNorm(LEVELS, cmap.N)
            aw = (w_in - left - right - (n - 1) * gap) / n
            ah = h_in - bottom - top
            side = min(aw, ah)
            mappable = None
            for k in range(n):
                ax = fig.add_axes([(left + k * (aw + gap)) / w_in, bottom / h_in, side / w_in,
                                   side / h_in])
                z = np.minimum(self.fos[k], 1e299)
                mappable = ax.contourf(self.fx, self.fy, z, levels=LEVELS, cmap=cmap, norm=norm)
                if (z < 1.0).any() and (z > 1.0).any():
                    ax.contour(self.fx, self.fy, z, levels=[1.0], colors="k", linewidths=1.4)
                if self.gravity_force > 0 and abs(self.gravity_force) <= self.force_range:
                    ax.plot([0.0], [self.gravity_force], marker="+", color="k", ms=7, mew=1.0)
                ax.set_aspect("equal")
                ax.set_xlabel("disturbance $F_x$ (N)")
                if k == 0:
                    ax.set_ylabel("disturbance $F_y$ (N)")
                ax.grid(False)
                ax.set_title(f"{self.label(k)}\nFoS < 1 on {100 * self.failure_fraction[k]:.1f}%"
                             f" of the square", fontsize=9)
            cax = fig.add_axes([(w_in - right + 0.12) / w_in, bottom / h_in, 0.12 / w_in,
                                side / h_in])
            cb = fig.colorbar(mappable, cax=cax, ticks=LEVELS[1:-1])
            cb.set_label("factor of safety (least over booms)")
            g = f"{self.gravity:g} m/s$^2$ ({self.gravity_force:.1f} N, -y)"
            fig.suptitle(f"{self.scenario}: stationary stance at ({self.pose[0]:g}, "
                         f"{self.pose[1]:g}, {self.pose[2]:g}), gravity {g}; + cancels gravity",
                         fontsize=8.5, y=1.0 - 0.12 / h_in, va="top")
        return fig

    def save(self, folder) -> Path:
        """Write ``fos_map.png``, ``fos_map.npz`` (the arrays) and ``fos_summary.json``.

        The folder is built under a temporary name and moved into place; an existing one is
        replaced only if it is a reachbot fos folder (or empty).

        Returns
        -------
        pathlib.Path
            The folder.

        Raises
        ------
        reachbot.errors.OutputError
            A bad place (see :func:`reachbot.outputs.check_folder`) or a failed write.
        """
        from reachbot.figures._style import save_figure
        from reachbot.outputs import json_text, replace_folder

        with replace_folder(folder, "fos", field="folder") as tmp:
            save_figure(self.plot(), tmp / "fos_map.png")
            np.savez_compressed(tmp / "fos_map.npz", fx=self.fx, fy=self.fy, fos=self.fos,
                                mode=self.mode, boom=self.boom, grip=self.grip,
                                status=self.status, pretension=np.asarray(self.pretension, float))
            (tmp / "fos_summary.json").write_text(json_text(self.summary(), indent=2) + "\n",
                                                  encoding="utf-8")
        return Path(folder)


def _fmt(v) -> str:
    return "inf" if v is None else f"{v:.3g}"


def _method_names(methods, values) -> tuple:
    if methods is None:
        return tuple("pinv" if v == 0 else "pretension" for v in values)
    if isinstance(methods, str):
        methods = [m for m in methods.replace(" ", "").split(",") if m]
    names = tuple(str(m) for m in methods)
    if len(names) != len(values):
        raise ValueError(f"give one distribution per pretension value ({len(values)}), got "
                         f"{len(names)}")
    for m in names:
        if m not in ("pinv", "pretension"):
            raise ValueError(f"distribution must be 'pinv' or 'pretension', got {m!r}")
    return names


def _pretension_values(pretension) -> tuple:
    if isinstance(pretension, str):
        parts = [p for p in pretension.replace(" ", "").split(",") if p]
        try:
            values = tuple(float(p) for p in parts)
        except ValueError:
            raise ValueError(f"pretension must be comma-separated numbers in N, got "
                             f"{pretension!r}") from None
    elif np.ndim(pretension) == 0:
        values = (float(pretension),)
    else:
        values = tuple(float(v) for v in pretension)
    if not values:
        raise ValueError("give at least one pretension value")
    if len(values) > LIM.FOS_MAX_PANELS:
        raise ValueError(f"{len(values)} pretension values (one panel each), more than the limit "
                         f"of {LIM.FOS_MAX_PANELS}")
    for v in values:
        if not (math.isfinite(v) and v >= 0.0):
            raise ValueError(f"pretension values must be finite and >= 0 N, got {v!r}")
    return values


def fos_map(scenario=None, pretension: Sequence[float] | float | str = (0.0, 100.0),
            gravity: str | float = "lunar", force_range: float = DEFAULT_FORCE_RANGE,
            grid: int = 201, pose=None, *, methods: Sequence[str] | str | None = None,
            anchored=None, section: BoomSection | None = None,
            gripper: Gripper | None = None, mass: str = "total") -> FosResult:
    """Factor-of-safety maps of a stationary stance over a square of disturbance forces.

    Parameters
    ----------
    scenario : Scenario, str, pathlib.Path or None
        A scenario or what :func:`reachbot.load_scenario` takes (default: the hallway). The
        stance is the start grasp: boom i holds ``world.anchors[start.grasp[i]]``.
    pretension : sequence of float, float or str
        One panel per value, N: by default 0 is the paper's ``H^dagger`` without pretension and
        ``T > 0`` the pretension distribution with floor ``T``. A string ``"0,100"`` is
        accepted. The paper's Figure pretension is ``(0, 100)`` under lunar gravity.
    gravity : str or float
        ``"lunar"`` (1.62 m/s^2), ``"mars"``, ``"earth"``, ``"none"`` or a number in m/s^2; it
        acts along -y.
    force_range : float
        Half-width ``F`` of the square ``[-F, F]^2`` of disturbance forces, N.
    grid : int
        Nodes per axis (>= 3; odd puts a node on zero disturbance).
    pose : sequence of 3 float, optional
        Body pose ``(x, y, phi)``; default ``start.body``.
    methods : sequence of str or str, optional
        Distribution per panel, ``"pinv"`` or ``"pretension"`` (a comma-separated string is
        accepted), overriding the default above; e.g. ``pretension=(0, 0, 100),
        methods=("pinv", "pretension", "pretension")`` separates the effect of loading the
        booms axially from that of the pretension itself.
    anchored : sequence of bool, optional
        Which booms hold their grip (default all); e.g. three booms after a grasp failure.
    section : BoomSection, optional
        Boom section (default the steel tape measure).
    gripper : Gripper, optional
        Grip cone for the slip margins (default :class:`reachbot.model.gripper.Gripper`).
    mass : {"total", "body"}
        Weight carried by the booms: the robot's total mass (body and end-effectors, the
        default) or the body alone (the anchored end-effectors' weight goes straight into the
        wall; the booms are massless).

    Returns
    -------
    FosResult
    """
    from reachbot.scenario.loader import load_scenario
    from reachbot.scenario.schema import Scenario

    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    values = _pretension_values(pretension)
    names = _method_names(methods, values)
    g = gravity_value(gravity)
    force_range = float(force_range)
    if not (math.isfinite(force_range) and force_range > 0.0):
        raise ValueError(f"force range must be a positive number of N, got {force_range!r}")
    if force_range > LIM.FOS_FORCE_MAX:
        raise ValueError(f"force range must be at most {LIM.FOS_FORCE_MAX:g} N, got "
                         f"{force_range!r}")
    grid = check_grid(grid, len(values))   # bounded before any map is allocated
    if mass not in ("total", "body"):
        raise ValueError(f"mass must be 'total' or 'body', got {mass!r}")
    section = section or BoomSection()
    gripper = gripper or Gripper()
    p = np.array(sc.start.body if pose is None else pose, dtype=float)
    if p.shape != (3,) or not np.isfinite(p).all():
        raise ValueError(f"pose must be three finite numbers (x, y, phi), got {pose!r}")
    if np.abs(p).max() > LIM.COORD_MAX:
        raise ValueError(f"pose must be within +-{LIM.COORD_MAX:g} (m, m, rad), got {pose!r}")
    corners = sc.robot.shoulders()
    anchors = np.asarray(sc.world.anchors, float)
    grips = anchors[list(sc.start.grasp)]
    n = len(corners)
    mask = np.ones(n, dtype=np.bool_) if anchored is None else np.asarray(anchored, np.bool_)
    if mask.shape != (n,):
        raise ValueError(f"anchored must give one flag per boom ({n})")
    if not mask.any():
        raise ValueError("at least one boom must be anchored")
    r = grips - p[:2]
    u = np.empty((n, 2))
    b = np.empty(n)
    for i in range(n):
        b[i], u[i, 0], u[i, 1] = boom_axis(p[0], p[1], p[2], corners[i, 0], corners[i, 1],
                                           grips[i, 0], grips[i, 1])
    normals = anchor_normals(np.asarray(sc.world.walls, float), grips, p[:2])
    m_total = sc.robot.body_mass + (n * sc.robot.end_effector_mass if mass == "total" else 0.0)
    fx = np.linspace(-force_range, force_range, grid)
    fy = fx.copy()
    shape = (len(values), grid, grid)
    fos = np.empty(shape)
    grip_m = np.empty(shape)
    mode = np.empty(shape, np.int8)
    boom = np.empty(shape, np.int8)
    status = np.empty(shape, np.int8)
    args = section.fos_args()
    # compile (or load from the cache) outside the timed part
    one = np.zeros((1, 1))
    small = np.zeros((1, 1), np.int8)
    fos_grid(fx[:1], fy[:1], 0.0, 0.0, r, u, b, normals, mask, PRETENSION, 1.0, *args,
             gripper.mu, gripper.adhesion, one, small, small.copy(), one.copy(), small.copy())
    t0 = time.perf_counter()
    for k, t in enumerate(values):
        method = PINV if names[k] == "pinv" else PRETENSION
        fos_grid(fx, fy, 0.0, -m_total * g, r, u, b, normals, mask, method, t, *args, gripper.mu,
                 gripper.adhesion, fos[k], mode[k], boom[k], grip_m[k], status[k])
    elapsed = time.perf_counter() - t0
    return FosResult(scenario=sc.name, pose=p, grips=grips, anchored=mask, lengths=b,
                     normals=normals, fx=fx, fy=fy, pretension=values, methods=names, fos=fos,
                     mode=mode,
                     boom=boom, status=status, grip=grip_m, gravity=g, mass=m_total,
                     section=section, gripper=gripper, elapsed=elapsed)


# --- command line -----------------------------------------------------------------------------------
def register(app) -> None:
    """Add the ``fos`` command to a typer application.

    ``reachbot fos [SCENARIO] [--pretension 0,100] [--gravity lunar] [--force-range F]
    [--grid N] [--pose X,Y,PHI] [--out DIR] [--quiet]`` writes ``fos_map.png``,
    ``fos_map.npz`` and ``fos_summary.json`` into ``DIR`` (default ``runs/<scenario>/fos``,
    the scenario name as a slug) and prints one line per panel. Bad input or a bad output place
    (checked before computing; see :mod:`reachbot.outputs`): one line on stderr, exit status 2,
    nothing written.
    """
    import typer
    from rich.console import Console

    from reachbot.console import fail, literal
    from reachbot.errors import OutputError, ScenarioError

    out = Console(highlight=False)

    @app.command("fos")
    def fos_command(
        scenario: Optional[str] = typer.Argument(None, help="Scenario TOML file or built-in "
                                                 "name (default: the paper's hallway)."),
        pretension: str = typer.Option("0,100", "--pretension", help="Comma-separated boom "
                                       "pretensions, N, one panel each (0: the paper's "
                                       "H-dagger without pretension)."),
        gravity: str = typer.Option("lunar", "--gravity", help="lunar, mars, earth, none or "
                                    "m/s^2 (acts along -y)."),
        force_range: str = typer.Option(str(DEFAULT_FORCE_RANGE), "--force-range",
                                        help="Half-width of the disturbance square, N."),
        grid: str = typer.Option("201", "--grid", help="Grid nodes per axis (>= 3)."),
        distribution: Optional[str] = typer.Option(None, "--distribution", help="Comma-"
                                                   "separated pinv or pretension per panel "
                                                   "(default: pinv for 0, else pretension)."),
        pose: Optional[str] = typer.Option(None, "--pose", help="Body pose x,y,phi (m, m, rad);"
                                           " default: the scenario's start."),
        out_dir: Optional[Path] = typer.Option(None, "--out", "-o", help="Output folder "
                                               "(default: runs/<scenario>/fos)."),
        quiet: bool = typer.Option(False, "--quiet", "-q", help="No summary."),
    ):
        """Factor-of-safety maps of a stationary stance under disturbance forces."""
        from reachbot.scenario.loader import load_scenario

        try:
            values = _pretension_values(pretension)
        except ValueError as exc:
            fail(f"--pretension: {exc}")
        try:
            names = _method_names(distribution, values)
        except ValueError as exc:
            fail(f"--distribution: {exc}")
        try:
            g = gravity_value(gravity)
        except ValueError as exc:
            fail(f"--gravity: {exc}")
        try:
            f_range = float(force_range)
            if not (math.isfinite(f_range) and 0.0 < f_range <= LIM.FOS_FORCE_MAX):
                raise ValueError
        except ValueError:
            fail(f"--force-range: must be a positive number of N up to {LIM.FOS_FORCE_MAX:g}, "
                 f"got {force_range!r}")
        try:
            n_grid = int(grid)
            if n_grid < 3:
                raise ValueError
        except ValueError:
            fail(f"--grid: must be an integer >= 3, got {grid!r}")
        try:
            check_grid(n_grid, len(values), "--grid")
        except ValueError as exc:
            fail(str(exc))
        p = None
        if pose is not None:
            try:
                p = [float(v) for v in pose.split(",")]
                if len(p) != 3 or not all(math.isfinite(v) for v in p):
                    raise ValueError
            except ValueError:
                fail(f"--pose: must be three numbers x,y,phi, got {pose!r}")
        try:
            sc = load_scenario(scenario)
        except ScenarioError as exc:
            fail(f"scenario {exc}")
        from reachbot.outputs import check_folder, slug

        folder = out_dir if out_dir is not None else Path("runs") / slug(sc.name) / "fos"
        try:  # before computing
            check_folder(folder, "fos", field="--out")
        except OutputError as exc:
            fail(str(exc))
        try:
            res = fos_map(sc, pretension=values, gravity=g, force_range=f_range, grid=n_grid,
                          pose=p, methods=names)
        except ValueError as exc:
            fail(str(exc))
        try:
            res.save(folder)
        except OutputError as exc:
            fail(f"--out: {exc.path!r} {exc.reason}")
        if not quiet:
            panels = res.summary()["panels"]
            for k, s in enumerate(panels):
                out.print(f"{res.label(k, tex=False)}: FoS < 1 on {100 * s['failure_fraction']:.1f}% of the "
                          f"square, least FoS {_fmt(s['min_fos'])}, FoS without disturbance "
                          f"{_fmt(s['fos_without_disturbance'])}, grips slip on "
                          f"{100 * s['grip_slip_fraction']:.1f}%")
            out.print(f"{len(res.fx)} x {len(res.fy)} grid, +-{res.force_range:g} N, gravity "
                      f"{res.gravity:g} m/s^2 ({res.gravity_force:.1f} N); maps computed in "
                      f"{1e3 * res.elapsed:.0f} ms; wrote {literal(folder)}")
