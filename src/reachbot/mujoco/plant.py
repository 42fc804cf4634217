"""MuJoCo as the plant of our closed loop: same plan, controller, state machine and log.

:func:`simulate_mujoco` runs a scenario exactly as :func:`reachbot.api.simulate` does, except that
the plant integrated each step is MuJoCo's model of :mod:`reachbot.mujoco.mjcf` instead of our
analytic equations. The controller is the compiled kernel's own code
(:func:`reachbot.simulation.kernel.command_cs`, :func:`~reachbot.simulation.kernel.apply_limits`,
:func:`~reachbot.simulation.kernel._target_reached`, :func:`~reachbot.simulation.kernel._log_row`),
fed with states read from MuJoCo.

How one step of :func:`reachbot.simulation.kernel.run_chunk` maps
-----------------------------------------------------------------
1. Measure: the body state ``(x, y, phi, v_x, v_y, omega)`` is ``qpos``/``qvel`` of ``body_x,
   body_y, body_yaw``; the moving boom's ``(b, theta, b', theta')`` is ``qpos``/``qvel`` of its
   ``b{i}`` and ``theta{i}``. The anchored booms' grip points are the grip sites their ``connect``
   equalities hold them to.
2. Target reached (same test, same tolerances): finishing an end-effector move closes the gripper
   where the tip is: the grip site of (boom, new anchor) is moved to the tip and that equality is
   switched on (``data.eq_active``). Starting a move switches the boom's equality off. In the
   ``"frozen"`` mode the body is then held still as the paper assumes: all velocities are zeroed
   (our plant zeroes the body's) and the ``hold_*`` joint equalities lock the body's pose for the
   end-effector stage; in the ``"coupled"`` mode the body stays free.
3. Command, clip, noise: unchanged; the applied efforts go to ``data.ctrl`` (MuJoCo's own control
   clamping is disabled, so what the kernel applies, noise included, is what acts).
4. Plant: one ``mj_step`` (RK4 at the scenario's ``dt``, efforts held over the step).
5. Checks after the step (finite state, body speed, boom lengths from MuJoCo's joints) and the log
   row at every ``sim.log_interval``, with the same columns. Logged joint values and tip positions
   are MuJoCo's own (an anchored tip is off its grip point by the constraint drift, which is
   logged too as ``mj_constraint_drift{i}``).

The loop runs compiled: numba calls ``mj_step`` of the MuJoCo shared library directly, so the
only cost beyond MuJoCo's own step is our controller's. Where that library cannot be loaded the
same compiled controller step is driven from Python (slower, same result); setting the
environment variable ``REACHBOT_MUJOCO_PYLOOP=1`` forces that.
"""

from __future__ import annotations

import ctypes
import glob
import math
import os
from pathlib import Path

import numpy as np
from numba import njit

from reachbot._jit import jit
from reachbot.api import SimulationResult
from reachbot.model.kinematics import body_corners, tip_position, wrap_angle
from reachbot.mujoco.mjcf import (
    BOOM_MASS,
    CONSTRAINT_STEPS,
    N_BOOMS,
    MjIndex,
    load_model,
)
from reachbot.planning.waypoints import plan_waypoints
from reachbot.simulation import layout as L
from reachbot.simulation.kernel import (
    BODY,
    END_EFFECTOR,
    _log_row,
    grip_at_tip,
    step_trig,
    _target_reached,
    apply_limits,
    command_cs,
    fill_normal,
    seed_state,
)
from reachbot.simulation.runner import (
    CHUNK_STEPS, KernelRun, distribution_events, grip_events, new_istate, parameter_vector,
    scenario_anchor_normals,
)
from reachbot.simulation.state_machine import CLOSE_NONE, EV_NEXT, target_reached

# The kernel's setting without inlining: for control_step and for the rarely called helpers that
# control_step calls from several places (inlining each call site would double its compile time).
_compiled = njit(cache=True, error_model="numpy",
                 fastmath={"nsz", "arcp", "contract", "afn", "reassoc"})

