"""3D terrain (reachbot.model.terrain): generators, anchors, closest points, mesh files.

Expected values come from the geometry the generators promise (a tube of radius R +- roughness
around the x axis, a closed cylinder), from trimesh (watertightness, signed volume, the
triangles of a file it wrote) and from counting.
"""

import math
import os
import signal
import socket
import sys
import warnings

import numpy as np
import pytest
import trimesh

from reachbot.errors import InputError, LimitError
from reachbot.model.mesh import segments_hit
from reachbot.model import terrain as T


@pytest.fixture(scope="module")
def tube():
    return T.lava_tube(radius=5.0, length=20.0, roughness=0.3, seed=0, resolution=0.5)


@pytest.fixture(scope="module")
def cabin():
    return T.module(diameter=4.2, length=8.0, resolution=0.25)


def radial(p):
    return np.hypot(p[..., 1], p[..., 2])


# --- generators ---------------------------------------------------------------------------------
def test_lava_tube_shape(tube):
    v = tube.vertices
    assert tube.kind == "lava_tube"
    assert v[:, 0].min() == 0.0 and v[:, 0].max() == 20.0
    r = radial(v)
    assert np.all(np.abs(r - 5.0) <= 1.02 * 0.3)
    assert np.abs(r - 5.0).max() > 0.9 * 0.3  # the roughness is there, near its amplitude
    assert abs(np.mean(v[:, 1])) < 0.1 and abs(np.mean(v[:, 2])) < 0.1  # centred on the axis
    # resolution: 63 around, 40 bands, edges about 0.5 m
    assert len(tube.faces) == 2 * 63 * 40
    edges = np.linalg.norm(tube.triangles[:, 1] - tube.triangles[:, 0], axis=1)
    assert np.all((edges > 0.4) & (edges < 0.6))
    # open ends: not watertight; the surface is a tube's area
    mesh = tube.to_trimesh()
    assert not mesh.is_watertight
    assert tube.area == pytest.approx(2 * math.pi * 5.0 * 20.0, rel=0.03)


def test_lava_tube_normals_point_to_the_axis(tube):
    centres = tube.triangles.mean(axis=1)
    outward = centres * [0.0, 1.0, 1.0]
    outward /= np.linalg.norm(outward, axis=1)[:, None]
    assert np.all(np.einsum("ij,ij->i", tube.normals, outward) < -0.7)
    np.testing.assert_allclose(np.linalg.norm(tube.normals, axis=1), 1.0, atol=1e-12)
    # trimesh agrees with the winding
    np.testing.assert_allclose(tube.to_trimesh().face_normals, tube.normals, atol=1e-9)


def test_smooth_tube_is_a_cylinder():
    smooth = T.lava_tube(radius=2.0, length=3.0, roughness=0.0, resolution=0.3)
    np.testing.assert_allclose(radial(smooth.vertices), 2.0, rtol=0, atol=1e-12)


def test_tube_seeds():
    a = T.lava_tube(seed=1)
    b = T.lava_tube(seed=1)
    c = T.lava_tube(seed=2)
    assert a.vertices.tobytes() == b.vertices.tobytes()
    assert a.faces.tobytes() == b.faces.tobytes()
    assert np.abs(a.vertices - c.vertices).max() > 0.05
    # the same cave at any resolution: the coarse vertices are every other fine one
    fine = T.lava_tube(seed=1, resolution=0.25)  # 126 around, 80 bands
    fine_v = fine.vertices.reshape(81, 126, 3)[::2, ::2]
    np.testing.assert_allclose(fine_v.reshape(-1, 3), a.vertices, rtol=0, atol=1e-12)


def test_tube_floor():
    t = T.lava_tube(radius=3.0, length=6.0, roughness=0.2, seed=3, resolution=0.4, floor=-2.0)
    assert t.vertices[:, 2].min() == -2.0
    flat = np.all(np.isclose(t.triangles[:, :, 2], -2.0, atol=0), axis=1)
    assert flat.sum() > 20
    np.testing.assert_allclose(t.normals[flat], [[0.0, 0.0, 1.0]] * int(flat.sum()), atol=1e-12)
    pts, nrm = T.sample_anchors(t, 50, seed=0, region=((-np.inf, -np.inf, -np.inf),
                                                         (np.inf, np.inf, -1.999)))
    assert np.all(pts[:, 2] <= -1.999) and np.allclose(nrm, [0, 0, 1])


