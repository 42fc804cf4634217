"""One scene description for every replay: the live viewer, the offline HTML file and the video.

:func:`load_scene` reads **only** a run folder (``trajectory.parquet``, ``scenario.toml``,
``metrics.json``) into a :class:`Scene`: the static geometry (walls or terrain, anchors, body
size, boom shoulders and effort limits, the nominal path through the waypoints' body targets) and
per-frame arrays (time, stage, waypoint, body pose, active targets, boom tips, grips, loads,
factors of safety, grip margins). Nothing is recomputed with the current simulator, so runs of
either plant (``--plant mujoco`` writes the same columns), runs inside other folders and runs
written by older versions open the same way: a column an older version did not log is filled
with NaN (loads) or with its obvious value (every grip closed), and only the pose and tip
columns are required. A log without the factor-of-safety columns (a 3D run of an older version)
gives :attr:`Scene.fos_logged` ``False`` and NaN factors: the replays then say that the factor of
safety was not logged.

It also opens a *planned* scenario (a folder holding ``scenario.toml`` and no trajectory, or a
scenario TOML file): one frame per stance, the start and the end of every waypoint, no motion and
no loads.

**One scene for both dimensions.** A planar run is a 3D scene at z = 0 whose attitude is the
yaw quaternion of its heading: ``body`` is always x, y, z, qw, qx, qy, qz, tips and anchors have
three coordinates, the shoulders (from ``[[robot.booms]]`` or the body corners, any number of
booms) are in the body frame with z = 0. What really differs is data: a planar world has walls
(segments in the plane) and no terrain mesh, a 3D one a terrain mesh and no walls; a planar boom
has no elevation joint (its elevation limit and torque are NaN); ``dimension`` (2 or 3) says
which, for the few choices of presentation (a camera over the plane, the heading shown).

The scenario is read through the package's own schema (:mod:`reachbot.scenario.loader` bounded
reading, :class:`~reachbot.scenario.schema.Scenario` or
:class:`~reachbot.scenario.spatial.Scenario3D`, with their defaults; the physical checks before
a run are not repeated: a run folder passed them when it ran). The ``scenario.toml`` of a run
folder is read tolerantly: a key that today's schema does not know (written by an older version)
is left out, and a header comment is plain TOML.

Every file of a run folder is read with the bounds of a scenario: opened without blocking and
only if it is a regular file (never a FIFO or a device), at most 1 MiB of text, JSON without
NaN or infinity, integers within 64 bits and nesting within the scenario limit
(:func:`reachbot.scenario.loader.read_bytes`, :func:`~reachbot.scenario.loader.parse_json`).

Every problem is a :class:`~reachbot.errors.InputError` with a one-line reason (the command line
exits 2): a missing, special, huge or truncated file, a missing pose column, a column of text
(only ``stage`` holds text, and only stage names) or a drawn column that is not finite, a key of
``metrics.json`` of the wrong type (:data:`METRICS_TYPES`), a ``metrics.json`` that belongs to
another run (other scenario name, seed, number of waypoints or simulated time), a malformed
``scenario.toml``.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from reachbot.errors import InputError
from reachbot.model.rotations import quat_to_matrix
from reachbot.scenario.dimension import dimension_of
from reachbot.scenario.limits import MAX_FILE_BYTES

#: Largest scenario or metrics file read, bytes: the scenario loader's limit, the same bounded
#: reader (:func:`reachbot.scenario.loader.read_bytes`).
MAX_TEXT_BYTES = MAX_FILE_BYTES
#: Largest trajectory read, rows (the simulator's own logging limit).
MAX_ROWS = 2_000_000
#: Stage numbers as logged (``stage`` column).
STAGES = ("body", "end_effector")
#: Thickness a planar body is drawn with where it is drawn as a box (the live viewer), m.
PLANAR_THICKNESS = 0.06
#: Where along each boom its number is drawn: this fraction of the way from the shoulder to the
#: tip.
LABEL_AT = 0.6
#: The first camera of the perspective replays (the viewer, the HTML page) per dimension: yaw
#: (rad, about world z, of the direction from the body to the eye, 0 along +x) and pitch (rad
#: above the horizon). The plane is seen from behind (-y) and above, a 3D run a little from the
#: side.
DEFAULT_VIEW = {2: (-math.pi / 2, 0.95), 3: (-math.pi / 2 + 0.35, 0.42)}
#: Most times the tolerant reader leaves out an unknown key of a run folder's scenario.
MAX_UNKNOWN_KEYS = 64

#: Pose columns of the log per dimension.
POSE_COLUMNS = {2: ("x", "y", "phi"), 3: ("x", "y", "z", "qw", "qx", "qy", "qz")}
#: Per-boom columns read in both dimensions (name pattern, scene field, value when missing).
_BOOM_COLUMNS = (
    ("attached{i}", "attached", 1.0),
    ("tension{i}", "tension", math.nan),
    ("lateral{i}", "lateral", math.nan),
    ("fos{i}", "fos", math.nan),
    ("grip_margin{i}", "grip_margin", math.nan),
    ("force{i}", "force", math.nan),
)
#: The columns of the joint torques per dimension: azimuth (the planar pivot) and elevation.
_TORQUE_COLUMNS = {2: ("torque{i}", None), 3: ("torque_az{i}", "torque_el{i}")}


def yaw_quaternions(phi) -> np.ndarray:
    """Unit quaternions ``(w, x, y, z)`` of rotations by ``phi`` (rad) about the world z axis,
    shape (..., 4): the attitude of a planar body of heading ``phi``."""
    half = 0.5 * np.asarray(phi, float)
    zero = np.zeros_like(half)
    return np.stack([np.cos(half), zero, zero, np.sin(half)], axis=-1)


def planar_heading(q) -> np.ndarray:
    """The heading (rad, in (-pi, pi]) of yaw quaternions ``(w, x, y, z)``, shape (...)."""
    q = np.asarray(q, float)
    return 2.0 * np.arctan2(q[..., 3], q[..., 0])


@dataclass
class Scene:
    """Static geometry and per-frame arrays of one run (or of a planned scenario), planar or 3D.

    Attributes
    ----------
    name : str
        The scenario's name.
    kind : {"run", "plan"}
        A simulated run, or the stances of a scenario that has not run.
    source : str
        The folder or file it was read from.
    dimension : {2, 3}
        A planar scene (at z = 0, walls, heading) or a 3D one (terrain mesh).
    body_size : tuple of float
        Body length along body x and width along body y (and, in 3D, height along body z), m.
    shoulders : numpy.ndarray, shape (n, 3)
        Shoulder of each boom in the body frame, m (z = 0 in the plane).
    effort : numpy.ndarray, shape (n, 3)
        Effort limits of each boom: azimuth (the planar pivot) torque, elevation torque (N m;
        NaN in the plane) and prismatic force (N).
    walls : numpy.ndarray, shape (W, 2, 2)
        Wall segments in the plane z = 0 (none in 3D).
    anchors : numpy.ndarray, shape (A, 3)
    vertices : numpy.ndarray, shape (V, 3)
    faces : numpy.ndarray of int, shape (F, 3)
        The terrain mesh, faces wound counter-clockwise seen from the free space (empty in the
        plane).
    terrain_kind : str
        ``walls`` (the plane), ``lava_tube``, ``module`` or ``mesh``.
    nominal : numpy.ndarray, shape (K, 7)
        The start pose and every body waypoint's target (x, y, z, qw, qx, qy, qz): the nominal
        path.
    waypoints : list of dict
        ``number`` (from 1), ``kind`` (``body`` / ``end_effector``), ``boom``, ``anchor``,
        ``target`` (a body pose of 7 values, or the anchor's 3 coordinates) and ``start`` (s; the
        first frame of the waypoint).
    status, message : str
        From ``metrics.json`` (``planned`` for a plan).
    fos_logged : bool
        Whether the log holds the factors of safety (``fos0`` ...); ``False`` for an older run
        that lacks them and for a plan (then ``fos`` is NaN).
    t : numpy.ndarray, shape (N,)
        Frame times, s (for a plan: the stance number).
    stage, waypoint, ee_boom : numpy.ndarray of int, shape (N,)
    body, ref : numpy.ndarray, shape (N, 7)
        Body pose and active body target, x, y, z, qw, qx, qy, qz (the planar log's heading as
        a yaw quaternion).
    ee_ref : numpy.ndarray, shape (N, 3)
        Active tip target (NaN when no boom moves).
    tips : numpy.ndarray, shape (N, n, 3)
    attached : numpy.ndarray of bool, shape (N, n)
    tension, lateral, fos, grip_margin, force, torque, torque_el : numpy.ndarray, shape (N, n)
        Axial tension (N, positive pulling), lateral load at the tip (N), factor of safety (inf
        unloaded, NaN not logged), grip margin (N, NaN without a grip), applied prismatic force
        (N), azimuth (planar pivot) torque and elevation torque (N m, NaN in the plane).
    """

    name: str
    kind: str
    source: str
    dimension: int
    body_size: tuple
    shoulders: np.ndarray
    effort: np.ndarray
    walls: np.ndarray
    anchors: np.ndarray
    vertices: np.ndarray
    faces: np.ndarray
    terrain_kind: str
    nominal: np.ndarray
    waypoints: list
    status: str
    message: str
    fos_logged: bool
    t: np.ndarray
    stage: np.ndarray
    waypoint: np.ndarray
    ee_boom: np.ndarray
    body: np.ndarray
    ref: np.ndarray
    ee_ref: np.ndarray
    tips: np.ndarray
    attached: np.ndarray
    tension: np.ndarray
    lateral: np.ndarray
    fos: np.ndarray
    grip_margin: np.ndarray
    force: np.ndarray
    torque: np.ndarray
    torque_el: np.ndarray
    extra: dict = field(default_factory=dict)

    _FRAME_FIELDS = ("t", "stage", "waypoint", "ee_boom", "body", "ref", "ee_ref", "tips",
                     "attached", "tension", "lateral", "fos", "grip_margin", "force", "torque",
                     "torque_el")

    @property
    def n_frames(self) -> int:
        return len(self.t)

    @property
    def n_booms(self) -> int:
        return int(self.tips.shape[1])

    @property
    def force_limit(self) -> float:
        """The largest prismatic force limit of any boom, N (the scale of the load colours)."""
        return float(np.max(self.effort[:, 2]))

    @property
    def torque_limit(self) -> float:
        """The largest joint torque limit of any boom, N m."""
        return float(np.nanmax(self.effort[:, :2]))

    @property
    def box_size(self) -> tuple:
        """Body box along body x, y and z, m (a planar body :data:`PLANAR_THICKNESS` thick)."""
        size = tuple(float(v) for v in self.body_size)
        return size if len(size) == 3 else size + (PLANAR_THICKNESS,)

    @property
    def duration(self) -> float:
        """Simulated time from the first to the last frame, s."""
        return float(self.t[-1] - self.t[0]) if len(self.t) else 0.0

    def frame_at(self, time: float) -> int:
        """The last frame at or before ``time`` (the first frame before the start)."""
        k = int(np.searchsorted(self.t, time, side="right")) - 1
        return min(max(k, 0), self.n_frames - 1)

    def heading(self, k: int) -> float:
        """The planar body's heading at frame ``k``, rad."""
        return float(planar_heading(self.body[k, 3:7]))

    def rotation(self, k: int) -> np.ndarray:
        """Body-to-world rotation at frame ``k``, shape (3, 3)."""
        return quat_to_matrix(self.body[k, 3:7])

    def base_points(self, k: int) -> np.ndarray:
        """The boom shoulders in the world at frame ``k``, shape (n, 3)."""
        return self.body[k, :3] + self.shoulders @ self.rotation(k).T

    def box_corners(self, k: int) -> np.ndarray:
        """The 8 corners of the body box in the world at frame ``k`` (see :data:`BOX_CORNERS`;
        a planar body is a plate of no thickness), shape (8, 3)."""
        size = np.zeros(3)
        size[:len(self.body_size)] = self.body_size
        local = BOX_CORNERS * (0.5 * size)
        return self.body[k, :3] + local @ self.rotation(k).T

    def outline(self, k: int) -> np.ndarray:
        """The planar body's rectangle in the world at frame ``k`` (the top face of
        :meth:`box_corners`, counter-clockwise from above), shape (4, 3)."""
        return self.box_corners(k)[list(BOX_FACES[5])]

    def boom_label_points(self, k: int) -> np.ndarray:
        """Where each boom's number is drawn at frame ``k``: the point :data:`LABEL_AT` of the
        way from its shoulder to its tip, world frame, m, shape (n, 3)."""
        base = self.base_points(k)
        return base + LABEL_AT * (self.tips[k] - base)

    def robot_points(self, k: int) -> np.ndarray:
        """The points a view of the robot at frame ``k`` must show: the body box's corners,
        the shoulders and the boom tips (finite ones), world frame, m, shape (P, 3)."""
        p = np.concatenate([self.box_corners(k), self.base_points(k), self.tips[k]])
        return p[np.all(np.isfinite(p), axis=1)]

    def least_fos(self) -> np.ndarray:
        """The least factor of safety over the booms, per frame (inf: unloaded; NaN: not
        logged)."""
        if not self.fos_logged or self.n_booms == 0:
            return np.full(self.n_frames, math.nan)
        return np.min(np.where(np.isnan(self.fos), np.inf, self.fos), axis=1)

    def select(self, rows) -> "Scene":
        """A scene of the frames ``rows`` only (same geometry)."""
        rows = np.asarray(rows, int)
        return replace(self, **{f: getattr(self, f)[rows] for f in self._FRAME_FIELDS})

    def decimate(self, fps: float) -> "Scene":
        """At most ``fps`` frames per simulated second: the last frame at or before every
        ``1 / fps`` instant, the first and last frames kept and every waypoint's first frame
        kept (so that a jump to a waypoint lands on it)."""
        return self.select(decimated_rows(self.t, fps, self.waypoint))

    def anchor_normals(self) -> np.ndarray:
        """The unit normal (into the free space) of the terrain face nearest to each anchor
        (by the faces' centroids), shape (A, 3): a view that leaves out the faces turned away
        from it leaves out these anchors too. Without a terrain (the plane): +z."""
        if not len(self.anchors):
            return np.zeros((0, 3))
        if not len(self.faces):
            return np.tile([0.0, 0.0, 1.0], (len(self.anchors), 1))
        tri = self.vertices[self.faces]
        normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
        centre = tri.mean(axis=1)
        nearest = [int(np.argmin(np.einsum("ij,ij->i", centre - a, centre - a)))
                   for a in self.anchors]
        return normal[nearest]

    def bounds(self, margin: float = 0.5):
        """Lower and upper corners (x, y, z) of what is drawn near the robot, m: the body path,
        the tips and the nominal path with ``margin``, widened to the anchors, walls and terrain
        but no more than 1.5 m beyond the robot's reach (walls are long)."""
        near = [self.body[:, :3], self.tips.reshape(-1, 3), self.nominal[:, :3]]
        near = np.concatenate([p for p in near if len(p)])
        near = near[np.all(np.isfinite(near), axis=1)]
        walls = self.walls.reshape(-1, 2)
        far = [near, self.anchors.reshape(-1, 3), np.column_stack([walls, np.zeros(len(walls))]),
               self.vertices.reshape(-1, 3)]
        far = np.concatenate([p for p in far if len(p)])
        lo = np.maximum(far.min(axis=0) - margin, near.min(axis=0) - 1.5)
        hi = np.minimum(far.max(axis=0) + margin, near.max(axis=0) + 1.5)
        return lo, hi


