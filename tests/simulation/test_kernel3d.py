"""The compiled spatial step (reachbot.simulation.kernel3d.control_step_call) against the NumPy
oracle of the paper's SE(3) equations (reachbot.simulation.reference3d), and the physics of the
closed loop: a torque-free asymmetric body, computed-torque error dynamics against their closed
form, and gravity compensation.

All of it goes through the one compiled entry point ``control_step_call`` (so the file adds a
single compilation to the suite). A body with no boom attached is torque-free: nothing is
commanded to a free boom and nothing acts on the body but gravity.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from reachbot.control.methods import METHODS
from reachbot.model import se3
from reachbot.model.spatial import attitude_error, shoulder_frame
from reachbot.simulation import kernel3d as K
from reachbot.simulation import layout3d as L
from reachbot.simulation import reference3d as REF
from reachbot.simulation.noise import seed_state

MARS = 3.71
LIMITS = (2.5, 2.5, 5.0)     # N m, N m, N: the paper's robot


# --- random robots, stances and states ------------------------------------------------------------
def random_quat(rng) -> np.ndarray:
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def axis_angle_quat(axis, angle) -> np.ndarray:
    n = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * n])


def random_inertia(rng, scale=0.3) -> np.ndarray:
    """Full inertia tensor of a real body (triangle inequality), random principal axes."""
    mom = np.sort(rng.uniform(0.5, 1.5, 3)) * scale
    mom[2] = min(mom[2], 0.95 * (mom[0] + mom[1]))
    Q = se3.quat_matrix(random_quat(rng))
    return Q @ np.diag(mom) @ Q.T


def random_robot(rng, n):
    half = np.array([0.15, 0.10, 0.10])
    shoulders, axes = [], []
    for _ in range(n):
        s = rng.uniform(-1, 1, 3) * half
        shoulders.append(s)
        axes.append(shoulder_frame(s / np.linalg.norm(s) + 0.3 * rng.normal(size=3),
                                   rng.normal(size=3)))
    return np.array(shoulders), np.array(axes)


def random_stance(rng, shoulders, axes, p, R) -> np.ndarray:
    return np.array([se3.tip_position(p, R, s, A, (rng.uniform(-1.2, 1.2), rng.uniform(-0.9, 0.9),
                                                   rng.uniform(1.0, 4.0)))
                     for s, A in zip(shoulders, axes)])


def gravity_vector(rng, magnitude=MARS) -> np.ndarray:
    g = rng.normal(size=3)
    return g * magnitude / np.linalg.norm(g)


def set_inertia(prm, modelled, true):
    prm[L.P3_INERTIA:L.P3_INERTIA + 9] = modelled.ravel()
    prm[L.P3_INERTIA_TRUE:L.P3_INERTIA_TRUE + 9] = true.ravel()
    prm[L.P3_INERTIA_TRUE_INV:L.P3_INERTIA_TRUE_INV + 9] = np.linalg.inv(true).ravel()


def params(dt=1e-3, method=0, clip_on=False, gravity=(0.0, 0.0, 0.0), mass=30.0,
           mass_true=None, inertia=None, inertia_true=None, kp=(0.0,) * 6, kd=(0.0,) * 6,
           ee_kp=(0.0,) * 3, ee_kd=(0.0,) * 3):
    prm = np.zeros(L.N_PARAMS)
    prm[L.P_DT], prm[L.P_INTEGRATOR] = dt, method
    prm[L.P_CLIP] = 1.0 if clip_on else 0.0
    prm[L.P_MASS] = mass
    prm[L.P_MASS_TRUE] = mass if mass_true is None else mass_true
    prm[L.P_EE_MASS] = 1.0
    inertia = np.diag([0.2, 0.325, 0.325]) if inertia is None else inertia
    set_inertia(prm, inertia, inertia if inertia_true is None else inertia_true)
    prm[L.P3_GRAVITY:L.P3_GRAVITY + 3] = gravity
    prm[L.P3_KP:L.P3_KP + 6], prm[L.P3_KD:L.P3_KD + 6] = kp, kd
    prm[L.P3_EE_KP:L.P3_EE_KP + 3], prm[L.P3_EE_KD:L.P3_EE_KD + 3] = ee_kp, ee_kd
    prm[L.P_MAX_SPEED] = 10.0
    return prm


class Stepper:
    """The kernel arrays of one robot, stepped by ``control_step_call``."""

    def __init__(self, shoulders, axes, grips, attached, prm, limits=None):
        self.shoulders, self.axes, self.grips = shoulders, axes, grips
        self.attached, self.prm = attached, prm
        n = len(shoulders)
        self.limits = np.tile(LIMITS, (n, 1)) if limits is None else limits
        self.rng = seed_state(0)
        self.cmd, self.applied = np.zeros((n, 3)), np.zeros((n, 3))
        self.clip_count = np.zeros((n, 3), dtype=np.int64)

    def step(self, z, ref, stage=K.BODY, moving=-1, tip_ref=None, noise=None, free=None,
             belief=None):
        """One step; ``free`` (the plant's boom without a grip) defaults to the moving boom of
        an end-effector stage, ``belief`` (the booms the controller believes anchored) to
        ``attached``."""
        n = len(self.shoulders)
        if free is None:
            free = moving if stage == K.END_EFFECTOR else -1
        K.control_step_call(stage, moving, free, z, ref,
                            np.zeros(3) if tip_ref is None else tip_ref, self.shoulders,
                            self.axes, self.grips, self.attached,
                            self.attached if belief is None else belief, self.limits,
                            self.prm, self.rng, np.zeros((n, 3)) if noise is None else noise,
                            self.cmd, self.applied, self.clip_count)


def random_case(rng, stage, clip_on, method, omega=0.2):
    """A random robot (4 to 6 booms), stance, state, targets, gains, model error, Mars gravity in
    a random direction and the moving boom's free tip."""
    n = int(rng.integers(4, 7))
    shoulders, axes = random_robot(rng, n)
    p, q = rng.normal(size=3), random_quat(rng)
    grips = random_stance(rng, shoulders, axes, p, se3.quat_matrix(q))
    prm = params(method=method, clip_on=clip_on, gravity=gravity_vector(rng), mass_true=33.0,
                 inertia=random_inertia(rng), inertia_true=random_inertia(rng, 0.4),
                 kp=rng.uniform(0.5, 10, 6), kd=rng.uniform(0.5, 10, 6),
                 ee_kp=rng.uniform(1, 50, 3), ee_kd=rng.uniform(1, 30, 3))
    z = np.zeros(L.N_STATE)
    z[L.Y_P:L.Y_P + 3], z[L.Y_Q:L.Y_Q + 4] = p, q
    z[L.Y_V:L.Y_V + 3] = rng.normal(size=3) * 0.1
    z[L.Y_W:L.Y_W + 3] = rng.normal(size=3) * omega
    qd = q + 0.2 * rng.normal(size=4)
    ref = np.concatenate([p + rng.normal(size=3) * 0.2, qd / np.linalg.norm(qd)])
    attached = np.ones(n, dtype=np.bool_)
    moving, tip_ref = -1, np.zeros(3)
    if stage == K.END_EFFECTOR:
        moving = int(rng.integers(n))
        attached[moving] = False
        z[L.Y_TIP:L.Y_TIP + 3] = grips[moving] + rng.normal(size=3) * 0.2
        z[L.Y_TIPV:L.Y_TIPV + 3] = rng.normal(size=3) * 0.1
        tip_ref = grips[moving] + rng.normal(size=3) * 0.3
    elif rng.random() < 0.25:
        attached[int(rng.integers(n))] = False    # a free, still boom during a body stage
    noise = rng.normal(size=(n, 3)) * 0.01
    return dict(shoulders=shoulders, axes=axes, grips=grips, attached=attached, prm=prm, z=z,
                ref=ref, stage=stage, moving=moving, tip_ref=tip_ref, noise=noise)


def compiled_step(case):
    st = Stepper(case["shoulders"], case["axes"], case["grips"], case["attached"], case["prm"])
    z = case["z"].copy()
    st.step(z, case["ref"], case["stage"], case["moving"], case["tip_ref"], case["noise"].copy())
    return z, st.cmd.copy(), st.applied.copy(), st.clip_count.copy()


def oracle_step(case):
    return REF.step(case["stage"], case["moving"], case["z"], case["ref"], case["tip_ref"],
                    case["shoulders"], case["axes"], case["grips"], case["attached"],
                    np.tile(LIMITS, (len(case["shoulders"]), 1)), case["prm"], case["noise"])


def rel(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


# --- compiled step against the NumPy oracle ------------------------------------------------------
DISTRIBUTIONS = [METHODS["pinv"], METHODS["weighted"]]
STEP_CASES = [(s, c, m, 0) for s in (0, 1) for c in (True, False) for m in (0, 1)] + \
    [(s, True, 0, 1) for s in (0, 1) if 1 in DISTRIBUTIONS]


@pytest.mark.parametrize("stage,clip_on,method,dist", STEP_CASES,
                         ids=[f"{['body', 'ee'][s]}-{'clip' if c else 'noclip'}-"
                              f"{['rk4', 'euler'][m]}-{['pinv', 'weighted'][d > 0]}"
                              for s, c, m, d in STEP_CASES])
def test_control_step_matches_the_oracle(stage, clip_on, method, dist):
    """Commands, applied efforts (clipped, plus noise), clip counts and the state after one step,
    each to 1e-12 of its largest entry, on random robots and states under gravity."""
    rng = np.random.default_rng(1000 + 100 * stage + 10 * clip_on + 2 * method + dist)
    n_clipped = n_over = 0
    for _ in range(40):
        case = random_case(rng, stage, clip_on, method)
        if dist:
            case["prm"][L.P_DIST] = dist
        z, cmd, applied, count = compiled_step(case)
        zr, cmd_r, applied_r = oracle_step(case)
        assert rel(cmd, cmd_r) < 1e-12
        assert rel(applied, applied_r) < 1e-12
        assert rel(z, zr) < 1e-12
        assert np.linalg.norm(z[L.Y_Q:L.Y_Q + 4]) == pytest.approx(1.0, abs=1e-15)
        over = np.abs(cmd_r) > np.array(LIMITS)
        np.testing.assert_array_equal(count, over if clip_on else 0)
        n_clipped += count.sum()
        n_over += over.sum()
        if stage == K.BODY:      # free booms carry nothing and their tips stay put
            np.testing.assert_array_equal(cmd[~case["attached"]], 0.0)
            np.testing.assert_array_equal(z[L.Y_TIP:], case["z"][L.Y_TIP:])
    assert n_over > 20                       # the limits matter in these cases
    assert (n_clipped > 20) == clip_on


def test_rk4_and_euler_steps_differ():
    """Guard: the two integrators really are distinct (so the comparisons above test each)."""
    rng = np.random.default_rng(1200)
    case = random_case(rng, K.BODY, False, 0)
    a = compiled_step(case)[0]
    case["prm"][L.P_INTEGRATOR] = 1
    b = compiled_step(case)[0]
    assert np.max(np.abs(a - b)) > 1e-9


def test_rk4_step_matches_the_oracle_when_the_body_turns_fast():
    """At ~0.8 rad/s: the kernel's stage derivatives see the rotation of each RK4 stage's
    (unnormalised) quaternion, as the oracle does, so the steps agree to rounding (before
    ``quat_to_matrix`` divided by |q|^2 they differed by 7e-12, O(dt^5))."""
    rng = np.random.default_rng(1400)
    worst = 0.0
    for _ in range(40):
        case = random_case(rng, K.BODY, False, 0, omega=0.8)
        worst = max(worst, rel(compiled_step(case)[0], oracle_step(case)[0]))
    assert worst < 1e-12


# --- a boom that lost its grip in a body stage ----------------------------------------------------
def lost_grip_case(rng, clip_on, method):
    """A random body-stage case in which boom ``j`` has let go: its end-effector is in the plant
    state near the lost anchor, and the controller still believes it anchored."""
    case = random_case(rng, K.BODY, clip_on, method)
    case["attached"][:] = True
    j = int(rng.integers(len(case["shoulders"])))
    case["attached"][j] = False
    case["belief"] = np.ones(len(case["shoulders"]), dtype=np.bool_)
    case["free"] = j
    z = case["z"]
    z[L.Y_TIP:L.Y_TIP + 3] = case["grips"][j] + rng.normal(size=3) * 0.05
    z[L.Y_TIPV:L.Y_TIPV + 3] = rng.normal(size=3) * 0.1
    return case


@pytest.mark.parametrize("clip_on,method", [(True, 0), (False, 0), (True, 1)],
                         ids=["clip-rk4", "noclip-rk4", "clip-euler"])
def test_free_boom_step_before_detection_matches_the_oracle(clip_on, method):
    """A grip lost and not yet detected: the controller commands the boom as anchored at its
    lost anchor, and the plant applies those efforts to the free end-effector coupled to the
    body. Commands, efforts and the state (the free tip included) to 1e-12 of the oracle."""
    rng = np.random.default_rng(1600 + 10 * clip_on + method)
    moved = 0.0
    for _ in range(30):
        case = lost_grip_case(rng, clip_on, method)
        st = Stepper(case["shoulders"], case["axes"], case["grips"], case["attached"],
                     case["prm"])
        z = case["z"].copy()
        st.step(z, case["ref"], K.BODY, -1, case["tip_ref"], case["noise"].copy(),
                free=case["free"], belief=case["belief"])
        zr, cmd_r, applied_r = REF.step(K.BODY, -1, case["z"], case["ref"], case["tip_ref"],
                                        case["shoulders"], case["axes"], case["grips"],
                                        case["attached"], np.tile(LIMITS, (len(case["shoulders"]), 1)), case["prm"],
                                        case["noise"], free=case["free"],
                                        belief=case["belief"])
        assert rel(st.cmd, cmd_r) < 1e-12
        assert rel(st.applied, applied_r) < 1e-12
        assert rel(z, zr) < 1e-12
        j = case["free"]
        assert np.abs(st.cmd[j]).max() > 0.0          # still commanded as anchored
        moved = max(moved, np.abs(z[L.Y_TIPV:] - case["z"][L.Y_TIPV:]).max())
    assert moved > 1e-6                                # the free tip is integrated


def test_released_boom_and_body_conserve_momentum_without_efforts():
    """With zero efforts and zero gravity a free end-effector and the body coast: every other
    boom anchored but unloaded, the total linear momentum ``m v + m_e v_e`` and angular momentum
    about the origin (spin, orbit, end-effector) are conserved by a step after the release; with
    an effort on the free boom only (internal to body + end-effector) they still are."""
    rng = np.random.default_rng(1700)
    for with_effort in (False, True):
        case = lost_grip_case(rng, False, 0)
        prm = case["prm"].copy()
        prm[L.P3_GRAVITY:L.P3_GRAVITY + 3] = 0.0
        prm[L.P3_KP:L.P3_KP + 6] = 0.0
        prm[L.P3_KD:L.P3_KD + 6] = 0.0
        n = len(case["shoulders"])
        j = case["free"]
        attached = np.zeros(n, dtype=np.bool_)    # nothing on the rock: a closed system
        belief = np.zeros(n, dtype=np.bool_)
        if with_effort:                            # a PD law on the free boom only
            prm[L.P3_EE_KP:L.P3_EE_KP + 3] = (5.0, 5.0, 10.0)
            prm[L.P3_EE_KD:L.P3_EE_KD + 3] = 0.0
        st = Stepper(case["shoulders"], case["axes"], case["grips"], attached, prm)
        z = case["z"].copy()
        tip_ref = case["grips"][j] + 0.3
        m, me = prm[L.P_MASS_TRUE], prm[L.P_EE_MASS]
        I_b = prm[L.P3_INERTIA_TRUE:L.P3_INERTIA_TRUE + 9].reshape(3, 3)

        def momenta(z):
            R = se3.quat_matrix(z[L.Y_Q:L.Y_Q + 4])
            p, v = z[L.Y_P:L.Y_P + 3], z[L.Y_V:L.Y_V + 3]
            e, ve = z[L.Y_TIP:L.Y_TIP + 3], z[L.Y_TIPV:L.Y_TIPV + 3]
            spin = R @ I_b @ R.T @ z[L.Y_W:L.Y_W + 3]
            return (m * v + me * ve,
                    spin + m * np.cross(p, v) + me * np.cross(e, ve))

        P0, H0 = momenta(z)
        for _ in range(200):
            if with_effort:
                st.step(z, case["ref"], K.END_EFFECTOR, j, tip_ref, free=j, belief=belief)
            else:
                st.step(z, case["ref"], K.BODY, -1, None, free=j, belief=belief)
        P1, H1 = momenta(z)
        assert (np.abs(st.applied).max() > 0.1) == with_effort
        np.testing.assert_allclose(P1, P0, rtol=0, atol=1e-10 * (1 + np.abs(P0).max()))
        np.testing.assert_allclose(H1, H0, rtol=0, atol=1e-9 * (1 + np.abs(H0).max()))
        assert np.abs(z[L.Y_TIP:] - case["z"][L.Y_TIP:]).max() > 1e-3   # it moved


# --- torque-free asymmetric body ------------------------------------------------------------------
PRINCIPAL = np.array([0.20, 0.30, 0.40])             # kg m^2, all different
AXES = se3.rotation([1.0, 2.0, 3.0], 0.7)           # principal axes (columns) in C_r
INERTIA = AXES @ np.diag(PRINCIPAL) @ AXES.T       # a full tensor in the body frame


def free_body(dt, t_end, w_body, gravity=(0.0, 0.0, 0.0), method=0, every=10):
    """Integrate the body with every boom free (body stage, no gains: nothing is commanded).
    Returns the times, states (every ``every`` steps) and the final state."""
    rng = np.random.default_rng(7)
    shoulders, axes = random_robot(rng, 4)
    attached = np.zeros(4, dtype=np.bool_)
    prm = params(dt=dt, method=method, gravity=gravity, inertia=INERTIA)
    st = Stepper(shoulders, axes, np.zeros((4, 3)), attached, prm)
    z = np.zeros(L.N_STATE)
    q0 = random_quat(rng)
    z[L.Y_P:L.Y_P + 3] = [1.0, 2.0, 3.0]
    z[L.Y_Q:L.Y_Q + 4] = q0
    z[L.Y_V:L.Y_V + 3] = [0.1, -0.05, 0.02]
    z[L.Y_W:L.Y_W + 3] = se3.quat_matrix(q0) @ w_body
    ref = z[:7].copy()
    n = int(round(t_end / dt))
    out = [z.copy()]
    for k in range(n):
        st.step(z, ref)
        if (k + 1) % every == 0:
            out.append(z.copy())
    assert not st.cmd.any()
    return np.arange(len(out)) * dt * every, np.array(out)


def invariants(z, gravity=np.zeros(3), mass=30.0):
    """Energy (kinetic minus the work of gravity), angular momentum about the world origin and
    about the centre of mass, body-frame rate."""
    R = se3.quat_matrix(z[L.Y_Q:L.Y_Q + 4])
    p, v = z[L.Y_P:L.Y_P + 3], z[L.Y_V:L.Y_V + 3]
    w_r = R.T @ z[L.Y_W:L.Y_W + 3]
    energy = 0.5 * mass * v @ v + 0.5 * w_r @ INERTIA @ w_r - mass * np.asarray(gravity) @ p
    spin = R @ INERTIA @ w_r
    return energy, spin + mass * np.cross(p, v), spin, w_r


@pytest.mark.parametrize("gravity", [(0.0, 0.0, 0.0), (1.0, -2.0, -MARS)], ids=["zero_g", "g"])
def test_torque_free_body_conserves_energy_and_angular_momentum(gravity):
    """100 s of an asymmetric body spinning near its intermediate axis (RK4, dt = 5 ms): energy
    and angular momentum (world, about the origin without gravity; about the centre of mass
    with it) to 1e-9 relative; the spin flips about the intermediate axis (its body-frame rate
    component changes sign) and the rates follow Euler's equations integrated by scipy."""
    e2 = AXES[:, 1]
    w_body = 2.0 * e2 + 1e-3 * (AXES[:, 0] + AXES[:, 2])
    t, zs = free_body(5e-3, 100.0, w_body, gravity)
    g = np.asarray(gravity)
    e0, l0, s0, _ = invariants(zs[0], g)
    for z in zs[::100]:
        e, lw, spin, _ = invariants(z, g)
        assert abs(e - e0) < 1e-9 * abs(e0)
        if not g.any():
            assert np.linalg.norm(lw - l0) < 1e-9 * np.linalg.norm(l0)
        assert np.linalg.norm(spin - s0) < 1e-9 * np.linalg.norm(s0)
    # the centre of mass moves on its own, exactly a parabola
    v0, p0 = zs[0, L.Y_V:L.Y_V + 3], zs[0, L.Y_P:L.Y_P + 3]
    np.testing.assert_allclose(zs[-1, L.Y_P:L.Y_P + 3], p0 + v0 * t[-1] + 0.5 * g * t[-1] ** 2,
                               rtol=1e-10, atol=1e-9)
    # the flip: the intermediate-axis rate changes sign, and stays near +-2 rad/s in between
    comp = np.array([invariants(z)[3] @ e2 for z in zs])
    flips = np.count_nonzero(np.diff(np.sign(comp)))
    assert flips >= 2
    assert comp.max() > 1.99 and comp.min() < -1.99
    # Euler's equations in the body frame, integrated independently, for the first 30 s
    def euler(_, w):
        return np.linalg.solve(INERTIA, -np.cross(w, INERTIA @ w))

    k = int(np.searchsorted(t, 30.0))
    sol = solve_ivp(euler, (0.0, t[k]), w_body, method="DOP853", rtol=1e-12, atol=1e-12,
                    t_eval=t[:k + 1])
    w_kernel = np.array([invariants(z)[3] for z in zs[:k + 1]])
    np.testing.assert_allclose(w_kernel, sol.y.T, atol=1e-6)


def test_spin_about_the_major_and_minor_axes_is_stable_and_euler_drifts():
    """The contrast that makes the flip a test: spun about its largest or smallest principal
    axis, the same perturbation never flips it; and explicit Euler at the same dt does not
    conserve the energy (the 1e-9 check can fail)."""
    for j in (0, 2):
        w_body = 2.0 * AXES[:, j] + 1e-3 * AXES[:, 1]
        _, zs = free_body(5e-3, 100.0, w_body)
        comp = np.array([invariants(z)[3] @ AXES[:, j] for z in zs])
        assert comp.min() > 1.99
    _, zs = free_body(5e-3, 10.0, 2.0 * AXES[:, 1] + 1e-3 * AXES[:, 0], method=1)
    e0 = invariants(zs[0])[0]
    assert abs(invariants(zs[-1])[0] - e0) > 1e-4 * e0


# --- closed-loop error dynamics -------------------------------------------------------------------
def analytic_error(t, e0, k, c):
    """Solution of e'' + c e' + k e = 0 with e(0) = e0, e'(0) = 0."""
    a = c / 2.0
    disc = a * a - k
    if disc == 0.0:
        return e0 * np.exp(-a * t) * (1.0 + a * t)
    if disc < 0.0:
        wd = math.sqrt(-disc)
        return e0 * np.exp(-a * t) * (np.cos(wd * t) + a / wd * np.sin(wd * t))
    s = math.sqrt(disc)
    r1, r2 = -a + s, -a - s
    return e0 * (r2 * np.exp(r1 * t) - r1 * np.exp(r2 * t)) / (r2 - r1)


def test_analytic_solutions_solve_the_ode():
    t = np.linspace(0, 3, 3001)
    h = t[1] - t[0]
    for k, c in [(4.0, 1.0), (4.0, 4.0), (2.0, 5.0)]:
        e = analytic_error(t, 0.3, k, c)
        assert e[0] == pytest.approx(0.3)
        ed = np.gradient(e, h)
        assert abs(ed[0]) < 1e-2
        assert np.max(np.abs(np.gradient(ed, h) + c * ed + k * e)[5:-5]) < 1e-4


# under-, critically and over-damped axes; equal attitude gains (a fixed axis stays fixed)
KP = np.array([4.0, 4.0, 2.0, 3.0, 3.0, 3.0])
KD = np.array([1.0, 4.0, 5.0, 2.0, 2.0, 2.0])
POSITION_STEP = np.array([0.1, -0.08, 0.06])
TURN_AXIS = np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5])
TURN = 0.5


