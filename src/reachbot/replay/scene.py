"""One scene description for every replay: the live viewer, the offline HTML file and the video.

:func:`load_scene` reads **only** a run folder (``trajectory.parquet``, ``scenario.toml``,
``metrics.json``) into a :class:`Scene`: the static geometry (walls, anchors, body size, actuator
limits, the nominal path through the waypoints' body targets) and per-frame arrays (time, stage,
waypoint, body pose, active targets, boom tips, grips, loads, factors of safety, grip margins).
Nothing is recomputed with the current simulator, so runs of either plant (``--plant mujoco``
writes the same columns), runs inside other folders and runs written by older versions open the
same way: a column an older version did not log is filled with NaN (loads) or with its obvious
value (every grip closed), and only the pose columns are required.

It also opens a *planned* scenario (a folder holding ``scenario.toml`` and no trajectory, or a
scenario TOML file): one frame per stance, the start and the end of every waypoint, no motion and
no loads.

Planar runs are drawn in 3D at z = 0: every consumer places the world plane at z = 0.

A 3D run folder (``scenario.toml`` with ``dimension = 3``, or a world with a terrain or a mesh)
gives a :class:`Scene3D`: the same fields with a z coordinate and an attitude quaternion
(``body`` is x, y, z, qw, qx, qy, qz), any number of booms, their shoulders in the body frame,
their effort limits and the terrain mesh (the resolved scenario is read by the scenario loader
and validated by the 3D schema, which builds the terrain or reads the mesh file it names; the
physical checks before a run are not repeated). Planar folders are read exactly as before.

Every problem is a :class:`~reachbot.errors.InputError` with a one-line reason (the command line
exits 2): a missing or truncated Parquet file, a missing pose column, a ``metrics.json`` that
belongs to another run (other scenario name, seed, number of waypoints or simulated time), a
malformed ``scenario.toml``.
"""

from __future__ import annotations

import json
import math
import os
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from reachbot.errors import InputError
from reachbot.model.rotations import quat_to_matrix
from reachbot.scenario.dimension import dimension_of

N_BOOMS = 4
#: Largest scenario or metrics file read, bytes (as the scenario loader's limit).
MAX_TEXT_BYTES = 1 << 20
#: Largest trajectory read, rows (the simulator's own logging limit).
MAX_ROWS = 2_000_000
#: Stage numbers as logged (``stage`` column).
STAGES = ("body", "end_effector")

#: Defaults of a scenario file that left them out (the paper's values, as the schema).
DEFAULT_BODY_SIZE = (0.30, 0.20)
DEFAULT_FORCE_LIMIT = 5.0
DEFAULT_TORQUE_LIMIT = 2.5

#: Per-boom columns read (name pattern, scene field, value when the column is missing).
_BOOM_COLUMNS = (
    ("tip{i}_x", None, None),
    ("tip{i}_y", None, None),
    ("attached{i}", "attached", 1.0),
    ("tension{i}", "tension", math.nan),
    ("fos{i}", "fos", math.inf),
    ("grip_margin{i}", "grip_margin", math.nan),
    ("force{i}", "force", math.nan),
    ("torque{i}", "torque", math.nan),
)
_REQUIRED = ("t", "body_x", "body_y", "body_phi")


