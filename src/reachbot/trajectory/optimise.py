"""Time-optimal timing of the paper's paths under every actuator, structural and grip limit.

The paper tracks straight lines cut into 0.1 m targets and clips the commands at the actuator
limits. Here the same geometric paths (:func:`reachbot.planning.waypoints.waypoint_segments`: a
body waypoint's straight line, turning evenly; a move's lift-off, crossing and approach) are
kept and **timed**: each path piece is travelled rest to rest along ``q(s) = q0 + s (q1 - q0)``,
``s`` from 0 to 1, as fast as the robot's limits allow, by time-optimal path parametrisation
(TOPP by reachability analysis, Pham and Pham, IEEE T-RO 2018, the ``toppra`` library: exact
on the grid for constraints linear in ``u = s''`` and ``x = s'^2``).

**Dynamics along a piece** (``C_w``; ``u`` in 1/s^2, ``x`` in 1/s^2):

- planar body, ``q = (x, y, phi)``: ``w = M (q1 - q0) u`` with ``M = diag(m, m, I_z)``;
- 3D body, position ``p`` and attitude ``R(s) = R0 Exp(s theta e)`` (the slerp):
  ``f = m dp u - m g``, ``m_c = I_w omega_hat u + (omega_hat x I_w omega_hat) x`` with
  ``omega_hat = R0 e theta`` (the angular velocity per unit ``s'``) and ``I_w = R I R^T``;
- a move's end-effector (mass ``m_e``, tip ``p``): the force its boom pushes it with,
  ``F = m_e dp u - m_e g``; the body is held at its pose (the holding booms also carry ``F``).

**Limits.** At each grid point the demand is affine in ``(u, x)``; its cost is the use ``rho``
of :mod:`reachbot.trajectory.loads` (every joint effort, every boom's factor of safety, every
grip cone, through the controller's own force distribution). The optimiser keeps
``rho <= 1 - margin``: ``margin`` (default :data:`MARGIN`) is the share of every limit kept for
the feedback part of the computed-torque law and for noise. The feasible ``(u, x)`` set at a
grid point is found by bisection of ``rho`` along rays from rest (``u = x = 0``, which must be
feasible: the stance holds the body still): an interval of ``u`` where the demand does not
depend on ``x`` (every planar piece, 3D translations and moves), else the polygon of the rays'
ends (its edges are the rows). Speeds are bounded too (:data:`MAX_SPEED`, :data:`MAX_RATE`,
:data:`MAX_TIP_SPEED`).

**Objectives.** ``time``: least time (the TOPP optimum). ``margin``: the largest ``margin``
whose least-time traversal takes at most a given time (bisection on ``margin``). ``energy``:
the least joint energy ``integral sum |tau q_dot| dt`` within a given time, each piece given
the same factor of its least time (a second-order cone program on the same grid and rows,
solved by Clarabel: :func:`_energy_on_grid`). ``mix``: the least ``energy + w time`` (``w`` in
J/s) by the same program, the time priced instead of bounded.

The result is checked afterwards at ten times the grid's resolution by
:func:`reachbot.trajectory.check.check_plan`, from the sampled trajectory and the package's own
dynamics, not from the rows above.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: Share of every limit kept for feedback and noise (``rho <= 1 - margin``).
MARGIN = 0.2
#: m/s, rad/s and m/s: the body's speed and turn rate and the moving tip's speed.
MAX_SPEED = 0.1
MAX_RATE = 0.2
MAX_TIP_SPEED = 0.2
#: m of path per grid interval (a turn counts its radians times :data:`TURN_LENGTH`).
GRID_STEP = 0.05
TURN_LENGTH = 0.5
#: Grid points per piece, least and most.
MIN_GRID, MAX_GRID = 16, 120
#: Bisection steps on ``rho`` along a ray, and rays of a polygon (over ``x >= 0``).
BISECTION_STEPS = 18
RAYS = 9
#: Samples per grid interval when a timed piece is checked between its grid points, the rounds
#: of tightening it may take, and the use above ``1 - margin`` it tolerates.
REFINE_FACTOR = 4
REFINE_ROUNDS = 4
REFINE_TOLERANCE = 1e-3
#: Most pieces one optimisation may time (each is a TOPP over its grid).
MAX_PIECES = 2000


class TrajectoryError(RuntimeError):
    """The paths cannot be timed: a stance cannot hold the body at rest within the margin, or
    no timing meets the limits (the message says where)."""


@dataclass
class Piece:
    """One rest-to-rest piece of a waypoint's path and its timing.

    Attributes
    ----------
    waypoint : int
        1-based waypoint number.
    kind : str
        ``"body"`` or ``"end_effector"``.
    boom : int
        The moving boom (-1 for body pieces).
    stance : tuple of int
        Anchor of every boom (the moving boom's entry is its old anchor; it is not loaded).
    pose : numpy.ndarray
        Body pose at the piece's start (planar ``(x, y, phi)``, 3D ``(x, y, z, w, qx, qy,
        qz)``); the body's pose throughout a move.
    q0, q1 : numpy.ndarray
        Path coordinates at ``s = 0`` and ``1``: planar body ``(x, y, phi)``; 3D body ``(p,
        r)``, ``r`` the rotation vector from the start attitude (body frame); a tip's position.
    grid : numpy.ndarray, shape (N + 1,)
        Path parameter ``s`` of the grid.
    duration : float
        s.
    trajectory : object
        ``toppra``'s time parametrisation: ``trajectory(t, order)`` gives ``q``, ``q'``,
        ``q''`` at times ``t`` in ``[0, duration]``.
    """

    waypoint: int
    kind: str
    boom: int
    stance: tuple
    pose: np.ndarray
    q0: np.ndarray
    q1: np.ndarray
    grid: np.ndarray = field(default_factory=lambda: np.empty(0))
    duration: float = 0.0
    trajectory: object = None

    @property
    def delta(self) -> np.ndarray:
        return self.q1 - self.q0


# --- the pieces of a scenario ---------------------------------------------------------------
def pieces_of(scenario) -> list[Piece]:
    """The rest-to-rest pieces of a scenario's waypoints, in order (not yet timed)."""
    from reachbot.model.rotations import quat_conjugate, quat_multiply, quat_to_rotvec
    from reachbot.planning.waypoints import BODY, PULL, waypoint_segments

    segments, _ = waypoint_segments(scenario)
    three = scenario.dimension == 3
    d = 3 if three else 2
    if three:
        pose = np.concatenate([scenario.start.body, scenario.start.attitude]).astype(float)
    else:
        pose = np.asarray(scenario.start.body, float)
    stance = tuple(scenario.start.grasp)
    out = []
    for number, (kind, boom, anchor, start, end, grasp, corners) in enumerate(segments, 1):
        if kind == BODY:
            if three:
                rel = quat_multiply(quat_conjugate(start[3:]), end[3:])
                q0 = np.concatenate([start[:3], np.zeros(3)])
                q1 = np.concatenate([end[:3], quat_to_rotvec(rel)])
            else:
                from reachbot.model.kinematics import wrap_angle

                q0 = np.asarray(start, float).copy()
                q1 = q0 + np.array([end[0] - start[0], end[1] - start[1],
                                    wrap_angle(end[2] - start[2])])
            if np.any(q1 != q0):
                out.append(Piece(number, "body", -1, stance, np.asarray(start, float), q0, q1))
            pose = np.asarray(end, float)
        elif kind == PULL:
            continue      # a pull moves nothing: no path to time (it lasts its own duration)
        else:
            pts = np.asarray(corners, float)[:, :d]
            for a, b in zip(pts[:-1], pts[1:]):
                if np.any(a != b):
                    out.append(Piece(number, "end_effector", boom, stance, pose.copy(),
                                     a.copy(), b.copy()))
            stance = tuple(grasp)
        if len(out) > MAX_PIECES:
            raise TrajectoryError(f"waypoint: more than {MAX_PIECES} path pieces to time")
    return out


