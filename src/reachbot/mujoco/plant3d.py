"""MuJoCo as the plant of the 3D closed loop: same plan, controller, state machine and log.

:func:`run_mujoco3` runs a 3D scenario exactly as :func:`reachbot.api.simulate` does,
except that the plant integrated each step is MuJoCo's model of :mod:`reachbot.mujoco.mjcf3d`
instead of our analytic equations. The controller is the compiled kernel's own code
(:func:`reachbot.simulation.kernel3d.command3`, :func:`~reachbot.simulation.kernel3d.
apply_limits3`, :func:`~reachbot.simulation.kernel3d._reached`, :func:`~reachbot.simulation.
kernel3d._log_row3` and the kernel's noise generator), fed with states read from MuJoCo.
:func:`reachbot.mujoco.plant.simulate_mujoco` and ``reachbot run --plant mujoco`` hand 3D
scenarios here. 3D runs are in the coupled end-effector mode (the only 3D mode).

How one step of :func:`reachbot.simulation.kernel3d.run_chunk3` maps
-------------------------------------------------------------------
1. Measure: the kernel's state ``z`` (:data:`reachbot.simulation.layout3d.STATE`) from MuJoCo's
   ``qpos``/``qvel``. The free joint's ``qpos`` is ``(p, q)`` as ours; its ``qvel`` is ``(v,
   omega_r)`` with the angular velocity **in the body frame**, so ``omega = R(q) omega_r``
   (``v`` is the centre-of-mass velocity in ``C_w`` in both: the body frame is at the centre of
   mass). The moving boom's tip position and velocity are computed from MuJoCo's joints
   ``(alpha, beta, b)`` and their rates by the model's kinematics, ``t = p + R s_i + W_i b u``,
   ``t' = v + omega x (t - p) + W_i d(b u)/dt`` (MuJoCo's own site positions after ``mj_step``
   belong to the state before the step). The anchored booms' grip points are the grip sites
   their ``connect`` equalities hold them to.
2. Target reached (same test, same tolerances): finishing an end-effector move closes the
   gripper where the tip is: the grip site of (boom, new anchor) is moved to the tip and that
   equality is switched on (``data.eq_active``). Our plant stops the end-effector there
   (``Y_TIPV = 0``: its momentum is not passed to the body); the MuJoCo plant does the same by
   setting the boom's joint rates to those that hold the tip still in the world,
   ``q' = J^{-1} (0 - v - omega x (t - p))`` (the body's velocities are untouched), instead
   of letting the soft constraint stop it over a few steps and push the body
   (``stop_tip=False`` keeps MuJoCo's own impulse; see :mod:`reachbot.mujoco.validate`).
   Starting a move switches the boom's equality off.
3. Command, clip, noise: unchanged; the applied efforts go to ``data.ctrl`` (MuJoCo's own control
   clamping is disabled, so what the kernel applies, noise included, is what acts).
4. Plant: one ``mj_step`` (RK4 at the scenario's ``dt``, efforts held over the step).
5. Checks after the step (finite state, body speed, boom lengths and elevations from MuJoCo's
   joints, the step limit) and the log row at every ``sim.log_interval``, with the same
   columns. Logged joint values, rates and tip positions are MuJoCo's own (an anchored tip is
   off its grip point by the constraint drift, which is logged too as
   ``mj_constraint_drift{i}``).

The loop runs compiled when MuJoCo's shared library can be loaded (numba calls its ``mj_step``
directly, as the planar loop does); otherwise, or with ``REACHBOT_MUJOCO_PYLOOP=1``, the same
compiled controller step is driven from Python.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from reachbot._jit import jit
from reachbot.model.kinematics import wrap_angle
from reachbot.model.spatial import (
    boom_triad, joint_rates, quat_to_matrix, shoulder_axes, shoulder_world,
)
from reachbot.mujoco.mjcf import BOOM_MASS, CONSTRAINT_STEPS
from reachbot.mujoco.mjcf3d import load_model3
from reachbot.mujoco.plant import refuse_grip_loss
from reachbot.simulation import layout3d as L
from reachbot.simulation.kernel import fill_normal, seed_state
from reachbot.simulation.kernel3d import (
    BODY, _log_row3, _reached, apply_limits3, command3,
)
from reachbot.simulation.layout import (
    STATUS_BOOM_RANGE, STATUS_DIVERGED, STATUS_RUNNING, STATUS_TIMEOUT,
)
from reachbot.simulation.runner import CHUNK_STEPS, KernelRun, grip_events
from reachbot.simulation.state_machine import CLOSE_NONE, EV_NEXT, target_reached

# The kernel's setting without inlining (as reachbot.mujoco.plant._compiled).
_compiled = njit(cache=True, error_model="numpy",
                 fastmath={"nsz", "arcp", "contract", "afn", "reassoc"})

# --- extra integer state of the MuJoCo loop ---------------------------------------------------
M_STEPPED = 0     # a plant step was taken since the last control step (checks pending)
M_NEXT_LOG = 1    # next step to log
M_STOP_TIP = 2    # 1: a closing gripper stops its end-effector as our plant does
N_MSTATE = 3


@jit
def _read_state(qpos, qvel, fa, z, R):
    """The body part of ``z`` from the free joint (angular velocity turned into ``C_w``)."""
    qa = fa[0]
    da = fa[1]
    for k in range(7):
        z[k] = qpos[qa + k]
    for k in range(3):
        z[7 + k] = qvel[da + k]
    quat_to_matrix(z[3:7], R)
    wx, wy, wz = qvel[da + 3], qvel[da + 4], qvel[da + 5]
    for k in range(3):
        z[10 + k] = R[k, 0] * wx + R[k, 1] * wy + R[k, 2] * wz


@jit
def _mj_tip(z, R, W, c, shoulders, axes, i, qpos, qvel, jq, jd):
    """World position and velocity of boom i's tip from MuJoCo's joints (``R`` must be
    ``R(q)`` of ``z``)."""
    shoulder_world(z, R, shoulders, i, c)
    shoulder_axes(R, axes, i, W)
    a = qpos[jq[i, 0]]
    be = qpos[jq[i, 1]]
    b = qpos[jq[i, 2]]
    ad = qvel[jd[i, 0]]
    bed = qvel[jd[i, 1]]
    bd = qvel[jd[i, 2]]
    ca, sa, cb, sb = math.cos(a), math.sin(a), math.cos(be), math.sin(be)
    # offset b u and its rate in the shoulder frame
    lx, ly, lz = b * cb * ca, b * cb * sa, b * sb
    ux = bd * cb * ca - b * sb * bed * ca - b * cb * sa * ad
    uy = bd * cb * sa - b * sb * bed * sa + b * cb * ca * ad
    uz = bd * sb + b * cb * bed
    tx = c[0] + W[0, 0] * lx + W[0, 1] * ly + W[0, 2] * lz
    ty = c[1] + W[1, 0] * lx + W[1, 1] * ly + W[1, 2] * lz
    tz = c[2] + W[2, 0] * lx + W[2, 1] * ly + W[2, 2] * lz
    rx, ry, rz = tx - z[0], ty - z[1], tz - z[2]
    vx = z[7] + z[11] * rz - z[12] * ry + W[0, 0] * ux + W[0, 1] * uy + W[0, 2] * uz
    vy = z[8] + z[12] * rx - z[10] * rz + W[1, 0] * ux + W[1, 1] * uy + W[1, 2] * uz
    vz = z[9] + z[10] * ry - z[11] * rx + W[2, 0] * ux + W[2, 1] * uy + W[2, 2] * uz
    return tx, ty, tz, vx, vy, vz


@jit
def _read_tip(z, R, W, c, shoulders, axes, i, qpos, qvel, jq, jd):
    tx, ty, tz, vx, vy, vz = _mj_tip(z, R, W, c, shoulders, axes, i, qpos, qvel, jq, jd)
    z[L.Y_TIP] = tx
    z[L.Y_TIP + 1] = ty
    z[L.Y_TIP + 2] = tz
    z[L.Y_TIPV] = vx
    z[L.Y_TIPV + 1] = vy
    z[L.Y_TIPV + 2] = vz


@_compiled
def _mj_log3(log, drift, istate, t, stage, moving, wp, k, z, ref, tip_ref, shoulders, axes,
             grips, attached, efforts, prm, qpos, qvel, jq, jd, R, W, tri, c):
    """A kernel log row, with MuJoCo's joint values, rates and tips, and the constraint drift."""
    n = istate[L.S_NLOG]
    if n >= log.shape[0]:
        return
    row = log[n]
    _log_row3(row, t, stage, moving, wp, k, z, ref, tip_ref, shoulders, axes, grips, attached,
              efforts[0], efforts[1], prm, R, W, tri, c)
    quat_to_matrix(z[3:7], R)
    for i in range(shoulders.shape[0]):
        o = L.L3_BOOM0 + i * L.L3_BOOM_STRIDE
        tx, ty, tz, _, _, _ = _mj_tip(z, R, W, c, shoulders, axes, i, qpos, qvel, jq, jd)
        row[o + L.B3_AZ] = wrap_angle(qpos[jq[i, 0]])
        row[o + L.B3_EL] = qpos[jq[i, 1]]
        row[o + L.B3_B] = qpos[jq[i, 2]]
        row[o + L.B3_AZ_DOT] = qvel[jd[i, 0]]
        row[o + L.B3_EL_DOT] = qvel[jd[i, 1]]
        row[o + L.B3_B_DOT] = qvel[jd[i, 2]]
        row[o + L.B3_TIPX] = tx
        row[o + L.B3_TIPY] = ty
        row[o + L.B3_TIPZ] = tz
        row[o + L.B3_GRIP_MARGIN] = np.nan    # (this plant keeps every grip; no cone)
        if attached[i]:
            drift[n, i] = math.sqrt((tx - grips[i, 0]) ** 2 + (ty - grips[i, 1]) ** 2
                                    + (tz - grips[i, 2]) ** 2)
        else:
            drift[n, i] = np.nan
    istate[L.S_NLOG] = n + 1


