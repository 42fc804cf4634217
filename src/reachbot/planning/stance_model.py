"""What the stance planner asks of a robot and its world: the planar answers.

The search of :mod:`reachbot.planning.planner` knows stances (the anchor held by each boom),
body poses and costs, and nothing of geometry. It asks a *stance model* the questions of
:class:`reachbot.planning.contract.StanceModel`, each vectorised over candidate body poses;
at heart:

- :meth:`PlanarStanceModel.check_poses`: can the booms of a stance hold these anchors at these
  poses (boom length range, no boom through the body, no boom crossing another boom or a wall,
  the body clear of the walls, grips that hold the design load)? A reason code per pose;
- :meth:`PlanarStanceModel.hold_quality`: how large a disturbance the holding booms resist
  (:func:`reachbot.model.stance_quality.wrench_capabilities`, from the grasp map);
- :meth:`PlanarStanceModel.candidate_poses`: body poses worth trying for a set of
  (boom, anchor) pairs that must all be in reach;
- :meth:`PlanarStanceModel.path_poses` and :meth:`PlanarStanceModel.tip_path_reason`: is a
  straight body path, or a straight end-effector path, clear?

A 3D robot gives the same methods for its poses ``(x, y, z, quaternion)`` and its terrain
(:class:`reachbot.planning.spatial_model.SpatialStanceModel`).

Frames and units: ``C_w`` (the world), m and rad; a body pose is ``(x, y, phi)``, shape (3,);
poses stack as shape (K, 3). Booms are numbered as in the scenario (``[[robot.booms]]``, 3 to
16 of them on shoulders in the body frame; by default four at the corners: 0 front-left,
1 rear-left, 2 rear-right, 3 front-right) and hold anchors of ``world.anchors`` by index; a
stance holds one anchor per boom.
"""

from __future__ import annotations

import math

import numpy as np

from reachbot.model.gripper import anchor_normals
from reachbot.model.kinematics import body_corners, wrap_angle
from reachbot.model.stance_quality import grip_risk, wrench_capabilities
from reachbot.planning import _geometry as geo

# reason codes of a refused pose or move, in the order they are tested (the compiled checks
# return them); NO_POSE is the planner's own
from reachbot.planning._geometry import (  # noqa: E402
    BODY_IN_WALL, COMMAND, CROSSING, GRIP, OK, THROUGH_BODY, THROUGH_WALL, TIP_THROUGH_WALL,
    TOO_LONG, TOO_SHORT)

NO_POSE = 9
#: The hand-made hallway's body paths ask the ``pinv`` distribution for up to 2.56 times the
#: actuator limits at a target switch and are tracked (clipped); planned paths that asked for
#: 6.3 times turned the body until a boom left its range. Planned paths stay within this factor.
MAX_COMMAND_RATIO = 3.0
REASONS = {
    TOO_LONG: "a boom would be longer than robot.boom_max_length",
    TOO_SHORT: "a boom would be shorter than robot.boom_min_length",
    THROUGH_BODY: "a boom would pass through the body",
    CROSSING: "two booms would cross",
    THROUGH_WALL: "a boom would pass through a wall",
    BODY_IN_WALL: "the body would touch a wall",
    GRIP: "a grip would not hold the design load at its mean strength",
    TIP_THROUGH_WALL: "the end-effector's straight path would pass through a wall",
    NO_POSE: "no body pose reaches every anchor of the move (the stance's and the new one)",
    COMMAND: "the controller's pinv distribution of a body step would ask the booms for more "
             "than max_command_ratio times their limits",
}


def _cross2(ax, ay, bx, by):
    return ax * by - ay * bx


def segments_cross(p0, p1, q0, q1, t_max=1.0, eps=1e-12):
    """Whether segments ``p0 + t (p1 - p0)``, ``t in [0, t_max]``, and ``q0 + u (q1 - q0)``,
    ``u in [0, 1]``, meet (parallel segments never do: a boom lying along a wall touches it).

    Parameters
    ----------
    p0, p1 : numpy.ndarray, shape (..., 2)
    q0, q1 : numpy.ndarray, shape (..., 2), broadcast against ``p0``
    t_max : float or numpy.ndarray
        Part of the first segment that counts (``< 1`` leaves its end, a grip on a wall, out).

    Returns
    -------
    numpy.ndarray of bool, the broadcast shape
    """
    r = p1 - p0
    s = q1 - q0
    d = q0 - p0
    den = _cross2(r[..., 0], r[..., 1], s[..., 0], s[..., 1])
    scale = np.abs(r[..., 0]) + np.abs(r[..., 1]) + np.abs(s[..., 0]) + np.abs(s[..., 1])
    ok = np.abs(den) > eps * scale * scale
    with np.errstate(divide="ignore", invalid="ignore"):
        t = _cross2(d[..., 0], d[..., 1], s[..., 0], s[..., 1]) / den
        u = _cross2(d[..., 0], d[..., 1], r[..., 0], r[..., 1]) / den
    return ok & (t >= 0.0) & (t <= t_max) & (u >= 0.0) & (u <= 1.0)


