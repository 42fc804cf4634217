"""The compiled simulation loop: waypoint state machine, controllers, fixed-step integration, log.

Everything here is numba-compiled on plain arrays and calls the model and control functions of
:mod:`reachbot.model` and :mod:`reachbot.control`, so each equation has one home. The readable
NumPy oracle that the tests hold this against is :mod:`reachbot.simulation.reference`.

One step of length ``dt`` at time ``t``:

1. If the active target is reached (tracked point within the position tolerance and slower than
   the speed tolerance; the heading too for body targets), advance to the next target. Finishing an
   end-effector move attaches the gripper where the tip is; starting one detaches the boom.
2. The scenario's grasp failure, if due, lets a grip go (see :func:`run_chunk`).

   The decisions of 1-2 and 4 (target advance, forced failure, letting go, what the controller
   believes during the detection delay, re-grasp, lost stance) are taken by
   :mod:`reachbot.simulation.state_machine`, which the 3D loop
   (:func:`reachbot.simulation.kernel3d.run_chunk3`) shares; this loop keeps the planar physics
   (reached test, gripper closing, release, slip margin).
3. Compute the commands (zero-order hold over the step):
   - body stage: computed-torque wrench, shared among the anchored booms by the force
     distribution (``H^dagger`` by default, :mod:`reachbot.control.distribution`), mapped by
     ``J^T``;
   - end-effector stage: PD law on the moving boom's ``(b, theta)`` towards the target tip; the
     anchored booms are commanded to cancel the moving boom's reaction on the body.
4. Clip each command to its actuator limit (counted), add process noise; with grip release on,
   a grip whose embedded cone the applied efforts exceed lets go.
5. Integrate the plant over ``dt`` (RK4 or Euler). Body stage: the body under the wrench of the
   anchored booms (true mass and inertia). End-effector stage: the moving end-effector's polar
   dynamics with the body held still by the three anchored booms (the paper's assumption).
   A boom without a grip in a body stage: body and end-effector together.

Rarely run code (log rows, target entry, grips letting go) is compiled with
:data:`reachbot._jit.jit_cold`, as its own functions.
"""

from __future__ import annotations

import math

import numpy as np
from reachbot._jit import jit, jit_cold, jit_loop
from reachbot.control.body import desired_wrench
from reachbot.control.distribution import PINV, anchored_efforts, free_boom_efforts
from reachbot.control.end_effector import pd_efforts
from reachbot.control.limits import clip
from reachbot.model.dynamics import body_acceleration, polar_tip_acceleration
from reachbot.model.grasp import boom_tip_force, contact_wrench
from reachbot.model.gripper import grip_margin
from reachbot.model.kinematics import (
    boom_axis, boom_axis_cs, boom_joints, boom_joints_cs, cos_sin_near, shoulder_position_cs,
    tip_position, tip_position_cs, wrap_angle,
)
from reachbot.model.structure import boom_fos
from reachbot.simulation.state_machine import (
    CLOSE_NEW, CLOSE_NONE, EV_DONE, EV_LOST, active_target, controller_belief, failure_due,
    let_go, target_reached,
)
from reachbot.simulation.layout import (
    BODY, END_EFFECTOR,
    LOST_FORCED, LOST_SLIP, F_ANG_MOMENTUM, F_ANG_MOMENTUM_MAX, F_MOMENTUM, F_MOMENTUM_MAX,
    F_UNBAL_FORCE, F_UNBAL_MOMENT, S_LIMITED, S_LIMITED_FIRST, S_STOP_MAX_STEP, S_STOPS,
    S_UNBAL_F_STEP, S_UNBAL_M_STEP, B_ATTACHED, B_B, B_BDOT, B_FORCE, B_FORCE_CMD, B_FOS,
    B_GRIP_MARGIN, B_LATERAL, B_TENSION, B_THDOT, B_THETA, B_TIPX, B_TIPY, B_TORQUE, B_TORQUE_CMD,
    C_BODY_X, C_DIST_STATUS, C_EE_BOOM, C_EE_REF_X, C_EE_REF_Y, C_FOS, C_FOS_BOOM, C_FOS_MODE,
    C_REF_PHI, C_REF_X, C_REF_Y, C_RELEASED, C_STAGE, C_T, C_TARGET, C_WAYPOINT, L_BOOM0,
    L_BOOM_STRIDE, P_ADHESION, P_ANG_TOL, P_ANGSPEED_TOL, P_AREA, P_B_MAX, P_B_MIN, P_CLIP,
    P_COUPLED, P_DETECT_DELAY, P_DIST, P_DT, P_EE_MASS, P_EI, P_FAIL_BOOM, P_FAIL_DELAY, P_FAIL_WP,
    P_FORCE_LIMIT, P_GRIP_RELEASE, P_INERTIA, P_INERTIA_TRUE, P_INTEGRATOR, P_K_FACTOR,
    P_KNOCKDOWN, P_MASS, P_MASS_TRUE, P_MAX_SPEED, P_MU, P_NOISE, P_POS_TOL, P_REGRASP, P_S_MIN,
    P_SIGMA_Y, P_SLIP_TOL, P_SPEED_TOL, P_TORQUE_LIMIT, S_DIST_BAD, S_DIST_FIRST, S_DIST_LAST,
    S_FAIL_BOOM, S_FREE, S_LOG_EVERY, S_MAX_STEPS, S_NLOG, S_SLIPS, S_STATUS, S_STEP, S_TARGET,
    S_WP_START, STATUS_BOOM_RANGE, STATUS_DIVERGED, STATUS_RUNNING, STATUS_TIMEOUT,
    E_VX, E_VY, E_X, E_Y, N_BODY, N_EE, N_TIP, T_B, T_BDOT, T_THDOT, T_THETA, Y_OMEGA, Y_PHI,
    Y_VX, Y_VY, Y_X, Y_Y, Z_EE,
)


# --- noise --------------------------------------------------------------------------------------
@jit
def _next_uniform(rng):
    """xorshift64* step on ``rng[0]``; a uniform double in (0, 1)."""
    x = rng[0]
    x ^= x >> np.uint64(12)
    x ^= x << np.uint64(25)
    x ^= x >> np.uint64(27)
    rng[0] = x
    y = x * np.uint64(2685821657736338717)
    return ((y >> np.uint64(11)) + np.uint64(1)) * (1.0 / 9007199254740994.0)


@jit
def fill_normal(rng, sigma, out):
    """Fill ``out`` (shape (n, 2)) with zero-mean Gaussian samples of deviation ``sigma``
    (Box-Muller on :func:`_next_uniform`)."""
    flat = out.reshape(-1)
    for k in range(0, flat.shape[0], 2):
        u1 = _next_uniform(rng)
        u2 = _next_uniform(rng)
        rad = sigma * math.sqrt(-2.0 * math.log(u1))
        flat[k] = rad * math.cos(2.0 * math.pi * u2)
        if k + 1 < flat.shape[0]:
            flat[k + 1] = rad * math.sin(2.0 * math.pi * u2)


