"""Compiled planar pose checks of the stance model (the planner's hot path).

:func:`pose_codes` is the compiled twin of
:meth:`reachbot.planning.stance_model.PlanarStanceModel.check_poses_reference` (NumPy, the
readable oracle it is tested against); :func:`reach_candidates` of the disc-box lattice of
:meth:`~reachbot.planning.stance_model.PlanarStanceModel.candidate_poses`.
"""

from __future__ import annotations

import math

import numpy as np

from reachbot._jit import jit, jit_cold

# the reason codes of reachbot.planning.stance_model (kept equal by a test)
OK = 0
TOO_LONG = 1
TOO_SHORT = 2
THROUGH_BODY = 3
CROSSING = 4
THROUGH_WALL = 5
BODY_IN_WALL = 6


@jit
def cross_segments(p0x, p0y, p1x, p1y, q0x, q0y, q1x, q1y, t_max):
    """Whether ``p0 + t (p1 - p0)``, ``t in [0, t_max]``, meets ``q0 + u (q1 - q0)``,
    ``u in [0, 1]`` (parallel segments never do); m."""
    rx = p1x - p0x
    ry = p1y - p0y
    sx = q1x - q0x
    sy = q1y - q0y
    den = rx * sy - ry * sx
    scale = abs(rx) + abs(ry) + abs(sx) + abs(sy)
    if not abs(den) > 1e-12 * scale * scale:
        return False
    dx = q0x - p0x
    dy = q0y - p0y
    t = (dx * sy - dy * sx) / den
    u = (dx * ry - dy * rx) / den
    return t >= 0.0 and t <= t_max and u >= 0.0 and u <= 1.0


@jit_cold
def pose_codes(poses, corners, signs, grips, all_corners, walls, b_min, b_max, clearance):
    """Reason code per pose for booms (shoulders ``corners``, body frame) holding ``grips``.

    Parameters
    ----------
    poses : numpy.ndarray, shape (K, 3)
    corners, signs, grips : numpy.ndarray, shape (m, 2)
        The booms' shoulders (body frame, m), the signs of those corners, their grips (m).
    all_corners : numpy.ndarray, shape (4, 2)
        The body outline (body frame, m), counter-clockwise.
    walls : numpy.ndarray, shape (W, 2, 2)
    b_min, b_max : float
        m.
    clearance : float
        m of each boom next to its grip where meeting a wall does not count.

    Returns
    -------
    numpy.ndarray of int64, shape (K,)
    """
    n_pose = poses.shape[0]
    m = corners.shape[0]
    n_wall = walls.shape[0]
    out = np.zeros(n_pose, np.int64)
    sh = np.empty((m, 2))
    length = np.empty(m)
    outline = np.empty((all_corners.shape[0], 2))
    for k in range(n_pose):
        x = poses[k, 0]
        y = poses[k, 1]
        c = math.cos(poses[k, 2])
        s = math.sin(poses[k, 2])
        long = False
        short = False
        inward = False
        for i in range(m):
            sh[i, 0] = x + c * corners[i, 0] - s * corners[i, 1]
            sh[i, 1] = y + s * corners[i, 0] + c * corners[i, 1]
            dx = grips[i, 0] - sh[i, 0]
            dy = grips[i, 1] - sh[i, 1]
            length[i] = math.sqrt(dx * dx + dy * dy)
            if length[i] > b_max:
                long = True
            if length[i] < b_min:
                short = True
            dbx = c * dx + s * dy
            dby = -s * dx + c * dy
            if dbx * signs[i, 0] < 0.0 and dby * signs[i, 1] < 0.0:
                inward = True
        if long:
            out[k] = TOO_LONG
            continue
        if short:
            out[k] = TOO_SHORT
            continue
        if inward:
            out[k] = THROUGH_BODY
            continue
        crossing = False
        for i in range(m):
            for j in range(i + 1, m):
                if cross_segments(sh[i, 0], sh[i, 1], grips[i, 0], grips[i, 1],
                                  sh[j, 0], sh[j, 1], grips[j, 0], grips[j, 1], 1.0):
                    crossing = True
        if crossing:
            out[k] = CROSSING
            continue
        wall = False
        for i in range(m):
            keep = 1.0 - clearance / max(length[i], 1e-9)
            for w in range(n_wall):
                if cross_segments(sh[i, 0], sh[i, 1], grips[i, 0], grips[i, 1], walls[w, 0, 0],
                                  walls[w, 0, 1], walls[w, 1, 0], walls[w, 1, 1], keep):
                    wall = True
        if wall:
            out[k] = THROUGH_WALL
            continue
        n_c = all_corners.shape[0]
        for i in range(n_c):
            outline[i, 0] = x + c * all_corners[i, 0] - s * all_corners[i, 1]
            outline[i, 1] = y + s * all_corners[i, 0] + c * all_corners[i, 1]
        touch = False
        for i in range(n_c):
            j = (i + 1) % n_c
            for w in range(n_wall):
                if cross_segments(outline[i, 0], outline[i, 1], outline[j, 0], outline[j, 1],
                                  walls[w, 0, 0], walls[w, 0, 1], walls[w, 1, 0], walls[w, 1, 1],
                                  1.0):
                    touch = True
        if touch:
            out[k] = BODY_IN_WALL
    return out


@jit_cold
def reach_candidates(corners, grips, headings, b_max, grid):
    """Lattice of body poses inside every reach disc, per heading (see ``candidate_poses``).

    Parameters
    ----------
    corners, grips : numpy.ndarray, shape (m, 2)
    headings : numpy.ndarray, shape (H,)
    b_max : float
    grid : int

    Returns
    -------
    numpy.ndarray, shape (K, 3)
        Positions rounded to 0.1 mm.
    """
    m = corners.shape[0]
    out = np.empty((headings.shape[0] * grid * grid, 3))
    n = 0
    cx = np.empty(m)
    cy = np.empty(m)
    for h in range(headings.shape[0]):
        phi = headings[h]
        c = math.cos(phi)
        s = math.sin(phi)
        lox = -math.inf
        loy = -math.inf
        hix = math.inf
        hiy = math.inf
        for i in range(m):
            cx[i] = grips[i, 0] - (c * corners[i, 0] - s * corners[i, 1])
            cy[i] = grips[i, 1] - (s * corners[i, 0] + c * corners[i, 1])
            lox = max(lox, cx[i] - b_max)
            loy = max(loy, cy[i] - b_max)
            hix = min(hix, cx[i] + b_max)
            hiy = min(hiy, cy[i] + b_max)
        if lox > hix or loy > hiy:
            continue
        for b in range(grid):          # y outer, x inner: the order of numpy.meshgrid
            for a in range(grid):
                fx = a / (grid - 1) if grid > 1 else 0.0
                fy = b / (grid - 1) if grid > 1 else 0.0
                px = np.round((lox + fx * (hix - lox)) * 1e4) / 1e4
                py = np.round((loy + fy * (hiy - loy)) * 1e4) / 1e4
                inside = True
                for i in range(m):
                    dx = px - cx[i]
                    dy = py - cy[i]
                    if math.sqrt(dx * dx + dy * dy) > b_max:
                        inside = False
                        break
                if inside:
                    out[n, 0] = px
                    out[n, 1] = py
                    out[n, 2] = phi
                    n += 1
    return out[:n].copy()