def orbit_basis(yaw: float, pitch: float):
    """The unit vectors of a camera orbiting a centre, z up: ``forward`` (from the eye to the
    centre), ``right`` and ``up`` (of the image), each shape (3,); the eye is at ``centre -
    dist * forward`` (the HTML page's camera, and the viewer's first one)."""
    cp, sp = math.cos(pitch), math.sin(pitch)
    forward = -np.array([cp * math.cos(yaw), cp * math.sin(yaw), sp])
    right = np.array([forward[1], -forward[0], 0.0])
    right /= max(float(np.linalg.norm(right)), 1e-300)
    up = np.cross(right, forward)
    return forward, right, up


def fit_distance(points, centre, yaw: float, pitch: float, tan_half: float,
                 least: float = 0.5) -> float:
    """The distance of an orbiting perspective camera (:func:`orbit_basis`) from ``centre``
    at which every point lies within ``tan_half`` of the view axis, horizontally and
    vertically (a square view of half-angle ``atan(tan_half)``; at least ``least`` m).

    A point ``d`` from the centre is at depth ``d . forward + dist`` and image offsets
    ``d . right`` and ``d . up``: it is in view when both offsets are at most ``tan_half``
    times its depth, so ``dist >= |d . right| / tan_half - d . forward`` (and the same with
    ``up``).
    """
    forward, right, up = orbit_basis(yaw, pitch)
    d = np.asarray(points, float).reshape(-1, 3) - np.asarray(centre, float)
    d = d[np.all(np.isfinite(d), axis=1)]
    if not len(d):
        return float(least)
    need = np.maximum(np.abs(d @ right), np.abs(d @ up)) / tan_half - d @ forward
    return float(max(need.max(), least - (d @ forward).min(), least))


