"""Boom layouts of a 3D robot, swept like scenario keys: the ``layout.*`` keys of a sweep file.

A 3D robot's booms are a list (``[[robot.booms]]``: shoulder, neutral direction, joint ranges,
effort limits); a sweep can set ``robot.booms`` to lists of its own, but then it must also give
the start grasp (one anchor per boom) and waypoints that move booms that exist. The ``layout.*``
keys do this for you: each run's booms are generated from a few numbers, its start grasp is
chosen from the anchors, and the base scenario's end-effector moves (which name booms of
another layout) are dropped unless you keep them::

    # sweep file: 4 to 8 booms around the body's mid-plane, and on the corners of the body
    scenario = "module"
    metric = "body.track_max"
    [fixed]
    "sim.max_time" = 120.0
    waypoint = [{ body = [2.3, 0.0, 0.05] }]
    [grid]
    "layout.booms" = [4, 5, 6, 8]
    "layout.placement" = ["ring", "corners"]

Keys (in ``[fixed]``, ``[grid]`` or ``[random]``, like any key; a run takes the default of a key
it does not set):

``layout.booms`` (int, 4 to 16; default: the base robot's number)
    How many booms.
``layout.placement`` (default ``"ring"``)
    ``"ring"``: the booms equally spaced in angle around the body z axis, shoulders where those
    directions leave the body box in its mid-plane (z = 0), each pointing radially out;
    ``"corners"``: on the box's corners, pointing out along the corner's diagonal, the first
    four on alternate corners (a tetrahedron), then the other four (4 to 8 booms);
    ``"faces"``: at the centres of the box's faces, pointing along their normals, in the order
    +x, +y, -x, -y, +z, -z (4 to 6 booms). Booms are numbered counter-clockwise seen from +z.
``layout.offset`` (rad; default half a spacing, pi / n: no boom points straight ahead)
    Ring only: the angle of boom 0 from body +x about body z.
``layout.tilt`` (rad, within +-1.5; default 0)
    Ring only: elevation of every neutral direction above the mid-plane (towards body +z).
``layout.zigzag`` (bool; default false)
    Ring only: the tilt's sign alternates from boom to boom (up, down, up, ...).
``layout.grasp`` (default ``"auto"``)
    ``"auto"``: from the start pose each boom takes one anchor, all different, within its
    joint ranges and with a boom clear of the terrain, so that the booms keep the most room to
    move: the sum over the booms of the largest share of a joint's range each uses (azimuth and
    elevation from the middle of their ranges, length from zero) is least (an assignment
    problem, :func:`auto_grasp`); ``"keep"``: the scenario's ``start.grasp`` (or the
    sweep's), which needs one anchor per boom.
``layout.waypoints`` (default ``"first"``)
    What the booms, which stay on their start anchors, carry the body through: ``"first"``
    the base scenario's waypoints before its first end-effector move (its first body
    movement from the start stance); ``"body"`` all its body waypoints; ``"keep"`` all its
    waypoints (its moves must name booms of every layout). A ``waypoint`` list set by the sweep
    itself is used as it is: give one to study a motion of your own (a crossing needs moves of
    the booms, which depend on the layout).

Every generated boom has the joint ranges and effort limits of the base robot's boom 0. A run
whose layout cannot be made (9 booms on 8 corners, no free anchor within reach of a boom) or
whose stance is impossible (a boom out of reach on the way, holding against gravity beyond the
limits; :func:`reachbot.planning.feasibility3d.check_spatial`) is recorded as ``invalid`` with
the reason, as any impossible run of a sweep; a value that no run could use (2 booms, an unknown
placement, a ``layout.*`` key with a planar scenario) is a sweep error before anything runs.
"""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np

#: Layout keys (without the ``layout.`` prefix) and their defaults (``None``: from the base).
KEYS = {"booms": None, "placement": "ring", "offset": None, "tilt": 0.0, "zigzag": False,
        "grasp": "auto", "waypoints": "first"}
PREFIX = "layout."
PLACEMENTS = ("ring", "corners", "faces")
#: Places of the ``corners`` and ``faces`` placements.
PLACES = {"corners": 8, "faces": 6}
TILT_MAX = 1.5
GRASPS = ("auto", "keep")
WAYPOINTS = ("first", "body", "keep")
#: Cost of an assignment that is not possible (boom out of range or through the terrain).
_NO = 1e9
#: Corner signs: a tetrahedron first (alternate corners), then the other four.
_CORNERS = ((1, 1, 1), (-1, 1, -1), (-1, -1, 1), (1, -1, -1),
            (1, 1, -1), (-1, 1, 1), (-1, -1, -1), (1, -1, 1))