def through_body_reference(shoulders, half, dbx, dby) -> np.ndarray:
    """NumPy twin of :func:`reachbot.planning._geometry.through_body`, vectorised: whether booms
    from ``shoulders`` (shape (m, 2), body frame, m) along the body-frame vectors
    ``(dbx, dby)`` (shoulder to tip, m, shape (K, m) each) pass through the open body rectangle
    ``|x| < half[0], |y| < half[1]``; shape (K, m) bool."""
    sh = np.asarray(shoulders, float).reshape(-1, 2)
    hx, hy = half
    lo = np.zeros(np.shape(dbx))
    hi = np.ones(np.shape(dbx))
    out = np.ones(np.shape(dbx), bool)
    for k, (d, h) in enumerate(((dbx, hx), (dby, hy))):
        s0 = sh[:, k]
        flat = d == 0.0
        out &= ~(flat & ~(np.abs(s0) < h))      # parallel to the slab and not inside it
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = (-h - s0) / d
            t2 = (h - s0) / d
        lo = np.where(flat, lo, np.maximum(lo, np.minimum(t1, t2)))
        hi = np.where(flat, hi, np.minimum(hi, np.maximum(t1, t2)))
    inside = (np.abs(sh[:, 0]) < hx) & (np.abs(sh[:, 1]) < hy)
    return out & (lo < hi) & ~inside


