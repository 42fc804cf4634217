"""How close booms come to each other in 3D: segment-to-segment distances.

A boom is the straight segment from its shoulder to its grip (or its moving end-effector); its
section (:class:`reachbot.model.structure.BoomSection`) lies within
:attr:`~reachbot.model.structure.BoomSection.envelope_radius` of that line. Two booms touch when
their lines come closer than the sum of their envelope radii: that, not an exact crossing (which
has probability zero in space), is what a 3D stance or move must avoid.

Frames, units and arrays
------------------------
Every point is in one frame (the world frame ``C_w`` where the callers use them), in metres.
The functions broadcast over leading axes like NumPy ufuncs: ``p0``, ``p1``, ``q0``, ``q1`` of
shapes broadcasting to ``(..., 3)`` give distances of shape ``(...)``.
"""

from __future__ import annotations

import numpy as np

#: Squared length below which a segment counts as a point, m^2.
_POINT = 1e-24


def segment_distance(p0, p1, q0, q1) -> np.ndarray:
    """Least distance between the segments ``[p0, p1]`` and ``[q0, q1]``.

    The closest points ``p0 + s (p1 - p0)`` and ``q0 + t (q1 - q0)`` minimise the squared
    distance, a convex quadratic in ``(s, t)`` over the unit square: the unconstrained minimum of
    ``s`` along the first segment with ``t`` then fitted to it, each clamped to ``[0, 1]`` and the
    other refitted (the minimum of a convex quadratic over a square lies where this leads; the
    construction of Ericson, *Real-Time Collision Detection*, 2005, section 5.1.9). Parallel
    segments (a vanishing determinant) take ``s = 0``; a segment of zero length is its point.

    Parameters
    ----------
    p0, p1, q0, q1 : array_like
        End points, shapes broadcasting to ``(..., 3)``, m.

    Returns
    -------
    numpy.ndarray
        Distances, shape ``(...)``, m.
    """
    p0, p1, q0, q1 = (np.asarray(v, float) for v in (p0, p1, q0, q1))
    d1 = p1 - p0
    d2 = q1 - q0
    r = p0 - q0
    a = np.einsum("...i,...i->...", d1, d1)
    e = np.einsum("...i,...i->...", d2, d2)
    f = np.einsum("...i,...i->...", d2, r)
    c = np.einsum("...i,...i->...", d1, r)
    b = np.einsum("...i,...i->...", d1, d2)
    pa = a <= _POINT
    pe = e <= _POINT
    safe_a = np.where(pa, 1.0, a)
    safe_e = np.where(pe, 1.0, e)
    den = a * e - b * b
    # both segments proper: s from the unconstrained minimum (0 when parallel), then t
    s = np.where(den > 1e-12 * a * e, np.clip((b * f - c * e) / np.where(den > 0.0, den, 1.0), 0.0, 1.0), 0.0)
    t = (b * s + f) / safe_e
    low, high = t < 0.0, t > 1.0
    s = np.where(low, np.clip(-c / safe_a, 0.0, 1.0), np.where(high, np.clip((b - c) / safe_a, 0.0, 1.0), s))
    t = np.clip(t, 0.0, 1.0)
    # a point against a segment, or two points
    s = np.where(pe, np.clip(-c / safe_a, 0.0, 1.0), s)
    t = np.where(pe, 0.0, t)
    s = np.where(pa, 0.0, s)
    t = np.where(pa, np.where(pe, 0.0, np.clip(f / safe_e, 0.0, 1.0)), t)
    gap = (p0 + s[..., None] * d1) - (q0 + t[..., None] * d2)
    return np.sqrt(np.einsum("...i,...i->...", gap, gap))


def closest_booms(starts, ends, pairs=None):
    """The two booms that come closest to each other, at each of K configurations.

    Parameters
    ----------
    starts, ends : array_like
        Each boom's segment, shoulder to grip (or tip), shape (K, n, 3), m.
    pairs : sequence of (int, int), optional
        The pairs to compare (default every pair ``i < j``).

    Returns
    -------
    (numpy.ndarray, numpy.ndarray, numpy.ndarray)
        The least distance, shape (K,), m (``inf`` with fewer than two booms), and the two booms
        of that pair, shapes (K,) int64.
    """
    starts = np.asarray(starts, float)
    ends = np.asarray(ends, float)
    n = starts.shape[1]
    if pairs is None:
        pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    pairs = np.asarray(pairs, np.int64).reshape(-1, 2)
    k = starts.shape[0]
    if len(pairs) == 0:
        return np.full(k, np.inf), np.full(k, -1, np.int64), np.full(k, -1, np.int64)
    i, j = pairs[:, 0], pairs[:, 1]
    d = segment_distance(starts[:, i], ends[:, i], starts[:, j], ends[:, j])   # (K, pairs)
    best = np.argmin(d, axis=1)
    rows = np.arange(k)
    return d[rows, best], i[best], j[best]


__all__ = ["segment_distance", "closest_booms"]
