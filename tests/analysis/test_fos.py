"""Factor-of-safety maps (reachbot.analysis.fos): symmetry, pretension benefit, pointwise values,
failure fraction, figure and files, and the ``fos`` command."""

import json

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

import reachbot
from reachbot.analysis.fos import fos_map, gravity_value, register
from reachbot.control.distribution import OPTIMAL, pretension_distribution
from reachbot.model.structure import BoomSection, boom_fos


@pytest.fixture(scope="module")
def hallway():
    return reachbot.load_scenario()


def test_gravity_values():
    assert gravity_value("lunar") == 1.62
    assert gravity_value("Earth") == 9.81
    assert gravity_value("none") == 0.0
    assert gravity_value(3.7) == 3.7
    assert gravity_value("2.5") == 2.5
    for bad in ("jupiter", -1.0, "nan", float("inf")):
        with pytest.raises(ValueError):
            gravity_value(bad)


def test_symmetric_stance_gives_symmetric_maps(hallway):
    # the hallway start is symmetric about x = 0 and y = 2 (the body's centre)
    res = fos_map(hallway, gravity="none", force_range=80.0, grid=41)
    for f in res.fos:
        np.testing.assert_allclose(f, f[:, ::-1], rtol=1e-9)       # Fx -> -Fx
        np.testing.assert_allclose(f, f[::-1, :], rtol=1e-9)       # Fy -> -Fy
    # lunar gravity breaks the up-down symmetry but keeps the left-right one
    res = fos_map(hallway, gravity="lunar", force_range=80.0, grid=41)
    for f in res.fos:
        np.testing.assert_allclose(f, f[:, ::-1], rtol=1e-9)
    assert not np.allclose(res.fos[0], res.fos[0][::-1, :])


def test_pretension_shrinks_the_failure_region(hallway):
    res = fos_map(hallway, pretension=(0, 100), gravity="lunar", grid=101)
    frac = res.failure_fraction
    assert res.methods == ("pinv", "pretension")
    assert frac[1] < frac[0]
    # and the pretension map is safer nearly everywhere
    assert (res.fos[1] >= res.fos[0]).mean() > 0.99
    s = res.summary()
    assert s["panels"][0]["distribution"] == "pinv"
    assert s["panels"][1]["infeasible_fraction"] == 0.0
    assert s["gravity_force"] == pytest.approx((30 + 4 * 1) * 1.62)


def test_map_values_match_pointwise_evaluation(hallway):
    res = fos_map(hallway, pretension=(0, 60), gravity=3.0, force_range=50.0, grid=11)
    sec = BoomSection()
    from reachbot.model.kinematics import body_corners, boom_axis

    corners = body_corners(*hallway.robot.body_size)
    u = np.array([boom_axis(*res.pose, *c, *g)[1:] for c, g in zip(corners, res.grips)])
    r = res.grips - res.pose[:2]
    h = np.hstack([[[1, 0], [0, 1], [-ry, rx]] for rx, ry in r])
    weight = res.mass * 3.0
    rng = np.random.default_rng(0)
    for _ in range(20):
        i, j = rng.integers(0, 11, 2)
        w = np.array([-res.fx[i], -res.fy[j] + weight, 0.0])
        for k, x in enumerate([np.linalg.pinv(h) @ w, None]):
            if x is None:
                out = np.zeros((4, 2))
                assert pretension_distribution(r, u, np.ones(4, bool), *w, 60.0, out) == OPTIMAL
                x = out.ravel()
            x = x.reshape(4, 2)
            t = (u * x).sum(axis=1)
            lat = -u[:, 1] * x[:, 0] + u[:, 0] * x[:, 1]
            each = [boom_fos(res.lengths[m], t[m], lat[m], *sec.fos_args()) for m in range(4)]
            best = int(np.argmin([e[0] for e in each]))
            assert res.fos[k, j, i] == pytest.approx(each[best][0], rel=1e-9)
            assert res.mode[k, j, i] == each[best][1]
            # the governing boom (ties between mirror-image booms are possible)
            assert each[res.boom[k, j, i]][0] == pytest.approx(each[best][0], rel=1e-9)
            if k == 1:
                assert t.min() >= 60.0 - 1e-9


