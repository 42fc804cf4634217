"""Plans that are safe when run: every leg simulated closed-loop against ``--min-fos``.

Properties tested (issue 20 item 2):

- every leg of a plan returned with ``min_fos = F``, re-run here independently (its own short
  scenario through :func:`reachbot.api.simulate`), reaches its waypoints with a least factor of
  safety >= F;
- a world whose only route needs a leg below F is refused with one message that says so and
  names the setting that gives a route (checked: that setting's plan exists and keeps F);
- the predicted stance factor of safety equals the one computed here from the distribution's
  own forces and the structure model, for a few stances in both dimensions;
- where ``min_fos`` rejects nothing, the route is the one planned without the check.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from reachbot.planning.closed_loop import leg_waypoints
from reachbot.planning.planner import UnsafeRoute, route_legs
from reachbot.planning.result import load_plan_input, plan

HALL_QP = {"controller.distribution": "qp"}


def _leg_run(scenario, stance, pose, end, boom, anchor):
    """The leg run independently of the planner's checker: its own scenario data."""
    from reachbot.api import simulate
    from reachbot.scenario.loader import validate

    data = scenario.model_dump(mode="python", exclude_none=True)
    pose = [float(v) for v in pose]
    if scenario.dimension == 3:
        data["start"]["body"], data["start"]["attitude"] = pose[:3], pose[3:]
    else:
        data["start"]["body"] = pose
    data["start"]["grasp"] = [int(a) for a in stance]
    data["waypoint"] = leg_waypoints(pose, end, boom, anchor)
    data["sim"]["max_time"] = 1200.0
    return simulate(validate(data), stance=False)


@pytest.mark.slow
def test_every_leg_of_a_qp_hallway_plan_keeps_min_fos_when_rerun():
    f = 1.5
    p = plan("hallway", (7.0, 2.0, 0.0), min_fos=f, **HALL_QP)
    legs = route_legs(p.route)
    assert len(legs) == len(p.route.moves) + 1
    for stance, pose, end, boom, anchor in legs:
        r = _leg_run(p.scenario, stance, pose, end, boom, anchor)
        assert r.ok, r.message
        assert r.metrics["totals"]["waypoints_reached"] == r.metrics["totals"]["waypoints"]
        fos = np.asarray(r.data["fos"])
        assert np.nanmin(np.where(np.isfinite(fos), fos, np.nan)) >= f


def test_short_qp_plan_legs_keep_min_fos_when_rerun():
    """The fast path of the test above: two anchors ahead, one or two legs."""
    f = 1.5
    p = plan("hallway", (0.6, 2.0, 0.0), min_fos=f, **HALL_QP)
    assert p.route.extra["checker"].simulated >= 1
    for stance, pose, end, boom, anchor in route_legs(p.route):
        r = _leg_run(p.scenario, stance, pose, end, boom, anchor)
        assert r.ok, r.message
        fos = np.asarray(r.data["fos"])
        assert np.nanmin(np.where(np.isfinite(fos), fos, np.nan)) >= f
    # plan.json's legs: the checked figure is the leg's own run, side by side with the
    # prediction
    for leg, check in zip(p.legs, p.route.extra["checks"]):
        assert leg["checked"]["least_fos"] == check.least_fos
        assert leg["checked"]["reached"] is True
        assert "least_fos" in leg["predicted"]


def test_a_route_that_needs_a_low_fos_leg_is_refused_and_qp_is_named():
    """In the hallway every body move of the paper's pinv distribution compresses a tape boom
    below a factor of safety of 1 (the paper's H^dagger): the planner refuses, names qp, and
    the qp plan it names exists and keeps the factor when run."""
    goal = (0.6, 2.0, 0.0)
    with pytest.raises(UnsafeRoute) as info:
        plan("hallway", goal, min_fos=1.0)
    exc = info.value
    msg = exc.message
    assert "\n" not in msg
    assert msg.startswith('no route keeps factor of safety >= 1 with distribution = "pinv"')
    assert exc.checker.rejected >= 1 and exc.checker.rejected <= exc.checker.simulated
    assert 'set [controller] distribution = "qp"' in msg
    alt = exc.alternative
    assert alt is not None and alt.scenario.controller.distribution == "qp"
    run = alt.simulate()
    assert run.ok
    assert run.metrics["safety"]["least_fos"] >= 1.0


