"""Body-movement control (computed torque) and end-effector PD law, closed loop and open loop.

The closed-loop tests drive the compiled step functions (kernel.command, apply_limits,
plant_step) in a Python loop and hold the body error against the closed-form solution of the
paper's error dynamics e'' + K_D e' + K_P e = 0 (eq. li_4.1-17).
"""

import math

import numpy as np
import pytest

import reachbot
from reachbot.control.body import desired_wrench, stance_efforts
from reachbot.control.end_effector import pd_efforts
from reachbot.control.limits import clip
from reachbot.model.grasp import boom_tip_force, contact_wrench
from reachbot.model.kinematics import body_corners, boom_axis
from reachbot.simulation import kernel as K
from reachbot.simulation import layout as L
from reachbot.simulation.loop import apply_limits as loop_apply_limits
from reachbot.simulation.runner import KernelState

CORNERS = body_corners(0.30, 0.20)
GRIPS = np.array([[2.0, 2.1], [-2.4, 1.9], [-2.1, -2.0], [2.5, -1.8]])
MASS, INERTIA = 30.0, 30.0 * (0.3 ** 2 + 0.2 ** 2) / 12


def params(dt, clip_on=False, mass_true=MASS, inertia_true=INERTIA, method=0):
    prm = np.zeros(L.N_PARAMS)
    prm[L.P_DT] = dt
    prm[L.P_MASS], prm[L.P_INERTIA] = MASS, INERTIA
    prm[L.P_MASS_TRUE], prm[L.P_INERTIA_TRUE] = mass_true, inertia_true
    prm[L.P_EE_MASS] = 1.0
    prm[L.P_FORCE_LIMIT], prm[L.P_TORQUE_LIMIT] = 5.0, 2.5
    prm[L.P_CLIP] = 1.0 if clip_on else 0.0
    prm[L.P_INTEGRATOR] = method
    return prm


def apply_limits(cmd, prm, noise, applied, count):
    """The loop's limits step (:func:`reachbot.simulation.loop.apply_limits`) with the planar
    limits and clip flag of a parameter vector."""
    limits = np.tile([prm[L.P_FORCE_LIMIT], prm[L.P_TORQUE_LIMIT]], (cmd.shape[0], 1))
    loop_apply_limits(cmd, limits, prm[L.P_CLIP] > 0.0, noise, applied, count)


def simulate_body(dt, t_end, kp, kd, pose0, target, clip_on=False, check=None):
    """Body stage only; the reference is a constant step to ``target``. Returns poses (n+1, 3)."""
    prm = params(dt, clip_on)
    body = np.zeros(6)
    body[:3] = pose0
    ref = np.zeros(9)
    ref[:3] = target
    attached = np.ones(4, dtype=np.bool_)
    cmd, r, x, noise, applied = (np.zeros((4, 2)) for _ in range(5))
    clip_count = np.zeros((4, 2), dtype=np.int64)
    tip = np.zeros(4)
    ks = [np.zeros(6) for _ in range(5)]
    kp, kd = np.asarray(kp, float), np.asarray(kd, float)
    n = int(round(t_end / dt))
    poses = np.empty((n + 1, 3))
    poses[0] = body[:3]
    for k in range(n):
        K.command(K.BODY, 0, body, tip, ref, 0.0, 0.0, CORNERS, GRIPS, attached, prm, kp, kd,
                  kp[:2], kd[:2], cmd, r, x)
        apply_limits(cmd, prm, noise, applied, clip_count)
        if check is not None:
            check(cmd, applied)
        K.plant_step(K.BODY, 0, body, tip, CORNERS, GRIPS, attached, applied, prm, *ks)
        poses[k + 1] = body[:3]
    return poses, clip_count


def analytic_error(t, e0, k, c):
    """Solution of e'' + c e' + k e = 0 with e(0) = e0, e'(0) = 0."""
    a = c / 2.0
    disc = a * a - k
    if disc == 0.0:  # critically damped
        return e0 * np.exp(-a * t) * (1.0 + a * t)
    if disc < 0.0:  # under-damped
        wd = math.sqrt(-disc)
        return e0 * np.exp(-a * t) * (np.cos(wd * t) + a / wd * np.sin(wd * t))
    s = math.sqrt(disc)  # over-damped
    r1, r2 = -a + s, -a - s
    return e0 * (r2 * np.exp(r1 * t) - r1 * np.exp(r2 * t)) / (r2 - r1)