def scratch_arrays(n_booms: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The scratch arrays of :func:`run_chunk` for ``n_booms`` booms: ``(pairs, vecs, belief)``."""
    return (np.zeros((4, n_booms, 2)), np.zeros((7, max(10, n_booms))),
            np.zeros(n_booms, dtype=np.bool_))


def prepare_distribution(method, settings, body, corners, grips, normals, efforts, scratch):
    """Compile (or load) the force distribution that :func:`run_chunk` calls, before the loop.

    The loop is compiled without numba's reference-counting runtime
    (:data:`reachbot._jit.jit_loop`); a function it calls that allocates (the QP of
    :func:`reachbot.control.distribution.stance_distribution_call`) must therefore be compiled in
    its own context first, for the argument types the loop passes. This calls it once on copies
    of those arrays (a zero wrench); nothing of the run is changed. ``settings=None`` (``pinv``)
    needs nothing.
    """
    if settings is None:
        return
    from reachbot.control.distribution import stance_distribution_call

    pairs, vecs, belief = (a.copy() for a in scratch)
    stance_distribution_call(method, body.copy(), 1.0, 0.0, corners, grips.copy(), belief,
                             normals.copy(), settings, 0.0, 0.0, 0.0, pairs[1], pairs[2],
                             vecs[6], pairs[3], efforts[0].copy())


def seed_state(seed: int) -> np.ndarray:
    """Generator state for ``seed`` (splitmix64 of the seed, never zero)."""
    z = (int(seed) + 0x9E3779B97F4A7C15) & 0xFFFFFFFFFFFFFFFF
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & 0xFFFFFFFFFFFFFFFF
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & 0xFFFFFFFFFFFFFFFF
    z ^= z >> 31
    return np.array([z or 1], dtype=np.uint64)


# --- plant derivatives ----------------------------------------------------------------------------
@jit
def anchored_wrench(y, c, s, corners, grips, mask, tau):
    """Resultant wrench of the anchored booms on the body, ``sum G_i J_i^-T tau_i``.

    Parameters
    ----------
    y : numpy.ndarray, shape (>= 3,)
        Body pose first.
    c, s : float
        ``cos(y[Y_PHI]), sin(y[Y_PHI])``.
    corners, grips, mask, tau
        As in :func:`body_derivative`.

    Returns
    -------
    (float, float, float)
        N, N, N m in ``C_w``.
    """
    fx = 0.0
    fy = 0.0
    tz = 0.0
    for i in range(corners.shape[0]):
        if mask[i]:
            b, ux, uy = boom_axis_cs(y[Y_X], y[Y_Y], c, s, corners[i, 0], corners[i, 1],
                                     grips[i, 0], grips[i, 1])
            tx, ty = boom_tip_force(ux, uy, b, tau[i, 0], tau[i, 1])
            wx, wy, wt = contact_wrench(grips[i, 0] - y[Y_X], grips[i, 1] - y[Y_Y], -tx, -ty)
            fx += wx
            fy += wy
            tz += wt
    return fx, fy, tz


@jit
def body_derivative_cs(y, c, s, corners, grips, mask, tau, mass, inertia, out):
    """:func:`body_derivative` with ``c, s = cos(y[Y_PHI]), sin(y[Y_PHI])`` given."""
    fx, fy, tz = anchored_wrench(y, c, s, corners, grips, mask, tau)
    ax, ay, al = body_acceleration(mass, inertia, fx, fy, tz)
    out[Y_X] = y[Y_VX]
    out[Y_Y] = y[Y_VY]
    out[Y_PHI] = y[Y_OMEGA]
    out[Y_VX] = ax
    out[Y_VY] = ay
    out[Y_OMEGA] = al


@jit
def body_derivative(y, corners, grips, mask, tau, mass, inertia, out):
    """Time derivative of the body state under the anchored booms' efforts.

    Parameters
    ----------
    y : numpy.ndarray, shape (6,)
        ``(x, y, phi, v_x, v_y, omega)`` in ``C_w``, SI units.
    corners, grips : numpy.ndarray, shape (n, 2)
        Shoulder corners (body frame) and grip points (``C_w``), m.
    mask : numpy.ndarray of bool, shape (n,)
        Anchored booms; only they act on the body.
    tau : numpy.ndarray, shape (n, 2)
        Applied ``(f_b, tau_theta)`` per boom, N and N m.
    mass, inertia : float
        True body mass (kg) and inertia (kg m^2).
    out : numpy.ndarray, shape (6,)
        Receives the derivative.
    """
    body_derivative_cs(y, math.cos(y[Y_PHI]), math.sin(y[Y_PHI]), corners, grips, mask, tau, mass,
                       inertia, out)


@jit
def coupled_derivative(z, corners, grips, mask, tau, moving, mass, inertia, ee_mass, out):
    """Time derivative of body and free end-effector together (coupled end-effector stage).

    The body is free: the anchored booms act on it as in :func:`body_derivative`, and the moving
    boom, massless, pushes its end-effector with ``F = f u + (tau / b) u_perp`` and the body with
    ``-F`` at the tip (wrench ``-(F, (r_e - p) x F)``). The end-effector is a point mass in
    ``C_w``.

    Parameters
    ----------
    z : numpy.ndarray, shape (10,)
        ``(x, y, phi, v_x, v_y, omega, x_e, y_e, v_ex, v_ey)``: body state, then end-effector
        position and velocity in ``C_w``.
    corners, grips, mask, tau
        As in :func:`body_derivative`; ``mask`` excludes the moving boom.
    moving : int
        The moving boom.
    mass, inertia, ee_mass : float
        True body mass (kg) and inertia (kg m^2), end-effector mass (kg).
    out : numpy.ndarray, shape (10,)
    """
    coupled_derivative_cs(z, math.cos(z[Y_PHI]), math.sin(z[Y_PHI]), corners, grips, mask, tau,
                          moving, mass, inertia, ee_mass, out)


@jit
def coupled_derivative_cs(z, c, s, corners, grips, mask, tau, moving, mass, inertia, ee_mass,
                          out):
    """:func:`coupled_derivative` with ``c, s = cos(z[Y_PHI]), sin(z[Y_PHI])`` given."""
    fx, fy, tz = anchored_wrench(z, c, s, corners, grips, mask, tau)
    b, ux, uy = boom_axis_cs(z[Y_X], z[Y_Y], c, s, corners[moving, 0], corners[moving, 1],
                             z[Z_EE + E_X], z[Z_EE + E_Y])
    ex, ey = boom_tip_force(ux, uy, b, tau[moving, 0], tau[moving, 1])
    wx, wy, wt = contact_wrench(z[Z_EE + E_X] - z[Y_X], z[Z_EE + E_Y] - z[Y_Y], -ex, -ey)
    ax, ay, al = body_acceleration(mass, inertia, fx + wx, fy + wy, tz + wt)
    out[Y_X] = z[Y_VX]
    out[Y_Y] = z[Y_VY]
    out[Y_PHI] = z[Y_OMEGA]
    out[Y_VX] = ax
    out[Y_VY] = ay
    out[Y_OMEGA] = al
    out[Z_EE + E_X] = z[Z_EE + E_VX]
    out[Z_EE + E_Y] = z[Z_EE + E_VY]
    out[Z_EE + E_VX] = ex / ee_mass
    out[Z_EE + E_VY] = ey / ee_mass


@jit
def integrate_coupled(z, corners, grips, mask, tau, moving, mass, inertia, ee_mass, dt, method,
                      k1, k2, k3, k4, tmp):
    """Advance the coupled state ``z`` (shape (N_BODY + N_EE,), in place) by ``dt``; scratch of
    that shape."""
    integrate_coupled_cs(z, math.cos(z[Y_PHI]), math.sin(z[Y_PHI]), corners, grips, mask, tau,
                         moving, mass, inertia, ee_mass, dt, method, k1, k2, k3, k4, tmp)


@jit
def integrate_coupled_cs(z, c0, s0, corners, grips, mask, tau, moving, mass, inertia, ee_mass,
                         dt, method, k1, k2, k3, k4, tmp):
    """:func:`integrate_coupled` with ``c0, s0 = cos(z[Y_PHI]), sin(z[Y_PHI])`` given; the stages'
    headings follow from them by :func:`reachbot.model.kinematics.cos_sin_near`, as in
    :func:`integrate_body`."""
    coupled_derivative_cs(z, c0, s0, corners, grips, mask, tau, moving, mass, inertia, ee_mass, k1)
    if method == 1:
        for j in range(N_BODY + N_EE):
            z[j] += dt * k1[j]
        return
    for j in range(N_BODY + N_EE):
        tmp[j] = z[j] + 0.5 * dt * k1[j]
    c, s = cos_sin_near(c0, s0, tmp[Y_PHI] - z[Y_PHI])
    coupled_derivative_cs(tmp, c, s, corners, grips, mask, tau, moving, mass, inertia, ee_mass, k2)
    for j in range(N_BODY + N_EE):
        tmp[j] = z[j] + 0.5 * dt * k2[j]
    c, s = cos_sin_near(c0, s0, tmp[Y_PHI] - z[Y_PHI])
    coupled_derivative_cs(tmp, c, s, corners, grips, mask, tau, moving, mass, inertia, ee_mass, k3)
    for j in range(N_BODY + N_EE):
        tmp[j] = z[j] + dt * k3[j]
    c, s = cos_sin_near(c0, s0, tmp[Y_PHI] - z[Y_PHI])
    coupled_derivative_cs(tmp, c, s, corners, grips, mask, tau, moving, mass, inertia, ee_mass, k4)
    for j in range(N_BODY + N_EE):
        z[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])


@jit
def tip_joint_state(body, corners, moving, ex, ey, evx, evy, tip):
    """Joint state ``(b, theta, b', theta')`` of a boom whose tip is at ``(ex, ey)`` moving at
    ``(evx, evy)`` (``C_w``), relative to the body ``body`` (shape (6,)); written to ``tip``."""
    tip_joint_state_cs(body, math.cos(body[Y_PHI]), math.sin(body[Y_PHI]), corners, moving, ex, ey,
                       evx, evy, tip)


@jit
def tip_joint_state_cs(body, c, s, corners, moving, ex, ey, evx, evy, tip):
    """:func:`tip_joint_state` with ``c, s = cos(body[Y_PHI]), sin(body[Y_PHI])`` given."""
    sx, sy = shoulder_position_cs(body[Y_X], body[Y_Y], c, s, corners[moving, 0],
                                  corners[moving, 1])
    dx, dy = ex - sx, ey - sy
    b = math.sqrt(dx * dx + dy * dy)
    ux, uy = dx / b, dy / b
    # relative velocity of the tip with respect to the shoulder
    rvx = evx - (body[Y_VX] - body[Y_OMEGA] * (sy - body[Y_Y]))
    rvy = evy - (body[Y_VY] + body[Y_OMEGA] * (sx - body[Y_X]))
    tip[T_B] = b
    tip[T_THETA] = wrap_angle(math.atan2(dy, dx) - body[Y_PHI])
    tip[T_BDOT] = ux * rvx + uy * rvy
    tip[T_THDOT] = (ux * rvy - uy * rvx) / b - body[Y_OMEGA]


@jit
def tip_derivative(z, f, tau, mass, out):
    """Time derivative of a free end-effector's ``(b, theta, b', theta')`` (shoulder at rest)."""
    bdd, thdd = polar_tip_acceleration(mass, z[T_B], z[T_BDOT], z[T_THDOT], f, tau)
    out[T_B] = z[T_BDOT]
    out[T_THETA] = z[T_THDOT]
    out[T_BDOT] = bdd
    out[T_THDOT] = thdd


@jit
def integrate_body(y, corners, grips, mask, tau, mass, inertia, dt, method, k1, k2, k3, k4, tmp):
    """Advance the body state ``y`` (in place) by ``dt`` with efforts held constant.

    ``method`` 0 is classical RK4, 1 explicit Euler. ``k1..k4`` (the stages) and ``tmp`` (the
    trial state) are scratch arrays of shape (6,).
    """
    c0, s0 = math.cos(y[Y_PHI]), math.sin(y[Y_PHI])
    body_derivative_cs(y, c0, s0, corners, grips, mask, tau, mass, inertia, k1)
    if method == 1:
        for j in range(N_BODY):
            y[j] += dt * k1[j]
        return
    for j in range(N_BODY):
        tmp[j] = y[j] + 0.5 * dt * k1[j]
    c, s = cos_sin_near(c0, s0, tmp[Y_PHI] - y[Y_PHI])
    body_derivative_cs(tmp, c, s, corners, grips, mask, tau, mass, inertia, k2)
    for j in range(N_BODY):
        tmp[j] = y[j] + 0.5 * dt * k2[j]
    c, s = cos_sin_near(c0, s0, tmp[Y_PHI] - y[Y_PHI])
    body_derivative_cs(tmp, c, s, corners, grips, mask, tau, mass, inertia, k3)
    for j in range(N_BODY):
        tmp[j] = y[j] + dt * k3[j]
    c, s = cos_sin_near(c0, s0, tmp[Y_PHI] - y[Y_PHI])
    body_derivative_cs(tmp, c, s, corners, grips, mask, tau, mass, inertia, k4)
    for j in range(N_BODY):
        y[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])


