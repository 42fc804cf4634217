"""The coupled end-effector stage: body and free end-effector integrated together."""

from __future__ import annotations

import math

import numpy as np
import pytest

import reachbot
from reachbot.model.kinematics import body_corners, boom_joints, tip_position
from reachbot.simulation.kernel import integrate_coupled, integrate_tip, tip_joint_state

CORNERS = body_corners(0.30, 0.20)
M, I, ME = 30.0, 30.0 * (0.3**2 + 0.2**2) / 12, 1.0


def random_state(rng, moving=3):
    body = np.array([*rng.uniform(-1, 1, 2), rng.uniform(-np.pi, np.pi), *rng.normal(0, 0.05, 3)])
    b, th = rng.uniform(1.0, 4.0), rng.uniform(-np.pi, np.pi)
    ex, ey = tip_position(body[0], body[1], body[2], CORNERS[moving, 0], CORNERS[moving, 1], b, th)
    ev = rng.normal(0, 0.1, 2)
    return np.concatenate([body, [ex, ey], ev])


def momenta(z):
    p = M * z[3:5] + ME * z[8:10]
    cross = lambda r, v: r[0] * v[1] - r[1] * v[0]
    l = I * z[5] + M * cross(z[0:2], z[3:5]) + ME * cross(z[6:8], z[8:10])
    return p, l


@pytest.mark.parametrize("seed", range(5))
def test_internal_boom_forces_conserve_momentum(seed):
    # No anchored booms: the moving boom's efforts are internal to body + end-effector, so linear
    # and angular momentum (about the world origin) must not change.
    rng = np.random.default_rng(seed)
    z = random_state(rng)
    mask = np.zeros(4, np.bool_)
    grips = np.zeros((4, 2))
    tau = np.zeros((4, 2))
    tau[3] = rng.uniform(-5, 5), rng.uniform(-2.5, 2.5)
    p0, l0 = momenta(z)
    scratch = [np.zeros(10) for _ in range(5)]
    for _ in range(2000):
        integrate_coupled(z, CORNERS, grips, mask, tau, 3, M, I, ME, 1e-3, 0, *scratch)
    p1, l1 = momenta(z)
    assert np.linalg.norm(p1 - p0) < 1e-9 * (1 + np.linalg.norm(p0)) + 1e-12
    assert abs(l1 - l0) < 1e-9 * (1 + abs(l0))
    # and the efforts did something
    assert np.linalg.norm(z[3:5] - random_state(np.random.default_rng(seed))[3:5]) > 1e-3


def test_heavy_body_reduces_to_the_polar_dynamics():
    rng = np.random.default_rng(7)
    z = random_state(rng)
    z[3:6] = 0.0
    z[8:10] = 0.0
    tip = np.zeros(4)
    tip_joint_state(z[:6], CORNERS, 3, z[6], z[7], z[8], z[9], tip)
    mask = np.zeros(4, np.bool_)
    tau = np.zeros((4, 2))
    tau[3] = 2.0, 0.7
    scratch = [np.zeros(10) for _ in range(5)]
    polar = tip.copy()
    for _ in range(3000):
        integrate_coupled(z, CORNERS, np.zeros((4, 2)), mask, tau, 3, 1e12, 1e12, ME, 1e-3, 0, *scratch)
        integrate_tip(polar, tau[3, 0], tau[3, 1], ME, 1e-3, 0, *scratch)
    tip_joint_state(z[:6], CORNERS, 3, z[6], z[7], z[8], z[9], tip)
    assert tip[0] == pytest.approx(polar[0], abs=1e-8)
    assert math.remainder(tip[1] - polar[1], 2 * math.pi) == pytest.approx(0.0, abs=1e-8)
    assert tip[2:] == pytest.approx(polar[2:], abs=1e-8)


def test_tip_joint_rates_match_finite_differences():
    rng = np.random.default_rng(3)
    for _ in range(20):
        z = random_state(rng)
        tip = np.zeros(4)
        tip_joint_state(z[:6], CORNERS, 3, z[6], z[7], z[8], z[9], tip)
        h = 1e-6
        zh = z.copy()
        zh[0:3] += h * z[3:6]
        zh[6:8] += h * z[8:10]
        b1, th1 = boom_joints(zh[0], zh[1], zh[2], CORNERS[3, 0], CORNERS[3, 1], zh[6], zh[7])
        assert (b1 - tip[0]) / h == pytest.approx(tip[2], abs=1e-5)
        assert math.remainder(th1 - tip[1], 2 * math.pi) / h == pytest.approx(tip[3], abs=1e-5)


def test_coupled_traversal_moves_the_body_a_little():
    frozen = reachbot.simulate(**{"sim.end_effector_stage": "frozen"})
    coupled = reachbot.simulate()       # coupled is the default
    assert coupled.ok
    ee = coupled.data["stage"] == 1
    speed = np.hypot(coupled.data["body_vx"][ee], coupled.data["body_vy"][ee])
    assert speed.max() > 1e-4                       # the body is free ...
    dev = np.hypot(coupled.data["body_x"][ee] - coupled.data["ref_x"][ee],
                   coupled.data["body_y"][ee] - coupled.data["ref_y"][ee])
    assert dev.max() < 0.01                         # ... and held near its target
    fee = frozen.data["stage"] == 1
    assert np.all(frozen.data["body_vx"][fee] == 0.0)