@dataclass
class Scene:
    """Static geometry and per-frame arrays of one run (or of a planned scenario).

    Attributes
    ----------
    name : str
        The scenario's name.
    kind : {"run", "plan"}
        A simulated run, or the stances of a scenario that has not run.
    source : str
        The folder or file it was read from.
    body_size : (float, float)
        Body length along body x and width along body y, m.
    force_limit, torque_limit : float
        Prismatic force (N) and revolute torque (N m) limits.
    walls : numpy.ndarray, shape (W, 2, 2)
        Wall segments in the plane.
    anchors : numpy.ndarray, shape (A, 2)
    nominal : numpy.ndarray, shape (K, 3)
        The start pose and every body waypoint's target (x, y, phi): the nominal path.
    waypoints : list of dict
        ``number`` (from 1), ``kind`` (``body`` / ``end_effector``), ``boom``, ``anchor``,
        ``target`` (x, y[, phi]) and ``start`` (s; the first frame of the waypoint).
    status, message : str
        From ``metrics.json`` (``planned`` for a plan).
    t : numpy.ndarray, shape (N,)
        Frame times, s (for a plan: the stance number).
    stage, waypoint, ee_boom : numpy.ndarray of int, shape (N,)
    body : numpy.ndarray, shape (N, 3)
        x, y, phi.
    ref : numpy.ndarray, shape (N, 3)
        Active body target.
    ee_ref : numpy.ndarray, shape (N, 2)
        Active tip target (NaN when no boom moves).
    tips : numpy.ndarray, shape (N, 4, 2)
    attached : numpy.ndarray of bool, shape (N, 4)
    tension, fos, grip_margin, force, torque : numpy.ndarray, shape (N, 4)
        Axial tension (N, positive pulling), factor of safety (inf unloaded), grip margin (N,
        NaN without a grip), applied prismatic force (N) and revolute torque (N m).
    """

    name: str
    kind: str
    source: str
    body_size: tuple
    force_limit: float
    torque_limit: float
    walls: np.ndarray
    anchors: np.ndarray
    nominal: np.ndarray
    waypoints: list
    status: str
    message: str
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
    fos: np.ndarray
    grip_margin: np.ndarray
    force: np.ndarray
    torque: np.ndarray
    extra: dict = field(default_factory=dict)

    _FRAME_FIELDS = ("t", "stage", "waypoint", "ee_boom", "body", "ref", "ee_ref", "tips",
                     "attached", "tension", "fos", "grip_margin", "force", "torque")
    #: 2 for a planar scene, 3 for a :class:`Scene3D`.
    dimension = 2

    @property
    def n_frames(self) -> int:
        return len(self.t)

    @property
    def n_booms(self) -> int:
        return int(self.tips.shape[1])

    @property
    def duration(self) -> float:
        """Simulated time from the first to the last frame, s."""
        return float(self.t[-1] - self.t[0]) if len(self.t) else 0.0

    def frame_at(self, time: float) -> int:
        """The last frame at or before ``time`` (the first frame before the start)."""
        k = int(np.searchsorted(self.t, time, side="right")) - 1
        return min(max(k, 0), self.n_frames - 1)

    def base_points(self, k: int) -> np.ndarray:
        """The four boom bases (body corners) in the world at frame ``k``, shape (4, 2)."""
        x, y, phi = self.body[k]
        a, b = self.body_size[0] / 2, self.body_size[1] / 2
        local = np.array([[a, b], [-a, b], [-a, -b], [a, -b]])
        c, s = math.cos(phi), math.sin(phi)
        return np.column_stack([x + c * local[:, 0] - s * local[:, 1],
                                y + s * local[:, 0] + c * local[:, 1]])

    def least_fos(self) -> np.ndarray:
        """The least factor of safety over the booms, per frame."""
        with np.errstate(invalid="ignore"):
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

    def bounds(self, margin: float = 0.5):
        """Lower and upper corners (x, y) of everything drawn, with a margin, m."""
        pts = [self.anchors.reshape(-1, 2), self.walls.reshape(-1, 2), self.body[:, :2],
               self.tips.reshape(-1, 2), self.nominal[:, :2]]
        allp = np.concatenate([p for p in pts if len(p)])
        allp = allp[np.all(np.isfinite(allp), axis=1)]
        lo, hi = allp.min(axis=0) - margin, allp.max(axis=0) + margin
        # walls are long: keep the view near the robot and anchors
        near = np.concatenate([p for p in pts[:1] + pts[2:] if len(p)])
        near = near[np.all(np.isfinite(near), axis=1)]
        nlo, nhi = near.min(axis=0) - 1.5, near.max(axis=0) + 1.5
        return np.maximum(lo, nlo), np.minimum(hi, nhi)


#: The 8 corners of a unit box (half-sizes 1) and its 6 faces, each wound counter-clockwise
#: seen from outside (corner ``4 sx + 2 sy + sz`` with ``s`` 0 for -1 and 1 for +1).
BOX_CORNERS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)],
                       float)
BOX_FACES = ((0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4),
             (1, 5, 7, 3))


