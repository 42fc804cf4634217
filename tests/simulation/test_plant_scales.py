"""The plant's true mass and inertia (``sim.mass_scale``, ``sim.inertia_scale``), from the log.

Newton-Euler checked on the logged trajectory: with every step logged, the finite difference of
the logged body velocity over one step is the mean acceleration over that step, and it must be
the wrench of the applied efforts divided by the TRUE mass and inertia. The wrench is rebuilt
here from the logged joint efforts and geometry with the README's conventions only (not the
package's functions): an anchored boom's contact force is ``x_i = J_i^{-T} tau_i`` with
``J_i = -[u_i, b_i u_i_perp]`` and acts on the body at its tip; a free (massless) boom in the
coupled end-effector stage pushes its end-effector with ``F = f u + (tau / b) u_perp`` and the body
with ``-F`` at the tip, which is the same ``J_i^{-T} tau_i``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import reachbot

SHORT = Path(__file__).resolve().parents[1] / "data" / "short.toml"
INERTIA = 0.45     # kg m^2, set explicitly (not the rectangle default) so that it is known here


def body_wrench(d, rows, corners, efforts=None):
    """Force and moment (about the centre of mass) on the body from the logged efforts of rows
    ``efforts`` (default ``rows``) in the geometry of rows ``rows``."""
    efforts = rows if efforts is None else efforts
    phi = d["body_phi"][rows]
    p = np.column_stack([d["body_x"][rows], d["body_y"][rows]])
    force = np.zeros((len(rows), 2))
    moment = np.zeros(len(rows))
    for i in range(4):
        a = phi + d[f"theta{i}"][rows]
        u = np.column_stack([np.cos(a), np.sin(a)])
        up = np.column_stack([-u[:, 1], u[:, 0]])
        b = d[f"b{i}"][rows]
        tau = np.column_stack([d[f"force{i}"][efforts], d[f"torque{i}"][efforts]])
        jac = np.stack([-u, -b[:, None] * up], axis=2)          # columns d(-tip)/db, d(-tip)/dtheta
        x = np.linalg.solve(np.transpose(jac, (0, 2, 1)), tau[:, :, None])[:, :, 0]
        tip = np.column_stack([d[f"tip{i}_x"][rows], d[f"tip{i}_y"][rows]])
        # the logged tip of an anchored boom is its grip; check it against its joints
        c, s = np.cos(phi), np.sin(phi)
        shoulder = p + np.column_stack([c * corners[i, 0] - s * corners[i, 1],
                                        s * corners[i, 0] + c * corners[i, 1]])
        np.testing.assert_allclose(shoulder + b[:, None] * u, tip, atol=1e-9)
        # anchored: the wall's force x reaches the body at the tip; free: the body feels -F = x
        # at the tip as well (F = -x pushes the end-effector), so one formula serves both
        r = tip - p
        force += x
        moment += r[:, 0] * x[:, 1] - r[:, 1] * x[:, 0]
    return force, moment


def body_corners(length, width):
    a, b = length / 2, width / 2
    return np.array([[a, b], [-a, b], [-a, -b], [a, -b]])


def finite_difference_rows(d, stages, dt):
    """Rows k whose next row is the next step, in one of ``stages``, neither the last row."""
    t = d["t"]
    k = np.arange(len(t) - 1)
    ok = np.isclose(t[k + 1] - t[k], dt, rtol=1e-6) & np.isin(d["stage"][k], stages)
    ok &= d["stage"][k + 1] == d["stage"][k]           # entering an end-effector move may stop the body
    ok &= d["released"][k] == -1
    return k[ok]


def run(mass_scale, inertia_scale, stage_mode):
    ov = {"sim.mass_scale": mass_scale, "sim.log_interval": 0.001, "robot.body_inertia": INERTIA,
          "sim.end_effector_stage": stage_mode}
    if inertia_scale is not None:
        ov["sim.inertia_scale"] = inertia_scale
    return reachbot.simulate(SHORT, **ov)


def fitted(y, x):
    """Least-squares slope of y = k x through the origin, and the relative rms residual."""
    k = float(x @ y / (x @ x))
    return k, float(np.linalg.norm(y - k * x) / np.linalg.norm(y))


CASES = [(1.0, 3.0), (1.0, 0.4), (2.0, None), (0.7, 1.5)]


@pytest.mark.parametrize("stage_mode", ["frozen", "coupled"])
@pytest.mark.parametrize("mass_scale, inertia_scale", CASES)
def test_body_accelerates_with_the_true_mass_and_inertia(mass_scale, inertia_scale, stage_mode):
    res = run(mass_scale, inertia_scale, stage_mode)
    sc, d = res.scenario, res.data
    dt = sc.sim.dt
    stages = [0, 1] if stage_mode == "coupled" else [0]
    k = finite_difference_rows(d, stages, dt)
    assert len(k) > 10_000
    acc = np.column_stack([(d[c][k + 1] - d[c][k]) / dt for c in ("body_vx", "body_vy")])
    alpha = (d["body_omega"][k + 1] - d["body_omega"][k]) / dt
    # the efforts are held over the step while the geometry moves: the mean wrench over the step
    # is, to O(dt^2), the mean of the wrench at its two ends (the moving boom of a coupled stage
    # swings its tip, and so its moment arm, noticeably within one step)
    corners = body_corners(*sc.robot.body_size)
    f0, m0 = body_wrench(d, k, corners)
    f1, m1 = body_wrench(d, k + 1, corners, efforts=k)
    force, moment = (f0 + f1) / 2, (m0 + m1) / 2
    m_true = sc.robot.body_mass * mass_scale
    i_true = INERTIA * (inertia_scale if inertia_scale is not None else mass_scale)
    assert sc.robot.inertia == INERTIA
    # the wrench is really there (a test on a body at rest would prove nothing)
    assert np.abs(moment).max() > 0.05 and np.linalg.norm(force, axis=1).max() > 0.5
    # per stage (the free body of a coupled end-effector move feels only small residual
    # wrenches; it must still follow them with the true mass and inertia)
    for stage in stages:
        sel = d["stage"][k] == stage
        assert sel.sum() > 1000
        a_s, al_s, f_s, m_s = acc[sel], alpha[sel], force[sel], moment[sel]
        assert np.abs(m_s).max() > 1e-5 and np.linalg.norm(f_s, axis=1).max() > 1e-4
        # pointwise: a = f / m, alpha = tau / I, to the finite difference's error over one step
        np.testing.assert_allclose(a_s, f_s / m_true, rtol=0, atol=2e-3 * np.abs(a_s).max())
        np.testing.assert_allclose(al_s, m_s / i_true, rtol=0, atol=2e-3 * np.abs(al_s).max())
        # and the fitted mass and inertia, to a fraction of a per cent
        m_fit, res_m = fitted(f_s.ravel(), a_s.ravel())
        i_fit, res_i = fitted(m_s, al_s)
        assert m_fit == pytest.approx(m_true, rel=2e-3) and res_m < 1e-2, (stage, m_fit, res_m)
        assert i_fit == pytest.approx(i_true, rel=2e-3) and res_i < 1e-2, (stage, i_fit, res_i)
