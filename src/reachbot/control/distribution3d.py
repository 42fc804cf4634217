"""Force distribution with internal forces in 3D: ``pretension`` and a constrained QP.

The spatial counterparts of :mod:`reachbot.control.distribution` (read its notes first) for a
robot with any number of booms on two-axis shoulders (:mod:`reachbot.model.spatial`). ``m``
anchored booms give ``3 m`` unknown contact forces ``x_i`` (the wall's force on the tip, ``C_w``)
and six equalities ``H x = w`` (``H = [G_1 ... G_m]``, ``G_i = [I; S(c_i - p)]``).

Boom coordinates
----------------
Each anchored boom has the orthonormal world triad ``u_i`` (axis, shoulder to tip),
``e_alpha_i``, ``e_beta_i`` (:func:`reachbot.model.spatial.boom_triad`), so
``x_i = t_i u_i + a_i e_alpha_i + c_i e_beta_i`` with the axial tension ``t_i = u_i . x_i``
(N, positive pulling) and the lateral load ``l_i = (a_i, c_i)``. The efforts are
``tau_i = -J_i^T x_i``: ``f_b = -t``, ``tau_alpha = -b cos(beta) a``, ``tau_beta = -b c``. Both
QPs below are solved in the variables ``y = (t_0, a_0, c_0, t_1, ...)``, where the Hessian is
diagonal, by the planar Goldfarb-Idnani solver on caller-owned work arrays
(:func:`reachbot.control.distribution.gi_qp_work`).

Limits
------
Per boom the effort limits are ``limits[i] = (tau_alpha, tau_beta, f_b)`` (N m, N m, N), each
tightened by the scalar ``settings[S_TORQUE_LIMIT]`` / ``settings[S_FORCE_LIMIT]`` of
:func:`reachbot.control.distribution.distribution_settings` (``inf`` there by default), so
``la_i, lb_i, F_i``. ``inf`` disables a row.

``pretension`` (:data:`PRETENSION`)
    Booms as tension members, floor ``t_min = settings[S_PRETENSION]``, ceiling
    ``t_hi,i = min(settings[S_T_MAX], F_i)``:

    1. If a *pure-tension* distribution exists (``x_i = t_i u_i``: no lateral load, no revolute
       torque, no bending) with every ``t_min <= t_i <= t_hi,i``, take the one of least
       ``sum t_i^2``: minimise ``1/2 sum t_i^2`` subject to ``A t = w`` (``A`` the 6 x m
       tension wrenches ``(u_i, r_i x u_i)``) and the bounds. Six booms give at most one
       (``t = A^-1 w``); fewer than six only for a wrench in the range of ``A``; seven or more
       hold an internal tension.
    2. Otherwise the booms are also loaded sideways, as little as possible::

           minimise    sum_i ( a_i^2 + c_i^2 + eps t_i^2 )      (eps = PRETENSION_EPS = 1e-3)
           subject to  H x = w
                       t_min <= t_i <= t_hi,i
                       |a_i| b_i cos(beta_i) <= la_i,   |c_i| b_i <= lb_i   (revolute torques)

    The result is ``H^dagger w`` plus an internal force (``x - H^dagger w`` lies in the null
    space of ``H``). No grip cone, no bending rows (as in the plane: ``qp`` has them).

``qp`` (:data:`QP`)
    The constrained optimum of the planar ``qp`` in 3D::

        minimise    1/2 sum_i [ (t_i - T)^2 + kappa (a_i^2 + c_i^2) ]   (T: S_PRETENSION)
        subject to  H x = w
                    max(-P_cr(b_i)/FoS, -F_i) <= t_i <= min(T_max, F_i)
                    |a_i| b_i cos(beta_i) <= la_i,   |c_i| b_i <= lb_i
                    b_i (n_k . l_i) + cos(pi/N) (S/A) t_i              <= cos(pi/N) M_y/FoS
                    b_i (n_k . l_i) - cos(pi/N) (S/A + M_y/P_cr(b_i)) t_i <= cos(pi/N) M_y/FoS
                    d_j . x_i <= mu cos(pi/F) (n_i . x_i + F_adh)                (grip cone)

    for the ``N = BEND_FACES`` unit directions ``n_k = (cos 2 pi k/N, sin 2 pi k/N)`` of the
    lateral plane ``(e_alpha, e_beta)`` and the ``F = CONE_FACES`` tangent directions
    ``d_j = cos(2 pi j/F) e_1 + sin(2 pi j/F) e_2`` at the anchor (:func:`cone_tangents`).

    *Bending.* The root moment of a boom is ``b |l|`` with the Euclidean ``|l|``; the planar
    rows bound it by ``rho(t) = M_y/FoS - (S/A) t`` (tension side) and
    ``M_y/FoS + (S/A + M_y/P_cr) t`` (the beam-column tangent, see the planar notes). Here
    ``b |l| <= rho`` (a disc of radius ``rho / b`` in the lateral plane, a second-order cone) is
    replaced by the regular ``N``-gon *inscribed* in that disc: the ``N`` half-planes
    ``n_k . l <= cos(pi/N) rho / b`` meet at vertices on the circle, so every feasible ``l`` has
    ``|l| <= rho / b`` (conservative: every failure mode of
    :func:`reachbot.model.structure.boom_fos` keeps at least ``FoS``, with the lateral load's
    magnitude ``|l|``), and the polygon contains the disc of radius ``cos(pi/N) rho / b``: at
    most ``1 - cos(pi/8) = 7.6 %`` of the lateral capacity is given away with ``N = 8``. A
    per-component bound ``|a|, |c| <= rho / b`` would not be conservative (``sqrt 2`` too much on
    the diagonals). The section is the planar one (``E I_min``, ``S_min``): the orientation of
    the section about the boom axis is not modelled, so the weakest values are used.

    *Grip cone.* The ball-joint gripper holds while ``|x_t| <= mu (x_n + F_adh)`` with
    ``x_n = n . x`` along the anchor's surface normal ``n`` (out of the surface, into the free
    space) and ``x_t`` the rest (the 3D form of the planar two-face cone). It is replaced by
    the inscribed ``F``-faced pyramid (faces ``d_j . x_t <= cos(pi/F) mu (x_n + F_adh)``, edges
    on the cone): conservative by the same argument; the rows are scaled to unit normals.
    ``settings[S_GRIP] = 0`` drops them; ``M_y = inf`` drops the bending rows.

At most ``3 n`` variables, 6 equalities and ``ROWS_PER_BOOM n`` inequalities. The equalities are
first replaced by an orthonormal basis of their span (:func:`_orthonormal_equalities`): rows
that depend on the others (fewer than six tension members, booms through the centre of mass or
through one line) are dropped when consistent and prove the problem infeasible when not. Status
codes as in the plane: :data:`OPTIMAL` (0), :data:`INFEASIBLE` (1), :data:`NUMERICAL` (2). On a
status other than ``OPTIMAL`` the contact forces written are the effort-weighted least-norm
forces (:func:`reachbot.control.spatial.distributed_forces` with the weights of
:func:`reachbot.control.spatial.contact_compliance`, the 3D ``weighted``), so a controller still
has a command that asks each joint in proportion to its limit. (The planar distributions fall
back to ``H^dagger``: the plane has no weighted distribution.)

Nothing here allocates: :func:`distribute3` is compiled without numba's runtime
(:data:`reachbot._jit.jit_loop`), so it can be called from the simulation loop; every work array
comes from :func:`scratch3d`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import types
from numba.extending import overload

from reachbot._jit import jit, jit_loop
from reachbot.control.distribution import (
    INFEASIBLE, NUMERICAL, OPTIMAL, PRETENSION_EPS, S_ADHESION, S_EI, S_FORCE_LIMIT, S_FOS, S_GRIP,
    S_K, S_KAPPA, S_KNOCKDOWN, S_M_YIELD, S_MU, S_PRETENSION, S_S_OVER_A, S_T_MAX, S_TORQUE_LIMIT,
    MAX_ITER, STATUS_NAMES, gi_qp_work,
)
from reachbot.control.methods import PRETENSION, QP
from reachbot.control.spatial import distributed_forces
from reachbot.model.structure import euler_load


#: Faces of the polygon that bounds the lateral load in the bending rows.
BEND_FACES = 8
#: Faces of the pyramid inscribed in the grip's friction cone.
CONE_FACES = 8
#: Inequality rows per anchored boom: tension 2, torques 4, bending 2 BEND_FACES, cone.
ROWS_PER_BOOM = 6 + 2 * BEND_FACES + CONE_FACES
__all__ = ["BEND_FACES", "CONE_FACES", "INFEASIBLE", "NUMERICAL",
           "OPTIMAL", "ROWS_PER_BOOM", "STATUS_NAMES", "cone_tangents",
           "distribute3", "pretension3", "qp3", "scratch3d"]


def scratch3d(n_booms: int) -> tuple:
    """Work arrays of :func:`distribute3` for up to ``n_booms`` booms, as one tuple ``work``.

    ``(gd, g0, y, ce, ce0, ci, ci0, J, R, d, z, r, u, act, s, inactive, idx, C, M, lam)``:
    the QP's Hessian diagonal, linear term and solution (``3 n``); its equality rows (6, ``3 n``)
    and constants; inequality rows (``ROWS_PER_BOOM n``, ``3 n``) and constants; the solver's
    work (:func:`reachbot.control.distribution.gi_qp_work`); the anchored booms' indices; the
    weights (n, 3, 3), matrix (6, 6) and multiplier (6,) of the ``weighted`` fallback. Sizes
    only: the contents need no initialisation.
    """
    n = int(n_booms)
    nv = 3 * n
    rows = max(ROWS_PER_BOOM * n, 1)
    return (np.zeros(nv), np.zeros(nv), np.zeros(nv), np.zeros((6, nv)), np.zeros(6),
            np.zeros((rows, nv)), np.zeros(rows), np.zeros((nv, nv)), np.zeros((nv, nv)),
            np.zeros(nv), np.zeros(nv), np.zeros(nv + 1), np.zeros(nv + 1),
            np.zeros(nv + 1, dtype=np.int64), np.zeros(rows), np.ones(rows, dtype=np.bool_),
            np.zeros(n, dtype=np.int64), np.zeros((n, 3, 3)), np.zeros((6, 6)), np.zeros(6))


@jit
def cone_tangents(nx, ny, nz):
    """Unit normal and the tangent basis ``e_1, e_2`` of the grip pyramid at a normal ``n``.

    ``n`` is normalised; ``e_1 = n x a / |n x a|`` with ``a`` the coordinate axis of least
    ``|n_k|`` (the first on a tie), ``e_2 = n x e_1``.

    Returns
    -------
    (float, float, float, float, float, float, float, float, float)
        ``n``, ``e_1``, ``e_2``.
    """
    inv = 1.0 / math.sqrt(nx * nx + ny * ny + nz * nz)
    nx *= inv
    ny *= inv
    nz *= inv
    ax, ay, az = abs(nx), abs(ny), abs(nz)
    if ax <= ay and ax <= az:         # a = x: n x a = (0, nz, -ny)
        e1x, e1y, e1z = 0.0, nz, -ny
    elif ay <= az:                    # a = y: n x a = (-nz, 0, nx)
        e1x, e1y, e1z = -nz, 0.0, nx
    else:                             # a = z: n x a = (ny, -nx, 0)
        e1x, e1y, e1z = ny, -nx, 0.0
    inv = 1.0 / math.sqrt(e1x * e1x + e1y * e1y + e1z * e1z)
    e1x *= inv
    e1y *= inv
    e1z *= inv
    return (nx, ny, nz, e1x, e1y, e1z,
            ny * e1z - nz * e1y, nz * e1x - nx * e1z, nx * e1y - ny * e1x)


@jit
def _new_row(ci, q, nv):
    """Clear the leading ``nv`` entries of row ``q`` of ``ci``."""
    for j in range(nv):
        ci[q, j] = 0.0


@jit
def _orthonormal_equalities(ce, ce0, nv, tol):
    """Replace the six equality rows ``ce[k] . y + ce0[k] = 0`` (leading ``nv`` columns) by an
    orthonormal basis of their span (classical Gram-Schmidt, twice), in place.

    A row whose remainder is below ``1e-10`` of the largest row norm is dependent on the earlier
    ones (booms through one line, fewer tension members than six, a boom through the centre of
    mass): it is dropped if its remaining constant is within ``tol`` and makes the system
    inconsistent otherwise. The solver then sees only independent equalities, which it needs:
    a row of rounding errors would otherwise read as a genuine constraint.

    Returns
    -------
    int
        The number of independent rows (the first rows of ``ce``), or -1 if inconsistent.
    """
    big = 0.0
    for k in range(6):
        acc = 0.0
        for j in range(nv):
            acc += ce[k, j] * ce[k, j]
        big = max(big, acc)
    floor = 1e-20 * big                     # (1e-10 of the largest norm)^2
    me = 0
    for k in range(6):
        for _ in range(2):
            for a in range(me):
                dot = 0.0
                for j in range(nv):
                    dot += ce[a, j] * ce[k, j]
                for j in range(nv):
                    ce[k, j] -= dot * ce[a, j]
                ce0[k] -= dot * ce0[a]
        acc = 0.0
        for j in range(nv):
            acc += ce[k, j] * ce[k, j]
        if acc <= floor or acc == 0.0:
            if abs(ce0[k]) > tol:
                return -1
            continue
        inv = 1.0 / math.sqrt(acc)
        for j in range(nv):
            ce[me, j] = ce[k, j] * inv
        ce0[me] = ce0[k] * inv
        me += 1
    return me


@jit
def _boom_rows(method, settings, bs, normals, limits, i, k, level, ci, ci0, q):
    """The inequality rows of anchored boom ``i`` (position ``k``; columns ``3k .. 3k + 2`` =
    ``(t, a, c)``) for the lateral stage of ``PRETENSION`` or for ``QP``, appended from row
    ``q``. Returns the new row count."""
    nv = ci.shape[1]
    c0 = 3 * k
    b = bs[i, 6, 0]
    cb = bs[i, 6, 1]
    la = min(limits[i, 0], settings[S_TORQUE_LIMIT])
    lb = min(limits[i, 1], settings[S_TORQUE_LIMIT])
    f_lim = min(limits[i, 2], settings[S_FORCE_LIMIT])
    fos = settings[S_FOS]
    p_cr = settings[S_KNOCKDOWN] * euler_load(settings[S_EI], settings[S_K], b)
    if method == PRETENSION:
        lo = level
        hi = min(settings[S_T_MAX], f_lim)
    else:
        lo = max(-p_cr / fos, -f_lim)
        hi = min(settings[S_T_MAX], f_lim)
    # tension bounds: t - lo >= 0, hi - t >= 0
    if lo > -math.inf:
        _new_row(ci, q, nv)
        ci[q, c0] = 1.0
        ci0[q] = -lo
        q += 1
    if hi < math.inf:
        _new_row(ci, q, nv)
        ci[q, c0] = -1.0
        ci0[q] = hi
        q += 1
    # revolute torques: |a| b cos(beta) <= la, |c| b <= lb
    for col, lim in ((c0 + 1, la / (b * cb)), (c0 + 2, lb / b)):
        if lim < math.inf:
            for sgn in (1.0, -1.0):
                _new_row(ci, q, nv)
                ci[q, col] = sgn
                ci0[q] = lim
                q += 1
    if method == PRETENSION:
        return q
    m_y = settings[S_M_YIELD]
    if m_y < math.inf:
        # the lateral load in the inscribed BEND_FACES-gon of the disc b |l| <= rho(t)
        sa = settings[S_S_OVER_A]
        ch = math.cos(math.pi / BEND_FACES)
        rhs = ch * m_y / fos
        slope = sa + m_y / p_cr
        for f in range(BEND_FACES):
            ang = 2.0 * math.pi * f / BEND_FACES
            ka = -b * math.cos(ang)
            kc = -b * math.sin(ang)
            for kt in (-ch * sa, ch * slope):
                _new_row(ci, q, nv)
                ci[q, c0] = kt
                ci[q, c0 + 1] = ka
                ci[q, c0 + 2] = kc
                ci0[q] = rhs
                q += 1
    if settings[S_GRIP] > 0.0:
        mu = settings[S_MU] * math.cos(math.pi / CONE_FACES)
        f_adh = settings[S_ADHESION]
        inv = 1.0 / math.sqrt(1.0 + mu * mu)
        nx, ny, nz, e1x, e1y, e1z, e2x, e2y, e2z = cone_tangents(normals[i, 0], normals[i, 1],
                                                                 normals[i, 2])
        for f in range(CONE_FACES):
            ang = 2.0 * math.pi * f / CONE_FACES
            ca = math.cos(ang)
            sn = math.sin(ang)
            # (mu n - d) . x + mu F_adh >= 0, x = t u + a e_alpha + c e_beta
            vx = (mu * nx - ca * e1x - sn * e2x) * inv
            vy = (mu * ny - ca * e1y - sn * e2y) * inv
            vz = (mu * nz - ca * e1z - sn * e2z) * inv
            _new_row(ci, q, nv)
            for j in range(3):
                ci[q, c0 + j] = vx * bs[i, j, 0] + vy * bs[i, j, 1] + vz * bs[i, j, 2]
            ci0[q] = mu * f_adh * inv
            q += 1
    return q


@jit_loop
def distribute3(method, p, contacts, mask, bs, normals, limits, settings, w, x, work):
    """Contact forces of the anchored booms for a body wrench by ``pretension`` or ``qp``.

    Parameters
    ----------
    method : int
        :data:`PRETENSION` or :data:`QP` (module notes).
    p : numpy.ndarray, shape (>= 3,)
        Body centre of mass, ``C_w``, m (the plant state's first entries).
    contacts : numpy.ndarray, shape (n, 3)
        Grip points, ``C_w``, m.
    mask : numpy.ndarray of bool, shape (n,)
        Anchored booms.
    bs : numpy.ndarray, shape (n, 7, 3)
        Per boom (read for anchored booms only) as :func:`reachbot.simulation.kernel3d.command3`
        fills it: rows 0-2 the world triad ``u, e_alpha, e_beta``, rows 3-5 the effort weights
        ``C_i`` of :func:`reachbot.control.spatial.contact_compliance` (read by the fallback
        only), row 6 ``(b, cos beta, .)``.
    normals : numpy.ndarray, shape (n, 3)
        Surface normal at each grip, out of the surface (read by ``QP`` with the grip cone on).
    limits : numpy.ndarray, shape (n, 3)
        Effort limits ``(tau_alpha, tau_beta, f_b)``, N m, N m, N (``inf``: none).
    settings : numpy.ndarray, shape (N_SETTINGS,)
        :func:`reachbot.control.distribution.distribution_settings`.
    w : numpy.ndarray, shape (6,)
        Desired wrench ``(f, tau)`` about the centre of mass, ``C_w``.
    x : numpy.ndarray, shape (n, 3)
        Receives the contact forces (zero rows for free booms). Unless the status is
        ``OPTIMAL``, the effort-weighted least-norm forces (:func:`reachbot.control.spatial.
        distributed_forces` with the weights of ``bs``): the closed form that always exists
        and asks each joint for effort in proportion to its limit. (``H^dagger w`` instead asked
        the 12 N m revolute joints of the lava tube's 7 m booms for 60 N m on the 40 steps at
        t = 402 s where ``pretension`` found none: clipped, they spun the body to 2.7 rad/s.)
    work : tuple
        :func:`scratch3d` for at least ``n`` booms.

    Returns
    -------
    int
        :data:`OPTIMAL`, :data:`INFEASIBLE` or :data:`NUMERICAL`.
    """
    (gd, g0, y, ce, ce0, ci, ci0, J, R, d, zv, rv, uv, act, s, inactive, idx, C, M,
     lam) = work
    n_b = mask.shape[0]
    m = 0
    for i in range(n_b):
        x[i, 0] = 0.0
        x[i, 1] = 0.0
        x[i, 2] = 0.0
        if mask[i]:
            idx[m] = i
            m += 1
    if m == 0:
        for k in range(6):
            if w[k] != 0.0:
                return INFEASIBLE
        return OPTIMAL
    level = settings[S_PRETENSION]
    scale = 1.0 + abs(level)
    for k in range(6):
        scale += abs(w[k])
    tol = 1e-9 * scale
    status = NUMERICAL
    stage = 0 if method == PRETENSION else 1
    while stage < 2:
        # stage 0: pure tension (variables t_k); stage 1: all three components (t, a, c)
        width = 1 if stage == 0 else 3
        nv = width * m
        q = 0
        for k in range(m):
            i = idx[k]
            r0 = contacts[i, 0] - p[0]
            r1 = contacts[i, 1] - p[1]
            r2 = contacts[i, 2] - p[2]
            for j in range(width):
                col = width * k + j
                # force and moment of a unit load along triad row j
                vx = bs[i, j, 0]
                vy = bs[i, j, 1]
                vz = bs[i, j, 2]
                ce[0, col] = vx
                ce[1, col] = vy
                ce[2, col] = vz
                ce[3, col] = r1 * vz - r2 * vy
                ce[4, col] = r2 * vx - r0 * vz
                ce[5, col] = r0 * vy - r1 * vx
                if stage == 0:
                    gd[col] = 1.0
                    g0[col] = 0.0
                elif method == PRETENSION:
                    gd[col] = PRETENSION_EPS if j == 0 else 1.0
                    g0[col] = 0.0
                else:
                    gd[col] = 1.0 if j == 0 else settings[S_KAPPA]
                    g0[col] = -level if j == 0 else 0.0
            if stage == 0:
                hi = min(settings[S_T_MAX], limits[i, 2], settings[S_FORCE_LIMIT])
                _new_row(ci, q, nv)
                ci[q, k] = 1.0
                ci0[q] = -level
                q += 1
                if hi < math.inf:
                    _new_row(ci, q, nv)
                    ci[q, k] = -1.0
                    ci0[q] = hi
                    q += 1
            else:
                q = _boom_rows(method, settings, bs, normals, limits, i, k, level, ci, ci0, q)
        for k in range(6):
            ce0[k] = -w[k]
        me = _orthonormal_equalities(ce, ce0, nv, tol)
        if me < 0:
            status = INFEASIBLE
        else:
            status, _ = gi_qp_work(nv, gd, g0, ce, ce0, me, ci, ci0, q, y, tol, MAX_ITER, J, R,
                                   d, zv, rv, uv, act, s, inactive)
        if status == OPTIMAL:
            for k in range(m):
                i = idx[k]
                for c in range(3):
                    if stage == 0:
                        x[i, c] = y[k] * bs[i, 0, c]
                    else:
                        x[i, c] = (y[3 * k] * bs[i, 0, c] + y[3 * k + 1] * bs[i, 1, c]
                                   + y[3 * k + 2] * bs[i, 2, c])
            return OPTIMAL
        stage += 1
    # fallback: the effort-weighted least-norm forces (the weights the controller put in bs)
    for i in range(n_b):
        for a in range(3):
            for c in range(3):
                C[i, a, c] = bs[i, 3 + a, c]
    distributed_forces(p, contacts, mask, C, w, M, lam, x)
    return status


# ``np.int64(...)``: a global constant passed as such would be typed as its literal value and
# compile distribute3 once per method.
@jit
def pretension3(p, contacts, mask, bs, normals, limits, settings, w, x, work):
    """:func:`distribute3` with :data:`PRETENSION` (floor ``settings[S_PRETENSION]``)."""
    return distribute3(np.int64(PRETENSION), p, contacts, mask, bs, normals, limits, settings,
                       w, x, work)


@jit
def qp3(p, contacts, mask, bs, normals, limits, settings, w, x, work):
    """:func:`distribute3` with :data:`QP` (target ``settings[S_PRETENSION]``)."""
    return distribute3(np.int64(QP), p, contacts, mask, bs, normals, limits, settings, w, x,
                       work)


def anchored_forces3(method, p, contacts, mask, bs, normals, limits, settings, w, M, lam, x,
                     work):
    """Contact forces of the anchored booms for a body wrench: the 3D controller's one entry.

    ``settings=None`` runs the closed forms of :func:`reachbot.control.spatial.
    distributed_forces` (``pinv``, ``weighted``: their weights ``C_i`` in ``bs[:, 3:6]``);
    otherwise ``PRETENSION`` and ``QP`` go to :func:`distribute3`. In compiled code the choice
    is made on the *type* of ``settings`` (numba ``overload``, as
    :func:`reachbot.control.distribution.anchored_efforts` does): with ``None`` the QPs are not
    compiled into the caller.

    Returns
    -------
    int
        The distribution's status (:data:`OPTIMAL` for the closed forms).
    """
    impl = _closed_forces3 if settings is None else _any_forces3
    return impl(method, p, contacts, mask, bs, normals, limits, settings, w, M, lam, x, work)


def _closed_forces3(method, p, contacts, mask, bs, normals, limits, settings, w, M, lam, x,
                    work):
    distributed_forces(p, contacts, mask, bs[:, 3:6, :], w, M, lam, x)
    return OPTIMAL


def _any_forces3(method, p, contacts, mask, bs, normals, limits, settings, w, M, lam, x, work):
    if method == PRETENSION or method == QP:
        return distribute3(method, p, contacts, mask, bs, normals, limits, settings, w, x, work)
    distributed_forces(p, contacts, mask, bs[:, 3:6, :], w, M, lam, x)
    return OPTIMAL


@overload(anchored_forces3, inline="always")
def _anchored_forces3_compiled(method, p, contacts, mask, bs, normals, limits, settings, w, M,
                               lam, x, work):
    """In compiled code the implementation is chosen from the type of ``settings``."""
    if isinstance(settings, (types.NoneType, types.Omitted)):
        return _closed_forces3
    return _any_forces3
