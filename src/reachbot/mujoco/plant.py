"""MuJoCo as the plant of our closed loop: same plan, controller, state machine and log.

:func:`run_mujoco` runs a scenario exactly as :func:`reachbot.api.simulate` does, except that
the plant integrated each step is MuJoCo's model of :mod:`reachbot.mujoco.mjcf` instead of our
analytic equations: any planar robot (3 to 16 booms), every force distribution, grasp failures
and grips that let go. The decisions are the kernel's own code, fed with states read from
MuJoCo: the shared state machine (:mod:`reachbot.simulation.state_machine`), the reached test,
the command with its force distribution (:func:`reachbot.simulation.kernel.command_joint`), the
limits and noise, the slip test (:func:`~reachbot.simulation.kernel.slipping_grip`) and the log
row (:func:`~reachbot.simulation.kernel._log_row`). The run's arrays are the kernel's
(:class:`reachbot.simulation.runner.KernelState`).

How one step of :func:`reachbot.simulation.kernel.run_chunk` maps
-----------------------------------------------------------------
The MuJoCo operations are small compiled functions, the plant's side of the loop:
:func:`mj_read_state` (the state back from MuJoCo), :func:`mj_grip_close`,
:func:`mj_grip_release`, :func:`mj_hold_body` and :func:`mj_stop_body` (the held body), and the
plant step, MuJoCo's C ``mj_step`` (:func:`compiled_loop`).

1. Measure (:func:`mj_read_state`): the body state ``(x, y, phi, v_x, v_y, omega)`` is
   ``qpos``/``qvel`` of ``body_x, body_y, body_yaw``; the joint state ``(b, theta, b',
   theta')`` of the boom without a grip (the moving one, or one that let go) is ``qpos``/``qvel``
   of its ``b{i}`` and ``theta{i}``. The anchored booms' grip points are the grip sites their
   ``connect`` equalities hold them to.
2. Target reached (same test, same tolerances, the state machine's transitions): closing a
   gripper where the tip is (the end of a move, or a re-grasp of the lost anchor) moves the grip
   site of (boom, anchor) to the tip and switches that equality on (``data.eq_active``,
   :func:`mj_grip_close`); as our plant does, the end-effector stops there (the boom's joint
   rates are set to hold the tip still; its momentum is not passed to the body). Starting a move switches the boom's equality off
   (:func:`mj_grip_release`). In the ``"frozen"`` mode the body is then held still as the paper
   assumes: the velocities are zeroed (our plant zeroes the body's) and the ``hold_*`` joint
   equalities lock the body's pose for the end-effector stage; in the ``"coupled"`` mode the
   body stays free.
3. A grip that lets go (the scenario's ``[failure]`` when due, or with ``sim.grip_release`` a
   grip whose cone the applied efforts exceed) switches its equality off: the end-effector body
   then moves with its boom under the boom's efforts, in MuJoCo's own dynamics. The controller
   believes it anchored for the detection delay, then holds its tip at the lost anchor; with
   ``controller.regrasp`` it grips that anchor again at the end of the body waypoint.
4. Command, distribution, clip, noise: unchanged; the applied efforts go to ``data.ctrl``
   (MuJoCo's own control clamping is disabled, so what the kernel applies, noise included, is
   what acts).
5. Plant: one ``mj_step`` (RK4 at the scenario's ``dt``, efforts held over the step).
6. Checks after the step (finite state, body speed, boom lengths from MuJoCo's joints) and the log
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
from reachbot.model.kinematics import boom_joints_cs, tip_position, wrap_angle
from reachbot.mujoco.mjcf import BOOM_MASS, CONSTRAINT_STEPS, MjIndex, load_model
from reachbot.simulation import layout as L
from reachbot.simulation.kernel import (
    BODY, END_EFFECTOR, _log_row, _target_reached, apply_limits, command_joint, fill_normal,
    grip_at_tip, slipping_grip, step_trig, tip_joint_state,
)
from reachbot.simulation.layout import LOST_FORCED, LOST_SLIP
from reachbot.simulation.runner import CHUNK_STEPS, KernelRun, distribution_events, grip_events
from reachbot.simulation.state_machine import (
    CLOSE_NEW, CLOSE_NONE, EV_DONE, EV_LOST, active_target, controller_belief, failure_due,
    let_go, target_reached,
)

# The kernel's setting without inlining: for control_step and for the rarely called helpers that
# control_step calls from several places (inlining each call site would double its compile time).
_compiled = njit(cache=True, error_model="numpy",
                 fastmath={"nsz", "arcp", "contract", "afn", "reassoc"})

# --- model addresses (see model_addresses) --------------------------------------------------------
#: Rows of the body address array: ``qpos`` and dof addresses of ``body_x, body_y, body_yaw``,
#: and the ``hold_*`` equalities.
A_Q = 0
A_D = 1
A_HOLD = 2
#: Columns of the per-boom address array.
J_TH_Q = 0        # theta{i} qpos
J_TH_D = 1        # theta{i} dof
J_B_Q = 2         # b{i} qpos
J_B_D = 3         # b{i} dof
J_FORCE = 4       # actuator force{i}
J_TORQUE = 5      # actuator torque{i}

# --- extra state of the MuJoCo loop -----------------------------------------------------------------
M_STEPPED = 0     # a plant step was taken since the last control step (checks pending)
M_NEXT_LOG = 1    # next step to log
M_JOINT_K = 2     # the target whose joint target (b_d, th_d) is held in the float state (-1: none)
N_MSTATE = 3


def model_addresses(ix: MjIndex) -> tuple[np.ndarray, np.ndarray]:
    """The addresses the compiled loop reads, as two int64 arrays.

    Returns
    -------
    body : numpy.ndarray of int64, shape (3, 3)
        Rows ``A_Q, A_D, A_HOLD``: ``qpos`` addresses, dof addresses and hold equalities of
        ``(x, y, yaw)``.
    booms : numpy.ndarray of int64, shape (n, 6)
        Columns ``J_*``: ``qpos`` and dof of ``theta{i}`` and ``b{i}``, the actuators
        ``force{i}`` and ``torque{i}``.
    """
    body = np.array([ix.body_qpos, ix.body_dof, ix.hold_eq], dtype=np.int64)
    booms = np.column_stack([ix.theta_qpos, ix.theta_dof, ix.b_qpos, ix.b_dof,
                             ix.actuator[:, 0], ix.actuator[:, 1]]).astype(np.int64)
    return body, booms


# --- the MuJoCo operations of one step (the plant's side of the closed loop) ------------------------
@jit
def _read_tip(qpos, qvel, jix, i, tip):
    """Boom ``i``'s joint state ``(b, theta, b', theta')`` from MuJoCo's ``b{i}``, ``theta{i}``."""
    tip[0] = qpos[jix[i, J_B_Q]]
    tip[1] = wrap_angle(qpos[jix[i, J_TH_Q]])
    tip[2] = qvel[jix[i, J_B_D]]
    tip[3] = qvel[jix[i, J_TH_D]]


@jit
def mj_read_state(qpos, qvel, bix, jix, free, body, tip):
    """Read the plant state back from MuJoCo.

    Parameters
    ----------
    qpos, qvel : numpy.ndarray
        MuJoCo's ``data.qpos``, ``data.qvel``.
    bix, jix : numpy.ndarray of int64
        :func:`model_addresses`.
    free : int
        The boom without a grip (moving, or lost), whose joint state goes to ``tip``; -1: none.
    body : numpy.ndarray, shape (6,)
        Receives ``(x, y, phi, v_x, v_y, omega)`` (m, rad, m/s, rad/s; ``C_w``).
    tip : numpy.ndarray, shape (4,)
        Receives ``(b, theta, b', theta')`` of boom ``free`` (m, rad, m/s, rad/s).
    """
    for j in range(3):
        body[j] = qpos[bix[A_Q, j]]
        body[3 + j] = qvel[bix[A_D, j]]
    if free >= 0:
        _read_tip(qpos, qvel, jix, free, tip)


@jit
def mj_grip_close(i, a, tx, ty, body, corners, held, qvel, eq_active, site_pos, grip_eq,
                  grip_site, jix, tip):
    """Boom ``i``'s gripper closes on anchor ``a`` at ``(tx, ty)`` (m, ``C_w``: where the tip is,
    :func:`reachbot.simulation.kernel.grip_at_tip`): the grip site of ``(i, a)`` moves there and
    its ``connect`` equality is switched on; ``held[i] = a``. Our plant stops the end-effector
    there (its momentum is not passed to the body); so does this, by setting the boom's joint
    rates to those that hold the tip still in the world at the body's velocity ``body`` (the
    joint state of a tip at rest, :func:`reachbot.simulation.kernel.tip_joint_state`, written to
    ``tip``; the body's rates are untouched) instead of letting the soft constraint stop it over
    a few steps and push the body (as :func:`reachbot.mujoco.plant3d.mj_grip_close3` does in
    3D)."""
    site = grip_site[i, a]
    site_pos[site, 0] = tx
    site_pos[site, 1] = ty
    site_pos[site, 2] = 0.0
    eq_active[grip_eq[i, a]] = True
    held[i] = a
    tip_joint_state(body, corners, i, tx, ty, 0.0, 0.0, tip)
    qvel[jix[i, J_B_D]] = tip[2]
    qvel[jix[i, J_TH_D]] = tip[3]


@jit
def mj_grip_release(i, held, eq_active, grip_eq, qpos, qvel, jix, tip):
    """Boom ``i``'s gripper lets go: the ``connect`` equality of its anchor ``held[i]`` is
    switched off (``held[i]`` keeps the anchor, for a re-grasp), so that the end-effector body
    moves with the boom under the boom's efforts alone; its joint state is read into ``tip``.
    The caller marks the boom free (``attached``) as the kernel does."""
    eq_active[grip_eq[i, held[i]]] = False
    _read_tip(qpos, qvel, jix, i, tip)


@jit
def _mj_let_go(i, cause, step, stage, istate, attached, held, eq_active, grip_eq, qpos, qvel,
               jix, tip):
    """Boom ``i``'s grip lets go (``cause``, the state machine's
    :func:`reachbot.simulation.state_machine.let_go`): if the boom may become free it does, in the
    run state and in MuJoCo (:func:`mj_grip_release`), and this returns True; False if the stance
    is lost (the run ends)."""
    if not let_go(istate, i, cause, step, stage):
        return False
    attached[i] = False
    mj_grip_release(i, held, eq_active, grip_eq, qpos, qvel, jix, tip)
    return True


@jit
def mj_hold_body(on, qpos, qpos0, eq_active, eq_data, bix):
    """Switch the body-holding joint equalities on (at the current pose) or off (the held body
    of ``sim.end_effector_stage = "frozen"``)."""
    for j in range(3):
        e = bix[A_HOLD, j]
        if on:
            if not eq_active[e]:
                q = bix[A_Q, j]
                eq_data[e, 0] = qpos[q] - qpos0[q]
                eq_active[e] = True
        else:
            eq_active[e] = False


@jit
def mj_stop_body(qvel, bix, jix, attached, body):
    """The held body's stop: the body's velocity and the joint rates of the anchored booms (which
    follow it) are set to zero, in MuJoCo and in ``body``; a boom without a grip keeps its
    rates (as in :func:`reachbot.simulation.kernel._stop_body`)."""
    for j in range(3):
        qvel[bix[A_D, j]] = 0.0
        body[3 + j] = 0.0
    for i in range(jix.shape[0]):
        if attached[i]:
            qvel[jix[i, J_TH_D]] = 0.0
            qvel[jix[i, J_B_D]] = 0.0


@jit
def _mj_tip(qpos, jix, corners, i, body):
    """World position of boom i's tip from MuJoCo's joints (the kinematics of the model)."""
    return tip_position(body[0], body[1], body[2], corners[i, 0], corners[i, 1],
                        qpos[jix[i, J_B_Q]], qpos[jix[i, J_TH_Q]])


@_compiled
def _mj_log(log, drift, istate, prm, plan_wp, gx, gy, body, ref_body, tip, corners, grips,
            attached, efforts, normals, stage, moving, k, qpos, qvel, jix):
    """A kernel log row (:func:`reachbot.simulation.kernel._log_row`), with MuJoCo's joint values
    and tips, and the constraint drift."""
    n = istate[L.S_NLOG]
    if n >= log.shape[0]:
        return
    row = log[n]
    _log_row(row, istate[L.S_STEP] * prm[L.P_DT], stage, moving, plan_wp[k], k, body, ref_body,
             gx, gy, tip, corners, grips, attached, efforts[0], efforts[1], normals, prm,
             istate[L.S_FREE], istate[L.S_DIST_LAST])
    for i in range(corners.shape[0]):
        o = L.L_BOOM0 + i * L.L_BOOM_STRIDE
        tx, ty = _mj_tip(qpos, jix, corners, i, body)
        row[o + L.B_B] = qpos[jix[i, J_B_Q]]
        row[o + L.B_THETA] = wrap_angle(qpos[jix[i, J_TH_Q]])
        row[o + L.B_BDOT] = qvel[jix[i, J_B_D]]
        row[o + L.B_THDOT] = qvel[jix[i, J_TH_D]]
        row[o + L.B_TIPX] = tx
        row[o + L.B_TIPY] = ty
        if attached[i]:
            drift[n, i] = math.hypot(tx - grips[i, 0], ty - grips[i, 1])
        else:
            drift[n, i] = np.nan
    istate[L.S_NLOG] = n + 1


@_compiled
def _mj_begin_target(stage, moving, gx, gy, gphi, body, tip, attached, held, ref_body, coupled,
                     qpos, qvel, qpos0, eq_active, eq_data, bix, jix, grip_eq):
    """:func:`reachbot.simulation.kernel._begin_target` acting on MuJoCo: a body target becomes
    the reference and frees the body; the first target of an end-effector move opens the boom's
    gripper (:func:`mj_grip_release`) and, held body, stops the robot (the opened tip at rest)
    and holds the body (:func:`mj_hold_body`); a held body is stopped and held for any later
    end-effector target too (a re-grasp's)."""
    if stage == BODY:
        ref_body[0] = gx
        ref_body[1] = gy
        ref_body[2] = gphi
        for j in range(3, 9):
            ref_body[j] = 0.0
        mj_hold_body(False, qpos, qpos0, eq_active, eq_data, bix)
        return
    if attached[moving]:
        attached[moving] = False
        if not coupled:
            for j in range(qvel.shape[0]):
                qvel[j] = 0.0
        mj_grip_release(moving, held, eq_active, grip_eq, qpos, qvel, jix, tip)
    elif not coupled:
        mj_stop_body(qvel, bix, jix, attached, body)
    if not coupled:
        for j in range(3, 6):
            body[j] = 0.0
        mj_hold_body(True, qpos, qpos0, eq_active, eq_data, bix)


@_compiled
def control_step(prm, kp, kd, ee_kp, ee_kd, settings, corners, plan_kind, plan_boom, plan_anchor,
                 plan_wp, plan_final, plan_target, anchor_normals, qpos, qvel, qpos0, ctrl,
                 eq_active, eq_data, site_pos, bix, jix, grip_eq, grip_site, body, tip, grips,
                 normals, attached, held, ref_body, efforts, istate, mstate, joint_target, rng,
                 clip_count, reached_step, log, drift, pairs, vecs, belief):
    """One iteration of the closed loop around MuJoCo, up to (not including) the plant step.

    The step of :func:`reachbot.simulation.kernel.run_chunk` in its order, with MuJoCo as the
    plant: first the checks of the step just taken (if any; finite state, body speed, boom
    lengths from MuJoCo's joints); then the shared state machine
    (:mod:`reachbot.simulation.state_machine`: target switching and re-grasp, timeout, the forced
    failure, letting go, the controller's belief during the detection delay), the kernel's
    command with its force distribution (:func:`reachbot.simulation.kernel.command_joint`),
    limits and noise, its slip test (:func:`~reachbot.simulation.kernel.slipping_grip`) and the
    log row. Grippers close (:func:`mj_grip_close`) and let go (:func:`mj_grip_release`) by
    switching their ``connect`` equalities; the applied efforts are written to ``ctrl``.

    Parameters
    ----------
    prm, kp, kd, ee_kp, ee_kd, settings, corners, plan_*, anchor_normals
        As in :func:`~reachbot.simulation.kernel.run_chunk`.
    qpos, qvel, qpos0, ctrl, eq_active, eq_data, site_pos
        MuJoCo's arrays (``data.qpos``, ``data.qvel``, ``model.qpos0``, ``data.ctrl``,
        ``data.eq_active``, ``model.eq_data``, ``model.site_pos``), changed in place.
    bix, jix : numpy.ndarray of int64
        :func:`model_addresses`.
    grip_eq, grip_site : numpy.ndarray of int64, shape (n, n_anchors)
        Equality and site of boom i on anchor j.
    body, tip, grips, normals, attached, ref_body, efforts, istate, rng, clip_count,
    reached_step, log, pairs, vecs, belief
        As in :func:`~reachbot.simulation.kernel.run_chunk` (``tip`` holds the joint state of
        the boom without a grip, read from MuJoCo).
    held : numpy.ndarray of int64, shape (n,)
        The anchor whose equality each boom last closed (kept while it has no grip).
    mstate : numpy.ndarray of int64, shape (N_MSTATE,)
        ``M_*``: checks pending, next logged step, the target of ``joint_target``.
    joint_target : numpy.ndarray, shape (2,)
        The moving boom's joint target ``(b_d, th_d)`` (m, rad), held over a held-body move.
    drift : numpy.ndarray, shape (rows, n)
        Receives each anchored tip's distance from its grip point per log row, m (NaN without
        a grip).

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
    method = int(prm[L.P_DIST])
    regrasp_on = prm[L.P_REGRASP] > 0.0
    fail_boom = int(prm[L.P_FAIL_BOOM])
    fail_steps = int(math.ceil(prm[L.P_FAIL_DELAY] / prm[L.P_DT] - 1e-9))
    detect_steps = int(math.ceil(prm[L.P_DETECT_DELAY] / prm[L.P_DT] - 1e-9))
    cmd = efforts[0]
    applied = efforts[1]
    noise = pairs[0]
    r = pairs[1]
    u = pairs[2]
    x = pairs[3]
    bl = vecs[6]
    k = istate[L.S_TARGET]
    step = istate[L.S_STEP]
    free = istate[L.S_FREE]
    stage, moving, regrasp = active_target(istate, plan_kind, plan_boom)
    mj_read_state(qpos, qvel, bix, jix, moving if stage == END_EFFECTOR else free, body, tip)
    gx = plan_target[k, 0]
    gy = plan_target[k, 1]
    gphi = plan_target[k, 2]
    if regrasp:
        gx = grips[free, 0]
        gy = grips[free, 1]
    if mstate[M_STEPPED]:
        # the checks of the step just taken (run_chunk's, on MuJoCo's state)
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
        at_row = step == mstate[M_NEXT_LOG]
        if status == L.STATUS_RUNNING and (stage != BODY or free >= 0 or at_row):
            for i in range(n):
                if attached[i] and (not at_row or (stage != BODY and not coupled)):
                    continue
                b = qpos[jix[i, J_B_Q]]
                if b > prm[L.P_B_MAX] or b < prm[L.P_B_MIN]:
                    status = L.STATUS_BOOM_RANGE
                    istate[L.S_FAIL_BOOM] = i
        if status != L.STATUS_RUNNING:
            istate[L.S_STATUS] = status
            _mj_log(log, drift, istate, prm, plan_wp, gx, gy, body, ref_body, tip, corners,
                    grips, attached, efforts, normals, stage, moving, k, qpos, qvel, jix)
            return 0
    if step == 0 and k == 0:
        istate[L.S_WP_START] = 0
        _mj_begin_target(stage, moving, gx, gy, gphi, body, tip, attached, held, ref_body,
                         coupled, qpos, qvel, qpos0, eq_active, eq_data, bix, jix, grip_eq)
    c, s, ca, sa = step_trig(stage, body, tip)
    if _target_reached(stage, moving, body, c, s, tip, ca, sa, gx, gy, gphi, corners, prm):
        close, event = target_reached(istate, reached_step, plan_kind, plan_boom, plan_wp,
                                      plan_final, regrasp_on, step)
        if close != CLOSE_NONE:
            # a re-grasp closes on the lost anchor (held), a move's end on the plan's anchor
            a = plan_anchor[k] if close == CLOSE_NEW else held[moving]
            tx, ty = grip_at_tip(moving, body, tip, corners, grips, attached)
            mj_grip_close(moving, a, tx, ty, body, corners, held, qvel, eq_active, site_pos,
                          grip_eq, grip_site, jix, tip)
            if close == CLOSE_NEW:
                normals[moving, 0] = anchor_normals[a, 0]
                normals[moving, 1] = anchor_normals[a, 1]
        free = istate[L.S_FREE]
        if event == EV_DONE:
            _mj_log(log, drift, istate, prm, plan_wp, gx, gy, body, ref_body, tip, corners,
                    grips, attached, efforts, normals, stage, moving, k, qpos, qvel, jix)
            return 0
        k = istate[L.S_TARGET]
        stage, moving, regrasp = active_target(istate, plan_kind, plan_boom)
        gx = plan_target[k, 0]
        gy = plan_target[k, 1]
        gphi = plan_target[k, 2]
        if event == EV_LOST:
            _mj_log(log, drift, istate, prm, plan_wp, gx, gy, body, ref_body, tip, corners,
                    grips, attached, efforts, normals, stage, moving, k, qpos, qvel, jix)
            return 0
        if regrasp:
            gx = grips[free, 0]
            gy = grips[free, 1]
        _mj_begin_target(stage, moving, gx, gy, gphi, body, tip, attached, held, ref_body,
                         coupled, qpos, qvel, qpos0, eq_active, eq_data, bix, jix, grip_eq)
        c, s, ca, sa = step_trig(stage, body, tip)
    if step >= istate[L.S_MAX_STEPS]:
        istate[L.S_STATUS] = L.STATUS_TIMEOUT
        _mj_log(log, drift, istate, prm, plan_wp, gx, gy, body, ref_body, tip, corners, grips,
                attached, efforts, normals, stage, moving, k, qpos, qvel, jix)
        return 0
    if failure_due(istate, fail_boom, int(prm[L.P_FAIL_WP]), fail_steps, stage, plan_wp[k],
                   step):
        # the scenario's grasp failure
        if attached[fail_boom]:
            if not _mj_let_go(fail_boom, LOST_FORCED, step, stage, istate, attached, held,
                              eq_active, grip_eq, qpos, qvel, jix, tip):
                _mj_log(log, drift, istate, prm, plan_wp, gx, gy, body, ref_body, tip, corners,
                        grips, attached, efforts, normals, stage, moving, k, qpos, qvel, jix)
                return 0
            free = fail_boom
    # what the controller acts on: with a free boom in a body stage it believes the boom
    # anchored until the loss is detected, then holds its tip at the lost anchor
    ctrl_stage = stage
    ctrl_boom = moving
    ctrl_coupled = coupled
    if stage == BODY and free >= 0:
        ca = math.cos(body[2] + tip[1])
        sa = math.sin(body[2] + tip[1])
    known, unknown = controller_belief(istate, stage, step, detect_steps)
    if known >= 0:
        ctrl_stage = END_EFFECTOR
        ctrl_boom = known
        ctrl_coupled = True
    for i in range(n):
        belief[i] = attached[i] or i == unknown
    if ctrl_stage == END_EFFECTOR and (ctrl_coupled or regrasp or mstate[M_JOINT_K] != k):
        # the joint target of a tip target moves only with the body
        hx = gx
        hy = gy
        if stage == BODY:
            hx = grips[ctrl_boom, 0]
            hy = grips[ctrl_boom, 1]
        joint_target[0], joint_target[1] = boom_joints_cs(
            body[0], body[1], body[2], c, s, corners[ctrl_boom, 0], corners[ctrl_boom, 1], hx, hy)
        mstate[M_JOINT_K] = k if not (regrasp or stage == BODY) else -1
    dstatus, limited = command_joint(ctrl_stage, ctrl_boom, body, c, s, tip, ca, sa, ref_body,
                                     joint_target[0], joint_target[1], corners, grips, belief,
                                     normals, settings, prm, method, ctrl_coupled, kp, kd, ee_kp,
                                     ee_kd, cmd, r, u, bl, x)
    if limited:
        istate[L.S_LIMITED] += 1
        if istate[L.S_LIMITED_FIRST] < 0:
            istate[L.S_LIMITED_FIRST] = step
    istate[L.S_DIST_LAST] = dstatus
    if dstatus != 0:
        istate[L.S_DIST_BAD] += 1
        if istate[L.S_DIST_FIRST] < 0:
            istate[L.S_DIST_FIRST] = step
    if prm[L.P_NOISE] > 0.0:
        fill_normal(rng, prm[L.P_NOISE], noise)
    apply_limits(cmd, prm, noise, applied, clip_count)
    if prm[L.P_GRIP_RELEASE] > 0.0:
        j = slipping_grip(body, c, s, corners, grips, attached, normals, applied, prm)
        if j >= 0:
            istate[L.S_SLIPS] += 1
            if not _mj_let_go(j, LOST_SLIP, step, stage, istate, attached, held, eq_active,
                              grip_eq, qpos, qvel, jix, tip):
                _mj_log(log, drift, istate, prm, plan_wp, gx, gy, body, ref_body, tip, corners,
                        grips, attached, efforts, normals, stage, moving, k, qpos, qvel, jix)
                return 0
    if step == mstate[M_NEXT_LOG]:
        mstate[M_NEXT_LOG] += istate[L.S_LOG_EVERY]
        _mj_log(log, drift, istate, prm, plan_wp, gx, gy, body, ref_body, tip, corners, grips,
                attached, efforts, normals, stage, moving, k, qpos, qvel, jix)
    # the plant: the caller's mj_step under these efforts
    for i in range(n):
        ctrl[jix[i, J_FORCE]] = applied[i, 0]
        ctrl[jix[i, J_TORQUE]] = applied[i, 1]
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
_loops: dict = {}


def compiled_loop(control):
    """The numba loop that alternates ``control(*args)`` (a compiled control step,
    :func:`control_step` or :func:`reachbot.mujoco.plant3d.control_step3`) and MuJoCo's C
    ``mj_step``, until the step returns 0 or ``n_steps`` steps are taken: ``loop(n_steps,
    model_address, data_address, args)``. Compiled on first use; ``None`` where MuJoCo's
    library cannot be called from compiled code."""
    if _MJ_STEP is None:
        return None
    if control not in _loops:
        mj_step = _MJ_STEP

        @njit
        def loop(n_steps, model_ptr, data_ptr, args):
            for _ in range(n_steps):
                if control(*args) == 0:
                    break
                mj_step(model_ptr, data_ptr)

        _loops[control] = loop
    return _loops[control]


class MujocoDriver:
    """What both MuJoCo loops share: ``model``, ``data``, the control step ``control`` and its
    ``args``, driven by :meth:`advance` from compiled code (:func:`compiled_loop`) or from
    Python; ``istate`` holds the run state. Subclasses set them in ``__init__`` through
    :meth:`_bind`."""

    def _bind(self, control, args, compiled):
        self.control = control
        self.args = args
        self.loop = compiled_loop(control) if compiled is not False else None
        if compiled and self.loop is None:
            raise RuntimeError("the MuJoCo shared library could not be loaded for the compiled "
                               "loop")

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

            m, d, control, args = self.model, self.data, self.control, self.args
            for _ in range(n_steps):
                if control(*args) == 0:
                    break
                mujoco.mj_step(m, d)
        return int(self.istate[L.S_STATUS])


class MujocoLoop(MujocoDriver):
    """The arrays of one planar run around a MuJoCo model, ready for :func:`control_step`.

    The run's own arrays (plan, parameters, state, distribution settings, log) are the kernel's
    (:class:`reachbot.simulation.runner.KernelState`, in ``kernel``); this adds MuJoCo's model
    and data, the addresses (:func:`model_addresses`), the anchor each boom holds (``held``) and
    the constraint drift per log row.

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

        from reachbot.simulation.runner import KernelState

        self.scenario = scenario
        self.boom_mass = boom_mass
        self.options = options
        options.setdefault("visual_booms", False)
        self.kernel = ks = KernelState(scenario)
        self.model, self.data, self.index = load_model(scenario, boom_mass, **options)
        m, d = self.model, self.data
        # The kernel clips (and adds noise after clipping); NaN must propagate to be detected.
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CLAMPCTRL)
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
        self.plan = p = ks.plan
        self.prm = ks.prm
        self.corners = ks.corners
        self.istate = ks.istate
        self.attached = ks.attached
        self.grips = ks.grips
        n = len(ks.corners)
        self.held = np.array(scenario.start.grasp, dtype=np.int64)
        self.mstate = np.zeros(N_MSTATE, dtype=np.int64)
        self.mstate[M_JOINT_K] = -1
        self.joint_target = np.zeros(2)
        self.drift = np.full((len(ks.log), n), np.nan)
        self.addresses = bix, jix = model_addresses(self.index)
        ix = self.index
        self._bind(control_step, (
            ks.prm, ks.kp, ks.kd, ks.ee_kp, ks.ee_kd, ks.settings, ks.corners, p.kind, p.boom, p.anchor, p.waypoint,
            p.final, p.target, ks.anchor_normals, d.qpos, d.qvel, m.qpos0, d.ctrl, d.eq_active,
            m.eq_data, m.site_pos, bix, jix, ix.grip_eq, ix.grip_site, ks.body, ks.tip, ks.grips,
            ks.normals, ks.attached, self.held, ks.ref_body, ks.efforts, ks.istate, self.mstate,
            self.joint_target, ks.rng, ks.clip_count, ks.reached_step, ks.log, self.drift,
            ks.pairs, ks.vecs, ks.belief), compiled)

    def finish(self) -> KernelRun:
        """The run's outputs as a :class:`reachbot.simulation.runner.KernelRun`."""
        ks = self.kernel
        n = ks.istate[L.S_NLOG]
        return KernelRun(plan=self.plan, log=ks.log[:n], status=int(ks.istate[L.S_STATUS]),
                         steps=int(ks.istate[L.S_STEP]), target=int(ks.istate[L.S_TARGET]),
                         fail_boom=int(ks.istate[L.S_FAIL_BOOM]),
                         reached_step=ks.reached_step.copy(), clip_count=ks.clip_count.copy(),
                         dt=float(self.prm[L.P_DT]), grips=grip_events(ks.istate),
                         distribution=distribution_events(ks.istate))


