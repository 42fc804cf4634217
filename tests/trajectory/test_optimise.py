"""The time-optimal timing of the paths (:mod:`reachbot.trajectory`): the analytic
rest-to-rest optimum of a double integrator, every limit kept when the timed plan is sampled ten
times finer than the optimiser's grid and judged by the package's own dynamics and statics
(:func:`reachbot.trajectory.check.check_plan`), least time (any piece run 3 % faster breaks a
limit), the margin objective, and the refusals."""

from __future__ import annotations

import math

import numpy as np
import pytest

from reachbot.errors import InputError
from reachbot.scenario.loader import load_scenario
from reachbot.trajectory.check import check_plan
from reachbot.trajectory.optimise import (
    MARGIN, Piece, SpeedBounds, TrajectoryError, optimise, time_piece,
)

pytest.importorskip("toppra")


class _Integrator:
    """A planar "robot" whose only limit is ``|a| <= a_max`` on the body's acceleration along
    x (unit mass and inertia): the double integrator of a textbook."""

    dof = 3
    mass = inertia = 1.0
    gravity = np.zeros(2)

    def __init__(self, a_max):
        self.a_max = a_max
        self.model = type("M", (), {"n_booms": 4})()

    def hold_use(self, pose, stance, mask, w):
        return abs(float(w[0])) / self.a_max


@pytest.mark.parametrize("length, v_max, a_max", [(1.0, 0.1, 0.05), (0.2, 0.5, 0.02),
                                                   (2.0, 0.3, 1.0)])
def test_rest_to_rest_time_is_the_double_integrators_optimum(length, v_max, a_max):
    """Bang-coast-bang: ``T = L / v + v / a`` when the speed bound is reached
    (``v^2 / a < L``), else bang-bang ``T = 2 sqrt(L / a)``; ``a`` is the usable acceleration
    ``(1 - margin) a_max``. The grid's timing is feasible (constant acceleration between grid
    points), so it cannot beat the optimum; its switches fall on grid points, which costs at
    most about one grid interval in ``N``."""
    loads = _Integrator(a_max)
    piece = Piece(1, "body", -1, (0, 1, 2, 3), np.zeros(3), np.zeros(3),
                  np.array([length, 0.0, 0.0]))
    time_piece(loads, piece, MARGIN, SpeedBounds(body=v_max, rate=1.0, tip=1.0))
    a = (1.0 - MARGIN) * a_max
    exact = length / v_max + v_max / a if v_max ** 2 / a < length else 2.0 * math.sqrt(length / a)
    n = len(piece.grid) - 1
    assert exact * (1.0 - 1e-6) <= piece.duration <= exact * (1.0 + 1.0 / n)
    t = np.linspace(0.0, piece.duration, 401)
    assert np.max(np.abs(piece.trajectory(t, 2)[:, 0])) <= a * (1 + 1e-6)
    assert np.max(piece.trajectory(t, 1)[:, 0]) <= v_max * (1 + 1e-6)
    assert piece.trajectory([piece.duration])[0, 0] == pytest.approx(length, abs=1e-9)


@pytest.fixture(scope="module")
def hallway_plan():
    return optimise(None)


def _assert_keeps_limits(plan, factor):
    report = check_plan(plan, factor)
    assert report.samples > factor * len(plan.pieces)
    assert report.max_use <= 1.0 - plan.margin + 1e-3, report.worst
    assert report.max_speed_ratio <= 1.0 + 1e-6
    return report


def _assert_least_time(plan, factor=3, faster=1.03):
    """Every piece run ``faster`` times faster breaks a limit (a use above ``1 - margin`` or a
    speed above its bound) at some sample: no piece could be shorter."""
    fast = check_plan(plan, factor, scale=faster)
    for i in range(len(plan.pieces)):
        on = fast.piece == i
        broke = max(np.max(fast.use[on]) - (1.0 - plan.margin), np.max(fast.speed[on]) - 1.0)
        assert broke > 0.0, (i, plan.pieces[i].waypoint)


def test_hallway_plan_keeps_every_limit_between_its_grid_points(hallway_plan):
    _assert_keeps_limits(hallway_plan, 10)


def test_hallway_plan_is_least_time(hallway_plan):
    _assert_least_time(hallway_plan)


