"""Newton-Euler at every step, stage switches included: an audit of the logged physics.

The audit recomputes, from the logged geometry and applied efforts alone, the wrench that the
booms exert on the body (a massless boom carries its efforts to its tip: the body feels
``-(f u + (tau / b) u_perp)`` at the tip, whether the tip is gripped or free) and holds the logged
body accelerations to it. It shares no code with the kernel. The coupled end-effector stage (the
default) must satisfy it at every step; the paper's held body (``frozen``) must violate it at the
stage switches and while held, by exactly what its metrics report.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import reachbot
from reachbot.model.kinematics import body_corners

DATA = Path(__file__).parents[1] / "data"
N_BOOMS = 4


def _wrench(d, rows, geometry_rows):
    """Force (N, shape (K, 2)) and moment (N m, (K,)) of the booms on the body: efforts of
    ``rows``, geometry (body pose and tips) of ``geometry_rows``."""
    corners = body_corners(0.30, 0.20)
    x, y, phi = (d[k][geometry_rows] for k in ("body_x", "body_y", "body_phi"))
    c, s = np.cos(phi), np.sin(phi)
    force = np.zeros((len(rows), 2))
    moment = np.zeros(len(rows))
    for i in range(N_BOOMS):
        sx = x + c * corners[i, 0] - s * corners[i, 1]
        sy = y + s * corners[i, 0] + c * corners[i, 1]
        tx, ty = d[f"tip{i}_x"][geometry_rows], d[f"tip{i}_y"][geometry_rows]
        b = np.hypot(tx - sx, ty - sy)
        ux, uy = (tx - sx) / b, (ty - sy) / b
        f, tau = d[f"force{i}"][rows], d[f"torque{i}"][rows]
        fx = -(f * ux - (tau / b) * uy)
        fy = -(f * uy + (tau / b) * ux)
        force[:, 0] += fx
        force[:, 1] += fy
        moment += (tx - x) * fy - (ty - y) * fx
    return force, moment


def _audit(res):
    """Per step: logged acceleration minus the acceleration of the recomputed wrench.

    Returns the linear (m/s^2, shape (K, 2)) and angular (rad/s^2, (K,)) residuals of every pair
    of consecutive rows, with the wrench averaged over the step (its efforts held, the
    geometry at both ends)."""
    d = res.data
    sc = res.scenario
    dt = sc.sim.dt
    assert np.allclose(np.diff(d["t"]), dt)           # a row per step
    mass = sc.robot.body_mass * sc.sim.mass_scale
    inertia = sc.robot.inertia * (sc.sim.inertia_scale or sc.sim.mass_scale)
    k = np.arange(len(d["t"]) - 1)
    f0, m0 = _wrench(d, k, k)
    f1, m1 = _wrench(d, k, k + 1)
    acc = np.stack([np.diff(d["body_vx"]), np.diff(d["body_vy"])], axis=1) / dt
    alpha = np.diff(d["body_omega"]) / dt
    return acc - 0.5 * (f0 + f1) / mass, alpha - 0.5 * (m0 + m1) / inertia, k


@pytest.fixture(scope="module")
def every_step():
    over = {"sim.log_interval": 0.001, "sim.noise_std": 0.02}
    return {stage: reachbot.simulate(DATA / "short.toml", **over, **{"sim.end_effector_stage": stage})
            for stage in ("coupled", "frozen")}


def test_coupled_is_the_default():
    assert reachbot.load_scenario().sim.end_effector_stage == "coupled"


def test_newton_euler_holds_at_every_step_of_the_default(every_step):
    res = every_step["coupled"]
    assert res.ok, res.message
    d = res.data
    stage = d["stage"]
    switches = np.flatnonzero(np.diff(stage) != 0)
    assert len(switches) == 2                         # body -> end effector -> body
    lin, ang, _ = _audit(res)
    # the audit's own error: the trapezoid over one 1 ms step, far below what a violation gives
    # (a held 30 kg body stopped from 2 mm/s: 2 m/s^2; a 0.1 N unbalanced force: 3e-3 m/s^2)
    assert np.max(np.abs(lin)) < 1e-7
    assert np.max(np.abs(ang)) < 1e-6
    # the body is really pushed around in the end-effector stage (a free body, noisy efforts)
    ee = stage[:-1] == 1
    assert np.max(np.hypot(d["body_vx"][:-1][ee], d["body_vy"][:-1][ee])) > 1e-5
    assert res.metrics["held_body"] is None


def test_the_held_body_violates_newton_by_what_its_metrics_report(every_step):
    res = every_step["frozen"]
    assert res.ok, res.message
    d = res.data
    sc = res.scenario
    mass = sc.robot.body_mass
    held = res.metrics["held_body"]
    lin, ang, k = _audit(res)
    stage = d["stage"]
    # While held, the logged body does not accelerate but the efforts do not balance.
    rows = np.flatnonzero(stage == 1)
    force, moment = _wrench(d, rows, rows)
    assert np.all(d["body_vx"][rows] == 0.0) and np.all(d["body_omega"][rows] == 0.0)
    assert np.max(np.hypot(*force.T)) > 0.01        # 20 mN of noise on every effort
    # ... and the metrics report the largest ignored resultant (every step is logged).
    assert held["largest_unbalanced_force"] == pytest.approx(np.max(np.hypot(*force.T)), rel=1e-9)
    assert held["largest_unbalanced_moment"] == pytest.approx(np.max(np.abs(moment)), rel=1e-9)
    j = int(np.argmax(np.hypot(*force.T)))
    assert held["largest_unbalanced_force_time"] == pytest.approx(d["t"][rows[j]])
    # At the switch to the end-effector stage the body is stopped in one step: the momentum it
    # had (its last logged velocity advanced by one step of its recomputed acceleration) is gone.
    sw = int(np.flatnonzero((stage[:-1] == 0) & (stage[1:] == 1))[0])
    f0, _ = _wrench(d, [sw], [sw])
    v_before = np.array([d["body_vx"][sw], d["body_vy"][sw]]) + sc.sim.dt * f0[0] / mass
    assert np.hypot(*v_before) > 1e-4
    assert held["stops"] == 1
    assert held["momentum_removed"] == pytest.approx(mass * np.hypot(*v_before), rel=1e-3)
    assert held["largest_momentum_removed_time"] == pytest.approx(d["t"][sw + 1])
    # the audit sees the stop as an impulse: a deceleration of v / dt on that step
    assert np.max(np.hypot(*lin[k == sw].T)) > 0.5 * np.hypot(*v_before) / sc.sim.dt


def test_qp_keeps_its_factor_of_safety_in_end_effector_stages():
    """``qp`` holds the moving boom to the same strength rows as the anchored ones (its bending
    at the pivot used to take the hallway's least factor of safety to 0.81 while a boom moved)."""
    res = reachbot.simulate(**{"controller.distribution": "qp", "controller.fos": 2.0})
    assert res.ok, res.message
    sf = res.metrics["safety"]
    assert sf["least_fos_end_effector"] >= 2.0 * (1 - 1e-9)
    assert sf["least_fos"] >= 2.0 * (1 - 1e-9)
    assert sf["distribution"]["free_boom_limited_steps"] > 0
    # the same traversal with pinv bends the moving boom far past it
    pinv = reachbot.simulate()
    assert pinv.metrics["safety"]["least_fos_end_effector"] < 1.0
    assert pinv.metrics["safety"]["distribution"]["free_boom_limited_steps"] == 0


# --- the pull task (reachbot.control.pull): the pulling boom's force enters the balance ---------
@pytest.fixture(scope="module")
def pull_run():
    """The hallway robot's pull (tests/data/pull.toml), every step logged."""
    return reachbot.simulate(DATA / "pull.toml", **{"sim.log_interval": 0.001})


def test_newton_euler_holds_through_a_pull(pull_run):
    """The body held while boom 0 pulls its anchor obeys Newton-Euler with every boom's logged
    efforts, the pulling boom's included, and without them it would not: the pull is a real
    load that the other booms balance, not a force the audit could leave out."""
    res = pull_run
    assert res.ok, res.message
    d = res.data
    pull = d["stage"][:-1] == 2
    assert pull.sum() >= 5000                       # 6 s at 1 ms
    lin, ang, k = _audit(res)
    assert np.max(np.abs(lin[pull])) < 1e-7 and np.max(np.abs(ang[pull])) < 1e-6
    assert np.max(np.abs(lin)) < 1e-7 and np.max(np.abs(ang)) < 1e-6   # the switches too
    # without boom 0's efforts the resultant on the body is the pull's reaction, F / m
    dropped = dict(d)
    dropped["force0"] = np.zeros_like(d["force0"])
    dropped["torque0"] = np.zeros_like(d["torque0"])
    lin0, _, _ = _audit(type("R", (), {"data": dropped, "scenario": res.scenario}))
    late = pull & (d["t"][:-1] > d["t"][:-1][pull][0] + 2.0)
    mass = res.scenario.robot.body_mass
    assert np.median(np.hypot(*lin0[late].T)) == pytest.approx(4.0 / mass, rel=0.02)
    # ... and the other three booms' resultant is then the opposite of boom 0's force on the body
    rows = np.flatnonzero(late)
    total, _ = _wrench(d, rows, rows)
    others, _ = _wrench(dropped, rows, rows)
    # the body is held: what is left is the pose law's (the body settling, 28 mN measured)
    assert np.max(np.hypot(*total.T)) < 0.02 * 4.0
    assert np.median(np.hypot(*(total - others).T)) == pytest.approx(4.0, rel=0.01)