@jit
def _mj_booms_in_range(qpos, jq, ranges, attached, moving):
    """The first boom (anchored or moving) whose MuJoCo length or elevation left its range
    (-1: none), the test of :func:`reachbot.simulation.kernel3d._booms_in_range`."""
    for i in range(jq.shape[0]):
        if not (attached[i] or i == moving):
            continue
        b = qpos[jq[i, 2]]
        if not (ranges[i, 2, 0] <= b <= ranges[i, 2, 1]):
            return i
        if not (abs(qpos[jq[i, 1]]) < 0.5 * math.pi - 1e-3):
            return i
    return -1


@_compiled
def control_step3(prm, shoulders, axes, ranges, limits, plan_kind, plan_boom, plan_anchor,
                  plan_wp, plan_final, plan_target, qpos, qvel, ctrl, eq_active, site_pos, fa, jq,
                  jd, act, grip_eq, grip_site, z, grips, attached, held, ref, tip_ref, efforts,
                  istate, mstate, rng, clip_count, reached_step, log, drift, m33, vec6, m66, x,
                  bs):
    """One iteration of the 3D closed loop around MuJoCo, up to (not including) the plant step.

    First the checks of the step just taken (if any), then the state machine, the log row and
    the command with its limits and noise, as in :func:`reachbot.simulation.kernel3d.
    run_chunk3`; the applied efforts are written to ``ctrl``.

    Returns
    -------
    int
        1 if the caller must now take one ``mj_step``; 0 if the run has ended (``istate`` holds
        the status).
    """
    if istate[L.S_STATUS] != STATUS_RUNNING:
        return 0
    n = shoulders.shape[0]
    R = m33[0]
    W = m33[1]
    tri = m33[2]
    w = vec6[0]
    lam = vec6[1]
    c = vec6[2, :3]
    cmd = efforts[0]
    applied = efforts[1]
    noise = efforts[2]
    dt = prm[L.P3_DT]
    step = istate[L.S_STEP]
    k = istate[L.S_TARGET]
    stage = plan_kind[k]
    moving = istate[L.S3_MOVING]
    _read_state(qpos, qvel, fa, z, R)
    if moving >= 0:
        _read_tip(z, R, W, c, shoulders, axes, moving, qpos, qvel, jq, jd)
    if mstate[M_STEPPED]:
        mstate[M_STEPPED] = 0
        ok = True
        for j in range(qpos.shape[0]):
            if not math.isfinite(qpos[j]):
                ok = False
        for j in range(qvel.shape[0]):
            if not math.isfinite(qvel[j]):
                ok = False
        vmax = prm[L.P3_MAX_SPEED]
        if not ok or z[7] * z[7] + z[8] * z[8] + z[9] * z[9] > vmax * vmax:
            istate[L.S_STATUS] = STATUS_DIVERGED
            return 0
        bad = _mj_booms_in_range(qpos, jq, ranges, attached, moving)
        if bad >= 0:
            istate[L.S_FAIL_BOOM] = bad
            istate[L.S_STATUS] = STATUS_BOOM_RANGE
            return 0
        if step >= istate[L.S_MAX_STEPS]:
            istate[L.S_STATUS] = STATUS_TIMEOUT
            return 0
    # 1. target switching
    if _reached(stage, z, ref, tip_ref, prm):
        # the shared state machine (no grip is lost on this plant: no re-grasp, no lost stance)
        close, event = target_reached(istate, reached_step, plan_kind, plan_boom, plan_wp,
                                      plan_final, False, step)
        if close != CLOSE_NONE:
            i = moving
            a = plan_anchor[k]
            site = grip_site[i, a]
            for j in range(3):
                grips[i, j] = z[L.Y_TIP + j]
                site_pos[site, j] = z[L.Y_TIP + j]
            eq_active[grip_eq[i, a]] = 1
            held[i] = a
            if mstate[M_STOP_TIP]:
                shoulder_world(z, R, shoulders, i, c)
                shoulder_axes(R, axes, i, W)
                tx, ty, tz = z[L.Y_TIP], z[L.Y_TIP + 1], z[L.Y_TIP + 2]
                _, _, b, cb = boom_triad(W, tx - c[0], ty - c[1], tz - c[2], tri)
                rx, ry, rz = tx - z[0], ty - z[1], tz - z[2]
                qa, qb, ql = joint_rates(tri, b, cb, -(z[7] + z[11] * rz - z[12] * ry),
                                         -(z[8] + z[12] * rx - z[10] * rz),
                                         -(z[9] + z[10] * ry - z[11] * rx))
                qvel[jd[i, 0]] = qa
                qvel[jd[i, 1]] = qb
                qvel[jd[i, 2]] = ql
            for j in range(3):
                z[L.Y_TIPV + j] = 0.0
            attached[i] = True
            istate[L.S3_MOVING] = -1
        if event != EV_NEXT:
            return 0
        k = istate[L.S_TARGET]
        stage = plan_kind[k]
        if stage == BODY:
            for j in range(7):
                ref[j] = plan_target[k, j]
        else:
            for j in range(3):
                tip_ref[j] = plan_target[k, j]
            if istate[L.S3_MOVING] < 0:
                i = plan_boom[k]
                attached[i] = False
                eq_active[grip_eq[i, held[i]]] = 0
                held[i] = -1
                istate[L.S3_MOVING] = i
                _read_tip(z, R, W, c, shoulders, axes, i, qpos, qvel, jq, jd)
        moving = istate[L.S3_MOVING]
    # the log row of this step (state before the step, commands of the previous one)
    if step >= mstate[M_NEXT_LOG]:
        _mj_log3(log, drift, istate, step * dt, stage, moving, plan_wp[k], k, z, ref, tip_ref,
                 shoulders, axes, grips, attached, efforts, prm, qpos, qvel, jq, jd, R, W, tri, c)
        mstate[M_NEXT_LOG] += istate[L.S_LOG_EVERY]
    # 2-3. control, limits, noise
    command3(stage, moving, z, ref, tip_ref, shoulders, axes, grips, attached, limits, prm, R, W,
             tri, c, w, m66, lam, x, bs, cmd)
    sigma = prm[L.P3_NOISE]
    if sigma > 0.0:
        fill_normal(rng, sigma, noise)
    apply_limits3(cmd, limits, prm[L.P3_CLIP] > 0.0, noise, applied, clip_count)
    for i in range(n):
        for j in range(3):
            ctrl[act[i, j]] = applied[i, j]
    istate[L.S_STEP] = step + 1
    mstate[M_STEPPED] = 1
    return 1


