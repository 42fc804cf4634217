"""Tests of reachbot.figures: files written, reproducibility, content of the plots."""

from __future__ import annotations

import math

import numpy as np
import pytest
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from PIL import Image

import reachbot
from reachbot import figures
from reachbot.figures._style import BOOM_COLORS, MAX_POINTS, envelope, stride
from reachbot.simulation.layout import N_BOOMS


@pytest.fixture(scope="module")
def result():
    """The default hallway traversal (about 76,000 logged rows)."""
    res = reachbot.simulate()
    assert res.ok, res.message
    return res


@pytest.fixture(scope="module")
def short():
    """The hallway cut off after 30 s: an unfinished run."""
    res = reachbot.simulate(reachbot.load_scenario(None, **{"sim.max_time": 30.0}))
    assert not res.ok
    return res


def data_lines(ax):
    """Plotted data lines of an axes (not waypoint switches or limit lines)."""
    return [ln for ln in ax.get_lines() if ln.get_gid() not in ("switch", "limit", "zero")]


def finite_x(ax) -> np.ndarray:
    xs = [np.asarray(ln.get_xdata(), float)[np.isfinite(np.asarray(ln.get_ydata(), float))]
          for ln in data_lines(ax)]
    return np.concatenate(xs) if xs else np.empty(0)


def line(ax, gid: str) -> Line2D:
    (found,) = [ln for ln in ax.get_lines() if ln.get_gid() == gid]
    return found


# --- files ------------------------------------------------------------------------------------

def test_save_all_writes_valid_pngs(result, tmp_path):
    out = figures.save_all(result, tmp_path)
    assert set(out) == set(figures.still_files(2))
    assert {"overview.png", "body_error.png", "ee_error.png", "efforts.png"} <= set(out)
    assert not (tmp_path / figures.ANIMATION_FILE).exists()
    for name, path in out.items():
        assert path == tmp_path / name
        assert path.stat().st_size > 10_000, name
        with Image.open(path) as im:
            im.verify()
        with Image.open(path) as im:
            assert im.format == "PNG"
            w, h = im.size
            assert 600 <= w <= 2000 and 250 <= h <= 1500, (name, im.size)
            pixels = np.asarray(im.convert("RGB"))
        # Not blank: mostly white paper with a fair amount of ink.
        ink = (pixels < 200).any(axis=2).mean()
        assert 0.005 < ink < 0.6, (name, ink)


def test_overview_png_shows_every_boom_colour(result, tmp_path):
    path = figures.save_all(result, tmp_path)["overview.png"]
    pixels = np.asarray(Image.open(path).convert("RGB")).reshape(-1, 3).astype(int)
    for color in BOOM_COLORS:
        target = np.array(to_rgb(color)) * 255
        close = np.abs(pixels - target).max(axis=1) <= 6
        assert close.sum() > 50, color


def test_saves_are_byte_identical(result, tmp_path):
    a = figures.save_all(result, tmp_path / "a")
    b = figures.save_all(result, tmp_path / "b")
    for name in a:
        data = a[name].read_bytes()
        assert data == b[name].read_bytes(), name
        assert b"matplotlib" not in data.lower(), name


def test_different_results_give_different_pngs(result, short, tmp_path):
    a = figures.save_all(result, tmp_path / "a")
    b = figures.save_all(short, tmp_path / "b")
    for name in a:
        assert a[name].read_bytes() != b[name].read_bytes(), name


def test_animation_is_small_gif(short, tmp_path):
    out = figures.save_all(short, tmp_path, animate=True, still=False)
    assert set(out) == {figures.ANIMATION_FILE}
    assert not (tmp_path / "overview.png").exists()
    with Image.open(out[figures.ANIMATION_FILE]) as im:
        assert im.format == "GIF"
        assert 2 <= im.n_frames <= 150
        assert im.info["duration"] == 100  # 10 frames per second
        assert im.size[0] <= 800
        first = np.asarray(im.convert("RGB")).copy()
        im.seek(im.n_frames - 1)
        last = np.asarray(im.convert("RGB"))
    assert not np.array_equal(first, last)  # the robot moved


def test_result_save_writes_figures(short, tmp_path):
    folder = short.save(tmp_path / "run")
    for name in figures.still_files(2):
        assert (folder / name).stat().st_size > 0


# --- figure structure ---------------------------------------------------------------------------

@pytest.mark.parametrize("kind, n_axes", [("overview", 1), ("errors", 2), ("efforts", 8),
                                          ("safety", 3)])