#: The 8 corners of a unit box (half-sizes 1) and its 6 faces, each wound counter-clockwise
#: seen from outside (corner ``4 sx + 2 sy + sz`` with ``s`` 0 for -1 and 1 for +1).
BOX_CORNERS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)],
                       float)
BOX_FACES = ((0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4),
             (1, 5, 7, 3))


def simplify_mesh(vertices, faces, max_faces: int):
    """A mesh with at most ``max_faces`` faces, by vertex clustering: vertices in one cell of
    a uniform grid become their mean, collapsed and repeated faces are dropped, the winding of
    the others is kept. A mesh within the limit is returned as it is.

    Returns
    -------
    (numpy.ndarray (V', 3), numpy.ndarray of int (F', 3))
    """
    v = np.asarray(vertices, float)
    f = np.asarray(faces, np.int64)
    if len(f) <= max_faces:
        return v, f
    lo, hi = v.min(axis=0), v.max(axis=0)
    tri = v[f]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    cell = max(math.sqrt(float(area.sum()) / max_faces), 1e-9 * float(np.max(hi - lo)))
    while True:
        key = np.floor((v - lo) / cell).astype(np.int64)
        _, inv = np.unique(key, axis=0, return_inverse=True)
        inv = inv.reshape(-1)
        nf = inv[f]
        keep = (nf[:, 0] != nf[:, 1]) & (nf[:, 1] != nf[:, 2]) & (nf[:, 0] != nf[:, 2])
        nf = nf[keep]
        _, first = np.unique(np.sort(nf, axis=1), axis=0, return_index=True)
        nf = nf[np.sort(first)]
        if len(nf) <= max_faces:
            break
        cell *= 1.15
    counts = np.bincount(inv)
    nv = np.zeros((len(counts), 3))
    np.add.at(nv, inv, v)
    nv /= np.maximum(counts, 1)[:, None]
    used, nf = np.unique(nf, return_inverse=True)
    return nv[used], nf.reshape(-1, 3)