def test_with_nothing_rejected_the_route_is_the_unchecked_one():
    p0 = plan("hallway", (0.6, 2.0, 0.0), min_fos=None, **HALL_QP)
    p1 = plan("hallway", (0.6, 2.0, 0.0), min_fos=1.0, **HALL_QP)
    assert p1.route.extra["checker"].rejected == 0
    assert p1.route.waypoints() == p0.route.waypoints()


def test_predicted_planar_stance_fos_is_the_distributions_own():
    """pinv: the stance FoS recomputed here from H^dagger's contact forces of the step wrench
    along the body path (clipped efforts as the controller clips) and the moving boom's own PD
    command at each target switch of its move, and boom_fos of each boom's tension and lateral
    load."""
    from reachbot.model.structure import boom_fos
    from reachbot.model.kinematics import wrap_angle

    p = plan("hallway", (7.0, 2.0, 0.0), min_fos=None)
    sc = p.scenario
    model = p.route.extra["graph"].model
    args = sc.robot.boom.section().fos_args()
    F, T = sc.robot.prismatic_force_limit, sc.robot.revolute_torque_limit
    gain = np.array([sc.robot.body_mass, sc.robot.body_mass, sc.robot.inertia]) * np.asarray(
        sc.controller.body_kp)
    checked = 0
    for k, (stance, pose, end, boom, anchor) in enumerate(route_legs(p.route)):
        poses = model.path_poses(pose, end)
        if np.allclose(poses[0], poses[-1]):
            poses = poses[:0]        # no body move: the holding booms carry no wrench
        else:
            step = poses[1] - poses[0]
            step[2] = wrap_angle(step[2])
        least = math.inf
        grips = np.asarray(sc.world.anchors, float)[list(stance)]
        for q in poses:
            sh = model.shoulders(q)[0]
            r = grips - q[:2]
            H = np.zeros((3, 8))
            H[0, 0::2] = 1.0
            H[1, 1::2] = 1.0
            H[2, 0::2] = -r[:, 1]
            H[2, 1::2] = r[:, 0]
            for w in (gain * step, -gain * step):
                x = (np.linalg.pinv(H) @ w).reshape(4, 2)
                d = grips - sh
                b = np.hypot(d[:, 0], d[:, 1])
                u = d / b[:, None]
                up = np.stack([-u[:, 1], u[:, 0]], 1)
                # joint efforts of the boom (tau = J^T x), clipped as the controller clips
                f_b = np.clip(-np.sum(u * x, 1), -F, F)
                tau = np.clip(-b * np.sum(up * x, 1), -T, T)
                for i in range(4):
                    least = min(least, boom_fos(b[i], -f_b[i], -tau[i] / b[i], *args)[0])
        if boom is not None:
            # the moving boom itself: the PD law's command at each switch of its straight path
            a0, a1 = grips[boom], np.asarray(sc.world.anchors, float)[anchor]
            n = max(1, int(math.ceil(np.hypot(*(a1 - a0)) / sc.planner.step - 1e-9)))
            tips = a0 + np.linspace(0.0, 1.0, n + 1)[:, None] * (a1 - a0)
            d = tips - model.shoulders(np.asarray(end))[0][boom]
            b = np.hypot(d[:, 0], d[:, 1])
            th = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
            kp = sc.controller.ee_kp
            f_b = np.clip(kp[0] * np.diff(b), -F, F)
            tau = np.clip(kp[1] * np.diff(th), -T, T)
            for j in range(n):
                least = min(least, boom_fos(b[j], -f_b[j], -tau[j] / b[j], *args)[0])
        predicted = p.stances[k]["least_fos"]
        assert predicted is not None
        assert predicted == pytest.approx(least, rel=1e-9)
        checked += 1
    assert checked == len(p.stances)
    fos = [s["least_fos"] for s in p.stances if s["least_fos"] is not None]
    assert len(set(np.round(fos, 6))) > 1