@jit
def integrate_tip(z, f, tau, mass, dt, method, k1, k2, k3, k4, tmp):
    """Advance a free end-effector's ``(b, theta, b', theta')`` (in place) by ``dt``; ``k1..k4``
    and ``tmp`` are scratch arrays of shape (4,) or longer."""
    tip_derivative(z, f, tau, mass, k1)
    if method == 1:
        for j in range(N_TIP):
            z[j] += dt * k1[j]
        return
    for j in range(N_TIP):
        tmp[j] = z[j] + 0.5 * dt * k1[j]
    tip_derivative(tmp, f, tau, mass, k2)
    for j in range(N_TIP):
        tmp[j] = z[j] + 0.5 * dt * k2[j]
    tip_derivative(tmp, f, tau, mass, k3)
    for j in range(N_TIP):
        tmp[j] = z[j] + dt * k3[j]
    tip_derivative(tmp, f, tau, mass, k4)
    for j in range(N_TIP):
        z[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])


# --- one control-and-plant step ---------------------------------------------------------------------
@jit
def command(stage, moving, body, tip, ref_body, tx_d, ty_d, corners, grips, attached, prm,
            kp, kd, ee_kp, ee_kd, cmd, r, x):
    """Controller output for one step, before clipping (paper distribution, ``H^dagger``).

    Parameters
    ----------
    stage : int
        ``BODY`` (0) or ``END_EFFECTOR`` (1).
    moving : int
        The moving boom in the end-effector stage (ignored in the body stage).
    body : numpy.ndarray, shape (6,)
        Body state.
    tip : numpy.ndarray, shape (4,)
        Moving boom's ``(b, theta, b', theta')``.
    ref_body : numpy.ndarray, shape (9,)
        Body reference pose, velocity and acceleration (used in the body stage).
    tx_d, ty_d : float
        Tip target in ``C_w``, m (used in the end-effector stage).
    corners, grips, attached
        Stance, as in :func:`body_derivative`.
    prm : numpy.ndarray
        Parameter vector (:mod:`reachbot.simulation.layout`); ``prm[P_DIST]`` is ignored.
    kp, kd : numpy.ndarray, shape (3,)
        Body gains. ``ee_kp, ee_kd`` (shape (2,)): end-effector gains.
    cmd : numpy.ndarray, shape (n, 2)
        Receives the commanded ``(f_b, tau_theta)`` per boom.
    r, x : numpy.ndarray, shape (n, 2)
        Scratch for the force distribution; ``x`` receives the planned contact forces.
    """
    c, s = math.cos(body[Y_PHI]), math.sin(body[Y_PHI])
    a = body[Y_PHI] + tip[T_THETA]
    command_cs(stage, moving, body, c, s, tip, math.cos(a), math.sin(a), ref_body, tx_d, ty_d,
               corners, grips, attached, prm, kp, kd, ee_kp, ee_kd, cmd, r, x)