def test_analytic_solutions_solve_the_ode():
    """The closed forms themselves: initial conditions and the ODE residual (finite differences)."""
    t = np.linspace(0, 3, 3001)
    h = t[1] - t[0]
    for k, c in [(4.0, 1.0), (4.0, 4.0), (2.0, 5.0)]:
        e = analytic_error(t, 0.3, k, c)
        assert e[0] == pytest.approx(0.3)
        assert (e[1] - e[0]) / h == pytest.approx(0.0, abs=1e-3)
        ed = np.gradient(e, h)
        edd = np.gradient(ed, h)
        assert np.max(np.abs(edd[5:-5] + c * ed[5:-5] + k * e[5:-5])) < 1e-4


# gains per axis: (K_P, K_D) under-damped, critically damped and over-damped
DAMPING = {"under": (4.0, 1.0), "critical": (4.0, 4.0), "over": (2.0, 5.0)}
ORDERS = [("under", "critical", "over"), ("critical", "over", "under"), ("over", "under", "critical")]


@pytest.mark.parametrize("order", ORDERS, ids=["-".join(o) for o in ORDERS])
def test_closed_loop_matches_error_dynamics(order):
    """Exact model, no clipping: each error component follows e'' + K_D e' + K_P e = 0.

    The kernel holds the efforts over a step (zero-order hold), which the continuous law does not:
    the simulated error differs from the closed form by O(dt). We check (1) that difference is
    O(dt) small, (2) it halves when dt halves (first order; a model or sign error would not
    vanish), and (3) the Richardson extrapolation 2 e(dt/2) - e(dt) matches the closed form to
    ~1e-6 of the initial error.
    """
    kp = np.array([DAMPING[o][0] for o in order])
    kd = np.array([DAMPING[o][1] for o in order])
    target = np.array([0.3, 0.2, 0.25])
    e0 = np.array([0.1, -0.08, 0.06])
    t_end = 4.0
    errs = {}
    for dt in (1e-3, 5e-4):
        poses, clip_count = simulate_body(dt, t_end, kp, kd, target + e0, target)
        assert not clip_count.any()
        t = np.arange(poses.shape[0]) * dt
        sim = poses - target
        exact = np.column_stack([analytic_error(t, e0[j], kp[j], kd[j]) for j in range(3)])
        errs[dt] = sim - exact
    coarse, fine = errs[1e-3], errs[5e-4][::2]
    for j in range(3):
        assert np.max(np.abs(coarse[:, j])) < 2 * 1e-3 * abs(e0[j])
        assert np.max(np.abs(coarse[:, j])) / np.max(np.abs(fine[:, j])) == pytest.approx(2.0, rel=0.05)
        assert np.max(np.abs(2 * fine[:, j] - coarse[:, j])) < 2e-6 * abs(e0[j])


def test_closed_loop_converges_to_target():
    poses, _ = simulate_body(1e-3, 8.0, [4, 4, 4], [4, 4, 4], [0.1, -0.1, 0.1], [0.0, 0.0, 0.0])
    assert np.max(np.abs(poses[-1])) < 1e-3 * 0.1 * 2
    # the step response of a critically damped loop does not overshoot
    assert np.all(poses[:, 0] > -1e-9) and np.all(poses[:, 1] < 1e-9)


def test_model_error_breaks_the_analytic_response():
    """With the true mass twice the modelled one the response is no longer the closed form."""
    prm = params(1e-3, mass_true=2 * MASS, inertia_true=2 * INERTIA)
    body = np.zeros(6)
    body[0] = 0.1
    ref = np.zeros(9)
    att = np.ones(4, dtype=np.bool_)
    cmd, r, x, noise, applied = (np.zeros((4, 2)) for _ in range(5))
    cc = np.zeros((4, 2), dtype=np.int64)
    ks = [np.zeros(6) for _ in range(5)]
    kp = kd = np.array([4.0, 4.0, 4.0])
    for _ in range(1000):
        K.command(0, 0, body, np.zeros(4), ref, 0.0, 0.0, CORNERS, GRIPS, att, prm, kp, kd,
                  kp[:2], kd[:2], cmd, r, x)
        apply_limits(cmd, prm, noise, applied, cc)
        K.plant_step(0, 0, body, np.zeros(4), CORNERS, GRIPS, att, applied, prm, *ks)
    assert abs(body[0] - analytic_error(1.0, 0.1, 4.0, 4.0)) > 1e-2


