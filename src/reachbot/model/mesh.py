"""Geometric queries on a triangle mesh: segment crossings and point distances, compiled.

The terrain of a 3D scenario (:mod:`reachbot.model.terrain`) is a triangle mesh; a boom is a
straight segment from its shoulder to its grip and the body a point (or a few points) that must
keep clear of the surface. These functions answer "does this boom pass through the rock?" and
"how far is this point from the rock?" on plain arrays, so that the compiled simulator can call
them; they are equally callable from Python. The queries are :data:`reachbot._jit.jit_cold`
functions, compiled once as functions of their own: a grid walk is too much code to inline
into the simulation loop (which would pay its compile time again, for a call made once per
boom and step), and the batch versions reuse the single ones' compiled code. Their helpers
are :data:`reachbot._jit.jit` (inlined into them). None allocates, except the batch
versions' outputs. Each has a readable NumPy twin, ``*_reference``, that tests every triangle
(brute force) and is the oracle of the tests.

Frames, units and arrays
------------------------
- Every position is in the world frame ``C_w`` (z up), in metres.
- ``tri``: the triangle corners, shape (F, 3, 3), float64, C-contiguous: ``tri[f, k]`` is corner
  ``k`` of triangle ``f``. The face normal ``(tri[f,1] - tri[f,0]) x (tri[f,2] - tri[f,0])``
  points into the free space (terrain convention); the queries below do not depend on it
  (a segment crossing a triangle from either side counts).
- The acceleration structure is a uniform grid of cubic cells (:func:`build_grid`), as plain
  arrays:

  ``origin`` (3,) float64
      The grid's lowest corner, m.
  ``cell`` float
      The edge of a cell, m.
  ``dims`` (3,) int64
      Cells along x, y, z: ``(nx, ny, nz)``. Cell ``(i, j, k)`` has the flat index
      ``c = (i * ny + j) * nz + k`` and spans ``origin + cell * [(i, j, k), (i+1, j+1, k+1)]``.
  ``cell_start`` (nx*ny*nz + 1,) int64, ``cell_faces`` (M,) int64
      Compressed rows: the triangles whose bounding box (padded by a hair) meets cell ``c`` are
      ``cell_faces[cell_start[c]:cell_start[c+1]]``, in increasing order.

  A triangle is listed in every cell its bounding box meets, so a cell's list is a superset of
  the triangles that cross it; the queries test those candidates exactly.

Segment test
------------
Möller–Trumbore (Möller and Trumbore, *Fast, minimum storage ray-triangle intersection*, 1997):
the segment ``o + t d``, ``0 <= t <= 1``, crosses triangle ``(a, b, c)`` at
``o + t d = a + u (b - a) + v (c - a)`` with ``u, v >= 0``, ``u + v <= 1``, solved by Cramer's
rule. Edges, corners and both ends of the segment count as crossings (a segment that grazes
an edge is reported); a segment in the plane of a triangle (determinant exactly zero) does not.
The *first* triangle is the one with the least ``t`` (ties: the lower index). The compiled
version walks the grid cells the segment passes through in order (Amanatides and Woo, *A fast
voxel traversal algorithm for ray tracing*, 1987) and stops at the first cell whose exit lies
beyond the best crossing found so far.

Point distance
--------------
The closest point of a triangle by its Voronoi regions (corners, edges, face; Ericson,
*Real-Time Collision Detection*, 2005, section 5.1.5). The compiled version visits grid cells
in rings of growing Chebyshev radius around the point's cell and stops when no unvisited cell
can hold a closer triangle. The NumPy twin uses another method (projection onto the plane when
it falls inside, otherwise the nearest of the three edges).
"""

from __future__ import annotations

import math

import numpy as np

from reachbot._jit import jit, jit_cold