def closed_loop(dt, t_end, gravity, p0, q0, pd, qd, sample=2e-3):
    """Exact model, limits lifted, body stage towards (pd, qd). Returns the times, position errors
    and attitude error vectors at multiples of ``sample``."""
    rng = np.random.default_rng(21)
    shoulders, axes = random_robot(rng, 4)
    grips = random_stance(rng, shoulders, axes, pd, se3.quat_matrix(qd))
    inertia = random_inertia(rng)
    prm = params(dt=dt, gravity=gravity, inertia=inertia, kp=KP, kd=KD)
    st = Stepper(shoulders, axes, grips, np.ones(4, dtype=np.bool_), prm)
    z = np.zeros(L.N_STATE)
    z[L.Y_P:L.Y_P + 3], z[L.Y_Q:L.Y_Q + 4] = p0, q0
    ref = np.concatenate([pd, qd])
    every = int(round(sample / dt))
    n = int(round(t_end / dt))
    pos, att = [z[:3] - pd], [attitude_error(z[3:7], qd)]
    for k in range(n):
        st.step(z, ref)
        if (k + 1) % every == 0:
            pos.append(z[:3] - pd)
            att.append(attitude_error(z[3:7], qd))
    assert np.abs(st.cmd).max() > 0.0
    return np.arange(len(pos)) * sample, np.array(pos), np.array(att)


