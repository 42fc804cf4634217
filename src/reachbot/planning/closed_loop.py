"""Closed-loop checks of planned legs: each candidate leg simulated alone before it is used.

A *leg* of a route is what the robot does between two stances: the body carried straight from
the pose where the stance was taken to the next move's transition pose, then held there while
one boom moves to its new anchor (the last leg: the body carried to the goal). The search of
:mod:`reachbot.planning.planner` prices legs with its model; whether a leg is safe under the
controller is answered here by running it: a short scenario (the planned scenario's robot,
world, controller and ``[sim]``; the stance's pose and grasp as its start, the leg's
waypoints as its waypoints) through :func:`reachbot.api.simulate`, the same runner and
compiled loop as ``reachbot run``, with no file or figure written. The leg's least boom factor
of safety is the run's (``metrics["safety"]["least_fos"]``: every logged row, the moving
boom included, :func:`reachbot.analysis.metrics.safety_metrics`).

A leg passes when its run reaches every waypoint (no timeout, joint or length range,
divergence or lost grip) and its least factor of safety is at least ``min_fos``.

The leg is simulated from rest at its nominal start; in the whole run it starts from where the
previous leg's last waypoint was met (within the switching tolerance, nearly at rest), so the
two agree closely but not bit for bit.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

#: s of simulated time a leg may take: this many times its planar time estimate
#: (:func:`reachbot.planning.planner.body_time`, :func:`~reachbot.planning.planner.ee_time`),
#: plus :data:`LEG_TIME_MARGIN` (the 3D estimate is low by up to 1.7 times).
LEG_TIME_FACTOR = 4.0
LEG_TIME_MARGIN = 60.0


@dataclass(frozen=True)
class LegCheck:
    """The closed-loop run of one leg.

    Attributes
    ----------
    least_fos : float or None
        The run's least boom factor of safety (None: no boom was ever loaded).
    reached : bool
        Every waypoint of the leg was reached (the run finished ``done``).
    status : str
        The run's status (``"done"``, ``"timeout"``, ``"diverged"``, ``"boom_range"``, ...).
    message : str or None
        Why the run failed (:func:`reachbot.api.failure_message`), or None.
    sim_time : float
        s of simulated time.
    waypoints : int
        Waypoints of the leg.
    where : str or None
        Where the least factor of safety occurred: the boom, its failure mode, and whether in
        the body move or in the end-effector move (naming the moving boom itself).
    """

    least_fos: float | None
    reached: bool
    status: str
    message: str | None
    sim_time: float
    waypoints: int
    where: str | None = None

    def passes(self, min_fos: float) -> bool:
        """Reached every waypoint with a least factor of safety of at least ``min_fos``."""
        return self.reached and (self.least_fos is None or self.least_fos >= min_fos)

    def facts(self) -> dict:
        """Plain data (``plan.json``)."""
        return {"least_fos": self.least_fos, "reached": self.reached, "status": self.status,
                "message": self.message, "sim_time": self.sim_time, "where": self.where}


def leg_waypoints(pose, end, boom=None, anchor=None, tolerance: float = 1e-9) -> list[dict]:
    """The waypoints of a leg from ``pose``: a body move to ``end`` when it differs, then the
    end-effector move of ``boom`` to ``anchor`` (none for the last leg, which is the body move
    alone). Poses are ``(x, y, phi)`` or ``(x, y, z, w, qx, qy, qz)``."""
    from reachbot.planning.planner import Move, Route

    pose = np.asarray(pose, float)
    end = np.asarray(end, float)
    moves = [] if boom is None else [Move(int(boom), int(anchor), end, (), 0.0, 0.0)]
    return Route((), pose, end, moves, (), "moves").waypoints(tolerance)


class LegChecker:
    """Simulates legs of a scenario closed-loop, once each (cached by stance, start pose and
    move), and counts what it did.

    Parameters
    ----------
    scenario : Scenario or Scenario3D
        The scenario whose robot, world, controller and ``[sim]`` the legs are run with (its
        start and waypoints are replaced per leg).
    min_fos : float
        The least factor of safety a leg must keep.

    Attributes
    ----------
    simulated, rejected : int
        Legs simulated, and of them those that failed or fell below ``min_fos``.
    seconds : float
        s of wall time spent simulating.
    worst : LegCheck or None
        The rejected leg with the least factor of safety (or the first failed one).
    """

    def __init__(self, scenario, min_fos: float):
        self.scenario = scenario
        self.min_fos = float(min_fos)
        self.dim = scenario.dimension
        self._data = scenario.model_dump(mode="python", exclude_none=True)
        self._cache: dict = {}
        self.simulated = 0
        self.rejected = 0
        self.seconds = 0.0
        self.first_seconds = None
        self.worst: LegCheck | None = None

    @property
    def distribution(self) -> str:
        """The controller's force distribution the legs run with."""
        return self.scenario.controller.distribution

    def check(self, stance, pose, end, boom=None, anchor=None) -> LegCheck:
        """The closed-loop run of the leg from ``(stance, pose)``: the body to ``end``, then
        ``boom`` to ``anchor`` (None: the last leg), cached."""
        key = (tuple(int(a) for a in stance), tuple(float(v) for v in pose),
               None if boom is None else (int(boom), int(anchor)))
        hit = self._cache.get(key)
        if hit is None:
            hit = self._cache[key] = self._simulate(key[0], pose, end, boom, anchor)
        return hit

    def _scenario(self, stance, pose, end, boom, anchor):
        from reachbot.planning.planner import TIME_MODELS, body_time, ee_time
        from reachbot.scenario.loader import validate

        data = dict(self._data)
        start = dict(data["start"])
        pose = [float(v) for v in pose]
        if self.dim == 3:
            start["body"], start["attitude"] = pose[:3], pose[3:]
        else:
            start["body"] = pose
        start["grasp"] = [int(a) for a in stance]
        data["start"] = start
        data["waypoint"] = leg_waypoints(pose, end, boom, anchor)
        data["name"] = f"{self.scenario.name}-leg"
        times = TIME_MODELS[2]
        est = body_time(pose, end, times)
        if boom is not None:
            anchors = np.asarray(self.scenario.world.anchors, float)
            est += ee_time(float(np.linalg.norm(anchors[anchor] - anchors[stance[boom]])), times)
        sim = dict(data["sim"])
        sim["max_time"] = float(LEG_TIME_FACTOR * est + LEG_TIME_MARGIN)
        data["sim"] = sim
        return validate(data)

    def _simulate(self, stance, pose, end, boom, anchor) -> LegCheck:
        from reachbot.api import simulate
        from reachbot.errors import ScenarioError
        from reachbot.simulation import layout as L

        started = time.perf_counter()
        try:
            sc = self._scenario(stance, pose, end, boom, anchor)
        except ScenarioError as exc:          # the scenario checks refuse the leg
            check = LegCheck(None, False, "refused", f"the scenario check refuses it ({exc})",
                             0.0, 0)
        else:
            res = simulate(sc, stance=False, rows=True)
            m = res.metrics
            sf = m["safety"]
            fos = sf["least_fos"]
            fos = None if fos is None or not math.isfinite(fos) else float(fos)
            where = None
            if fos is not None and sf["least_fos_boom"] is not None:
                i = int(sf["least_fos_boom"])
                in_ee = boom is not None and sf["least_fos_end_effector"] is not None and \
                    sf["least_fos_end_effector"] <= fos
                what = ("the moving boom itself, in its end-effector move" if in_ee and i == boom
                        else "in the end-effector move" if in_ee else "in the body move")
                where = f"boom {i}, {sf['least_fos_mode']}, {what}"
            check = LegCheck(fos, bool(res.ok and m["totals"]["waypoints_reached"]
                                       == m["totals"]["waypoints"]),
                             L.STATUS_NAMES.get(res.run.status, str(res.run.status)),
                             res.message, float(m["sim_time"]), len(sc.waypoint), where)
        spent = time.perf_counter() - started
        if self.first_seconds is None:
            self.first_seconds = spent
        self.seconds += spent
        self.simulated += 1
        if not check.passes(self.min_fos):
            self.rejected += 1
            if self.worst is None or (check.least_fos is not None and (
                    self.worst.least_fos is None or check.least_fos < self.worst.least_fos)):
                self.worst = check
        return check

    def summary(self) -> str:
        """One phrase: legs simulated and rejected."""
        from reachbot.console import counted

        return (f"{counted(self.simulated, 'leg')} simulated closed-loop "
                f"({self.seconds:.1f} s), {self.rejected} rejected")


__all__ = ["LegCheck", "LegChecker", "leg_waypoints", "LEG_TIME_FACTOR", "LEG_TIME_MARGIN"]