# --- the run and its pieces (the result is built by reachbot.api.simulate_mujoco) -------------
def drift_data(loop, run, sc, boom_mass: float, constraint_steps: float = CONSTRAINT_STEPS,
               **summary) -> tuple[dict, dict]:
    """A MuJoCo run's constraint drift as extra trajectory columns, and its ``mujoco`` summary
    (both dimensions).

    Parameters
    ----------
    loop : MujocoDriver
        The finished loop (its ``drift``, shape (rows, n), m: distance of anchored tip i from its
        grip point in MuJoCo, NaN while the boom has no grip).
    run : reachbot.simulation.runner.KernelRun
    sc : Scenario or Scenario3D
    boom_mass, constraint_steps : float
        Of the model, kg and steps of ``sim.dt``.
    **summary
        More entries of the summary (e.g. ``stop_tip``).

    Returns
    -------
    (dict, dict)
        ``mj_constraint_drift{i}`` and their largest per row ``mj_constraint_drift`` (m), and
        the summary: model, integrator, the drift's largest and mean, the loop's kind.
    """
    drift = loop.drift[: len(run.log)]
    data = {f"mj_constraint_drift{i}": drift[:, i].copy() for i in range(drift.shape[1])}
    any_attached = np.isfinite(drift).any(axis=1)
    worst = np.full(len(drift), np.nan)
    worst[any_attached] = np.nanmax(drift[any_attached], axis=1)
    data["mj_constraint_drift"] = worst
    finite = worst[np.isfinite(worst)]
    return data, {
        "boom_mass": float(boom_mass),
        "constraint_timeconst": float(constraint_steps * sc.sim.dt),
        "integrator": {"rk4": "RK4", "euler": "Euler"}[sc.sim.integrator],
        "end_effector_stage": sc.sim.end_effector_stage,
        **summary,
        "max_constraint_drift": float(finite.max()) if finite.size else None,
        "mean_constraint_drift": float(finite.mean()) if finite.size else None,
        "compiled_loop": loop.compiled,
    }