# --- packed model addresses (one int64 array, see _pack_index) ------------------------------------
X_BODY_Q = 0      # 3 qpos addresses of body_x, body_y, body_yaw
X_BODY_D = 3      # 3 dof addresses
X_TH_Q = 6        # 4 theta{i} qpos
X_TH_D = 10       # 4 theta{i} dof
X_B_Q = 14        # 4 b{i} qpos
X_B_D = 18        # 4 b{i} dof
X_ACT = 22        # 8 actuators, 2 i + j
X_HOLD = 30       # 3 hold equalities
X_NANCH = 33      # number of anchors
X_GRIP = 34       # 4 n grip equalities (i n + j), then 4 n grip sites

# --- extra integer state of the MuJoCo loop ---------------------------------------------------------
M_STEPPED = 0     # a plant step was taken since the last control step (checks pending)
M_NEXT_LOG = 1    # next step to log
N_MSTATE = 2


def _pack_index(ix: MjIndex) -> np.ndarray:
    n = ix.grip_eq.shape[1]
    return np.concatenate([ix.body_qpos, ix.body_dof, ix.theta_qpos, ix.theta_dof, ix.b_qpos,
                           ix.b_dof, ix.actuator.reshape(-1), ix.hold_eq, [n],
                           ix.grip_eq.reshape(-1), ix.grip_site.reshape(-1)]).astype(np.int64)


@jit
def _read_body(qpos, qvel, ix, body):
    for j in range(3):
        body[j] = qpos[ix[X_BODY_Q + j]]
        body[3 + j] = qvel[ix[X_BODY_D + j]]


@jit
def _read_tip(qpos, qvel, ix, i, tip):
    tip[0] = qpos[ix[X_B_Q + i]]
    tip[1] = wrap_angle(qpos[ix[X_TH_Q + i]])
    tip[2] = qvel[ix[X_B_D + i]]
    tip[3] = qvel[ix[X_TH_D + i]]


@jit
def _mj_tip(qpos, ix, corners, i, body):
    """World position of boom i's tip from MuJoCo's joints (the kinematics of the model)."""
    return tip_position(body[0], body[1], body[2], corners[i, 0], corners[i, 1],
                        qpos[ix[X_B_Q + i]], qpos[ix[X_TH_Q + i]])


@_compiled
def _mj_log(log, drift, istate, prm, plan_wp, plan_target, body, ref_body, tip, corners, grips,
            attached, efforts, normals, stage, moving, k, qpos, qvel, ix):
    """A kernel log row, with MuJoCo's joint values and tips, and the constraint drift."""
    n = istate[L.S_NLOG]
    if n >= log.shape[0]:
        return
    row = log[n]
    _log_row(row, istate[L.S_STEP] * prm[L.P_DT], stage, moving, plan_wp[k], k, body, ref_body,
             plan_target[k, 0], plan_target[k, 1], tip, corners, grips, attached, efforts[0],
             efforts[1], normals, prm, -1, 0)
    for i in range(corners.shape[0]):
        o = L.L_BOOM0 + i * L.L_BOOM_STRIDE
        tx, ty = _mj_tip(qpos, ix, corners, i, body)
        row[o + L.B_B] = qpos[ix[X_B_Q + i]]
        row[o + L.B_THETA] = wrap_angle(qpos[ix[X_TH_Q + i]])
        row[o + L.B_BDOT] = qvel[ix[X_B_D + i]]
        row[o + L.B_THDOT] = qvel[ix[X_TH_D + i]]
        row[o + L.B_TIPX] = tx
        row[o + L.B_TIPY] = ty
        if attached[i]:
            drift[n, i] = math.hypot(tx - grips[i, 0], ty - grips[i, 1])
        else:
            drift[n, i] = np.nan
    istate[L.S_NLOG] = n + 1


@jit
def _hold(on, qpos, qpos0, eq_active, eq_data, ix):
    """Switch the body-holding joint equalities on (at the current pose) or off."""
    for j in range(3):
        e = ix[X_HOLD + j]
        if on:
            if not eq_active[e]:
                a = ix[X_BODY_Q + j]
                eq_data[e, 0] = qpos[a] - qpos0[a]
                eq_active[e] = True
        else:
            eq_active[e] = False