def check_zero_order_hold(errors, scale, richardson_tol):
    """``errors[dt]``: simulated minus closed form at common times for dt = 2, 1 and 0.5 ms. The
    efforts are held over a step, so the difference is O(dt): it halves with dt, and the
    Richardson extrapolations 2 e(dt/2) - e(dt) are second order and small. (A model error,
    a missing gravity or gyroscopic term, would leave a difference that does not vanish with
    dt.) Under gravity the O(dt) coefficient is large: the booms hold the weight with efforts
    held over the step while the body, and with it every boom's Jacobian, moves."""
    a, b, c = (errors[dt] for dt in (2e-3, 1e-3, 5e-4))
    assert np.max(np.abs(b)) < 0.1 * scale
    assert np.max(np.abs(b)) / np.max(np.abs(c)) == pytest.approx(2.0, rel=0.1)
    r1, r2 = np.max(np.abs(2 * b - a)), np.max(np.abs(2 * c - b))
    assert r2 < 0.35 * r1
    assert r2 < richardson_tol * scale


def check_first_order(drift, bound):
    """The other half of the pose (attitude during a position step and the reverse) leaves its
    target only through the zero-order hold: by O(dt), halving with dt."""
    assert drift[1e-3] < bound
    assert drift[1e-3] / drift[5e-4] == pytest.approx(2.0, rel=0.1)


