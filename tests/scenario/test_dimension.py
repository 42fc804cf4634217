"""The one dimension predicate: ``scenario.dimension`` on validated scenarios and
:func:`reachbot.scenario.dimension.dimension_of` on raw data agree, and the planar property
leaves the resolved dump (run ids, ``scenario.toml``) without a ``dimension`` key."""

from __future__ import annotations

import subprocess
import sys

import pytest

from reachbot.scenario.dimension import dimension_of
from reachbot.scenario.loader import builtin_names, load_data, load_scenario


@pytest.mark.parametrize("name", builtin_names())
def test_raw_and_validated_dimension_agree(name):
    data = load_data(name)
    sc = load_scenario(name)
    assert dimension_of(data) == sc.dimension
    # the resolved dump of either dimension reads back as the same dimension
    assert dimension_of(sc.model_dump(mode="json")) == sc.dimension


def test_planar_dimension_is_a_read_only_property_outside_the_dump():
    sc = load_scenario("hallway")
    assert sc.dimension == 2
    assert "dimension" not in sc.model_dump(mode="json")
    with pytest.raises((AttributeError, TypeError, ValueError)):
        sc.dimension = 3


@pytest.mark.parametrize("data, dim", [
    ({"dimension": 3}, 3),
    ({"world": {"terrain": {}}}, 3),
    ({"world": {"mesh": "cave.stl"}}, 3),
    ({"world": {"walls": []}}, 2),
    ({"dimension": 2}, 2),        # the planar schema refuses the key by name
    ({"world": "terrain"}, 2),    # malformed: the planar schema names the field
    ([], 2),
    (None, 2),
])
def test_dimension_of_raw_data(data, dim):
    assert dimension_of(data) == dim


def test_dimension_module_imports_neither_pydantic_nor_numpy():
    code = ("import sys, reachbot.scenario.dimension; "
            "print(any(m in sys.modules for m in ('pydantic', 'numpy')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