def decimated_rows(t: np.ndarray, fps: float, waypoint: np.ndarray | None = None) -> np.ndarray:
    """Rows of a time series kept at ``fps`` frames per second (see :meth:`Scene.decimate`)."""
    n = len(t)
    if n == 0:
        return np.empty(0, int)
    if not (fps > 0 and math.isfinite(fps)):
        raise InputError("fps", f"must be a positive number (got {fps!r})")
    grid = np.arange(t[0], t[-1] + 0.5 / fps, 1.0 / fps)
    rows = np.searchsorted(t, grid + 1e-9, side="right") - 1
    keep = [rows.clip(0, n - 1), [0, n - 1]]
    if waypoint is not None and n > 1:
        keep.append(np.flatnonzero(np.diff(waypoint) != 0) + 1)
    return np.unique(np.concatenate(keep).astype(int))


# --- reading ----------------------------------------------------------------------------------

def _refuse(what: str):
    """The error factory of the package's bounded readers for one file of a run folder."""
    return lambda _field, reason: InputError(what, reason)


def _read_text(path: Path, what: str) -> str:
    """A text file of a run folder, read as scenarios are
    (:func:`reachbot.scenario.loader.read_text`: regular files only, opened without blocking,
    at most :data:`MAX_TEXT_BYTES`)."""
    from reachbot.scenario.loader import read_text

    if not os.path.lexists(path):
        raise InputError(what, f"{path} is missing")
    return read_text(path, what, _refuse(what))