GRAVITIES = [(0.0, 0.0, 0.0), (0.0, 0.0, -MARS)]


@pytest.mark.parametrize("gravity", GRAVITIES, ids=["zero_g", "mars"])
def test_position_step_obeys_the_error_dynamics(gravity):
    """With an exact model and no clipping each position error component follows
    e'' + K_D e' + K_P e = 0 (gravity compensated) and the attitude stays at its target (both up
    to the zero-order hold)."""
    rng = np.random.default_rng(22)
    pd, qd = np.array([0.3, 0.2, 0.25]), random_quat(rng)
    errors, attitude_drift = {}, {}
    for dt in (2e-3, 1e-3, 5e-4):
        t, pos, att = closed_loop(dt, 4.0, gravity, pd + POSITION_STEP, qd, pd, qd)
        exact = np.column_stack([analytic_error(t, POSITION_STEP[j], KP[j], KD[j])
                                 for j in range(3)])
        errors[dt] = (pos - exact) / np.abs(POSITION_STEP)
        attitude_drift[dt] = np.max(np.linalg.norm(att, axis=1))
    check_zero_order_hold(errors, 1.0, 1e-5 if not any(gravity) else 5e-5)
    check_first_order(attitude_drift, 1e-3 if not any(gravity) else 0.05)