_FACES = ((1, 0, 0), (0, 1, 0), (-1, 0, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1))


def is_layout_key(key: str) -> bool:
    """Whether a dotted sweep key is a ``layout.*`` key (known or not)."""
    return key == "layout" or key.startswith(PREFIX)


def check_layout_key(key: str) -> str:
    """Return ``key`` if it is a known layout key, else raise :class:`ValueError` (the sweep
    turns it into a one-line :class:`~reachbot.campaign.sweep.SweepConfigError`)."""
    name = key[len(PREFIX):] if key.startswith(PREFIX) else ""
    if name not in KEYS:
        raise ValueError(f"{key}: unknown layout key (one of "
                         f"{', '.join(PREFIX + k for k in KEYS)})")
    return key


def check_value(key: str, value: Any) -> None:
    """Refuse a value that no run could use (:class:`ValueError`, naming no table: the caller
    adds where it came from)."""
    name = key[len(PREFIX):]
    if name == "booms":
        from reachbot.scenario.spatial import MAX_BOOMS, MIN_BOOMS

        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or \
                not MIN_BOOMS <= int(value) <= MAX_BOOMS:
            raise ValueError(f"{value!r} booms: a 3D robot has a whole number of booms from "
                             f"{MIN_BOOMS} to {MAX_BOOMS}")
    elif name == "placement":
        if value not in PLACEMENTS:
            raise ValueError(f"{value!r}: the placement is one of {', '.join(PLACEMENTS)}")
    elif name in ("offset", "tilt"):
        if isinstance(value, bool) or not isinstance(value, (int, float, np.number)) or \
                not math.isfinite(float(value)):
            raise ValueError(f"{value!r}: must be a finite number of radians")
        if name == "tilt" and abs(float(value)) > TILT_MAX:
            raise ValueError(f"{float(value):g} rad: the tilt lies within +-{TILT_MAX:g} rad")
    elif name == "zigzag":
        if not isinstance(value, bool):
            raise ValueError(f"{value!r}: must be true or false")
    elif name == "grasp":
        if value not in GRASPS:
            raise ValueError(f"{value!r}: one of {', '.join(GRASPS)}")
    elif name == "waypoints":
        if value not in WAYPOINTS:
            raise ValueError(f"{value!r}: one of {', '.join(WAYPOINTS)}")


def check_distribution(key: str, spec: dict) -> None:
    """Refuse a ``[random]`` distribution of a layout key whose draws no run could use."""
    kind, args = next(iter(spec.items()))
    name = key[len(PREFIX):]
    if kind == "choice":
        for v in args:
            check_value(key, v)
        return
    if name in ("placement", "grasp", "waypoints", "zigzag"):
        raise ValueError(f"{kind}: {key} takes choice = [...] (it is not a number)")
    if name == "booms":
        if kind != "integers":
            raise ValueError(f"{kind}: {key} takes integers = [low, high] or choice = [...]")
        check_value(key, int(args[0]))
        check_value(key, int(args[1]) - 1)
    if name == "tilt" and kind in ("uniform", "loguniform"):
        for v in args:
            check_value(key, float(v))


def ring(n: int, size, offset: float | None = None, tilt: float = 0.0,
         zigzag: bool = False) -> list[tuple[list[float], list[float]]]:
    """``(shoulder, direction)`` of ``n`` booms equally spaced around the body z axis.

    Parameters
    ----------
    n : int
    size : sequence of float
        Body box, m.
    offset : float, optional
        Angle of boom 0 from body +x, rad (default ``pi / n``).
    tilt : float
        Elevation of the neutral directions above the mid-plane, rad.
    zigzag : bool
        Alternate the tilt's sign.

    Returns
    -------
    list of (list of float, list of float)
    """
    a, b = 0.5 * float(size[0]), 0.5 * float(size[1])
    start = math.pi / n if offset is None else float(offset)
    out = []
    for k in range(n):
        th = start + 2.0 * math.pi * k / n
        c, s = math.cos(th), math.sin(th)
        t = min(a / abs(c) if abs(c) > 1e-12 else math.inf, b / abs(s) if abs(s) > 1e-12
                else math.inf)
        el = tilt * (-1.0) ** k if zigzag else tilt
        shoulder = [_r(t * c), _r(t * s), 0.0]
        direction = [_r(math.cos(el) * c), _r(math.cos(el) * s), _r(math.sin(el))]
        out.append((shoulder, direction))
    return out