@dataclass
class Scene3D(Scene):
    """A 3D run (or planned 3D scenario): the fields of :class:`Scene` with a z coordinate and
    an attitude, and any number ``n`` of booms.

    Attributes
    ----------
    body_size : (float, float, float)
        Body box along body x, y and z, m.
    force_limit, torque_limit : float
        The largest prismatic force (N) and revolute torque (N m) limit of any boom (the
        colours of a load); each boom's own limits are in ``effort``.
    walls : numpy.ndarray, shape (0, 2, 2)
        Empty (a 3D world has a terrain).
    anchors : numpy.ndarray, shape (A, 3)
    nominal : numpy.ndarray, shape (K, 7)
        The start pose and every body waypoint's target: x, y, z, qw, qx, qy, qz.
    waypoints : list of dict
        As in :class:`Scene`; a body waypoint's ``target`` is its pose (7 values).
    body, ref : numpy.ndarray, shape (N, 7)
        Body pose and active body target: x, y, z, qw, qx, qy, qz (as logged).
    ee_ref : numpy.ndarray, shape (N, 3)
    tips : numpy.ndarray, shape (N, n, 3)
    attached, tension, force : shape (N, n)
    torque, torque_el : numpy.ndarray, shape (N, n)
        Applied azimuth and elevation torques, N m.
    fos, grip_margin : numpy.ndarray, shape (N, n)
        Not logged in 3D: infinite and NaN.
    lateral : numpy.ndarray, shape (N, n)
        Lateral load at the tip, N (NaN if not logged).
    shoulders : numpy.ndarray, shape (n, 3)
        Shoulder positions in the body frame, m.
    effort : numpy.ndarray, shape (n, 3)
        Effort limits of each boom: azimuth torque, elevation torque (N m), force (N).
    vertices : numpy.ndarray, shape (V, 3)
    faces : numpy.ndarray of int, shape (F, 3)
        The terrain mesh, faces wound counter-clockwise seen from the free space.
    terrain_kind : str
        ``lava_tube``, ``module`` or ``mesh``.
    """

    shoulders: np.ndarray = None
    effort: np.ndarray = None
    vertices: np.ndarray = None
    faces: np.ndarray = None
    terrain_kind: str = "mesh"
    torque_el: np.ndarray = None
    lateral: np.ndarray = None

    _FRAME_FIELDS = Scene._FRAME_FIELDS + ("torque_el", "lateral")
    dimension = 3

    def rotation(self, k: int) -> np.ndarray:
        """Body-to-world rotation at frame ``k``, shape (3, 3)."""
        return quat_to_matrix(self.body[k, 3:7])

    def base_points(self, k: int) -> np.ndarray:
        """The boom shoulders in the world at frame ``k``, shape (n, 3)."""
        return self.body[k, :3] + self.shoulders @ self.rotation(k).T

    def box_corners(self, k: int) -> np.ndarray:
        """The 8 corners of the body box in the world at frame ``k`` (see :data:`BOX_CORNERS`),
        shape (8, 3)."""
        local = BOX_CORNERS * (0.5 * np.asarray(self.body_size, float))
        return self.body[k, :3] + local @ self.rotation(k).T

    def anchor_normals(self) -> np.ndarray:
        """The unit normal (into the free space) of the terrain face nearest to each anchor
        (by the faces' centroids), shape (A, 3): a view that leaves out the faces turned away
        from it leaves out these anchors too."""
        if not len(self.anchors):
            return np.zeros((0, 3))
        tri = self.vertices[self.faces]
        normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
        centre = tri.mean(axis=1)
        nearest = [int(np.argmin(np.einsum("ij,ij->i", centre - a, centre - a)))
                   for a in self.anchors]
        return normal[nearest]

    def bounds(self, margin: float = 0.5):
        """Lower and upper corners (x, y, z) of what is drawn near the robot, m: the body path,
        the tips and the nominal path with ``margin``, widened to the terrain and anchors but
        no more than 1.5 m beyond the robot's reach."""
        near = [self.body[:, :3], self.tips.reshape(-1, 3), self.nominal[:, :3]]
        near = np.concatenate([p for p in near if len(p)])
        near = near[np.all(np.isfinite(near), axis=1)]
        far = [near, self.anchors.reshape(-1, 3), self.vertices]
        far = np.concatenate([p for p in far if p is not None and len(p)])
        lo = np.maximum(far.min(axis=0) - margin, near.min(axis=0) - 1.5)
        hi = np.minimum(far.max(axis=0) + margin, near.max(axis=0) + 1.5)
        return lo, hi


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