@pytest.mark.parametrize("gravity", GRAVITIES, ids=["zero_g", "mars"])
def test_attitude_step_about_a_fixed_axis_obeys_the_error_dynamics(gravity):
    """A turn of 0.5 rad about a fixed axis from the target: the attitude error stays along the
    axis and its angle follows theta'' + K_D theta' + K_P theta = 0 (full inertia tensor,
    gyroscopic term compensated); the position stays at its target (both up to the zero-order
    hold)."""
    rng = np.random.default_rng(23)
    pd, qd = np.array([0.3, 0.2, 0.25]), random_quat(rng)
    q0 = REF.quat_product(axis_angle_quat(TURN_AXIS, TURN), qd)
    errors, position_drift = {}, {}
    for dt in (2e-3, 1e-3, 5e-4):
        t, pos, att = closed_loop(dt, 4.0, gravity, pd, q0, pd, qd)
        np.testing.assert_allclose(att[0], TURN * TURN_AXIS, atol=1e-14)
        exact = np.outer(analytic_error(t, TURN, KP[3], KD[3]), TURN_AXIS)
        errors[dt] = att - exact
        position_drift[dt] = np.max(np.linalg.norm(pos, axis=1))
    check_zero_order_hold(errors, TURN, 1e-6 if not any(gravity) else 3e-3)
    check_first_order(position_drift, 1e-6 if not any(gravity) else 1e-3)


