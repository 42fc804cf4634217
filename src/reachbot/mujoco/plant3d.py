"""MuJoCo as the plant of the 3D closed loop: same plan, controller, state machine and log.

:func:`run_mujoco3` runs a 3D scenario exactly as :func:`reachbot.api.simulate` does,
except that the plant integrated each step is MuJoCo's model of :mod:`reachbot.mujoco.mjcf3d`
instead of our analytic equations: every force distribution, grasp failures and grips that let
go. The decisions are the kernel's own code, fed with states read from MuJoCo: the shared state
machine (:mod:`reachbot.simulation.state_machine`), :func:`reachbot.simulation.kernel3d._reached`,
the command with its distribution, limits and noise
(:func:`~reachbot.simulation.kernel3d.command_step`), the slip test
(:func:`~reachbot.simulation.kernel3d.slipping_grip3`) and the log row
(:func:`~reachbot.simulation.kernel3d._log_row3`, :func:`~reachbot.simulation.kernel3d.
_log_grips3`). The run's arrays are the kernel's (:class:`reachbot.simulation.runner3d.
KernelState3`). :func:`reachbot.api.simulate_mujoco` and ``reachbot run --plant
mujoco`` hand 3D scenarios here. 3D runs are in the coupled end-effector mode (the only 3D mode).

How one step of :func:`reachbot.simulation.kernel3d.run_chunk3` maps
-------------------------------------------------------------------
The MuJoCo operations are small compiled functions, the plant's side of the loop:
:func:`mj_read_state3`, :func:`mj_grip_close3`, :func:`mj_grip_release3` and the plant step,
MuJoCo's C ``mj_step`` (:func:`reachbot.mujoco.plant.compiled_loop`).

1. Measure (:func:`mj_read_state3`): the kernel's state ``z``
   (:data:`reachbot.simulation.layout3d.STATE`) from MuJoCo's ``qpos``/``qvel``. The free joint's
   ``qpos`` is ``(p, q)`` as ours; its ``qvel`` is ``(v, omega_r)`` with the angular velocity
   **in the body frame**, so ``omega = R(q) omega_r`` (``v`` is the centre-of-mass velocity in
   ``C_w`` in both: the body frame is at the centre of mass). The tip position and velocity of
   the boom without a grip (moving, or one that let go) are computed from MuJoCo's joints
   ``(alpha, beta, b)`` and their rates by the model's kinematics, ``t = p + R s_i + W_i b u``,
   ``t' = v + omega x (t - p) + W_i d(b u)/dt`` (MuJoCo's own site positions after ``mj_step``
   belong to the state before the step). The anchored booms' grip points are the grip sites
   their ``connect`` equalities hold them to.
2. Target reached (same test, same tolerances, the state machine's transitions): closing a
   gripper where the tip is (the end of a move, or a re-grasp of the lost anchor,
   :func:`mj_grip_close3`) moves the grip site of (boom, anchor) to the tip and switches that
   equality on (``data.eq_active``). Our plant stops the end-effector there (``Y_TIPV = 0``: its
   momentum is not passed to the body); the MuJoCo plant does the same by setting the boom's
   joint rates to those that hold the tip still in the world, ``q' = J^{-1} (0 - v - omega x (t -
   p))`` (the body's velocities are untouched), instead of letting the soft constraint stop it
   over a few steps and push the body (``stop_tip=False`` keeps MuJoCo's own impulse; see
   :mod:`reachbot.mujoco.validate`). Starting a move switches the boom's equality off
   (:func:`mj_grip_release3`).
3. A grip that lets go (the scenario's ``[failure]`` when due, or with ``sim.grip_release`` a
   grip whose cone the applied efforts exceed) switches its equality off: the end-effector body
   then moves with its boom in MuJoCo's own dynamics. Detection delay and re-grasp as in the
   kernel.
4. Command, distribution, clip, noise and the slip test: unchanged; the applied efforts go to
   ``data.ctrl`` (MuJoCo's own control clamping is disabled, so what the kernel applies, noise
   included, is what acts). Then the log row at every ``sim.log_interval``, with the same
   columns and the kernel's meaning: the state before the step and the efforts applied over it.
5. Plant: one ``mj_step`` (RK4 at the scenario's ``dt``, efforts held over the step).
6. Checks after the step (finite state and body speed, then boom lengths and elevations from
   MuJoCo's joints); the step limit is tested at the next step, after target switching, as in
   the kernel. Logged joint values, rates and tip positions are MuJoCo's own (an anchored tip
   is off its grip point by the constraint drift, which is logged too as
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
from reachbot.mujoco.plant import MujocoDriver, drift_data
from reachbot.simulation import layout3d as L
from reachbot.simulation.kernel3d import (
    BODY, END_EFFECTOR, _enter_target3, _free_tip, _grip_at_tip3, _log_grips3, _log_row3,
    _reached, command_step, slipping_grip3,
)
from reachbot.simulation.layout import (
    LOST_FORCED, LOST_SLIP, STATUS_BOOM_RANGE, STATUS_DIVERGED, STATUS_RUNNING, STATUS_TIMEOUT,
)
from reachbot.simulation.runner import CHUNK_STEPS, KernelRun, grip_events
from reachbot.simulation.state_machine import (
    CLOSE_NEW, CLOSE_NONE, EV_DONE, EV_LOST, active_target, controller_belief, failure_due,
    let_go, target_reached,
)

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


@jit
def mj_read_state3(qpos, qvel, fa, jq, jd, shoulders, axes, free, z, R, W, c):
    """Read the plant state back from MuJoCo: the body part of ``z`` (:func:`_read_state`) and,
    if ``free`` >= 0 (the moving boom, or one that lost its grip), that boom's end-effector
    position and velocity (:func:`_read_tip`). ``R, W`` (3, 3) and ``c`` (3,) are scratch; ``R``
    holds ``R(q)`` afterwards."""
    _read_state(qpos, qvel, fa, z, R)
    if free >= 0:
        _read_tip(z, R, W, c, shoulders, axes, free, qpos, qvel, jq, jd)


@jit
def mj_grip_close3(i, a, z, held, qvel, eq_active, site_pos, grip_eq, grip_site, shoulders, axes,
                   jd, stop_tip, R, W, tri, c):
    """Boom ``i``'s gripper closes on anchor ``a`` where its end-effector is, in MuJoCo.

    The grip site of ``(i, a)`` is moved to the tip (``z[Y_TIP]``, m in ``C_w``) and that
    ``connect`` equality is switched on; ``held[i] = a``. With ``stop_tip`` the boom's joint rates
    are set to those that hold the tip still in the world, ``q' = J^{-1} (0 - v - omega x (t -
    p))`` (:func:`reachbot.model.spatial.joint_rates`; the body's rates are untouched), as our
    plant stops its end-effector. The caller then updates the run state as the kernel does
    (:func:`reachbot.simulation.kernel3d._grip_at_tip3`: grip point, ``attached``,
    ``S3_MOVING``). ``R`` must be ``R(q)`` of ``z``; ``W, tri`` (3, 3) and ``c`` (3,) are
    scratch.
    """
    site = grip_site[i, a]
    for j in range(3):
        site_pos[site, j] = z[L.Y_TIP + j]
    eq_active[grip_eq[i, a]] = 1
    held[i] = a
    if stop_tip:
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


@jit
def mj_grip_release3(i, z, held, eq_active, grip_eq, qpos, qvel, shoulders, axes, jq, jd, R, W,
                     c):
    """Boom ``i``'s gripper lets go in MuJoCo: the ``connect`` equality of its anchor
    ``held[i]`` is switched off (``held[i]`` keeps the anchor, for a re-grasp), so that the
    end-effector body moves with the boom under the boom's efforts alone, and its position and
    velocity are read back into ``z`` (:func:`_read_tip`). The caller has marked the boom free
    as the kernel does (:func:`reachbot.simulation.kernel3d._free_tip`, whose end-effector at
    rest at the grip this reading replaces by MuJoCo's). ``R`` must be ``R(q)`` of ``z``."""
    eq_active[grip_eq[i, held[i]]] = 0
    _read_tip(z, R, W, c, shoulders, axes, i, qpos, qvel, jq, jd)


@_compiled
def _mj_log3(log, drift, istate, t, stage, moving, wp, k, z, ref, tip_ref, shoulders, axes,
             grips, attached, efforts, normals, prm, qpos, qvel, jq, jd, R, W, tri, c):
    """A kernel log row (:func:`reachbot.simulation.kernel3d._log_row3` and its grip margins,
    :func:`~reachbot.simulation.kernel3d._log_grips3`), with MuJoCo's joint values, rates and
    tips, and the constraint drift."""
    n = istate[L.S_NLOG]
    if n >= log.shape[0]:
        return
    row = log[n]
    _log_row3(row, t, stage, moving, wp, k, z, ref, tip_ref, shoulders, axes, grips, attached,
              efforts[0], efforts[1], prm, R, W, tri, c)
    _log_grips3(row, z, shoulders, axes, grips, attached, normals, efforts[1], prm, R, W, tri, c)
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
                  istate, mstate, rng, clip_count, reached_step, log, drift, m33, vec3, vec6, m66,
                  x, bs, settings, anchor_normals, normals, qlim, work, belief):
    """One iteration of the 3D closed loop around MuJoCo, up to (not including) the plant step.

    The step of :func:`reachbot.simulation.kernel3d.run_chunk3` in its order, with MuJoCo as the
    plant: first the checks of the step just taken (if any); then the shared state machine
    (:mod:`reachbot.simulation.state_machine`: target switching and re-grasp, the step limit,
    the forced failure, letting go, the controller's belief during the detection delay), the
    kernel's
    command with its distribution, limits and noise
    (:func:`reachbot.simulation.kernel3d.command_step`), its slip test
    (:func:`~reachbot.simulation.kernel3d.slipping_grip3`) and the log row (the state before
    the step and the efforts applied over it). A gripper closes
    (:func:`mj_grip_close3`) or lets go (:func:`mj_grip_release3`) by switching its ``connect``
    equality; the applied efforts are written to ``ctrl``. Arrays as in
    :func:`~reachbot.simulation.kernel3d.run_chunk3`; the MuJoCo ones as in
    :class:`MujocoLoop3`.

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
    c = vec3[0]
    cmd = efforts[0]
    applied = efforts[1]
    noise = efforts[2]
    dt = prm[L.P3_DT]
    step = istate[L.S_STEP]
    stop_tip = mstate[M_STOP_TIP] > 0
    regrasp_on = prm[L.P3_REGRASP] > 0.0
    fail_boom = int(prm[L.P3_FAIL_BOOM])
    fail_steps = int(math.ceil(prm[L.P3_FAIL_DELAY] / dt - 1e-9))
    detect_steps = int(math.ceil(prm[L.P3_DETECT_DELAY] / dt - 1e-9))
    mj_read_state3(qpos, qvel, fa, jq, jd, shoulders, axes, istate[L.S3_MOVING], z, R, W, c)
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
        bad = _mj_booms_in_range(qpos, jq, ranges, attached, istate[L.S3_MOVING])
        if bad >= 0:
            istate[L.S_FAIL_BOOM] = bad
            istate[L.S_STATUS] = STATUS_BOOM_RANGE
            return 0
    stage, moving, regrasp = active_target(istate, plan_kind, plan_boom)
    # 1. target switching (the shared state machine; here the grippers act on MuJoCo)
    if _reached(stage, z, ref, tip_ref, prm):
        k = istate[L.S_TARGET]
        close, event = target_reached(istate, reached_step, plan_kind, plan_boom, plan_wp,
                                      plan_final, regrasp_on, step)
        if close != CLOSE_NONE:
            # a re-grasp closes on the lost anchor (held), a move's end on the plan's anchor
            a = plan_anchor[k] if close == CLOSE_NEW else held[moving]
            mj_grip_close3(moving, a, z, held, qvel, eq_active, site_pos, grip_eq, grip_site,
                           shoulders, axes, jd, stop_tip, R, W, tri, c)
            _grip_at_tip3(moving, z, grips, attached, istate)
            if close == CLOSE_NEW:
                for j in range(3):
                    normals[moving, j] = anchor_normals[a, j]
        if event == EV_DONE or event == EV_LOST:
            return 0
        stage, moving, regrasp = active_target(istate, plan_kind, plan_boom)
        lets_go = stage != BODY and attached[moving]
        _enter_target3(stage, moving, regrasp, istate[L.S_TARGET], plan_target, z, grips,
                       attached, ref, tip_ref, istate)
        if lets_go:
            mj_grip_release3(moving, z, held, eq_active, grip_eq, qpos, qvel, shoulders, axes,
                             jq, jd, R, W, c)
    k = istate[L.S_TARGET]
    # the step limit, as in the kernel: after target switching
    if step >= istate[L.S_MAX_STEPS]:
        istate[L.S_STATUS] = STATUS_TIMEOUT
        return 0
    # 2. the scenario's grasp failure
    if failure_due(istate, fail_boom, int(prm[L.P3_FAIL_WP]), fail_steps, stage, plan_wp[k],
                   step):
        if attached[fail_boom]:
            if not let_go(istate, fail_boom, LOST_FORCED, step, stage):
                return 0
            _free_tip(fail_boom, z, grips, attached, istate)
            quat_to_matrix(z[3:7], R)
            mj_grip_release3(fail_boom, z, held, eq_active, grip_eq, qpos, qvel, shoulders,
                             axes, jq, jd, R, W, c)
    # 3. what the controller acts on (its belief about a free boom), the command, limits, noise
    ctrl_stage = stage
    ctrl_boom = moving
    known, unknown = controller_belief(istate, stage, step, detect_steps)
    if known >= 0:
        ctrl_stage = END_EFFECTOR
        ctrl_boom = known
        for j in range(3):
            tip_ref[j] = grips[known, j]
    for i in range(n):
        belief[i] = attached[i] or i == unknown
    dstatus = command_step(ctrl_stage, ctrl_boom, z, ref, tip_ref, shoulders, axes, grips,
                           belief, limits, prm, rng, noise, cmd, applied, clip_count, m33, c,
                           vec6, m66, x, bs, settings, normals, qlim, work)
    if dstatus != 0:
        if istate[L.S_DIST_BAD] == 0:
            istate[L.S_DIST_FIRST] = step
        istate[L.S_DIST_BAD] += 1
    # 4. a grip whose cone the applied efforts exceed lets go
    if prm[L.P3_GRIP_RELEASE] > 0.0:
        j = slipping_grip3(z, shoulders, axes, grips, attached, normals, applied, prm, R, W,
                           tri, c)
        if j >= 0:
            istate[L.S_SLIPS] += 1
            if not let_go(istate, j, LOST_SLIP, step, stage):
                return 0
            _free_tip(j, z, grips, attached, istate)
            quat_to_matrix(z[3:7], R)
            mj_grip_release3(j, z, held, eq_active, grip_eq, qpos, qvel, shoulders, axes, jq,
                             jd, R, W, c)
    # the log row of this step, as in the kernel: the state before the step and the efforts
    # applied over it
    if step >= mstate[M_NEXT_LOG]:
        _mj_log3(log, drift, istate, step * dt, stage, istate[L.S3_MOVING], plan_wp[k], k, z,
                 ref, tip_ref, shoulders, axes, grips, attached, efforts, normals, prm, qpos,
                 qvel, jq, jd, R, W, tri, c)
        mstate[M_NEXT_LOG] += istate[L.S_LOG_EVERY]
    # 5. the plant: the caller's mj_step under these efforts
    for i in range(n):
        for j in range(3):
            ctrl[act[i, j]] = applied[i, j]
    istate[L.S_STEP] = step + 1
    mstate[M_STEPPED] = 1
    return 1


@_compiled
def _final_row3(log, drift, istate, prm, plan_kind, plan_wp, shoulders, axes, qpos, qvel, fa, jq,
                jd, z, grips, attached, ref, tip_ref, efforts, normals):
    """The row of the final state once the run has ended (as
    :func:`reachbot.simulation.kernel3d.final_row3`, with MuJoCo's joints)."""
    R = np.empty((3, 3))
    W = np.empty((3, 3))
    tri = np.empty((3, 3))
    c = np.empty(3)
    moving = istate[L.S3_MOVING]
    mj_read_state3(qpos, qvel, fa, jq, jd, shoulders, axes, moving, z, R, W, c)
    k = min(istate[L.S_TARGET], plan_kind.shape[0] - 1)
    _mj_log3(log, drift, istate, istate[L.S_STEP] * prm[L.P3_DT], plan_kind[k], moving,
             plan_wp[k], k, z, ref, tip_ref, shoulders, axes, grips, attached, efforts, normals,
             prm, qpos, qvel, jq, jd, R, W, tri, c)


class MujocoLoop3(MujocoDriver):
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

        from reachbot.simulation.runner3d import KernelState3

        self.scenario = scenario
        self.boom_mass = boom_mass
        options.setdefault("visual_booms", False)
        options.setdefault("terrain", False)
        self.options = options
        # the kernel's own arrays of the run (plan, parameters, state, distribution settings)
        self.kernel = ks = KernelState3(scenario)
        self.model, self.data, self.index = load_model3(scenario, boom_mass, **options)
        m, d, ix = self.model, self.data, self.index
        # The kernel clips (and adds noise after clipping); NaN must propagate to be detected.
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CLAMPCTRL)
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
        self.plan = p = ks.plan
        self.prm = ks.prm
        self.robot = r = {"shoulders": ks.shoulders, "axes": ks.axes, "ranges": ks.ranges,
                          "limits": ks.limits}
        self.istate = ks.istate
        n = len(r["shoulders"])
        # the anchor whose equality each boom holds (kept when it lets go, for a re-grasp)
        self.held = np.array(scenario.start.grasp, dtype=np.int64)
        self.mstate = np.zeros(N_MSTATE, dtype=np.int64)
        self.mstate[M_STOP_TIP] = 1 if stop_tip else 0
        rows = len(ks.log)
        self.drift = np.full((rows, n), np.nan)
        if p.kind[0] != BODY:  # the first target lets a boom go (the kernel state has it free)
            i = int(p.boom[0])
            d.eq_active[ix.grip_eq[i, self.held[i]]] = 0
        self._bind(control_step3, (
            self.prm, r["shoulders"], r["axes"], r["ranges"], r["limits"], p.kind, p.boom,
            p.anchor, p.waypoint, p.final, p.target, d.qpos, d.qvel, d.ctrl, d.eq_active,
            m.site_pos, ix.free, ix.joint_qpos, ix.joint_dof, ix.actuator, ix.grip_eq,
            ix.grip_site, ks.z, ks.grips, ks.attached, self.held, ks.ref, ks.tip_ref, ks.efforts,
            ks.istate, self.mstate, ks.rng, ks.clip_count, ks.reached_step, ks.log, self.drift,
            ks.m33, ks.vec3, ks.vec6, ks.m66, ks.x, ks.bs, ks.settings, ks.anchor_normals,
            ks.normals, ks.qlim, ks.work, ks.belief), compiled)

    def finish(self) -> KernelRun:
        """Package the outputs: a final row, the log trimmed to the rows written."""
        ks, r, p, d = self.kernel, self.robot, self.plan, self.data
        _final_row3(ks.log, self.drift, ks.istate, self.prm, p.kind, p.waypoint,
                    r["shoulders"], r["axes"], d.qpos, d.qvel, self.index.free,
                    self.index.joint_qpos, self.index.joint_dof, ks.z, ks.grips, ks.attached,
                    ks.ref, ks.tip_ref, ks.efforts, ks.normals)
        n = int(ks.istate[L.S_NLOG])
        return KernelRun(plan=p, log=ks.log[:n], status=int(ks.istate[L.S_STATUS]),
                         steps=int(ks.istate[L.S_STEP]), target=int(ks.istate[L.S_TARGET]),
                         fail_boom=int(ks.istate[L.S_FAIL_BOOM]),
                         reached_step=ks.reached_step.copy(), clip_count=ks.clip_count.copy(),
                         dt=float(self.prm[L.P3_DT]), grips=grip_events(ks.istate),
                         distribution={"bad_steps": int(ks.istate[L.S_DIST_BAD]),
                                       "first_bad_step": int(ks.istate[L.S_DIST_FIRST])},
                         held=None)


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
        As for :func:`reachbot.api.simulate_mujoco`.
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
    data, summary = drift_data(loop, run, sc, boom_mass,
                               options.get("constraint_steps", CONSTRAINT_STEPS),
                               stop_tip=bool(stop_tip))
    return sc, run, data, summary