# --- the demand along a piece ---------------------------------------------------------------
class _Demand:
    """``demand(k, u, x)`` (the wrench or tip force at grid point ``k``), ``use(k, u, x)`` and
    the pose at each grid point, for one piece."""

    def __init__(self, loads, piece: Piece, grid: np.ndarray):
        from reachbot.model.rotations import quat_multiply, quat_to_matrix, rotvec_to_quat

        self.loads, self.piece = loads, piece
        three = loads.dof == 6
        dq = piece.delta
        K = len(grid)
        if piece.kind == "body":
            if three:
                m = loads.mass
                q_start = piece.pose[3:]
                R0 = quat_to_matrix(q_start)
                omega = R0 @ dq[3:]                                          # per unit s'
                self.poses = np.empty((K, 7))
                self.A = np.empty((K, 6))
                self.B = np.zeros((K, 6))
                self.C = np.zeros((K, 6))
                for k, s in enumerate(grid):
                    qa = quat_multiply(q_start, rotvec_to_quat(s * dq[3:]))
                    self.poses[k] = np.concatenate([piece.q0[:3] + s * dq[:3], qa])
                    R = quat_to_matrix(qa)
                    Iw = R @ loads.inertia @ R.T
                    self.A[k] = np.concatenate([m * dq[:3], Iw @ omega])
                    self.B[k, 3:] = np.cross(omega, Iw @ omega)
                    self.C[k, :3] = -m * loads.gravity
            else:
                M = np.array([loads.mass, loads.mass, loads.inertia])
                self.poses = piece.q0[None] + grid[:, None] * dq[None]
                self.A = np.broadcast_to(M * dq, (K, 3))
                self.B = np.zeros((K, 3))
                self.C = np.zeros((K, 3))
            self.tips = None
        else:
            me = loads.ee_mass
            self.poses = np.broadcast_to(piece.pose, (K, len(piece.pose)))
            self.tips = piece.q0[None] + grid[:, None] * dq[None]
            self.A = np.broadcast_to(me * dq, (K, len(dq)))
            self.B = np.zeros((K, len(dq)))
            self.C = np.broadcast_to(-me * loads.gravity, (K, len(dq)))
        self.x_free = not np.any(self.B)

    def use(self, k: int, u: float, x: float) -> float:
        d = self.A[k] * u + self.B[k] * x + self.C[k]
        p = self.piece
        if p.kind == "body":
            mask = np.ones(self.loads.model.n_booms, bool)
            return self.loads.hold_use(self.poses[k], p.stance, mask, d)
        return self.loads.tip_use(self.poses[k], p.stance, p.boom, self.tips[k], d)