def test_hallway_plan_is_a_third_of_the_papers_time(hallway_plan):
    """The paper's lines with the clipped computed-torque law, simulated here, against the
    optimised timing of the same paths (the issue's target: at most a third)."""
    from reachbot.api import simulate

    run = simulate(None, stance=False, rows=True)
    assert run.ok
    assert hallway_plan.duration <= run.metrics["sim_time"] / 3.0


def test_pieces_end_where_their_waypoints_end(hallway_plan):
    sc = hallway_plan.scenario
    last = {}
    for p in hallway_plan.pieces:
        q_end = p.trajectory([p.duration])[0]
        np.testing.assert_allclose(q_end, p.q1, atol=1e-9)
        if p.kind == "body":
            last[p.waypoint] = q_end
    for number, q in last.items():
        np.testing.assert_allclose(q[:2], sc.waypoint[number - 1].body[:2], atol=1e-9)


def test_table_is_the_timed_paths(hallway_plan):
    table = hallway_plan.table()
    t = np.asarray(table.column("t"))
    assert np.all(np.diff(t) >= 0.0)
    assert t[-1] == pytest.approx(hallway_plan.duration)
    assert {"x", "y", "phi", "x_dot", "y_ddot", "waypoint", "kind"} <= set(table.column_names)


def test_lava_tube_plan_keeps_limits_and_is_least_time():
    """3D, under Mars gravity, the weighted distribution, body turns (the polygon rows) and
    moves with lift-off, crossing and approach."""
    plan = optimise("lava-tube")
    assert {p.kind for p in plan.pieces} == {"body", "end_effector"}
    _assert_keeps_limits(plan, 4)
    _assert_least_time(plan, factor=2)


def test_margin_objective_gives_the_largest_margin_within_the_time():
    base = optimise(None)
    allowed = 1.05 * base.duration
    best = optimise(None, objective="margin", duration=allowed)
    assert best.duration <= allowed
    assert best.margin > MARGIN / 2
    more = optimise(None, margin=min(0.95, best.margin + 0.02))
    assert more.duration > allowed


@pytest.mark.parametrize("kwargs, field", [({"margin": 2.0}, "margin"),
                                          ({"margin": float("nan")}, "margin"),
                                          ({"objective": "fastest"}, "objective"),
                                          ({"objective": "margin"}, "duration"),
                                          ({"objective": "mix"}, "time_weight")])
def test_bad_options_name_their_field(kwargs, field):
    with pytest.raises(InputError) as info:
        optimise(None, **kwargs)
    assert info.value.field == field


def test_bad_speed_bound_names_its_field():
    with pytest.raises(InputError) as info:
        SpeedBounds(body=-1.0)
    assert info.value.field == "max_speed"


def test_a_stance_that_cannot_keep_the_margin_at_rest_is_refused():
    with pytest.raises(TrajectoryError, match=r"waypoint 1: the stance uses .* at rest"):
        optimise("lava-tube", margin=0.95)


@pytest.mark.parametrize("dist", ["qp", "pretension"])
def test_3d_qp_and_pretension_plans_keep_their_limits(dist):
    """Every 3D distribution, through the loop's own anchored part (``share_wrench3``):
    ``module`` in zero gravity."""
    plan = optimise(load_scenario("module", **{"controller.distribution": dist}))
    _assert_keeps_limits(plan, 2)


def test_3d_qp_at_a_joint_limit_at_rest_is_said():
    """The lava tube's qp holds the first move's stance with a joint at its limit (use 1.00,
    the weighted distribution 0.69): no margin can be kept, and the message says where."""
    sc = load_scenario("lava-tube", **{"controller.distribution": "qp"})
    with pytest.raises(TrajectoryError, match=r"waypoint 1: the stance uses 1.00 of its limits"):
        optimise(sc)


