"""Study figures never show empty axes: every panel draws data or says why it has none; few
samples are strip plots, many histograms."""

from __future__ import annotations

import numpy as np
from campaign_helpers import _says, assert_no_empty_axes

from reachbot.campaign.plots import (
    COMPONENTS,
    STRIP_BELOW,
    plot_distributions,
    plot_error_bands,
)


def _gids(ax):
    return {a.get_gid() for a in [*ax.patches, *ax.collections, *ax.lines, *ax.texts]}


def test_few_runs_are_strips_and_many_are_histograms():
    rng = np.random.default_rng(0)
    few = rng.normal(size=STRIP_BELOW - 1)
    many = rng.normal(size=STRIP_BELOW)
    fig = plot_distributions([{"label": "a (m)", "groups": [("few", few)]},
                              {"label": "b (m)", "groups": [("many", many)]}])
    a, b = fig.axes
    assert "strip" in _gids(a) and "hist" not in _gids(a)
    (strip,) = [c for c in a.collections if c.get_gid() == "strip"]
    np.testing.assert_array_equal(np.sort(strip.get_offsets()[:, 0]), np.sort(few))
    assert "hist" in _gids(b) and "strip" not in _gids(b)
    assert sum(p.get_height() for p in b.patches) == many.size
    assert_no_empty_axes(fig)


def test_a_panel_without_values_says_why():
    why = "no noisy run reached every waypoint"
    fig = plot_distributions([{"label": "a (m)", "groups": [("σ = 1", [np.nan, np.nan])]},
                              {"label": "b (m)", "groups": [("σ = 1", [1.0, 2.0])]}],
                             empty=why)
    assert _says(fig.axes[0]) == [why] and not _says(fig.axes[1])
    assert_no_empty_axes(fig)


def test_error_bands_without_runs_say_why():
    fig = plot_error_bands(np.empty(0), [], components=COMPONENTS[3], empty="nothing ran")
    assert all(_says(ax) == ["nothing ran"] for ax in fig.axes)
    assert_no_empty_axes(fig)
    t = np.arange(5) * 0.1
    nominal = {"label": "noise-free", **{k: np.ones(5) for k, _ in COMPONENTS[2]}}
    fig = plot_error_bands(t, [], nominal=nominal)
    assert not any(_says(ax) for ax in fig.axes)
    assert_no_empty_axes(fig)
