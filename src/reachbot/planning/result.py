"""The planner's Python API: :func:`plan` and its :class:`PlanResult` (``reachbot plan``)."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from reachbot.errors import ScenarioError
from reachbot.planning.planner import NoRoute, Route, check_goal, plan_route

#: Marks a TOML file written by ``reachbot plan`` (an existing file is overwritten only if its
#: first lines carry it).
SIGNATURE = "planned by reachbot plan (written by reachbot)"


@dataclass
class PlanResult:
    """A planned traversal.

    Attributes
    ----------
    scenario : reachbot.scenario.Scenario
        The input scenario with the planned waypoints, validated and checked: what
        ``reachbot run`` carries out.
    route : reachbot.planning.planner.Route
    goal : numpy.ndarray, shape (2,) or (3,)
    objective : str
    seconds : float
        Planning wall time, s.
    """

    scenario: object
    route: Route
    goal: np.ndarray
    objective: str
    seconds: float
    _stances: list | None = field(default=None, repr=False)

    @property
    def stances(self) -> list[dict]:
        """The stances in order, each with its quality at the pose where it is taken.

        Per stance: ``stance`` (anchor of each boom), ``pose``, ``boom`` (that moved into it;
        absent at the start), ``hold_capability`` (wrench capability of the booms that hold
        the body while the next boom moves, N; the stance's own booms for the last one),
        ``wrench_capability`` (all the booms, N), ``least_task_wrench`` (least of the signed
        basis wrenches resisted with tensions up to the prismatic limit, N),
        ``grip_probability`` (probability that every grip holds the design load; 1 without a
        strength model) and ``least_fos`` (each boom pulling with the design load and bent by
        the revolute limit at its tip, ``T / b``: :func:`reachbot.model.stance_quality.least_fos`).
        """
        if self._stances is None:
            self._stances = _stance_table(self.scenario, self.route)
        return self._stances

    def summary(self) -> dict:
        """Moves, estimated time, least qualities along the route (``plan.json``)."""
        st = self.stances
        n_moves = len(self.route.moves)
        est = estimated_time(self.scenario, self.route)
        return {"objective": self.objective, "goal": [float(v) for v in self.goal],
                "optimal": bool(self.route.extra.get("optimal", False)),
                "search_note": self.route.extra.get("fallback"),
                "moves": n_moves, "waypoints": len(self.scenario.waypoint),
                "estimated_time": est, "states_expanded": self.route.expanded,
                "planning_seconds": self.seconds,
                "least_hold_capability": min(s["hold_capability"] for s in st),
                "least_wrench_capability": min(s["wrench_capability"] for s in st),
                "least_fos": min((s["least_fos"] for s in st if s["least_fos"] is not None),
                                 default=None),
                "grip_probability": float(np.prod([s["grip_probability"] for s in st])),
                "stances": st}

    def toml(self) -> str:
        """The planned scenario as TOML text, headed by :data:`SIGNATURE`."""
        import tomli_w

        from reachbot.api import versions

        head = [f"# {SIGNATURE}", f"# objective {self.objective}, goal "
                f"{', '.join(f'{v:g}' for v in self.goal)}: {len(self.route.moves)} "
                f"end-effector moves, {len(self.scenario.waypoint)} waypoints"]
        if "max_time" in self.route.extra:
            head.append(f"# sim.max_time {self.scenario.sim.max_time:g} s: twice the estimated "
                        "traversal, at least the default (the input did not set it)")
        head += [f"# {k} {v}" for k, v in versions().items()]
        data = self.scenario.model_dump(mode="json", exclude_none=True)
        return "\n".join(head) + "\n" + tomli_w.dumps(data)

    def save(self, path: str | Path, field: str = "path") -> Path:
        """Write the planned scenario (:meth:`toml`) atomically.

        An existing file is replaced only if ``reachbot plan`` wrote it; anything else is
        refused (:class:`reachbot.errors.OutputError`) and left as it is.
        """
        from reachbot.outputs import write_file

        return write_file(path, self.toml(), field=field, signature=SIGNATURE)

    def plot(self, ax=None, **kwargs):
        """The plan over its world (:func:`reachbot.figures.plan.plot_plan`; a 3D plan:
        :func:`reachbot.figures.plan.plot_plan3`, which draws its own axes)."""
        from reachbot.figures.plan import plot_plan, plot_plan3

        if self.scenario.dimension == 3:
            if ax is not None:
                raise ValueError("ax: a 3D plan draws its own 3D axes")
            return plot_plan3(self, **kwargs)
        return plot_plan(self, ax=ax, **kwargs)

    def simulate(self, **kwargs):
        """Run the planned scenario (:func:`reachbot.api.simulate`)."""
        from reachbot.api import simulate

        return simulate(self.scenario, **kwargs)


def estimated_time(scenario, route) -> float:
    """The planner's estimate of a route's duration, s (:func:`reachbot.planning.planner.
    body_time` and :func:`~reachbot.planning.planner.ee_time` summed over its moves)."""
    from reachbot.planning.planner import body_time, ee_time

    est = 0.0
    pose = route.start_pose
    anchors = np.asarray(scenario.world.anchors, float)
    stance = route.start_stance
    for m in route.moves:
        est += body_time(pose, m.pose) + ee_time(anchors[stance[m.boom]], anchors[m.anchor])
        pose, stance = m.pose, m.stance
    return est + body_time(pose, route.goal_pose)


def _stance_table(scenario, route) -> list[dict]:
    if scenario.dimension == 3:
        return _stance_table3(scenario, route)
    from reachbot.model.stance_quality import least_fos, least_task_wrench, wrench_capability
    from reachbot.planning.stance_model import PlanarStanceModel

    model = route.extra.get("graph").model if route.extra.get("graph") else \
        PlanarStanceModel(scenario)
    robot = scenario.robot
    corners = model.corners
    n = model.n_booms
    anchors = np.asarray(scenario.world.anchors, float)
    section = robot.boom.section()
    rows = []
    entries = [(route.start_stance, route.start_pose, None)]
    entries += [(m.stance, m.pose, m.boom) for m in route.moves]
    for k, (stance, pose, boom) in enumerate(entries):
        grips = anchors[list(stance)]
        nxt = route.moves[k] if k < len(route.moves) else None
        hold_pose = nxt.pose if nxt is not None else pose
        holding = [i for i in range(n) if nxt is None or i != nxt.boom]
        hold_cap = float(model.hold_quality(holding, [stance[i] for i in holding],
                                            np.asarray(hold_pose)[None])[0])
        risk = float(model.hold_risk(range(n), stance, np.asarray(pose)[None])[0])
        lengths = np.hypot(*(grips - model.shoulders(np.asarray(pose))[0]).T)
        fos, _, _ = least_fos(pose, corners, grips, np.full(n, model.design_load), section,
                              laterals=robot.revolute_torque_limit / lengths)
        task, _ = least_task_wrench(pose, corners, grips, robot.prismatic_force_limit)
        row = {"stance": [int(a) for a in stance], "pose": [float(v) for v in pose],
               "hold_capability": hold_cap,
               "wrench_capability": float(wrench_capability(
                   pose, corners, grips, robot.prismatic_force_limit,
                   robot.revolute_torque_limit)),
               "least_task_wrench": float(task),
               "grip_probability": math.exp(-risk), "least_fos": float(fos)}
        if boom is not None:
            row["boom"] = int(boom)
        rows.append(row)
    return rows


def _stance_table3(scenario, route) -> list[dict]:
    """:attr:`PlanResult.stances` of a 3D plan: per stance ``hold_capability`` (how many times
    the weight the booms that hold the body while the next boom moves carry, its end-effector's
    weight included, with the controller's distribution; the stance's own booms for the last
    one), ``wrench_capability`` (the same of all the booms), ``hold_use`` (the largest share of
    a joint's limit that holding the body takes with the controller's distribution, all
    booms), ``grip_probability`` (that every grip holds its boom's design load, as in the plane;
    1 without a strength model) and ``least_fos`` None (reported by the run)."""
    from reachbot.planning.spatial_model import SpatialStanceModel

    graph = route.extra.get("graph")
    model = graph.model if graph is not None else SpatialStanceModel(scenario)
    n = model.n_booms
    rows = []
    entries = [(route.start_stance, route.start_pose, None)]
    entries += [(m.stance, m.pose, m.boom) for m in route.moves]
    for k, (stance, pose, boom) in enumerate(entries):
        nxt = route.moves[k] if k < len(route.moves) else None
        pose = np.asarray(pose, float)
        if nxt is not None:
            hold_cap = float(model.move_quality(nxt.boom, stance, nxt.stance,
                                                np.asarray(nxt.pose)[None])[0])
        else:
            hold_cap = float(model.hold_quality(range(n), stance, pose[None])[0])
        use = float(model.hold_uses(list(range(n)), model.anchors[list(stance)], pose[None])[0])
        row = {"stance": [int(a) for a in stance], "pose": [float(v) for v in pose],
               "hold_capability": hold_cap,
               "wrench_capability": float(model.hold_quality(range(n), stance, pose[None])[0]),
               "hold_use": use,
               "grip_probability": math.exp(-float(model.hold_risk(range(n), stance, pose[None])[0])),
               "least_fos": None}
        if boom is not None:
            row["boom"] = int(boom)
        rows.append(row)
    return rows


def load_plan_input(scenario=None, **overrides):
    """The scenario to plan in: a :class:`Scenario` (its waypoints ignored), a TOML path or
    built-in name (its waypoints, if any, ignored; the rest validated and checked), or None for
    the default hallway.

    Raises
    ------
    reachbot.errors.ScenarioError
    """
    from reachbot.scenario.loader import load_data, validate, without_waypoints
    from reachbot.scenario.schema import Scenario
    from reachbot.scenario.spatial import Scenario3D

    if isinstance(scenario, (Scenario, Scenario3D)):
        data = scenario.model_dump(mode="python", exclude_none=True)
        from reachbot.scenario.loader import apply_overrides

        data = apply_overrides(data, overrides)
    else:
        data = load_data(scenario, **overrides)
    return validate(without_waypoints(data))


def plan(scenario=None, goal=None, objective: str = "moves", search: str = "auto",
         **overrides) -> PlanResult:
    """Plan a traversal from a scenario's start to ``goal``.

    Parameters
    ----------
    scenario : Scenario, str, pathlib.Path or None
        World, robot and start (waypoints ignored); None: the default hallway.
    goal : sequence of float
        ``(x, y)`` or ``(x, y, phi)`` (m, rad); ``(x, y, z)`` (m) for a 3D scenario
        (:class:`reachbot.planning.spatial_model.SpatialStanceModel`). Default: the last body
        waypoint of the hallway, ``(7, 2, 0)``, for the default scenario only.
    objective : {"moves", "risk", "time"}
        Fewest end-effector moves; least grip risk; least estimated time
        (:mod:`reachbot.planning.planner`).
    search : {"auto", "optimal", "greedy"}
        :func:`reachbot.planning.planner.plan_route`: optimal A*, greedy best-first, or optimal
        up to a state budget and then greedy (the default).
    **overrides
        Dotted-key overrides of the scenario.

    Returns
    -------
    PlanResult

    Raises
    ------
    reachbot.planning.planner.NoRoute
        No route (its message names the farthest stance reached and what blocked it).
    reachbot.errors.ScenarioError, reachbot.errors.InputError
        Malformed input.
    """
    from reachbot.errors import InputError
    from reachbot.scenario.loader import validate

    if goal is None:
        if scenario is not None:
            raise InputError("goal", "give the goal position X,Y or X,Y,PHI (X,Y,Z in 3D)")
        goal = (7.0, 2.0, 0.0)
    base = load_plan_input(scenario, **overrides)
    g = check_goal(goal, "goal", dim=base.dimension)
    started = time.perf_counter()
    route = plan_route(base, g, objective, search_mode=search)
    data = base.model_dump(mode="python", exclude_none=True)
    data["waypoint"] = route.waypoints()
    if "max_time" not in base.sim.model_fields_set:
        # room for the planned traversal: twice its estimated time, at least the default
        est = estimated_time(base, route)
        data["sim"]["max_time"] = float(max(base.sim.max_time, 100.0 * math.ceil(est / 50.0)))
        route.extra["max_time"] = data["sim"]["max_time"]
    try:
        planned = validate(data)
    except ScenarioError as exc:       # the planner and the scenario checks disagree
        raise NoRoute(f"no route: the planned waypoints fail the scenario check ({exc})",
                      {}, route.expanded) from None
    return PlanResult(planned, route, g, objective, time.perf_counter() - started)


__all__ = ["PlanResult", "plan", "load_plan_input", "NoRoute", "SIGNATURE"]
