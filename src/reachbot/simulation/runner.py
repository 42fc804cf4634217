"""Python side of a run: scenario to kernel arrays, chunked execution, raw outputs."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from reachbot.control.distribution import METHODS, distribution_settings
from reachbot.model.gripper import anchor_normals
from reachbot.planning.waypoints import Plan, plan_waypoints
from reachbot.scenario.limits import check_sim_size
from reachbot.simulation import layout as L
from reachbot.simulation.kernel import prepare_distribution, run_chunk, scratch_arrays, seed_state

CHUNK_STEPS = 50_000
MAX_BODY_SPEED = 50.0  # m/s: far beyond anything 20 N can give a robot; beyond it, divergence


def parameter_vector(scenario) -> np.ndarray:
    """The kernel's parameter vector (:mod:`reachbot.simulation.layout`) for a scenario."""
    r, c, pl, sim = scenario.robot, scenario.controller, scenario.planner, scenario.sim
    prm = np.zeros(L.N_PARAMS)
    prm[L.P_DT] = sim.dt
    prm[L.P_MASS] = r.body_mass
    prm[L.P_INERTIA] = r.inertia
    prm[L.P_MASS_TRUE] = r.body_mass * sim.mass_scale
    inertia_scale = sim.inertia_scale if sim.inertia_scale is not None else sim.mass_scale
    prm[L.P_INERTIA_TRUE] = r.inertia * inertia_scale
    prm[L.P_EE_MASS] = r.end_effector_mass
    prm[L.P_FORCE_LIMIT] = r.prismatic_force_limit
    prm[L.P_TORQUE_LIMIT] = r.revolute_torque_limit
    prm[L.P_CLIP] = 1.0 if c.clip else 0.0
    prm[L.P_POS_TOL] = pl.position_tolerance
    prm[L.P_SPEED_TOL] = pl.speed_tolerance
    prm[L.P_ANG_TOL] = pl.angle_tolerance
    prm[L.P_ANGSPEED_TOL] = pl.angular_speed_tolerance
    prm[L.P_B_MIN] = r.boom_min_length
    prm[L.P_B_MAX] = r.boom_max_length
    prm[L.P_NOISE] = sim.noise_std
    prm[L.P_INTEGRATOR] = {"rk4": 0, "euler": 1}[sim.integrator]
    prm[L.P_MAX_SPEED] = MAX_BODY_SPEED
    prm[L.P_COUPLED] = 1.0 if sim.end_effector_stage == "coupled" else 0.0
    prm[L.P_DIST] = METHODS[c.distribution]
    (prm[L.P_AREA], prm[L.P_EI], prm[L.P_S_MIN], prm[L.P_SIGMA_Y], prm[L.P_K_FACTOR],
     prm[L.P_KNOCKDOWN]) = r.boom.section().fos_args()
    for name, value in grip_parameters(scenario).items():
        prm[getattr(L, "P_" + name)] = value
    return prm


def grip_parameters(scenario) -> dict:
    """The grip and grip-loss slots of either dimension's parameter vector, by name without the
    layout's prefix (``P_`` or ``P3_``): the embedded cone (``MU``, ``ADHESION``), whether an
    exceeded cone lets go (``GRIP_RELEASE``, ``SLIP_TOL``), the forced failure (``FAIL_BOOM``, -1
    for none; ``FAIL_WP``; ``FAIL_DELAY``), ``DETECT_DELAY`` and ``REGRASP``."""
    sim, c, g, f = scenario.sim, scenario.controller, scenario.robot.gripper, scenario.failure
    return {"GRIP_RELEASE": 1.0 if sim.grip_release else 0.0, "SLIP_TOL": sim.slip_tolerance,
            "MU": g.mu, "ADHESION": g.adhesion,
            "FAIL_BOOM": -1.0 if f is None else f.boom, "FAIL_WP": 0.0 if f is None else f.waypoint,
            "FAIL_DELAY": 0.0 if f is None else f.delay, "DETECT_DELAY": c.grip_loss_detection,
            "REGRASP": 1.0 if c.regrasp else 0.0}


def scenario_distribution_settings(scenario) -> np.ndarray:
    """The force-distribution settings of a scenario
    (:func:`reachbot.control.distribution.distribution_settings`): its pretension, boom section,
    gripper and, when the controller clips, its actuator limits."""
    r, c = scenario.robot, scenario.controller
    inf = math.inf
    return distribution_settings(
        c.pretension, t_max=c.max_tension, section=r.boom.section(), fos=c.fos,
        force_limit=r.prismatic_force_limit if c.clip else inf,
        torque_limit=r.revolute_torque_limit if c.clip else inf,
        gripper=r.gripper.gripper(), grip=c.grip_cones)