def test_plot_returns_figure(result, kind, n_axes):
    fig = result.plot(kind)
    assert isinstance(fig, Figure)
    assert len(fig.axes) == n_axes
    assert figures.figures_of(2)[kind] is getattr(figures, f"plot_{kind}")


def _spans(ax) -> int:
    """Number of shaded end-effector stages of an axes."""
    return sum(patch.get_gid() == "end-effector stage" for patch in ax.patches)


@pytest.mark.parametrize("fixture", ["result", "short"])
def test_safety_figure_draws_every_booms_log_against_its_bounds(fixture, request):
    """``safety.png``: per boom, its logged factor of safety (log axis, the least reached as in
    the metrics), tension and anchored grip margin over the whole run, the lines at 1 and at
    ``controller.fos``, and one shaded span per end-effector stage."""
    res = request.getfixturevalue(fixture)
    d = res.data
    fig = res.plot("safety")
    fos_ax, ten_ax, grip_ax = fig.axes
    assert fos_ax.get_yscale() == "log"
    level = {ln.get_gid(): ln.get_ydata()[0] for ln in fos_ax.get_lines()
             if ln.get_gid() in ("limit", "design")}
    assert level == {"limit": 1.0, "design": res.scenario.controller.fos}
    bottom, top = fos_ax.get_ylim()
    for i, load in enumerate(res.metrics["loads"]):
        fos = line(fos_ax, f"fos{i}").get_ydata()
        assert np.nanmin(fos) == load["least_fos"]              # the envelope keeps the least
        assert bottom < load["least_fos"] < top
        tension = line(ten_ax, f"tension{i}").get_ydata()
        assert np.nanmax(tension) == load["max_tension"]
        assert -np.nanmin(tension) == load["max_compression"]
        margin = line(grip_ax, f"grip_margin{i}").get_ydata()
        anchored = d[f"grip_margin{i}"][d[f"attached{i}"] > 0.5]
        if np.isfinite(anchored).any():
            assert np.nanmin(margin) == np.nanmin(anchored)
        else:                                    # never anchored in the run: nothing drawn
            assert not np.isfinite(margin).any()
        # the whole run: every logged bucket is drawn, within the log's times
        t = line(ten_ax, f"tension{i}").get_xdata()
        assert d["t"][0] <= t[0] < d["t"][0] + 0.01 * d["t"][-1] and t[-1] == d["t"][-1]
    assert grip_ax.get_xlim() == (d["t"][0], d["t"][-1])
    stages = np.flatnonzero(np.diff((d["stage"] > 0.5).astype(int)) == 1).size \
        + int(d["stage"][0] > 0.5)
    for ax in fig.axes:
        assert _spans(ax) == stages > 0


def test_overview_labels_every_waypoint_and_anchor(result):
    fig = result.plot("overview")
    (ax,) = fig.axes
    texts = [t.get_text() for t in ax.texts]
    n_wp = len(result.plan.waypoints)
    n_anchors = len(result.scenario.world.anchors)
    # Anchor indices and waypoint numbers are both plain numbers.
    for k in range(1, n_wp + 1):
        expected = 1 + (k < n_anchors)  # number k labels a waypoint and, if k < 10, an anchor
        assert texts.count(str(k)) == expected, k
    assert texts.count("0") == 1
    assert "start" in texts and "end" in texts
    assert ax.get_title().startswith(f"{result.scenario.name}: all {n_wp} waypoints reached")
    assert ax.get_aspect() == 1.0
    assert ax.get_xlabel() == "x (m)" and ax.get_ylabel() == "y (m)"


def test_overview_paths_follow_the_log(result):
    (ax,) = result.plot("overview").axes
    d = result.data
    # The actual body path is the only line that ends at the final body position.
    end = (d["body_x"][-1], d["body_y"][-1])
    matches = [ln for ln in ax.get_lines()
               if len(ln.get_xdata()) > 100 and np.allclose((ln.get_xdata()[-1],
                                                             ln.get_ydata()[-1]), end)]
    assert len(matches) == 1
    xy = np.column_stack([matches[0].get_xdata(), matches[0].get_ydata()])
    assert np.allclose(xy[0], (d["body_x"][0], d["body_y"][0]))
    assert len(xy) <= 5000


def test_overview_title_of_unfinished_run(short):
    (ax,) = short.plot("overview").axes
    total = len(short.plan.waypoints)
    reached = short.metrics["totals"]["waypoints_reached"]
    assert f"{reached} of {total} waypoints reached" in ax.get_title()
    assert "timeout" in ax.get_title()