def _ray(demand: _Demand, k: int, du: float, dx: float, span: float, limit: float,
         guess: float) -> float:
    """Largest ``lam`` in ``[0, span]`` with ``use(k, lam du, lam dx) <= limit`` (``use`` at
    rest is within ``limit``): the bracket grown from ``guess`` by doubling or halving, then
    :data:`BISECTION_STEPS` bisections (relative precision ``2^-steps`` of the answer, whatever
    ``span``)."""
    lo, hi = 0.0, min(max(guess, 1e-12 * span), span)
    if demand.use(k, hi * du, hi * dx) <= limit:
        while True:
            lo, hi = hi, min(2.0 * hi, span)
            if lo >= span:
                return span
            if not demand.use(k, hi * du, hi * dx) <= limit:
                break
    else:
        while hi > 1e-12 * span:
            hi, lo = 0.5 * hi, 0.0
            if demand.use(k, hi * du, hi * dx) <= limit:
                lo, hi = hi, 2.0 * hi
                break
        else:
            return 0.0
    for _ in range(BISECTION_STEPS):
        mid = 0.5 * (lo + hi)
        if demand.use(k, mid * du, mid * dx) <= limit:
            lo = mid
        else:
            hi = mid
    return lo


def _rows(demand: _Demand, grid, x_max: float, limit: float):
    """The rows ``a u + b x + c <= 0`` of the feasible ``(u, x)`` set at each grid point:
    arrays (K, R) (module notes)."""
    K = len(grid)
    # no step between grid points (ds = 1 / (K - 1)) can use more than |u| = x_max / (2 ds)
    # with 0 <= x <= x_max: a ray stops at twice that (a demand no limit bounds, such as a
    # speed-up where nothing loads)
    span = (K - 1) * x_max
    p = demand.piece
    for k in range(K):
        rest = demand.use(k, 0.0, 0.0)
        if not rest <= limit:
            where = "holding the body" if p.kind == "body" else f"holding boom {p.boom}'s tip"
            raise TrajectoryError(
                f"waypoint {p.waypoint}: the stance uses {rest:.2f} of its limits {where} at "
                f"rest (s = {grid[k]:.2f}), more than 1 - margin = {limit:.2f}: no motion "
                f"keeps the margin there")
    if demand.x_free:
        a = np.zeros((K, 2))
        c = np.zeros((K, 2))
        hi = lo = x_max
        for k in range(K):
            hi = _ray(demand, k, 1.0, 0.0, span, limit, hi)
            lo = _ray(demand, k, -1.0, 0.0, span, limit, lo)
            a[k] = (1.0, -1.0)
            c[k] = (-hi, -lo)
        return a, np.zeros((K, 2)), c
    th = np.linspace(0.0, math.pi, RAYS)
    dirs = np.stack([np.cos(th), np.sin(th)], 1)          # (u / x_max, x / x_max)
    a = np.zeros((K, RAYS - 1))
    b = np.zeros((K, RAYS - 1))
    c = np.zeros((K, RAYS - 1))
    lam = np.full(RAYS, x_max)
    for k in range(K):
        lam = np.array([_ray(demand, k, d[0], d[1], span, limit, g) for d, g in zip(dirs, lam)])
        ends = lam[:, None] * dirs
        for j in range(RAYS - 1):
            e = ends[j + 1] - ends[j]
            n = np.array([e[1], -e[0]])                    # outward for counter-clockwise ends
            h = float(n @ ends[j])
            if h < 0.0:                                    # (degenerate edge through rest)
                n, h = -n, -h
            a[k, j], b[k, j], c[k, j] = n[0], n[1], -h
    return a, b, c