#: Most cells of a grid :func:`build_grid` builds (16 MiB of ``cell_start``): past it the cells
#: are made larger. The 200,000-triangle tube of 5 m by 20 m fills 630,000 cells of 0.15 m.
MAX_GRID_CELLS = 1 << 21
#: Most (cell, triangle) entries of a grid (32 MiB of ``cell_faces``, some 300 MB at the peak
#: of the build): past it the cells are made larger. A well-shaped mesh has 2 to 8 entries per
#: triangle (the 20,000-triangle tube 5.1), so 200,000 triangles stay well within it; a mesh
#: of a few huge triangles over small ones reaches it first.
MAX_GRID_ENTRIES = 1 << 22


# --- grid ---------------------------------------------------------------------------------------
def build_grid(tri: np.ndarray, cell: float | None = None):
    """The uniform grid over a mesh's triangles that the compiled queries walk.

    Parameters
    ----------
    tri : numpy.ndarray, shape (F, 3, 3)
        Triangle corners in ``C_w``, m; finite, ``F >= 1``.
    cell : float, optional
        Cell edge, m. Default: the mean over the triangles of their bounding box's largest side
        (a triangle then meets about 2 to 8 cells, a cell holds a handful of triangles). It is
        enlarged when the grid would pass :data:`MAX_GRID_CELLS` cells or
        :data:`MAX_GRID_ENTRIES` entries (a mesh with a few very large triangles).

    Returns
    -------
    tuple
        ``(origin (3,) float64, cell float, dims (3,) int64, cell_start (C+1,) int64,
        cell_faces (M,) int64)``, the arrays described in the module docstring, read-only
        (the type the compiled queries are compiled for, as a :class:`~reachbot.scenario.
        terrain.Terrain` holds them). The box of the grid holds every triangle with a margin
        of ``1e-7`` of the mesh's size.
    """
    tri = np.ascontiguousarray(tri, dtype=np.float64)
    lo_f, hi_f = tri.min(axis=1), tri.max(axis=1)
    lo, hi = lo_f.min(axis=0), hi_f.max(axis=0)
    size = float(np.max(hi - lo))
    margin = 1e-7 * max(size, 1e-3)
    lo = lo - margin
    hi = hi + margin
    extent = hi - lo
    if cell is None:
        cell = float(np.mean(np.max(hi_f - lo_f, axis=1)))
    cell = max(float(cell), 1e-6 * float(np.max(extent)))
    volume = float(np.prod(extent))
    cell = max(cell, (volume / MAX_GRID_CELLS) ** (1.0 / 3.0) * 1.0001)
    pad = margin * 0.5
    while True:
        dims = np.maximum(np.ceil(extent / cell).astype(np.int64), 1)
        i0 = np.clip(np.floor((lo_f - pad - lo) / cell).astype(np.int64), 0, dims - 1)
        i1 = np.clip(np.floor((hi_f + pad - lo) / cell).astype(np.int64), 0, dims - 1)
        span = i1 - i0 + 1
        counts = span[:, 0] * span[:, 1] * span[:, 2]
        total = int(counts.sum())
        if int(np.prod(dims)) <= MAX_GRID_CELLS and total <= MAX_GRID_ENTRIES:
            break
        cell *= 1.5
    face = np.repeat(np.arange(len(tri), dtype=np.int64), counts)
    first = np.cumsum(counts) - counts
    local = np.arange(total, dtype=np.int64) - np.repeat(first, counts)
    sx, sy = span[face, 0], span[face, 1]
    ix = i0[face, 0] + local % sx
    rest = local // sx
    iy = i0[face, 1] + rest % sy
    iz = i0[face, 2] + rest // sy
    flat = (ix * dims[1] + iy) * dims[2] + iz
    order = np.argsort(flat, kind="stable")
    cell_faces = np.ascontiguousarray(face[order])
    n_cells = int(np.prod(dims))
    cell_start = np.zeros(n_cells + 1, dtype=np.int64)
    np.cumsum(np.bincount(flat, minlength=n_cells), out=cell_start[1:])
    arrays = (np.ascontiguousarray(lo, dtype=np.float64), dims, cell_start, cell_faces)
    for a in arrays:
        a.setflags(write=False)
    return arrays[0], float(cell), dims, cell_start, cell_faces