@_compiled
def _final_row3(log, drift, istate, prm, plan_kind, plan_wp, shoulders, axes, qpos, qvel, fa, jq,
                jd, z, grips, attached, ref, tip_ref, efforts):
    """The row of the final state once the run has ended (as
    :func:`reachbot.simulation.kernel3d.final_row3`, with MuJoCo's joints)."""
    R = np.empty((3, 3))
    W = np.empty((3, 3))
    tri = np.empty((3, 3))
    c = np.empty(3)
    _read_state(qpos, qvel, fa, z, R)
    moving = istate[L.S3_MOVING]
    if moving >= 0:
        _read_tip(z, R, W, c, shoulders, axes, moving, qpos, qvel, jq, jd)
    k = min(istate[L.S_TARGET], plan_kind.shape[0] - 1)
    _mj_log3(log, drift, istate, istate[L.S_STEP] * prm[L.P3_DT], plan_kind[k], moving,
             plan_wp[k], k, z, ref, tip_ref, shoulders, axes, grips, attached, efforts, prm,
             qpos, qvel, jq, jd, R, W, tri, c)


_loop3 = None


def _compiled_loop3():
    """The numba loop around :func:`control_step3` and ``mj_step`` (compiled on first use;
    ``None`` where MuJoCo's library cannot be called from compiled code)."""
    global _loop3
    from reachbot.mujoco import plant

    if _loop3 is None and plant._MJ_STEP is not None:
        mj_step = plant._MJ_STEP

        @njit
        def loop(n_steps, model_ptr, data_ptr, args):
            for _ in range(n_steps):
                if control_step3(*args) == 0:
                    break
                mj_step(model_ptr, data_ptr)

        _loop3 = loop
    return _loop3