def test_failure_fraction_is_an_area_fraction(hallway):
    res = fos_map(hallway, grid=201, gravity="none")
    # a synthetic map failing where Fx < 0: half the square, up to one grid column
    res.fos[0] = 1.0 + res.fx[None, :] * np.ones((201, 1))
    assert res.failure_fraction[0] == pytest.approx(0.5, abs=1.0 / 200)
    res.fos[0] = 0.5
    assert res.failure_fraction[0] == pytest.approx(1.0)
    res.fos[0] = 2.0
    assert res.failure_fraction[0] == 0.0


def test_three_anchored_booms_and_custom_distributions(hallway):
    res = fos_map(hallway, pretension=(0, 0, 50), methods="pinv,pretension,pretension",
                  anchored=[True, True, True, False], grid=21, gravity="lunar")
    assert res.fos.shape == (3, 21, 21)
    assert (res.boom != 3).all()
    assert res.label(1) == "pretension 0 N"
    assert np.isfinite(res.fos).any()


@pytest.mark.parametrize("kwargs", [dict(grid=2), dict(grid=10.5), dict(force_range=0.0),
                                    dict(pretension=(-5,)), dict(pretension="a,b"),
                                    dict(methods=("pinv",)), dict(methods=("qp", "pinv")),
                                    dict(pose=(0.0, 2.0)), dict(anchored=[False] * 4),
                                    dict(gravity="venus"), dict(mass="boom")])
def test_bad_arguments_are_rejected(hallway, kwargs):
    with pytest.raises(ValueError):
        fos_map(hallway, **kwargs)


def test_plot_and_save(tmp_path, hallway):
    res = fos_map(hallway, grid=31)
    fig = res.plot()
    titles = [ax.get_title() for ax in fig.axes if ax.get_title()]
    assert len(titles) == 2 and "FoS < 1 on" in titles[0]
    res.save(tmp_path / "a")
    res.save(tmp_path / "b")
    for name in ("fos_map.png", "fos_map.npz", "fos_summary.json"):
        assert (tmp_path / "a" / name).exists()
    assert (tmp_path / "a" / "fos_map.png").read_bytes() == (tmp_path / "b" / "fos_map.png").read_bytes()
    data = np.load(tmp_path / "a" / "fos_map.npz")
    np.testing.assert_array_equal(data["fos"], res.fos)
    summary = json.loads((tmp_path / "a" / "fos_summary.json").read_text())
    assert [p["pretension"] for p in summary["panels"]] == [0.0, 100.0]
    assert summary["panels"][1]["failure_fraction"] == pytest.approx(res.failure_fraction[1])


def cli_app():
    app = typer.Typer()

    @app.callback()
    def main():
        """test app"""

    register(app)
    return app


def test_fos_command_writes_the_maps(tmp_path):
    out = tmp_path / "maps"
    result = CliRunner().invoke(cli_app(), ["fos", "--grid", "21", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "FoS < 1 on" in result.stdout and "pretension 100 N" in result.stdout
    assert {p.name for p in out.iterdir()} == {"fos_map.png", "fos_map.npz", "fos_summary.json",
                                              ".reachbot.json"}


@pytest.mark.parametrize("args,where", [
    (["--grid", "2"], "--grid"), (["--grid", "x"], "--grid"),
    (["--pretension", "0,-1"], "--pretension"), (["--gravity", "venus"], "--gravity"),
    (["--force-range", "-3"], "--force-range"), (["--pose", "1,2"], "--pose"),
    (["--distribution", "qp,pinv"], "--distribution"), (["missing.toml"], "scenario"),
])
def test_fos_command_bad_input_is_one_line_exit_2(tmp_path, args, where):
    out = tmp_path / "maps"
    result = CliRunner().invoke(cli_app(), ["fos", *args, "--out", str(out)])
    assert result.exit_code == 2
    lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and where in lines[0], result.stderr
    assert "Traceback" not in result.output
    assert not out.exists()


def test_fos_command_refuses_a_file_as_output_folder(tmp_path):
    target = tmp_path / "afile"
    target.write_text("x")
    result = CliRunner().invoke(cli_app(), ["fos", "--grid", "5", "--out", str(target)])
    assert result.exit_code == 2
    assert len([ln for ln in result.stderr.splitlines() if ln.strip()]) == 1
    assert target.read_text() == "x"
