"""Python side of a 3D run: scenario to kernel arrays, chunked execution, raw outputs."""

from __future__ import annotations

import math

import numpy as np

from reachbot.control.distribution import distribution_settings
from reachbot.control.distribution3d import METHODS3_QP, scratch3d
from reachbot.control.spatial import METHODS3
from reachbot.model.spatial import shoulder_frame
from reachbot.planning.waypoints import BODY, Plan
from reachbot.planning.waypoints3d import anchor_normals3, plan_waypoints3
from reachbot.scenario.limits import check_sim_size
from reachbot.simulation import layout as L2
from reachbot.simulation import layout3d as L
from reachbot.simulation.kernel import seed_state
from reachbot.simulation.kernel3d import final_row3, run_chunk3, scratch3
from reachbot.simulation.runner import (
    CHUNK_STEPS, MAX_BODY_SPEED, KernelRun, drive, grip_events, grip_parameters,
)

# drive(), the progress bar and grip_events() read the planar offsets of the shared slots
assert all(L.OFFSETS[s.name] == L2.OFFSETS[s.name] for s in L2.RUN_STATE)


def robot_arrays(robot) -> dict:
    """The per-boom arrays of a :class:`reachbot.scenario.spatial.Robot3DConfig`.

    Returns
    -------
    dict
        ``shoulders`` (n, 3) body frame, m; ``axes`` (n, 3, 3) shoulder axes (columns);
        ``ranges`` (n, 3, 2) of ``(azimuth, elevation, length)``; ``limits`` (n, 3) effort limits.
    """
    booms = robot.booms
    return {
        "shoulders": np.array([b.shoulder for b in booms], float),
        "axes": np.array([shoulder_frame(b.direction, b.up if b.up is not None else (0, 0, 1))
                          for b in booms]),
        "ranges": np.array([[b.azimuth, b.elevation, b.length] for b in booms], float),
        "limits": np.array([b.effort for b in booms], float),
    }


def parameter_vector(scenario) -> np.ndarray:
    """The 3D kernel's parameter vector (:data:`reachbot.simulation.layout3d.PARAMS`)."""
    r, c, pl, sim = scenario.robot, scenario.controller, scenario.planner, scenario.sim
    prm = np.zeros(L.N_PARAMS)
    prm[L.P_DT] = sim.dt
    prm[L.P_INTEGRATOR] = {"rk4": 0, "euler": 1}[sim.integrator]
    prm[L.P_CLIP] = 1.0 if c.clip else 0.0
    prm[L.P_DIST] = {**METHODS3, **METHODS3_QP}[c.distribution]
    prm[L.P_MASS] = r.body_mass
    prm[L.P_MASS_TRUE] = r.body_mass * sim.mass_scale
    prm[L.P_EE_MASS] = r.end_effector_mass
    inertia = r.inertia
    scale = sim.inertia_scale if sim.inertia_scale is not None else sim.mass_scale
    prm[L.P3_INERTIA:L.P3_INERTIA + 9] = inertia.ravel()
    prm[L.P3_INERTIA_TRUE:L.P3_INERTIA_TRUE + 9] = (inertia * scale).ravel()
    prm[L.P3_INERTIA_TRUE_INV:L.P3_INERTIA_TRUE_INV + 9] = np.linalg.inv(inertia * scale).ravel()
    prm[L.P3_GRAVITY:L.P3_GRAVITY + 3] = scenario.world.gravity
    prm[L.P_POS_TOL] = pl.position_tolerance
    prm[L.P_SPEED_TOL] = pl.speed_tolerance
    prm[L.P_ANG_TOL] = pl.angle_tolerance
    prm[L.P_ANGSPEED_TOL] = pl.angular_speed_tolerance
    prm[L.P_NOISE] = sim.noise_std
    prm[L.P_MAX_SPEED] = MAX_BODY_SPEED
    prm[L.P3_KP:L.P3_KP + 6] = c.body_kp
    prm[L.P3_KD:L.P3_KD + 6] = c.body_kd
    prm[L.P3_EE_KP:L.P3_EE_KP + 3] = c.ee_kp
    prm[L.P3_EE_KD:L.P3_EE_KD + 3] = c.ee_kd
    for name, value in grip_parameters(scenario).items():
        prm[getattr(L, "P3_" + name)] = value
    (prm[L.P_AREA], prm[L.P_EI], prm[L.P_S_MIN], prm[L.P_SIGMA_Y], prm[L.P_K_FACTOR],
     prm[L.P_KNOCKDOWN]) = r.boom.section().fos_args()
    return prm