@dataclass(frozen=True)
class SpeedBounds:
    """The speeds a timed path keeps: the body's speed (m/s) and turn rate (rad/s, the
    rotation angle's rate in 3D) and the moving tip's speed (m/s)."""

    body: float = MAX_SPEED
    rate: float = MAX_RATE
    tip: float = MAX_TIP_SPEED

    def __post_init__(self):
        from reachbot.errors import InputError

        for name, v in (("max_speed", self.body), ("max_rate", self.rate),
                        ("max_tip_speed", self.tip)):
            if not (v > 0.0 and math.isfinite(v)):
                raise InputError(name, f"must be a positive finite speed, got {v!r}")

    def facts(self) -> dict:
        return {"max_speed_m_s": self.body, "max_rate_rad_s": self.rate,
                "max_tip_speed_m_s": self.tip}


def _speed_bound(loads, piece: Piece, bounds: SpeedBounds) -> float:
    """``x_max`` (1/s^2): the square of the largest ``s'`` the speed bounds allow."""
    d = piece.delta
    if piece.kind == "body":
        pos = float(np.linalg.norm(d[:3] if loads.dof == 6 else d[:2]))
        turn = float(np.linalg.norm(d[3:])) if loads.dof == 6 else abs(float(d[2]))
        rate = min(bounds.body / pos if pos > 0 else math.inf,
                   bounds.rate / turn if turn > 0 else math.inf)
    else:
        rate = bounds.tip / float(np.linalg.norm(d))
    return rate * rate


def _grid(loads, piece: Piece) -> np.ndarray:
    d = piece.delta
    if piece.kind == "body":
        pos = float(np.linalg.norm(d[:3] if loads.dof == 6 else d[:2]))
        turn = float(np.linalg.norm(d[3:])) if loads.dof == 6 else abs(float(d[2]))
        length = max(pos, TURN_LENGTH * turn)
    else:
        length = float(np.linalg.norm(d))
    n = int(min(MAX_GRID, max(MIN_GRID, math.ceil(length / GRID_STEP))))
    return np.linspace(0.0, 1.0, n + 1)


def time_piece(loads, piece: Piece, margin: float = MARGIN,
               bounds: SpeedBounds = SpeedBounds(), duration: float | None = None,
               time_weight: float | None = None) -> Piece:
    """Time one piece (in place and returned): the least-time rest-to-rest parametrisation
    on the grid (or, with ``duration``, the least-energy one taking at most ``duration`` s, or
    with ``time_weight`` the least ``energy + time_weight * time``: :func:`_energy_on_grid`),
    then refined: where the timing sampled at :data:`REFINE_FACTOR`
    times the grid's resolution (:func:`reachbot.trajectory.check.piece_samples`) uses more
    than ``1 - margin`` between grid points (the pose moves while the acceleration is
    constant), the piece is timed again with its grid rows tightened by the excess, up to
    :data:`REFINE_ROUNDS` times."""
    from reachbot.trajectory.check import piece_samples

    limit = 1.0 - margin
    target = limit
    for _ in range(REFINE_ROUNDS + 1):
        if duration is None and time_weight is None:
            _time_on_grid(loads, piece, target, bounds)
        else:
            _energy_on_grid(loads, piece, target, bounds, duration, time_weight or 0.0)
        _, use, _ = piece_samples(loads, piece, bounds, REFINE_FACTOR)
        excess = float(np.max(use)) - limit
        if excess <= REFINE_TOLERANCE:
            return piece
        target -= 1.5 * excess
        if target <= 0.0:
            break
    raise TrajectoryError(f"waypoint {piece.waypoint}: no timing of its "
                          f"{piece.kind.replace('_', '-')} path keeps 1 - margin = {limit:.2f} "
                          f"between its grid points (the largest use found "
                          f"{float(np.max(use)):.3f})")


def _time_on_grid(loads, piece: Piece, limit: float, bounds: SpeedBounds) -> Piece:
    """The least-time parametrisation with ``use <= limit`` at the grid points."""
    import toppra
    import toppra.algorithm as algo
    import toppra.constraint as tc

    grid = _grid(loads, piece)
    x_max = _speed_bound(loads, piece, bounds)
    demand = _Demand(loads, piece, grid)
    a, b, c = _rows(demand, grid, x_max, limit)

    class Rows(tc.LinearConstraint):
        def __init__(self):
            super().__init__()
            self.identical = True

        def compute_constraint_params(self, path, gridpoints, *args, **kwargs):
            R = a.shape[1]
            xb = np.tile([0.0, x_max], (len(gridpoints), 1))
            return a, b, c, np.eye(R), np.zeros(R), None, xb

    path = toppra.SplineInterpolator([0.0, 1.0], np.stack([piece.q0, piece.q1]))
    inst = algo.TOPPRA([Rows()], path, gridpoints=grid, solver_wrapper="seidel",
                       parametrizer="ParametrizeConstAccel")
    traj = inst.compute_trajectory(0.0, 0.0)
    if traj is None:
        raise TrajectoryError(f"waypoint {piece.waypoint}: no timing of its "
                              f"{piece.kind.replace('_', '-')} path meets the limits")
    piece.grid, piece.duration, piece.trajectory = grid, float(traj.duration), traj
    return piece


