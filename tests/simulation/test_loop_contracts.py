"""What both compiled closed loops promise, tested once over the dimension: the same bits
however a run is chunked, one seed one log (another seed another log), one model for many runs,
a second grip lost ends the run, and every parameter read from the scenario where its slot
says."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import operator

import reachbot
from reachbot.errors import ScenarioError
from reachbot.scenario.loader import load_data, validate
from reachbot.simulation import layout as L
from reachbot.simulation import layout3d as L3
from reachbot.simulation.model import parameter_vector
from reachbot.simulation.runner import KernelState, drive

DATA = Path(__file__).resolve().parents[1] / "data"


def planar(**sim):
    return reachbot.load_scenario(DATA / "short.toml", **{f"sim.{k}": v for k, v in sim.items()})


def spatial(waypoints=None, gripper=None, **sim):
    # the module's first two waypoints (or others)
    data = load_data("module")
    data["waypoint"] = data["waypoint"][:2] if waypoints is None else waypoints
    data["sim"] = {"max_time": 200.0, **sim}
    if gripper is not None:
        data.setdefault("robot", {}).setdefault("gripper", {}).update(gripper)
    return validate(data)


DIMENSIONS = [pytest.param(planar, KernelState, id="planar"),
              pytest.param(spatial, KernelState, id="3d")]


def run(state_class, scenario, chunk_steps=10**9):
    return drive(state_class(scenario), scenario.sim.dt, chunk_steps=chunk_steps)


@pytest.mark.parametrize("scenario, state_class", DIMENSIONS)
def test_chunking_does_not_change_a_bit(scenario, state_class):
    sc = scenario(noise_std=0.05, seed=3)
    whole = run(state_class, sc)
    for chunk in (777, 7777):
        pieces = run(state_class, sc, chunk)
        assert np.array_equal(whole.log, pieces.log, equal_nan=True), chunk
        assert np.array_equal(whole.clip_count, pieces.clip_count)
        assert np.array_equal(whole.reached_step, pieces.reached_step)
        assert (whole.status, whole.steps, whole.target) == \
            (pieces.status, pieces.steps, pieces.target)


@pytest.mark.parametrize("scenario, state_class", DIMENSIONS)
def test_same_seed_same_bits_other_seed_other_bits(scenario, state_class):
    sc = scenario(noise_std=0.05, seed=11)
    a, b = run(state_class, sc), run(state_class, sc)
    assert np.array_equal(a.log, b.log, equal_nan=True)
    c = run(state_class, sc.with_overrides(**{"sim.seed": 12}))
    n = min(len(a.log), len(c.log))
    assert not np.array_equal(a.log[:n], c.log[:n])


@pytest.mark.parametrize("scenario, state_class", DIMENSIONS)
def test_one_model_serves_many_runs(scenario, state_class):
    """A run leaves its model as it was, and a fresh run of that model (its data built anew)
    gives the log of a run built from the scenario."""
    sc = scenario(noise_std=0.05, seed=5)
    first = state_class(sc)
    before = [None if a is None else np.copy(a) for a in first.model]
    ran = drive(first, sc.sim.dt)
    for a, b in zip(first.model, before):
        assert (a is None and b is None) or np.array_equal(a, b, equal_nan=True)
    again = drive(state_class(sc, first.plan, model=first.model), sc.sim.dt)
    assert np.array_equal(again.log, ran.log, equal_nan=True)
    assert again.steps == ran.steps


#: Grips too weak for the first steps' loads, on a traversal whose first waypoint is a body move.
WEAK = [pytest.param(lambda: reachbot.load_scenario(
            DATA / "short.toml", **{"robot.gripper.adhesion": 0.2, "robot.gripper.mu": 0.1,
                                    "sim.grip_release": True}), id="planar"),
        pytest.param(lambda: spatial([{"body": [2.2, 0.0, 0.0]}, {"body": [2.35, 0.0, 0.0]}],
                                     {"mu": 1.0, "adhesion": 2.0}, grip_release=True),
                     id="3d")]


@pytest.mark.parametrize("scenario", WEAK)
def test_a_second_grip_that_slips_loses_the_stance(scenario):
    """The most loaded grip lets go, then a second one: the run ends ``grip_lost``, both by
    slipping, naming two different booms."""
    res = reachbot.simulate(scenario())
    assert res.metrics["status"] == "grip_lost" and res.run.status == L.STATUS_GRIP_LOST
    g = res.run.grips
    assert g["release_cause"] == "slip" and g["lost_cause"] == "slip" and g["slips"] == 2
    assert g["lost_boom"] != g["release_boom"] and min(g["lost_boom"], g["release_boom"]) >= 0
    # the run ends at the second loss, its last row logged once: the state the grip let go from
    # (the plant carries one free end-effector, so the step after a second loss is not
    # integrated), the first lost grip shown gone
    t = res.data["t"]
    assert np.all(np.diff(t) > 0)
    assert res.data[f"attached{g['release_boom']}"][-1] == 0


def assert_sourced(layout, prm, sc):
    for s in layout.params:
        if s.source:
            at, n = layout.offsets[s.name], L.count(s.size)
            value = np.ravel(np.asarray(operator.attrgetter(s.source)(sc), float))
            np.testing.assert_array_equal(prm[at:at + n], value, err_msg=s.name)


@pytest.mark.parametrize("layout, build, scenario", [
    pytest.param(L.LAYOUT, parameter_vector, lambda: planar(noise_std=0.05), id="planar"),
    pytest.param(L3.LAYOUT, parameter_vector, lambda: spatial(noise_std=0.05), id="3d")])
def test_a_slot_with_a_source_holds_that_scenario_value(layout, build, scenario):
    """Each parameter declared with a ``source`` holds the scenario's value there, also after
    that value is changed in the scenario (which moves the slot)."""
    sc = scenario()
    prm = build(sc)
    sourced = [s for s in layout.params if s.source]
    assert len(sourced) >= 15
    assert_sourced(layout, prm, sc)
    changed = 0
    for s in sourced:
        value = operator.attrgetter(s.source)(sc)
        if isinstance(value, bool) or not isinstance(value, float) or value <= 0:
            continue                          # a flag, a vector or a zero: not scaled here
        try:
            other = sc.with_overrides(**{s.source: value * 1.5})
        except ScenarioError:
            continue                          # derived, not a scenario key (robot.inertia)
        changed += 1
        moved = build(other)
        assert_sourced(layout, moved, other)
        assert moved[layout.offsets[s.name]] != prm[layout.offsets[s.name]], s.name
    assert changed >= 8


#: The applied-effort columns of boom ``i``, in the order of the kernel's ``efforts[1][i]``.
APPLIED = {2: ("force{i}", "torque{i}"), 3: ("torque_az{i}", "torque_el{i}", "force{i}")}


@pytest.mark.parametrize("scenario, state_class", DIMENSIONS)
def test_a_row_holds_the_efforts_applied_over_the_step_that_follows_it(scenario, state_class):
    """Row ``r`` (logged at step ``r * log_every``) holds the efforts the loop applies over that
    step: right after that one step, the loop's applied efforts are the row's, in both
    dimensions (with process noise, so they are not zero)."""
    sc = scenario(noise_std=0.05, seed=7)
    st = state_class(sc)
    every = int(st.data.istate[L.S_LOG_EVERY])
    n = st.data.efforts.shape[1]
    names = (L3.LAYOUT if sc.dimension == 3 else L.LAYOUT).columns(n)
    cols = [[names.index(c.format(i=i)) for c in APPLIED[sc.dimension]] for i in range(n)]
    for r in range(3):
        st.advance(1)
        assert int(st.data.istate[L.S_NLOG]) == r + 1
        row = st.data.log[r]
        assert row[names.index("t")] == pytest.approx(r * every * sc.sim.dt)
        logged = np.array([[row[j] for j in cols[i]] for i in range(n)])
        assert np.any(logged != 0.0)
        np.testing.assert_array_equal(logged, st.data.efforts[1])
        st.advance(every - 1)


def test_the_first_3d_row_under_gravity_holds_the_body():
    """Under Mars gravity the first row's booms are loaded (non-zero tensions), with the command
    the controller computes at the row's state (recomputed by ``control_step_call``)."""
    from reachbot.simulation import kernel3d as K

    data = load_data("lava-tube")      # Mars gravity, the closed-form weighted distribution
    data["waypoint"] = [{"body": [4.1, 0.0, -0.5]}]   # a body move from the start
    data["sim"] = {"max_time": 0.05}
    sc = validate(data)
    st = KernelState(sc)
    m, d = st.model, st.data
    assert m.settings is None and int(m.plan_kind[0]) == K.BODY
    # the loop enters the first target (this body pose) on its first step
    z, ref, rng = d.z.copy(), m.plan_target[0].copy(), d.rng.copy()
    st.advance(1)
    n = len(m.shoulders)
    names = L3.LAYOUT.columns(n)
    row = d.log[0]
    state = ["body_x", "body_y", "body_z", "body_qw", "body_qx", "body_qy", "body_qz",
             "body_vx", "body_vy", "body_vz", "body_wx", "body_wy", "body_wz"]
    np.testing.assert_array_equal([row[names.index(c)] for c in state], z[:13])
    tension = np.array([row[names.index(f"tension{i}")] for i in range(n)])
    assert np.all(np.isfinite(tension)) and np.all(np.abs(tension) > 1e-3)
    cmd, applied = np.zeros((n, 3)), np.zeros((n, 3))
    K.control_step_call(K.BODY, -1, -1, z, ref, np.zeros(3), m.shoulders, m.axes, d.grips.copy(),
                        np.ones(n, dtype=np.bool_), np.ones(n, dtype=np.bool_), m.limits, m.prm,
                        rng, np.zeros((n, 3)), cmd, applied, np.zeros((n, 3), dtype=np.int64))
    for i in range(n):
        got = [row[names.index(c.format(i=i))] for c in APPLIED[3]]
        want_cmd = [row[names.index(c.format(i=i))]
                    for c in ("torque_az_cmd{i}", "torque_el_cmd{i}", "force_cmd{i}")]
        np.testing.assert_allclose(got, applied[i], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(want_cmd, cmd[i], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(tension, -applied[:, 2], rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("scenario, state_class", DIMENSIONS)
def test_a_run_out_of_time_ends_timeout_after_the_step_limit(scenario, state_class):
    """A run that cannot finish in ``sim.max_time`` takes exactly the step limit's steps and ends
    ``timeout``, its final row at the time of the last state, in both dimensions."""
    sc = scenario(max_time=0.2)
    res = run(state_class, sc)
    limit = int(state_class(sc).data.istate[L.S_MAX_STEPS])
    assert res.status == L.STATUS_TIMEOUT and res.steps == limit
    assert res.log[-1, 0] == pytest.approx(limit * sc.sim.dt)