@jit
def command_cs(stage, moving, body, c, s, tip, ca, sa, ref_body, tx_d, ty_d, corners, grips,
               attached, prm, kp, kd, ee_kp, ee_kd, cmd, r, x):
    """:func:`command` with the cosine and sine of the body heading (``c, s``) and of the moving
    boom's world angle (``ca, sa``) given."""
    b_d = 0.0
    th_d = 0.0
    if stage == END_EFFECTOR:
        b_d, th_d = boom_joints_cs(body[Y_X], body[Y_Y], body[Y_PHI], c, s, corners[moving, 0],
                                   corners[moving, 1], tx_d, ty_d)
    command_joint(stage, moving, body, c, s, tip, ca, sa, ref_body, b_d, th_d, corners, grips,
                  attached, grips, None, prm, PINV, prm[P_COUPLED] > 0.0, kp, kd, ee_kp, ee_kd,
                  cmd, r, r, r, x)


@jit
def command_joint(stage, moving, body, c, s, tip, ca, sa, ref_body, b_d, th_d, corners, grips,
                  mask, normals, settings, prm, method, coupled, kp, kd, ee_kp, ee_kd, cmd,
                  r, u, b, x):
    """The controllers of one step, with the moving boom's joint target given.

    Body stage: the computed-torque wrench, shared among the booms of ``mask`` by the force
    distribution ``method``. End-effector stage (``moving`` has no grip): the PD law on the moving
    boom towards ``(b_d, th_d)`` (m, rad), and the booms of ``mask`` asked for the opposite of its
    (clipped) reaction on the body, plus the computed-torque wrench when ``coupled`` (the body is
    free).

    Parameters
    ----------
    stage, moving, body, c, s, tip, ca, sa, ref_body, corners, grips
        As in :func:`command_cs`.
    b_d, th_d : float
        Joint target of the moving boom (end-effector stage).
    mask : numpy.ndarray of bool, shape (n,)
        Booms the controller believes anchored.
    normals : numpy.ndarray, shape (n, 2)
        Wall normals at the grips (read by the ``qp`` distribution).
    settings : numpy.ndarray or None
        :func:`reachbot.control.distribution.distribution_settings`; ``None`` (the default
        ``pinv`` runs) compiles the loop without the other distributions.
    prm : numpy.ndarray
        Parameter vector.
    method : int
        :data:`reachbot.control.distribution.METHODS` code.
    coupled : bool
    kp, kd, ee_kp, ee_kd, cmd
        As in :func:`command`.
    r, u, b, x
        Scratch and the planned contact forces ``x``, as in
        :func:`reachbot.control.distribution.anchored_efforts`.

    Returns
    -------
    (int, bool)
        Status of the force distribution (0 optimal; see :mod:`reachbot.control.distribution`),
        and whether the moving boom's command was limited to its strength
        (:func:`reachbot.control.distribution.free_boom_efforts`: the ``qp`` distribution holds
        the boom without a grip to the same strength rows as the anchored ones).
    """
    limited = False
    for i in range(cmd.shape[0]):
        cmd[i, 0] = 0.0
        cmd[i, 1] = 0.0
    wx = 0.0
    wy = 0.0
    wt = 0.0
    if stage != BODY:
        f, t = pd_efforts(ee_kp, ee_kd, b_d, th_d, 0.0, 0.0, tip[T_B], tip[T_THETA], tip[T_BDOT],
                          tip[T_THDOT])
        f, t, limited = free_boom_efforts(method, settings, tip[T_B], f, t)
        cmd[moving, 0] = f
        cmd[moving, 1] = t
        if prm[P_CLIP] > 0.0:
            f = clip(f, prm[P_FORCE_LIMIT])
            t = clip(t, prm[P_TORQUE_LIMIT])
        # The moving boom pushes its end-effector with F and the body with -F at the tip; the
        # anchored booms are asked for the opposite wrench so that the body stays still.
        fx, fy = boom_tip_force(ca, sa, tip[T_B], f, t)
        px, py = tip_position_cs(body[Y_X], body[Y_Y], c, s, corners[moving, 0],
                                 corners[moving, 1], tip[T_B], ca, sa)
        wx, wy, wt = contact_wrench(px - body[Y_X], py - body[Y_Y], fx, fy)
    if stage == BODY or coupled:
        # The body moves: the anchored booms track the body reference (computed torque).
        dx, dy, dt_ = desired_wrench(prm[P_MASS], prm[P_INERTIA], kp, kd, body, ref_body)
        wx += dx
        wy += dy
        wt += dt_
    status = anchored_efforts(method, body, c, s, corners, grips, mask, normals, settings, wx, wy,
                              wt, r, u, b, x, cmd)
    return status, limited


@jit
def apply_limits(cmd, prm, noise, applied, clip_count):
    """Clip commands to the actuator limits (if enabled), count clipped actuators, add noise.

    Parameters
    ----------
    cmd : numpy.ndarray, shape (n, 2)
        Commanded efforts.
    prm : numpy.ndarray
        Parameter vector.
    noise : numpy.ndarray, shape (n, 2)
        Process noise to add after clipping, N and N m.
    applied : numpy.ndarray, shape (n, 2)
        Receives the applied efforts.
    clip_count : numpy.ndarray of int64, shape (n, 2)
        Incremented where a command was clipped.
    """
    for i in range(cmd.shape[0]):
        for j in range(2):
            v = cmd[i, j]
            if prm[P_CLIP] > 0.0:
                c = clip(v, prm[P_FORCE_LIMIT] if j == 0 else prm[P_TORQUE_LIMIT])
                if c != v:
                    clip_count[i, j] += 1
                v = c
            applied[i, j] = v + noise[i, j]


@jit
def plant_step(stage, moving, body, tip, corners, grips, attached, applied, prm,
               k1, k2, k3, k4, tmp):
    """Advance the plant by one step ``dt`` under the applied efforts (in place).

    Body stage: the body moves under the anchored booms. End-effector stage: the moving
    end-effector follows its polar dynamics and the body is held still. ``k1..k4, tmp`` are
    scratch arrays of shape (6,).
    """
    method = int(prm[P_INTEGRATOR])
    if stage == BODY:
        integrate_body(body, corners, grips, attached, applied, prm[P_MASS_TRUE],
                       prm[P_INERTIA_TRUE], prm[P_DT], method, k1, k2, k3, k4, tmp)
    else:
        integrate_tip(tip, applied[moving, 0], applied[moving, 1], prm[P_EE_MASS], prm[P_DT],
                      method, k1, k2, k3, k4, tmp)


@jit_cold
def coupled_step(moving, body, c, s, ee, tip, corners, grips, attached, applied, prm, zc,
                 k1, k2, k3, k4, tmp):
    """Advance body and free end-effector ``moving`` together by ``dt`` (:func:`integrate_coupled`,
    ``c, s`` the cosine and sine of the body heading), then refresh the free boom's joint state
    ``tip``; scratch of shape (10,). Compiled on its own (:data:`reachbot._jit.jit_cold`) although
    the default (coupled) end-effector stage runs it every step: inlined, it made the loop 7 %
    faster (4.1 against 3.8 M steps/s) but its cold compile 7 s longer (26 against 19 s), past the
    cold-run budget of the default run."""
    for j in range(N_BODY):
        zc[j] = body[j]
    for j in range(N_EE):
        zc[Z_EE + j] = ee[j]
    integrate_coupled_cs(zc, c, s, corners, grips, attached, applied, moving, prm[P_MASS_TRUE],
                         prm[P_INERTIA_TRUE], prm[P_EE_MASS], prm[P_DT], int(prm[P_INTEGRATOR]),
                         k1, k2, k3, k4, tmp)
    c1, s1 = cos_sin_near(c, s, zc[Y_PHI] - body[Y_PHI])
    for j in range(N_BODY):
        body[j] = zc[j]
    for j in range(N_EE):
        ee[j] = zc[Z_EE + j]
    tip_joint_state_cs(body, c1, s1, corners, moving, ee[E_X], ee[E_Y], ee[E_VX], ee[E_VY], tip)