def _energy_on_grid(loads, piece: Piece, limit: float, bounds: SpeedBounds,
                    duration: float | None, time_weight: float = 0.0) -> Piece:
    """The least-energy parametrisation taking at most ``duration`` s, with ``use <= limit``
    at the grid points: a second-order cone program (Clarabel) in ``u_k`` (``s''`` on
    interval ``k``) and ``x_k`` (``s'^2`` at grid point ``k``)::

        minimise    sum_k w_k sum_j |tau_jk(u_k, x_k) q'_jk|         (= integral |tau q_dot| dt)
        subject to  x_{k+1} = x_k + 2 ds_k u_k,  x_0 = x_N = 0,  0 <= x_k <= x_max
                    a_k u_k + b_k x_k + c_k <= 0                      (the rows of _rows)
                    sum_k 2 ds_k / (sqrt x_k + sqrt x_{k+1}) <= duration

    ``tau_jk`` is each joint's effort, affine in ``(u, x)`` (read from the loads model at
    three points: exact for the linear distributions ``pinv`` and ``weighted``, a linearisation
    about rest for ``pretension`` and ``qp``), ``q'_jk`` its rate along the path (the joints'
    values differentiated over the grid) and ``w_k`` the trapezoid weights in ``s``: the
    energy is ``integral sum_j |tau_j q_j'| ds``, whatever the timing. The time is the sum of
    ``2 ds_k d_k`` with ``d_k (c_k + c_{k+1}) >= 1`` and ``c_k^2 <= x_k`` (rotated cones).
    With ``duration`` None the time is not bounded but priced: ``time_weight`` J per s added
    to the objective (the weighted mix of energy and time)."""
    import clarabel
    import scipy.sparse as sp
    import toppra
    from toppra.parametrizer import ParametrizeConstAccel

    grid = _grid(loads, piece)
    x_max = _speed_bound(loads, piece, bounds)
    demand = _Demand(loads, piece, grid)
    a, b, c = _rows(demand, grid, x_max, limit)
    K = len(grid)
    N = K - 1
    ds = np.diff(grid)
    # efforts, affine in (u, x), and the joints' rates along s
    E0, Eu, Ex, J = [], [], [], []
    for k in range(K):
        demand.use(k, 0.0, 0.0)
        e0 = loads.efforts.copy()
        demand.use(k, x_max, 0.0)
        eu = (loads.efforts - e0) / x_max
        demand.use(k, 0.0, x_max)
        ex = (loads.efforts - e0) / x_max
        E0.append(e0.ravel())
        Eu.append(eu.ravel())
        Ex.append(ex.ravel())
        p = demand.piece
        tip = None if demand.tips is None else demand.tips[k]
        J.append(loads.joint_values(demand.poses[k], p.stance, p.boom, tip).ravel())
    E0, Eu, Ex, J = (np.array(v) for v in (E0, Eu, Ex, J))
    nj = J.shape[1]
    step = loads.efforts.shape[1]
    angles = [j for j in range(nj) if (j % step) in ((0, 1) if loads.dof == 6 else (1,))]
    J[:, angles] = np.unwrap(J[:, angles], axis=0)
    dq = np.gradient(J, grid, axis=0)                                     # (K, nj)
    w = np.zeros(K)
    w[:-1] += 0.5 * ds
    w[1:] += 0.5 * ds
    # variables: u (N), x (K), c (K), d (N), e (N, nj): the power's absolute values at k < N
    iu, ix, ic, idd = 0, N, N + K, N + 2 * K
    ie = N + 2 * K + N
    nv = ie + N * nj
    rows, cols, vals, rhs = [], [], [], []
    cones = []
    r = 0

    def add(entries, value):
        nonlocal r
        for col, v in entries:
            rows.append(r)
            cols.append(col)
            vals.append(v)
        rhs.append(value)
        r += 1

    for k in range(N):                                   # x_{k+1} - x_k - 2 ds u_k = 0
        add([(ix + k + 1, 1.0), (ix + k, -1.0), (iu + k, -2.0 * ds[k])], 0.0)
    add([(ix, 1.0)], 0.0)
    add([(ix + N, 1.0)], 0.0)
    cones.append(clarabel.ZeroConeT(N + 2))
    n0 = r
    for k in range(N):
        for j in range(a.shape[1]):                      # the limit rows
            add([(iu + k, a[k, j]), (ix + k, b[k, j])], -c[k, j])
        for j in range(nj):                              # e >= +-(tau q')
            g = dq[k, j]
            for sgn in (1.0, -1.0):
                add([(iu + k, sgn * g * Eu[k, j]), (ix + k, sgn * g * Ex[k, j]),
                     (ie + k * nj + j, -1.0)], -sgn * g * E0[k, j])
    for k in range(K):
        add([(ix + k, 1.0)], x_max)
        add([(ix + k, -1.0)], 0.0)
        add([(ic + k, -1.0)], 0.0)
    if duration is not None:
        # (a thousandth kept from the budget for the interior-point solver's tolerance)
        add([(idd + k, 2.0 * ds[k]) for k in range(N)], float(duration) * (1.0 - 1e-3))
    cones.append(clarabel.NonnegativeConeT(r - n0))
    for k in range(K):                                   # c_k^2 <= x_k
        add([(ix + k, -1.0)], 1.0)
        add([(ix + k, -1.0)], -1.0)
        add([(ic + k, -2.0)], 0.0)
        cones.append(clarabel.SecondOrderConeT(3))
    for k in range(N):                                   # d_k (c_k + c_{k+1}) >= 1
        add([(idd + k, -1.0), (ic + k, -1.0), (ic + k + 1, -1.0)], 0.0)
        add([(idd + k, -1.0), (ic + k, 1.0), (ic + k + 1, 1.0)], 0.0)
        add([], 2.0)
        cones.append(clarabel.SecondOrderConeT(3))
    A = sp.csc_matrix((vals, (rows, cols)), shape=(r, nv))
    q = np.zeros(nv)
    q[ie:] = np.repeat(w[:N], nj)
    q[idd:idd + N] = 2.0 * ds * time_weight
    P = sp.csc_matrix((nv, nv))
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    sol = clarabel.DefaultSolver(P, q, A, np.array(rhs), cones, settings).solve()
    if str(sol.status) not in ("Solved", "AlmostSolved"):
        within = "" if duration is None else f" within {duration:.3g} s"
        raise TrajectoryError(f"waypoint {piece.waypoint}: no timing of its "
                              f"{piece.kind.replace('_', '-')} path{within} meets the limits "
                              f"({sol.status})")
    z = np.asarray(sol.x)
    x = np.clip(z[ix:ix + K], 0.0, x_max)
    x[0] = x[-1] = 0.0
    path = toppra.SplineInterpolator([0.0, 1.0], np.stack([piece.q0, piece.q1]))
    traj = ParametrizeConstAccel(path, grid, np.sqrt(x))
    piece.grid, piece.duration, piece.trajectory = grid, float(traj.duration), traj
    return piece