# --- compiled primitives (inlined) --------------------------------------------------------------
@jit
def _crossing(ox, oy, oz, dx, dy, dz, tri, f):
    """Parameter ``t`` in [0, 1] at which ``o + t d`` crosses triangle ``f``; inf if none."""
    ax, ay, az = tri[f, 0, 0], tri[f, 0, 1], tri[f, 0, 2]
    e1x, e1y, e1z = tri[f, 1, 0] - ax, tri[f, 1, 1] - ay, tri[f, 1, 2] - az
    e2x, e2y, e2z = tri[f, 2, 0] - ax, tri[f, 2, 1] - ay, tri[f, 2, 2] - az
    px, py, pz = dy * e2z - dz * e2y, dz * e2x - dx * e2z, dx * e2y - dy * e2x
    det = e1x * px + e1y * py + e1z * pz
    if det == 0.0:
        return math.inf
    inv = 1.0 / det
    sx, sy, sz = ox - ax, oy - ay, oz - az
    u = (sx * px + sy * py + sz * pz) * inv
    if u < 0.0 or u > 1.0:
        return math.inf
    qx, qy, qz = sy * e1z - sz * e1y, sz * e1x - sx * e1z, sx * e1y - sy * e1x
    v = (dx * qx + dy * qy + dz * qz) * inv
    if v < 0.0 or u + v > 1.0:
        return math.inf
    t = (e2x * qx + e2y * qy + e2z * qz) * inv
    if t < 0.0 or t > 1.0:
        return math.inf
    return t


@jit
def _first_crossing(ox, oy, oz, dx, dy, dz, tri, origin, cell, dims, cell_start, cell_faces):
    """First triangle crossed by ``o + t d``, ``0 <= t <= 1``, walking the grid; -1 if none."""
    nx, ny, nz = dims[0], dims[1], dims[2]
    gx, gy, gz = origin[0], origin[1], origin[2]
    # clip the segment to the grid's box (slabs)
    t0, t1 = 0.0, 1.0
    for a in range(3):
        o = ox if a == 0 else (oy if a == 1 else oz)
        d = dx if a == 0 else (dy if a == 1 else dz)
        lo = origin[a]
        hi = origin[a] + cell * dims[a]
        if d == 0.0:
            if o < lo or o > hi:
                return -1
        else:
            ta, tb = (lo - o) / d, (hi - o) / d
            if ta > tb:
                ta, tb = tb, ta
            t0 = max(t0, ta)
            t1 = min(t1, tb)
    if t0 > t1:
        return -1
    ex, ey, ez = ox + t0 * dx, oy + t0 * dy, oz + t0 * dz
    ix = min(max(int(math.floor((ex - gx) / cell)), 0), nx - 1)
    iy = min(max(int(math.floor((ey - gy) / cell)), 0), ny - 1)
    iz = min(max(int(math.floor((ez - gz) / cell)), 0), nz - 1)
    # per axis: step, parameter of the next cell boundary, parameter across one cell
    sx, tmx, tdx = 0, math.inf, math.inf
    if dx > 0.0:
        sx, tmx, tdx = 1, (gx + (ix + 1) * cell - ox) / dx, cell / dx
    elif dx < 0.0:
        sx, tmx, tdx = -1, (gx + ix * cell - ox) / dx, -cell / dx
    sy, tmy, tdy = 0, math.inf, math.inf
    if dy > 0.0:
        sy, tmy, tdy = 1, (gy + (iy + 1) * cell - oy) / dy, cell / dy
    elif dy < 0.0:
        sy, tmy, tdy = -1, (gy + iy * cell - oy) / dy, -cell / dy
    sz, tmz, tdz = 0, math.inf, math.inf
    if dz > 0.0:
        sz, tmz, tdz = 1, (gz + (iz + 1) * cell - oz) / dz, cell / dz
    elif dz < 0.0:
        sz, tmz, tdz = -1, (gz + iz * cell - oz) / dz, -cell / dz
    best_t = math.inf
    best_f = -1
    while True:
        c = (ix * ny + iy) * nz + iz
        for k in range(cell_start[c], cell_start[c + 1]):
            f = cell_faces[k]
            t = _crossing(ox, oy, oz, dx, dy, dz, tri, f)
            if t < best_t or (t == best_t and t < math.inf and f < best_f):
                best_t = t
                best_f = f
        t_exit = min(tmx, min(tmy, tmz))
        if best_f >= 0 and best_t <= t_exit:
            return best_f
        if t_exit >= t1:
            return best_f
        if tmx <= tmy and tmx <= tmz:
            ix += sx
            if ix < 0 or ix >= nx:
                return best_f
            tmx += tdx
        elif tmy <= tmz:
            iy += sy
            if iy < 0 or iy >= ny:
                return best_f
            tmy += tdy
        else:
            iz += sz
            if iz < 0 or iz >= nz:
                return best_f
            tmz += tdz