def check_mujoco_options3(scenario) -> None:
    """Refuse what only the built-in plant simulates in 3D: the force distributions that are not
    closed-form (the 3D schema already refuses the held body); grasp failures and grip release
    run on the built-in plant only. The closed-form
    ones (:data:`reachbot.control.spatial.METHODS3`: ``pinv``, ``weighted``) run in the kernel's
    :func:`~reachbot.simulation.kernel3d.command3`, which the MuJoCo plant calls.

    Raises
    ------
    reachbot.errors.ScenarioError
    """
    from reachbot.control.spatial import METHODS3
    from reachbot.errors import ScenarioError

    dist = scenario.controller.distribution
    if dist not in METHODS3:
        raise ScenarioError("controller.distribution", f"{dist!r} runs on the built-in plant "
                            f"only; the MuJoCo plant runs {' and '.join(map(repr, METHODS3))}")
    if scenario.sim.end_effector_stage != "coupled":
        raise ScenarioError("sim.end_effector_stage", "a 3D run is coupled")
    refuse_grip_loss(scenario, "the MuJoCo plant keeps every grip")


class MujocoLoop3:
    """The arrays of one 3D run around a MuJoCo model, ready for :func:`control_step3`.

    Parameters
    ----------
    scenario : reachbot.scenario.spatial.Scenario3D
    boom_mass : float
        Mass of each boom link in the MuJoCo model, kg.
    compiled : bool or None
        Drive ``mj_step`` from compiled code (``None``: when available).
    stop_tip : bool
        A closing gripper stops its end-effector as our plant does (see the module docstring).
    **options
        Further keywords of :func:`reachbot.mujoco.mjcf3d.build_mjcf3` (the plant leaves out the
        visual booms and the terrain unless told otherwise).
    """

    def __init__(self, scenario, boom_mass: float = BOOM_MASS, compiled: bool | None = None,
                 stop_tip: bool = True, **options):
        import mujoco

        from reachbot.planning.waypoints3d import plan_waypoints3
        from reachbot.scenario.limits import check_sim_size
        from reachbot.simulation.runner3d import parameter_vector, robot_arrays

        check_mujoco_options3(scenario)
        self.scenario = scenario
        self.boom_mass = boom_mass
        sim = scenario.sim
        options.setdefault("visual_booms", False)
        options.setdefault("terrain", False)
        self.options = options
        self.model, self.data, self.index = load_model3(scenario, boom_mass, **options)
        m, d, ix = self.model, self.data, self.index
        # The kernel clips (and adds noise after clipping); NaN must propagate to be detected.
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CLAMPCTRL)
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
        self.plan = p = plan_waypoints3(scenario)
        self.prm = parameter_vector(scenario)
        self.robot = r = robot_arrays(scenario.robot)
        n = len(r["shoulders"])
        anchors = np.asarray(scenario.world.anchors, float)
        self.z = np.zeros(L.N_STATE)
        self.z[:3] = scenario.start.body
        q = np.asarray(scenario.start.attitude, float)
        self.z[3:7] = q / np.linalg.norm(q)
        self.grips = anchors[list(scenario.start.grasp)].copy()
        self.attached = np.ones(n, dtype=np.bool_)
        self.held = np.array(scenario.start.grasp, dtype=np.int64)
        self.ref = self.z[:7].copy()
        self.tip_ref = np.zeros(3)
        self.efforts = np.zeros((3, n, 3))
        check_sim_size(sim.max_time, sim.dt, sim.log_interval)
        self.log_every = max(1, int(round(sim.log_interval / sim.dt)))
        self.max_steps = int(math.ceil(sim.max_time / sim.dt - 1e-9))
        self.istate = L.new_istate(self.log_every, self.max_steps)
        self.mstate = np.zeros(N_MSTATE, dtype=np.int64)
        self.mstate[M_STOP_TIP] = 1 if stop_tip else 0
        self.rng = seed_state(sim.seed)
        self.clip_count = np.zeros((n, 3), dtype=np.int64)
        self.reached_step = np.full(len(p.kind), -1, dtype=np.int64)
        rows = self.max_steps // self.log_every + 3
        self.log = np.empty((rows, L.n_columns(n)))
        self.drift = np.full((rows, n), np.nan)
        self.m33 = np.zeros((3, 3, 3))
        self.vec6 = np.zeros((3, 6))
        self.m66 = np.zeros((6, 6))
        self.x = np.zeros((n, 3))
        self.bs = np.zeros((n, 7, 3))
        if p.kind[0] == BODY:
            self.ref[:] = p.target[0]
        else:  # the first target lets a boom go
            i = int(p.boom[0])
            self.tip_ref[:] = p.target[0, :3]
            self.attached[i] = False
            d.eq_active[ix.grip_eq[i, self.held[i]]] = 0
            self.held[i] = -1
            self.istate[L.S3_MOVING] = i
        self.loop = _compiled_loop3() if compiled is not False else None
        if compiled and self.loop is None:
            raise RuntimeError("the MuJoCo shared library could not be loaded for the compiled "
                               "loop")
        self.args = (self.prm, r["shoulders"], r["axes"], r["ranges"], r["limits"], p.kind,
                     p.boom, p.anchor, p.waypoint, p.final, p.target, d.qpos, d.qvel, d.ctrl,
                     d.eq_active, m.site_pos, ix.free, ix.joint_qpos, ix.joint_dof, ix.actuator,
                     ix.grip_eq, ix.grip_site, self.z, self.grips, self.attached, self.held,
                     self.ref, self.tip_ref, self.efforts, self.istate, self.mstate, self.rng,
                     self.clip_count, self.reached_step, self.log, self.drift, self.m33,
                     self.vec6, self.m66, self.x, self.bs)

    @property
    def compiled(self) -> bool:
        """Whether ``mj_step`` is driven from compiled code."""
        return self.loop is not None

    def advance(self, n_steps: int) -> int:
        """Run up to ``n_steps`` more steps; returns the status code."""
        if self.loop is not None:
            self.loop(n_steps, self.model._address, self.data._address, self.args)
        else:
            import mujoco

            m, d, args = self.model, self.data, self.args
            for _ in range(n_steps):
                if control_step3(*args) == 0:
                    break
                mujoco.mj_step(m, d)
        return int(self.istate[L.S_STATUS])

    def finish(self) -> KernelRun:
        """Package the outputs: a final row, the log trimmed to the rows written."""
        r, p, d = self.robot, self.plan, self.data
        _final_row3(self.log, self.drift, self.istate, self.prm, p.kind, p.waypoint,
                    r["shoulders"], r["axes"], d.qpos, d.qvel, self.index.free,
                    self.index.joint_qpos, self.index.joint_dof, self.z, self.grips,
                    self.attached, self.ref, self.tip_ref, self.efforts)
        n = int(self.istate[L.S_NLOG])
        return KernelRun(plan=self.plan, log=self.log[:n], status=int(self.istate[L.S_STATUS]),
                         steps=int(self.istate[L.S_STEP]), target=int(self.istate[L.S_TARGET]),
                         fail_boom=int(self.istate[L.S_FAIL_BOOM]),
                         reached_step=self.reached_step.copy(), clip_count=self.clip_count.copy(),
                         dt=float(self.prm[L.P3_DT]), grips=grip_events(self.istate),
                         distribution={}, held=None)