@_compiled
def _mj_begin_target(stage, moving, target, body, tip, grips, attached, held, ref_body, coupled,
                     qpos, qvel, qpos0, eq_active, eq_data, ix):
    """:func:`reachbot.simulation.kernel._begin_target` acting on MuJoCo: a body target becomes the
    reference and frees the body; the first target of an end-effector move opens the boom's
    gripper (its equality off) and, held body, stops and holds the body."""
    if stage == BODY:
        ref_body[0] = target[0]
        ref_body[1] = target[1]
        ref_body[2] = target[2]
        for j in range(3, 9):
            ref_body[j] = 0.0
        _hold(False, qpos, qpos0, eq_active, eq_data, ix)
    elif attached[moving]:
        attached[moving] = False
        a = held[moving]
        eq_active[ix[X_GRIP + moving * ix[X_NANCH] + a]] = False
        held[moving] = -1
        if not coupled:
            for j in range(qvel.shape[0]):
                qvel[j] = 0.0
            for j in range(3, 6):
                body[j] = 0.0
            _hold(True, qpos, qpos0, eq_active, eq_data, ix)
        _read_tip(qpos, qvel, ix, moving, tip)


@_compiled
def control_step(prm, kp, kd, ee_kp, ee_kd, corners, plan_kind, plan_boom, plan_anchor, plan_wp,
                 plan_final, plan_target, qpos, qvel, qpos0, ctrl, eq_active, eq_data, site_pos,
                 ix, body, tip, grips, attached, held, ref_body, efforts, istate, mstate, rng,
                 clip_count, reached_step, log, drift, scratch, normals, anchor_normals):
    """One iteration of the closed loop around MuJoCo, up to (not including) the plant step.

    First the checks of the step just taken (if any), then the state machine, the command, the
    limits and the log row, exactly as in :func:`reachbot.simulation.kernel.run_chunk`; the
    applied efforts are written to ``ctrl``.

    Returns
    -------
    int
        1 if the caller must now take one ``mj_step``; 0 if the run has ended (``istate`` holds
        the status).
    """
    if istate[L.S_STATUS] != L.STATUS_RUNNING:
        return 0
    n = corners.shape[0]
    coupled = prm[L.P_COUPLED] > 0.0
    cmd = efforts[0]
    applied = efforts[1]
    noise = scratch[0]
    r = scratch[1]
    x = scratch[2]
    k = istate[L.S_TARGET]
    step = istate[L.S_STEP]
    stage = plan_kind[k]
    moving = plan_boom[k]
    _read_body(qpos, qvel, ix, body)
    if stage == END_EFFECTOR and not attached[moving]:
        _read_tip(qpos, qvel, ix, moving, tip)
    if mstate[M_STEPPED]:
        mstate[M_STEPPED] = 0
        status = L.STATUS_RUNNING
        for j in range(qpos.shape[0]):
            if not math.isfinite(qpos[j]):
                status = L.STATUS_DIVERGED
        for j in range(qvel.shape[0]):
            if not math.isfinite(qvel[j]):
                status = L.STATUS_DIVERGED
        if body[3] * body[3] + body[4] * body[4] > prm[L.P_MAX_SPEED] ** 2:
            status = L.STATUS_DIVERGED
        if status == L.STATUS_RUNNING and (stage != BODY or step == mstate[M_NEXT_LOG]):
            for i in range(n):
                if attached[i] and stage != BODY and not coupled:
                    continue
                if attached[i] or i == moving:
                    b = qpos[ix[X_B_Q + i]]
                    if b > prm[L.P_B_MAX] or b < prm[L.P_B_MIN]:
                        status = L.STATUS_BOOM_RANGE
                        istate[L.S_FAIL_BOOM] = i
        if status != L.STATUS_RUNNING:
            istate[L.S_STATUS] = status
            _mj_log(log, drift, istate, prm, plan_wp, plan_target, body, ref_body, tip, corners,
                    grips, attached, efforts, normals, stage, moving, k, qpos, qvel, ix)
            return 0
    if step == 0 and k == 0:
        _mj_begin_target(stage, moving, plan_target[k], body, tip, grips, attached, held,
                         ref_body, coupled, qpos, qvel, qpos0, eq_active, eq_data, ix)
    c, s, ca, sa = step_trig(stage, body, tip)
    if _target_reached(stage, moving, body, c, s, tip, ca, sa, plan_target[k, 0],
                       plan_target[k, 1], plan_target[k, 2], corners, prm):
        # the shared state machine (no grip is lost on this plant: no re-grasp, no lost stance)
        close, event = target_reached(istate, reached_step, plan_kind, plan_boom, plan_wp,
                                      plan_final, False, step)
        if close != CLOSE_NONE:
            tx, ty = grip_at_tip(moving, body, tip, corners, grips, attached)
            a = plan_anchor[k]
            site = ix[X_GRIP + n * ix[X_NANCH] + moving * ix[X_NANCH] + a]
            site_pos[site, 0] = tx
            site_pos[site, 1] = ty
            site_pos[site, 2] = 0.0
            eq_active[ix[X_GRIP + moving * ix[X_NANCH] + a]] = True
            held[moving] = a
            normals[moving, 0] = anchor_normals[a, 0]
            normals[moving, 1] = anchor_normals[a, 1]
        if event != EV_NEXT:
            _mj_log(log, drift, istate, prm, plan_wp, plan_target, body, ref_body, tip, corners,
                    grips, attached, efforts, normals, stage, moving, k, qpos, qvel, ix)
            return 0
        k = istate[L.S_TARGET]
        stage = plan_kind[k]
        moving = plan_boom[k]
        _mj_begin_target(stage, moving, plan_target[k], body, tip, grips, attached, held,
                         ref_body, coupled, qpos, qvel, qpos0, eq_active, eq_data, ix)
        c, s, ca, sa = step_trig(stage, body, tip)
    if step >= istate[L.S_MAX_STEPS]:
        istate[L.S_STATUS] = L.STATUS_TIMEOUT
        _mj_log(log, drift, istate, prm, plan_wp, plan_target, body, ref_body, tip, corners,
                grips, attached, efforts, normals, stage, moving, k, qpos, qvel, ix)
        return 0
    command_cs(stage, moving, body, c, s, tip, ca, sa, ref_body, plan_target[k, 0],
               plan_target[k, 1], corners, grips, attached, prm, kp, kd, ee_kp, ee_kd, cmd, r, x)
    if prm[L.P_NOISE] > 0.0:
        fill_normal(rng, prm[L.P_NOISE], noise)
    apply_limits(cmd, prm, noise, applied, clip_count)
    if step == mstate[M_NEXT_LOG]:
        mstate[M_NEXT_LOG] += istate[L.S_LOG_EVERY]
        _mj_log(log, drift, istate, prm, plan_wp, plan_target, body, ref_body, tip, corners,
                grips, attached, efforts, normals, stage, moving, k, qpos, qvel, ix)
    for i in range(n):
        ctrl[ix[X_ACT + 2 * i]] = applied[i, 0]
        ctrl[ix[X_ACT + 2 * i + 1]] = applied[i, 1]
    istate[L.S_STEP] = step + 1
    mstate[M_STEPPED] = 1
    return 1