@jit
def _closest_on_triangle(px, py, pz, tri, f):
    """Closest point of triangle ``f`` to ``p`` (Voronoi regions), as three floats."""
    ax, ay, az = tri[f, 0, 0], tri[f, 0, 1], tri[f, 0, 2]
    bx, by, bz = tri[f, 1, 0], tri[f, 1, 1], tri[f, 1, 2]
    cx, cy, cz = tri[f, 2, 0], tri[f, 2, 1], tri[f, 2, 2]
    abx, aby, abz = bx - ax, by - ay, bz - az
    acx, acy, acz = cx - ax, cy - ay, cz - az
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return ax, ay, az
    bpx, bpy, bpz = px - bx, py - by, pz - bz
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return bx, by, bz
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        s = d1 / (d1 - d3)
        return ax + s * abx, ay + s * aby, az + s * abz
    cpx, cpy, cpz = px - cx, py - cy, pz - cz
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:
        return cx, cy, cz
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        s = d2 / (d2 - d6)
        return ax + s * acx, ay + s * acy, az + s * acz
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and d4 - d3 >= 0.0 and d5 - d6 >= 0.0:
        s = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return bx + s * (cx - bx), by + s * (cy - by), bz + s * (cz - bz)
    den = 1.0 / (va + vb + vc)
    v = vb * den
    w = vc * den
    return (ax + v * abx + w * acx, ay + v * aby + w * acy, az + v * abz + w * acz)


@jit
def _nearest(px, py, pz, tri, origin, cell, dims, cell_start, cell_faces, max_distance):
    """Nearest triangle to ``p``: ``(face, x, y, z, squared distance)``, by rings of cells, up
    to ``max_distance`` (beyond it the result is whatever was found, or -1)."""
    nx, ny, nz = dims[0], dims[1], dims[2]
    gx, gy, gz = origin[0], origin[1], origin[2]
    qx = min(max(px, gx), gx + cell * nx)
    qy = min(max(py, gy), gy + cell * ny)
    qz = min(max(pz, gz), gz + cell * nz)
    box2 = (px - qx) ** 2 + (py - qy) ** 2 + (pz - qz) ** 2
    ix = min(max(int(math.floor((qx - gx) / cell)), 0), nx - 1)
    iy = min(max(int(math.floor((qy - gy) / cell)), 0), ny - 1)
    iz = min(max(int(math.floor((qz - gz) / cell)), 0), nz - 1)
    r_max = max(max(ix, nx - 1 - ix), max(max(iy, ny - 1 - iy), max(iz, nz - 1 - iz)))
    best_f = -1
    best_d2 = math.inf
    bx, by, bz = math.nan, math.nan, math.nan
    for r in range(r_max + 1):
        # every cell of ring r is at least (r - 1) cells from the point's (clamped) cell, and
        # the clamped point is the point's projection on the grid's box
        if r >= 1:
            bound2 = box2 + ((r - 1) * cell) ** 2
            if best_d2 <= bound2 or bound2 > max_distance * max_distance:
                break
        for i in range(max(ix - r, 0), min(ix + r, nx - 1) + 1):
            for j in range(max(iy - r, 0), min(iy + r, ny - 1) + 1):
                if abs(i - ix) == r or abs(j - iy) == r:  # a side of the ring: every layer
                    k0, k1, k_step = max(iz - r, 0), min(iz + r, nz - 1), 1
                else:  # inside the ring's xy square only its bottom and top layers belong to it
                    k0, k1, k_step = iz - r, iz + r, max(2 * r, 1)
                for k in range(k0, k1 + 1, k_step):
                    if k < 0 or k >= nz:
                        continue
                    c = (i * ny + j) * nz + k
                    for e in range(cell_start[c], cell_start[c + 1]):
                        f = cell_faces[e]
                        cx, cy, cz = _closest_on_triangle(px, py, pz, tri, f)
                        d2 = (px - cx) ** 2 + (py - cy) ** 2 + (pz - cz) ** 2
                        if d2 < best_d2 or (d2 == best_d2 and f < best_f):
                            best_d2 = d2
                            best_f = f
                            bx, by, bz = cx, cy, cz
    return best_f, bx, by, bz, best_d2


