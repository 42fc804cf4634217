"""``reachbot.task(...)``: task-driven manipulation on a scenario's world (Morton et al., "Task-
driven manipulation with reconfigurable parallel robots", IROS 2024, on the package's robot and
world), in either dimension.

1. The stance choice (:mod:`reachbot.task.search`): of the assignments of the booms to the
   anchors that hold the body at the pose (the scenario's start pose, or ``body`` with the start
   attitude), the one of largest least task wrench at the task point over the task directions
   (:mod:`reachbot.task.capacity`), exact (a complete search, gap 0).
2. Two baselines: the scenario's start stance and the stance nearest the point (the holding
   stance of least summed anchor distance to it, :func:`reachbot.task.search.nearest_stance`).
3. Tension planning (:mod:`reachbot.task.tension`) for each task direction at the task
   magnitude, and the Monte Carlo over random task wrenches and grip strengths for the three
   stances, where the world has a grip strength model (``world.strength`` or
   ``world.anchor_strength``); without one the Monte Carlo counts the tasks each stance can give.

Not here: the simulated pull from the chosen stance (the ``pull`` waypoint is another piece of
issue 21).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from reachbot.errors import InputError
from reachbot.task.capacity import capacity, read_wrenches, task_directions, unit_wrenches
from reachbot.task.search import (MAX_ASSIGNMENTS, Candidate, SearchResult, best_stance,
                                  evaluate, nearest_stance)

#: Monte Carlo samples by default.
DEFAULT_SAMPLES = 200
#: Force directions of the drawn wrench section (in the x-y plane of forces).
SECTION_DIRECTIONS = 48
NAMES = ("chosen", "start", "nearest")
COLORS = {"chosen": "#1f4e9c", "start": "#c0392b", "nearest": "#2e8b57"}


def parse_point(text, dim: int, field: str = "--point") -> np.ndarray:
    """``X,Y`` (plane) or ``X,Y,Z`` (3D), m, as an array; a sequence is taken as it is."""
    if isinstance(text, str):
        try:
            vals = [float(v) for v in text.split(",")]
        except ValueError:
            raise InputError(field, f"needs {dim} numbers separated by commas, got "
                             f"{text!r}") from None
    else:
        try:
            vals = [float(v) for v in np.asarray(text, float).reshape(-1)]
        except (TypeError, ValueError):
            raise InputError(field, f"needs {dim} numbers") from None
    if len(vals) != dim:
        raise InputError(field, f"needs {dim} numbers (the scenario is "
                         f"{'planar' if dim == 2 else '3D'}), got {len(vals)}")
    if not all(math.isfinite(v) for v in vals):
        raise InputError(field, "has a value that is not a finite number")
    return np.array(vals)


def point_problem(scenario, point) -> str | None:
    """Why ``point`` is outside the world (None: inside): in the plane, outside the box of the
    walls and anchors; in 3D, outside the terrain's box or on the rock's side of its surface."""
    dim = scenario.dimension
    anchors = np.asarray(scenario.world.anchors, float).reshape(-1, dim)
    if dim == 2:
        pts = [anchors] + [np.asarray(w, float) for w in scenario.world.walls]
        span = np.vstack(pts)
    else:
        terrain = scenario.world.surface()
        span = np.vstack([anchors, np.asarray(terrain.vertices, float)])
    lo, hi = span.min(axis=0), span.max(axis=0)
    if np.any(point < lo - 1e-9) or np.any(point > hi + 1e-9):
        box = " x ".join(f"[{a:g}, {b:g}]" for a, b in zip(lo, hi))
        return f"is outside the world (its box is {box} m)"
    if dim == 3:
        from reachbot.model.terrain import closest_points

        closest, _, normal = closest_points(scenario.world.surface(), point[None])
        if float((point - closest[0]) @ normal[0]) < 0.0:
            return "is inside the rock (on the terrain's far side of its surface)"
    return None


@dataclass
class TaskResult:
    """What :func:`task` found.

    Attributes
    ----------
    scenario
    point : numpy.ndarray, shape (dim,)
        The task point, ``C_w``, m.
    pose : numpy.ndarray
        The body pose of every stance.
    directions : numpy.ndarray, shape (K, 3 or 6)
        Unit task wrenches.
    search : reachbot.task.search.SearchResult
    stances : dict
        ``"chosen"``, ``"start"``, ``"nearest"``: :class:`reachbot.task.search.Candidate`
        (``start`` may fail the scenario check at a moved body: its ``problem`` says why;
        ``nearest`` None when no stance holds).
    magnitude : float
        The task magnitude, N: the tension plans' wrenches and the Monte Carlo's largest.
    plans : list of dict
        Per direction, the chosen stance's planned and least-norm tip forces at the magnitude.
    monte_carlo : dict
        Stance name -> :class:`reachbot.task.tension.MonteCarlo`.
    strength : bool
        Whether the world has a grip strength model.
    sections : dict
        Stance name -> capacities along :data:`SECTION_DIRECTIONS` force directions in the x-y
        plane, N.
    seed : int
    """

    scenario: object
    point: np.ndarray
    pose: np.ndarray
    directions: np.ndarray
    search: SearchResult
    stances: dict
    magnitude: float
    plans: list
    monte_carlo: dict
    strength: bool
    sections: dict
    seed: int
    pose_source: str = "the scenario's start pose"

    @property
    def dimension(self) -> int:
        return self.scenario.dimension

    def _stance(self, name):
        c = self.stances.get(name)
        if c is None:
            return None
        finite = c.scales[np.isfinite(c.scales)]
        return {"grasp": [int(a) for a in c.anchors],
                "holds": c.problem is None,
                "problem": c.problem,
                "least_task_wrench": float(c.value) if np.isfinite(c.value) else None,
                "weakest_direction": (None if not len(finite)
                                      else [float(v) for v in
                                            self.directions[int(np.nanargmin(c.scales))]]),
                "capacities": [float(v) if np.isfinite(v) else None for v in c.scales]}

    def summary(self) -> dict:
        """The ``task.json`` record."""
        s = self.search
        mc = {k: v.summary() for k, v in self.monte_carlo.items()}
        return {
            "scenario": self.scenario.name,
            "dimension": self.dimension,
            "point": [float(v) for v in self.point],
            "pose": [float(v) for v in self.pose],
            "pose_source": self.pose_source,
            "directions": [[float(v) for v in d] for d in self.directions],
            "least_task_wrench_units": "N per unit direction (N m for a moment direction)",
            "search": {"method": "best-first search over every assignment within reach, "
                                 "weak-duality bounds (exact)",
                       "candidate_limit": MAX_ASSIGNMENTS,
                       "candidates": s.candidates, "evaluated": s.nodes,
                       "checked": s.checked, "direction_lps": s.lps, "gap_N": s.gap},
            "stances": {n: self._stance(n) for n in NAMES},
            "magnitude_N": self.magnitude,
            "strength_model": self.strength,
            "tension_plans": self.plans,
            "monte_carlo": {"seed": self.seed, "stances": mc,
                            "success": ("no grip fails under its drawn strengths, with the "
                                        "planned forces" if self.strength else
                                        "the stance gives the wrench within its limits (the "
                                        "world has no grip strength model)")},
        }

    def text(self) -> str:
        """A few lines of summary text."""
        lines = []
        for n in NAMES:
            c = self.stances.get(n)
            if c is None:
                lines.append(f"{n:8s} -: no stance holds the body")
                continue
            v = "-" if not np.isfinite(c.value) else f"{c.value:.3g} N"
            extra = "" if c.problem is None else "  (fails the scenario check)"
            mc = self.monte_carlo.get(n)
            p = "" if mc is None else (f", Monte Carlo success {mc.successes}/{mc.samples} "
                                       f"= {mc.successes / mc.samples:.1%}")
            lines.append(f"{n:8s} anchors {list(c.anchors)}: least task wrench {v}{p}{extra}")
        s = self.search
        lines.append(f"search: {s.candidates} candidate stances, {s.nodes} evaluated, "
                     f"{s.lps} direction LPs, gap {s.gap:g} N (exact)")
        return "\n".join(lines)

    def plot(self, path=None):
        """``task.png``: the stances drawn with the task point, and the section of each
        stance's wrench polytope by the x-y plane of forces (a :class:`matplotlib.figure.
        Figure`; ``path``: also saved there as PNG)."""
        fig = _figure(self)
        if path is not None:
            from reachbot.figures._style import save_figure

            save_figure(fig, Path(path))
        return fig

    def save(self, folder) -> Path:
        """Write ``task.json`` and ``task.png`` into a new folder (replaced if it is a
        reachbot task folder; :func:`reachbot.outputs.replace_folder`)."""
        from reachbot.outputs import replace_folder, write_json

        with replace_folder(folder, "task", field="--out") as tmp:
            write_json(tmp / "task.json", self.summary())
            self.plot(tmp / "task.png")
        return Path(folder)


def _figure(res: TaskResult):
    from reachbot.compare.figures import ANCHOR, _body, _walls
    from reachbot.figures._style import grid, new_figure, style

    sc = res.scenario
    dim = res.dimension
    anchors = np.asarray(sc.world.anchors, float).reshape(-1, dim)
    from reachbot.compare.arm import reachbot_robot, world_frames

    rb = reachbot_robot(sc)
    sh, _ = world_frames(rb, res.pose)
    with style():
        fig = new_figure((11.0, 4.8))
        axs = fig.subplots(1, 2, gridspec_kw=grid(fig, 1, 2, left=0.7, wgap=0.8, top=0.85,
                                                  bottom=0.7))
        ax = axs[0]
        _walls(ax, sc)
        ax.plot(anchors[:, 0], anchors[:, 1], "o", color=ANCHOR, ms=4, zorder=3)
        styles = {"chosen": "-", "start": "--", "nearest": ":"}
        for n in NAMES:
            c = res.stances.get(n)
            if c is None:
                continue
            for i, a in enumerate(c.anchors):
                ax.plot([sh[i, 0], anchors[a, 0]], [sh[i, 1], anchors[a, 1]], styles[n],
                        color=COLORS[n], lw=2.0 if n == "chosen" else 1.2, zorder=2,
                        label=f"{n} {list(c.anchors)}" if i == 0 else None)
        _body(ax, rb, res.pose)
        ax.plot(res.point[0], res.point[1], "*", color="k", ms=12, zorder=5, label="task point")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_title("stances" + (" (from above)" if dim == 3 else ""))
        ax.legend(loc="best", fontsize=7)
        ax = axs[1]
        ang = 2.0 * np.pi * np.arange(SECTION_DIRECTIONS + 1) / SECTION_DIRECTIONS
        top = 0.0
        for n in NAMES:
            v = res.sections.get(n)
            if v is None:
                continue
            r = np.clip(np.concatenate([v, v[:1]]), 0.0, None)
            r = np.where(np.isfinite(r), r, 0.0)
            top = max(top, float(r.max()))
            ax.plot(r * np.cos(ang), r * np.sin(ang), styles[n], color=COLORS[n], lw=1.6,
                    label=n)
        c = res.stances["chosen"]
        from matplotlib.patches import Circle

        ax.add_patch(Circle((0, 0), max(c.value, 0.0), fill=False, ls="-.", color="#888888",
                            lw=0.8, label="chosen: least over the task directions"))
        ax.plot(0, 0, "+", color="k")
        lim = 1.1 * max(top, 1e-6)
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_aspect("equal")
        ax.set_xlabel("task force f_x (N)")
        ax.set_ylabel("task force f_y (N)")
        ax.set_title("wrench section: largest task force per direction" +
                     (" (x-y plane, no moment)" if dim == 3 else ""))
        ax.legend(loc="upper right", fontsize=7)
        fig.suptitle(f"{sc.name}: task at ({', '.join(f'{v:g}' for v in res.point)}) m, "
                     f"chosen least task wrench {c.value:.3g} N")
    return fig


def _section(cand: Candidate, point, dim: int) -> np.ndarray | None:
    if cand is None or cand.lp is None:
        return None
    size = 3 if dim == 2 else 6
    ang = 2.0 * np.pi * np.arange(SECTION_DIRECTIONS) / SECTION_DIRECTIONS
    out = []
    for a in ang:
        d = np.zeros(size)
        d[0], d[1] = math.cos(a), math.sin(a)
        out.append(capacity(cand.lp, d, point))
    return np.array(out)


def task(scenario=None, point=None, wrenches=None, directions: int | None = None,
         moments: bool = False, body=None, samples: int = DEFAULT_SAMPLES,
         magnitude: float | None = None, seed: int = 0, **overrides) -> TaskResult:
    """Choose the stance for a task at a point, plan its tensions and run the Monte Carlo
    (module notes); the Python mirror of ``reachbot task``.

    Parameters
    ----------
    scenario : Scenario, str, pathlib.Path or None
        A scenario, a TOML path or a built-in name (default: the hallway).
    point : str or array_like
        The task point, ``C_w``, m: ``"X,Y"`` / ``"X,Y,Z"`` or a sequence.
    wrenches : str, pathlib.Path or array_like, optional
        Task wrenches (a TOML or CSV file, or rows; :func:`reachbot.task.capacity.
        read_wrenches`) instead of the evenly spread ``directions``.
    directions : int, optional
        Unit force directions spread evenly (default 16 in the plane, 26 in 3D).
    moments : bool
        Also unit moment directions (the plane: +-m_z; 3D: as many as the forces).
    body : array_like, optional
        Body position, m (default the start's; the attitude is the start's).
    samples : int
        Monte Carlo samples per stance (the same tasks for each).
    magnitude : float, optional
        The task magnitude, N (default the booms' largest prismatic limit).
    seed : int
        The Monte Carlo's seed.
    **overrides
        Dotted-key scenario overrides.

    Returns
    -------
    TaskResult

    Raises
    ------
    reachbot.errors.InputError
        A bad point, wrench file or count, or no stance holding the body.
    """
    from reachbot.compare.arm import reachbot_robot
    from reachbot.compare.reach import traversal_poses
    from reachbot.planning.waypoints import scenario_anchor_normals
    from reachbot.scenario.loader import resolve
    from reachbot.task.tension import (MAX_SAMPLES, least_norm, monte_carlo,
                                       plan_tensions)

    sc = resolve(scenario, **overrides)
    dim = sc.dimension
    if point is None:
        raise InputError("--point", "is needed (the task point)")
    p = parse_point(point, dim)
    why = point_problem(sc, p)
    if why:
        raise InputError("--point", why)
    if not isinstance(samples, (int, np.integer)) or not 1 <= samples <= MAX_SAMPLES:
        raise InputError("--samples", f"needs 1 to {MAX_SAMPLES:,} samples, got {samples!r}")
    if wrenches is None:
        dirs = task_directions(dim, directions, moments)
    elif isinstance(wrenches, (str, Path)):
        dirs = read_wrenches(wrenches, dim)
    else:
        dirs = unit_wrenches(wrenches, dim)
    pose = np.asarray(traversal_poses(sc)[0], float).copy()
    if body is not None:
        pose[:dim] = parse_point(body, dim, "--body")
    rb = reachbot_robot(sc)
    if magnitude is None:
        magnitude = float(np.max(rb.limits[:, -1]))
    if not (isinstance(magnitude, (int, float)) and math.isfinite(magnitude) and magnitude > 0):
        raise InputError("--magnitude", f"needs a positive number of newtons, got {magnitude!r}")
    start = tuple(int(a) for a in sc.start.grasp)
    found = best_stance(rb, sc, pose, dirs, p, start=start)
    if found.best is None:
        raise InputError("scenario", "no assignment of the booms to the anchors holds the "
                         "body at the pose (the scenario check refuses every one within reach)")
    anchors = np.asarray(sc.world.anchors, float).reshape(-1, dim)
    normals = scenario_anchor_normals(sc)
    stances = {"chosen": found.best,
               "start": evaluate(rb, sc, pose, anchors, normals, start, dirs, p)}
    near = nearest_stance(rb, sc, pose, p)
    stances["nearest"] = (None if near is None
                          else evaluate(rb, sc, pose, anchors, normals, near, dirs, p))
    rows = sc.world.anchor_strength
    strength = None if rows is None else np.asarray(rows, float).reshape(-1, 4)
    chosen = found.best
    plans = []
    for d in dirs:
        w = magnitude * d
        ids = list(chosen.anchors)
        st = None if strength is None else strength[ids]
        base = least_norm(chosen.lp, w, p, st)
        entry = {"direction": [float(v) for v in d], "feasible": base.feasible}
        if base.feasible:
            entry["least_norm"] = _plan_record(base)
            if strength is not None:
                entry["planned"] = _plan_record(plan_tensions(chosen.lp, w, p, st))
        plans.append(entry)
    lps = {}
    for n in NAMES:
        c = stances.get(n)
        if c is not None and c.lp is not None and c.problem is None:
            lps[n] = c.lp
    mc_dirs = dirs if wrenches is not None else None
    mc = monte_carlo(lps, p, strength, int(samples), float(magnitude), int(seed), mc_dirs)
    sections = {n: _section(c, p, dim) for n, c in stances.items()}
    source = ("the scenario's start pose" if body is None
              else "the start attitude at the body position asked")
    return TaskResult(sc, p, pose, dirs, found, stances, float(magnitude), plans, mc,
                      strength is not None, sections, int(seed), source)


def _plan_record(plan) -> dict:
    out = {"tensions_N": [float(v) for v in plan.tensions],
           "tip_forces_N": [[float(v) for v in f] for f in plan.forces]}
    if math.isfinite(plan.probability):
        out["log_bound"] = plan.log_bound
        out["probability"] = plan.probability
        out["gap_nats"] = plan.gap
    return out


__all__ = ["DEFAULT_SAMPLES", "NAMES", "TaskResult", "parse_point", "point_problem", "task"]