# --- the compiled loop: numba calls MuJoCo's C mj_step ------------------------------------------
def _find_mj_step():
    """``mj_step`` of the shared library the ``mujoco`` bindings use, as a ctypes function of two
    addresses, or ``None`` (no library found, or one of another MuJoCo version)."""
    import mujoco

    folder = Path(mujoco.__file__).parent
    names = [folder / f"libmujoco.so.{mujoco.__version__}"]
    names += [Path(p) for p in sorted(glob.glob(str(folder / "libmujoco*.so*")))]
    names += [Path(p) for p in sorted(glob.glob(str(folder / "libmujoco*.dylib")))]
    names += [folder / "mujoco.dll"]
    for path in names:
        if not path.exists():
            continue
        try:
            lib = ctypes.CDLL(os.fspath(path))
            version = lib.mj_versionString
            version.restype = ctypes.c_char_p
            if version().decode() != mujoco.mj_versionString():
                continue
            fn = lib.mj_step
        except (OSError, AttributeError, UnicodeDecodeError):
            continue
        fn.argtypes = [ctypes.c_size_t, ctypes.c_size_t]
        fn.restype = None
        return fn
    return None


_MJ_STEP = None if os.environ.get("REACHBOT_MUJOCO_PYLOOP") else _find_mj_step()
_loop = None