def test_module_is_a_closed_cylinder_seen_from_inside(cabin):
    mesh = cabin.to_trimesh()
    assert cabin.kind == "module"
    assert mesh.is_watertight
    # inward normals: trimesh's signed volume is negative, the inscribed prism's
    n = 53  # ceil(pi 4.2 / 0.25)
    prism = 0.5 * n * 2.1**2 * math.sin(2 * math.pi / n) * 8.0
    assert mesh.volume == pytest.approx(-prism, rel=1e-9)
    assert np.allclose(cabin.bounds, [[0, -2.1, -2.1], [8, 2.1, 2.1]], atol=1e-2)
    centres = cabin.triangles.mean(axis=1)
    cap0 = np.isclose(centres[:, 0], 0.0)
    cap1 = np.isclose(centres[:, 0], 8.0)
    wall = ~(cap0 | cap1)
    assert np.allclose(cabin.normals[cap0], [1, 0, 0]) and np.allclose(cabin.normals[cap1],
                                                                         [-1, 0, 0])
    outward = centres[wall] * [0, 1, 1] / radial(centres[wall])[:, None]
    assert np.all(np.einsum("ij,ij->i", cabin.normals[wall], outward) < -0.99)


def test_build_terrain_dispatch():
    assert T.build_terrain("module", diameter=2.0, length=3.0, resolution=0.5).kind == "module"
    t = T.build_terrain("lava_tube", radius=2.0, length=2.0, resolution=0.5, seed=4)
    assert t.vertices.tobytes() == T.lava_tube(radius=2.0, length=2.0, resolution=0.5,
                                               seed=4).vertices.tobytes()
    for kind, size, field in [("cave", {}, "kind"), ("module", {"radius": 2.0}, "radius"),
                              ("lava_tube", {"radius": -1.0}, "radius"),
                              ("lava_tube", {"roughness": 3.0}, "roughness"),
                              ("lava_tube", {"seed": 1.5}, "seed"),
                              ("lava_tube", {"floor": 1.0}, "floor"),
                              ("module", {"length": math.nan}, "length"),
                              ("module", {"resolution": True}, "resolution")]:
        with pytest.raises(InputError) as err:
            T.build_terrain(kind, **size)
        assert err.value.field == field and "\n" not in str(err.value)


def test_face_limit_of_generators():
    with pytest.raises(LimitError, match="resolution: .* more than the limit of 200,000"):
        T.lava_tube(resolution=0.05)
    with pytest.raises(LimitError):
        T.module(resolution=1e-300)  # refused before any array is sized


def test_terrain_is_frozen_and_validated(tube):
    with pytest.raises(AttributeError):
        tube.kind = "x"
    with pytest.raises(ValueError):
        tube.triangles[0, 0, 0] = 1.0
    v = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 0]])
    bad = [(v, [[0, 1, 4]], "faces"), (v, np.zeros((0, 3), int), "faces"),
           (v, [[0, 1, 3]], "faces"),  # collinear: zero area
           (v[:, :2], [[0, 1, 2]], "vertices"), (v * np.nan, [[0, 1, 2]], "vertices"),
           (v, [[0.0, 1.0, 2.0]], "faces")]
    for vertices, faces, field in bad:
        with pytest.raises(InputError) as err:
            T.Terrain(vertices, np.asarray(faces))
        assert err.value.field == field and "\n" not in str(err.value)
    assert "1 faces" in repr(T.Terrain(v, np.array([[0, 1, 2]])))


# --- anchors and closest points -----------------------------------------------------------------
@pytest.mark.parametrize("name", ["tube", "cabin"])
def test_anchors_lie_on_the_surface_facing_inward(name, request):
    terrain = request.getfixturevalue(name)
    pts, nrm = T.sample_anchors(terrain, 2000, seed=7)
    assert pts.shape == nrm.shape == (2000, 3)
    closest, dist, normal = T.closest_points(terrain, pts)
    assert dist.max() < 1e-9
    np.testing.assert_allclose(closest, pts, atol=1e-9)
    # each anchor's normal is its face's (a nearest face at an edge may be the neighbour)
    assert np.mean(np.einsum("ij,ij->i", normal, nrm) > 1 - 1e-12) > 0.99
    # inward: towards the axis on the wall, into the module on the caps
    wall = (pts[:, 0] > 1e-9) & (pts[:, 0] < terrain.bounds[1, 0] - 1e-9)
    assert np.all(np.einsum("ij,ij->i", nrm[wall], pts[wall] * [0, 1, 1]) < 0)
    assert np.all(nrm[~wall, 0] * (terrain.bounds[1, 0] / 2 - pts[~wall, 0]) > 0)
    # from the axis every anchor on the convex module is in sight; on the tube nearly all
    shoulders = pts * [1, 0, 0] + [0, 0.1, 0]
    clear = segments_hit(shoulders, pts, *terrain.accel, 1e-3) == -1
    assert clear.mean() == 1.0 if name == "cabin" else clear.mean() > 0.95