# --- grips: safety and letting go ------------------------------------------------------------------
@jit_cold
def release_grip(i, body, tip, ee, corners, grips, attached):
    """Boom ``i``'s gripper lets go (the physics; the run state is
    :func:`reachbot.simulation.state_machine.let_go`'s): the boom is free, its end-effector
    starts at rest at the grip (``ee`` and the joint state ``tip`` are set), and ``grips[i]``
    keeps the lost anchor for a re-grasp."""
    attached[i] = False
    ee[E_X] = grips[i, 0]
    ee[E_Y] = grips[i, 1]
    ee[E_VX] = 0.0
    ee[E_VY] = 0.0
    tip_joint_state(body, corners, i, ee[E_X], ee[E_Y], 0.0, 0.0, tip)


@jit_cold
def slipping_grip(body, c, s, corners, grips, attached, normals, applied, prm):
    """The anchored boom whose grip the applied efforts overload most, or -1.

    The contact force of an anchored (massless) boom is ``x = J^-T tau``
    (:func:`reachbot.model.grasp.boom_tip_force`); its embedded-cone margin
    (:func:`reachbot.model.gripper.grip_margin`) below ``-prm[P_SLIP_TOL]`` means the grip lets go.
    """
    worst = -prm[P_SLIP_TOL]
    who = -1
    for i in range(corners.shape[0]):
        if attached[i]:
            b, ux, uy = boom_axis_cs(body[Y_X], body[Y_Y], c, s, corners[i, 0], corners[i, 1],
                                     grips[i, 0], grips[i, 1])
            fx, fy = boom_tip_force(ux, uy, b, applied[i, 0], applied[i, 1])
            m = grip_margin(normals[i, 0], normals[i, 1], -fx, -fy, prm[P_MU], prm[P_ADHESION])
            if m < worst:
                worst = m
                who = i
    return who


# --- state machine ------------------------------------------------------------------------------------
@jit
def _target_reached(stage, moving, body, c, s, tip, ca, sa, gx, gy, gphi, corners, prm):
    """Whether the target ``(gx, gy, gphi)`` (body pose, or tip position in the end-effector
    stage) counts as reached (``c, s, ca, sa`` as in :func:`command_cs`)."""
    if stage == BODY:
        dx = body[Y_X] - gx
        dy = body[Y_Y] - gy
        if dx * dx + dy * dy > prm[P_POS_TOL] ** 2:
            return False
        if body[Y_VX] * body[Y_VX] + body[Y_VY] * body[Y_VY] > prm[P_SPEED_TOL] ** 2:
            return False
        if abs(wrap_angle(body[Y_PHI] - gphi)) > prm[P_ANG_TOL]:
            return False
        return abs(body[Y_OMEGA]) <= prm[P_ANGSPEED_TOL]
    tx, ty = tip_position_cs(body[Y_X], body[Y_Y], c, s, corners[moving, 0], corners[moving, 1],
                             tip[T_B], ca, sa)
    dx = tx - gx
    dy = ty - gy
    if dx * dx + dy * dy > prm[P_POS_TOL] ** 2:
        return False
    speed2 = tip[T_BDOT] * tip[T_BDOT] + (tip[T_B] * tip[T_THDOT]) ** 2
    return speed2 <= prm[P_SPEED_TOL] ** 2


@jit_cold
def _log_row(row, t, stage, moving, wp, k, body, ref_body, gx, gy, tip, corners, grips,
             attached, cmd, applied, normals, prm, released, dist_status):
    """Write one log row (:data:`reachbot.simulation.layout.COLUMNS`) for time ``t``; ``gx, gy``
    is the tip target of an end-effector stage.

    Besides the state and efforts, each boom's loads and safety: tension ``-f_b`` and lateral
    load ``-tau_theta / b`` (N; a massless boom carries its efforts to the tip), factor of safety
    (:func:`reachbot.model.structure.boom_fos`, ``inf`` unloaded; the robot's is the least over
    all booms, the moving one included, logged with its boom and failure mode) and, for anchored booms, the grip margin
    (:func:`reachbot.model.gripper.grip_margin`, N; NaN without a grip).
    """
    row[C_T] = t
    row[C_STAGE] = stage
    row[C_WAYPOINT] = wp
    row[C_TARGET] = k
    for j in range(N_BODY):
        row[C_BODY_X + j] = body[j]     # body_x ... body_omega, declared in this order
    row[C_REF_X] = ref_body[0]
    row[C_REF_Y] = ref_body[1]
    row[C_REF_PHI] = ref_body[2]
    if stage == END_EFFECTOR:
        row[C_EE_BOOM] = moving
        row[C_EE_REF_X] = gx
        row[C_EE_REF_Y] = gy
    else:
        row[C_EE_BOOM] = -1
        row[C_EE_REF_X] = np.nan
        row[C_EE_REF_Y] = np.nan
    row[C_RELEASED] = released
    row[C_DIST_STATUS] = dist_status
    least = math.inf
    least_boom = -1
    least_mode = 0
    c, s = math.cos(body[Y_PHI]), math.sin(body[Y_PHI])
    for i in range(corners.shape[0]):
        o = L_BOOM0 + i * L_BOOM_STRIDE
        if attached[i]:
            sx, sy = shoulder_position_cs(body[Y_X], body[Y_Y], c, s, corners[i, 0], corners[i, 1])
            b, ux, uy = boom_axis_cs(body[Y_X], body[Y_Y], c, s, corners[i, 0], corners[i, 1],
                                     grips[i, 0], grips[i, 1])
            th = wrap_angle(math.atan2(uy, ux) - body[Y_PHI])
            # Joint rates that keep the tip still: 0 = s' + b' u + b (omega + theta') u_perp.
            vx = body[Y_VX] - body[Y_OMEGA] * (sy - body[Y_Y])
            vy = body[Y_VY] + body[Y_OMEGA] * (sx - body[Y_X])
            bd = -(ux * vx + uy * vy)
            thd = -(ux * vy - uy * vx) / b - body[Y_OMEGA]
            # Contact force of the applied efforts, x = J^-T tau.
            fx, fy = boom_tip_force(ux, uy, b, applied[i, 0], applied[i, 1])
            row[o + B_GRIP_MARGIN] = grip_margin(normals[i, 0], normals[i, 1], -fx, -fy,
                                                 prm[P_MU], prm[P_ADHESION])
            row[o + B_TIPX] = grips[i, 0]
            row[o + B_TIPY] = grips[i, 1]
            row[o + B_ATTACHED] = 1.0
        else:
            b, th, bd, thd = tip[T_B], wrap_angle(tip[T_THETA]), tip[T_BDOT], tip[T_THDOT]
            tx, ty = tip_position(body[Y_X], body[Y_Y], body[Y_PHI], corners[i, 0], corners[i, 1],
                                  b, th)
            row[o + B_GRIP_MARGIN] = np.nan
            row[o + B_TIPX] = tx
            row[o + B_TIPY] = ty
            row[o + B_ATTACHED] = 0.0
        tension = -applied[i, 0]
        lateral = -applied[i, 1] / b
        fos, mode = boom_fos(b, tension, lateral, prm[P_AREA], prm[P_EI], prm[P_S_MIN],
                             prm[P_SIGMA_Y], prm[P_K_FACTOR], prm[P_KNOCKDOWN])
        if fos < least:
            least = fos
            least_boom = i
            least_mode = mode
        row[o + B_TENSION] = tension
        row[o + B_LATERAL] = lateral
        row[o + B_FOS] = fos
        row[o + B_B] = b
        row[o + B_THETA] = th
        row[o + B_BDOT] = bd
        row[o + B_THDOT] = thd
        row[o + B_FORCE] = applied[i, 0]
        row[o + B_TORQUE] = applied[i, 1]
        row[o + B_FORCE_CMD] = cmd[i, 0]
        row[o + B_TORQUE_CMD] = cmd[i, 1]
    row[C_FOS] = least
    row[C_FOS_BOOM] = least_boom
    row[C_FOS_MODE] = least_mode