def _r(v: float) -> float:
    v = round(float(v), 12)
    return 0.0 if v == 0.0 else v


def places(placement: str, n: int, size, offset=None, tilt: float = 0.0,
           zigzag: bool = False) -> list[tuple[list[float], list[float]]]:
    """``(shoulder, direction)`` of each boom of a placement (see the module docstring).

    Raises
    ------
    ValueError
        If the placement has fewer places than ``n``.
    """
    if placement == "ring":
        return ring(n, size, offset, tilt, zigzag)
    if n > PLACES[placement]:
        raise ValueError(f"{placement} has {PLACES[placement]} places, not {n}")
    half = [0.5 * float(v) for v in size]
    signs = _CORNERS if placement == "corners" else _FACES
    out = []
    for sg in signs[:n]:
        p = [_r(s * h) for s, h in zip(sg, half)]
        out.append((p, list(p) if placement == "corners" else [float(s) for s in sg]))
    return out


def generate_booms(template: dict, placement: str, n: int, size, offset=None, tilt=0.0,
                   zigzag=False) -> list[dict]:
    """The ``robot.booms`` list of a layout: each boom the template's joint ranges and effort
    limits (``template``: a boom's table, e.g. the base robot's boom 0) at its place."""
    keep = {k: copy.deepcopy(template[k]) for k in ("azimuth", "elevation", "length", "effort")
            if k in template}
    return [{"shoulder": s, "direction": d, **copy.deepcopy(keep)}
            for s, d in places(placement, n, size, offset, tilt, zigzag)]


def grasp_costs(robot, world, body, attitude) -> np.ndarray:
    """Cost of each boom (row) holding each anchor (column) from a pose: the largest share of a
    joint's range it uses (azimuth and elevation from the middle of their ranges, length from
    zero); :data:`_NO` where the anchor is out of the boom's ranges or the boom would pass
    through the terrain.

    Returns
    -------
    numpy.ndarray, shape (booms, anchors)
    """
    from reachbot.model import se3
    from reachbot.model.rotations import quat_to_matrix
    from reachbot.planning.feasibility3d import GRIP_SKIP, _segments_hit
    from reachbot.simulation.model import robot_arrays

    arrays = robot_arrays(robot)
    anchors = np.asarray(world.anchors, float)
    p = np.asarray(body, float)
    R = quat_to_matrix(attitude)
    n, m = len(arrays["shoulders"]), len(anchors)
    cost = np.full((n, m), _NO)
    shoulders = p + (R @ arrays["shoulders"].T).T
    for i in range(n):
        lo, hi = arrays["ranges"][i][:, 0], arrays["ranges"][i][:, 1]
        mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        for j in range(m):
            q = se3.joints_of(p, R, arrays["shoulders"][i], arrays["axes"][i], anchors[j])
            if np.all(q >= lo + 1e-9) and np.all(q <= hi - 1e-9):
                cost[i, j] = max(abs(q[0] - mid[0]) / half[0], abs(q[1] - mid[1]) / half[1],
                                 q[2] / hi[2])
    ii, jj = np.nonzero(cost < _NO)
    if len(ii):
        hits = _segments_hit(world.surface(), shoulders[ii], anchors[jj], GRIP_SKIP)
        cost[ii[hits >= 0], jj[hits >= 0]] = _NO
    return cost


def auto_grasp(robot, world, body, attitude) -> tuple[list[int] | None, str | None]:
    """One anchor per boom from a pose: each within the boom's joint ranges, with the boom clear
    of the terrain, all different, leaving the booms the most room to move (least sum over the
    booms of the largest share of a joint's range used: azimuth and elevation from the middle
    of their ranges, length from zero).

    Parameters
    ----------
    robot : reachbot.scenario.spatial.Robot3DConfig
    world : reachbot.scenario.spatial.World3DConfig
    body, attitude : sequence of float
        Body position (m) and attitude quaternion ``[w, x, y, z]``.

    Returns
    -------
    (list of int or None, str or None)
        The anchor of each boom, or ``None`` and why there is none.
    """
    from scipy.optimize import linear_sum_assignment

    from reachbot.simulation.model import robot_arrays

    arrays = robot_arrays(robot)
    p = np.asarray(body, float)
    n, m = len(arrays["shoulders"]), len(world.anchors)
    if m < n:
        return None, f"{n} booms need {n} anchors; world.anchors has {m}"
    cost = grasp_costs(robot, world, body, attitude)
    for i in range(n):
        if not (cost[i] < _NO).any():
            return None, (f"boom {i} (shoulder {_vec(arrays['shoulders'][i])} m, pointing "
                          f"{_vec(arrays['axes'][i][:, 0])}) reaches no anchor from the start "
                          f"(body at {_vec(p)} m) within its joint ranges and clear of the "
                          "terrain")
    rows, cols = linear_sum_assignment(cost)
    grasp = [0] * n
    for i, j in zip(rows, cols):
        if cost[i, j] >= _NO:
            reach = sorted({int(j) for j in np.flatnonzero(cost[i] < _NO)})
            return None, (f"boom {int(i)} finds no free anchor from the start (body at "
                          f"{_vec(p)} m): the anchors it can reach ({_short(reach)}) are "
                          "taken by other booms")
        grasp[int(i)] = int(j)
    return grasp, None