class PlanarStanceModel:
    """The planar robot of a scenario in its world, as the planner sees it: any boom count of
    the scenario (``robot.shoulders()``), the body rectangle ``robot.body_size``.

    Parameters
    ----------
    scenario : reachbot.scenario.Scenario
    reach_margin : float
        m kept from both ends of the boom length range at every planned pose: room for the
        body's tracking error and for its drift while a boom swings (a plan with 5 cm let a
        holding boom leave its range in a generated cave).
    headings : sequence of float
        Body headings (rad) tried for transition poses, added to the start heading.
    grid : int
        Candidate positions per axis in the box that the reach discs leave.
    clearance : float
        m of a boom next to its grip, and of an end-effector path next to its ends, where
        meeting a wall does not count (anchors given a little inside or off the wall line).
    design_load : float or None
        Tension (N) each holding boom is assumed to pull with when grips are judged: default the
        prismatic force limit, the most the clipped controller commands.

    Attributes
    ----------
    n_booms : int
    corners : numpy.ndarray, shape (n_booms, 2)
        The booms' shoulders, body frame, m (:meth:`reachbot.scenario.schema.RobotConfig.
        shoulders`; the four body corners by default).
    outline : numpy.ndarray, shape (4, 2)
        The body rectangle's corners, body frame, m, counter-clockwise.
    anchors : numpy.ndarray, shape (N, 2)
    normals : numpy.ndarray, shape (N, 2)
        Unit wall normals of the anchors, out of the wall towards the start position.
    strength : numpy.ndarray, shape (N, 4) or None
        ``world.anchor_strength`` rows ``(mu_n, sigma_n, mu_t, sigma_t)``, N.
    """

    pose_size = 3
    reasons = REASONS
    #: States the bounded optimal search of ``search="auto"`` may expand (about 1 s here; the
    #: small worlds of the tests need at most a few hundred).
    auto_optimal_states = 1_000

    def __init__(self, scenario, reach_margin: float = 0.1, headings=(0.0, -0.15, 0.15, -0.3, 0.3),
                 grid: int = 9, design_load: float | None = None,
                 max_command_ratio: float = MAX_COMMAND_RATIO, clearance: float = 0.05):
        robot = scenario.robot
        self.scenario = scenario
        self.outline = body_corners(*robot.body_size)
        self.corners = np.ascontiguousarray(robot.shoulders(), dtype=float)
        self.n_booms = len(self.corners)
        self._all = tuple(range(self.n_booms))
        # half length and width of the body rectangle (exactly the outline's coordinates)
        self._half = np.abs(self.outline).max(axis=0)
        self.anchors = np.asarray(scenario.world.anchors, float).reshape(-1, 2)
        walls = np.asarray(scenario.world.walls, float).reshape(-1, 2, 2)
        self.walls = walls[np.hypot(*(walls[:, 1] - walls[:, 0]).T) > 0.0]
        self.b_min = float(robot.boom_min_length) + reach_margin
        self.b_max = float(robot.boom_max_length) - reach_margin
        self.force_limit = float(robot.prismatic_force_limit)
        self.torque_limit = float(robot.revolute_torque_limit)
        self.design_load = self.force_limit if design_load is None else float(design_load)
        self.step = float(scenario.planner.step)
        self.angle_step = float(scenario.planner.angle_step)
        start = np.asarray(scenario.start.body, float)
        self.headings = tuple(sorted({round(float(start[2]) + h, 6) for h in headings},
                                     key=lambda h: (abs(h - start[2]), h)))
        self.grid = int(grid)
        self.clearance = float(clearance)
        self._empty = np.empty(0)
        self._headings = np.asarray(self.headings, float)
        ctl = scenario.controller
        self.max_command_ratio = float(max_command_ratio)
        self.check_commands = ctl.distribution == "pinv"
        self._gain = np.array([robot.body_mass, robot.body_mass, robot.inertia]) * np.asarray(
            ctl.body_kp, float)
        self.normals = (anchor_normals(self.walls, self.anchors, start[:2]) if len(self.walls)
                        else np.tile([0.0, 1.0], (len(self.anchors), 1)))
        st = scenario.world.anchor_strength
        self.strength = None if st is None else np.asarray(st, float).reshape(-1, 4)
        self._mu_n = self._empty if st is None else self.strength[:, 0].copy()
        self._mu_t = self._empty if st is None else self.strength[:, 2].copy()
        #: m: a boom's reach plus the farthest shoulder from the body centre (one move carries
        #: an anchor at most twice this far)
        self.reach_radius = self.b_max + float(np.max(np.linalg.norm(self.corners, axis=1)))

    # --- the goal ---------------------------------------------------------------------------
    #: Most grid nodes of :meth:`goal_free_space` (its spacing grows to stay within it; past
    #: half the body's half width the connectivity test is left out).
    free_space_nodes = 120_000

    def grippable(self, points, slack: float = 0.0) -> np.ndarray:
        """Which anchors a body centred at each point could hold, shape (K, N) bool: within
        :attr:`reach_radius` (plus ``slack``), on the side its wall faces (:attr:`normals`,
        within the shoulder offset and ``slack``), and with the line from the point to the
        anchor through no wall (the last ``clearance`` at the grip excepted)."""
        pts = np.asarray(points, float).reshape(-1, 2)
        a = self.anchors
        d = a[None] - pts[:, None]                                     # (K, N, 2)
        dist = np.hypot(d[..., 0], d[..., 1])
        off = float(np.max(np.linalg.norm(self.corners, axis=1))) + slack
        ok = (dist <= self.reach_radius + slack) & (
            -np.einsum("kni,ni->kn", d, self.normals) > -off)
        if len(self.walls) and ok.any():
            k, n = np.nonzero(ok)
            keep = 1.0 - self.clearance / np.maximum(dist[k, n], 1e-9)
            hit = np.zeros(len(k), bool)
            for w0, w1 in self.walls:
                hit |= segments_cross(pts[k], a[n], w0[None], w1[None], keep)
            ok[k[hit], n[hit]] = False
        return ok

    def goal_free_space(self, start, goal) -> str | None:
        """Why the body cannot be at ``goal`` (None: it may be), from necessary conditions.

        1. At the goal, at least ``n_booms`` anchors are grippable (:meth:`grippable`).
        2. The body centre never crosses a wall (every body path is checked against them) and
           is always held by every boom, so the goal lies in the start's connected region of a
           grid (spacing at most half the body's half width, so that every passage the body fits
           through keeps grid nodes within its clearance) whose nodes have ``n_booms``
           grippable anchors (within the spacing) and whose links cross no wall.

        Returns
        -------
        str or None
            One phrase: why the goal is outside the free space.
        """
        g = np.asarray(goal, float)[:2]
        n = self.n_booms
        have = int(self.grippable(g[None]).sum())
        if have < n:
            return (f"it is outside the free space: {have} anchor(s) could be gripped from it "
                    f"(within reach, from its wall's free side, no boom through a wall) and the "
                    f"{n} booms need {n}")
        r = float(np.min(self._half))
        lo = self.anchors.min(axis=0) - self.reach_radius
        hi = self.anchors.max(axis=0) + self.reach_radius
        area = float(np.prod(hi - lo))
        h = max(0.5 * r, math.sqrt(area / self.free_space_nodes))
        if not h <= 0.5 * r:
            return None
        nx, ny = (int(math.ceil(v)) + 1 for v in (hi - lo) / h)
        gx, gy = np.meshgrid(lo[0] + h * np.arange(nx), lo[1] + h * np.arange(ny), indexing="ij")
        nodes = np.stack([gx.ravel(), gy.ravel()], 1)
        near = np.zeros(len(nodes), bool)
        for part in np.array_split(np.arange(len(nodes)), max(1, len(nodes) // 4000)):
            d2 = ((nodes[part, None] - self.anchors[None]) ** 2).sum(-1)
            near[part] = (d2 <= (self.reach_radius + h) ** 2).sum(1) >= n
        idx = np.flatnonzero(near)
        allowed = np.zeros(len(nodes), bool)
        for part in np.array_split(idx, max(1, len(idx) // 4000)):
            allowed[part] = self.grippable(nodes[part], slack=h).sum(1) >= n
        # links to the right and up between allowed nodes, through no wall
        ids = np.arange(len(nodes)).reshape(nx, ny)
        links = np.concatenate([np.stack([ids[:-1].ravel(), ids[1:].ravel()], 1),
                                np.stack([ids[:, :-1].ravel(), ids[:, 1:].ravel()], 1)])
        links = links[allowed[links[:, 0]] & allowed[links[:, 1]]]
        if len(self.walls):
            cut = np.zeros(len(links), bool)
            for w0, w1 in self.walls:
                cut |= segments_cross(nodes[links[:, 0]], nodes[links[:, 1]], w0[None], w1[None])
            links = links[~cut]
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components

        m = len(nodes)
        graph = coo_matrix((np.ones(len(links)), (links[:, 0], links[:, 1])), shape=(m, m))
        _, label = connected_components(graph, directed=False)

        def around(p):
            """Allowed nodes of the grid cell around ``p`` seen from ``p`` through no wall."""
            i0 = np.clip(np.floor((p - lo) / h).astype(int), 0, [nx - 2, ny - 2])
            cell = [ids[i0[0] + a, i0[1] + b] for a in (0, 1) for b in (0, 1)]
            cell = [c for c in cell if allowed[c]]
            if len(self.walls):
                cell = [c for c in cell if not np.any(segments_cross(
                    p, nodes[c], self.walls[:, 0], self.walls[:, 1]))]
            return {int(label[c]) for c in cell}

        s = np.asarray(start, float)[:2]
        from_start, at_goal = around(s), around(g)
        if not from_start or not at_goal:
            return None          # the grid cannot tell: no refusal
        if from_start & at_goal:
            return None
        return ("it is outside the free space: no path from the start keeps the body inside "
                "the walls and within reach of enough anchors to hold it")

    # --- geometry ---------------------------------------------------------------------------
    def shoulders(self, poses, points=None) -> np.ndarray:
        """Shoulder positions at body poses: shape (K, n_booms, 2), m (``C_w``); with
        ``points`` (shape (m, 2), body frame, such as :attr:`outline`), those points instead."""
        p = np.asarray(poses, float).reshape(-1, 3)
        b = self.corners if points is None else points
        c, s = np.cos(p[:, 2:3]), np.sin(p[:, 2:3])
        x = p[:, 0:1] + c * b[:, 0] - s * b[:, 1]
        y = p[:, 1:2] + s * b[:, 0] + c * b[:, 1]
        return np.stack([x, y], axis=-1)

    def check_poses(self, booms, anchor_ids, poses) -> np.ndarray:
        """Reason codes of :meth:`check_poses_reference`, compiled
        (:func:`reachbot.planning._geometry.pose_codes`)."""
        booms = list(booms)
        ids = list(anchor_ids)
        p = np.ascontiguousarray(np.asarray(poses, float).reshape(-1, 3))
        return geo.pose_codes(p, self.corners[booms], self._half, self.anchors[ids],
                              self.outline, self.walls, self.b_min, self.b_max, self.clearance,
                              *self._grip_args(ids))

    def move_candidates(self, stance, boom, anchor):
        """Candidate transition poses of boom ``boom`` moving from ``stance`` to ``anchor`` and
        their reason codes: the poses of :meth:`candidate_poses` for every boom and the moving
        boom on its new anchor, and per pose the code of :meth:`check_poses` for every boom on
        ``stance`` or, where that is OK, on the new stance (both checks in one compiled call:
        :func:`reachbot.planning._geometry.move_codes`).

        Returns
        -------
        (numpy.ndarray, numpy.ndarray, None)
            Poses, shape (K, 3), and reason codes, shape (K,); no qualities (the planner asks
            :meth:`move_quality` for the poses that pass).
        """
        ids = list(stance)
        ids.append(anchor)
        cand = self.candidate_poses(self._all + (boom,), ids)
        if len(cand) == 0:
            return cand, np.zeros(0, np.int64), None
        return cand, geo.move_codes(cand, np.asarray(stance, np.int64), int(boom), int(anchor),
                                    self.corners, self._half, self.outline, self.anchors,
                                    self.walls, self.b_min, self.b_max, self.clearance,
                                    self.normals, self._mu_n, self._mu_t,
                                    self.design_load), None

    def _grip_args(self, ids):
        if self.strength is None:
            return self.normals[ids], self._empty, self._empty, self.design_load
        st = self.strength[ids]
        return self.normals[ids], st[:, 0].copy(), st[:, 2].copy(), self.design_load

    def check_poses_reference(self, booms, anchor_ids, poses) -> np.ndarray:
        """Why booms ``booms`` cannot hold anchors ``anchor_ids`` at each pose (0: they can).

        Tested in order (the first failure is the code): length within
        ``[boom_min_length, boom_max_length]`` less the reach margin; no boom through the body
        rectangle (:func:`reachbot.planning._geometry.through_body`); no two booms crossing; no
        boom through a wall (its grip end on the wall excluded); no body edge through a wall;
        each grip holding the design load at its mean strength.

        Parameters
        ----------
        booms : sequence of int, length m
        anchor_ids : sequence of int, length m
            Anchor held by each of those booms.
        poses : array_like, shape (K, 3)

        Returns
        -------
        numpy.ndarray of int64, shape (K,)
            Reason codes (:data:`REASONS`).
        """
        booms = list(booms)
        p = np.asarray(poses, float).reshape(-1, 3)
        sh = self.shoulders(p)[:, booms]                       # (K, m, 2)
        a = self.anchors[list(anchor_ids)][None]               # (1, m, 2)
        d = a - sh
        length = np.hypot(d[..., 0], d[..., 1])                # (K, m)
        code = np.zeros(len(p), np.int64)

        def mark(bad, reason):
            code[(code == 0) & bad] = reason

        mark(np.any(length > self.b_max, axis=1), TOO_LONG)
        mark(np.any(length < self.b_min, axis=1), TOO_SHORT)
        c, s = np.cos(p[:, 2:3]), np.sin(p[:, 2:3])
        dbx = c * d[..., 0] + s * d[..., 1]                    # boom direction, body frame
        dby = -s * d[..., 0] + c * d[..., 1]
        inward = through_body_reference(self.corners[booms], self._half, dbx, dby)
        mark(np.any(inward, axis=1), THROUGH_BODY)
        m = len(booms)
        for i in range(m):
            for j in range(i + 1, m):
                mark(segments_cross(sh[:, i], a[:, i], sh[:, j], a[:, j]), CROSSING)
        if len(self.walls):
            w0 = self.walls[None, None, :, 0]
            w1 = self.walls[None, None, :, 1]
            keep = 1.0 - self.clearance / np.maximum(length, 1e-9)   # next to the grip
            hit = segments_cross(sh[:, :, None], a[:, :, None], w0, w1, keep[..., None])
            mark(np.any(hit, axis=(1, 2)), THROUGH_WALL)
            allsh = self.shoulders(p, self.outline)
            nxt = np.roll(allsh, -1, axis=1)
            edge = segments_cross(allsh[:, :, None], nxt[:, :, None], w0, w1)
            mark(np.any(edge, axis=(1, 2)), BODY_IN_WALL)
        if self.strength is not None:
            util = self.grip_utilisation(booms, anchor_ids, p)
            mark(np.any(util > 1.0, axis=1), GRIP)
        return code

    def _grip_loads(self, booms, anchor_ids, poses):
        """Pull-out (normal) and transverse loads (N) of the design tension on each grip."""
        sh = self.shoulders(poses)[:, list(booms)]
        ids = list(anchor_ids)
        d = self.anchors[ids][None] - sh
        u = d / np.hypot(d[..., 0], d[..., 1])[..., None]    # shoulder -> anchor
        n = self.normals[ids][None]
        # the boom pulls its grip towards the shoulder: force -T u on the anchor
        load_n = self.design_load * np.maximum(0.0, -np.sum(u * n, axis=-1))
        load_t = self.design_load * np.abs(u[..., 0] * n[..., 1] - u[..., 1] * n[..., 0])
        return load_n, load_t

    def grip_utilisation(self, booms, anchor_ids, poses) -> np.ndarray:
        """``sqrt((p / mu_n)^2 + (x_t / mu_t)^2)`` of the design load per grip, shape (K, m)
        (the ellipsoidal limit of :func:`reachbot.model.gripper.strength_utilisation` at the mean
        strengths); zeros without a strength model."""
        p = np.asarray(poses, float).reshape(-1, 3)
        if self.strength is None:
            return np.zeros((len(p), len(list(booms))))
        ln, lt = self._grip_loads(booms, anchor_ids, p)
        st = self.strength[list(anchor_ids)]
        return np.hypot(ln / st[:, 0], lt / st[:, 2])

    def hold_risk(self, booms, anchor_ids, poses) -> np.ndarray:
        """``-sum log P(grip holds the design load)`` over the grips, shape (K,) (nats; zero
        without a strength model): :func:`reachbot.model.stance_quality.grip_risk`."""
        p = np.asarray(poses, float).reshape(-1, 3)
        if self.strength is None:
            return np.zeros(len(p))
        ln, lt = self._grip_loads(booms, anchor_ids, p)
        return grip_risk(ln, lt, self.strength[list(anchor_ids)])

    def hold_quality(self, booms, anchor_ids, poses) -> np.ndarray:
        """Wrench capability (N, length scale 1 m) of the booms holding their anchors at each
        pose within the actuator limits: :func:`reachbot.model.stance_quality.wrench_capabilities`."""
        return wrench_capabilities(poses, self.corners[list(booms)], self.anchors[list(anchor_ids)],
                                   self.force_limit, self.torque_limit)

    def stance_quality(self, stance, poses) -> np.ndarray:
        """Quality of every boom holding ``stance`` at each pose: :meth:`hold_quality` and, with
        the paper's ``pinv`` distribution, no more than :meth:`pinv_capability`; shape (K,), N."""
        q = self.hold_quality(self._all, stance, poses)
        if self.check_commands:
            q = np.minimum(q, self.pinv_capability(stance, poses))
        return q

    def move_quality(self, boom, stance, new, poses) -> np.ndarray:
        """Quality of transition poses for boom ``boom`` moving from ``stance`` to ``new``: the
        wrench capability of the holding booms (:meth:`hold_quality`) and, with the paper's
        ``pinv`` distribution, no more than :meth:`pinv_capability` of either stance (every
        boom); compiled (:func:`reachbot.planning._geometry.move_quality`), shape (K,), N."""
        holding = [i for i in self._all if i != boom]
        return geo.move_quality(np.ascontiguousarray(np.asarray(poses, float).reshape(-1, 3)),
                                self.corners[holding], self.anchors[[stance[i] for i in holding]],
                                self.corners, self.anchors[list(stance)], self.anchors[list(new)],
                                self.force_limit, self.torque_limit, 1.0, self.check_commands)

    def candidate_poses(self, booms, anchor_ids) -> np.ndarray:
        """Body poses where every boom of ``booms`` might reach its anchor, shape (K, 3).

        For each heading of :attr:`headings` the positions lie on a ``grid x grid`` lattice in
        the box of the intersection of the reach discs (boom ``i`` on anchor ``a`` puts the body
        within ``b_max`` of ``a - R(phi) c_i``), rounded to 0.1 mm, inside every disc
        (compiled: :func:`reachbot.planning._geometry.reach_candidates`; this method's NumPy
        body is :meth:`candidate_poses_reference`).
        """
        return np.round(geo.reach_candidates(self.corners[list(booms)],
                                             self.anchors[list(anchor_ids)], self._headings,
                                             self.b_max, self.grid), 4)

    def candidate_poses_reference(self, booms, anchor_ids) -> np.ndarray:
        """NumPy twin of :meth:`candidate_poses`."""
        out = []
        a = self.anchors[list(anchor_ids)]
        c = self.corners[list(booms)]
        k = np.linspace(0.0, 1.0, self.grid)
        for phi in self.headings:
            cs, sn = math.cos(phi), math.sin(phi)
            centre = a - np.stack([cs * c[:, 0] - sn * c[:, 1], sn * c[:, 0] + cs * c[:, 1]], 1)
            lo = np.max(centre - self.b_max, axis=0)
            hi = np.min(centre + self.b_max, axis=0)
            if np.any(lo > hi):
                continue
            gx, gy = np.meshgrid(lo[0] + k * (hi[0] - lo[0]), lo[1] + k * (hi[1] - lo[1]))
            xy = np.round(np.stack([gx.ravel(), gy.ravel()], 1), 4)
            inside = np.all(np.hypot(*(xy[:, None, :] - centre[None]).transpose(2, 0, 1))
                            <= self.b_max, axis=1)
            xy = xy[inside]
            out.append(np.column_stack([xy, np.full(len(xy), phi)]))
        return np.concatenate(out) if out else np.empty((0, 3))

    def goal_poses(self, goal) -> np.ndarray:
        """Poses to try at the goal: ``(x, y, phi)`` as given, or one per heading."""
        g = np.asarray(goal, float)
        if len(g) >= 3:
            return g[None, :3]
        return np.array([[g[0], g[1], h] for h in self.headings])

    def path_poses(self, start, end) -> np.ndarray:
        """Poses along the straight body path, no farther apart than ``planner.step`` (m) and
        ``planner.angle_step`` (rad), both ends included; shape (K, 3)."""
        s = np.asarray(start, float)
        e = np.asarray(end, float)
        dphi = wrap_angle(e[2] - s[2])
        n = max(1, int(math.ceil(max(math.hypot(e[0] - s[0], e[1] - s[1]) / self.step,
                                     abs(dphi) / self.angle_step) - 1e-9)))
        k = np.linspace(0.0, 1.0, n + 1)[:, None]
        pts = s + k * np.array([e[0] - s[0], e[1] - s[1], dphi])
        pts[-1] = e
        return pts

    def body_path_reason(self, anchor_ids, start, end) -> int:
        """Why the body cannot move straight from ``start`` to ``end`` while every boom holds
        ``anchor_ids`` (0: it can): :meth:`body_path_reason_reference`, compiled
        (:func:`reachbot.planning._geometry.path_code`)."""
        ids = list(anchor_ids)
        return int(geo.path_code(
            np.asarray(start, float), np.asarray(end, float), self.step, self.angle_step,
            self.corners, self._half, self.anchors[ids], self.outline, self.walls, self.b_min,
            self.b_max, self.clearance, *self._grip_args(ids), self._gain, self.force_limit,
            self.torque_limit, self.max_command_ratio if self.check_commands else 0.0))

    def body_path_reason_reference(self, anchor_ids, start, end) -> int:
        """Why the body cannot move straight from ``start`` to ``end`` while every boom holds
        ``anchor_ids`` (0: it can), in NumPy: the centre's path against the walls; every pose of
        :meth:`path_poses` (:meth:`check_poses_reference`); with the paper's ``pinv``
        distribution, one step's wrench ``diag(m, m, I) K_P step`` asks no more than
        ``max_command_ratio`` times the limits at any of them (:meth:`command_ratio`)."""
        if len(self.walls) and np.any(segments_cross(
                np.asarray(start, float)[:2], np.asarray(end, float)[:2],
                self.walls[:, 0], self.walls[:, 1])):
            return BODY_IN_WALL
        poses = self.path_poses(start, end)
        codes = self.check_poses_reference(self._all, anchor_ids, poses)
        bad = codes[codes != 0]
        if len(bad):
            return int(bad[0])
        if self.check_commands:
            step = poses[1] - poses[0]
            step[2] = wrap_angle(step[2])
            if np.max(self.command_ratio(anchor_ids, poses, self._gain * step)) \
                    > self.max_command_ratio:
                return COMMAND
        return OK

    def pinv_efforts(self, anchor_ids, poses) -> np.ndarray:
        """The linear map from a commanded body wrench to the joint efforts of the paper's
        ``pinv`` distribution, per pose, each row divided by its actuator limit.

        The controller maps a body wrench ``w`` to contact forces ``x = H^+ w``
        (:func:`reachbot.model.statics.grasp_map`) and to joint efforts ``tau_i = J_i^T x_i``:
        prismatic ``u_i . x_i`` and revolute ``b_i u_perp_i . x_i``.

        Parameters
        ----------
        anchor_ids : sequence of int, length n_booms
            The stance: the anchor of every boom.
        poses : array_like, shape (K, 3)

        Returns
        -------
        numpy.ndarray, shape (K, 2 n_booms, 3)
            Rows ``f_i / F`` (one per boom) then ``tau_i / T``, per unit of ``(f_x, f_y, m_z)``.
        """
        p = np.asarray(poses, float).reshape(-1, 3)
        g = self.anchors[list(anchor_ids)]
        n = len(g)
        r = g[None] - p[:, None, :2]                                  # (K, n, 2)
        h = np.zeros((len(p), 3, 2 * n))
        h[:, 0, 0::2] = 1.0
        h[:, 1, 1::2] = 1.0
        h[:, 2, 0::2] = -r[..., 1]
        h[:, 2, 1::2] = r[..., 0]
        hp = np.linalg.pinv(h).reshape(len(p), n, 2, 3)              # x_i = hp[:, i] @ w
        if n != self.n_booms:
            raise ValueError(f"pinv_efforts needs the anchors of all {self.n_booms} booms "
                             f"(got {n})")
        d = g[None] - self.shoulders(p)
        b = np.hypot(d[..., 0], d[..., 1])
        u = d / b[..., None]
        f = np.einsum("kic,kicw->kiw", u, hp) / self.force_limit
        up = np.stack([-u[..., 1], u[..., 0]], -1)
        tau = b[..., None] * np.einsum("kic,kicw->kiw", up, hp) / self.torque_limit
        return np.concatenate([f, tau], axis=1)

    def command_ratio(self, anchor_ids, poses, wrench) -> np.ndarray:
        """``max_i max(|f_i| / F, |tau_i| / T)`` of the ``pinv`` distribution of ``wrench``
        (shape (3,), N and N m) at each pose: shape (K,) (:meth:`pinv_efforts`)."""
        e = self.pinv_efforts(anchor_ids, poses) @ np.asarray(wrench, float)
        return np.max(np.abs(e), axis=1)

    def pinv_capability(self, anchor_ids, poses) -> np.ndarray:
        """Radius (N, length scale 1 m) of the largest ball of body wrenches whose ``pinv``
        distribution stays within the actuator limits: ``1 / max_i |E_i|`` over the rows of
        :meth:`pinv_efforts`; shape (K,)."""
        e = self.pinv_efforts(anchor_ids, poses)
        return 1.0 / np.max(np.linalg.norm(e, axis=2), axis=1)

    def distribution_fos(self, anchor_ids, poses, wrenches, mask=None) -> np.ndarray:
        """Least boom factor of safety of the controller's own distribution, per pose.

        At each pose, each wrench ``w`` (body frame-free: ``(f_x, f_y, m_z)`` in ``C_w``, N and
        N m) is shared among the anchored booms by the scenario's distribution
        (``controller.distribution``, :func:`reachbot.control.distribution.anchored_efforts`
        with :func:`reachbot.simulation.model.scenario_distribution_settings`), the efforts
        clipped to the actuator limits where the controller clips, and each boom's tension
        ``-f_b`` and lateral load ``-tau / b`` (as the simulator logs them) judged by
        :func:`reachbot.model.structure.boom_fos`.

        Parameters
        ----------
        anchor_ids : sequence of int, length n_booms
        poses : array_like, shape (K, 3)
        wrenches : array_like, shape (W, 3)
        mask : array_like of bool, shape (n_booms,), optional
            The anchored booms (default all).

        Returns
        -------
        numpy.ndarray, shape (K,)
            The least factor over the booms and wrenches (``inf`` where nothing is loaded).
        """
        from reachbot.control.distribution import anchored_efforts
        from reachbot.control.methods import METHODS
        from reachbot.model.structure import boom_fos
        from reachbot.simulation.model import scenario_distribution_settings

        sc = self.scenario
        ctl = sc.controller
        method = METHODS[ctl.distribution]
        settings = None if ctl.distribution == "pinv" else scenario_distribution_settings(sc)
        args = sc.robot.boom.section().fos_args()
        n = self.n_booms
        grips = np.ascontiguousarray(self.anchors[list(anchor_ids)])
        normals = np.ascontiguousarray(self.normals[list(anchor_ids)])
        mask = np.ones(n, bool) if mask is None else np.asarray(mask, bool)
        r, u, x, eff = (np.zeros((n, 2)) for _ in range(4))
        b = np.zeros(n)
        p = np.asarray(poses, float).reshape(-1, 3)
        lim = np.array([self.force_limit, self.torque_limit]) if ctl.clip else None
        out = np.full(len(p), math.inf)
        for k, pose in enumerate(p):
            c, sn = math.cos(pose[2]), math.sin(pose[2])
            sh = self.shoulders(pose)[0]
            length = np.hypot(*(grips - sh).T)
            for w in np.asarray(wrenches, float).reshape(-1, 3):
                eff[:] = 0.0
                anchored_efforts(method, pose, c, sn, self.corners, grips, mask, normals,
                                 settings, float(w[0]), float(w[1]), float(w[2]), r, u, b, x,
                                 eff)
                e = np.clip(eff, -lim, lim) if lim is not None else eff
                for i in np.flatnonzero(mask):
                    f, _ = boom_fos(float(length[i]), float(-e[i, 0]),
                                    float(-e[i, 1] / length[i]), *args)
                    out[k] = min(out[k], f)
        return out

    def path_fos(self, anchor_ids, start, end, moving: int | None = None) -> float:
        """Least factor of safety (:meth:`distribution_fos`) of a stance carrying the body
        straight from ``start`` to ``end`` and then holding it there while boom ``moving``
        (if any) moves: along the path (:meth:`path_poses`), the wrench of one intermediate
        target's step, ``diag(m, m, I) K_P step``, either way (the controller's command at a
        target switch, as :meth:`body_path_reason` judges it); at ``end``, the zero wrench on
        the booms that hold while ``moving`` moves."""
        poses = self.path_poses(start, end)
        least = math.inf
        if len(poses) > 1:
            step = poses[1] - poses[0]
            step[2] = wrap_angle(step[2])
            w = self._gain * step
            least = float(np.min(self.distribution_fos(anchor_ids, poses, np.stack([w, -w]))))
        mask = np.ones(self.n_booms, bool)
        if moving is not None:
            mask[moving] = False
        hold = float(self.distribution_fos(anchor_ids, poses[-1:], np.zeros((1, 3)), mask)[0])
        return min(least, hold)

    def move_fos(self, stance, boom, new_anchor, pose) -> float:
        """Least factor of safety of boom ``boom`` itself along its end-effector move from its
        anchor in ``stance`` to ``new_anchor`` with the body at ``pose``: at each intermediate
        target of the straight tip path (pieces no longer than ``planner.step``, as the run's
        targets), the switch command of the paper's PD law on ``(b, theta)``
        (:func:`reachbot.control.end_effector.pd_efforts` at rest: ``K_P`` times the step to
        the next target), clipped where the controller clips and held to ``qp``'s strength
        rows with that distribution (:func:`reachbot.control.distribution.free_boom_efforts`,
        as the loop does), judged by :func:`reachbot.model.structure.boom_fos` at the boom's
        length (tension ``-f_b``, lateral load ``-tau / b``, as the run logs them). The holding
        booms' share of its reaction is left out."""
        from reachbot.control.distribution import free_boom_efforts
        from reachbot.control.methods import METHODS
        from reachbot.model.structure import boom_fos
        from reachbot.simulation.model import scenario_distribution_settings

        sc = self.scenario
        ctl = sc.controller
        args = sc.robot.boom.section().fos_args()
        a0, a1 = self.anchors[stance[boom]], self.anchors[new_anchor]
        n = max(1, int(math.ceil(math.hypot(*(a1 - a0)) / self.step - 1e-9)))
        tips = a0 + np.linspace(0.0, 1.0, n + 1)[:, None] * (a1 - a0)
        d = tips - self.shoulders(np.asarray(pose, float))[0][boom]
        b = np.hypot(d[:, 0], d[:, 1])
        th = np.arctan2(d[:, 1], d[:, 0])
        kp = np.asarray(ctl.ee_kp, float)
        f = kp[0] * np.diff(b)
        tau = kp[1] * ((np.diff(th) + math.pi) % (2.0 * math.pi) - math.pi)
        if ctl.clip:
            f = np.clip(f, -self.force_limit, self.force_limit)
            tau = np.clip(tau, -self.torque_limit, self.torque_limit)
        method = METHODS[ctl.distribution]
        settings = None if ctl.distribution == "pinv" else scenario_distribution_settings(sc)
        least = math.inf
        for k in range(n):
            # qp holds the free boom to its strength rows, as the loop does
            fk, tk, _ = free_boom_efforts(method, settings, float(b[k]), float(f[k]),
                                          float(tau[k]))
            least = min(least, boom_fos(float(b[k]), -fk, -tk / float(b[k]), *args)[0])
        return least

    def stance_facts(self, stance, pose, next_move, end) -> dict:
        """The planar quantities of a planned stance (:attr:`reachbot.planning.result.
        PlanResult.stances`): ``hold_capability`` (:meth:`hold_quality` of the booms that hold
        while ``next_move``'s boom moves, at its transition pose; every boom at ``pose`` for
        the last stance), ``wrench_capability`` and ``least_task_wrench`` (every boom at
        ``pose``, N: :func:`reachbot.model.stance_quality.wrench_capability`,
        :func:`~reachbot.model.stance_quality.least_task_wrench`), ``grip_probability`` (None
        without a strength model) and ``least_fos`` (the least of :meth:`path_fos` from
        ``pose`` to ``end`` and :meth:`move_fos` of ``next_move``; None where no boom is
        loaded).

        Parameters
        ----------
        stance : tuple of int
        pose : array_like, shape (3,)
            Where the stance is taken, ``(x, y, phi)``, m and rad.
        next_move : reachbot.planning.planner.Move or None
            The move out of the stance (None for the last).
        end : array_like, shape (3,)
            The pose the stance carries the body to: ``next_move``'s, or the goal pose.
        """
        from reachbot.model.stance_quality import least_task_wrench, wrench_capability

        grips = self.anchors[list(stance)]
        hold_pose = next_move.pose if next_move is not None else pose
        holding = [i for i in self._all if next_move is None or i != next_move.boom]
        hold_cap = float(self.hold_quality(holding, [stance[i] for i in holding],
                                           np.asarray(hold_pose)[None])[0])
        risk = float(self.hold_risk(self._all, stance, np.asarray(pose)[None])[0])
        fos = self.path_fos(stance, pose, end, None if next_move is None else next_move.boom)
        if next_move is not None:
            fos = min(fos, self.move_fos(stance, next_move.boom, next_move.anchor,
                                         next_move.pose))
        task, _ = least_task_wrench(pose, self.corners, grips, self.force_limit)
        return {"hold_capability": hold_cap,
                "wrench_capability": float(wrench_capability(
                    pose, self.corners, grips, self.force_limit, self.torque_limit)),
                "least_task_wrench": float(task),
                "grip_probability": None if self.strength is None else math.exp(-risk),
                "least_fos": float(fos) if math.isfinite(fos) else None}

    def tip_path_reason(self, stance, boom, new_anchor, pose) -> int:
        """:meth:`tip_path_reason_reference`, compiled (:func:`reachbot.planning._geometry.
        tip_code`)."""
        return int(geo.tip_code(self.anchors[stance[boom]], self.anchors[new_anchor],
                                np.asarray(pose, float), int(boom), self.corners, self._half,
                                self.anchors[list(stance)], self.walls, self.b_min, self.b_max,
                                self.clearance, self.step))

    def tip_path_reason_reference(self, stance, boom, new_anchor, pose) -> int:
        """Why boom ``boom`` cannot carry its end-effector straight from its anchor in
        ``stance`` to ``new_anchor`` with the body at ``pose`` (0: it can): the path itself
        through a wall, and, at points along it no farther apart than ``planner.step``, the
        moving boom's length, not through the body, and no crossing with the other booms or a
        wall."""
        a0 = self.anchors[stance[boom]]
        a1 = self.anchors[new_anchor]
        if len(self.walls):
            length = math.hypot(*(a1 - a0))
            cut = min(0.5, self.clearance / max(length, 1e-9))
            keep = 1.0 - 2.0 * cut
            # both ends lie on walls: only a crossing away from them counts
            mid = segments_cross(a0 + (a1 - a0) * cut, a1,
                                 self.walls[:, 0], self.walls[:, 1], keep)
            if np.any(mid):
                return TIP_THROUGH_WALL
        n = max(2, int(math.ceil(math.hypot(*(a1 - a0)) / self.step)) + 1)
        tips = a0 + np.linspace(0.0, 1.0, n)[:, None] * (a1 - a0)
        pose = np.asarray(pose, float)
        sh = self.shoulders(pose)[0]
        d = tips - sh[boom]
        length = np.hypot(d[:, 0], d[:, 1])
        if np.any(length > self.b_max + 1e-9):
            return TOO_LONG
        if np.any(length < self.b_min - 1e-9):
            return TOO_SHORT
        c, s = math.cos(pose[2]), math.sin(pose[2])
        dbx, dby = c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]
        if np.any(through_body_reference(self.corners[[boom]], self._half,
                                         dbx[:, None], dby[:, None])):
            return THROUGH_BODY
        for j in range(self.n_booms):
            if j != boom and np.any(segments_cross(sh[boom][None], tips, sh[j][None],
                                                   self.anchors[stance[j]][None])):
                return CROSSING
        if len(self.walls):
            keep = 1.0 - self.clearance / np.maximum(length, 1e-9)
            hit = segments_cross(sh[boom][None, None], tips[:, None], self.walls[None, :, 0],
                                 self.walls[None, :, 1], keep[:, None])
            if np.any(hit):
                return THROUGH_WALL
        return OK