@jit
def loop_trig(stage, coupled, moving, body, tip, ee, corners):
    """:func:`step_trig`, or in a coupled end-effector stage :func:`free_tip_trig` (the free tip's
    world position ``ee`` is then the state, and its direction needs no trigonometry)."""
    if coupled and stage == END_EFFECTOR:
        return free_tip_trig(body, ee, corners, moving)
    return step_trig(stage, body, tip)


@jit
def free_tip_trig(body, ee, corners, moving):
    """Cosine and sine of the body heading and of the world angle of boom ``moving``, whose free
    tip is at ``ee[E_X], ee[E_Y]`` (``C_w``): the boom's unit axis from shoulder to tip.

    Returns
    -------
    (float, float, float, float)
        ``c, s, ca, sa`` as in :func:`step_trig`.
    """
    c, s = math.cos(body[Y_PHI]), math.sin(body[Y_PHI])
    _, ca, sa = boom_axis_cs(body[Y_X], body[Y_Y], c, s, corners[moving, 0], corners[moving, 1],
                             ee[E_X], ee[E_Y])
    return c, s, ca, sa


@jit
def step_trig(stage, body, tip):
    """Cosine and sine of the body heading and of the moving boom's world angle, once per step.

    Returns
    -------
    (float, float, float, float)
        ``c, s, ca, sa``; in the body stage ``ca, sa`` repeat ``c, s``.
    """
    c, s = math.cos(body[Y_PHI]), math.sin(body[Y_PHI])
    if stage == END_EFFECTOR:
        return c, s, math.cos(body[Y_PHI] + tip[T_THETA]), math.sin(body[Y_PHI] + tip[T_THETA])
    return c, s, c, s


@jit
def grip_at_tip(moving, body, tip, corners, grips, attached):
    """Close the moving boom's gripper where its tip is (end of an end-effector move).

    Returns
    -------
    (float, float)
        The grip point in ``C_w``, m.
    """
    tx, ty = tip_position(body[Y_X], body[Y_Y], body[Y_PHI], corners[moving, 0],
                          corners[moving, 1], tip[T_B], tip[T_THETA])
    grips[moving, 0] = tx
    grips[moving, 1] = ty
    attached[moving] = True
    return tx, ty


@jit_cold
def _begin_target(stage, moving, gx, gy, gphi, body, tip, ee, corners, grips, attached,
                  ref_body, coupled, prm, fstate, istate, step):
    """Enter a target: a body target ``(gx, gy, gphi)`` becomes the body reference; the first target of an
    end-effector move detaches its boom, whose tip starts at rest where it was gripped. Held body
    (``coupled`` false): the anchored booms stop the body (:func:`_stop_body`, which records the
    momentum removed). Coupled: the body keeps its motion
    and ``ee`` (tip position and velocity in ``C_w``) starts at the grip. A boom that has already
    let go (later targets of a move, a re-grasp) goes on from where its tip is."""
    if stage == BODY:
        ref_body[0] = gx
        ref_body[1] = gy
        ref_body[2] = gphi
        for j in range(3, 9):
            ref_body[j] = 0.0
    elif attached[moving]:
        attached[moving] = False
        if coupled:
            ee[E_X] = grips[moving, 0]
            ee[E_Y] = grips[moving, 1]
            ee[E_VX] = 0.0
            ee[E_VY] = 0.0
            tip_joint_state(body, corners, moving, ee[E_X], ee[E_Y], 0.0, 0.0, tip)
            return
        b, th = boom_joints(body[Y_X], body[Y_Y], body[Y_PHI], corners[moving, 0],
                            corners[moving, 1], grips[moving, 0], grips[moving, 1])
        tip[T_B] = b
        tip[T_THETA] = th
        tip[T_BDOT] = 0.0
        tip[T_THDOT] = 0.0
        _stop_body(body, prm, fstate, istate, step)
    elif not coupled:
        _stop_body(body, prm, fstate, istate, step)


@jit
def _stop_body(body, prm, fstate, istate, step):
    """The held-body assumption (``sim.end_effector_stage = "frozen"``): the body's velocity is
    set to zero in one step. Records the linear and angular momentum this removes, which no
    force of the model supplies (``fstate[F_*]``, ``istate[S_STOPS]``, ``istate[S_STOP_MAX_STEP]``)."""
    p = prm[P_MASS_TRUE] * math.sqrt(body[Y_VX] * body[Y_VX] + body[Y_VY] * body[Y_VY])
    h = prm[P_INERTIA_TRUE] * abs(body[Y_OMEGA])
    if p > 0.0 or h > 0.0:
        istate[S_STOPS] += 1
        fstate[F_MOMENTUM] += p
        fstate[F_ANG_MOMENTUM] += h
        if p >= fstate[F_MOMENTUM_MAX]:
            fstate[F_MOMENTUM_MAX] = p
            istate[S_STOP_MAX_STEP] = step
        fstate[F_ANG_MOMENTUM_MAX] = max(fstate[F_ANG_MOMENTUM_MAX], h)
    body[Y_VX] = 0.0
    body[Y_VY] = 0.0
    body[Y_OMEGA] = 0.0


@jit_cold
def held_body_imbalance(moving, body, c, s, ca, sa, tip, corners, grips, attached, applied,
                        fstate, istate, step):
    """Resultant wrench of the applied efforts on a held body (frozen end-effector stage), which
    the held-body assumption ignores: the anchored booms' :func:`anchored_wrench` plus the moving
    boom's reaction at its tip (as in :func:`coupled_derivative`). Keeps the largest force and
    moment magnitudes and their steps (``fstate[F_UNBAL_*]``, ``istate[S_UNBAL_*_STEP]``)."""
    fx, fy, tz = anchored_wrench(body, c, s, corners, grips, attached, applied)
    ex, ey = boom_tip_force(ca, sa, tip[T_B], applied[moving, 0], applied[moving, 1])
    px, py = tip_position_cs(body[Y_X], body[Y_Y], c, s, corners[moving, 0], corners[moving, 1],
                             tip[T_B], ca, sa)
    wx, wy, wt = contact_wrench(px - body[Y_X], py - body[Y_Y], -ex, -ey)
    force = math.sqrt((fx + wx) ** 2 + (fy + wy) ** 2)
    moment = abs(tz + wt)
    if force > fstate[F_UNBAL_FORCE]:
        fstate[F_UNBAL_FORCE] = force
        istate[S_UNBAL_F_STEP] = step
    if moment > fstate[F_UNBAL_MOMENT]:
        fstate[F_UNBAL_MOMENT] = moment
        istate[S_UNBAL_M_STEP] = step