def _compiled_loop():
    """The numba loop around ``control_step`` and ``mj_step`` (compiled on first use)."""
    global _loop
    if _loop is None and _MJ_STEP is not None:
        mj_step = _MJ_STEP

        @njit
        def loop(n_steps, model_ptr, data_ptr, args):
            for _ in range(n_steps):
                if control_step(*args) == 0:
                    break
                mj_step(model_ptr, data_ptr)
            return args[27][L.S_STATUS]

        _loop = loop
    return _loop


def check_mujoco_options(scenario) -> None:
    """Refuse the options that only the built-in plant simulates (exit 2 from the CLI).

    Raises
    ------
    reachbot.errors.ScenarioError
    """
    from reachbot.errors import ScenarioError

    if scenario.dimension == 3:
        from reachbot.mujoco.plant3d import check_mujoco_options3

        return check_mujoco_options3(scenario)
    from reachbot.scenario.schema import refuse_boom_layout

    refuse_boom_layout(scenario, "the MuJoCo plant")
    if scenario.controller.distribution != "pinv":
        raise ScenarioError("controller.distribution", f"{scenario.controller.distribution!r} "
                            "runs on the built-in plant only; the MuJoCo plant uses 'pinv'")
    refuse_grip_loss(scenario, "--plant analytic")


def refuse_grip_loss(scenario, hint: str) -> None:
    """Refuse a scenario whose grips may let go (``[failure]`` or ``sim.grip_release``): the
    MuJoCo plants keep every grip. ``hint`` closes the message in parentheses.

    Raises
    ------
    reachbot.errors.ScenarioError
    """
    from reachbot.errors import ScenarioError

    if scenario.failure is not None:
        raise ScenarioError("failure", f"grasp failures run on the built-in plant only ({hint})")
    if scenario.sim.grip_release:
        raise ScenarioError("sim.grip_release", "grips letting go run on the built-in plant only "
                            f"({hint})")


