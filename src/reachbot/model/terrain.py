"""The 3D world surface a spatial ReachBot climbs: a triangle mesh with the queries it needs.

Conventions
-----------
- World frame ``C_w``, z up, SI units (m).
- Orientation: every face is wound counter-clockwise seen from the *free space* (where the
  robot is), so its normal ``(v1 - v0) x (v2 - v0) / |...|`` points out of the rock, into the
  free space. For a lava tube or a module that is towards the inside (the axis).
- A :class:`Terrain` holds its vertices and faces and, computed once and read-only, everything
  the compiled queries of :mod:`reachbot.model.mesh` take: the triangle corners, unit normals,
  areas, per-face bounding boxes and a uniform grid of cells
  (:func:`reachbot.model.mesh.build_grid`). ``terrain.accel`` is the tuple ``(triangles,
  grid_origin, grid_cell, grid_dims, cell_start, cell_faces)`` in the order those functions
  take it::

      from reachbot.model.mesh import segment_hits
      hit = segment_hits(shoulder, grip, *terrain.accel, 0.005)   # -1: the boom is clear

Functions
---------
:func:`lava_tube` (a rough cylindrical cave along +x), :func:`module` (a space-station module:
a cylinder with end caps along +x), dispatched by :func:`build_terrain`; :func:`load_mesh` reads
a surface from an STL, OBJ or PLY file. :func:`sample_anchors` draws anchor points uniformly
over the surface, :func:`closest_points` finds the surface point nearest to given points.

Limits
------
MAX_MESH_BYTES = 64 MiB
    Mesh files are refused past this size before they are read. It admits the most verbose
    of the three formats at :data:`MAX_FACES`: an ASCII STL spends some 290 bytes a triangle
    (58 MB for 200,000, parsed in about 5 s). Before parsing, the triangles are counted from
    the raw bytes (binary STL header, ``endfacet``, OBJ ``f`` lines, PLY ``element face``), so
    that a file past :data:`MAX_FACES` is refused in milliseconds: trimesh takes about 3 s for
    an OBJ of 200,000 triangles (7 MiB), 1.5 s for a binary STL and 0.7 s for a binary PLY.
MAX_FACES = 200,000
    Triangles of any terrain (generated or loaded). At this size building the terrain takes
    about 1 s; it holds 50 MB of arrays (140 MB at the peak of the build). 10,000 segments
    take 25 ms against it, 15 ms against the 20,000 triangles of the default tube at
    ``resolution=0.25`` (edges of 0.25 m on a 5 m radius, already finer than a gripper needs).
MAX_SAMPLES = 1,000,000
    Points of one :func:`sample_anchors` or :func:`closest_points` call (a few tens of MB).
DEGENERATE_AREA = 1e-12
    A face whose area is below this fraction of the square of the mesh's bounding-box diagonal
    has no usable normal and is degenerate: :func:`load_mesh` drops such faces (and refuses a
    mesh that has nothing else), :class:`Terrain` refuses them.
"""

from __future__ import annotations

import inspect
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from reachbot.errors import InputError, LimitError
from reachbot.model import mesh as _mesh
from reachbot.scenario.limits import COORD_MAX, show

MAX_MESH_BYTES = 64 << 20
MAX_FACES = 200_000
MAX_SAMPLES = 1_000_000
DEGENERATE_AREA = 1e-12
#: File formats :func:`load_mesh` reads (by suffix, case-insensitive).
MESH_FORMATS = (".stl", ".obj", ".ply")