#: The keys of ``metrics.json`` a replay reads, and the JSON types each may have (``None``:
#: ``null``, as reachbot writes a missing or non-finite value).
METRICS_TYPES = {"scenario": (str,), "status": (str,), "message": (str, type(None)),
                 "seed": (int, type(None)), "waypoints": (list, type(None)),
                 "sim_time": (int, float, type(None))}


def _metrics(path: Path) -> dict:
    """``metrics.json``: bounded JSON (:func:`reachbot.scenario.loader.parse_json`) whose keys
    that a replay reads have their types (:data:`METRICS_TYPES`)."""
    from reachbot.scenario.limits import show
    from reachbot.scenario.loader import parse_json

    text = _read_text(path, "metrics.json")
    data = parse_json(text, f" in {path}", _refuse("metrics.json"), "metrics file")
    if not isinstance(data, dict):
        raise InputError("metrics.json", f"{path} is not a reachbot metrics file")
    for key, types in METRICS_TYPES.items():
        value = data.get(key)
        if key in data and (not isinstance(value, types) or (isinstance(value, bool)
                                                              and bool not in types)):
            kinds = " or ".join({str: "text", int: "an integer", float: "a number",
                                 list: "a list", type(None): "null"}[t] for t in types)
            raise InputError("metrics.json", f"{path}: {key} must be {kinds} (got "
                             f"{type(value).__name__} {show(value)})")
    return data