def test_anchors_are_area_weighted(cabin):
    """The share of anchors on the caps is the caps' share of the area (4 sigma)."""
    n = 20_000
    pts, _ = T.sample_anchors(cabin, n, seed=1)
    on_caps = np.mean(np.isclose(pts[:, 0], 0.0) | np.isclose(pts[:, 0], 8.0))
    centres = cabin.triangles.mean(axis=1)
    share = cabin.areas[np.isclose(centres[:, 0], 0) | np.isclose(centres[:, 0], 8)].sum()
    share /= cabin.area
    assert abs(on_caps - share) < 4 * math.sqrt(share * (1 - share) / n)
    # uniform along the wall too: as many in each half
    wall = pts[~np.isclose(pts[:, 0], 0.0) & ~np.isclose(pts[:, 0], 8.0)]
    half = np.mean(wall[:, 0] < 4.0)
    assert abs(half - 0.5) < 4 * math.sqrt(0.25 / len(wall))


def test_anchor_seeds_and_regions(tube):
    a = T.sample_anchors(tube, 100, seed=3)
    b = T.sample_anchors(tube, 100, seed=3)
    c = T.sample_anchors(tube, 100, seed=4)
    assert a[0].tobytes() == b[0].tobytes() and a[1].tobytes() == b[1].tobytes()
    assert not np.allclose(a[0], c[0])
    box = ((5.0, -10.0, 2.5), (7.0, 10.0, 10.0))  # the ceiling of two metres of tube
    pts, nrm = T.sample_anchors(tube, 300, seed=0, region=box)
    assert pts.shape == (300, 3)
    assert np.all((pts >= box[0]) & (pts <= box[1]))
    assert np.all(nrm[:, 2] < 0)  # the ceiling faces down
    assert T.sample_anchors(tube, 0, seed=0)[0].shape == (0, 3)
    for kwargs, field in [({"region": ((30, 0, 0), (31, 1, 1))}, "region"),
                          ({"region": ((1, 0, 0), (0, 1, 1))}, "region"),
                          ({"region": "box"}, "region"), ({"count": -1}, "count"),
                          ({"count": 10**7}, "count"), ({"seed": -2}, "seed")]:
        args = {"count": 10, "seed": 0, **kwargs}
        with pytest.raises(InputError) as err:
            T.sample_anchors(tube, **args)
        assert err.value.field == field and "\n" not in str(err.value)


def test_closest_points_off_the_surface(cabin):
    """Points inside the module: the nearest wall at the apothem's distance or less."""
    pts = np.array([[4.0, 0.0, 0.0], [4.0, 1.0, 0.0], [0.5, 0.0, 0.3], [-2.0, 0.0, 0.0]])
    closest, dist, normal = T.closest_points(cabin, pts)
    apothem = 2.1 * math.cos(math.pi / 53)
    assert apothem - 1e-12 <= dist[0] <= 2.1
    assert apothem - 1.0 - 1e-12 <= dist[1] <= 1.1 and normal[1, 1] < -0.99
    assert dist[2] == pytest.approx(0.5) and np.allclose(normal[2], [1, 0, 0])
    assert dist[3] == pytest.approx(2.0) and np.allclose(closest[3], [0, 0, 0])
    for bad in (np.zeros((3, 2)), [[np.nan, 0, 0]], "abc"):
        with pytest.raises(InputError) as err:
            T.closest_points(cabin, bad)
        assert err.value.field == "points"


