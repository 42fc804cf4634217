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

@pytest.mark.parametrize("kind, n_axes", [("overview", 1), ("errors", 5), ("efforts", 8),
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
    axes = fig2.subplots(5, 1)
    assert figures.plot_errors(result, axes=axes) is fig2
    assert len(fig2.axes) == 5
    with pytest.raises(ValueError, match="axes"):
        figures.plot_errors(result, axes=axes[:2])


# --- tracking -----------------------------------------------------------------------------------

#: The tracking figure's panels in order: the series drawn and the stage it belongs to.
PANELS = (("body_path", 0), ("body_attitude", 0), ("body_target", 0), ("tip_path", 1),
          ("tip_target", 1))


def _target_attitude_error(res) -> np.ndarray:
    """Angle of the body's attitude to the active target's, rad, from the log alone."""
    d = res.data
    if res.dimension == 3:
        return d["att_error"]
    return np.abs(np.angle(np.exp(1j * (d["body_phi"] - d["ref_phi"]))))


@pytest.mark.parametrize("fixture", ["result", "result3"])
def test_path_deviation_is_bounded_by_the_distance_to_the_active_target(fixture, request):
    """The active intermediate target lies on the nominal path, so on every row the deviation
    from the path is at most the distance to the target (position and attitude, body and
    moving tip); each series is finite exactly in its stage, and the figure draws them."""
    res = request.getfixturevalue(fixture)
    d = res.data
    tr = figures.tracking(res)
    body = d["stage"] == 0
    moving = (d["stage"] == 1) & (d["ee_boom"] >= 0)   # (a finished 3D run's last row: none)
    for key, stage in PANELS:
        assert np.array_equal(np.isfinite(tr[key]), body if stage == 0 else moving), key
    assert np.all(tr["body_path"][body] <= tr["body_target"][body] + 1e-9)
    assert np.all(tr["body_attitude"][body] <= _target_attitude_error(res)[body] + 1e-9)
    assert np.all(tr["tip_path"][moving] <= tr["tip_target"][moving] + 1e-9)
    # the distance to the target, from the log's columns
    dim = res.dimension
    pos = np.column_stack([d[f"body_{c}"] for c in "xyz"[:dim]])
    ref = np.column_stack([d[f"ref_{c}"] for c in "xyz"[:dim]])
    assert np.allclose(tr["body_target"][body], np.linalg.norm(pos - ref, axis=1)[body])
    # the path follows the waypoints: the deviation stays well under a planner step while the
    # target jumps by one
    step = res.scenario.planner.step
    assert np.nanmax(tr["body_path"]) < 0.2 * step < 0.8 * step < np.nanmax(tr["body_target"])
    assert np.nanmax(tr["tip_path"]) < 0.2 * step < 0.8 * step < np.nanmax(tr["tip_target"])
    # what the figure draws: samples of these series (the peaks kept), the deviation under the
    # distance to the target at every point drawn
    fig = res.plot("errors")
    bound = {"body_path": tr["body_target"], "body_attitude": _target_attitude_error(res),
             "tip_path": tr["tip_target"]}
    for ax, (key, _) in zip(fig.axes, PANELS):
        drawn = [(np.asarray(ln.get_xdata(), float), np.asarray(ln.get_ydata(), float))
                 for ln in data_lines(ax)]
        x = np.concatenate([a for a, _ in drawn])
        y = np.concatenate([b for _, b in drawn])
        fin = np.isfinite(y)
        rows = np.searchsorted(d["t"], x[fin])
        assert np.array_equal(d["t"][rows], x[fin]), key
        assert np.array_equal(y[fin], tr[key][rows]), key
        assert np.max(y[fin]) == np.nanmax(tr[key]), key
        if key in bound:
            assert np.all(y[fin] <= bound[key][rows] + 1e-9), key


def _on_the_path(res, offset: float):
    """A copy of ``res`` whose body, in every body stage, sits on the nominal segment of its
    waypoint at a fraction of the way that is not its target's, turned to the nominal attitude
    at another fraction, and displaced ``offset`` (m) across the segment; whose moving tips sit
    on their nominal segments."""
    from dataclasses import replace

    from reachbot.model.rotations import quat_slerp

    rng = np.random.default_rng(7)
    d = {k: np.array(v, copy=True) for k, v in res.data.items()}
    dim = res.dimension
    for wp in res.plan.waypoints:
        rows = np.flatnonzero((d["waypoint"] == wp.number)
                              & (d["stage"] == wp.kind))
        if not len(rows):
            continue
        s = rng.uniform(0.0, 1.0, len(rows))[:, None]
        a, b = np.asarray(wp.start[:dim], float), np.asarray(wp.end[:dim], float)
        if wp.kind == 0:
            p = a + s * (b - a)
            seg = b - a
            across = np.array([-seg[1], seg[0], 0.0][:dim]) if np.hypot(*seg[:2]) > 0 \
                else np.eye(dim)[0]
            p = p + offset * across / np.linalg.norm(across)
            for k, c in enumerate("xyz"[:dim]):
                d[f"body_{c}"][rows] = p[:, k]
            u = rng.uniform(0.0, 1.0, len(rows))
            if dim == 3:
                q = quat_slerp(wp.start[3:7], wp.end[3:7], u)
                for k, c in enumerate("wxyz"):
                    d[f"body_q{c}"][rows] = q[:, k]
            else:
                turn = np.angle(np.exp(1j * (wp.end[2] - wp.start[2])))
                d["body_phi"][rows] = wp.start[2] + u * turn
        else:
            corners = figures.errors.nominal_path(res.plan, wp, dim)
            a, b = corners[0], corners[1]        # the first leg of the nominal path
            p = a + s * (b - a)
            for k, c in enumerate("xyz"[:dim]):
                d[f"tip{wp.boom}_{c}"][rows] = p[:, k]
    return replace(res, data=d)


@pytest.mark.parametrize("fixture", ["result", "result3"])
def test_path_deviation_is_zero_on_the_path_and_the_offset_off_it(fixture, request):
    """Where the body (and the moving tip) sits on its nominal path, at its nominal attitude,
    the deviation drawn is 0 whatever its distance to the active target; moved across the
    segment by ``h`` it reads ``h``."""
    res = request.getfixturevalue(fixture)
    on = figures.tracking(_on_the_path(res, 0.0))
    body = res.data["stage"] == 0
    assert np.nanmax(on["body_path"]) < 1e-9
    assert np.nanmax(on["body_attitude"]) < 1e-6
    assert np.nanmax(on["tip_path"]) < 1e-9
    assert np.nanmax(on["body_target"]) > 0.2 * res.scenario.planner.step
    h = 0.037
    off = figures.tracking(_on_the_path(res, h))
    moving = np.ptp(res.data["ref_x"][body]) > 0          # a body waypoint that travels
    assert moving
    inside = body & np.isfinite(off["body_path"])
    assert np.allclose(off["body_path"][inside], h, atol=1e-9)


@pytest.mark.parametrize("fixture", ["result", "result3"])
def test_tracking_figure_spans_the_whole_run(fixture, request):
    """By default (``res.plot("errors")``, and the run folder's figures) the tracking covers the
    whole run: every panel's time axis is the log's, its lines reach both ends of each stage,
    and no panel is empty in a run with both stages."""
    res = request.getfixturevalue(fixture)
    t, stage = res.data["t"], res.data["stage"]
    fig = res.plot("errors")
    assert len(fig.axes) == len(PANELS)
    for ax, (key, kind) in zip(fig.axes, PANELS):
        assert ax.get_xlim() == (t[0], t[-1]), key
        x = finite_x(ax)
        inside = t[stage == kind]
        assert x.min() == pytest.approx(inside.min(), abs=0.5)
        assert x.max() == pytest.approx(inside.max(), abs=0.5)
        assert not any("no " in tx.get_text() for tx in ax.texts), key
        assert "(m)" in ax.get_ylabel() or "(rad)" in ax.get_ylabel()
    words = " ".join(ax.get_title(loc="left") for ax in fig.axes)
    assert words.count("distance to the active intermediate target") == 2
    assert words.count("deviation from the nominal path") == 2
    assert "whole run" in fig.get_suptitle()


def test_planar_run_folder_splits_the_tracking_figure(result):
    """``body_error.png`` and ``ee_error.png`` of a planar run are the body's and the moving
    tip's panels of the tracking figure, over the whole run."""
    t = result.data["t"]
    body = figures.plot_body_error(result)
    ee = figures.plot_ee_error(result)
    assert len(body.axes) == 3 and len(ee.axes) == 2
    both = figures.plot_errors(result)
    for ax, whole in zip(body.axes + ee.axes, both.axes):
        assert ax.get_xlim() == (t[0], t[-1])
        assert ax.get_ylabel() == whole.get_ylabel()


@pytest.mark.parametrize("window", [30.0, (100.0, 200.0), None])
def test_errors_window_bounds(result, window):
    fig = figures.plot_errors(result, window=window)
    t, stage = result.data["t"], result.data["stage"]
    t0, t1 = (0.0, t[-1]) if window is None else \
        ((0.0, window) if np.ndim(window) == 0 else window)
    assert all(ax.get_xlim() == pytest.approx((t0, t1)) for ax in fig.axes)
    n_finite = 0
    for ax, (_, kind) in zip(fig.axes, PANELS):
        x = finite_x(ax)
        inside = t[(stage == kind) & (t >= t0) & (t <= t1)]
        assert (len(x) > 0) == (len(inside) > 0)
        if len(x):
            n_finite += 1
            assert x.min() >= t0 - 1e-9 and x.max() <= t1 + 1e-9
            # Decimation buckets are at most 0.5 s long here.
            assert x.min() == pytest.approx(inside.min(), abs=0.5)
            assert x.max() == pytest.approx(inside.max(), abs=0.5)
        else:
            assert "no " in " ".join(tx.get_text() for tx in ax.texts)
    assert n_finite >= 2


def test_auto_window_covers_first_body_waypoint(result):
    first_body = next(w for w in result.metrics["waypoints"] if w["kind"] == "body")
    window = figures.resolve_window(result, "auto")
    assert first_body["reach_time"] <= window <= first_body["reach_time"] + 10.0
    ax_body = figures.plot_errors(result, window="auto").axes[0]
    assert len(finite_x(ax_body)) > 0
    with pytest.raises(ValueError):
        figures.resolve_window(result, "paper")


def test_waypoint_switch_lines(result):
    ax = figures.plot_ee_error(result, window=None).axes[0]
    switches = [ln for ln in ax.get_lines() if ln.get_gid() == "switch"]
    assert len(switches) == len(result.plan.waypoints) - 1
    starts = [w["start_time"] for w in result.metrics["waypoints"][1:]]
    assert np.allclose(sorted(ln.get_xdata()[0] for ln in switches), starts)


# --- efforts ------------------------------------------------------------------------------------

@pytest.mark.parametrize("fixture", ["result", "result3"])
def test_efforts_limits_and_clipping(fixture, request):
    """One row per boom and one column per joint (revolute first, the prismatic force last) in
    both dimensions; each panel draws the joint's limit at ``±`` the scenario's, the applied
    effort (never past it) and the command before clipping, over the whole run."""
    res = request.getfixturevalue(fixture)
    fig = res.plot("efforts")
    sc, d = res.scenario, res.data
    if res.dimension == 3:
        names = ("torque_az", "torque_el", "force")
        limits = [list(b.effort) for b in sc.robot.booms]
    else:
        names = ("torque", "force")
        limits = [[sc.robot.revolute_torque_limit, sc.robot.prismatic_force_limit]] * sc.n_booms
    axes = np.array(fig.axes).reshape(sc.n_booms, len(names))
    assert [ax.get_title() for ax in axes[0]][-1] == "prismatic force"
    for i in range(sc.n_booms):
        for j, name in enumerate(names):
            ax, limit = axes[i, j], limits[i][j]
            assert ax.get_xlim() == (d["t"][0], d["t"][-1])
            drawn = sorted(ln.get_ydata()[0] for ln in ax.get_lines() if ln.get_gid() == "limit")
            assert drawn == pytest.approx([-limit, limit])
            assert ax.get_ylabel().endswith("(N)" if name == "force" else "(N m)")
            applied = np.asarray(line(ax, name).get_ydata())
            commanded = np.asarray(line(ax, f"{name}_cmd").get_ydata())
            assert np.nanmax(np.abs(applied)) == pytest.approx(np.nanmax(np.abs(d[f"{name}{i}"])))
            assert np.nanmax(np.abs(applied)) <= limit + 1e-9
            assert np.nanmax(np.abs(commanded)) == pytest.approx(
                np.nanmax(np.abs(d[f"{name}_cmd{i}"])))
            lo, hi = ax.get_ylim()
            assert hi >= 1.2 * limit and lo <= -1.2 * limit
            if res.metrics["clipped_fraction"][f"{name}{i}"] > 0:
                assert np.nanmax(np.abs(commanded)) > limit


def test_every_line_is_decimated(result):
    for kind, plot in figures.figures_of(2).items():
        fig = plot(result, window=None) if kind != "overview" else plot(result)
        for ax in fig.axes:
            for ln in ax.get_lines():
                assert len(ln.get_xdata()) <= 5000, (kind, ln.get_gid())


def test_units_in_parentheses(result, result3):
    """One unit style: every axis label of every figure writes its unit as ``(m)``, never
    ``[m]``."""
    for res in (result, result3):
        for kind in ("overview", "errors", "efforts", "safety"):
            fig = res.plot(kind)
            for ax in fig.axes:
                labels = [ax.get_xlabel(), ax.get_ylabel()]
                if hasattr(ax, "get_zlabel"):
                    labels.append(ax.get_zlabel())
                assert not any("[" in lab for lab in labels), (kind, labels)


# --- 3D overview --------------------------------------------------------------------------------

def test_overview3_frames_the_path_names_the_booms_and_spaces_the_times(result3):
    """The 3D overview is framed on the robot's path (the body's and the tips' positions within
    the view, the view well inside the world), names every boom in its colour in the legend,
    and its time labels do not overlap on the page."""
    from reachbot.figures.spatial import LABEL_SPACING, _page_points

    res, d = result3, result3.data
    fig = res.plot("overview")
    ax = fig.axes[0]
    lims = np.array([ax.get_xlim(), ax.get_ylim(), ax.get_zlim()])
    pts = np.concatenate([np.column_stack([d[f"{c}_x"], d[f"{c}_y"], d[f"{c}_z"]])
                          for c in ["body"] + [f"tip{i}" for i in range(res.scenario.n_booms)]])
    assert np.all(pts >= lims[:, 0] - 1e-9) and np.all(pts <= lims[:, 1] + 1e-9)
    lo, hi = res.scenario.world.surface().bounds
    assert np.max(lims[:, 1] - lims[:, 0]) < 0.8 * np.max(np.asarray(hi) - np.asarray(lo))
    assert np.max(lims[:, 1] - lims[:, 0]) <= np.max(np.ptp(pts, axis=0)) + 2 * 0.5 + 1e-9
    (legend,) = fig.legends
    entries = {t.get_text(): h for t, h in zip(legend.get_texts(), legend.legend_handles)}
    for i in range(res.scenario.n_booms):
        assert to_rgb(entries[f"boom {i}"].get_color()) == to_rgb(BOOM_COLORS[i])
    times = [t for t in ax.texts if t.get_gid() == "time"]
    assert times and times[0].get_text() == "0 s"
    where = _page_points(ax, np.array([t.get_position_3d() for t in times]))
    for a in range(len(where)):
        for b in range(a):
            gap = np.abs(where[a] - where[b])
            assert gap[0] >= LABEL_SPACING[0] or gap[1] >= LABEL_SPACING[1]


def test_thin_labels_keeps_labels_apart():
    from reachbot.figures.spatial import thin_labels

    pts = np.array([[0.0, 0.0], [5.0, 2.0], [40.0, 0.0], [41.0, 30.0], [10.0, 5.0]])
    assert thin_labels(pts, (30.0, 10.0)) == [0, 2, 3]
    assert thin_labels(pts, (0.0, 0.0)) == [0, 1, 2, 3, 4]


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


def test_overview_of_either_dimension_draws_the_robot_at_the_instants_asked(result3):
    """One ``plot_overview`` for both dimensions: in 3D one body box per instant (the start,
    each reached body waypoint and the end by default; none for ``snapshots=[]``), and 3D axes
    are needed to draw into."""
    from mpl_toolkits.mplot3d.art3d import Line3DCollection

    def boxes(fig):
        return sum(isinstance(c, Line3DCollection) for c in fig.axes[0].collections)

    assert figures.figures_of(3)["overview"] is figures.plot_overview
    assert boxes(result3.plot("overview")) == len(figures.overview.snapshot_rows(result3)) >= 2
    none = result3.plot("overview", snapshots=[])
    assert boxes(none) == 0 and not [t for t in none.axes[0].texts if t.get_gid() == "time"]
    assert boxes(result3.plot("overview", snapshots=[0.0, 50.0, 60.0])) == 3
    with pytest.raises(ValueError, match="3D axes"):
        figures.plot_overview(result3, ax=Figure().add_subplot())