def run_mujoco3(sc, *, progress=None, boom_mass: float = BOOM_MASS,
                compiled: bool | None = None, chunk_steps: int = CHUNK_STEPS,
                stop_tip: bool = True, **options):
    """Simulate a resolved 3D scenario with MuJoCo as the plant (same controller, plan and log as
    ours); see :func:`reachbot.mujoco.plant.run_mujoco` and the public entry point
    :func:`reachbot.api.simulate_mujoco`.

    Parameters
    ----------
    sc : reachbot.scenario.spatial.Scenario3D
    progress, boom_mass, compiled, chunk_steps
        As for :func:`reachbot.mujoco.plant.simulate_mujoco`.
    stop_tip : bool
        See :class:`MujocoLoop3`.
    **options
        Keywords of :func:`reachbot.mujoco.mjcf3d.build_mjcf3`.

    Returns
    -------
    sc, run, drift, summary
        As for :func:`reachbot.mujoco.plant.run_mujoco` (``summary`` also has ``stop_tip``).
    """
    from reachbot.simulation.runner import drive

    loop = MujocoLoop3(sc, boom_mass=boom_mass, compiled=compiled, stop_tip=stop_tip, **options)
    run = drive(loop, sc.sim.dt, progress, chunk_steps)
    n = sc.n_booms
    drift = loop.drift[: len(run.log)]
    data = {f"mj_constraint_drift{i}": drift[:, i].copy() for i in range(n)}
    any_attached = np.isfinite(drift).any(axis=1)
    worst = np.full(len(drift), np.nan)
    worst[any_attached] = np.nanmax(drift[any_attached], axis=1)
    data["mj_constraint_drift"] = worst
    finite = worst[np.isfinite(worst)]
    summary = {
        "boom_mass": float(boom_mass),
        "constraint_timeconst": float(options.get("constraint_steps", CONSTRAINT_STEPS)
                                      * sc.sim.dt),
        "integrator": {"rk4": "RK4", "euler": "Euler"}[sc.sim.integrator],
        "end_effector_stage": sc.sim.end_effector_stage,
        "stop_tip": bool(stop_tip),
        "max_constraint_drift": float(finite.max()) if finite.size else None,
        "mean_constraint_drift": float(finite.mean()) if finite.size else None,
        "compiled_loop": loop.compiled,
    }
    return sc, run, data, summary
