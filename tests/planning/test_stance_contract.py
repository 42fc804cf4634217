"""The stance-model contract (:class:`reachbot.planning.contract.StanceModel`): both models
satisfy it with the contract's own call signatures, a model without one of its members does
not, and the planner asks nothing outside it (a model cut down to the contract plans the same
route, planar and 3D)."""

from __future__ import annotations

import inspect

import numpy as np
import pytest

from reachbot.planning import planner as P
from reachbot.planning.contract import MEMBERS, StanceModel
from reachbot.planning.result import load_plan_input
from reachbot.planning.stance_model import PlanarStanceModel
from reachbot.planning.worlds import goal_of, world_toml

SIX = [[0.15, 0.10], [-0.15, 0.10], [-0.15, -0.10], [0.15, -0.10], [0.0, 0.10], [0.0, -0.10]]


def planar_world(tmp_path, shoulders=None):
    text = world_toml("cave", 0, 8.0, 8, shoulders)
    path = tmp_path / "w.toml"
    path.write_text(text)
    return load_plan_input(path), goal_of(text, 8.0)


@pytest.fixture(scope="module")
def small3d():
    from test_planner3d import SMALL, SMALL_GOAL, small_world

    return small_world(SMALL), SMALL_GOAL


def models(tmp_path, small3d):
    from reachbot.planning.spatial_model import SpatialStanceModel

    yield PlanarStanceModel(planar_world(tmp_path)[0])
    yield PlanarStanceModel(planar_world(tmp_path, SIX)[0])
    yield SpatialStanceModel(small3d[0], yaws=(0.0,))


def test_the_contract_names_what_the_planner_asks():
    assert set(MEMBERS) == {
        "n_booms", "anchors", "reach_radius", "reasons", "auto_optimal_states",
        "check_poses", "goal_poses", "move_candidates", "move_quality", "tip_path_reason",
        "body_path_reason", "hold_quality", "stance_quality", "hold_risk"}


def test_both_models_satisfy_the_contract_with_its_signatures(tmp_path, small3d):
    for model in models(tmp_path, small3d):
        assert isinstance(model, StanceModel)
        for name in MEMBERS:
            want = getattr(StanceModel, name, None)
            if not callable(want):
                continue
            got = inspect.signature(getattr(model, name))
            spec = list(inspect.signature(want).parameters)[1:]         # without self
            # the contract's parameters come first, in its order; more only with defaults
            params = list(got.parameters.values())
            assert [p.name for p in params[:len(spec)]] == spec, (type(model), name)
            assert all(p.default is not inspect.Parameter.empty for p in params[len(spec):])
        assert isinstance(model.n_booms, int) and model.n_booms == len(model.scenario.start.grasp)
        assert model.anchors.ndim == 2 and model.reach_radius > 0.0
        assert isinstance(model.auto_optimal_states, int) and model.auto_optimal_states > 0
        assert 0 not in model.reasons and all(isinstance(v, str) for v in model.reasons.values())


class _Cut:
    """A stance model with only the contract's members (anything else raises)."""

    def __init__(self, model, leave_out=()):
        for name in MEMBERS:
            if name not in leave_out:
                object.__setattr__(self, name, getattr(model, name))


def test_a_model_without_a_member_is_not_a_stance_model(tmp_path):
    model = PlanarStanceModel(planar_world(tmp_path)[0])
    assert isinstance(_Cut(model), StanceModel)
    for name in MEMBERS:
        assert not isinstance(_Cut(model, (name,)), StanceModel), name


@pytest.mark.parametrize("layout", ["four", "six", "3d"])
def test_the_planner_asks_nothing_outside_the_contract(tmp_path, small3d, layout):
    if layout == "3d":
        from reachbot.planning.spatial_model import SpatialStanceModel

        base, goal = small3d
        make = lambda: SpatialStanceModel(base, yaws=(0.0,))  # noqa: E731
        start = np.concatenate([base.start.body, base.start.attitude])
    else:
        base, goal = planar_world(tmp_path, SIX if layout == "six" else None)
        make = lambda: PlanarStanceModel(base)  # noqa: E731
        start = base.start.body
    full = P.search(P.StanceGraph(make(), start, base.start.grasp, goal))
    cut = P.search(P.StanceGraph(_Cut(make()), start, base.start.grasp, goal))
    assert len(full.moves) >= 1
    assert cut.cost == full.cost
    assert [(m.boom, m.anchor) for m in cut.moves] == [(m.boom, m.anchor) for m in full.moves]
    assert np.array_equal(cut.goal_pose, full.goal_pose)