# --- compiled queries ---------------------------------------------------------------------------
@jit_cold
def segment_hits(p0, p1, tri, origin, cell, dims, cell_start, cell_faces, skip_end):
    """First triangle the segment ``p0 -> p1`` crosses, ignoring its last ``skip_end`` metres.

    Parameters
    ----------
    p0, p1 : numpy.ndarray, shape (3,)
        Segment ends in ``C_w``, m (a boom: shoulder ``p0``, grip ``p1``).
    tri : numpy.ndarray, shape (F, 3, 3)
        Triangle corners in ``C_w``, m.
    origin, cell, dims, cell_start, cell_faces
        The grid of :func:`build_grid` over ``tri``.
    skip_end : float
        Length at the ``p1`` end that is not tested, m (a grip sits on the surface, or a few
        millimetres inside it, so the boom's last few millimetres always touch the rock). The
        segment tested is ``p0 -> p0 + (L - skip_end) / L (p1 - p0)`` with ``L = |p1 - p0|``.

    Returns
    -------
    int
        Index of the triangle crossed nearest ``p0``; -1 if none, if ``L = 0`` or if
        ``L <= skip_end``.
    """
    dx, dy, dz = p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]
    length = math.sqrt(dx * dx + dy * dy + dz * dz)
    if not length > skip_end or length == 0.0:
        return -1
    if skip_end > 0.0:
        s = (length - skip_end) / length
        dx, dy, dz = dx * s, dy * s, dz * s
    return _first_crossing(p0[0], p0[1], p0[2], dx, dy, dz, tri, origin, cell, dims,
                           cell_start, cell_faces)


@jit_cold
def segments_hit(P0, P1, tri, origin, cell, dims, cell_start, cell_faces, skip_end):
    """:func:`segment_hits` for many segments.

    Parameters
    ----------
    P0, P1 : numpy.ndarray, shape (n, 3)
        Segment ends in ``C_w``, m.
    tri, origin, cell, dims, cell_start, cell_faces, skip_end
        As in :func:`segment_hits`.

    Returns
    -------
    numpy.ndarray, shape (n,), int64
        First triangle crossed by each segment, -1 for none.
    """
    n = P0.shape[0]
    out = np.empty(n, dtype=np.int64)
    for i in range(n):
        out[i] = segment_hits(P0[i], P1[i], tri, origin, cell, dims, cell_start, cell_faces,
                              skip_end)
    return out