def _trajectory(path: Path, required, wanted) -> dict:
    """The columns of a trajectory file: the ``required`` ones must be there, those of
    ``wanted`` that are there are read (strings as stage numbers, the rest as floats)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from reachbot.scenario.limits import show
    from reachbot.scenario.loader import open_regular

    if not os.path.lexists(path):
        raise InputError("trajectory.parquet", f"{path} is missing")
    fd = open_regular(path, "trajectory", _refuse("trajectory.parquet"))
    with os.fdopen(fd, "rb") as fh:   # a FIFO or a device was refused before reading
        try:
            pf = pq.ParquetFile(fh)
            names = set(pf.schema_arrow.names)
            rows = pf.metadata.num_rows
        except (OSError, pa.ArrowException) as exc:
            raise InputError("trajectory.parquet", f"{path} is not a readable Parquet file "
                             f"(truncated or damaged: {str(exc).splitlines()[0][:120]})") \
                from None
        missing = [c for c in required if c not in names]
        if missing:
            raise InputError("trajectory.parquet", f"{path} has no column {missing[0]!r}: not "
                             "a reachbot trajectory")
        if rows == 0:
            raise InputError("trajectory.parquet", f"{path} holds no rows")
        if rows > MAX_ROWS:
            raise InputError("trajectory.parquet", f"{path} has {rows} rows, more than "
                             f"{MAX_ROWS}")
        wanted = [c for c in pf.schema_arrow.names if c in wanted]
        try:
            table = pf.read(columns=wanted)
        except (OSError, pa.ArrowException) as exc:
            raise InputError("trajectory.parquet", f"{path} cannot be read (truncated or "
                             f"damaged: {str(exc).splitlines()[0][:120]})") from None
    cols = {}
    for name in table.column_names:
        col = table.column(name)
        if pa.types.is_dictionary(col.type):
            col = col.cast(pa.string())
        if name == "stage" and (pa.types.is_string(col.type)
                                or pa.types.is_large_string(col.type)):
            values = col.to_pylist()
            unknown = next((v for v in values if v not in STAGES), None)
            if unknown is not None or None in values:
                raise InputError("trajectory.parquet", f"{path}: column 'stage' holds "
                                 f"{show(unknown)}, not a stage ({', '.join(STAGES)})")
            cols[name] = np.array([STAGES.index(v) for v in values])
        elif (pa.types.is_integer(col.type) or pa.types.is_floating(col.type)
              or pa.types.is_boolean(col.type)):
            cols[name] = col.to_numpy(zero_copy_only=False).astype(float)
        else:
            raise InputError("trajectory.parquet", f"{path}: column {name!r} holds {col.type}, "
                             "not numbers")
    for name in required:          # time, poses and tips are drawn: every value a number
        bad = ~np.isfinite(cols[name])
        if bad.any():
            raise InputError("trajectory.parquet", f"{path}: column {name!r} holds "
                             f"{show(float(cols[name][np.argmax(bad)]))} at row "
                             f"{int(np.argmax(bad))} (a value the replay cannot draw)")
    return cols


def _check_same_run(metrics: dict, sc: dict, t: np.ndarray, where: Path) -> None:
    """A metrics file that belongs to another run is refused."""
    def bad(reason):
        raise InputError("metrics.json", f"{where} belongs to another run: {reason}")

    name = metrics.get("scenario")
    if name is not None and str(name) != sc["name"]:
        bad(f"scenario {name!r}, but scenario.toml is {sc['name']!r}")
    seed = metrics.get("seed")
    if seed is not None and sc["seed"] is not None and seed != sc["seed"]:
        bad(f"seed {seed}, but scenario.toml has seed {sc['seed']}")
    wps = metrics.get("waypoints")
    if isinstance(wps, list) and len(wps) != len(sc["waypoints"]):
        bad(f"{len(wps)} waypoints, but scenario.toml has {len(sc['waypoints'])}")
    sim_time = metrics.get("sim_time")
    if isinstance(sim_time, (int, float)) and math.isfinite(sim_time):
        step = max(sc["log_interval"], 1e-9)
        if abs(float(sim_time) - float(t[-1])) > step + 1e-6:
            bad(f"simulated time {sim_time:.3f} s, but the trajectory ends at {t[-1]:.3f} s")


def is_run_folder(path: Path) -> bool:
    """Whether ``path`` holds a run (its trajectory or its metrics)."""
    return (path / "trajectory.parquet").exists() or (path / "metrics.json").exists()


def find_runs(folder, depth: int = 2, limit: int = 1000) -> list:
    """Run folders inside ``folder`` (not itself), at most ``depth`` levels down, sorted:
    the ``analytic/`` and ``mujoco/`` of a validation folder, the runs of a ``runs/`` folder.
    Hidden folders (temporary ones among them) and symbolic links are skipped."""
    found: list = []

    def walk(p: Path, level: int) -> None:
        if level > depth or len(found) >= limit:
            return
        try:
            entries = sorted(os.scandir(p), key=lambda e: e.name)
        except OSError:
            return
        for e in entries:
            if e.name.startswith(".") or not e.is_dir(follow_symlinks=False):
                continue
            sub = Path(e.path)
            if is_run_folder(sub):
                found.append(sub)
            else:
                walk(sub, level + 1)

    walk(Path(folder), 1)
    return found[:limit]


def resolve_source(source) -> Path:
    """The path a replay command was given: a run folder, a scenario folder or file, or a
    built-in scenario name."""
    p = Path(os.fsdecode(source))
    if p.exists():
        return p
    from reachbot.scenario.loader import builtin_names, builtin_path

    if str(source) in builtin_names():
        return Path(builtin_path(str(source)))
    raise InputError("RUN_DIR", f"{source!r} does not exist (give a run folder, a scenario "
                     "folder or file, or a built-in scenario name)")


def _drop(data, loc) -> bool:
    """Remove the key at ``loc`` (a pydantic error location) from nested data; whether it was
    there."""
    node = data
    for part in loc[:-1]:
        try:
            node = node[part]
        except (KeyError, IndexError, TypeError):
            return False
    if isinstance(node, dict) and loc and loc[-1] in node:
        del node[loc[-1]]
        return True
    return False


def read_scenario(path: Path, tolerant: bool = False):
    """A scenario file read through the package's schema, for a scene.

    The loader's bounded reading and parsing (:func:`reachbot.scenario.loader.load_data`: a
    mesh file relative to the scenario), then the schema of its dimension
    (:func:`reachbot.scenario.dimension.dimension_of`) with its defaults; the physical checks of
    :func:`~reachbot.scenario.loader.load_scenario` are not run (they take seconds, and a run
    folder passed them when it ran).

    Parameters
    ----------
    path : pathlib.Path
    tolerant : bool
        Leave out keys the schema does not know (a run folder written by an older version)
        instead of refusing them.

    Returns
    -------
    (reachbot.scenario.schema.Scenario or reachbot.scenario.spatial.Scenario3D, int)
        The scenario and its dimension.

    Raises
    ------
    reachbot.errors.InputError
        ``scenario.toml``: one line naming the file, the field and the reason.
    """
    from pydantic import ValidationError

    from reachbot.errors import FieldError
    from reachbot.scenario.loader import _field_path, _reason, check_data, load_data
    from reachbot.scenario.schema import Scenario
    from reachbot.scenario.spatial import Scenario3D

    def bad(where, reason):
        raise InputError("scenario.toml", f"{path}: {where + ': ' if where else ''}{reason}")

    _read_text(path, "scenario.toml")  # a clear line for a missing, foreign or huge file
    try:
        data = load_data(path)
        check_data(data)
    except FieldError as exc:
        bad("", str(exc))
    if not isinstance(data, dict) or "world" not in data or "start" not in data:
        bad("", "not a reachbot scenario (it needs [world] and [start])")
    dimension = dimension_of(data)
    model = Scenario3D if dimension == 3 else Scenario
    for _ in range(MAX_UNKNOWN_KEYS + 1):
        try:
            sc = model.model_validate(data)
            if dimension == 3:
                sc.world.surface()  # builds the terrain or reads the mesh: its errors here
            return sc, dimension
        except ValidationError as exc:
            errors = exc.errors()
            unknown = [e["loc"] for e in errors if e.get("type") == "extra_forbidden"]
            if tolerant and unknown and all(_drop(data, loc) for loc in unknown):
                continue
            err = (errors[0] if not unknown or tolerant
                   else next(e for e in errors if e.get("type") == "extra_forbidden"))
            bad(_field_path(err["loc"]), _reason(err))
        except FieldError as exc:
            bad("", str(exc))
        except (ArithmeticError, RecursionError, MemoryError) as exc:
            bad("", f"cannot be read ({type(exc).__name__})")
    bad("", f"more than {MAX_UNKNOWN_KEYS} keys this version does not know")


def _static(sc, dimension: int, name: str) -> dict:
    """The static fields of a :class:`Scene` and what reading its log needs (``start``,
    ``grasp``, ``seed``, ``log_interval``), from a scenario of either dimension."""
    robot, world, start = sc.robot, sc.world, sc.start
    if dimension == 3:
        anchors = np.array(world.anchors, float).reshape(-1, 3)
        shoulders = np.array([b.shoulder for b in robot.booms], float).reshape(-1, 3)
        effort = np.array([b.effort for b in robot.booms], float).reshape(-1, 3)
        terrain = world.surface()
        vertices, faces = np.array(terrain.vertices, float), np.array(terrain.faces, np.int64)
        kind, walls = str(terrain.kind), np.zeros((0, 2, 2))
        pose = np.array(list(start.body) + list(start.attitude), float)
    else:
        if world.anchors is None:
            raise InputError("scenario.toml", f"{name}: world.anchors is missing")
        flat = np.array(world.anchors, float).reshape(-1, 2)
        anchors = np.column_stack([flat, np.zeros(len(flat))])
        plane = robot.shoulders()
        shoulders = np.column_stack([plane, np.zeros(len(plane))])
        effort = np.tile([robot.revolute_torque_limit, math.nan, robot.prismatic_force_limit],
                         (len(plane), 1))
        vertices, faces = np.zeros((0, 3)), np.zeros((0, 3), np.int64)
        kind, walls = "walls", np.array(world.walls, float).reshape(-1, 2, 2)
        pose = _planar_pose(start.body)
    nominal, waypoints = [pose.copy()], []
    for k, w in enumerate(sc.waypoint, start=1):
        if w.body is None:
            if not (0 <= w.boom < len(shoulders) and 0 <= w.anchor < len(anchors)):
                raise InputError("scenario.toml", f"{name}: waypoint[{k}] names a boom or "
                                 "anchor that does not exist")
            waypoints.append({"number": k, "kind": "end_effector", "boom": int(w.boom),
                              "anchor": int(w.anchor),
                              "target": anchors[int(w.anchor)].tolist()})
            continue
        if dimension == 2:
            pose = _planar_pose(w.body)
        elif w.attitude is not None:
            pose = np.array(list(w.body) + list(w.attitude), float)
        else:  # the attitude stays as it was
            pose = np.concatenate([np.array(w.body, float), pose[3:]])
        nominal.append(pose.copy())
        waypoints.append({"number": k, "kind": "body", "boom": None, "anchor": None,
                          "target": pose.tolist()})
    grasp = [int(g) for g in start.grasp]
    if len(grasp) != len(shoulders) or not all(0 <= g < len(anchors) for g in grasp):
        raise InputError("scenario.toml", f"{name}: start.grasp must name one anchor of "
                         f"world.anchors for each of the {len(shoulders)} booms")
    return {
        "static": dict(name=sc.name, dimension=dimension,
                       body_size=tuple(float(v) for v in robot.body_size), shoulders=shoulders,
                       effort=effort, walls=walls, anchors=anchors, vertices=vertices,
                       faces=faces, terrain_kind=kind, nominal=np.array(nominal),
                       waypoints=waypoints),
        "start": nominal[0], "grasp": grasp, "seed": sc.sim.seed,
        "log_interval": float(sc.sim.log_interval), "name": sc.name,
        "waypoints": waypoints,
    }


def _planar_pose(xyphi) -> np.ndarray:
    x, y, phi = (float(v) for v in xyphi)
    return np.concatenate([[x, y, 0.0], yaw_quaternions(phi)])


def _planned(sc: dict, source: str) -> Scene:
    """The stances of a scenario that has not run: the start, then the end of every waypoint
    (frame time = stance number)."""
    grasp = list(sc["grasp"])
    pose = np.array(sc["start"], float)
    anchors = sc["static"]["anchors"]
    frames = [(pose.copy(), list(grasp), 0, 0, -1)]
    for w in sc["waypoints"]:
        if w["kind"] == "body":
            pose = np.array(w["target"], float)
            frames.append((pose.copy(), list(grasp), w["number"], 0, -1))
        else:
            grasp[w["boom"]] = w["anchor"]
            frames.append((pose.copy(), list(grasp), w["number"], 1, w["boom"]))
    n, nb = len(frames), len(grasp)
    nan = np.full((n, nb), math.nan)
    body = np.array([f[0] for f in frames])
    scene = Scene(
        **sc["static"], kind="plan", source=source, status="planned",
        message="planned scenario: stances only, not simulated", fos_logged=False,
        t=np.arange(n, dtype=float), stage=np.array([f[3] for f in frames]),
        waypoint=np.array([f[2] for f in frames]), ee_boom=np.array([f[4] for f in frames]),
        body=body, ref=body.copy(), ee_ref=np.full((n, 3), math.nan),
        tips=np.array([[anchors[g] for g in f[1]] for f in frames]).reshape(n, nb, 3),
        attached=np.ones((n, nb), bool), tension=nan.copy(), lateral=nan.copy(),
        fos=nan.copy(), grip_margin=nan.copy(), force=nan.copy(), torque=nan.copy(),
        torque_el=nan.copy())
    _waypoint_starts(scene)
    return scene


def _run_scene(path: Path, sc: dict) -> Scene:
    """The scene of a run folder (its scenario already read), either dimension."""
    dim, n = sc["static"]["dimension"], len(sc["grasp"])
    metrics = _metrics(path / "metrics.json")
    traj = path / "trajectory.parquet"
    pose = POSE_COLUMNS[dim]
    axes = "xyz"[:dim]
    az, el = _TORQUE_COLUMNS[dim]
    required = (("t",) + tuple(f"body_{a}" for a in pose)
                + tuple(f"tip{i}_{a}" for i in range(n) for a in axes))
    wanted = set(required) | {"stage", "waypoint", "ee_boom"}
    wanted |= {f"ref_{a}" for a in pose} | {f"ee_ref_{a}" for a in axes}
    for i in range(n):
        wanted.update(p.format(i=i) for p, _, _ in _BOOM_COLUMNS)
        wanted.update(p.format(i=i) for p in (az, el) if p is not None)
    cols = _trajectory(traj, required, wanted)
    t = cols["t"]
    if np.any(~np.isfinite(t)) or np.any(np.diff(t) < 0):
        raise InputError("trajectory.parquet", f"{traj}: column 't' is not increasing")
    _check_same_run(metrics, sc, t, path / "metrics.json")
    rows = len(t)

    def col(name, fill=math.nan):
        return cols[name] if name is not None and name in cols else np.full(rows, fill, float)

    def per_boom(pattern, fill=math.nan):
        return np.column_stack([col(pattern and pattern.format(i=i), fill) for i in range(n)])

    def point(prefix, fill=None):
        xyz = [col(f"{prefix}_{a}") for a in axes]
        return np.column_stack(xyz + [np.zeros(rows)] * (3 - dim))

    def attitude(prefix):
        if dim == 3:
            return np.column_stack([col(f"{prefix}_{a}") for a in pose[3:]])
        return yaw_quaternions(col(f"{prefix}_phi"))

    per = {key: per_boom(p, fill) for p, key, fill in _BOOM_COLUMNS}
    fos_logged = all(f"fos{i}" in cols for i in range(n))
    scene = Scene(
        **sc["static"], kind="run", source=str(path),
        status=str(metrics.get("status", "unknown")), message=str(metrics.get("message") or ""),
        fos_logged=fos_logged, t=t, stage=np.nan_to_num(col("stage", 0)).astype(int),
        waypoint=np.nan_to_num(col("waypoint", 0)).astype(int),
        ee_boom=np.nan_to_num(col("ee_boom", -1), nan=-1).astype(int),
        body=np.column_stack([point("body"), attitude("body")]),
        ref=np.column_stack([point("ref"), attitude("ref")]),
        ee_ref=np.column_stack([col(f"ee_ref_{a}") for a in axes]
                               + [np.where(np.isfinite(col("ee_ref_x")), 0.0, math.nan)]
                               * (3 - dim)),
        tips=np.stack([point(f"tip{i}") for i in range(n)], axis=1),
        attached=per["attached"] > 0.5, tension=per["tension"], lateral=per["lateral"],
        fos=per["fos"], grip_margin=per["grip_margin"], force=per["force"],
        torque=per_boom(az), torque_el=per_boom(el))
    _waypoint_starts(scene)
    return scene


def _waypoint_starts(scene: Scene) -> None:
    for w in scene.waypoints:
        hits = np.flatnonzero(scene.waypoint == w["number"])
        w["start"] = float(scene.t[hits[0]]) if len(hits) else None


def _scenario_of(path: Path, tolerant: bool) -> dict:
    sc, dimension = read_scenario(path, tolerant)
    return _static(sc, dimension, str(path))


def load_scene(source) -> Scene:
    """Read a run folder, or a planned scenario, into a :class:`Scene`.

    Parameters
    ----------
    source : str or pathlib.Path
        A run folder (``trajectory.parquet``, ``scenario.toml``, ``metrics.json``), a folder with
        only ``scenario.toml`` or a scenario TOML file (the planned stances), or a built-in
        scenario name.

    Raises
    ------
    reachbot.errors.InputError
        A missing, truncated or foreign file (one-line reason).
    """
    path = resolve_source(source)
    if path.is_file():
        return _planned(_scenario_of(path, tolerant=False), str(path))
    if not path.is_dir():
        raise InputError("RUN_DIR", f"{path} is neither a folder nor a file")
    sc_path = path / "scenario.toml"
    traj = path / "trajectory.parquet"
    if not traj.exists() and not (path / "metrics.json").exists():
        if not sc_path.exists():
            inner = find_runs(path)
            if inner:
                names = ", ".join(str(r.relative_to(path)) for r in inner[:5])
                raise InputError("RUN_DIR", f"{path} holds {len(inner)} run folders ({names}"
                                 f"{', ...' if len(inner) > 5 else ''}): give one of them "
                                 "(reachbot view lets you pick)")
            if (path / "campaign.json").exists():
                raise InputError("RUN_DIR", f"{path} is a study folder; its runs keep no "
                                 "trajectory: pick one to simulate again (reachbot view, or "
                                 "--run RUN_ID; reachbot.replay.study.study_scene)")
            raise InputError("RUN_DIR", f"{path} is not a run folder (no trajectory.parquet, "
                             "scenario.toml or metrics.json)")
        return _planned(_scenario_of(sc_path, tolerant=False), str(path))
    return _run_scene(path, _scenario_of(sc_path, tolerant=True))


__all__ = ["BOX_CORNERS", "BOX_FACES", "DEFAULT_VIEW", "LABEL_AT", "POSE_COLUMNS", "Scene",
           "decimated_rows", "find_runs", "fit_distance", "is_run_folder", "load_scene",
           "orbit_basis", "planar_heading", "read_scenario", "resolve_source", "simplify_mesh",
           "yaw_quaternions"]