@dataclass
class TrajectoryPlan:
    """Timed paths of a scenario (:func:`optimise`).

    Attributes
    ----------
    scenario : reachbot.scenario.Scenario or reachbot.scenario.spatial.Scenario3D
    pieces : list of Piece
    objective : str
    margin : float
        Share of every limit kept.
    fos : float
        Least boom factor of safety kept.
    bounds : SpeedBounds
    grip_probability : float or None
        Least probability that no grip of a stance fails (None: the world has no strength
        model).
    seconds : float
        Wall time of the optimisation, s.
    """

    scenario: object
    pieces: list
    objective: str
    margin: float
    fos: float
    bounds: SpeedBounds = SpeedBounds()
    grip_probability: float | None = None
    seconds: float = 0.0

    @property
    def duration(self) -> float:
        """s: the whole traversal, every piece rest to rest (a pull waypoint's hold, which
        moves nothing and lasts its own ``duration``, is :attr:`pull_time`)."""
        return float(sum(p.duration for p in self.pieces))

    @property
    def pull_time(self) -> float:
        """s: the scenario's pull waypoints, held for their own durations (not timed here)."""
        return float(sum(w.pull.duration for w in self.scenario.waypoint
                         if getattr(w, "pull", None) is not None))

    def waypoint_times(self) -> dict:
        """s per waypoint number."""
        out: dict = {}
        for p in self.pieces:
            out[p.waypoint] = out.get(p.waypoint, 0.0) + p.duration
        return out

    def samples(self, per_grid: int = 1):
        """Every piece sampled at ``per_grid`` times its grid's resolution in time:
        ``(piece index, t global, t local, q, q', q'')`` arrays."""
        rows = []
        t0 = 0.0
        for i, p in enumerate(self.pieces):
            n = max(2, per_grid * (len(p.grid) - 1) + 1)
            t = np.linspace(0.0, p.duration, n)
            rows.append((np.full(n, i), t0 + t, t, p.trajectory(t), p.trajectory(t, 1),
                         p.trajectory(t, 2)))
            t0 += p.duration
        return rows

    def table(self):
        """The timed paths as a ``pyarrow.Table`` (``trajectory_plan.parquet``): per sample the
        piece, waypoint, kind, boom, time (s, from the first piece's start) and the path
        coordinates with their first and second time derivatives."""
        import pyarrow as pa

        names = (["x", "y", "z", "rx", "ry", "rz"] if self.scenario.dimension == 3
                 else ["x", "y", "phi"])
        cols: dict = {k: [] for k in ("piece", "waypoint", "kind", "boom", "t")}
        for i, t, _, q, qd, qdd in self.samples():
            p = self.pieces[int(i[0])]
            n = len(t)
            cols["piece"].append(i.astype(np.int64))
            cols["waypoint"].append(np.full(n, p.waypoint, np.int64))
            cols["kind"] += [p.kind] * n
            cols["boom"].append(np.full(n, p.boom, np.int64))
            cols["t"].append(t)
            width = q.shape[1]
            for j in range(len(names)):
                for suffix, arr in (("", q), ("_dot", qd), ("_ddot", qdd)):
                    cols.setdefault(names[j] + suffix, []).append(
                        arr[:, j] if j < width else np.full(n, np.nan))
        data = {k: (v if k == "kind" else np.concatenate(v)) for k, v in cols.items()}
        return pa.table(data)

    def facts(self) -> dict:
        """Plain data (``trajectory.json``)."""
        return {"objective": self.objective, "margin": self.margin, "fos": self.fos,
                "distribution": self.scenario.controller.distribution,
                "duration_s": self.duration, "pull_s": self.pull_time,
                "seconds": self.seconds,
                "pieces": len(self.pieces),
                "waypoint_s": {str(k): v for k, v in self.waypoint_times().items()},
                "grip_probability": self.grip_probability,
                "limits": self.bounds.facts()}

    def summary(self) -> str:
        """A few lines for a reader."""
        n_wp = len(self.waypoint_times())
        pulls = f" (and {self.pull_time:.1f} s of pulls)" if self.pull_time else ""
        return (f"optimised timing of {self.scenario.name} ({self.objective}): "
                f"{self.duration:.1f} s{pulls} for {n_wp} waypoints in {len(self.pieces)} "
                f"rest-to-rest pieces, keeping {self.margin:.0%} of every actuator, boom and grip limit and a "
                f"boom factor of safety of at least {self.fos:g} "
                f"({self.scenario.controller.distribution} distribution), "
                f"optimised in {self.seconds:.1f} s")

    def check(self, factor: int = 10):
        """The independent check of this plan
        (:func:`reachbot.trajectory.check.check_plan`, at most ``factor`` samples per grid
        interval and :data:`reachbot.trajectory.check.MAX_SAMPLES` in all), cached."""
        if getattr(self, "_check", None) is None or self._check[0] != factor:
            from reachbot.trajectory.check import check_plan

            self._check = (factor, check_plan(self, factor))
        return self._check[1]

    def plot(self, check: bool = True):
        """Speed along the path over time and, with ``check``, the use of the limits at every
        checked sample (:func:`reachbot.figures.trajectory.plot_trajectory_plan`); the
        figure."""
        from reachbot.figures.trajectory import plot_trajectory_plan

        return plot_trajectory_plan(self, self.check() if check else None)

    def save(self, folder, factor: int = 10) -> Path:
        """Write ``trajectory_plan.parquet`` (:meth:`table`), ``trajectory.json``
        (:meth:`facts` and the check) and ``trajectory.png`` into a new folder (replaced if it
        is a reachbot trajectory folder; :func:`reachbot.outputs.replace_folder`)."""
        import pyarrow.parquet as pq

        from reachbot.figures._style import save_figure
        from reachbot.outputs import replace_folder, write_json

        report = self.check(factor)
        with replace_folder(folder, "trajectory", field="--out") as tmp:
            pq.write_table(self.table(), tmp / "trajectory_plan.parquet", compression="zstd")
            write_json(tmp / "trajectory.json", {**self.facts(), "check": report.facts()})
            save_figure(self.plot(), tmp / "trajectory.png")
        return Path(folder)