def _vec(v) -> str:
    return "(" + ", ".join(f"{float(x):.3g}" for x in v) + ")"


def _short(ids: list[int], n: int = 8) -> str:
    return ", ".join(map(str, ids[:n])) + (", ..." if len(ids) > n else "")


class LayoutExpander:
    """Turns a run's ``layout.*`` overrides into ``robot.booms``, ``start.grasp`` and
    ``waypoint`` overrides (the ``prepare`` of a :class:`reachbot.campaign.engine.Campaign`).

    Parameters
    ----------
    base : reachbot.scenario.spatial.Scenario3D
        The sweep's base scenario.
    """

    def __init__(self, base):
        self.base = base
        self._data = base.model_dump(mode="python", exclude_none=True)

    def __call__(self, overrides: dict) -> tuple[dict, dict, str | None]:
        from pydantic import ValidationError

        from reachbot.scenario.loader import apply_overrides
        from reachbot.scenario.spatial import Robot3DConfig, World3DConfig

        labels = {k: v for k, v in overrides.items() if is_layout_key(k)}
        out = {k: v for k, v in overrides.items() if not is_layout_key(k)}
        if not labels:
            return out, labels, None
        opt = {k: labels.get(PREFIX + k, d) for k, d in KEYS.items()}
        n = int(opt["booms"]) if opt["booms"] is not None else self.base.n_booms
        data = apply_overrides(copy.deepcopy(self._data), copy.deepcopy(out))
        robot = data.get("robot", {})
        template = (robot.get("booms") or [{}])[0] if "robot.booms" not in out else {}
        size = robot.get("body_size", self.base.robot.body_size)
        try:
            booms = generate_booms(template, opt["placement"], n, size, opt["offset"],
                                   float(opt["tilt"]), bool(opt["zigzag"]))
        except ValueError as exc:
            return out, labels, f"layout.booms: {exc}"
        out["robot.booms"] = booms
        if opt["waypoints"] != "keep" and "waypoint" not in out:
            wps = data.get("waypoint", [])
            if opt["waypoints"] == "first":
                moves = [k for k, w in enumerate(wps) if w.get("body") is None]
                body = wps[:moves[0]] if moves else list(wps)
                which = "before its first end-effector move"
            else:
                body = [w for w in wps if w.get("body") is not None]
                which = "to keep"
            if not body:
                return out, labels, (f"layout.waypoints: the scenario has no body waypoint "
                                     f"{which}; give waypoint = [...] in the sweep's [fixed] "
                                     "table (or another layout.waypoints)")
            if len(body) < len(wps):
                out["waypoint"] = body
        if opt["grasp"] == "auto" and "start.grasp" not in out:
            data["robot"] = {**robot, "booms": booms}
            try:
                r = Robot3DConfig.model_validate(data["robot"])
                w = World3DConfig.model_validate(data["world"])
            except (ValidationError, ValueError) as exc:
                return out, labels, f"layout: the generated booms are not valid ({_first(exc)})"
            start = data.get("start", {})
            grasp, why = auto_grasp(r, w, start.get("body"),
                                    start.get("attitude", [1.0, 0.0, 0.0, 0.0]))
            if grasp is None:
                return out, labels, f"layout.grasp: {why}"
            out["start.grasp"] = grasp
        return out, labels, None


def _first(exc) -> str:
    errors = getattr(exc, "errors", None)
    if callable(errors):
        err = errors()[0]
        return f"{'.'.join(map(str, err['loc']))}: {err['msg']}"
    return " ".join(str(exc).split())


__all__ = ["KEYS", "LayoutExpander", "PLACEMENTS", "auto_grasp", "check_layout_key", "grasp_costs",
           "check_value", "generate_booms", "is_layout_key", "places", "ring"]