#: Modes of the lava tube's radius perturbation: ``cos(m theta + a) cos(pi n x / L + b)`` for
#: ``m < _TUBE_MODES[0]``, ``n < _TUBE_MODES[1]`` (the constant mode excluded).
_TUBE_MODES = (5, 4)


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False, repr=False)
class Terrain:
    """A triangle-mesh surface in ``C_w`` (z up, m), faces wound to face the free space.

    Parameters
    ----------
    vertices : numpy.ndarray, shape (V, 3)
        Vertex positions, m; finite.
    faces : numpy.ndarray, shape (F, 3)
        Vertex indices of each triangle, wound counter-clockwise seen from the free space;
        ``1 <= F <=`` :data:`MAX_FACES`, no degenerate face.
    kind : str
        Where the surface came from: ``"lava_tube"``, ``"module"``, ``"mesh"`` (a file) ...

    Attributes
    ----------
    triangles : numpy.ndarray, shape (F, 3, 3)
        ``vertices[faces]``: corner ``k`` of face ``f`` is ``triangles[f, k]``, m.
    normals : numpy.ndarray, shape (F, 3)
        Unit face normals, into the free space.
    areas : numpy.ndarray, shape (F,)
        Face areas, m^2.
    face_lo, face_hi : numpy.ndarray, shape (F, 3)
        Per-face axis-aligned bounding boxes, m.
    grid_origin, grid_cell, grid_dims, cell_start, cell_faces
        The uniform grid of :func:`reachbot.model.mesh.build_grid`.

    Every array is a read-only C-contiguous copy (``float64`` positions, ``int64`` indices).
    """

    vertices: np.ndarray
    faces: np.ndarray
    kind: str = "mesh"
    triangles: np.ndarray = field(init=False)
    normals: np.ndarray = field(init=False)
    areas: np.ndarray = field(init=False)
    face_lo: np.ndarray = field(init=False)
    face_hi: np.ndarray = field(init=False)
    grid_origin: np.ndarray = field(init=False)
    grid_cell: float = field(init=False)
    grid_dims: np.ndarray = field(init=False)
    cell_start: np.ndarray = field(init=False)
    cell_faces: np.ndarray = field(init=False)

    def __post_init__(self):
        put = lambda name, value: object.__setattr__(self, name, value)  # noqa: E731 (frozen)
        try:
            v = np.array(self.vertices, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise InputError("vertices", f"not an array of numbers ({exc})") from None
        if v.ndim != 2 or v.shape[1] != 3:
            raise InputError("vertices", f"shape {v.shape}, expected (V, 3)")
        problem = vertex_problem(v)
        if problem:
            raise InputError("vertices", problem)
        f = np.asarray(self.faces)
        if f.ndim != 2 or f.shape[1] != 3:
            raise InputError("faces", f"shape {f.shape}, expected (F, 3)")
        if len(f) == 0:
            raise InputError("faces", "no triangles")
        if len(f) > MAX_FACES:
            raise LimitError("faces", f"{len(f):,} triangles, more than the limit of "
                                      f"{MAX_FACES:,}")
        if f.dtype.kind not in "iu":
            raise InputError("faces", f"indices of type {f.dtype}, expected integers")
        if f.min() < 0 or f.max() >= len(v):
            raise InputError("faces", f"vertex index out of range 0..{len(v) - 1}")
        f = f.astype(np.int64)
        tri = v[f]
        cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        twice = np.sqrt(np.einsum("ij,ij->i", cross, cross))
        bad = _degenerate(tri, 0.5 * twice)
        if bad.any():
            raise InputError("faces", f"{int(bad.sum()):,} of {len(f):,} triangles are "
                                      f"degenerate (zero area), the first is face "
                                      f"{int(np.argmax(bad))}")
        put("vertices", _readonly(v))
        put("faces", _readonly(f))
        put("kind", str(self.kind))
        put("triangles", _readonly(tri))
        put("normals", _readonly(cross / twice[:, None]))
        put("areas", _readonly(0.5 * twice))
        put("face_lo", _readonly(tri.min(axis=1)))
        put("face_hi", _readonly(tri.max(axis=1)))
        origin, cell, dims, cell_start, cell_faces = _mesh.build_grid(tri)
        put("grid_origin", _readonly(origin))
        put("grid_cell", float(cell))
        put("grid_dims", _readonly(dims))
        put("cell_start", _readonly(cell_start))
        put("cell_faces", _readonly(cell_faces))

    @property
    def accel(self) -> tuple:
        """``(triangles, grid_origin, grid_cell, grid_dims, cell_start, cell_faces)``: the
        arguments the queries of :mod:`reachbot.model.mesh` take after the points."""
        return (self.triangles, self.grid_origin, self.grid_cell, self.grid_dims,
                self.cell_start, self.cell_faces)

    @property
    def bounds(self) -> np.ndarray:
        """Axis-aligned bounding box ``[[x, y, z]_min, [x, y, z]_max]`` of the faces, m."""
        return np.stack([self.face_lo.min(axis=0), self.face_hi.max(axis=0)])

    @property
    def area(self) -> float:
        """Total surface area, m^2."""
        return float(self.areas.sum())

    def to_trimesh(self):
        """The surface as a :class:`trimesh.Trimesh` (copied, not processed: same vertices, faces
        and winding; trimesh's ``face_normals`` then point into the free space)."""
        import trimesh

        return trimesh.Trimesh(vertices=np.array(self.vertices), faces=np.array(self.faces),
                               process=False)

    def flipped(self) -> "Terrain":
        """The same surface with every face's winding, hence its normal, reversed."""
        return Terrain(self.vertices, self.faces[:, [0, 2, 1]], self.kind)

    def __repr__(self):
        lo, hi = self.bounds
        box = ", ".join(f"{a:.3g}..{b:.3g}" for a, b in zip(lo, hi))
        return (f"Terrain(kind={self.kind!r}, {len(self.faces):,} faces, "
                f"{len(self.vertices):,} vertices, box x,y,z {box} m)")


def vertex_problem(v: np.ndarray) -> str | None:
    """Why vertices (shape (V, 3), m) cannot make a terrain, or ``None``: a coordinate that is
    not finite, or beyond :data:`reachbot.scenario.limits.COORD_MAX` (1e6 m, the range of every
    position of a scenario; past it the areas and normals of the faces overflow)."""
    finite = np.isfinite(v).all(axis=1)
    if not finite.all():
        return (f"{int((~finite).sum()):,} vertices have non-finite coordinates (NaN or "
                f"infinity), the first is vertex {int(np.argmin(finite))}")
    far = (np.abs(v) > COORD_MAX).any(axis=1)
    if far.any():
        k = int(np.argmax(far))
        return (f"{int(far.sum()):,} vertices lie beyond {COORD_MAX:g} m, the first is vertex "
                f"{k} at {show([float(c) for c in v[k]])} (the limit of every position: "
                "reachbot.scenario.limits.COORD_MAX)")
    return None


def _degenerate(tri: np.ndarray, area: np.ndarray) -> np.ndarray:
    """Faces whose area is below :data:`DEGENERATE_AREA` of the squared bounding diagonal."""
    diag2 = float(np.sum((tri.max(axis=(0, 1)) - tri.min(axis=(0, 1))) ** 2))
    return ~(area > DEGENERATE_AREA * diag2)


# --- argument checks ----------------------------------------------------------------------------
def _number(name: str, value, *, positive: bool = True, allow_zero: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputError(name, f"{show(value)} is not a number")
    x = float(value)
    if not math.isfinite(x):
        raise InputError(name, f"{show(value)} is not finite")
    if positive and not (x > 0 or (allow_zero and x == 0)):
        raise InputError(name, f"{show(value)} must be {'>= 0' if allow_zero else '> 0'}")
    return x


def _seed(value) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise InputError("seed", f"{show(value)} is not a non-negative integer")
    return int(value)


def _face_budget(name: str, value: float, faces: float):
    if not faces <= MAX_FACES:
        raise LimitError(name, f"{show(value)} gives {faces:,.0f} triangles, more than the "
                               f"limit of {MAX_FACES:,}")


# --- generators ---------------------------------------------------------------------------------
def _ring_faces(n_rings: int, n_around: int, first: int = 0) -> np.ndarray:
    """Triangles between consecutive rings of a band of ``n_rings`` rings of ``n_around``
    vertices (vertex ``first + i * n_around + j``: ring i, angle j), closed around.

    Triangle ``(a, b, c)`` has edges ``b - a`` (to the next ring) and ``c - a`` (to the next
    angle), so for rings along +x at angles ``theta = 2 pi j / n_around`` from +y towards +z
    the normal ``x_hat x theta_hat = -r_hat`` points towards the axis.
    """
    i, j = np.meshgrid(np.arange(n_rings - 1), np.arange(n_around), indexing="ij")
    i, j = i.ravel(), j.ravel()
    jn = (j + 1) % n_around
    a = first + i * n_around + j
    b = first + (i + 1) * n_around + j
    c = first + i * n_around + jn
    d = first + (i + 1) * n_around + jn
    return np.concatenate([np.stack([a, b, c], axis=1), np.stack([b, d, c], axis=1)])


def lava_tube(radius: float = 5.0, length: float = 20.0, roughness: float = 0.3, seed: int = 0,
              resolution: float = 0.5, floor: float | None = None) -> Terrain:
    """A rough lava tube: a cave around the x axis from ``x = 0`` to ``x = length``, open ends.

    The wall is at distance ``r(theta, x) = radius + delta(theta, x)`` from the x axis, at angle
    ``theta`` from +y towards +z (the point ``(x, r cos theta, r sin theta)``). The roughness
    ``delta`` is a sum of low-order modes ``c cos(m theta + a) cos(pi n x / length + b)``
    (``m = 0..4``, ``n = 0..3``, without the constant mode), with ``c`` normal of standard
    deviation ``1 / (1 + m + n)`` and ``a, b`` uniform, drawn from
    ``numpy.random.default_rng(seed)``; it is then scaled so that its largest magnitude on a
    fixed 128 x 128 grid of ``(theta, x)`` is ``roughness`` (so ``|delta| <= 1.02 roughness``
    everywhere). The draws do not depend on ``resolution``: the same seed gives the same cave
    at any resolution.

    Parameters
    ----------
    radius : float
        Mean radius, m.
    length : float
        Length along +x, m.
    roughness : float
        Largest radial deviation, m; ``0 <= roughness <= radius / 2`` (0: a smooth cylinder).
    seed : int
        Seed of the roughness (a non-negative integer).
    resolution : float
        Target edge length of the triangles, m: ``ceil(2 pi radius / resolution)`` vertices
        around (at least 8), ``ceil(length / resolution)`` bands along x.
    floor : float, optional
        Height of a flat floor, m: every vertex below ``z = floor`` is raised to it (its faces
        then have the normal +z). Between ``-(radius + roughness)`` and ``-radius / 4``; ``None``
        (default) keeps the tube round.

    Returns
    -------
    Terrain
        ``kind = "lava_tube"``; normals towards the axis (up on the floor).
    """
    radius = _number("radius", radius)
    length = _number("length", length)
    roughness = _number("roughness", roughness, allow_zero=True)
    resolution = _number("resolution", resolution)
    seed = _seed(seed)
    if roughness > 0.5 * radius:
        raise InputError("roughness", f"{show(roughness)} m is more than half the radius "
                                      f"({show(radius)} m)")
    if floor is not None:
        floor = _number("floor", floor, positive=False)
        if not -(radius + roughness) <= floor <= -0.25 * radius:
            raise InputError("floor", f"{show(floor)} m is outside "
                                      f"[{-(radius + roughness):g}, {-0.25 * radius:g}] m")
    around_f = max(8.0, math.ceil(2.0 * math.pi * radius / resolution))
    along_f = max(1.0, math.ceil(length / resolution))
    _face_budget("resolution", resolution, 2.0 * around_f * along_f)
    n_t, n_x = int(around_f), int(along_f)

    rng = np.random.default_rng(seed)
    m_n, n_n = _TUBE_MODES
    m = np.arange(m_n)[:, None]
    n = np.arange(n_n)[None, :]
    coef = rng.standard_normal((m_n, n_n)) / (1.0 + m + n)
    coef[0, 0] = 0.0
    phase_t = rng.uniform(0.0, 2.0 * np.pi, (m_n, n_n))
    phase_x = rng.uniform(0.0, 2.0 * np.pi, (m_n, n_n))

    def delta(theta, x):
        ang = m[None] * theta[:, None, None] + phase_t[None]
        lon = np.pi * n[None] * (x[:, None, None] / length) + phase_x[None]
        return np.einsum("kmn,kmn->k", coef[None] * np.cos(ang), np.cos(lon))

    theta = 2.0 * np.pi * np.arange(n_t) / n_t
    x = length * np.arange(n_x + 1) / n_x
    tt, xx = np.meshgrid(theta, x, indexing="ij")
    tt, xx = tt.T.ravel(), xx.T.ravel()  # vertex i * n_t + j: ring i (along x), angle j
    d = delta(tt, xx)
    if roughness > 0.0:
        gt, gx = np.meshgrid(2.0 * np.pi * np.arange(128) / 128, length * np.arange(128) / 127)
        peak = float(np.max(np.abs(delta(gt.ravel(), gx.ravel()))))
        d = d * (roughness / peak) if peak > 0.0 else 0.0 * d
    else:
        d = 0.0 * d
    r = radius + d
    vertices = np.stack([xx, r * np.cos(tt), r * np.sin(tt)], axis=1)
    if floor is not None:
        vertices[:, 2] = np.maximum(vertices[:, 2], floor)
    return Terrain(vertices, _ring_faces(n_x + 1, n_t), "lava_tube")


def module(diameter: float = 4.2, length: float = 8.0, resolution: float = 0.25) -> Terrain:
    """A space-station module: a closed cylinder around the x axis from ``x = 0`` to ``length``.

    Parameters
    ----------
    diameter : float
        Inner diameter, m (the ISS's US laboratory is 4.2 m across, 8.5 m long).
    length : float
        Length along +x between the two end caps, m.
    resolution : float
        Target edge length, m: ``ceil(pi diameter / resolution)`` vertices around (at least
        8), ``ceil(length / resolution)`` bands along x, ``ceil(diameter / 2 / resolution)``
        rings on each cap.

    Returns
    -------
    Terrain
        ``kind = "module"``; closed (watertight), every normal into the inside: towards the axis
        on the wall, +x on the cap at ``x = 0`` and -x on the cap at ``x = length``. The wall is a
        polygon inscribed in the circle of the diameter.
    """
    diameter = _number("diameter", diameter)
    length = _number("length", length)
    resolution = _number("resolution", resolution)
    radius = 0.5 * diameter
    around_f = max(8.0, math.ceil(math.pi * diameter / resolution))
    along_f = max(1.0, math.ceil(length / resolution))
    rings_f = max(1.0, math.ceil(radius / resolution))
    _face_budget("resolution", resolution, 2.0 * around_f * (along_f + 2.0 * rings_f))
    n_t, n_x, n_r = int(around_f), int(along_f), int(rings_f)

    theta = 2.0 * np.pi * np.arange(n_t) / n_t
    c, s = np.cos(theta), np.sin(theta)
    wall = np.concatenate([np.stack([np.full(n_t, xi), radius * c, radius * s], axis=1)
                           for xi in length * np.arange(n_x + 1) / n_x])
    faces = [_ring_faces(n_x + 1, n_t)]
    vertices = [wall]
    count = len(wall)
    for end, x_end in ((0, 0.0), (n_x, length)):
        # rings from the wall's end ring inwards, then the centre
        inner = [np.stack([np.full(n_t, x_end), rk * c, rk * s], axis=1)
                 for rk in radius * np.arange(n_r - 1, 0, -1) / n_r]
        ring_ids = [end * n_t + np.arange(n_t)] + [count + k * n_t + np.arange(n_t)
                                                   for k in range(len(inner))]
        centre = count + len(inner) * n_t
        vertices += inner + [np.array([[x_end, 0.0, 0.0]])]
        count = centre + 1
        cap = []
        for outer, ring in zip(ring_ids[:-1], ring_ids[1:]):
            nxt_o, nxt_r = np.roll(outer, -1), np.roll(ring, -1)
            cap += [np.stack([outer, nxt_o, ring], axis=1), np.stack([nxt_o, nxt_r, ring], axis=1)]
        last = ring_ids[-1]
        cap.append(np.stack([last, np.roll(last, -1), np.full(n_t, centre)], axis=1))
        cap = np.concatenate(cap)
        # wound for a normal of +x (free space beyond the cap at x = 0); reversed at x = length
        faces.append(cap if end == 0 else cap[:, [0, 2, 1]])
    return Terrain(np.concatenate(vertices), np.concatenate(faces), "module")


_KINDS = {"lava_tube": lava_tube, "module": module}


def build_terrain(kind: str, **size) -> Terrain:
    """A generated terrain by name: ``"lava_tube"`` (:func:`lava_tube`) or ``"module"``
    (:func:`module`), with that function's keyword arguments."""
    if kind not in _KINDS:
        raise InputError("kind", f"{show(kind)} is not a terrain kind "
                                 f"({', '.join(sorted(_KINDS))})")
    make = _KINDS[kind]
    names = list(inspect.signature(make).parameters)
    for key in size:
        if key not in names:
            raise InputError(key, f"not an argument of {kind} ({', '.join(names)})")
    return make(**size)


# --- files --------------------------------------------------------------------------------------
def _first_line(exc: BaseException, limit: int = 120) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= limit else text[:limit] + "..."


def _least_faces(data: bytes, suffix: str) -> int:
    """A lower bound of the triangles in a mesh file, counted without parsing it (so that a
    file past :data:`MAX_FACES` is refused in milliseconds, not after seconds of parsing)."""
    if suffix == ".stl":
        if len(data) >= 84:
            n = int.from_bytes(data[80:84], "little")
            if 84 + 50 * n == len(data):  # binary: an 80-byte header, a count, 50 bytes each
                return n
        return data.count(b"endfacet")
    if suffix == ".obj":  # a face line is at least one triangle
        return data.count(b"\nf ") + data.startswith(b"f ")
    head = data[:4096].split(b"end_header", 1)[0]  # .ply: "element face N" in the header
    for line in head.splitlines():
        words = line.split()
        if len(words) == 3 and words[0] == b"element" and words[1] == b"face":
            try:
                return int(words[2])
            except ValueError:
                return 0
    return 0


def load_mesh(path, flip: bool = False) -> Terrain:
    """A terrain from an STL, OBJ or PLY file (read with trimesh, not processed).

    Orientation: the file's winding is taken to face the free space, i.e. its face normals
    point out of the rock (a scan of a cave, or a closed room modelled from inside). A closed
    *solid* exported by a CAD tool has outward normals: if the robot is to be inside it, or if
    the file's convention is the other one, pass ``flip=True`` (every face's winding reversed).
    Faces of zero area (see :data:`DEGENERATE_AREA`) are dropped; the others keep their order
    (vertices are not merged: an STL's triangle ``f`` is face ``f``).

    Only the named file is opened, once, without blocking
    (:func:`reachbot.scenario.loader.read_bytes`: a regular file, never a FIFO, device, socket
    or folder, at most :data:`MAX_MESH_BYTES` read), and the parser reads those bytes: the
    files an OBJ names (``mtllib``, its textures) or a PLY names (``TextureFile``) are not
    followed, as the geometry is all a terrain needs.

    Parameters
    ----------
    path : str or os.PathLike
        A regular file of at most :data:`MAX_MESH_BYTES` bytes ending in ``.stl``, ``.obj`` or
        ``.ply``, holding at most :data:`MAX_FACES` triangles.
    flip : bool
        Reverse every face's winding.

    Returns
    -------
    Terrain
        ``kind = "mesh"``.

    Raises
    ------
    reachbot.errors.InputError
        One line, field ``"path"``: a missing file, not a regular file, an unsupported suffix,
        an empty file, too large (:class:`reachbot.errors.LimitError`), unreadable or corrupt,
        no triangles, too many triangles (:class:`~reachbot.errors.LimitError`), non-finite
        vertices or vertices beyond 1e6 m (:func:`vertex_problem`), every face degenerate.
    """
    from reachbot.scenario.loader import read_bytes

    shown = repr(str(path))   # a NUL or a line break shown escaped, on one line
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in MESH_FORMATS:
        raise InputError("path", f"{shown}: unsupported format {show(p.suffix or '(none)')}, "
                                 f"expected {', '.join(MESH_FORMATS)}")

    def refused(_, reason):
        kind = LimitError if "larger than the limit" in reason else InputError
        return kind("path", reason)

    # the one file the scenario names, read once, without blocking, bounded; the parser then
    # reads these bytes only: an OBJ's mtllib or texture, a PLY's texture file are not opened
    data = read_bytes(path, MAX_MESH_BYTES, "mesh", refused)
    if not data:
        raise InputError("path", f"{shown} is empty")
    least = _least_faces(data, suffix)
    if least > MAX_FACES:
        raise LimitError("path", f"{shown} holds at least {least:,} triangles, more than the "
                                 f"limit of {MAX_FACES:,}")
    import io

    import trimesh

    try:
        # the parser's own arithmetic on hostile numbers (normals of vertices at 1e308) warns;
        # the vertices are refused in one line below
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            loaded = trimesh.load(io.BytesIO(data), file_type=suffix[1:], force="mesh",
                                  process=False, skip_materials=True)
    except Exception as exc:  # trimesh's parsers raise anything on corrupt input
        raise InputError("path", f"{shown} cannot be read as {suffix[1:].upper()} "
                                 f"({_first_line(exc)})") from None
    del data
    vertices = np.asarray(getattr(loaded, "vertices", np.empty((0, 3))), dtype=np.float64)
    faces = np.asarray(getattr(loaded, "faces", np.empty((0, 3))))
    if faces.ndim != 2 or faces.shape[1] != 3 or len(faces) == 0:
        raise InputError("path", f"{shown} holds no triangles (empty, or not a valid "
                                 f"{suffix[1:].upper()} file)")
    if len(faces) > MAX_FACES:
        raise LimitError("path", f"{shown} holds {len(faces):,} triangles, more than the limit "
                                 f"of {MAX_FACES:,}")
    if vertices.ndim != 2 or vertices.shape[1] != 3:
        raise InputError("path", f"{shown}: vertices of shape {vertices.shape}, expected (V, 3)")
    problem = vertex_problem(vertices)
    if problem:
        raise InputError("path", f"{shown}: {problem}")
    if faces.dtype.kind not in "iu" or faces.min() < 0 or faces.max() >= len(vertices):
        raise InputError("path", f"{shown}: a face refers to a vertex that does not exist")
    faces = faces.astype(np.int64)
    tri = vertices[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    keep = ~_degenerate(tri, 0.5 * np.sqrt(np.einsum("ij,ij->i", cross, cross)))
    if not keep.any():
        raise InputError("path", f"{shown}: all {len(faces):,} triangles are degenerate "
                                 f"(zero area)")
    faces = faces[keep]
    if flip:
        faces = faces[:, [0, 2, 1]]
    return Terrain(vertices, faces, "mesh")


# --- queries ------------------------------------------------------------------------------------
def _region(region):
    try:
        lo, hi = (np.asarray(b, dtype=np.float64).reshape(3) for b in region)
    except (TypeError, ValueError):
        raise InputError("region", "expected a box ((x0, y0, z0), (x1, y1, z1)), m") from None
    if np.any(np.isnan(lo)) or np.any(np.isnan(hi)) or np.any(lo > hi):
        raise InputError("region", f"box {lo.tolist()}..{hi.tolist()} is empty or not a number")
    return lo, hi


def _surface_points(terrain: Terrain, faces: np.ndarray, count: int, rng) -> tuple:
    """``count`` points uniform on the union of ``faces`` (by area) and their faces."""
    cum = np.cumsum(terrain.areas[faces])
    pick = np.searchsorted(cum, rng.random(count) * cum[-1], side="right")
    f = faces[np.minimum(pick, len(faces) - 1)]
    s = np.sqrt(rng.random(count))
    w = rng.random(count)
    tri = terrain.triangles[f]
    points = (tri[:, 0] * (1.0 - s)[:, None] + tri[:, 1] * (s * (1.0 - w))[:, None]
              + tri[:, 2] * (s * w)[:, None])
    return points, f


def sample_anchors(terrain: Terrain, count: int, seed: int, region=None):
    """Random anchor points, uniform over the surface (area-weighted).

    Parameters
    ----------
    terrain : Terrain
    count : int
        Number of points, ``0 <= count <=`` :data:`MAX_SAMPLES`.
    seed : int
        Seed of ``numpy.random.default_rng``; the same seed gives the same bits.
    region : ((float, float, float), (float, float, float)), optional
        A box ``(lo, hi)`` in ``C_w`` (m; infinite bounds allowed): points are uniform over the
        part of the surface inside it (by rejection).

    Returns
    -------
    points : numpy.ndarray, shape (count, 3)
        On the surface, in ``C_w``, m.
    normals : numpy.ndarray, shape (count, 3)
        Unit normal of each point's face, into the free space.
    """
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 0:
        raise InputError("count", f"{show(count)} is not a non-negative integer")
    if count > MAX_SAMPLES:
        raise LimitError("count", f"{count:,} is more than the limit of {MAX_SAMPLES:,}")
    rng = np.random.default_rng(_seed(seed))
    count = int(count)
    if region is None:
        points, f = _surface_points(terrain, np.arange(len(terrain.faces)), count, rng)
        return points, terrain.normals[f].copy()
    lo, hi = _region(region)
    faces = np.flatnonzero(np.all((terrain.face_hi >= lo) & (terrain.face_lo <= hi), axis=1))
    if len(faces) == 0:
        raise InputError("region", f"box {lo.tolist()}..{hi.tolist()} holds no part of the "
                                   f"surface")
    got_p, got_f, have = [], [], 0
    batch = max(2 * count, 256)
    for _ in range(200):
        if have >= count:
            break
        points, f = _surface_points(terrain, faces, batch, rng)
        inside = np.all((points >= lo) & (points <= hi), axis=1)
        got_p.append(points[inside])
        got_f.append(f[inside])
        have += int(inside.sum())
    if have < count:
        raise InputError("region", f"box {lo.tolist()}..{hi.tolist()} holds too little of the "
                                   f"surface to sample {count:,} points")
    points = np.concatenate(got_p)[:count]
    f = np.concatenate(got_f)[:count]
    return points, terrain.normals[f].copy()


def closest_points(terrain: Terrain, points):
    """The closest point of the surface to each point (exact point-to-triangle distance).

    Parameters
    ----------
    terrain : Terrain
    points : array_like, shape (n, 3)
        Positions in ``C_w``, m; finite, ``n <=`` :data:`MAX_SAMPLES`.

    Returns
    -------
    closest : numpy.ndarray, shape (n, 3)
        Closest surface point, m.
    distance : numpy.ndarray, shape (n,)
        Distance to it, m (an anchor on the surface: about 1e-15 m).
    normal : numpy.ndarray, shape (n, 3)
        Unit normal of the face the closest point lies on, into the free space (at an edge or
        corner, the face of lowest index among the nearest).

    Notes
    -----
    A point on or near the surface takes 2 to 10 microseconds (20,000 to 200,000 triangles);
    one metres from it up to 0.1 ms, the search growing with the cube of the distance in grid
    cells (:func:`reachbot.model.mesh.point_distance` takes a search radius for clearance
    checks).
    """
    try:
        pts = np.ascontiguousarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError("points", "not an array of numbers") from None
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError("points", f"shape {pts.shape}, expected (n, 3)")
    if len(pts) > MAX_SAMPLES:
        raise LimitError("points", f"{len(pts):,} points, more than the limit of "
                                   f"{MAX_SAMPLES:,}")
    if not np.all(np.isfinite(pts)):
        raise InputError("points", "non-finite coordinates (NaN or infinity)")
    face, closest, distance = _mesh.nearest_faces(pts, *terrain.accel)
    return closest, distance, terrain.normals[face].copy()