@pytest.mark.parametrize("name", [None, "lava-tube"])
def test_joint_power_is_the_body_wrench_times_its_twist(name):
    """Virtual work: along a body piece the anchored booms' ``sum tau . q_dot`` (their efforts
    from the controller's distribution, their joint rates from the joints' finite differences
    in time) equals ``w . V``, the wrench they give the body times its twist, at every
    sample."""
    from reachbot.model.rotations import quat_multiply, quat_to_matrix, rotvec_to_quat
    from reachbot.trajectory.check import sample_demand
    from reachbot.trajectory.loads import loads_of

    plan = optimise(name)
    loads = loads_of(plan.scenario, plan.fos)
    three = loads.dof == 6
    piece = next(p for p in plan.pieces if p.kind == "body" and np.any(p.delta[:2]))
    h = 1e-5
    everyone = np.ones(loads.model.n_booms, bool)
    checked = 0
    ts = np.linspace(0.0, piece.duration, 801)[1:-1]
    accelerating = np.linalg.norm(piece.trajectory(ts, 2), axis=1) > 0.0
    ts = np.concatenate([ts[accelerating][::max(1, accelerating.sum() // 6)], ts[::200]])
    for t in ts:
        q, qd, qdd = (piece.trajectory([t], k)[0] for k in (0, 1, 2))
        w, pose, _ = sample_demand(loads, piece, q, qd, qdd)
        loads.hold_use(pose, piece.stance, everyone, w)
        tau = loads.efforts.copy()

        def pose_at(tt):
            qq = piece.trajectory([tt])[0]
            if not three:
                return qq
            qa = quat_multiply(piece.pose[3:], rotvec_to_quat(qq[3:] - piece.q0[3:]))
            return np.concatenate([qq[:3], qa])

        jp = loads.joint_values(pose_at(t + h), piece.stance)
        jm = loads.joint_values(pose_at(t - h), piece.stance)
        rates = (jp - jm) / (2 * h)
        if three:
            twist = np.concatenate([qd[:3], quat_to_matrix(piece.pose[3:]) @ qd[3:]])
        else:
            twist = qd
        wv = float(w @ twist)
        assert float(np.sum(tau * rates)) == pytest.approx(wv, rel=1e-5, abs=1e-9)
        checked += abs(wv) > 1e-6
    assert checked >= 2


def test_the_timed_hallway_spends_less_joint_energy_than_the_papers_run(hallway_plan):
    from reachbot.api import simulate

    run = simulate(None, stance=False, rows=True)
    assert hallway_plan.check(10).energy_J < run.metrics["energy"]["total_J"]


def test_a_grip_strength_model_bounds_the_stance_risk():
    """With the lava tube's anchors given the strength model's default distributions, the start
    stance holds the weight with P(no grip fails) = exp(-risk) between 0.5 and 0.99: a plan
    keeping 0.5 exists and keeps every checked sample's risk within its share, 0.99 is refused at
    the first waypoint's rest pose."""
    sc = load_scenario("lava-tube", **{"world.strength": {}})
    plan = optimise(sc, grip_probability=0.5)
    assert plan.grip_probability == 0.5
    assert check_plan(plan, 2).max_use <= 1.0 - plan.margin + 1e-3
    with pytest.raises(TrajectoryError, match="waypoint 1"):
        optimise(sc, grip_probability=0.99)
    assert optimise(None).grip_probability is None   # no strength model: not asked


def test_energy_objective_spends_less_within_the_time_allowed(hallway_plan):
    """Least energy within 1.5 times the least time: no longer than allowed, every limit kept
    between grid points, and less joint energy than the least-time plan (both measured by the
    independent check's ``sum |tau q_dot|``)."""
    allowed = 1.5 * hallway_plan.duration
    plan = optimise(None, objective="energy", duration=allowed)
    assert plan.duration <= allowed * (1 + 1e-6)
    report = _assert_keeps_limits(plan, 4)
    assert report.energy_J < 0.8 * hallway_plan.check(4).energy_J


def test_energy_objective_refuses_a_time_shorter_than_the_least(hallway_plan):
    with pytest.raises(TrajectoryError, match="least time"):
        optimise(None, objective="energy", duration=0.5 * hallway_plan.duration)


def test_mix_objective_trades_time_for_energy_monotonically():
    """The least ``energy + w time``: a dearer second gives a plan no longer and no less
    energetic (the Pareto front's order), each keeping every limit."""
    cheap = optimise(None, objective="mix", time_weight=0.002)
    dear = optimise(None, objective="mix", time_weight=0.02)
    e_cheap, e_dear = cheap.check(4).energy_J, dear.check(4).energy_J
    assert dear.duration < cheap.duration
    assert e_dear > e_cheap
    for plan in (cheap, dear):
        _assert_keeps_limits(plan, 2)