class MujocoLoop:
    """The arrays of one run around a MuJoCo model, ready for :func:`control_step`.

    Parameters
    ----------
    scenario : reachbot.scenario.Scenario
    boom_mass : float
        Mass of each boom in the MuJoCo model, kg.
    compiled : bool or None
        Drive ``mj_step`` from compiled code (``None``: when available).
    **options
        Further keywords of :func:`reachbot.mujoco.mjcf.build_mjcf`.
    """

    def __init__(self, scenario, boom_mass: float = BOOM_MASS, compiled: bool | None = None,
                 **options):
        import mujoco

        check_mujoco_options(scenario)
        self.scenario = scenario
        self.boom_mass = boom_mass
        self.options = options
        sim = scenario.sim
        options.setdefault("visual_booms", False)
        self.model, self.data, self.index = load_model(scenario, boom_mass, **options)
        m = self.model
        # The kernel clips (and adds noise after clipping); NaN must propagate to be detected.
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CLAMPCTRL)
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
        self.plan = plan_waypoints(scenario)
        self.prm = parameter_vector(scenario)
        self.corners = body_corners(*scenario.robot.body_size)
        anchors = np.asarray(scenario.world.anchors, float)
        self.body = np.zeros(6)
        self.body[:3] = scenario.start.body
        self.tip = np.zeros(4)
        self.grips = anchors[list(scenario.start.grasp)].copy()
        self.attached = np.ones(N_BOOMS, dtype=np.bool_)
        self.held = np.array(scenario.start.grasp, dtype=np.int64)
        self.ref_body = np.zeros(9)
        self.ref_body[:3] = scenario.start.body
        c = scenario.controller
        self.gains = tuple(np.array(g, float) for g in (c.body_kp, c.body_kd, c.ee_kp, c.ee_kd))
        self.efforts = np.zeros((2, N_BOOMS, 2))
        self.log_every = max(1, round(sim.log_interval / sim.dt))
        self.max_steps = math.ceil(sim.max_time / sim.dt - 1e-9)
        self.istate = new_istate(self.log_every, self.max_steps)
        self.mstate = np.zeros(N_MSTATE, dtype=np.int64)
        self.rng = seed_state(sim.seed)
        self.clip_count = np.zeros((N_BOOMS, 2), dtype=np.int64)
        self.reached_step = np.full(len(self.plan.kind), -1, dtype=np.int64)
        rows = self.max_steps // self.log_every + 3
        self.log = L.empty_log(rows)
        self.drift = np.full((rows, N_BOOMS), np.nan)
        self.scratch = np.zeros((3, N_BOOMS, 2))
        self.anchor_normals = scenario_anchor_normals(scenario)
        self.normals = self.anchor_normals[list(scenario.start.grasp)].copy()
        self.ix = _pack_index(self.index)
        self.loop = _compiled_loop() if compiled is not False else None
        if compiled and self.loop is None:
            raise RuntimeError("the MuJoCo shared library could not be loaded for the compiled loop")
        d = self.data
        p = self.plan
        self.args = (self.prm, *self.gains, self.corners, p.kind, p.boom, p.anchor, p.waypoint,
                     p.final, p.target, d.qpos, d.qvel, m.qpos0, d.ctrl, d.eq_active, m.eq_data,
                     m.site_pos, self.ix, self.body, self.tip, self.grips, self.attached,
                     self.held, self.ref_body, self.efforts, self.istate, self.mstate, self.rng,
                     self.clip_count, self.reached_step, self.log, self.drift, self.scratch,
                     self.normals, self.anchor_normals)
        assert self.args[27] is self.istate  # the compiled loop reads the status there

    @property
    def compiled(self) -> bool:
        """Whether ``mj_step`` is driven from compiled code."""
        return self.loop is not None

    def advance(self, n_steps: int) -> int:
        """Run up to ``n_steps`` more steps; returns the status code."""
        if self.loop is not None:
            return int(self.loop(n_steps, self.model._address, self.data._address, self.args))
        import mujoco

        m, d, args = self.model, self.data, self.args
        for _ in range(n_steps):
            if control_step(*args) == 0:
                break
            mujoco.mj_step(m, d)
        return int(self.istate[L.S_STATUS])

    def finish(self) -> KernelRun:
        """The run's outputs as a :class:`reachbot.simulation.runner.KernelRun`."""
        n = self.istate[L.S_NLOG]
        return KernelRun(plan=self.plan, log=self.log[:n], status=int(self.istate[L.S_STATUS]),
                         steps=int(self.istate[L.S_STEP]), target=int(self.istate[L.S_TARGET]),
                         fail_boom=int(self.istate[L.S_FAIL_BOOM]),
                         reached_step=self.reached_step.copy(), clip_count=self.clip_count.copy(),
                         dt=float(self.prm[L.P_DT]), grips=grip_events(self.istate),
                         distribution=distribution_events(self.istate))


# --- the public entry point ----------------------------------------------------------------------
class MujocoResult(SimulationResult):
    """A :class:`reachbot.api.SimulationResult` whose plant was MuJoCo.

    ``data`` also holds ``mj_constraint_drift{i}`` (m: distance of anchored tip i from its grip
    point in MuJoCo, NaN while the boom moves) and ``mj_constraint_drift`` (their largest per
    row); the trajectory table, and so the ``trajectory.parquet`` written by :meth:`save`, carries
    them as extra columns. ``metrics["plant"]`` is ``"mujoco"`` and ``metrics["mujoco"]``
    summarises the model and the drift.
    """

    DRIFT_COLUMNS = tuple(f"mj_constraint_drift{i}" for i in range(N_BOOMS)) + ("mj_constraint_drift",)

    def table(self):
        import pyarrow as pa

        table = super().table()
        for name in self.DRIFT_COLUMNS:
            table = table.append_column(name, pa.array(self.data[name]))
        return table