def scenario_anchor_normals(scenario) -> np.ndarray:
    """Wall normal at each anchor, out of its wall towards the start body position; with no
    walls, the direction from the anchor to the start position."""
    anchors = np.asarray(scenario.world.anchors, float)
    start = np.asarray(scenario.start.body[:2], float)
    if scenario.world.walls:
        return anchor_normals(scenario.world.walls, anchors, start)
    d = start - anchors
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def new_istate(log_every: int, max_steps: int) -> np.ndarray:
    """A fresh integer run state (:data:`reachbot.simulation.layout.ISTATE`, ``S_*``): nothing
    done yet, each slot at its declared initial value (every "which boom / which step" at -1)."""
    istate = L.initial(L.ISTATE, dtype=np.int64)
    istate[L.S_LOG_EVERY] = log_every
    istate[L.S_MAX_STEPS] = max_steps
    return istate


@dataclass
class KernelRun:
    """Everything a finished kernel run leaves behind.

    Attributes
    ----------
    plan : Plan
    log : numpy.ndarray, shape (rows, layout.n_columns(n_booms))
    status : int
        ``layout.STATUS_*``.
    steps : int
        Steps taken.
    target : int
        Active target index at the end.
    fail_boom : int
        Boom that left its length range (``-1`` otherwise).
    reached_step : numpy.ndarray of int64, shape (K,)
    clip_count : numpy.ndarray of int64, shape (n_booms, 2)
    dt : float
    grips : dict
        What happened to the grips: ``release_step`` and ``release_boom`` (the first grip that
        let go, -1 if none), ``release_cause`` (``"forced"``, ``"slip"`` or ``None``),
        ``regrasp_step`` (when it closed again, -1 if not), ``slips``
        (grips that let go because their cone was exceeded), ``lost_boom`` (the grip whose loss
        ended the run, -1) and ``lost_cause`` (``"slip"``, ``"forced"``, ``"plan"``: the plan
        would have moved it; ``None``), ``free_boom`` (a boom without its grip at the end, -1),
        ``failure_fired`` (the scenario's forced failure happened).
    distribution : dict
        ``bad_steps`` (steps whose distribution was not optimal and fell back to ``H^dagger``)
        and ``first_bad_step`` (-1 if none); ``limited_steps`` and ``first_limited_step``
        (steps on which a boom without a grip had its command limited to its strength, ``qp``).
    held : dict
        What the held body of the frozen end-effector stage violates (:func:`held_events`);
        ``None`` where the plant does not record it (MuJoCo).
    """

    plan: Plan
    log: np.ndarray
    status: int
    steps: int
    target: int
    fail_boom: int
    reached_step: np.ndarray
    clip_count: np.ndarray
    dt: float
    grips: dict
    distribution: dict
    held: dict | None = None