def _read_text(path: Path, what: str) -> str:
    try:
        size = path.stat().st_size
        if not path.is_file():
            raise InputError(what, f"{path} is not a regular file")
        if size > MAX_TEXT_BYTES:
            raise InputError(what, f"{path} is {size} bytes, more than the {MAX_TEXT_BYTES} "
                             "a scenario or metrics file may have")
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(what, f"{path} is missing") from None
    except (OSError, UnicodeError) as exc:
        raise InputError(what, f"{path} cannot be read: {getattr(exc, 'strerror', None) or exc}") \
            from None


def _floats(value, shape, what) -> np.ndarray:
    try:
        arr = np.asarray(value, float)
    except (TypeError, ValueError):
        raise InputError(what, "must be a list of numbers") from None
    if arr.size == 0:
        return arr.reshape((0,) + shape[1:])
    if arr.ndim != len(shape) or any(s is not None and a != s for a, s in zip(arr.shape, shape)):
        raise InputError(what, f"has the wrong shape {list(arr.shape)}")
    if not np.all(np.isfinite(arr)):
        raise InputError(what, "holds a value that is not finite")
    return arr


def _toml(path: Path) -> dict:
    text = _read_text(path, "scenario.toml")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError("scenario.toml", f"{path} is not valid TOML ({exc})") from None


def _scenario(path: Path, data: dict | None = None) -> dict:
    if data is None:
        data = _toml(path)
    world = data.get("world") or {}
    start = data.get("start") or {}
    robot = data.get("robot") or {}
    if "anchors" not in world or "body" not in start or "grasp" not in start:
        raise InputError("scenario.toml", f"{path} is not a reachbot scenario (it needs "
                         "[world] anchors, [start] body and grasp)")
    out = {
        "name": str(data.get("name", path.parent.name if path.name == "scenario.toml"
                             else path.stem)),
        "walls": _floats(world.get("walls", []), (None, 2, 2), "world.walls"),
        "anchors": _floats(world["anchors"], (None, 2), "world.anchors"),
        "start": _floats(start["body"], (3,), "start.body"),
        "grasp": [int(g) for g in start["grasp"]],
        "body_size": tuple(_floats(robot.get("body_size", DEFAULT_BODY_SIZE), (2,),
                                   "robot.body_size")),
        "force_limit": float(robot.get("prismatic_force_limit", DEFAULT_FORCE_LIMIT)),
        "torque_limit": float(robot.get("revolute_torque_limit", DEFAULT_TORQUE_LIMIT)),
        "seed": (data.get("sim") or {}).get("seed"),
        "log_interval": float((data.get("sim") or {}).get("log_interval", 0.01)),
    }
    booms = robot.get("booms")
    if booms is not None:
        # a planar robot of its own (issue 11): replays draw the four corner booms only so far
        a, b = 0.5 * out["body_size"][0], 0.5 * out["body_size"][1]
        corners = [[a, b], [-a, b], [-a, -b], [a, -b]]
        shoulders = [bm.get("shoulder") if isinstance(bm, dict) else None for bm in booms]
        if shoulders != corners:
            raise InputError("scenario.toml", f"{path}: replays draw only the planar robot's "
                             f"four corner booms so far (this robot has {len(booms)} booms in "
                             "[[robot.booms]]); its run folder has overview.png and, with "
                             "--animate gif, animation.gif")
    if len(out["grasp"]) != N_BOOMS or not all(0 <= g < len(out["anchors"]) for g in out["grasp"]):
        raise InputError("scenario.toml", "start.grasp must name 4 anchors of world.anchors")
    waypoints = []
    for k, w in enumerate(data.get("waypoint") or [], start=1):
        if not isinstance(w, dict):
            raise InputError("scenario.toml", f"waypoint[{k}] is not a table")
        if "body" in w:
            waypoints.append({"number": k, "kind": "body", "boom": None, "anchor": None,
                              "target": _floats(w["body"], (3,), f"waypoint[{k}].body").tolist()})
        elif "boom" in w and "anchor" in w:
            b, a = int(w["boom"]), int(w["anchor"])
            if not (0 <= b < N_BOOMS and 0 <= a < len(out["anchors"])):
                raise InputError("scenario.toml", f"waypoint[{k}] names a boom or anchor that "
                                 "does not exist")
            waypoints.append({"number": k, "kind": "end_effector", "boom": b, "anchor": a,
                              "target": out["anchors"][a].tolist()})
        else:
            raise InputError("scenario.toml", f"waypoint[{k}] is neither a body move nor an "
                             "end-effector move")
    out["waypoints"] = waypoints
    out["nominal"] = np.array([out["start"]] + [w["target"] for w in waypoints
                                                if w["kind"] == "body"], float)
    return out