def mujoco_versions() -> dict:
    """:func:`reachbot.api.versions` plus MuJoCo's."""
    import mujoco

    from reachbot.api import versions

    return {**versions(), "mujoco": mujoco.__version__}


def simulate_mujoco(scenario=None, *, progress=None, boom_mass: float = BOOM_MASS,
                    compiled: bool | None = None, chunk_steps: int = CHUNK_STEPS, **overrides):
    """Simulate a scenario with MuJoCo as the plant (same controller, plan and log as ours).

    Parameters
    ----------
    scenario : Scenario, str, pathlib.Path or None
        As for :func:`reachbot.api.simulate` (``None``: the default hallway).
    progress : callable or None
        ``progress(sim_time, targets_done, n_targets)``, called every ``chunk_steps`` steps.
    boom_mass : float
        Mass of each boom in the MuJoCo model, kg (our booms are massless).
    compiled : bool or None
        Drive ``mj_step`` from compiled code; ``None`` when the library is available.
    chunk_steps : int
        Steps between progress calls; results do not depend on it.
    **overrides
        Dotted-key scenario overrides, e.g. ``**{"sim.end_effector_stage": "coupled"}``.

    Returns
    -------
    MujocoResult
        A :class:`reachbot.api.SimulationResult` with the MuJoCo constraint drift in ``data``
        and ``metrics["mujoco"]``; ``.save()`` writes the same run folder as for our plant. A
        3D scenario runs on :mod:`reachbot.mujoco.plant3d` and gives a
        :class:`reachbot.mujoco.plant3d.MujocoResult3` (a :class:`reachbot.api.SpatialResult`).

    Raises
    ------
    reachbot.errors.ScenarioError
        If the scenario (with overrides) is malformed or impossible.
    """
    from reachbot.analysis.metrics import run_metrics
    from reachbot.api import failure_message
    from reachbot.scenario.loader import resolve
    from reachbot.simulation.runner import drive

    sc = resolve(scenario, **overrides)
    if sc.dimension == 3:
        from reachbot.mujoco.plant3d import simulate_mujoco3

        return simulate_mujoco3(sc, progress=progress, boom_mass=boom_mass, compiled=compiled,
                                chunk_steps=chunk_steps)
    loop = MujocoLoop(sc, boom_mass=boom_mass, compiled=compiled)
    run = drive(loop, sc.sim.dt, progress, chunk_steps)
    data = {name: run.log[:, j] for j, name in enumerate(L.COLUMNS)}
    drift = loop.drift[: len(run.log)]
    for i in range(N_BOOMS):
        data[f"mj_constraint_drift{i}"] = drift[:, i].copy()
    any_attached = np.isfinite(drift).any(axis=1)
    worst = np.full(len(drift), np.nan)
    worst[any_attached] = np.nanmax(drift[any_attached], axis=1)
    data["mj_constraint_drift"] = worst
    metrics = run_metrics(data, run, sc)
    finite = worst[np.isfinite(worst)]
    metrics["plant"] = "mujoco"
    metrics["mujoco"] = {
        "boom_mass": float(boom_mass),
        "constraint_timeconst": float(CONSTRAINT_STEPS * sc.sim.dt),
        "integrator": {"rk4": "RK4", "euler": "Euler"}[sc.sim.integrator],
        "end_effector_stage": sc.sim.end_effector_stage,
        "max_constraint_drift": float(finite.max()) if finite.size else None,
        "mean_constraint_drift": float(finite.mean()) if finite.size else None,
        "compiled_loop": loop.compiled,
    }
    return MujocoResult(scenario=sc, data=data, metrics=metrics, run=run,
               message=failure_message(run, sc), _versions=mujoco_versions())