def test_predicted_3d_stance_fos_is_h_dagger_s_own():
    """3D pinv: the start stance of the lava tube holding the body still under gravity, from
    H^dagger of the weight over its booms recomputed here and boom_fos (unclipped efforts:
    ``controller.clip = false``)."""
    from reachbot.model.rotations import quat_to_matrix
    from reachbot.model.structure import boom_fos

    base = load_plan_input("lava-tube", **{"controller.distribution": "pinv",
                                           "controller.clip": False})
    assert np.any(base.world.gravity)
    from reachbot.planning.spatial_model import SpatialStanceModel

    model = SpatialStanceModel(base)
    stance = tuple(base.start.grasp)
    pose = np.concatenate([base.start.body, base.start.attitude])
    got = model.path_fos(stance, pose, pose, moving=None)
    args = base.robot.boom.section().fos_args()
    grips = model.anchors[list(stance)]
    w = np.zeros(6)
    w[:3] = -base.robot.body_mass * np.asarray(base.world.gravity)
    H = np.zeros((6, 3 * len(grips)))
    for i, g in enumerate(grips):
        r = g - pose[:3]
        H[:3, 3 * i:3 * i + 3] = np.eye(3)
        H[3:, 3 * i:3 * i + 3] = [[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]]
    x = (np.linalg.pinv(H) @ w).reshape(len(grips), 3)
    R = quat_to_matrix(pose[3:])
    least = math.inf
    for i in range(len(grips)):
        d = grips[i] - (pose[:3] + R @ model.shoulders[i])
        b = np.linalg.norm(d)
        u = d / b
        ten = float(u @ x[i])
        lat = float(np.linalg.norm(x[i] - ten * u))
        least = min(least, boom_fos(b, ten, lat, *args)[0])
    assert got == pytest.approx(least, rel=1e-9)
    assert math.isfinite(got)


def test_min_fos_option_is_checked(tmp_path):
    from typer.testing import CliRunner

    from reachbot.cli import app

    res = CliRunner().invoke(app, ["plan", "hallway", "--goal", "7,2,0", "--min-fos", "abc",
                                   "-o", str(tmp_path / "p.toml")])
    assert res.exit_code == 2
    assert "--min-fos" in res.output


def test_predicted_3d_fos_is_none_where_not_predicted_and_finite_with_weighted():
    from reachbot.planning.spatial_model import SpatialStanceModel

    for dist, predicted in (("weighted", True), ("qp", False)):
        base = load_plan_input("lava-tube", **{"controller.distribution": dist})
        model = SpatialStanceModel(base)
        pose = np.concatenate([base.start.body, base.start.attitude])
        got = model.path_fos(tuple(base.start.grasp), pose, pose)
        assert (got is not None and 0.0 < got < math.inf) if predicted else got is None


def test_no_safe_route_still_writes_the_checked_partial_route(monkeypatch):
    """When no route keeps --min-fos, the planner gives the checked start of a found route
    that ends nearest the goal, as at the budget: every leg of it simulated and passed.

    Legs that end past x = 2.5 m are made to fail (a factor of safety of 0.5, without
    simulating them), so no route to (7, 2, 0) passes, while the legs before pass their real
    closed-loop runs."""
    from reachbot.planning import closed_loop as cl

    real = cl.LegChecker._simulate
    limit = 2.5

    def simulate(self, stance, pose, end, boom, anchor):
        if float(end[0]) <= limit and float(pose[0]) <= limit:
            return real(self, stance, pose, end, boom, anchor)
        check = cl.LegCheck(0.5, True, "done", None, 1.0, 1, "a leg past x = 2.5 m")
        self.simulated += 1
        self.rejected += 1
        self.worst = self.worst or check
        return check

    monkeypatch.setattr(cl.LegChecker, "_simulate", simulate)
    with pytest.raises(UnsafeRoute) as info:
        plan("hallway", (7.0, 2.0, 0.0), min_fos=1.0, **HALL_QP)
    exc = info.value
    partial = exc.partial
    assert partial is not None and partial.moves
    legs = route_legs(partial)
    assert all(float(end[0]) <= limit for _, _, end, _, _ in legs)
    for c in partial.extra["checks"][:-1]:
        assert c.passes(1.0) and c.where != "a leg past x = 2.5 m"
    result = exc.result
    assert result is not None and result.partial_checked() is True
    assert result.scenario.name.endswith("-partial")
    assert exc.farthest["distance"] == pytest.approx(partial.extra["remaining"])
