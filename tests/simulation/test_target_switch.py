"""The target switch, checked on every step of a run (``sim.log_interval = dt``).

A target counts as reached when the tracked point is within ``planner.position_tolerance`` of it
and slower than ``planner.speed_tolerance`` (and, for body targets, within
``planner.angle_tolerance`` of its heading and slower than ``planner.angular_speed_tolerance`` in
rotation); the tip speed of a moving boom is ``sqrt(b'^2 + (b theta')^2)``.

The kernel checks the active target at the start of each step, on the state it then logs; so for
each target, every step on which it was checked but not left must fail at least one condition, and
the step on which the target index advances must pass all of them. The conditions are evaluated
here from the logged state, each on its own. Each scenario makes one condition the binding one
(the others loose) and the test asserts that it is: on the step before each switch that condition
alone fails, and when all the others first held, it failed by a wide margin. A switch that drops a
condition, or compares a speed with the tolerance instead of its square, then moves the switch by
many steps onto a state that visibly fails the condition.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import reachbot
from reachbot.simulation import layout as L

SWITCH = Path(__file__).resolve().parents[1] / "data" / "switch.toml"
SLACK = 1e-9       # relative: a value this close to its tolerance is not used to decide anything
MARGIN = 3.0       # the binding condition fails by this factor when the others first hold

LOOSE = {"planner.position_tolerance": 0.03, "planner.speed_tolerance": 1.0,
         "planner.angle_tolerance": 1.0, "planner.angular_speed_tolerance": 1.0}
SCENARIOS = {
    "position": {**LOOSE, "planner.position_tolerance": 0.002},
    "speed": {**LOOSE, "planner.speed_tolerance": 1e-4},
    "heading": {**LOOSE, "planner.angle_tolerance": 2e-4},
    "angular_speed": {**LOOSE, "planner.angular_speed_tolerance": 1e-5},
}
BODY_CONDITIONS = ("position", "speed", "heading", "angular_speed")
EE_CONDITIONS = ("position", "speed")


def corners_of(sc):
    a, b = sc.robot.body_size[0] / 2, sc.robot.body_size[1] / 2
    return np.array([[a, b], [-a, b], [-a, -b], [a, -b]])


def conditions(res, k, rows):
    """Each condition of target ``k`` on logged rows ``rows``: name -> (value, tolerance);
    the condition holds where value <= tolerance."""
    d, sc, plan = res.data, res.scenario, res.run.plan
    pl = sc.planner
    gx, gy, gphi = plan.target[k]
    if plan.kind[k] == 0:
        wrap = lambda a: (a + math.pi) % (2 * math.pi) - math.pi
        return {
            "position": (np.hypot(d["body_x"][rows] - gx, d["body_y"][rows] - gy),
                         pl.position_tolerance),
            "speed": (np.hypot(d["body_vx"][rows], d["body_vy"][rows]), pl.speed_tolerance),
            "heading": (np.abs(wrap(d["body_phi"][rows] - gphi)), pl.angle_tolerance),
            "angular_speed": (np.abs(d["body_omega"][rows]), pl.angular_speed_tolerance),
        }
    i = int(plan.boom[k])
    c = corners_of(sc)[i]
    phi = d["body_phi"][rows]
    a = phi + d[f"theta{i}"][rows]
    b = d[f"b{i}"][rows]
    tx = d["body_x"][rows] + np.cos(phi) * c[0] - np.sin(phi) * c[1] + b * np.cos(a)
    ty = d["body_y"][rows] + np.sin(phi) * c[0] + np.cos(phi) * c[1] + b * np.sin(a)
    return {
        "position": (np.hypot(tx - gx, ty - gy), pl.position_tolerance),
        "speed": (np.hypot(d[f"b_dot{i}"][rows], b * d[f"theta_dot{i}"][rows]),
                  pl.speed_tolerance),
    }


def holds(value, tol):
    return value <= tol * (1 + SLACK)


def fails(value, tol):
    return value > tol * (1 - SLACK)


def spans(res):
    """Per target k: (rows on which it was checked, the switch row, conditions not observable on
    the switch row). Target k is checked from the step after it was entered (target 0 from step
    0) up to the step it was left; the last target's switch is the final row of a finished run."""
    d, plan, sc = res.data, res.run.plan, res.scenario
    target = d["target"].astype(int)
    n_targets = len(plan.kind)
    frozen = sc.sim.end_effector_stage == "frozen"
    out = []
    for k in range(n_targets):
        entered = np.flatnonzero(target == k)
        assert len(entered), f"target {k} never active"
        first = 0 if k == 0 else entered[0] + 1
        if k + 1 < n_targets:
            switch = int(np.flatnonzero(target == k + 1)[0])
        else:
            assert res.run.status == L.STATUS_DONE
            switch = len(target) - 1
        blind = set()
        if plan.kind[k] == 1 and plan.final[k]:
            blind.add("speed")        # the boom grips on the switch step: its rates are the body's
        if frozen and plan.kind[k] == 0 and k + 1 < n_targets and plan.kind[k + 1] == 1:
            blind |= {"speed", "angular_speed"}   # a held body is stopped on entering the move
        out.append((k, np.arange(first, switch), switch, blind))
    return out