def _metrics(path: Path) -> dict:
    text = _read_text(path, "metrics.json")
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError("metrics.json", f"{path} is not valid JSON ({exc.msg})") from None
    if not isinstance(data, dict):
        raise InputError("metrics.json", f"{path} is not a reachbot metrics file")
    return data


def _trajectory(path: Path, required=None, wanted=None) -> dict:
    """The columns of a trajectory file: ``required`` ones (default: the planar pose and four
    tips) must be there, the ``wanted`` ones (default :func:`_wanted_columns`) are read."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    if required is None:
        required = _REQUIRED + tuple(f"tip{i}_{a}" for i in range(N_BOOMS) for a in "xy")
    if wanted is None:
        wanted = _wanted_columns()

    if not path.exists():
        raise InputError("trajectory.parquet", f"{path} is missing")
    try:
        pf = pq.ParquetFile(path)
        names = set(pf.schema_arrow.names)
        rows = pf.metadata.num_rows
    except (OSError, pa.ArrowException) as exc:
        raise InputError("trajectory.parquet", f"{path} is not a readable Parquet file "
                         f"(truncated or damaged: {str(exc).splitlines()[0][:120]})") from None
    missing = [c for c in required if c not in names]
    if missing:
        raise InputError("trajectory.parquet", f"{path} has no column {missing[0]!r}: not a "
                         "reachbot trajectory")
    if rows == 0:
        raise InputError("trajectory.parquet", f"{path} holds no rows")
    if rows > MAX_ROWS:
        raise InputError("trajectory.parquet", f"{path} has {rows} rows, more than {MAX_ROWS}")
    wanted = [c for c in pf.schema_arrow.names if c in wanted]
    try:
        table = pf.read(columns=wanted)
    except (OSError, pa.ArrowException) as exc:
        raise InputError("trajectory.parquet", f"{path} cannot be read (truncated or damaged: "
                         f"{str(exc).splitlines()[0][:120]})") from None
    cols = {}
    for name in table.column_names:
        col = table.column(name)
        if pa.types.is_dictionary(col.type):
            col = col.cast(pa.string())
        if pa.types.is_string(col.type) or pa.types.is_large_string(col.type):
            values = col.to_pylist()
            cols[name] = np.array([STAGES.index(v) if v in STAGES else -1 for v in values])
        else:
            cols[name] = col.to_numpy(zero_copy_only=False).astype(float)
    return cols


def _wanted_columns() -> set:
    names = {"t", "stage", "waypoint", "body_x", "body_y", "body_phi", "ref_x", "ref_y", "ref_phi",
             "ee_boom", "ee_ref_x", "ee_ref_y"}
    for pattern, _, _ in _BOOM_COLUMNS:
        names.update(pattern.format(i=i) for i in range(N_BOOMS))
    return names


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
        data = _toml(path)
        if dimension_of(data) == 3:
            return plan_scene3(_scenario3(path), str(path))
        return plan_scene(_scenario(path, data), str(path))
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
        data = _toml(sc_path)
        if dimension_of(data) == 3:
            return plan_scene3(_scenario3(sc_path), str(path))
        return plan_scene(_scenario(sc_path, data), str(path))
    data = _toml(sc_path)
    if dimension_of(data) == 3:
        return _run_scene3(path, _scenario3(sc_path))
    sc = _scenario(sc_path, data)
    metrics = _metrics(path / "metrics.json")
    cols = _trajectory(traj)
    t = cols["t"]
    if np.any(~np.isfinite(t)) or np.any(np.diff(t) < 0):
        raise InputError("trajectory.parquet", f"{traj}: column 't' is not increasing")
    _check_same_run(metrics, sc, t, path / "metrics.json")
    n = len(t)

    def col(name, fill):
        return cols[name] if name in cols else np.full(n, fill, float)

    per = {}
    for pattern, key, fill in _BOOM_COLUMNS:
        if key is not None:
            per[key] = np.column_stack([col(pattern.format(i=i), fill) for i in range(N_BOOMS)])
    tips = np.stack([np.column_stack([cols[f"tip{i}_x"], cols[f"tip{i}_y"]])
                     for i in range(N_BOOMS)], axis=1)
    body = np.column_stack([cols["body_x"], cols["body_y"], cols["body_phi"]])
    ref = np.column_stack([col("ref_x", math.nan), col("ref_y", math.nan),
                           col("ref_phi", math.nan)])
    waypoint = np.nan_to_num(col("waypoint", 0)).astype(int)
    scene = Scene(
        name=sc["name"], kind="run", source=str(path), body_size=sc["body_size"],
        force_limit=sc["force_limit"], torque_limit=sc["torque_limit"], walls=sc["walls"],
        anchors=sc["anchors"], nominal=sc["nominal"], waypoints=sc["waypoints"],
        status=str(metrics.get("status", "unknown")), message=str(metrics.get("message") or ""),
        t=t, stage=np.nan_to_num(col("stage", 0)).astype(int), waypoint=waypoint,
        ee_boom=np.nan_to_num(col("ee_boom", -1), nan=-1).astype(int), body=body, ref=ref,
        ee_ref=np.column_stack([col("ee_ref_x", math.nan), col("ee_ref_y", math.nan)]),
        tips=tips, attached=per["attached"] > 0.5, tension=per["tension"], fos=per["fos"],
        grip_margin=per["grip_margin"], force=per["force"], torque=per["torque"])
    _waypoint_starts(scene)
    return scene


def _waypoint_starts(scene: Scene) -> None:
    for w in scene.waypoints:
        hits = np.flatnonzero(scene.waypoint == w["number"])
        w["start"] = float(scene.t[hits[0]]) if len(hits) else None


def plan_scene(sc: dict, source: str) -> Scene:
    """The stances of a scenario that has not run: the start, then the end of every waypoint
    (frame time = stance number)."""
    grasp = list(sc["grasp"])
    body = np.array(sc["start"], float)
    anchors = sc["anchors"]
    frames = [(body.copy(), list(grasp), 0, 0, -1)]
    for w in sc["waypoints"]:
        if w["kind"] == "body":
            body = np.array(w["target"], float)
            frames.append((body.copy(), list(grasp), w["number"], 0, -1))
        else:
            grasp[w["boom"]] = w["anchor"]
            frames.append((body.copy(), list(grasp), w["number"], 1, w["boom"]))
    n = len(frames)
    nan4 = np.full((n, N_BOOMS), math.nan)
    scene = Scene(
        name=sc["name"], kind="plan", source=source, body_size=sc["body_size"],
        force_limit=sc["force_limit"], torque_limit=sc["torque_limit"], walls=sc["walls"],
        anchors=anchors, nominal=sc["nominal"], waypoints=sc["waypoints"], status="planned",
        message="planned scenario: stances only, not simulated",
        t=np.arange(n, dtype=float), stage=np.array([f[3] for f in frames]),
        waypoint=np.array([f[2] for f in frames]), ee_boom=np.array([f[4] for f in frames]),
        body=np.array([f[0] for f in frames]), ref=np.array([f[0] for f in frames]),
        ee_ref=np.full((n, 2), math.nan),
        tips=np.array([[anchors[g] for g in f[1]] for f in frames]),
        attached=np.ones((n, N_BOOMS), bool), tension=nan4.copy(),
        fos=np.full((n, N_BOOMS), math.inf), grip_margin=nan4.copy(), force=nan4.copy(),
        torque=nan4.copy())
    _waypoint_starts(scene)
    return scene


# --- 3D ----------------------------------------------------------------------------------------

#: Per-boom columns of a 3D log read into the scene (name pattern, scene field, value when the
#: column is missing); the tips are required.
_BOOM_COLUMNS3 = (
    ("attached{i}", "attached", 1.0),
    ("tension{i}", "tension", math.nan),
    ("lateral{i}", "lateral", math.nan),
    ("force{i}", "force", math.nan),
    ("torque_az{i}", "torque", math.nan),
    ("torque_el{i}", "torque_el", math.nan),
)
_POSE3 = ("x", "y", "z", "qw", "qx", "qy", "qz")
_REQUIRED3 = ("t",) + tuple(f"body_{a}" for a in _POSE3)


def _scenario3(path: Path) -> dict:
    """What a scene needs of a 3D scenario file: read by the scenario loader
    (:func:`reachbot.scenario.loader.load_data`: bounded reading, a mesh file relative to the
    scenario) and validated by its schema, which builds the terrain or reads the mesh. The
    physical checks before a run (:func:`~reachbot.scenario.loader.load_scenario` runs them; a
    run folder passed them when it ran) are not repeated: they take seconds."""
    from pydantic import ValidationError

    from reachbot.errors import FieldError
    from reachbot.scenario.loader import load_data
    from reachbot.scenario.spatial import Scenario3D

    try:
        sc = Scenario3D.model_validate(load_data(path))
        terrain = sc.world.surface()
    except ValidationError as exc:
        err = exc.errors()[0]
        where = ".".join(str(p) for p in err.get("loc", ()))
        raise InputError("scenario.toml", f"{path}: {where + ': ' if where else ''}"
                         f"{err.get('msg', 'invalid')}") from None
    except FieldError as exc:
        raise InputError("scenario.toml", f"{path}: {exc}") from None
    except (ArithmeticError, RecursionError, MemoryError) as exc:
        raise InputError("scenario.toml", f"{path}: cannot be read ({type(exc).__name__})") \
            from None
    if sc.dimension != 3:
        raise InputError("scenario.toml", f"{path} is not a 3D scenario")
    anchors = np.array(sc.world.anchors, float).reshape(-1, 3)
    pose = np.array(list(sc.start.body) + list(sc.start.attitude), float)
    waypoints, nominal = [], [pose.copy()]
    for k, w in enumerate(sc.waypoint, start=1):
        if w.body is not None:
            if w.attitude is not None:
                pose = np.array(list(w.body) + list(w.attitude), float)
            else:
                pose = np.concatenate([np.array(w.body, float), pose[3:]])
            nominal.append(pose.copy())
            waypoints.append({"number": k, "kind": "body", "boom": None, "anchor": None,
                              "target": pose.tolist()})
        else:
            waypoints.append({"number": k, "kind": "end_effector", "boom": int(w.boom),
                              "anchor": int(w.anchor),
                              "target": anchors[int(w.anchor)].tolist()})
    effort = np.array([b.effort for b in sc.robot.booms], float).reshape(-1, 3)
    return {
        "name": sc.name, "anchors": anchors, "start": np.array(nominal[0]),
        "grasp": [int(g) for g in sc.start.grasp], "n_booms": sc.n_booms,
        "body_size": tuple(float(v) for v in sc.robot.body_size),
        "shoulders": np.array([b.shoulder for b in sc.robot.booms], float).reshape(-1, 3),
        "effort": effort, "force_limit": float(effort[:, 2].max()),
        "torque_limit": float(effort[:, :2].max()),
        "vertices": np.array(terrain.vertices), "faces": np.array(terrain.faces),
        "terrain_kind": str(terrain.kind), "seed": sc.sim.seed,
        "log_interval": float(sc.sim.log_interval), "waypoints": waypoints,
        "nominal": np.array(nominal),
    }


def _static3(sc: dict) -> dict:
    return dict(name=sc["name"], body_size=sc["body_size"], force_limit=sc["force_limit"],
                torque_limit=sc["torque_limit"], walls=np.zeros((0, 2, 2)),
                anchors=sc["anchors"], nominal=sc["nominal"], waypoints=sc["waypoints"],
                shoulders=sc["shoulders"], effort=sc["effort"], vertices=sc["vertices"],
                faces=sc["faces"], terrain_kind=sc["terrain_kind"])


def _run_scene3(path: Path, sc: dict) -> Scene3D:
    """The scene of a 3D run folder (its scenario already read)."""
    n = sc["n_booms"]
    metrics = _metrics(path / "metrics.json")
    traj = path / "trajectory.parquet"
    wanted = set(_REQUIRED3) | {"stage", "waypoint", "ee_boom", "ee_ref_x", "ee_ref_y",
                                "ee_ref_z"} | {f"ref_{a}" for a in _POSE3}
    for i in range(n):
        wanted.update(f"tip{i}_{a}" for a in "xyz")
        wanted.update(pattern.format(i=i) for pattern, _, _ in _BOOM_COLUMNS3)
    required = _REQUIRED3 + tuple(f"tip{i}_{a}" for i in range(n) for a in "xyz")
    cols = _trajectory(traj, required, wanted)
    t = cols["t"]
    if np.any(~np.isfinite(t)) or np.any(np.diff(t) < 0):
        raise InputError("trajectory.parquet", f"{traj}: column 't' is not increasing")
    _check_same_run(metrics, sc, t, path / "metrics.json")
    rows = len(t)

    def col(name, fill):
        return cols[name] if name in cols else np.full(rows, fill, float)

    per = {key: np.column_stack([col(pattern.format(i=i), fill) for i in range(n)])
           for pattern, key, fill in _BOOM_COLUMNS3}
    tips = np.stack([np.column_stack([cols[f"tip{i}_{a}"] for a in "xyz"]) for i in range(n)],
                    axis=1)
    scene = Scene3D(
        **_static3(sc), kind="run", source=str(path),
        status=str(metrics.get("status", "unknown")), message=str(metrics.get("message") or ""),
        t=t, stage=np.nan_to_num(col("stage", 0)).astype(int),
        waypoint=np.nan_to_num(col("waypoint", 0)).astype(int),
        ee_boom=np.nan_to_num(col("ee_boom", -1), nan=-1).astype(int),
        body=np.column_stack([cols[f"body_{a}"] for a in _POSE3]),
        ref=np.column_stack([col(f"ref_{a}", math.nan) for a in _POSE3]),
        ee_ref=np.column_stack([col(f"ee_ref_{a}", math.nan) for a in "xyz"]),
        tips=tips, attached=per["attached"] > 0.5, tension=per["tension"],
        fos=np.full((rows, n), math.inf), grip_margin=np.full((rows, n), math.nan),
        force=per["force"], torque=per["torque"], torque_el=per["torque_el"],
        lateral=per["lateral"])
    _waypoint_starts(scene)
    return scene


def plan_scene3(sc: dict, source: str) -> Scene3D:
    """The stances of a 3D scenario that has not run (as :func:`plan_scene`)."""
    grasp = list(sc["grasp"])
    pose = np.array(sc["start"], float)
    anchors = sc["anchors"]
    frames = [(pose.copy(), list(grasp), 0, 0, -1)]
    for w in sc["waypoints"]:
        if w["kind"] == "body":
            pose = np.array(w["target"], float)
            frames.append((pose.copy(), list(grasp), w["number"], 0, -1))
        else:
            grasp[w["boom"]] = w["anchor"]
            frames.append((pose.copy(), list(grasp), w["number"], 1, w["boom"]))
    n, nb = len(frames), sc["n_booms"]
    nan = np.full((n, nb), math.nan)
    scene = Scene3D(
        **_static3(sc), kind="plan", source=source, status="planned",
        message="planned scenario: stances only, not simulated",
        t=np.arange(n, dtype=float), stage=np.array([f[3] for f in frames]),
        waypoint=np.array([f[2] for f in frames]), ee_boom=np.array([f[4] for f in frames]),
        body=np.array([f[0] for f in frames]), ref=np.array([f[0] for f in frames]),
        ee_ref=np.full((n, 3), math.nan),
        tips=np.array([[anchors[g] for g in f[1]] for f in frames]).reshape(n, nb, 3),
        attached=np.ones((n, nb), bool), tension=nan.copy(), fos=np.full((n, nb), math.inf),
        grip_margin=nan.copy(), force=nan.copy(), torque=nan.copy(), torque_el=nan.copy(),
        lateral=nan.copy())
    _waypoint_starts(scene)
    return scene


__all__ = ["BOX_CORNERS", "BOX_FACES", "Scene", "Scene3D", "decimated_rows", "find_runs",
           "is_run_folder", "load_scene", "plan_scene", "plan_scene3",
           "resolve_source", "simplify_mesh"]
