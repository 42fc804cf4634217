"""Newton-Euler at every step of a 3D run, stage switches included: an audit of the logged
physics, independent of the kernel.

From the logged geometry (body pose, each boom's tip or grip point) and the logged applied
efforts alone, the audit rebuilds the force each massless boom carries to its tip, ``F = (tau_a /
(b cos beta)) e_alpha + (tau_b / b) e_beta + f u`` (the joint efforts are ``J^T F`` with the
columns of ``J`` the tip's velocity per joint rate, ``b cos beta e_alpha``, ``b e_beta`` and
``u``), lets the body feel ``-F`` at the tip, and holds the logged body accelerations to the
resultant: ``m v' = sum(-F) + m g`` and ``d(I_w omega)/dt = sum(r x -F)`` in the world frame.
Only the shoulder frame's convention is taken from the package
(:func:`reachbot.model.spatial.shoulder_frame`, which defines the scenario's joints).
"""

from __future__ import annotations

import numpy as np
import pytest

import reachbot
from reachbot.model.spatial import shoulder_frame
from reachbot.scenario.loader import load_data, validate


def _quat_matrix(q):
    """Rotation matrices (K, 3, 3) of unit quaternions (K, 4) ``(w, x, y, z)``, written out."""
    w, x, y, z = q.T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1)],
        axis=1)


def _wrench(d, sc, eff, geo):
    """Force (K, 3) and moment about the centre of mass (K, 3) of the booms on the body, with
    the efforts of rows ``eff`` and the geometry of rows ``geo``."""
    p = np.stack([d[f"body_{a}"][geo] for a in "xyz"], axis=1)
    R = _quat_matrix(np.stack([d[f"body_q{a}"][geo] for a in "wxyz"], axis=1))
    force = np.zeros((len(eff), 3))
    moment = np.zeros((len(eff), 3))
    for i, boom in enumerate(sc.robot.booms):
        A = shoulder_frame(boom.direction, boom.up if boom.up is not None else (0.0, 0.0, 1.0))
        shoulder = p + R @ np.asarray(boom.shoulder, float)
        polar = R @ A[:, 2]
        tip = np.stack([d[f"tip{i}_{a}"][geo] for a in "xyz"], axis=1)
        s = tip - shoulder
        b = np.linalg.norm(s, axis=1)
        u = s / b[:, None]
        e_a = np.cross(polar, u)
        cb = np.linalg.norm(e_a, axis=1)
        e_a /= cb[:, None]
        e_b = np.cross(u, e_a)
        ta, tb, f = (d[k][eff] for k in (f"torque_az{i}", f"torque_el{i}", f"force{i}"))
        F = (ta / (b * cb))[:, None] * e_a + (tb / b)[:, None] * e_b + f[:, None] * u
        force -= F
        moment -= np.cross(tip - p, F)
    return force, moment, R


def _audit(res):
    """Per pair of consecutive rows: the logged linear (m/s^2) and angular (rad/s^2) body
    accelerations minus those of the recomputed wrench, averaged over the step."""
    d, sc = res.data, res.scenario
    dt = sc.sim.dt
    assert np.allclose(np.diff(d["t"]), dt)             # a row per step
    mass = sc.robot.body_mass * sc.sim.mass_scale
    inertia = np.asarray(sc.robot.inertia) * (sc.sim.inertia_scale or sc.sim.mass_scale)
    g = np.asarray(sc.world.gravity, float)
    k = np.arange(len(d["t"]) - 1)
    f0, m0, R0 = _wrench(d, sc, k, k)
    f1, m1, R1 = _wrench(d, sc, k, k + 1)
    v = np.stack([d[f"body_v{a}"] for a in "xyz"], axis=1)
    w = np.stack([d[f"body_w{a}"] for a in "xyz"], axis=1)
    lin = np.diff(v, axis=0) / dt - (0.5 * (f0 + f1) / mass + g)
    # world-frame angular momentum h = R I R^T omega; h' = moment
    h = np.einsum("kij,jl,kml,km->ki", np.concatenate([R0, R1[-1:]]), inertia,
                  np.concatenate([R0, R1[-1:]]), w)
    ang = (np.diff(h, axis=0) / dt - 0.5 * (m0 + m1))
    scale = np.linalg.eigvalsh(inertia).min()
    return lin, ang / scale, k


def _lava(distribution, **sim):
    data = load_data("lava-tube")
    data["waypoint"] = data["waypoint"][:3]
    data["controller"]["distribution"] = distribution
    data["sim"] = {"log_interval": 0.001, "max_time": 135.0, **sim}
    return validate(data)


@pytest.fixture(scope="module", params=["pretension", "weighted"])
def every_step(request):
    return reachbot.simulate(_lava(request.param, noise_std=0.02))


def test_newton_euler_holds_at_every_step(every_step):
    """Both stages and their switches (end-effector moves, then the body's) obey Newton-Euler
    with the logged efforts, to the audit's own discretisation error."""
    d = every_step.data
    stages = set(np.unique(d["stage"]).tolist())
    assert stages == {0, 1}                               # both stages are audited
    assert np.count_nonzero(np.diff(d["waypoint"])) >= 2      # two waypoint switches
    lin, ang, _ = _audit(every_step)
    # the trapezoid over one 1 ms step; a 0.01 N unbalanced force on the 12 kg body gives
    # 8e-4 m/s^2, a 1 mN m moment on its least inertia 1e-2 rad/s^2
    assert np.max(np.abs(lin)) < 1e-5
    assert np.max(np.abs(ang)) < 1e-3


def test_the_audit_sees_a_missing_boom(every_step):
    """The audit can fail: dropping one anchored boom's efforts from the log breaks it."""
    d = dict(every_step.data)
    d["force1"] = np.zeros_like(d["force1"])
    broken = type("R", (), {"data": d, "scenario": every_step.scenario})
    lin, _, _ = _audit(broken)
    assert np.max(np.abs(lin)) > 1e-2


# --- the pull task (reachbot.control.pull) on the lava tube ---------------------------------------
@pytest.fixture(scope="module")
def pull_run():
    """The lava-tube robot's pull (tests/data/pull3d.toml), every step logged."""
    from pathlib import Path

    return reachbot.simulate(Path(__file__).parents[1] / "data" / "pull3d.toml",
                             **{"sim.log_interval": 0.001})


def test_newton_euler_holds_through_a_pull(pull_run):
    """Gravity, the three holding booms and the pulling one balance the logged accelerations at
    every step of the pull; leaving the pulling boom out breaks the balance by its 30 N."""
    res = pull_run
    assert res.ok, res.message
    d = res.data
    pull = d["stage"][:-1] == 2
    assert pull.sum() >= 5000
    lin, ang, _ = _audit(res)
    assert np.max(np.abs(lin)) < 1e-5 and np.max(np.abs(ang)) < 1e-3
    dropped = dict(d)
    for k in ("torque_az0", "torque_el0", "force0"):
        dropped[k] = np.zeros_like(d[k])
    lin0, _, _ = _audit(type("R", (), {"data": dropped, "scenario": res.scenario}))
    late = pull & (d["t"][:-1] > d["t"][:-1][pull][0] + 2.0)
    mass = res.scenario.robot.body_mass
    assert np.median(np.linalg.norm(lin0[late], axis=1)) == pytest.approx(30.0 / mass, rel=0.02)
