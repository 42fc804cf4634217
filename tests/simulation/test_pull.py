"""The pull task (issue 21 item 3, :mod:`reachbot.control.pull`): a boom pulls the anchor it holds
away from the wall along the anchor's normal while the body holds its pose, in both dimensions.

The force achieved and the tensions are rebuilt here from the logged efforts and geometry (a
massless boom carries its efforts to its tip), independently of the package's metrics, and
held to what was asked: within 5 % after the ramp, every holding boom in tension throughout
(the paper's claim, Section 3A, Figure ``manipulation``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import reachbot
from reachbot.errors import ScenarioError
from reachbot.scenario.loader import load_data, validate

DATA = Path(__file__).parents[1] / "data"


def _planar_pull_force(d, boom, normal):
    """Boom ``boom``'s force on its anchor along ``normal`` (N per row), from the logged
    geometry (shoulder corner, grip point) and applied efforts."""
    corner = np.array([0.15, 0.10]) * np.sign([[1, 1], [-1, 1], [-1, -1], [1, -1]])[boom]
    c, s = np.cos(d["body_phi"]), np.sin(d["body_phi"])
    sx = d["body_x"] + c * corner[0] - s * corner[1]
    sy = d["body_y"] + s * corner[0] + c * corner[1]
    ux, uy = d[f"tip{boom}_x"] - sx, d[f"tip{boom}_y"] - sy
    b = np.hypot(ux, uy)
    ux, uy = ux / b, uy / b
    f, lat = d[f"force{boom}"], d[f"torque{boom}"] / b
    return (f * ux - lat * uy) * normal[0] + (f * uy + lat * ux) * normal[1]


@pytest.fixture(scope="module")
def planar():
    return reachbot.simulate(DATA / "pull.toml")


def test_planar_pull_reaches_its_force_with_every_boom_in_tension(planar):
    res = planar
    assert res.ok, res.message
    d = res.data
    pull = d["stage"] == 2
    t0 = d["t"][pull][0]
    after = pull & (d["t"] >= t0 + 0.2 * 6.0)
    # anchor 6 is on the upper wall (y = 4 m): its normal into the hallway is -y
    F = _planar_pull_force(d, 0, (0.0, -1.0))
    assert np.all(np.abs(F[after] - 4.0) <= 0.05 * 4.0)
    # the ramp: from (almost) nothing, rising, never past the force asked
    ramp = pull & ~after
    assert F[ramp][0] < 0.05 * 4.0 and np.all(np.diff(F[ramp]) > -1e-6) and F[ramp].max() <= 4.0 + 1e-6
    # every holding boom in tension throughout the pull, the pulling one once it pulls
    for i in (1, 2, 3):
        assert d[f"tension{i}"][pull].min() > 0.0, i
    assert d["tension0"][after].min() > 0.0
    # within the actuators' limits (5 N, 2.5 N m)
    for i in range(4):
        assert np.abs(d[f"force{i}"][pull]).max() <= 5.0 + 1e-9
        assert np.abs(d[f"torque{i}"][pull]).max() <= 2.5 + 1e-9
    # the body held its pose (4 mm of the 1 cm position tolerance)
    assert np.hypot(d["body_x"][pull] - d["ref_x"][pull], d["body_y"][pull] - d["ref_y"][pull]).max() < 4e-3


def test_pull_ends_on_time_and_the_plan_goes_on(planar):
    w = planar.metrics["waypoints"]
    assert [x["kind"] for x in w] == ["body", "pull", "body"]
    assert all(x["reached"] for x in w)
    # the pull's one target is reached 6 s (6,000 steps) after the body's last one
    plan, reached = planar.plan, planar.run.reached_step
    k = plan.waypoints[1].first_target
    assert plan.kind[k] == 2 and plan.waypoints[1].n_targets == 1
    assert reached[k] - reached[k - 1] == round(6.0 / planar.scenario.sim.dt)


def test_pull_metrics_are_the_logged_force(planar):
    """``metrics.json`` ``pulls``: what the log says (rebuilt here), and the paper's claim."""
    (p,) = planar.metrics["pulls"]
    d = planar.data
    pull = d["stage"] == 2
    after = pull & (d["t"] >= d["t"][pull][0] + 1.2 - 1e-9)
    F = _planar_pull_force(d, 0, (0.0, -1.0))
    assert p["boom"] == 0 and p["anchor"] == 6 and p["force_asked"] == 4.0
    assert p["force_achieved_mean"] == pytest.approx(F[after].mean(), rel=1e-9)
    assert p["force_achieved_least"] == pytest.approx(F[after].min(), rel=1e-9)
    assert p["all_in_tension"] is True
    assert p["least_tension"][1] == pytest.approx(d["tension1"][pull].min())
    assert 0.0 < p["peak_effort_use"] <= 1.0
    assert reachbot.simulate(DATA / "short.toml").metrics["pulls"] == []


def test_pinv_pushes_a_boom_in_the_planar_pull():
    """The least-norm ``H^dagger`` meets the wrench but not the claim: it asks a holding boom to
    push (measured: boom 1, -1.56 N), which a tape-spring boom cannot; ``pretension`` (the
    scenario's) keeps every boom pulling."""
    res = reachbot.simulate(DATA / "pull.toml", **{"controller.distribution": "pinv"})
    (p,) = res.metrics["pulls"]
    assert p["force_achieved_least"] == pytest.approx(4.0, rel=0.05)
    assert p["all_in_tension"] is False
    assert min(p["least_tension"]) < 0.0


def test_spatial_pull_reaches_its_force_with_every_boom_in_tension():
    res = reachbot.simulate(DATA / "pull3d.toml")
    assert res.ok, res.message
    (p,) = res.metrics["pulls"]
    assert p["force_achieved_least"] >= 0.95 * 30.0 and p["force_achieved_mean"] <= 1.05 * 30.0
    d = res.data
    pull = d["stage"] == 2
    for i in (1, 2, 3):
        assert d[f"tension{i}"][pull].min() > 0.0, i
    for i, boom in enumerate(res.scenario.robot.booms):
        for j, name in enumerate(("torque_az", "torque_el", "force")):
            assert np.abs(d[f"{name}{i}"][pull]).max() <= boom.effort[j] + 1e-9


def _pull_data(boom=0, force=4.0, duration=6.0):
    data = load_data(str(DATA / "pull.toml"))
    data["waypoint"][1]["pull"] = {"boom": boom, "force": force, "duration": duration}
    return data


@pytest.mark.parametrize("field, value", [("force", 0.0), ("force", -1.0), ("duration", 0.0),
                                          ("force", 1e12)])
def test_pull_bounds(field, value):
    kw = {"boom": 0, "force": 4.0, "duration": 6.0, field: value}
    with pytest.raises(ScenarioError) as e:
        validate(_pull_data(**kw))
    assert f"pull.{field}" in str(e.value.field)


def test_pull_names_an_anchored_boom():
    with pytest.raises(ScenarioError) as e:
        validate(_pull_data(boom=5))
    assert e.value.field == "waypoint[2].pull.boom"


def test_a_waypoint_is_one_kind():
    data = _pull_data()
    data["waypoint"][1]["body"] = [1.35, 2.0, 0.0]
    with pytest.raises(ScenarioError):
        validate(data)