# --- mesh files ---------------------------------------------------------------------------------
@pytest.mark.parametrize("ext", ["stl", "obj", "ply"])
def test_mesh_file_round_trip(tmp_path, ext):
    solid = trimesh.creation.cylinder(radius=1.5, height=4.0, sections=24)
    path = tmp_path / f"cylinder.{ext}"
    solid.export(path)
    loaded = T.load_mesh(path)
    assert loaded.kind == "mesh" and len(loaded.faces) == len(solid.faces)

    def canonical(tri):  # triangles as sets, whatever the order the format keeps
        c = np.round(tri.mean(axis=1), 5)
        return c[np.lexsort(c.T)]

    np.testing.assert_allclose(canonical(loaded.triangles), canonical(solid.triangles),
                               atol=1e-5)
    assert loaded.area == pytest.approx(solid.area, rel=1e-6)
    # as given, the solid's normals point out of it; flipped, into it
    centres = loaded.triangles.mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", loaded.normals, centres) > 0)
    inside = T.load_mesh(path, flip=True)
    np.testing.assert_allclose(inside.normals, -loaded.normals, atol=1e-12)
    assert inside.to_trimesh().volume == pytest.approx(-solid.volume, rel=1e-5)


def one_line_error(path, exc=InputError, **kwargs):
    with pytest.raises(exc) as err:
        T.load_mesh(path, **kwargs)
    message = str(err.value)
    assert err.value.field == "path"
    assert "\n" not in message and "\r" not in message
    return message


def test_load_mesh_errors(tmp_path, monkeypatch):
    assert "No such file" in one_line_error(tmp_path / "missing.stl")
    (tmp_path / "folder.stl").mkdir()
    assert "is a directory" in one_line_error(tmp_path / "folder.stl")
    (tmp_path / "empty.stl").write_bytes(b"")
    assert "is empty" in one_line_error(tmp_path / "empty.stl")
    (tmp_path / "mesh.txt").write_text("v 0 0 0\n")
    assert "unsupported format" in one_line_error(tmp_path / "mesh.txt")
    (tmp_path / "junk.stl").write_bytes(b"\x00\x01 not a mesh\n\x7f" * 50)
    assert "no triangles" in one_line_error(tmp_path / "junk.stl")
    (tmp_path / "junk.ply").write_bytes(b"\x00\x01 not a mesh\n\x7f" * 50)
    assert "cannot be read as PLY" in one_line_error(tmp_path / "junk.ply")
    (tmp_path / "junk.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n")
    msg = one_line_error(tmp_path / "junk.obj")
    assert "cannot be read" in msg or "does not exist" in msg
    (tmp_path / "nan.obj").write_text("v 0 0 0\nv 1 0 nan\nv 0 1 0\nf 1 2 3\n")
    assert "non-finite" in one_line_error(tmp_path / "nan.obj")
    (tmp_path / "far.obj").write_text("v 0 0 0\nv 1e308 0 0\nv 0 1e308 0\nf 1 2 3\n")
    far_stl = ("solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1e308 0 0\n"
               "vertex 0 1e308 0\nendloop\nendfacet\nendsolid\n")
    (tmp_path / "far.stl").write_text(far_stl)
    with warnings.catch_warnings():
        warnings.simplefilter("error")                   # no overflow warning on the way
        for name in ("far.obj", "far.stl"):
            assert "vertex 1 at [1e+308, 0.0, 0.0]" in one_line_error(tmp_path / name)
    (tmp_path / "flat.obj").write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\nf 3 2 1\n")
    assert "degenerate" in one_line_error(tmp_path / "flat.obj")
    (tmp_path / "nofaces.obj").write_text("v 0 0 0\nv 1 0 0\n")
    assert "no triangles" in one_line_error(tmp_path / "nofaces.obj")
    # a name with a line break is still shown on one line
    odd = tmp_path / "two\nlines.stl"
    odd.write_bytes(b"")
    one_line_error(odd)

    # the limits, made small: file bytes, then triangles (counted before and after parsing)
    solid = trimesh.creation.cylinder(radius=1.0, height=1.0, sections=16)
    n = len(solid.faces)
    for ext in ("stl", "obj", "ply"):
        solid.export(tmp_path / f"c.{ext}")
    monkeypatch.setattr(T, "MAX_MESH_BYTES", 100)
    assert "larger than the limit of 100 bytes" in one_line_error(tmp_path / "c.stl", LimitError)
    monkeypatch.undo()
    monkeypatch.setattr(T, "MAX_FACES", 50)
    for ext in ("stl", "obj", "ply"):
        assert f"at least {n} triangles" in one_line_error(tmp_path / f"c.{ext}", LimitError)
    monkeypatch.setattr(T, "_least_faces", lambda data, suffix: 0)  # a count that misses
    assert f"holds {n} triangles" in one_line_error(tmp_path / "c.obj", LimitError)


