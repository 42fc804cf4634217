"""Replays of a 3D run folder: the scene read from the log, the viewer's state, the HTML file
(with the terrain mesh) and the video; a planar folder gives the same scene at z = 0."""

from __future__ import annotations

import base64
import json
import re

import numpy as np
import pyarrow.parquet as pq
import pytest
from replay_helpers import DATA, free_port, largest_load, reachbot

from reachbot.errors import InputError
from reachbot.replay import html as H
from reachbot.model.rotations import quat_to_matrix
from reachbot.replay.scene import Scene, load_scene, simplify_mesh
from reachbot.scenario.loader import load_scenario

POSE = ("body_x", "body_y", "body_z", "body_qw", "body_qx", "body_qy", "body_qz")


@pytest.fixture(scope="module")
def scene3(module3_run):
    return load_scene(module3_run)


def test_3d_scene_is_the_log(module3_run, scene3):
    sc = scene3
    table = pq.read_table(module3_run / "trajectory.parquet")
    scenario = load_scenario(module3_run / "scenario.toml")
    assert isinstance(sc, Scene) and sc.dimension == 3 and sc.kind == "run"
    assert sc.name == "module" and sc.status == "done"
    assert sc.n_frames == table.num_rows > 1000
    assert sc.n_booms == scenario.n_booms == 4
    assert sc.body.shape == (sc.n_frames, 7) and sc.tips.shape == (sc.n_frames, 4, 3)
    log = np.column_stack([table.column(c).to_numpy() for c in POSE])
    for k in (0, sc.n_frames // 3, sc.n_frames - 1):  # the body pose of a frame is its log row
        np.testing.assert_array_equal(sc.body[k], log[k])
    np.testing.assert_array_equal(sc.body, log)
    for i in range(4):
        np.testing.assert_array_equal(
            sc.tips[:, i], np.column_stack([table.column(f"tip{i}_{a}").to_numpy()
                                            for a in "xyz"]))
        np.testing.assert_array_equal(sc.torque_el[:, i], table.column(f"torque_el{i}").to_numpy())
    # booms 1 and 2 let go and move; 0 and 3 hold throughout
    assert sc.attached[:, [0, 3]].all() and not sc.attached[:, 1].all()
    assert not sc.attached[:, 2].all()
    # static geometry from the resolved scenario
    terrain = scenario.world.surface()
    assert sc.faces.shape == terrain.faces.shape == (5194, 3)
    np.testing.assert_array_equal(sc.vertices, terrain.vertices)
    assert sc.anchors.shape == (32, 3) and sc.body_size == (0.3, 0.2, 0.2)
    np.testing.assert_array_equal(sc.shoulders, [b.shoulder for b in scenario.robot.booms])
    assert [w["kind"] for w in sc.waypoints] == ["body", "end_effector", "end_effector"]
    np.testing.assert_allclose(sc.nominal, [[2, 0, 0, 1, 0, 0, 0], [2.5, 0, 0, 1, 0, 0, 0]])
    # the factors of safety and grip margins are the log's, the least is the logged least
    assert sc.fos_logged and sc.fos.shape == sc.grip_margin.shape == (sc.n_frames, 4)
    for i in range(4):
        np.testing.assert_array_equal(sc.fos[:, i], table.column(f"fos{i}").to_numpy())
        np.testing.assert_array_equal(sc.grip_margin[:, i],
                                      table.column(f"grip_margin{i}").to_numpy())
    np.testing.assert_array_equal(sc.least_fos(), table.column("fos").to_numpy())
    assert np.isfinite(sc.least_fos()).any()  # a loaded robot


def test_3d_geometry_of_a_frame(scene3):
    sc = scene3
    k = sc.n_frames // 2
    R = quat_to_matrix(sc.body[k, 3:7])
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(sc.base_points(k), sc.body[k, :3] + sc.shoulders @ R.T)
    corners = sc.box_corners(k)
    local = (corners - sc.body[k, :3]) @ R  # back in the body frame: the box's half sizes
    np.testing.assert_allclose(np.abs(local), np.broadcast_to([0.15, 0.1, 0.1], (8, 3)),
                               atol=1e-12)
    # anchored tips are on their anchors
    grip = sc.attached[k]
    d = np.min(np.linalg.norm(sc.tips[k][grip][:, None] - sc.anchors[None], axis=2), axis=1)
    assert np.all(d < 1e-6)
    lo, hi = sc.bounds()
    assert np.all(lo <= sc.body[:, :3].min(axis=0)) and np.all(hi >= sc.body[:, :3].max(axis=0))


def test_3d_decimation(scene3):
    small = scene3.decimate(10)
    assert isinstance(small, Scene) and small.n_frames <= scene3.duration * 10 + 5
    assert small.torque_el.shape == (small.n_frames, 4) and small.faces is scene3.faces
    for w in scene3.waypoints:
        assert w["start"] in set(small.t.tolist())


def test_3d_planned_scenario(module3_run, tmp_path):
    sc = load_scene("module")  # a built-in 3D scenario: its stances
    assert isinstance(sc, Scene) and sc.kind == "plan" and sc.n_frames == 21
    for k in range(sc.n_frames):
        d = np.min(np.linalg.norm(sc.tips[k][:, None] - sc.anchors[None], axis=2), axis=1)
        assert np.all(d < 1e-12) and sc.attached[k].all()
    np.testing.assert_allclose(sc.body[6, 3:], [0.980066578, 0, 0, 0.198669331])
    np.testing.assert_allclose(sc.body[7, 3:], sc.body[6, 3:])  # an end-effector move keeps it
    folder = tmp_path / "plan"
    folder.mkdir()
    (folder / "scenario.toml").write_text((module3_run / "scenario.toml").read_text())
    plan = load_scene(folder)
    assert plan.kind == "plan" and plan.n_frames == 4


@pytest.mark.parametrize("how", ["truncated parquet", "no z column", "metrics of another run",
                                 "broken scenario"])
def test_broken_3d_folder_is_refused(module3_copy, how):
    if how == "truncated parquet":
        p = module3_copy / "trajectory.parquet"
        p.write_bytes(p.read_bytes()[:5000])
    elif how == "no z column":
        p = module3_copy / "trajectory.parquet"
        table = pq.read_table(p)
        pq.write_table(table.drop(["tip2_z"]), p)
    elif how == "metrics of another run":
        m = json.loads((module3_copy / "metrics.json").read_text())
        m["sim_time"] += 30.0
        (module3_copy / "metrics.json").write_text(json.dumps(m))
    else:
        p = module3_copy / "scenario.toml"
        p.write_text(p.read_text().replace("body_mass = 30.0", "body_mass = -1.0"))
    with pytest.raises(InputError) as exc:
        load_scene(module3_copy)
    assert "\n" not in str(exc.value)
    if how == "no z column":
        assert "tip2_z" in str(exc.value)


def _lava_tube():
    from reachbot.model.terrain import lava_tube

    return lava_tube(radius=5.0, length=20.0, roughness=0.3, seed=0, resolution=0.5)


def test_simplify_mesh_keeps_shape_and_winding():
    terrain = _lava_tube()
    v, f = simplify_mesh(terrain.vertices, terrain.faces, 1000)
    assert 200 < len(f) <= 1000 and f.max() < len(v)
    lo, hi = terrain.bounds
    assert np.all(v >= lo - 1e-9) and np.all(v <= hi + 1e-9)
    # each simplified face faces the same way as the original surface near it
    tri = v[f]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    c = terrain.triangles.mean(axis=1)
    nearest = np.argmin(np.linalg.norm(tri.mean(axis=1)[:, None] - c[None], axis=2), axis=1)
    assert np.median(np.einsum("ij,ij->i", n, terrain.normals[nearest])) > 0.9
    same_v, same_f = simplify_mesh(terrain.vertices, terrain.faces, 10 ** 6)
    assert len(same_f) == len(terrain.faces) and np.array_equal(same_v, terrain.vertices)


# --- the viewer, the HTML file, the video -----------------------------------------------------

def test_3d_viewer_state(scene3, module3_run):
    from reachbot.replay.viewer import Replay, panel_markdown

    from reachbot.replay import style

    k = scene3.n_frames // 2
    text = panel_markdown(scene3, k)
    assert "az. N m / 2.5" in text and "force N / 5" in text and text.count("| closed |") >= 3
    rows = [line.split("|")[1:-1] for line in text.splitlines() if line.startswith("| 0 ")
            or line.startswith(("| 1 ", "| 2 ", "| 3 "))]
    assert len(rows) == 4
    for i, row in enumerate(rows):  # each boom's factor of safety and grip margin, as logged
        fos, margin = row[-2].strip(), row[-1].strip()
        expected = scene3.fos[k, i]
        assert fos == ("inf" if np.isinf(expected) else f"{expected:.2f}")
        assert margin == ("-" if np.isnan(scene3.grip_margin[k, i])
                          else f"{scene3.grip_margin[k, i]:.1f}")
    least = scene3.least_fos()[k]
    assert f"**least factor of safety** {least:.2f} (boom {int(np.argmin(scene3.fos[k]))})" in text
    replay = Replay(scene3, port=free_port()).start()
    try:
        replay.seek(30.0)
        k = replay.frame
        sc = replay.scene
        assert abs(sc.t[k] - 30.0) < 0.03
        np.testing.assert_allclose(replay.h_body.position, sc.body[k, :3])
        q = sc.body[k, 3:] / np.linalg.norm(sc.body[k, 3:])
        np.testing.assert_allclose(replay.h_body.wxyz, q)
        pts = np.asarray(replay.h_booms.points)
        np.testing.assert_allclose(pts[:, 0], sc.base_points(k), atol=1e-6)  # shoulders
        np.testing.assert_allclose(pts[:, 1], sc.tips[k], atol=1e-6)  # to tips
        assert len(replay.h_grips) == 4 and replay.g_mode.options == ("load", "fos")
        assert np.asarray(replay.h_terrain.faces).shape == (5194, 3)
        by_load = np.asarray(replay.h_booms.colors)[:, 0].tolist()
        peak = largest_load(module3_run)  # full colour at the run's largest load
        assert by_load == [list(style.load_color(float(sc.tension[k, i]), peak))
                           for i in range(4)]
        replay.g_mode.value = "fos"  # coloured by factor of safety
        by_fos = np.asarray(replay.h_booms.colors)[:, 0].tolist()
        assert by_fos == [list(style.fos_color(float(sc.fos[k, i]))) for i in range(4)]
        assert by_fos != by_load
    finally:
        replay.stop()


def _scene_data(text: str) -> dict:
    m = re.search(r'<script id="scene-data" type="application/json">(.*?)</script>', text, re.S)
    return json.loads(m.group(1))


def test_3d_export_html_holds_the_mesh(module3_run, tmp_path):
    out = tmp_path / "replay3.html"
    proc = reachbot("export-html", module3_run, "-o", out)
    assert proc.returncode == 0, proc.stderr
    size = out.stat().st_size
    assert size < 10 * 1024 * 1024, size
    text = out.read_text()
    assert "http://" not in text and "https://" not in text and "<script src" not in text
    data = _scene_data(text)
    assert data["dimension"] == 3 and data["n_booms"] == 4
    terrain = load_scenario(module3_run / "scenario.toml").world.surface()
    mesh = data["mesh"]
    faces = np.frombuffer(base64.b64decode(mesh["faces"]), "<u4").reshape(-1, 3)
    verts = np.frombuffer(base64.b64decode(mesh["vertices"]), "<f4").reshape(-1, 3)
    assert mesh["n_faces"] == len(faces) == len(terrain.faces)
    np.testing.assert_array_equal(faces, terrain.faces)
    np.testing.assert_allclose(verts, terrain.vertices, atol=1e-5)
    # the body pose channels decode to the log (16-bit quantisation)
    sc = load_scene(module3_run).decimate(H.DEFAULT_FPS)
    assert data["n"] == sc.n_frames
    for j, name in enumerate(POSE):
        c = data["channels"][name]
        codes = np.frombuffer(base64.b64decode(c["data"]), "<i2").astype(float)
        values = c["min"] + (codes + 32767) * c["step"]
        np.testing.assert_allclose(values, sc.body[:, j], atol=c["step"])
    print(f"module3 replay.html: {size / 1e6:.2f} MB; {proc.stderr.strip()}")


def test_3d_html_mesh_is_bounded():
    terrain = _lava_tube()
    mesh = H.mesh_payload(terrain.vertices, terrain.faces, max_faces=2000)
    assert 0 < mesh["n_faces"] <= 2000
    assert len(base64.b64decode(mesh["faces"])) == 12 * mesh["n_faces"]


def test_3d_animate_mp4(module3_run, scene3, tmp_path):
    import imageio.v3 as iio

    from reachbot.replay.video import frame_times

    out = tmp_path / "run3.mp4"
    proc = reachbot("animate", module3_run, "-o", out, "--fps", "10", "--speed", "40", "-q")
    assert proc.returncode == 0, proc.stderr
    expected = len(frame_times(scene3, 10, 40))
    frames = iio.imread(out, plugin="FFMPEG", index=None)
    assert frames.shape == (expected, 720, 1280, 3)
    assert np.mean(np.any(frames[0] != frames[-1], axis=2)) > 0.001  # the robot moved
    # coloured by factor of safety: other boom colours, the same frame count
    fos = tmp_path / "fos3.mp4"
    proc = reachbot("animate", module3_run, "-o", fos, "--fps", "10", "--speed", "40", "-q",
                    "--color", "fos")
    assert proc.returncode == 0, proc.stderr
    assert iio.imread(fos, plugin="FFMPEG", index=None).shape == frames.shape


def test_older_3d_run_without_fos(module3_copy, tmp_path):
    """A 3D run folder of an older version (no fos columns): the replays say the factor of
    safety was not logged, and refuse to colour by it."""
    from reachbot.replay.video import write_video
    from reachbot.replay.viewer import panel_markdown

    p = module3_copy / "trajectory.parquet"
    table = pq.read_table(p)
    pq.write_table(table.select([c for c in table.column_names if not c.startswith("fos")]), p)
    sc = load_scene(module3_copy)
    assert not sc.fos_logged and np.isnan(sc.fos).all() and np.isnan(sc.least_fos()).all()
    assert np.isfinite(sc.tension).any()  # the loads are still there
    text = panel_markdown(sc, sc.n_frames // 2)
    assert "**least factor of safety** not logged" in text and "| n/a |" in text
    data = H.payload(sc.decimate(H.DEFAULT_FPS))
    assert data["fos_logged"] is False and not any(k.startswith("fos") for k in data["channels"])
    with pytest.raises(InputError, match="--color"):
        write_video(sc, tmp_path / "fos.mp4", mode="fos")
    assert not list(tmp_path.glob("*fos*"))
    proc = reachbot("animate", module3_copy, "-o", tmp_path / "old.mp4", "--color", "fos", "-q")
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1


def test_3d_video_frame_shows_the_body(scene3):
    from reachbot.replay import style
    from reachbot.replay.video import FrameRenderer

    r = FrameRenderer(scene3, (640, 368))
    assert r.faces_drawn > 100
    k = scene3.n_frames // 2
    img = r.render(k).astype(int)
    x, y = (v / 2 for v in r.px(*scene3.body[k, :3]))  # drawn at twice the size, halved
    patch = img[int(y) - 8:int(y) + 9, int(x) - 8:int(x) + 9]
    shades = np.abs(patch - np.array(style.BODY)).max(axis=2) <= 60
    assert shades.sum() >= 10, "no body colour where the body is"


# --- a planar folder is the same scene at z = 0 ------------------------------------------------

def test_planar_run_is_a_scene_at_z0(short_run):
    """A planar run: z = 0, the heading as a yaw quaternion, shoulders where the planar
    kinematics puts them; the same page data and the same renderer as a 3D run."""
    from reachbot.model.kinematics import shoulder_position
    from reachbot.scenario.loader import load_scenario

    sc = load_scene(short_run)
    table = pq.read_table(short_run / "trajectory.parquet")
    assert type(sc) is Scene and sc.dimension == 2 and sc.n_booms == 4
    assert sc.body.shape == (sc.n_frames, 7) and sc.tips.shape == (sc.n_frames, 4, 3)
    assert np.all(sc.body[:, 2] == 0) and np.all(sc.tips[:, :, 2] == 0)
    np.testing.assert_allclose(np.linalg.norm(sc.body[:, 3:7], axis=1), 1.0, atol=1e-12)
    phi = table.column("body_phi").to_numpy()
    corners = load_scenario(short_run / "scenario.toml").robot.shoulders()
    for k in np.linspace(0, sc.n_frames - 1, 7).astype(int):
        x, y = sc.body[k, :2]
        expected = [shoulder_position(x, y, phi[k], cx, cy) for cx, cy in corners]
        np.testing.assert_allclose(sc.base_points(k)[:, :2], expected, atol=1e-12)
        assert abs(np.angle(np.exp(1j * (sc.heading(k) - phi[k])))) < 1e-12
    planar = H.payload(sc.decimate(H.DEFAULT_FPS))
    spatial = H.payload(load_scene(DATA / "short.toml"))
    assert set(planar) == set(spatial) and planar["dimension"] == 2
    assert planar["mesh"]["n_faces"] == 0 and len(planar["walls"]) == 2
    assert planar["channels"]["body_z"] == {"fill": 0.0}  # a constant channel costs nothing