def test_model_error_breaks_the_closed_form():
    """Guard: with the plant 20 % heavier than the model (mass and inertia) the position error is
    not the closed form at all."""
    rng = np.random.default_rng(24)
    shoulders, axes = random_robot(rng, 4)
    pd, qd = np.array([0.3, 0.2, 0.25]), random_quat(rng)
    grips = random_stance(rng, shoulders, axes, pd, se3.quat_matrix(qd))
    inertia = random_inertia(rng)
    prm = params(kp=KP, kd=KD, inertia=inertia, inertia_true=1.2 * inertia, mass_true=36.0)
    st = Stepper(shoulders, axes, grips, np.ones(4, dtype=np.bool_), prm)
    z = np.zeros(L.N_STATE)
    z[:3], z[3:7] = pd + POSITION_STEP, qd
    for _ in range(1000):
        st.step(z, np.concatenate([pd, qd]))
    exact = np.array([analytic_error(1.0, POSITION_STEP[j], KP[j], KD[j]) for j in range(3)])
    assert np.max(np.abs(z[:3] - pd - exact)) > 1e-3


# --- gravity compensation -------------------------------------------------------------------------
def holding(stage, mass_true=30.0, steps=2000):
    """The body at rest on its target under 9.81 m/s^2 in a tilted direction (and, in an
    end-effector stage, the free end-effector at rest on its target): the state after 2 s."""
    rng = np.random.default_rng(30)
    n = 5
    shoulders, axes = random_robot(rng, n)
    pd, qd = np.array([0.5, -0.2, 1.0]), random_quat(rng)
    grips = random_stance(rng, shoulders, axes, pd, se3.quat_matrix(qd))
    prm = params(gravity=gravity_vector(rng, 9.81), mass_true=mass_true,
                 inertia=random_inertia(rng), kp=KP, kd=KD, ee_kp=(20.0, 20.0, 40.0),
                 ee_kd=(5.0, 5.0, 10.0))
    attached = np.ones(n, dtype=np.bool_)
    z = np.zeros(L.N_STATE)
    z[:3], z[3:7] = pd, qd
    moving, tip_ref = -1, np.zeros(3)
    if stage == K.END_EFFECTOR:
        moving = 2
        attached[moving] = False
        R = se3.quat_matrix(qd)
        tip_ref = se3.tip_position(pd, R, shoulders[moving], axes[moving], (0.3, 0.2, 1.5))
        z[L.Y_TIP:L.Y_TIP + 3] = tip_ref
    st = Stepper(shoulders, axes, grips, attached, prm, limits=np.full((n, 3), 1e6))
    ref = np.concatenate([pd, qd])
    for _ in range(steps):
        st.step(z, ref, stage, moving, tip_ref)
    assert np.abs(st.applied).max() > 1.0          # the booms do carry the weight
    return z, ref, tip_ref


@pytest.mark.parametrize("stage", [K.BODY, K.END_EFFECTOR], ids=["body", "end_effector"])
def test_gravity_compensation_holds_the_body_and_end_effector_at_their_targets(stage):
    z, ref, tip_ref = holding(stage)
    assert np.linalg.norm(z[:3] - ref[:3]) < 1e-12
    assert np.linalg.norm(attitude_error(z[3:7], ref[3:])) < 1e-12
    assert np.linalg.norm(z[L.Y_V:L.Y_W + 3]) < 1e-12
    if stage == K.END_EFFECTOR:
        assert np.linalg.norm(z[L.Y_TIP:L.Y_TIP + 3] - tip_ref) < 1e-12
        assert np.linalg.norm(z[L.Y_TIPV:L.Y_TIPV + 3]) < 1e-12


def test_uncompensated_weight_sags():
    """Guard: a plant 10 % heavier than the model, so a tenth of the weight is not compensated,
    sags by about 0.1 g / K_P."""
    z, ref, _ = holding(K.BODY, mass_true=33.0)
    assert np.linalg.norm(z[:3] - ref[:3]) > 0.05