def test_overview_snapshots_option(result):
    default = result.plot("overview")
    none = result.plot("overview", snapshots=[])
    two = result.plot("overview", snapshots=[0.0, 300.0])
    n_patches = [len(f.axes[0].patches) for f in (default, none, two)]
    # One body rectangle per snapshot on top of the wall bands.
    walls = len(result.scenario.world.walls)
    assert n_patches[1] == walls
    assert n_patches[2] == walls + 2
    assert n_patches[0] == walls + len(figures.overview.snapshot_rows(result))
    assert n_patches[0] >= walls + 3


def test_plot_into_given_axes(result):
    fig = Figure()
    ax = fig.add_subplot()
    assert figures.plot_overview(result, ax=ax) is fig
    fig2 = Figure()
    axes = fig2.subplots(2, 1)
    assert figures.plot_errors(result, axes=axes) is fig2
    assert len(fig2.axes) == 2


# --- errors -------------------------------------------------------------------------------------

def test_errors_data_only_within_default_window(result):
    fig = result.plot("errors")
    ax_body, ax_ee = fig.axes
    t, stage = result.data["t"], result.data["stage"]
    for ax, kind in ((ax_body, 0), (ax_ee, 1)):
        assert ax.get_xlim() == (0.0, 60.0)
        x = finite_x(ax)
        expected = bool(((stage == kind) & (t <= 60.0)).any())
        assert (len(x) > 0) == expected
        if len(x):
            assert x.min() >= 0.0 and x.max() <= 60.0
            assert x.max() > 59.0  # the data reaches the end of the window
    # In the hallway the first body move starts after the first minute.
    assert len(finite_x(ax_body)) == 0
    assert "no body movement" in " ".join(t.get_text() for t in ax_body.texts)


@pytest.mark.parametrize("window", [30.0, (100.0, 200.0), None])
def test_errors_window_bounds(result, window):
    fig = figures.plot_errors(result, window=window)
    t, stage = result.data["t"], result.data["stage"]
    t0, t1 = (0.0, t[-1]) if window is None else \
        ((0.0, window) if np.ndim(window) == 0 else window)
    assert all(ax.get_xlim() == pytest.approx((t0, t1)) for ax in fig.axes)
    n_finite = 0
    for ax, kind in zip(fig.axes, (0, 1)):
        x = finite_x(ax)
        inside = t[(stage == kind) & (t >= t0) & (t <= t1)]
        assert (len(x) > 0) == (len(inside) > 0)
        if len(x):
            n_finite += 1
            assert x.min() >= t0 - 1e-9 and x.max() <= t1 + 1e-9
            # Decimation buckets are at most 0.5 s long here.
            assert x.min() == pytest.approx(inside.min(), abs=0.5)
            assert x.max() == pytest.approx(inside.max(), abs=0.5)
    assert n_finite >= 1


def test_body_error_values(result):
    d = result.data
    fig = figures.plot_body_error(result, window=(80.0, 200.0))
    (ax,) = fig.axes
    for gid, expected in (("x", d["body_x"] - d["ref_x"]), ("y", d["body_y"] - d["ref_y"]),
                          ("phi", np.angle(np.exp(1j * (d["body_phi"] - d["ref_phi"]))))):
        ln = line(ax, gid)
        x, y = np.asarray(ln.get_xdata()), np.asarray(ln.get_ydata())
        rows = np.searchsorted(d["t"], x)
        assert np.allclose(d["t"][rows], x)
        body = d["stage"][rows] == 0
        assert body.any() and (~body).any()
        fin = np.isfinite(y)
        assert np.all(body[fin])  # no values outside body movement
        assert np.allclose(y[fin], expected[rows][fin])
    # The error spikes to about one planner step when a target switches; decimation keeps it.
    peak = np.nanmax(np.abs(line(ax, "x").get_ydata()))
    assert peak == pytest.approx(np.nanmax(np.abs(figures.body_error(d)["x"][
        (d["t"] >= 80.0) & (d["t"] <= 200.0)])))


def test_ee_error_values(result):
    d = result.data
    err = figures.ee_error(d)
    ee = d["stage"] == 1
    assert np.isnan(err["x"][~ee]).all() and np.isfinite(err["x"][ee]).all()
    for b in range(N_BOOMS):
        rows = ee & (d["ee_boom"] == b)
        assert rows.any()
        assert np.allclose(err["x"][rows], d[f"tip{b}_x"][rows] - d["ee_ref_x"][rows])
        assert np.allclose(err["y"][rows], d[f"tip{b}_y"][rows] - d["ee_ref_y"][rows])
    (ax,) = figures.plot_ee_error(result, window=None).axes
    ln = line(ax, "x")
    x, y = np.asarray(ln.get_xdata()), np.asarray(ln.get_ydata())
    rows = np.searchsorted(d["t"], x)
    fin = np.isfinite(y)
    assert np.allclose(y[fin], err["x"][rows][fin])
    assert np.nanmin(y) == pytest.approx(np.nanmin(err["x"]))