@jit
def _log_now(log, istate, prm, plan_wp, gx, gy, body, ref_body, tip, corners, grips,
             attached, efforts, normals, stage, moving, k, dist_status):
    if istate[S_NLOG] < log.shape[0]:
        _log_row(log[istate[S_NLOG]], istate[S_STEP] * prm[P_DT], stage, moving, plan_wp[k], k,
                 body, ref_body, gx, gy, tip, corners, grips, attached, efforts[0], efforts[1],
                 normals, prm, istate[S_FREE], dist_status)
        istate[S_NLOG] += 1


@jit_loop
def run_chunk(n_steps, prm, kp, kd, ee_kp, ee_kd, settings, corners, plan_kind, plan_boom,
              plan_anchor, plan_wp, plan_final, plan_target, anchor_normals, body, tip, ee, grips,
              normals, attached, ref_body, efforts, istate, fstate, rng, clip_count, reached_step,
              log, pairs, vecs, belief):
    """Run up to ``n_steps`` steps of the closed loop, or until the plan ends or the run fails.

    All state lives in the arrays passed in and is updated in place, so a run can be split into
    chunks (for a progress bar) without changing a bit of its result.

    Grips that let go: the scenario's forced failure (``prm[P_FAIL_*]``, during a body waypoint)
    or, with ``prm[P_GRIP_RELEASE]``, a grip whose embedded cone the applied efforts exceed. The
    boom is then free: body and end-effector move together (:func:`coupled_derivative`). For
    ``prm[P_DETECT_DELAY]`` seconds the controller still believes the boom anchored; then it
    shares the body wrench among the other three and holds the free tip at its lost anchor with
    the end-effector PD law. With ``prm[P_REGRASP]`` the boom grips that anchor again once the
    body waypoint is reached (an end-effector stage that logs ``released`` = the boom), and the
    plan goes on. A second grip lost, or another boom due to move while one has no grip, ends the
    run with ``STATUS_GRIP_LOST``.

    Parameters
    ----------
    n_steps : int
        Most steps to take in this call.
    prm : numpy.ndarray, shape (N_PARAMS,)
    kp, kd, ee_kp, ee_kd : numpy.ndarray, shapes (3,), (3,), (2,), (2,)
        Controller gains.
    settings : numpy.ndarray, shape (N_SETTINGS,), or None
        Force-distribution settings (:func:`reachbot.control.distribution.distribution_settings`);
        ``None`` for ``pinv``, which then compiles (and caches) a loop without the QP.
    corners : numpy.ndarray, shape (n, 2)
    plan_kind, plan_boom, plan_anchor, plan_wp : numpy.ndarray of int64, shape (K,)
    plan_final : numpy.ndarray of bool, shape (K,)
    plan_target : numpy.ndarray, shape (K, 3)
        The plan (:class:`reachbot.planning.waypoints.Plan`).
    anchor_normals : numpy.ndarray, shape (n_anchors, 2)
        Wall normal at each anchor (:func:`reachbot.model.gripper.anchor_normals`).
    body : numpy.ndarray, shape (6,)
        Body state.
    tip : numpy.ndarray, shape (4,)
        Moving (or free) boom's ``(b, theta, b', theta')``.
    ee : numpy.ndarray, shape (4,)
        Moving (or free) end-effector's position and velocity in ``C_w`` (coupled motion only).
    grips : numpy.ndarray, shape (n, 2)
        Grip points of the anchored booms (a free boom keeps its lost anchor).
    normals : numpy.ndarray, shape (n, 2)
        Wall normal at each boom's grip.
    attached : numpy.ndarray of bool, shape (n,)
    ref_body : numpy.ndarray, shape (9,)
        The active (or last) body target: pose, velocity and acceleration.
    efforts : numpy.ndarray, shape (2, n, 2)
        Last commanded (``[0]``) and applied (``[1]``) efforts.
    istate : numpy.ndarray of int64, shape (N_ISTATE,)
        Integer run state (:mod:`reachbot.simulation.layout`, ``S_*``).
    fstate : numpy.ndarray, shape (N_FSTATE,)
        Float run state (``F_*``): what the held body of the frozen end-effector stage violates
        (momentum removed, unbalanced wrench ignored).
    rng : numpy.ndarray of uint64, shape (1,)
        Noise generator state.
    clip_count : numpy.ndarray of int64, shape (n, 2)
        Steps on which each actuator was clipped.
    reached_step : numpy.ndarray of int64, shape (K,)
        Step at which each target was reached (-1 while not).
    log : numpy.ndarray, shape (rows, N_COLUMNS)
        Logged rows (:data:`reachbot.simulation.layout.COLUMNS`); a final row is written when the
        run ends.
    pairs : numpy.ndarray, shape (4, n, 2)
        Scratch (:func:`scratch_arrays`): process noise, grip points relative to the body, boom
        axes and planned contact forces.
    vecs : numpy.ndarray, shape (7, >= max(10, n))
        Scratch: the integrators' stages (rows 0-5) and boom lengths (row 6, first ``n``).
    belief : numpy.ndarray of bool, shape (n,)
        Scratch: the booms the controller believes anchored.

    The loop is compiled without numba's reference-counting runtime (:data:`reachbot._jit.jit_loop`),
    so it allocates nothing: every array it uses is passed in.

    Returns
    -------
    int
        The status code after this chunk.
    """
    n = corners.shape[0]
    cmd = efforts[0]
    applied = efforts[1]
    noise = pairs[0]
    r = pairs[1]
    u = pairs[2]
    x = pairs[3]
    k1 = vecs[0]
    k2 = vecs[1]
    k3 = vecs[2]
    k4 = vecs[3]
    tmp = vecs[4]
    zc = vecs[5]
    bl = vecs[6]
    for i in range(n):
        noise[i, 0] = 0.0
        noise[i, 1] = 0.0
    coupled = prm[P_COUPLED] > 0.0
    method = int(prm[P_DIST])
    release_on_slip = prm[P_GRIP_RELEASE] > 0.0
    fail_boom = int(prm[P_FAIL_BOOM])
    fail_wp = int(prm[P_FAIL_WP])
    fail_steps = int(math.ceil(prm[P_FAIL_DELAY] / prm[P_DT] - 1e-9))
    detect_steps = int(math.ceil(prm[P_DETECT_DELAY] / prm[P_DT] - 1e-9))
    regrasp_on = prm[P_REGRASP] > 0.0
    joint_target_k = -1
    b_d = 0.0
    th_d = 0.0
    dstatus = istate[S_DIST_LAST]
    sigma = prm[P_NOISE]
    log_every = istate[S_LOG_EVERY]
    # first logged step at or after the current one (rows fall on multiples of log_every)
    next_log = ((istate[S_STEP] + log_every - 1) // log_every) * log_every
    for _ in range(n_steps):
        if istate[S_STATUS] != STATUS_RUNNING:
            break
        k = istate[S_TARGET]
        step = istate[S_STEP]
        if step == 0 and k == 0:
            istate[S_WP_START] = 0
            _begin_target(plan_kind[0], plan_boom[0], plan_target[0, 0], plan_target[0, 1],
                          plan_target[0, 2], body, tip, ee, corners, grips, attached, ref_body,
                          coupled, prm, fstate, istate, step)
        free = istate[S_FREE]
        stage, moving, regrasp = active_target(istate, plan_kind, plan_boom)
        # the active target (a re-grasp aims at the lost anchor, kept in grips)
        gx = plan_target[k, 0]
        gy = plan_target[k, 1]
        gphi = plan_target[k, 2]
        if regrasp:
            gx = grips[free, 0]
            gy = grips[free, 1]
        c, s, ca, sa = loop_trig(stage, coupled, moving, body, tip, ee, corners)
        if _target_reached(stage, moving, body, c, s, tip, ca, sa, gx, gy, gphi, corners, prm):
            close, event = target_reached(istate, reached_step, plan_kind, plan_boom, plan_wp,
                                          plan_final, regrasp_on, step)
            if close != CLOSE_NONE:
                grip_at_tip(moving, body, tip, corners, grips, attached)
                if close == CLOSE_NEW:
                    normals[moving, 0] = anchor_normals[plan_anchor[k], 0]
                    normals[moving, 1] = anchor_normals[plan_anchor[k], 1]
            free = istate[S_FREE]
            if event == EV_DONE:
                _log_now(log, istate, prm, plan_wp, gx, gy, body, ref_body, tip, corners,
                         grips, attached, efforts, normals, stage, moving, k, dstatus)
                break
            k = istate[S_TARGET]
            stage, moving, regrasp = active_target(istate, plan_kind, plan_boom)
            gx = plan_target[k, 0]
            gy = plan_target[k, 1]
            gphi = plan_target[k, 2]
            if event == EV_LOST:
                _log_now(log, istate, prm, plan_wp, gx, gy, body, ref_body, tip, corners,
                         grips, attached, efforts, normals, stage, moving, k, dstatus)
                break
            if regrasp:
                # re-grasp: the free boom moves back to its lost anchor before the plan goes on
                gx = grips[free, 0]
                gy = grips[free, 1]
            _begin_target(stage, moving, gx, gy, gphi, body, tip, ee, corners, grips, attached,
                          ref_body, coupled, prm, fstate, istate, step)
            c, s, ca, sa = loop_trig(stage, coupled, moving, body, tip, ee, corners)
        if step >= istate[S_MAX_STEPS]:
            istate[S_STATUS] = STATUS_TIMEOUT
            _log_now(log, istate, prm, plan_wp, gx, gy, body, ref_body, tip, corners,
                     grips, attached, efforts, normals, stage, moving, k, dstatus)
            break
        if failure_due(istate, fail_boom, fail_wp, fail_steps, stage, plan_wp[k], step):
            # the scenario's grasp failure
            if attached[fail_boom]:
                if not let_go(istate, fail_boom, LOST_FORCED, step, stage):
                    _log_now(log, istate, prm, plan_wp, gx, gy, body, ref_body, tip, corners,
                             grips, attached, efforts, normals, stage, moving, k, dstatus)
                    break
                release_grip(fail_boom, body, tip, ee, corners, grips, attached)
                free = fail_boom
        # What the controller does: with a free boom in the body stage, it first (until the
        # loss is detected) believes the boom anchored, then treats it as a moving boom held at
        # its lost anchor while the other three move the body.
        ctrl_stage = stage
        ctrl_boom = moving
        ctrl_coupled = coupled
        if stage == BODY and free >= 0:
            ca = math.cos(body[Y_PHI] + tip[T_THETA])
            sa = math.sin(body[Y_PHI] + tip[T_THETA])
        known, unknown = controller_belief(istate, stage, step, detect_steps)
        if known >= 0:
            ctrl_stage = END_EFFECTOR
            ctrl_boom = known
            ctrl_coupled = True
        for i in range(n):
            belief[i] = attached[i] or i == unknown
        if ctrl_stage == END_EFFECTOR and (ctrl_coupled or regrasp or joint_target_k != k):
            # The joint target of a tip target moves only with the body.
            hx = gx
            hy = gy
            if stage == BODY:
                hx = grips[ctrl_boom, 0]
                hy = grips[ctrl_boom, 1]
            b_d, th_d = boom_joints_cs(body[Y_X], body[Y_Y], body[Y_PHI], c, s,
                                       corners[ctrl_boom, 0], corners[ctrl_boom, 1], hx, hy)
            joint_target_k = k if not (regrasp or stage == BODY) else -1
        dstatus, limited = command_joint(ctrl_stage, ctrl_boom, body, c, s, tip, ca, sa, ref_body,
                                         b_d, th_d, corners, grips, belief, normals, settings,
                                         prm, method, ctrl_coupled, kp, kd, ee_kp, ee_kd, cmd, r,
                                         u, bl, x)
        if limited:
            istate[S_LIMITED] += 1
            if istate[S_LIMITED_FIRST] < 0:
                istate[S_LIMITED_FIRST] = step
        istate[S_DIST_LAST] = dstatus
        if dstatus != 0:
            istate[S_DIST_BAD] += 1
            if istate[S_DIST_FIRST] < 0:
                istate[S_DIST_FIRST] = step
        if sigma > 0.0:
            fill_normal(rng, sigma, noise)
        apply_limits(cmd, prm, noise, applied, clip_count)
        if release_on_slip:
            j = slipping_grip(body, c, s, corners, grips, attached, normals, applied, prm)
            if j >= 0:
                istate[S_SLIPS] += 1
                if not let_go(istate, j, LOST_SLIP, step, stage):
                    _log_now(log, istate, prm, plan_wp, gx, gy, body, ref_body, tip, corners,
                             grips, attached, efforts, normals, stage, moving, k, dstatus)
                    break
                release_grip(j, body, tip, ee, corners, grips, attached)
                free = j
        if step == next_log:
            next_log += log_every
            _log_now(log, istate, prm, plan_wp, gx, gy, body, ref_body, tip, corners,
                     grips, attached, efforts, normals, stage, moving, k, dstatus)
        together = -1          # the free end-effector that moves with the body, if any
        if stage == BODY:
            together = free
        elif coupled:
            together = moving
        if stage != BODY and not coupled:
            held_body_imbalance(moving, body, c, s, ca, sa, tip, corners, grips, attached, applied,
                                fstate, istate, step)
        if together >= 0:
            coupled_step(together, body, c, s, ee, tip, corners, grips, attached, applied, prm,
                         zc, k1, k2, k3, k4, tmp)
        else:
            plant_step(stage, moving, body, tip, corners, grips, attached, applied, prm,
                       k1, k2, k3, k4, tmp)
        istate[S_STEP] = step + 1
        status = STATUS_RUNNING
        for j in range(N_BODY):
            if not math.isfinite(body[j]):
                status = STATUS_DIVERGED
        for j in range(N_TIP):
            if not math.isfinite(tip[j]):
                status = STATUS_DIVERGED
        if body[Y_VX] * body[Y_VX] + body[Y_VY] * body[Y_VY] > prm[P_MAX_SPEED] ** 2:
            status = STATUS_DIVERGED
        at_row = step + 1 == next_log
        if status == STATUS_RUNNING and (stage != BODY or free >= 0 or at_row):
            # Boom lengths: a free boom every step, the anchored ones at every logged row (a
            # held body does not move them).
            for i in range(n):
                if attached[i]:
                    if not at_row or (stage != BODY and not coupled):
                        continue
                    b, _, _ = boom_axis(body[Y_X], body[Y_Y], body[Y_PHI], corners[i, 0],
                                        corners[i, 1], grips[i, 0], grips[i, 1])
                else:
                    b = tip[T_B]
                if b > prm[P_B_MAX] or b < prm[P_B_MIN]:
                    status = STATUS_BOOM_RANGE
                    istate[S_FAIL_BOOM] = i
        if status != STATUS_RUNNING:
            istate[S_STATUS] = status
            _log_now(log, istate, prm, plan_wp, gx, gy, body, ref_body, tip, corners,
                     grips, attached, efforts, normals, stage, moving, k, dstatus)
            break
    return istate[S_STATUS]