def run_mujoco(scenario=None, *, progress=None, boom_mass: float = BOOM_MASS,
               compiled: bool | None = None, chunk_steps: int = CHUNK_STEPS, **overrides):
    """Simulate a scenario with MuJoCo as the plant (same controller, plan and log as ours);
    :func:`reachbot.api.simulate_mujoco` makes the result of it.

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
    sc : Scenario or Scenario3D
        The resolved scenario (a 3D one runs on :func:`reachbot.mujoco.plant3d.run_mujoco3`).
    run : reachbot.simulation.runner.KernelRun
    drift : dict of numpy.ndarray
        Per logged row, ``mj_constraint_drift{i}`` (m: distance of anchored tip i from its grip
        point in MuJoCo, NaN while the boom moves) and ``mj_constraint_drift`` (their largest).
    summary : dict
        ``metrics["mujoco"]``: the model and the drift.

    Raises
    ------
    reachbot.errors.ScenarioError
        If the scenario (with overrides) is malformed or impossible.
    """
    from reachbot.scenario.loader import resolve
    from reachbot.simulation.runner import drive

    sc = resolve(scenario, **overrides)
    if sc.dimension == 3:
        from reachbot.mujoco.plant3d import run_mujoco3

        return run_mujoco3(sc, progress=progress, boom_mass=boom_mass, compiled=compiled,
                           chunk_steps=chunk_steps)
    loop = MujocoLoop(sc, boom_mass=boom_mass, compiled=compiled)
    run = drive(loop, sc.sim.dt, progress, chunk_steps)
    return (sc, run, *drift_data(loop, run, sc, boom_mass))