def test_auto_window_covers_first_body_waypoint(result):
    first_body = next(w for w in result.metrics["waypoints"] if w["kind"] == "body")
    window = figures.resolve_window(result, "auto")
    assert first_body["reach_time"] <= window <= first_body["reach_time"] + 10.0
    ax_body, _ = figures.plot_errors(result, window="auto").axes
    assert len(finite_x(ax_body)) > 0
    with pytest.raises(ValueError):
        figures.resolve_window(result, "paper")


def test_waypoint_switch_lines(result):
    (ax,) = figures.plot_ee_error(result, window=None).axes
    switches = [ln for ln in ax.get_lines() if ln.get_gid() == "switch"]
    assert len(switches) == len(result.plan.waypoints) - 1
    starts = [w["start_time"] for w in result.metrics["waypoints"][1:]]
    assert np.allclose(sorted(ln.get_xdata()[0] for ln in switches), starts)


# --- efforts ------------------------------------------------------------------------------------

def test_efforts_limits_and_clipping(result):
    fig = result.plot("efforts")
    axes = np.array(fig.axes).reshape(N_BOOMS, 2)
    robot = result.scenario.robot
    d = result.data
    for i in range(N_BOOMS):
        for j, (name, limit) in enumerate((("force", robot.prismatic_force_limit),
                                           ("torque", robot.revolute_torque_limit))):
            ax = axes[i, j]
            limits = sorted(ln.get_ydata()[0] for ln in ax.get_lines()
                            if ln.get_gid() == "limit")
            assert limits == pytest.approx([-limit, limit])
            applied = np.asarray(line(ax, name).get_ydata())
            commanded = np.asarray(line(ax, f"{name}_cmd").get_ydata())
            assert np.nanmax(np.abs(applied)) == pytest.approx(np.nanmax(np.abs(d[f"{name}{i}"])))
            assert np.nanmax(np.abs(applied)) <= limit + 1e-9
            assert np.nanmax(np.abs(commanded)) == pytest.approx(
                np.nanmax(np.abs(d[f"{name}_cmd{i}"])))
            lo, hi = ax.get_ylim()
            assert hi >= 1.2 * limit and lo <= -1.2 * limit
            if result.metrics["clipped_fraction"][f"{name}{i}"] > 0:
                assert np.nanmax(np.abs(commanded)) > limit


def test_every_line_is_decimated(result):
    for kind, plot in figures.figures_of(2).items():
        fig = plot(result, window=None) if kind != "overview" else plot(result)
        for ax in fig.axes:
            for ln in ax.get_lines():
                assert len(ln.get_xdata()) <= 5000, (kind, ln.get_gid())


# --- helpers ------------------------------------------------------------------------------------

def test_envelope_keeps_extremes_and_gaps():
    n = 100_000
    t = np.arange(n) * 0.01
    y = np.sin(t)
    y[12_345] = 7.0       # a one-sample spike
    y[50_000:50_600] = np.nan   # a gap
    tt, yy = envelope(t, y, 2000)
    assert len(tt) <= 2100
    assert np.nanmax(yy) == 7.0
    assert np.nanmin(yy) == pytest.approx(-1.0, abs=1e-6)
    gap = np.isnan(yy)
    assert gap.any()
    assert np.all((tt[gap] >= t[49_000]) & (tt[gap] <= t[51_600]))
    fin = ~gap
    rows = np.searchsorted(t, tt[fin])
    assert np.array_equal(yy[fin], y[rows])          # every point is a sample
    assert np.all(np.diff(tt) >= 0)                  # in time order
    _, short_y = envelope(t[:100], y[:100], 2000)
    assert np.array_equal(short_y, y[:100])


def test_stride_bounds():
    idx = stride(76_292, 4000)
    assert idx[0] == 0 and idx[-1] == 76_291 and len(idx) <= 4001
    assert np.all(np.diff(idx) > 0)
    assert np.array_equal(stride(10, 4000), np.arange(10))
    assert MAX_POINTS <= 5000
    assert math.isclose(figures.WINDOW, 60.0)