@jit_cold
def nearest_point(point, tri, origin, cell, dims, cell_start, cell_faces, max_distance):
    """Nearest triangle and closest point of the mesh to a point.

    Parameters
    ----------
    point : numpy.ndarray, shape (3,)
        Position in ``C_w``, m.
    tri, origin, cell, dims, cell_start, cell_faces
        As in :func:`segment_hits`.
    max_distance : float
        Search radius, m: the search stops there (``math.inf``: the whole mesh). A clearance
        check only needs to know whether the surface is nearer than a margin, and the search
        costs about the cube of its radius in cells.

    Returns
    -------
    (int, float, float, float, float)
        ``(face, x, y, z, distance)``: the nearest triangle (ties: the lower index), its closest
        point in ``C_w`` (m) and the distance to it (m); ``(-1, nan, nan, nan, inf)`` when no
        triangle is within ``max_distance``.
    """
    f, x, y, z, d2 = _nearest(point[0], point[1], point[2], tri, origin, cell, dims,
                              cell_start, cell_faces, max_distance)
    if f < 0 or d2 > max_distance * max_distance:
        return -1, math.nan, math.nan, math.nan, math.inf
    return f, x, y, z, math.sqrt(d2)


@jit_cold
def point_distance(point, tri, origin, cell, dims, cell_start, cell_faces, max_distance):
    """Distance from a point to the mesh (body clearance).

    Parameters
    ----------
    point : numpy.ndarray, shape (3,)
        Position in ``C_w``, m.
    tri, origin, cell, dims, cell_start, cell_faces
        As in :func:`segment_hits`.
    max_distance : float
        Search radius, m (``math.inf`` for the exact distance wherever the point is).

    Returns
    -------
    float
        Least distance to any triangle, m (unsigned: which side is the normals' business);
        ``inf`` if it is more than ``max_distance``.
    """
    return nearest_point(point, tri, origin, cell, dims, cell_start, cell_faces,
                         max_distance)[4]


@jit_cold
def nearest_faces(points, tri, origin, cell, dims, cell_start, cell_faces):
    """:func:`nearest_point` for many points, over the whole mesh.

    Parameters
    ----------
    points : numpy.ndarray, shape (n, 3)
        Positions in ``C_w``, m; C-contiguous.
    tri, origin, cell, dims, cell_start, cell_faces
        As in :func:`segment_hits`.

    Returns
    -------
    face : numpy.ndarray, shape (n,), int64
        Index of the nearest triangle (ties: the lower index).
    closest : numpy.ndarray, shape (n, 3)
        Closest point of the mesh in ``C_w``, m.
    distance : numpy.ndarray, shape (n,)
        Distance from each point to ``closest``, m.
    """
    n = points.shape[0]
    face = np.empty(n, dtype=np.int64)
    closest = np.empty((n, 3))
    distance = np.empty(n)
    for i in range(n):
        f, x, y, z, d = nearest_point(points[i], tri, origin, cell, dims, cell_start,
                                      cell_faces, math.inf)
        face[i] = f
        closest[i, 0], closest[i, 1], closest[i, 2] = x, y, z
        distance[i] = d
    return face, closest, distance


# --- NumPy twins (brute force over every triangle) ---------------------------------------------
def _crossings_reference(o, d, tri):
    """Möller–Trumbore against every triangle at once: ``t`` per triangle, inf where none."""
    a = tri[:, 0]
    e1 = tri[:, 1] - a
    e2 = tri[:, 2] - a
    p = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, p)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / det
        s = o - a
        u = np.einsum("ij,ij->i", s, p) * inv
        q = np.cross(s, e1)
        v = (q @ d) * inv
        t = np.einsum("ij,ij->i", e2, q) * inv
        ok = (det != 0.0) & (u >= 0.0) & (u <= 1.0) & (v >= 0.0) & (u + v <= 1.0)
        ok &= (t >= 0.0) & (t <= 1.0)
    return np.where(ok, t, np.inf)