class KernelState3:
    """The arrays of one 3D run, ready for :func:`reachbot.simulation.kernel3d.run_chunk3`."""

    def __init__(self, scenario, plan: Plan | None = None):
        sim = scenario.sim
        self.plan = plan if plan is not None else plan_waypoints3(scenario)
        self.prm = parameter_vector(scenario)
        self.robot = robot_arrays(scenario.robot)
        n = len(self.robot["shoulders"])
        anchors = np.asarray(scenario.world.anchors, float)
        self.z = np.zeros(L.N_STATE)
        self.z[L.Y_P:L.Y_P + 3] = scenario.start.body
        q = np.asarray(scenario.start.attitude, float)
        self.z[L.Y_Q:L.Y_Q + 4] = q / np.linalg.norm(q)
        self.grips = anchors[list(scenario.start.grasp)].copy()
        self.attached = np.ones(n, dtype=np.bool_)
        self.ref = self.z[:7].copy()
        self.tip_ref = np.zeros(3)
        self.efforts = np.zeros((3, n, 3))
        check_sim_size(sim.max_time, sim.dt, sim.log_interval)
        self.log_every = max(1, int(round(sim.log_interval / sim.dt)))
        self.max_steps = int(math.ceil(sim.max_time / sim.dt - 1e-9))
        self.istate = L.new_istate(self.log_every, self.max_steps)
        self.rng = seed_state(sim.seed)
        self.clip_count = np.zeros((n, 3), dtype=np.int64)
        self.reached_step = np.full(len(self.plan.kind), -1, dtype=np.int64)
        self.log = np.empty((self.max_steps // self.log_every + 3, L.n_columns(n)))
        self.scratch = scratch3(n)
        # the pretension and qp distributions (None compiles the loop without them)
        c = scenario.controller
        self.anchor_normals = anchor_normals3(scenario)
        self.normals = self.anchor_normals[list(scenario.start.grasp)].copy()
        self.settings = self.work = None
        self.qlim = self.robot["limits"] if c.clip else np.full((n, 3), np.inf)
        if c.distribution in ("pretension", "qp"):
            self.settings = distribution_settings(
                c.pretension, t_max=c.max_tension, section=scenario.robot.boom.section(),
                fos=c.fos, force_limit=math.inf, torque_limit=math.inf,
                gripper=scenario.robot.gripper.gripper(), grip=c.grip_cones)
            self.work = scratch3d(n)
        # the first target: a body pose to track, or a boom to let go
        p = self.plan
        if p.kind[0] == BODY:
            self.ref[:] = p.target[0]
        else:
            i = int(p.boom[0])
            self.tip_ref[:] = p.target[0, :3]
            self.attached[i] = False
            self.istate[L.S3_MOVING] = i
            self.z[L.Y_TIP:L.Y_TIP + 3] = self.grips[i]

    def advance(self, n_steps: int) -> int:
        """Run up to ``n_steps`` more steps; returns the status code."""
        p, r = self.plan, self.robot
        return run_chunk3(n_steps, self.prm, r["shoulders"], r["axes"], r["ranges"], r["limits"],
                          p.kind, p.boom, p.waypoint, p.final, p.target, self.z, self.grips,
                          self.attached, self.ref, self.tip_ref, self.efforts, self.istate,
                          self.rng, self.clip_count, self.reached_step, self.log,
                          settings=self.settings, plan_anchor=p.anchor,
                          anchor_normals=self.anchor_normals, normals=self.normals,
                          qlim=self.qlim, work=self.work, **self.scratch)

    def finish(self) -> KernelRun:
        """Package the outputs: a final row, the log trimmed to the rows written."""
        r, p = self.robot, self.plan
        final_row3(self.log, self.istate, self.prm, p.kind, p.waypoint, r["shoulders"], r["axes"],
                   self.z, self.grips, self.attached, self.ref, self.tip_ref, self.efforts,
                   self.normals)
        return KernelRun(plan=self.plan, log=self.log[: self.istate[L.S_NLOG]],
                         status=int(self.istate[L.S_STATUS]), steps=int(self.istate[L.S_STEP]),
                         target=int(self.istate[L.S_TARGET]),
                         fail_boom=int(self.istate[L.S_FAIL_BOOM]),
                         reached_step=self.reached_step.copy(), clip_count=self.clip_count.copy(),
                         dt=float(self.prm[L.P_DT]), grips=grip_events(self.istate),
                         distribution={"bad_steps": int(self.istate[L.S_DIST_BAD]),
                                       "first_bad_step": int(self.istate[L.S_DIST_FIRST])},
                         held=None)


def run_kernel3(scenario, progress=None, chunk_steps: int = CHUNK_STEPS) -> KernelRun:
    """Run a 3D scenario's closed loop to the end (see :func:`reachbot.simulation.runner.
    run_kernel`)."""
    return drive(KernelState3(scenario), scenario.sim.dt, progress, chunk_steps)