def test_load_mesh_drops_degenerate_faces_and_keeps_order(tmp_path):
    (tmp_path / "m.obj").write_text(
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 0 0\nv 1 1 1\n"
        "f 1 2 3\nf 1 2 4\nf 2 5 3\n")  # the middle face is collinear
    t = T.load_mesh(tmp_path / "m.obj")
    assert len(t.faces) == 2
    np.testing.assert_allclose(t.normals[0], [0, 0, 1])
    np.testing.assert_allclose(t.triangles[1], [[1, 0, 0], [1, 1, 1], [0, 1, 0]])


# --- a mesh file opens only itself ----------------------------------------------------------
_OPENED: list = []


#: Where Python's imports and the libraries' own resources are (not the input's files).
_CODE = tuple(os.path.realpath(p) for p in {sys.prefix, sys.base_prefix, sys.exec_prefix,
                                               os.path.dirname(os.path.dirname(T.__file__))})


def _record_opens(event, args):
    if event == "open" and _OPENED and _OPENED[0] is not None:
        if not isinstance(args[0], (str, bytes, os.PathLike)):
            return                                 # a file descriptor, already opened
        name = os.fsdecode(args[0])
        if not os.path.realpath(name).startswith(_CODE):
            _OPENED.append(name)


def _opened_while(fn):
    """The files under test that ``fn()`` opens (by path), through Python's audit events."""
    if _record_opens not in _HOOKED:
        sys.addaudithook(_record_opens)
        _HOOKED.append(_record_opens)
    _OPENED[:] = [True]
    try:
        result = fn()
    finally:
        seen = _OPENED[1:]
        _OPENED[:] = [None]
    return result, seen


_HOOKED: list = []


@pytest.fixture
def alarm():
    """Fail a test that would hang (a FIFO opened for reading) instead of hanging the suite."""
    def on_alarm(signum, frame):
        raise TimeoutError("the mesh loader blocked")

    previous = signal.signal(signal.SIGALRM, on_alarm)
    signal.alarm(30)
    yield
    signal.alarm(0)
    signal.signal(signal.SIGALRM, previous)


def _obj_with_references(folder, target_mtl, texture):
    (folder / "mat.mtl").write_text(f"newmtl rock\nKd 0.5 0.5 0.5\nmap_Kd {texture}\n")
    (folder / "tex.png").write_bytes(b"\x89PNG\r\n\x1a\n")
    path = folder / "room.obj"
    path.write_text(f"mtllib {target_mtl}\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\n"
                    "usemtl rock\nf 1/1 2/2 3/3\n")
    return path


@pytest.mark.parametrize("kind", ["obj mtllib and texture", "obj mtllib names a FIFO",
                                  "obj mtllib names a file elsewhere", "ply texture file",
                                  "ply texture names a FIFO"])
def test_a_mesh_opens_only_the_file_the_scenario_names(tmp_path, kind, alarm):
    os.mkfifo(tmp_path / "pipe")
    if kind.startswith("obj"):
        mtl = {"obj mtllib and texture": "mat.mtl", "obj mtllib names a FIFO": "pipe",
               "obj mtllib names a file elsewhere": "/etc/passwd"}[kind]
        path = _obj_with_references(tmp_path, mtl, "tex.png")
    else:
        texture = "pipe" if "FIFO" in kind else "tex.png"
        (tmp_path / "tex.png").write_bytes(b"\x89PNG\r\n\x1a\n")
        path = tmp_path / "room.ply"
        path.write_text("ply\nformat ascii 1.0\ncomment TextureFile " + texture + "\n"
                        "element vertex 3\nproperty float x\nproperty float y\n"
                        "property float z\nelement face 1\nproperty list uchar int "
                        "vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
    terrain, opened = _opened_while(lambda: T.load_mesh(path))
    assert len(terrain.faces) == 1
    assert opened == [str(path)], opened


@pytest.mark.parametrize("kind", ["FIFO", "socket", "folder", "link to a device"])
def test_special_files_are_refused_before_reading(tmp_path, kind, alarm):
    path = tmp_path / "world.stl"
    if kind == "FIFO":
        os.mkfifo(path)
    elif kind == "socket":
        sock = socket.socket(socket.AF_UNIX)
        sock.bind(str(path))
    elif kind == "folder":
        path.mkdir()
    else:
        path.symlink_to("/dev/zero")
    words = {"FIFO": "is a FIFO", "link to a device": "is a device",
             "socket": "No such device or address",    # a socket cannot be opened as a file
             "folder": "is a directory"}[kind]
    assert words in one_line_error(path)