class KernelState:
    """The arrays of one run, ready for :func:`reachbot.simulation.kernel.run_chunk`."""

    def __init__(self, scenario, plan: Plan | None = None):
        sim = scenario.sim
        self.plan = plan if plan is not None else plan_waypoints(scenario)
        self.prm = parameter_vector(scenario)
        self.corners = scenario.robot.shoulders()
        n = len(self.corners)
        anchors = np.asarray(scenario.world.anchors, float)
        self.body = np.zeros(6)
        self.body[:3] = scenario.start.body
        self.tip = np.zeros(4)
        self.ee = np.zeros(4)
        self.grips = anchors[list(scenario.start.grasp)].copy()
        self.anchor_normals = scenario_anchor_normals(scenario)
        self.normals = self.anchor_normals[list(scenario.start.grasp)].copy()
        # None compiles (and caches) the loop without the QP: the default run's compile time
        self.settings = (None if scenario.controller.distribution == "pinv"
                         else scenario_distribution_settings(scenario))
        self.attached = np.ones(n, dtype=np.bool_)
        self.ref_body = np.zeros(9)
        self.ref_body[:3] = scenario.start.body
        c = scenario.controller
        self.gains = tuple(np.array(g, float) for g in (c.body_kp, c.body_kd, c.ee_kp, c.ee_kd))
        self.efforts = np.zeros((2, n, 2))
        # sizes bounded before anything is allocated (reachbot.scenario.limits)
        check_sim_size(sim.max_time, sim.dt, sim.log_interval)
        self.log_every = max(1, int(round(sim.log_interval / sim.dt)))
        self.max_steps = int(math.ceil(sim.max_time / sim.dt - 1e-9))
        self.istate = new_istate(self.log_every, self.max_steps)
        self.fstate = L.initial(L.FSTATE)
        self.scratch = scratch_arrays(len(self.corners))
        prepare_distribution(int(self.prm[L.P_DIST]), self.settings, self.body, self.corners,
                             self.grips, self.normals, self.efforts, self.scratch)
        self.rng = seed_state(sim.seed)
        self.clip_count = np.zeros((n, 2), dtype=np.int64)
        self.reached_step = np.full(len(self.plan.kind), -1, dtype=np.int64)
        self.log = L.empty_log(self.max_steps // self.log_every + 3, n)

    def advance(self, n_steps: int) -> int:
        """Run up to ``n_steps`` more steps; returns the status code."""
        p = self.plan
        return run_chunk(n_steps, self.prm, *self.gains, self.settings, self.corners, p.kind, p.boom,
                         p.anchor, p.waypoint, p.final, p.target, self.anchor_normals, self.body,
                         self.tip, self.ee, self.grips, self.normals, self.attached, self.ref_body,
                         self.efforts, self.istate, self.fstate, self.rng, self.clip_count,
                         self.reached_step, self.log, *self.scratch)

    def finish(self) -> KernelRun:
        """Package the outputs (the log trimmed to the rows written)."""
        return KernelRun(plan=self.plan, log=self.log[: self.istate[L.S_NLOG]],
                         status=int(self.istate[L.S_STATUS]), steps=int(self.istate[L.S_STEP]),
                         target=int(self.istate[L.S_TARGET]),
                         fail_boom=int(self.istate[L.S_FAIL_BOOM]),
                         reached_step=self.reached_step.copy(), clip_count=self.clip_count.copy(),
                         dt=float(self.prm[L.P_DT]), grips=grip_events(self.istate),
                         distribution=distribution_events(self.istate),
                         held=held_events(self.istate, self.fstate))


def grip_events(istate) -> dict:
    """The grip entries of :attr:`KernelRun.grips` from a kernel's integer state."""
    return {"release_step": int(istate[L.S_RELEASE_STEP]),
            "release_boom": int(istate[L.S_RELEASE_BOOM]),
            "regrasp_step": int(istate[L.S_REGRASP_STEP]), "slips": int(istate[L.S_SLIPS]),
            "lost_boom": int(istate[L.S_LOST_BOOM]), "failure_fired": bool(istate[L.S_FAILED]),
            "free_boom": int(istate[L.S_FREE]),
            "release_cause": L.LOST_NAMES.get(int(istate[L.S_RELEASE_CAUSE])),
            "lost_cause": L.LOST_NAMES.get(int(istate[L.S_LOST_CAUSE]))}


def distribution_events(istate) -> dict:
    """The entries of :attr:`KernelRun.distribution` from a kernel's integer state."""
    return {"bad_steps": int(istate[L.S_DIST_BAD]),
            "first_bad_step": int(istate[L.S_DIST_FIRST]),
            "limited_steps": int(istate[L.S_LIMITED]),
            "first_limited_step": int(istate[L.S_LIMITED_FIRST])}


def held_events(istate, fstate) -> dict:
    """What the held body of the frozen end-effector stage violated, from a kernel's state.

    Returns
    -------
    dict
        ``stops`` (times a moving body was stopped in one step), ``momentum_removed`` and
        ``angular_momentum_removed`` (sums of ``|m v|``, N s, and ``|I omega|``, N m s),
        ``largest_momentum_removed`` (N s) at ``largest_momentum_step``,
        ``largest_angular_momentum_removed`` (N m s), ``largest_unbalanced_force`` (N) and
        ``largest_unbalanced_moment`` (N m) ignored while the body was held, at
        ``largest_unbalanced_force_step`` / ``largest_unbalanced_moment_step`` (-1: none). All
        zero for a coupled run.
    """
    return {"stops": int(istate[L.S_STOPS]),
            "momentum_removed": float(fstate[L.F_MOMENTUM]),
            "angular_momentum_removed": float(fstate[L.F_ANG_MOMENTUM]),
            "largest_momentum_removed": float(fstate[L.F_MOMENTUM_MAX]),
            "largest_momentum_step": int(istate[L.S_STOP_MAX_STEP]),
            "largest_angular_momentum_removed": float(fstate[L.F_ANG_MOMENTUM_MAX]),
            "largest_unbalanced_force": float(fstate[L.F_UNBAL_FORCE]),
            "largest_unbalanced_force_step": int(istate[L.S_UNBAL_F_STEP]),
            "largest_unbalanced_moment": float(fstate[L.F_UNBAL_MOMENT]),
            "largest_unbalanced_moment_step": int(istate[L.S_UNBAL_M_STEP])}


def run_kernel(scenario, progress=None, chunk_steps: int = CHUNK_STEPS) -> KernelRun:
    """Run a scenario's closed loop to the end.

    Parameters
    ----------
    scenario : reachbot.scenario.Scenario
        A validated scenario.
    progress : callable or None
        Called after every chunk as ``progress(sim_time, targets_done, n_targets)``.
    chunk_steps : int
        Steps per kernel call; results do not depend on it.

    Returns
    -------
    KernelRun
    """
    return drive(KernelState(scenario), scenario.sim.dt, progress, chunk_steps)


def drive(state, dt: float, progress=None, chunk_steps: int = CHUNK_STEPS):
    """Advance a plant loop chunk by chunk to its end and return ``state.finish()``.

    Parameters
    ----------
    state : KernelState or any loop with ``advance(n) -> status``, ``istate``, ``plan`` and
        ``finish()`` (the MuJoCo plant's loop has them too)
    dt : float
        Step, s, for the progress callback.
    progress : callable or None
        ``progress(sim_time, targets_done, n_targets)`` after every chunk.
    chunk_steps : int
    """
    while True:
        status = state.advance(chunk_steps)
        if progress is not None:
            done = int(state.istate[L.S_TARGET]) + (1 if status == L.STATUS_DONE else 0)
            progress(state.istate[L.S_STEP] * dt, done, len(state.plan.kind))
        if status != L.STATUS_RUNNING:
            break
    return state.finish()