def segment_hits_reference(p0, p1, tri, origin=None, cell=None, dims=None, cell_start=None,
                           cell_faces=None, skip_end=0.0):
    """NumPy twin of :func:`segment_hits`: every triangle tested (the grid arguments are
    accepted and ignored, so that the call is the same)."""
    p0 = np.asarray(p0, dtype=np.float64)
    d = np.asarray(p1, dtype=np.float64) - p0
    length = float(np.sqrt(d @ d))
    if not length > skip_end or length == 0.0:
        return -1
    if skip_end > 0.0:
        d = d * ((length - skip_end) / length)
    t = _crossings_reference(p0, d, np.asarray(tri, dtype=np.float64))
    first = int(np.argmin(t))  # argmin returns the lowest index of equal values
    return first if np.isfinite(t[first]) else -1


def segments_hit_reference(P0, P1, tri, origin=None, cell=None, dims=None, cell_start=None,
                           cell_faces=None, skip_end=0.0):
    """NumPy twin of :func:`segments_hit`."""
    return np.array([segment_hits_reference(a, b, tri, skip_end=skip_end)
                     for a, b in zip(np.asarray(P0), np.asarray(P1))], dtype=np.int64)


def _closest_reference(p, tri):
    """Closest point of every triangle to ``p``: shape (F, 3).

    Inside the triangle's prism the closest point is the projection on its plane; outside it,
    the closest point of the nearest of the three edges.
    """
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    n = np.cross(b - a, c - a)
    nn = np.einsum("ij,ij->i", n, n)
    proj = p - (np.einsum("ij,ij->i", p - a, n) / nn)[:, None] * n
    # barycentric coordinates of the projection: signed areas of the sub-triangles
    wa = np.einsum("ij,ij->i", np.cross(c - b, proj - b), n)
    wb = np.einsum("ij,ij->i", np.cross(a - c, proj - c), n)
    wc = np.einsum("ij,ij->i", np.cross(b - a, proj - a), n)
    inside = (wa >= 0.0) & (wb >= 0.0) & (wc >= 0.0)
    best = proj.copy()
    best_d2 = np.where(inside, np.einsum("ij,ij->i", p - proj, p - proj), np.inf)
    for s, e in ((a, b), (b, c), (c, a)):
        edge = e - s
        t = np.clip(np.einsum("ij,ij->i", p - s, edge) / np.einsum("ij,ij->i", edge, edge),
                    0.0, 1.0)
        q = s + t[:, None] * edge
        d2 = np.einsum("ij,ij->i", p - q, p - q)
        better = ~inside & (d2 < best_d2)
        best[better] = q[better]
        best_d2[better] = d2[better]
    return best, best_d2


def nearest_point_reference(point, tri, origin=None, cell=None, dims=None, cell_start=None,
                            cell_faces=None, max_distance=math.inf):
    """NumPy twin of :func:`nearest_point` (grid arguments accepted and ignored)."""
    q, d2 = _closest_reference(np.asarray(point, dtype=np.float64),
                               np.asarray(tri, dtype=np.float64))
    f = int(np.argmin(d2))
    d = float(np.sqrt(d2[f]))
    if not d <= max_distance:
        return -1, math.nan, math.nan, math.nan, math.inf
    return f, float(q[f, 0]), float(q[f, 1]), float(q[f, 2]), d


def point_distance_reference(point, tri, origin=None, cell=None, dims=None, cell_start=None,
                             cell_faces=None, max_distance=math.inf):
    """NumPy twin of :func:`point_distance` (grid arguments accepted and ignored)."""
    return nearest_point_reference(point, tri, max_distance=max_distance)[4]


def nearest_faces_reference(points, tri, origin=None, cell=None, dims=None, cell_start=None,
                            cell_faces=None):
    """NumPy twin of :func:`nearest_faces` (grid arguments accepted and ignored)."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    tri = np.asarray(tri, dtype=np.float64)
    face = np.empty(len(points), dtype=np.int64)
    closest = np.empty((len(points), 3))
    distance = np.empty(len(points))
    for i, p in enumerate(points):
        q, d2 = _closest_reference(p, tri)
        f = int(np.argmin(d2))
        face[i], closest[i], distance[i] = f, q[f], np.sqrt(d2[f])
    return face, closest, distance