def test_clipping_is_counted_and_limits_respected():
    exceed = np.zeros((4, 2), dtype=np.int64)
    limits = np.array([5.0, 2.5])

    def check(cmd, applied):
        assert np.all(np.abs(applied) <= limits)
        over = np.abs(cmd) > limits
        np.testing.assert_array_equal(applied[over], np.sign(cmd[over]) * np.broadcast_to(limits, cmd.shape)[over])
        np.testing.assert_array_equal(applied[~over], cmd[~over])
        exceed[:] += over

    _, clip_count = simulate_body(1e-3, 2.0, [4, 4, 4], [4, 4, 4], [1.0, -0.8, 0.5], [0, 0, 0],
                                  clip_on=True, check=check)
    assert exceed.sum() > 100  # a 1 m step asks for ~120 N of a 30 kg body
    np.testing.assert_array_equal(clip_count, exceed)


def test_apply_limits_noise_after_clipping_and_clip_off():
    cmd = np.array([[7.0, -3.0], [-9.0, 1.0], [4.0, 2.6], [-5.0, -2.5]])
    noise = np.full((4, 2), 0.25)
    applied = np.zeros((4, 2))
    count = np.zeros((4, 2), dtype=np.int64)
    apply_limits(cmd, params(1e-3, clip_on=True), noise, applied, count)
    np.testing.assert_array_equal(applied, [[5.25, -2.25], [-4.75, 1.25], [4.25, 2.75], [-4.75, -2.25]])
    np.testing.assert_array_equal(count, [[1, 1], [1, 0], [0, 1], [0, 0]])
    apply_limits(cmd, params(1e-3, clip_on=False), np.zeros((4, 2)), applied, count)
    np.testing.assert_array_equal(applied, cmd)
    np.testing.assert_array_equal(count, [[1, 1], [1, 0], [0, 1], [0, 0]])


@pytest.mark.parametrize("clip_on", [True, False])
def test_hallway_kernel_run_clipping(clip_on):
    """The first seconds of the paper's hallway (an end-effector move) through KernelState."""
    sc = reachbot.load_scenario(**{"controller.clip": clip_on})
    state = KernelState(sc)
    state.advance(3000)
    log = state.log[: state.istate[L.S_NLOG]]
    limits = (sc.robot.prismatic_force_limit, sc.robot.revolute_torque_limit)
    cmd_peak = 0.0
    for i in range(4):
        o = L.L_BOOM0 + i * L.L_BOOM_STRIDE
        for col, cmd_col, lim in ((L.B_FORCE, L.B_FORCE_CMD, limits[0]),
                                  (L.B_TORQUE, L.B_TORQUE_CMD, limits[1])):
            applied, cmd = log[:, o + col], log[:, o + cmd_col]
            cmd_peak = max(cmd_peak, np.max(np.abs(cmd)) / lim)
            if clip_on:
                assert np.all(np.abs(applied) <= lim)
                np.testing.assert_array_equal(applied, np.clip(cmd, -lim, lim))
            else:
                np.testing.assert_array_equal(applied, cmd)
    assert cmd_peak > 1.0  # the commands do exceed a limit in this stretch
    if clip_on:
        assert state.clip_count.sum() > 0
    else:
        assert state.clip_count.sum() == 0