def optimise(scenario=None, *, objective: str = "time", margin: float = MARGIN,
             duration: float | None = None, fos: float | None = None,
             bounds: SpeedBounds | None = None, grip_probability: float | None = None,
             time_weight: float | None = None, progress=None) -> TrajectoryPlan:
    """Time a scenario's paths (module notes).

    Parameters
    ----------
    scenario : Scenario, Scenario3D, str, pathlib.Path or None
        A scenario, a TOML file or a built-in name (default the hallway).
    objective : {"time", "margin", "energy"}
        Least time at ``margin``; the largest margin whose least time is at most
        ``duration``; or the least joint energy (``integral sum |tau q_dot| dt``) at ``margin``
        taking at most ``duration``, each piece given the same share of it beyond its least
        time (:func:`_energy_on_grid`); or ``mix``: the least ``energy + time_weight * time``.
    margin : float
        Share of every limit kept, in ``[0, 0.95]`` (objective ``time``).
    duration : float, optional
        s, the traversal time allowed (objectives ``margin`` and ``energy``).
    fos : float, optional
        Least boom factor of safety (default :func:`reachbot.trajectory.loads.required_fos`).
    time_weight : float, optional
        J per s: the price of time against energy (objective ``mix``).
    grip_probability : float, optional
        Least probability that no grip of a stance fails, where the world has a strength model
        (default :data:`reachbot.trajectory.loads.GRIP_PROBABILITY`).
    bounds : SpeedBounds, optional
        Body speed, turn rate and tip speed kept (default :data:`MAX_SPEED`,
        :data:`MAX_RATE`, :data:`MAX_TIP_SPEED`).
    progress : callable, optional
        ``progress(done, total)`` after each piece.

    Returns
    -------
    TrajectoryPlan

    Raises
    ------
    TrajectoryError
        A stance cannot hold the body at rest within the margin, or no timing meets the limits.
    ScenarioError, InputError
        Malformed input.
    """
    import time

    from reachbot.errors import InputError
    from reachbot.scenario.loader import load_scenario
    from reachbot.trajectory.loads import loads_of

    sc = scenario if hasattr(scenario, "robot") else load_scenario(scenario)
    if objective not in ("time", "margin", "energy", "mix"):
        raise InputError("objective", f"must be time, margin, energy or mix, got {objective!r}")
    if objective == "mix" and not (time_weight is not None and time_weight >= 0.0
                                   and math.isfinite(time_weight)):
        raise InputError("time_weight", "give the price of a second in joules (>= 0) for the "
                         "mix of energy and time")
    if not (0.0 <= margin <= 0.95) or not math.isfinite(margin):
        raise InputError("margin", f"must be within [0, 0.95], got {margin!r}")
    if objective in ("margin", "energy") and (duration is None or not duration > 0.0
                                              or not math.isfinite(duration)):
        raise InputError("duration", "give the traversal time allowed, s (> 0)")
    started = time.perf_counter()
    bounds = SpeedBounds() if bounds is None else bounds
    from reachbot.trajectory.loads import GRIP_PROBABILITY

    p_grip = GRIP_PROBABILITY if grip_probability is None else float(grip_probability)
    loads = loads_of(sc, fos, p_grip)
    pieces = pieces_of(sc)
    if not pieces:
        raise InputError("waypoint", "no waypoint moves the body or a boom: nothing to time")

    def run(m):
        for i, p in enumerate(pieces):
            time_piece(loads, p, m, bounds)
            if progress is not None:
                progress(i + 1, len(pieces))
        return TrajectoryPlan(sc, pieces, objective, m, loads.fos_req, bounds,
                              p_grip if loads.strength is not None else None)

    if objective == "time":
        plan = run(margin)
    elif objective == "energy":
        plan = run(margin)
        least = plan.duration
        if least > duration:
            raise TrajectoryError(f"duration: the least time keeping the margin is "
                                  f"{least:.1f} s, more than {duration:g} s")
        factor = duration / least
        for i, p in enumerate(pieces):
            time_piece(loads, p, margin, bounds, duration=factor * p.duration)
            if progress is not None:
                progress(i + 1, len(pieces))
        plan = TrajectoryPlan(sc, pieces, objective, margin, loads.fos_req, bounds,
                              p_grip if loads.strength is not None else None)
    elif objective == "mix":
        for i, p in enumerate(pieces):
            time_piece(loads, p, margin, bounds, time_weight=time_weight)
            if progress is not None:
                progress(i + 1, len(pieces))
        plan = TrajectoryPlan(sc, pieces, objective, margin, loads.fos_req, bounds,
                              p_grip if loads.strength is not None else None)
    else:
        lo, hi = 0.0, 0.95
        plan = run(lo)
        if plan.duration > duration:
            raise TrajectoryError(f"duration: even with no margin the traversal takes "
                                  f"{plan.duration:.1f} s, more than {duration:g} s")
        for _ in range(8):
            mid = 0.5 * (lo + hi)
            try:
                t = run(mid).duration
            except TrajectoryError:
                t = math.inf
            if t <= duration:
                lo = mid
            else:
                hi = mid
        plan = run(lo)
    plan.seconds = time.perf_counter() - started
    return plan


__all__ = ["MARGIN", "Piece", "SpeedBounds", "TrajectoryError", "TrajectoryPlan", "optimise", "pieces_of",
           "time_piece"]