@pytest.fixture(scope="module", params=["frozen", "coupled"])
def runs(request):
    out = {}
    for name, ov in SCENARIOS.items():
        res = reachbot.simulate(SWITCH, **{**ov, "sim.log_interval": 0.001,
                                           "sim.end_effector_stage": request.param})
        assert res.ok, (name, res.message)
        dt = res.scenario.sim.dt
        t = res.data["t"]
        # every step is logged once (the final row is the step the run ended on)
        np.testing.assert_allclose(np.diff(t), dt, rtol=1e-6)
        out[name] = res
    return out


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_switch_step_meets_every_condition_and_no_step_before_does(runs, name):
    res = runs[name]
    n_checked = 0
    for k, before, switch, blind in spans(res):
        cond = conditions(res, k, np.append(before, switch))
        for c, (value, tol) in cond.items():
            if c not in blind:
                assert holds(value[-1], tol), (
                    f"target {k} switched at row {switch} with {c} = {value[-1]:.6g} > {tol}")
        if len(before):
            failing = np.zeros(len(before), bool)
            for value, tol in cond.values():
                failing |= fails(value[:-1], tol)
            bad = before[~failing]
            assert len(bad) == 0, f"target {k}: every condition held at row {bad[0]}, no switch"
            n_checked += len(before)
    assert n_checked > 10_000


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_the_scenario_makes_its_condition_the_binding_one(runs, name):
    """On the step before each switch the scenario's condition alone fails, and on the first step
    on which every other condition held it failed by a factor MARGIN: so a switch that ignored it
    would come many steps earlier."""
    res = runs[name]
    plan = res.run.plan
    kinds = (0, 1) if name in EE_CONDITIONS else (0,)
    seen = {0: 0, 1: 0}
    for k, before, switch, blind in spans(res):
        if plan.kind[k] not in kinds or len(before) < 2:
            continue
        cond = conditions(res, k, before)
        others = np.ones(len(before), bool)
        for c, (value, tol) in cond.items():
            if c != name:
                others &= holds(value, tol)
        value, tol = cond[name]
        assert others[-1] and fails(value[-1], tol), f"target {k}: {name} is not what held it"
        r0 = int(np.argmax(others))
        assert value[r0] > MARGIN * tol, (
            f"target {k}: {name} = {value[r0]:.3g} when the others first held, tolerance {tol}")
        # and the switch came well after that
        assert switch - before[r0] > 20
        seen[plan.kind[k]] += 1
    assert seen[0] >= 5
    if 1 in kinds:
        assert seen[1] >= 10


# Wrong rules of the binding condition: name -> (kind of target, scenario, the wrong condition)
WRONG_RULES = {
    "body speed dropped": (0, "speed", lambda d, i, rows, tol: np.ones(len(rows), bool)),
    "body speed against the tolerance, not its square": (
        0, "speed", lambda d, i, rows, tol: d["body_vx"][rows] ** 2 + d["body_vy"][rows] ** 2 <= tol),
    "heading dropped": (0, "heading", lambda d, i, rows, tol: np.ones(len(rows), bool)),
    "angular speed dropped": (0, "angular_speed", lambda d, i, rows, tol: np.ones(len(rows), bool)),
    "position dropped": (0, "position", lambda d, i, rows, tol: np.ones(len(rows), bool)),
    "tip speed dropped": (1, "speed", lambda d, i, rows, tol: np.ones(len(rows), bool)),
    "tip speed against the tolerance, not its square": (
        1, "speed", lambda d, i, rows, tol:
        d[f"b_dot{i}"][rows] ** 2 + (d[f"b{i}"][rows] * d[f"theta_dot{i}"][rows]) ** 2 <= tol),
    "tip speed without the factor b": (
        1, "speed", lambda d, i, rows, tol: np.hypot(d[f"b_dot{i}"][rows], d[f"theta_dot{i}"][rows]) <= tol),
    "tip speed without the swing": (
        1, "speed", lambda d, i, rows, tol: np.abs(d[f"b_dot{i}"][rows]) <= tol),
    "tip position dropped": (1, "position", lambda d, i, rows, tol: np.ones(len(rows), bool)),
}


@pytest.mark.parametrize("rule", list(WRONG_RULES))
def test_a_wrong_rule_would_switch_on_a_step_the_right_one_rejects(runs, rule):
    """The scenarios discriminate: for most targets there is a checked step, before the true
    switch, on which the wrong rule (the binding condition dropped or miscomputed, the others
    kept) would already have switched. So the first test fails under such a bug."""
    kind, name, wrong = WRONG_RULES[rule]
    res = runs[name]
    d, plan = res.data, res.run.plan
    early = total = 0
    for k, before, switch, blind in spans(res):
        if plan.kind[k] != kind or len(before) < 2:
            continue
        cond = conditions(res, k, before)
        rule_holds = wrong(d, int(plan.boom[k]), before, cond[name][1])
        for c, (value, tol) in cond.items():
            if c != name:
                rule_holds &= holds(value, tol)
        total += 1
        early += bool(rule_holds.any())
    assert total >= 5 and early >= 0.8 * total, f"{rule}: {early} of {total} targets"