# --- open-loop checks ----------------------------------------------------------------------------
def test_desired_wrench_signs_and_scaling():
    kp, kd = np.array([4.0, 5.0, 6.0]), np.array([1.0, 2.0, 3.0])
    ref = np.zeros(9)
    # displaced +x, +y, +phi at rest: restoring wrench is negative, M Kp e
    w = desired_wrench(MASS, INERTIA, kp, kd, np.array([0.1, 0.2, 0.3, 0, 0, 0]), ref)
    np.testing.assert_allclose(w, [-MASS * 0.4, -MASS * 1.0, -INERTIA * 1.8], rtol=1e-14)
    # moving at the target: damping opposes velocity
    w = desired_wrench(MASS, INERTIA, kp, kd, np.array([0, 0, 0, 0.1, -0.2, 0.3]), ref)
    np.testing.assert_allclose(w, [-MASS * 0.1, MASS * 0.4, -INERTIA * 0.9], rtol=1e-14)
    # feed-forward acceleration and matched reference velocity
    ref2 = np.array([1.0, 2.0, 0.5, 0.1, 0.2, 0.3, 0.5, -0.5, 2.0])
    w = desired_wrench(MASS, INERTIA, kp, kd, np.array([1.0, 2.0, 0.5, 0.1, 0.2, 0.3]), ref2)
    np.testing.assert_allclose(w, [MASS * 0.5, -MASS * 0.5, INERTIA * 2.0], rtol=1e-14)
    # heading error takes the short way round
    w = desired_wrench(MASS, INERTIA, kp, kd, np.array([0, 0, math.pi - 0.1, 0, 0, 0]),
                       np.array([0, 0, -math.pi + 0.1, 0, 0, 0, 0, 0, 0]))
    assert w[2] == pytest.approx(INERTIA * 6.0 * 0.2)


def test_stance_efforts_produce_the_wrench():
    """The anchored booms' contact forces -boom_tip_force(efforts) sum to the requested wrench."""
    rng = np.random.default_rng(40)
    for _ in range(100):
        pose = np.array([rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5)])
        mask = np.ones(4, dtype=np.bool_)
        if rng.random() < 0.5:
            mask[rng.integers(4)] = False
        w = rng.normal(size=3) * [10, 10, 2]
        eff = np.full((4, 2), 123.0)
        r, x = np.zeros((4, 2)), np.zeros((4, 2))
        stance_efforts(pose, CORNERS, GRIPS, mask, *w, r, x, eff)
        total = np.zeros(3)
        for i in np.flatnonzero(mask):
            b, ux, uy = boom_axis(*pose, *CORNERS[i], *GRIPS[i])
            f = -np.array(boom_tip_force(ux, uy, b, *eff[i]))
            total += contact_wrench(*(GRIPS[i] - pose[:2]), *f)
        np.testing.assert_allclose(total, w, atol=1e-10 * np.abs(w).max())
        assert np.all(eff[~mask] == 123.0)  # free booms untouched


def test_pd_law_signs():
    kp, kd = np.array([16.0, 100.0]), np.array([8.0, 60.0])
    # boom too short: extend (f > 0); angle too small: turn CCW (tau > 0)
    f, t = pd_efforts(kp, kd, 3.0, 0.5, 0.0, 0.0, 2.5, 0.4, 0.0, 0.0)
    assert f == pytest.approx(16 * 0.5) and t == pytest.approx(100 * 0.1)
    # too long / too far CCW: the opposite signs
    f, t = pd_efforts(kp, kd, 3.0, 0.5, 0.0, 0.0, 3.5, 0.7, 0.0, 0.0)
    assert f < 0 and t < 0
    # at the target but moving: damping opposes the motion
    f, t = pd_efforts(kp, kd, 3.0, 0.5, 0.0, 0.0, 3.0, 0.5, 0.2, -0.1)
    assert f == pytest.approx(-8 * 0.2) and t == pytest.approx(60 * 0.1)
    # the angle error takes the short way across +-pi
    f, t = pd_efforts(kp, kd, 3.0, math.pi - 0.1, 0.0, 0.0, 3.0, -math.pi + 0.1, 0.0, 0.0)
    assert t == pytest.approx(-100 * 0.2)


def test_pd_law_drives_end_effector_to_target():
    """PD law on the polar plant (shoulder at rest) brings the tip to rest at (b_d, theta_d)."""
    kp, kd = np.array([16.0, 100.0]), np.array([8.0, 60.0])
    z = np.array([2.0, 0.2, 0.0, 0.0])
    ks = [np.zeros(4) for _ in range(5)]
    for _ in range(20_000):
        f, t = pd_efforts(kp, kd, 3.5, 1.0, 0.0, 0.0, *z)
        K.integrate_tip(z, f, t, 1.0, 1e-3, 0, *ks)
    np.testing.assert_allclose(z, [3.5, 1.0, 0.0, 0.0], atol=1e-6)


def test_clip():
    assert clip(7.0, 5.0) == 5.0 and clip(-7.0, 5.0) == -5.0 and clip(3.0, 5.0) == 3.0
    assert clip(5.0, 5.0) == 5.0 and clip(-5.0, 5.0) == -5.0
