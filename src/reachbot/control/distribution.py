"""Force distribution with internal forces: pinv, pretension and a constrained QP.

The body controller asks the anchored booms for a resultant wrench ``w`` (paper eq. li_4-7);
``H x = w`` (:mod:`reachbot.model.grasp`) leaves ``2 m - 3`` internal-force directions free for
``m`` anchored booms. Three ways of choosing ``x`` (``[controller] distribution``):

``pinv`` (:data:`PINV`)
    The paper's minimum-norm ``x = H^dagger w`` (:func:`reachbot.model.grasp.min_norm_distribution`).
    No internal force; booms may be pushed (compressed) and loaded sideways.

``pretension`` (:data:`PRETENSION`, :func:`pretension_distribution`)
    Booms as tension members, as in cable-driven parallel robots. With ``t_i = u_i . x_i`` the
    axial tension and ``l_i = u_perp_i . x_i`` the lateral load of boom i:

    1. If a *pure-tension* distribution exists (``x_i = t_i u_i``, no lateral load, no revolute
       torque, no bending) with every ``t_min <= t_i <= t_max``, take the one of least
       ``sum t_i^2``. For four anchored booms in tension closure (the stance's internal tension
       vector ``nu``, ``A nu = 0``, is positive) and no upper bound it always exists:
       ``t = t_p + s nu`` with ``s`` the projection of the least-squares value onto the interval
       that keeps every ``t_i`` within its bounds, in closed form. For three booms the
       pure-tension distribution is unique, ``t = A^-1 w``.
    2. Otherwise (two or three booms whose pure-tension solution is out of bounds, a stance
       without tension closure, a floor that an unbalanced ``nu`` would push past ``t_max``)
       the booms are also loaded sideways, as little as possible: minimise
       ``sum (l_i^2 + eps t_i^2)`` (``eps = 1e-3``) subject to ``H x = w``,
       ``t_min <= t_i <= t_max`` and, in a controller, ``|l_i| b_i <= tau_lim`` (the revolute
       actuators), by the QP solver below; if that is infeasible too the status says so. (Three
       booms cannot hold an internal tension without lateral loads: a floor may then be out of
       the actuators' reach.)

    ``x - H^dagger w`` lies in the null space of ``H``: the result is the paper's distribution
    plus an internal force. ``t_min`` is the pretension floor (N); ``t_max`` is
    ``min(max tension, prismatic actuator limit)`` in a controller (``inf`` by default).

``qp`` (:data:`QP`, :func:`qp_distribution`)
    The constrained optimum, in the boom coordinates ``(t_i, l_i)``::

        minimise    1/2 sum_i [ (t_i - T)^2 + kappa l_i^2 ]        (T: pretension target)
        subject to  H x = w                                          (the wrench, exactly)
                    max(-P_cr(b_i) / FoS, -F_lim) <= t_i <= min(T_max, F_lim)
                    |l_i| b_i <= tau_lim                              (revolute torque)
                    |l_i| b_i + (S/A) t_i <= M_y / FoS                (bending, in tension)
                    |l_i| b_i - (S/A + M_y / P_cr(b_i)) t_i <= M_y / FoS   (beam-column)
                    |x_t| <= mu (x_n + F_adh)                         (grip cone, two faces)

    ``P_cr(b) = knockdown pi^2 E I / (K b)^2`` (:func:`reachbot.model.structure.euler_load`),
    ``M_y = sigma_y S_min`` the yield moment and ``S/A`` the section modulus over the area. The
    two bending rows make every failure mode of :func:`reachbot.model.structure.boom_fos`, the
    combined axial-plus-bending one included, at least ``FoS``: scaled by ``FoS`` the loads must
    keep ``|N|/A + M_amp/S <= sigma_y``. In tension (no amplification) that is the first row;
    in compression ``P = -t`` the allowed root moment ``S (sigma_y/FoS - P/A)(1 - FoS P/P_cr)``
    is a convex function of ``P``, and the second row is its tangent at ``P = 0``, which lies
    below it: a linear, conservative inner bound (exact for ``P -> 0``).
    The prismatic effort is ``f_b = -t_i`` and the revolute torque ``tau_theta = -b_i l_i``
    (:func:`reachbot.model.grasp.joint_efforts`). ``kappa = 1`` makes the objective
    ``1/2 ||x - x_target||^2`` with ``x_target,i = T u_i``. At most 8 variables, 3 equalities and
    40 inequalities, solved by a dense Goldfarb-Idnani dual active-set method (:func:`gi_qp`):
    exact equalities, finite termination, and infeasibility detected (a violated constraint
    that no primal or dual step can satisfy), never hidden.

Status codes: :data:`OPTIMAL` (0), :data:`INFEASIBLE` (1), :data:`NUMERICAL` (2: iteration limit
or a degenerate active set). On a status other than ``OPTIMAL`` the functions write the
minimum-norm ``H^dagger w`` into ``out`` so that a controller still has a command, and return the
status for the caller to report.
"""

from __future__ import annotations

import math

import numpy as np
from numba import types
from numba.extending import overload

from reachbot._jit import jit, jit_cold
from reachbot.control.body import stance_efforts_cs
from reachbot.control.methods import PINV, PRETENSION, QP
from reachbot.model.grasp import joint_efforts, min_norm_distribution
from reachbot.model.kinematics import boom_axis_cs
from reachbot.model.structure import BoomSection, euler_load
from reachbot.model.gripper import Gripper


#: Status codes.
OPTIMAL = 0
INFEASIBLE = 1
NUMERICAL = 2
SCALED = 3            # controller entry point only: the largest feasible fraction of the wrench
RELAXED = 4           # controller entry point only: the pretension floor lowered until feasible
STATUS_NAMES = ("optimal", "infeasible", "numerical", "scaled", "relaxed")
#: Bisection steps of :func:`stance_distribution_call` on the floor or the wrench fraction.
SCALE_STEPS = 10

#: Layout of the ``settings`` vector of :func:`qp_distribution` (see :func:`distribution_settings`).
S_PRETENSION = 0      # N: QP tension target T / pretension floor t_min
S_T_MAX = 1           # N: largest boom tension
S_EI = 2              # N m^2: E I_min of the boom section
S_K = 3               # effective-length factor K
S_KNOCKDOWN = 4       # buckling knock-down
S_FOS = 5             # factor of safety on the Euler load (>= 1)
S_FORCE_LIMIT = 6     # N: prismatic actuator limit (inf: none)
S_TORQUE_LIMIT = 7    # N m: revolute actuator limit (inf: none)
S_MU = 8              # grip friction coefficient
S_ADHESION = 9        # N: grip tensile capacity
S_GRIP = 10           # 1.0: enforce the grip cones
S_KAPPA = 11          # weight of the lateral loads in the objective (> 0)
S_M_YIELD = 12        # N m: yield moment sigma_y S_min (inf: no bending rows)
S_S_OVER_A = 13       # m: section modulus over area, S_min / A
N_SETTINGS = 14

#: Weight of the tensions in the lateral-load fallback of :func:`pretension_distribution`.
PRETENSION_EPS = 1e-3
#: Iteration cap of the active-set solver :func:`gi_qp_work`, in both dimensions (each iteration
#: adds or drops one constraint; a solve that reaches it returns ``NUMERICAL``). The largest
#: problem it serves is the 3D one of :func:`reachbot.control.distribution3d.qp3`: 16 booms of
#: :data:`~reachbot.control.distribution3d.ROWS_PER_BOOM` rows each.
MAX_ITER = 500


def distribution_settings(pretension: float = 0.0, *, t_max: float | None = None,
                          section: BoomSection | None = None, fos: float = 2.0,
                          force_limit: float = math.inf, torque_limit: float = math.inf,
                          gripper: Gripper | None = None, grip: bool = True,
                          kappa: float = 1.0) -> np.ndarray:
    """The ``settings`` vector of :func:`qp_distribution` and :func:`stance_distribution_cs`.

    Parameters
    ----------
    pretension : float
        Tension target ``T`` of ``qp`` and tension floor ``t_min`` of ``pretension``, N.
    t_max : float, optional
        Largest boom tension, N; default the section's yield load over ``fos``.
    section : BoomSection, optional
        Boom section (default: the steel tape measure).
    fos : float
        Factor of safety on the Euler load and on the yield moment (and on the yield load for
        the default ``t_max``), >= 1.
    force_limit, torque_limit : float
        Actuator limits (N, N m); ``inf`` disables them. From a scenario:
        ``robot.prismatic_force_limit`` and ``robot.revolute_torque_limit``.
    gripper : Gripper, optional
        Cone limits (default :class:`reachbot.model.gripper.Gripper`).
    grip : bool
        Enforce the grip cones.
    kappa : float
        Weight of the lateral loads (> 0).

    Returns
    -------
    numpy.ndarray, shape (N_SETTINGS,)
    """
    section = section or BoomSection()
    gripper = gripper or Gripper()
    if not fos >= 1.0:
        raise ValueError(f"fos must be >= 1, got {fos!r}")
    if not kappa > 0.0:
        raise ValueError(f"kappa must be positive, got {kappa!r}")
    if not (force_limit > 0.0 and torque_limit > 0.0):
        raise ValueError("actuator limits must be positive")
    s = np.zeros(N_SETTINGS)
    s[S_PRETENSION] = pretension
    s[S_T_MAX] = section.yield_load / fos if t_max is None else t_max
    s[S_EI] = section.bending_stiffness
    s[S_K] = section.k_factor
    s[S_KNOCKDOWN] = section.buckling_knockdown
    s[S_FOS] = fos
    s[S_FORCE_LIMIT] = force_limit
    s[S_TORQUE_LIMIT] = torque_limit
    s[S_MU] = gripper.mu
    s[S_ADHESION] = gripper.adhesion
    s[S_GRIP] = 1.0 if grip else 0.0
    s[S_KAPPA] = kappa
    s[S_M_YIELD] = section.yield_moment
    s[S_S_OVER_A] = section.section_modulus / section.area
    return s


# --- dense Goldfarb-Idnani dual active-set QP ---------------------------------------------------------
@jit
def _add_constraint(R, J, d, n, iq, r_norm):
    """Append ``d = J^T n`` as column ``iq`` of ``R`` (Givens rotations on ``d`` and ``J``; the
    leading ``n`` entries, ``n`` the number of variables).

    Returns ``(ok, r_norm)``; ``ok`` is false when the new normal is (numerically) dependent on
    the active ones.
    """
    for j in range(n - 1, iq, -1):
        cc = d[j - 1]
        ss = d[j]
        h = math.hypot(cc, ss)
        if h == 0.0:
            continue
        d[j] = 0.0
        ss /= h
        cc /= h
        if cc < 0.0:
            cc = -cc
            ss = -ss
            d[j - 1] = -h
        else:
            d[j - 1] = h
        xny = ss / (1.0 + cc)
        for k in range(n):
            t1 = J[k, j - 1]
            t2 = J[k, j]
            J[k, j - 1] = t1 * cc + t2 * ss
            J[k, j] = xny * (t1 + J[k, j - 1]) - t2
    for i in range(iq + 1):
        R[i, iq] = d[i]
    if abs(d[iq]) <= 1e-14 * r_norm:
        return False, r_norm
    return True, max(r_norm, abs(d[iq]))


@jit
def _delete_constraint(R, J, act, u, n, iq, qq):
    """Remove active position ``qq`` (of ``iq``) and re-triangularise ``R``; returns ``iq - 1``."""
    for i in range(qq, iq - 1):
        act[i] = act[i + 1]
        u[i] = u[i + 1]
        for j in range(n):
            R[j, i] = R[j, i + 1]
    act[iq - 1] = act[iq]
    u[iq - 1] = u[iq]
    act[iq] = 0
    u[iq] = 0.0
    for j in range(iq):
        R[j, iq - 1] = 0.0
    iq -= 1
    for j in range(qq, iq):
        cc = R[j, j]
        ss = R[j + 1, j]
        h = math.hypot(cc, ss)
        if h == 0.0:
            continue
        cc /= h
        ss /= h
        R[j + 1, j] = 0.0
        if cc < 0.0:
            R[j, j] = -h
            cc = -cc
            ss = -ss
        else:
            R[j, j] = h
        xny = ss / (1.0 + cc)
        for k in range(j + 1, iq):
            t1 = R[j, k]
            t2 = R[j + 1, k]
            R[j, k] = t1 * cc + t2 * ss
            R[j + 1, k] = xny * (t1 + R[j, k]) - t2
        for k in range(n):
            t1 = J[k, j]
            t2 = J[k, j + 1]
            J[k, j] = t1 * cc + t2 * ss
            J[k, j + 1] = xny * (J[k, j] + t1) - t2
    return iq


@jit
def _directions(J, R, npv, n, iq, d, z, r):
    """``d = J^T n``, primal step ``z = J_2 d_2`` and dual step ``r = R^-1 d_1`` (``n``
    variables)."""
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += J[j, i] * npv[j]
        d[i] = acc
    for i in range(n):
        acc = 0.0
        for j in range(iq, n):
            acc += J[i, j] * d[j]
        z[i] = acc
    for i in range(iq - 1, -1, -1):
        acc = d[i]
        for j in range(i + 1, iq):
            acc -= R[i, j] * r[j]
        r[i] = acc / R[i, i]


@jit
def gi_qp(gd, g0, ce, ce0, me, ci, ci0, mi, x, tol):
    """Strictly convex QP with a diagonal Hessian, Goldfarb-Idnani dual active-set method.

    ``minimise 1/2 x^T diag(gd) x + g0^T x`` subject to ``ce[k] . x + ce0[k] = 0`` for
    ``k < me`` and ``ci[k] . x + ci0[k] >= 0`` for ``k < mi``. The method (Goldfarb and Idnani,
    Math. Prog. 27, 1983, in the form of QuadProg++) starts from the unconstrained minimum, adds
    the equalities, then repeatedly adds the most violated inequality, dropping active ones whose
    multiplier would turn negative; each step raises the dual objective, so it terminates. A
    violated constraint that neither a primal nor a dual step can satisfy proves the problem
    infeasible.

    Allocates its work arrays and calls :func:`gi_qp_work` (which allocates nothing) with
    ``n = gd.shape[0]`` and :data:`MAX_ITER`.

    Parameters
    ----------
    gd : numpy.ndarray, shape (n,)
        Positive Hessian diagonal.
    g0 : numpy.ndarray, shape (n,)
        Linear term.
    ce, ce0 : numpy.ndarray, shapes (>= me, n) and (>= me,)
        Equality rows and constants (only the first ``me`` are read).
    me : int
    ci, ci0 : numpy.ndarray, shapes (>= mi, n) and (>= mi,)
        Inequality rows and constants (only the first ``mi``).
    mi : int
    x : numpy.ndarray, shape (n,)
        Receives the solution.
    tol : float
        Feasibility tolerance of the inequalities (same units as ``ci . x``).

    Returns
    -------
    (int, int)
        Status (:data:`OPTIMAL`, :data:`INFEASIBLE`, :data:`NUMERICAL`) and iterations.
    """
    n = gd.shape[0]
    J = np.zeros((n, n))
    R = np.zeros((n, n))
    d = np.empty(n)
    z = np.empty(n)
    r = np.zeros(n + 1)
    u = np.zeros(n + 1)
    act = np.zeros(n + 1, dtype=np.int64)
    s = np.empty(max(mi, 1))
    inactive = np.ones(max(mi, 1), dtype=np.bool_)
    return gi_qp_work(n, gd, g0, ce, ce0, me, ci, ci0, mi, x, tol, MAX_ITER, J, R, d, z, r, u,
                      act, s, inactive)


@jit
def gi_qp_work(n, gd, g0, ce, ce0, me, ci, ci0, mi, x, tol, max_iter, J, R, d, z, r, u, act, s,
               inactive):
    """:func:`gi_qp` on caller-owned work arrays: no allocation (for loops compiled without
    numba's runtime, and problems whose size changes from call to call).

    Only the leading ``n`` variables (entries, rows and columns) of every array are used, so
    the arrays may be sized for the largest problem.

    Parameters
    ----------
    n : int
        Number of variables.
    gd, g0, ce, ce0, me, ci, ci0, mi, x, tol
        As in :func:`gi_qp`, with ``gd, g0, x`` of length ``>= n`` and the rows of ``ce, ci``
        of length ``>= n``.
    max_iter : int
        Iteration cap (each iteration adds or drops one constraint); :data:`NUMERICAL` past it.
    J, R : numpy.ndarray, shape (>= n, >= n)
        Work (the factor of the Hessian's inverse and the triangle of the active normals).
    d, z : numpy.ndarray, shape (>= n,)
    r, u : numpy.ndarray, shape (>= n + 1,)
    act : numpy.ndarray of int64, shape (>= n + 1,)
    s : numpy.ndarray, shape (>= max(mi, 1),)
    inactive : numpy.ndarray of bool, shape (>= max(mi, 1),)
        Work.

    Returns
    -------
    (int, int)
        Status and iterations, as :func:`gi_qp`.
    """
    for i in range(n):
        for j in range(n):
            J[i, j] = 0.0
            R[i, j] = 0.0
    for i in range(n + 1):
        r[i] = 0.0
        u[i] = 0.0
        act[i] = 0
    for i in range(max(mi, 1)):
        inactive[i] = True
    for i in range(n):
        J[i, i] = 1.0 / math.sqrt(gd[i])
        x[i] = -g0[i] / gd[i]
    r_norm = 1.0
    iq = 0          # active constraints: equalities first, then inequalities
    meq = 0         # active equalities
    k_eq = 0        # next equality to add
    it = 0
    # Each pass of the outer loop picks a constraint to add (the next equality, else the most
    # violated inequality); the inner loop steps towards it, dropping blocking inequalities,
    # until a full step makes it active. Every helper has a single call site (they are inlined).
    while True:
        it += 1
        if it > max_iter:
            return NUMERICAL, it
        is_eq = k_eq < me
        if is_eq:
            ip = k_eq
            k_eq += 1
            npv = ce[ip]
            res = ce0[ip]
            for i in range(n):
                res += npv[i] * x[i]
        else:
            for k in range(mi):
                inactive[k] = True
            for i in range(meq, iq):
                inactive[act[i]] = False
            ip = -1
            worst = -tol
            for k in range(mi):
                acc = ci0[k]
                for i in range(n):
                    acc += ci[k, i] * x[i]
                s[k] = acc
                if inactive[k] and acc < worst:
                    worst = acc
                    ip = k
            if ip < 0:
                return OPTIMAL, it
            npv = ci[ip]
            res = s[ip]
        u[iq] = 0.0
        act[iq] = -ip - 1 if is_eq else ip
        added = False
        while True:
            it += 1
            if it > max_iter:
                return NUMERICAL, it
            _directions(J, R, npv, n, iq, d, z, r)
            zz = 0.0
            dd = 0.0
            for i in range(n):
                zz += z[i] * npv[i]
                dd += d[i] * d[i]
            free = iq < n and zz > 1e-13 * dd      # a primal step can change the residual
            qq = -1
            if is_eq:
                if not free:
                    # dependent on the active equalities: redundant or contradictory
                    scale = 0.0
                    for i in range(n):
                        scale += abs(npv[i] * x[i])
                    if abs(res) <= tol + 1e-12 * scale:
                        break
                    return INFEASIBLE, it
                t = -res / zz
                full = True
            else:
                t1 = math.inf
                rmax = 0.0
                for k in range(meq, iq):
                    rmax = max(rmax, abs(r[k]))
                for k in range(meq, iq):
                    if r[k] > 1e-13 * rmax and u[k] / r[k] < t1:
                        t1 = u[k] / r[k]
                        qq = k
                t2 = -res / zz if free else math.inf
                t = min(t1, t2)
                if t == math.inf:
                    return INFEASIBLE, it
                full = free and t2 <= t1
            if free:
                for i in range(n):
                    x[i] += t * z[i]
            for i in range(iq):
                u[i] -= t * r[i]
            u[iq] += t
            if full:
                added = True
                break
            # partial or dual-only step: drop the constraint whose multiplier reached zero
            inactive[act[qq]] = True
            iq = _delete_constraint(R, J, act, u, n, iq, qq)
            if free:
                acc = ci0[ip]
                for i in range(n):
                    acc += ci[ip, i] * x[i]
                res = acc
        if added:
            ok, r_norm = _add_constraint(R, J, d, n, iq, r_norm)
            iq += 1
            if is_eq:
                meq += 1
            if not ok:
                return NUMERICAL, it


# --- helpers of the distributions ---------------------------------------------------------------------
@jit
def _det3(a00, a01, a02, a10, a11, a12, a20, a21, a22):
    return (a00 * (a11 * a22 - a12 * a21) - a01 * (a10 * a22 - a12 * a20)
            + a02 * (a10 * a21 - a11 * a20))


@jit
def _axial_minor(cols, i0, i1, i2):
    """Determinant of the 3 x 3 matrix of columns ``i0, i1, i2`` of ``cols`` (shape (3, m))."""
    return _det3(cols[0, i0], cols[0, i1], cols[0, i2],
                 cols[1, i0], cols[1, i1], cols[1, i2],
                 cols[2, i0], cols[2, i1], cols[2, i2])


@jit
def _solve3(cols, i0, i1, i2, wx, wy, wt):
    """Cramer's rule for ``[c_i0 c_i1 c_i2] t = w``; returns ``(t0, t1, t2, det)``."""
    det = _det3(cols[0, i0], cols[0, i1], cols[0, i2], cols[1, i0], cols[1, i1], cols[1, i2],
                cols[2, i0], cols[2, i1], cols[2, i2])
    d0 = _det3(wx, cols[0, i1], cols[0, i2], wy, cols[1, i1], cols[1, i2], wt, cols[2, i1],
               cols[2, i2])
    d1 = _det3(cols[0, i0], wx, cols[0, i2], cols[1, i0], wy, cols[1, i2], cols[2, i0], wt,
               cols[2, i2])
    d2 = _det3(cols[0, i0], cols[0, i1], wx, cols[1, i0], cols[1, i1], wy, cols[2, i0],
               cols[2, i1], wt)
    return d0 / det, d1 / det, d2 / det, det


@jit
def _equalities(r, u, idx, m, wx, wy, wt, ce, ce0):
    """Rows of ``H x = w`` in the boom coordinates ``y = (t_0, l_0, t_1, l_1, ...)``."""
    for k in range(m):
        i = idx[k]
        ux = u[i, 0]
        uy = u[i, 1]
        rx = r[i, 0]
        ry = r[i, 1]
        ce[0, 2 * k] = ux
        ce[0, 2 * k + 1] = -uy
        ce[1, 2 * k] = uy
        ce[1, 2 * k + 1] = ux
        ce[2, 2 * k] = rx * uy - ry * ux
        ce[2, 2 * k + 1] = rx * ux + ry * uy
    ce0[0] = -wx
    ce0[1] = -wy
    ce0[2] = -wt


@jit
def _write_y(u, idx, m, y, out):
    """Contact forces ``x_i = t_i u_i + l_i u_perp_i`` from the boom coordinates."""
    for i in range(out.shape[0]):
        out[i, 0] = 0.0
        out[i, 1] = 0.0
    for k in range(m):
        i = idx[k]
        t = y[2 * k]
        lat = y[2 * k + 1]
        out[i, 0] = t * u[i, 0] - lat * u[i, 1]
        out[i, 1] = t * u[i, 1] + lat * u[i, 0]


# --- the distributions -----------------------------------------------------------------------------
@jit
def _pure_tension(cols, m, wx, wy, wt, t_min, t_max, tt):
    """Least-squares pure-tension distribution with every ``t_min <= t_i <= t_max``, if one
    exists.

    ``cols`` (3, m) holds the tension wrenches ``(u_i, r_i x u_i)`` of the anchored booms. Four
    booms: ``t = t_p + s nu`` with ``nu`` the internal tension vector (signed 3 x 3 minors of
    ``cols``, ``cols nu = 0``) and ``s`` the least-squares value clipped to the interval that
    keeps the bounds. Three booms: the unique ``t = cols^-1 w``. Writes ``tt`` and returns
    whether it succeeded.
    """
    scale = 1.0 + abs(wx) + abs(wy) + abs(wt) + abs(t_min)
    if m == 4:
        nu0 = _axial_minor(cols, 1, 2, 3)
        nu1 = -_axial_minor(cols, 0, 2, 3)
        nu2 = _axial_minor(cols, 0, 1, 3)
        nu3 = -_axial_minor(cols, 0, 1, 2)
        big = max(abs(nu0), abs(nu1), abs(nu2), abs(nu3))
        if not big > 1e-12:
            return False
        # particular solution from the best-conditioned triple (largest |minor|), t_j = 0
        if abs(nu0) == big:
            a0, a1, a2, _ = _solve3(cols, 1, 2, 3, wx, wy, wt)
            tp0, tp1, tp2, tp3 = 0.0, a0, a1, a2
        elif abs(nu1) == big:
            a0, a1, a2, _ = _solve3(cols, 0, 2, 3, wx, wy, wt)
            tp0, tp1, tp2, tp3 = a0, 0.0, a1, a2
        elif abs(nu2) == big:
            a0, a1, a2, _ = _solve3(cols, 0, 1, 3, wx, wy, wt)
            tp0, tp1, tp2, tp3 = a0, a1, 0.0, a2
        else:
            a0, a1, a2, _ = _solve3(cols, 0, 1, 2, wx, wy, wt)
            tp0, tp1, tp2, tp3 = a0, a1, a2, 0.0
        tt[0] = tp0
        tt[1] = tp1
        tt[2] = tp2
        tt[3] = tp3
        inv = 1.0 / big
        lo = -math.inf
        hi = math.inf
        num = 0.0
        den = 0.0
        for k in range(4):
            nk = (nu0 if k == 0 else nu1 if k == 1 else nu2 if k == 2 else nu3) * inv
            num += tt[k] * nk
            den += nk * nk
            slack = t_min - tt[k]
            room = t_max - tt[k]
            if nk > 1e-9:
                lo = max(lo, slack / nk)
                hi = min(hi, room / nk)
            elif nk < -1e-9:
                hi = min(hi, slack / nk)
                lo = max(lo, room / nk)
            elif tt[k] < t_min - 1e-9 * scale or tt[k] > t_max + 1e-9 * scale:
                return False
        if not lo <= hi:
            return False
        sv = min(max(-num / den, lo), hi)
        for k in range(4):
            nk = (nu0 if k == 0 else nu1 if k == 1 else nu2 if k == 2 else nu3) * inv
            tt[k] += sv * nk
        return True
    if m == 3:
        a0, a1, a2, det = _solve3(cols, 0, 1, 2, wx, wy, wt)
        if (abs(det) > 1e-12 and a0 >= t_min and a1 >= t_min and a2 >= t_min
                and max(a0, a1, a2) <= t_max):
            tt[0] = a0
            tt[1] = a1
            tt[2] = a2
            return True
    return False


@jit
def tension_bounds(settings, length):
    """Axial bounds of one boom in the ``qp`` distribution: the tension row of the module notes.

    Parameters
    ----------
    settings : numpy.ndarray, shape (N_SETTINGS,)
        :func:`distribution_settings`.
    length : float
        Boom length ``b``, m.

    Returns
    -------
    (float, float, float)
        ``(lo, hi, p_cr)``: ``max(-P_cr(b) / FoS, -F_lim) <= t <= min(T_max, F_lim)`` (N, ``t``
        the axial tension, negative in compression) and the Euler load ``P_cr(b)`` with its
        knock-down, N.
    """
    p_cr = settings[S_KNOCKDOWN] * euler_load(settings[S_EI], settings[S_K], length)
    lo = max(-p_cr / settings[S_FOS], -settings[S_FORCE_LIMIT])
    hi = min(settings[S_T_MAX], settings[S_FORCE_LIMIT])
    return lo, hi, p_cr


@jit
def limit_free_boom_efforts(settings, length, f, tau):
    """Joint efforts of a boom without a grip, limited to the ``qp`` distribution's strength rows.

    A free boom (the moving boom of an end-effector stage, or one that lost its grip) carries
    its own efforts to its end-effector: tension ``t = -f`` and root moment ``|tau|``
    (:func:`reachbot.model.grasp.joint_efforts` with ``tau = -b l``). The rows of the module
    notes for one boom bound them in the ``(t, |tau|)`` plane::

        lo' <= t <= hi'                                   (axial, with the bending rows at tau = 0)
        |tau| <= min(tau_lim, M_y/FoS - (S/A) t, M_y/FoS + (S/A + M_y/P_cr) t)

    with ``lo' = max(lo, -(M_y/FoS) / (S/A + M_y/P_cr))`` and ``hi' = min(hi, (M_y/FoS) / (S/A))``
    (:func:`tension_bounds`). The command is projected onto that polygon axially first: ``t`` is
    clamped to ``[lo', hi']``, then ``|tau|`` to its bound at that ``t``, keeping its sign. Every
    failure mode of :func:`reachbot.model.structure.boom_fos` is then at least ``FoS``. A
    command already inside is returned unchanged.

    Parameters
    ----------
    settings : numpy.ndarray, shape (N_SETTINGS,)
    length : float
        Boom length, m.
    f, tau : float
        Commanded prismatic force (N, positive extends) and revolute torque (N m).

    Returns
    -------
    (float, float, bool)
        The limited ``(f, tau)`` and whether either was changed.
    """
    lo, hi, p_cr = tension_bounds(settings, length)
    fos = settings[S_FOS]
    tau_hi = settings[S_TORQUE_LIMIT]
    m_y = settings[S_M_YIELD] / fos
    sa = settings[S_S_OVER_A]
    slope = sa + settings[S_M_YIELD] / p_cr
    if m_y < math.inf:
        lo = max(lo, -m_y / slope)
        hi = min(hi, m_y / sa)
    t = min(max(-f, lo), hi)
    if m_y < math.inf:
        tau_hi = min(tau_hi, m_y - sa * t, m_y + slope * t)
    tau_hi = max(tau_hi, 0.0)
    tau2 = min(max(tau, -tau_hi), tau_hi)
    f2 = -t
    return f2, tau2, (f2 != f) or (tau2 != tau)


def free_boom_efforts(method, settings, length, f, tau):
    """Efforts of a boom without a grip under the force distribution ``method``.

    ``QP`` holds the free boom to its strength rows (:func:`limit_free_boom_efforts`), as it
    holds the anchored ones; the other methods, and ``settings=None``, leave the command as it
    is. In compiled code the choice is made on the type of ``settings``, as in
    :func:`anchored_efforts`.

    Returns
    -------
    (float, float, bool)
        ``(f, tau, limited)``.
    """
    impl = _free_unlimited if settings is None else _free_any
    return impl(method, settings, length, f, tau)


def _free_unlimited(method, settings, length, f, tau):
    """:func:`free_boom_efforts` without settings: the command unchanged."""
    return f, tau, False


def _free_any(method, settings, length, f, tau):
    """:func:`free_boom_efforts` with settings."""
    if method == QP:
        return limit_free_boom_efforts(settings, length, f, tau)
    return f, tau, False


@overload(free_boom_efforts, inline="always")
def _free_boom_efforts_compiled(method, settings, length, f, tau):
    """In compiled code the implementation is chosen from the type of ``settings``."""
    if isinstance(settings, (types.NoneType, types.Omitted)):
        return _free_unlimited
    return _free_any


@jit
def _distribute(method, r, u, b, normals, mask, wx, wy, wt, level, t_hi, tau_hi, settings,
                out):
    """Shared body of the distributions (a single QP call site keeps the inlined code small).

    ``level`` is the pretension floor (``PRETENSION``) or target (``QP``); ``t_hi`` and
    ``tau_hi`` are the largest tension and revolute torque of ``PRETENSION`` (``b`` is read
    where ``tau_hi`` is finite); ``normals`` and ``settings`` are read by ``QP`` only. Returns
    ``(status, iterations)``.
    """
    n_b = mask.shape[0]
    idx = np.empty(n_b, dtype=np.int64)
    m = 0
    for i in range(n_b):
        out[i, 0] = 0.0
        out[i, 1] = 0.0
        if mask[i]:
            idx[m] = i
            m += 1
    if method == PINV:
        min_norm_distribution(r, mask, wx, wy, wt, out)
        return OPTIMAL, 0
    if m == 0:
        if wx == 0.0 and wy == 0.0 and wt == 0.0:
            return OPTIMAL, 0
        return INFEASIBLE, 0
    if method == PRETENSION:
        cols = np.empty((3, m))
        for k in range(m):
            i = idx[k]
            cols[0, k] = u[i, 0]
            cols[1, k] = u[i, 1]
            cols[2, k] = r[i, 0] * u[i, 1] - r[i, 1] * u[i, 0]
        tt = np.empty(m)
        if _pure_tension(cols, m, wx, wy, wt, level, t_hi, tt):
            for k in range(m):
                i = idx[k]
                out[i, 0] = tt[k] * u[i, 0]
                out[i, 1] = tt[k] * u[i, 1]
            return OPTIMAL, 0
    nv = 2 * m
    gd = np.empty(nv)
    g0 = np.zeros(nv)
    ce = np.zeros((3, nv))
    ce0 = np.empty(3)
    ci = np.zeros((10 * m, nv))
    ci0 = np.empty(10 * m)
    _equalities(r, u, idx, m, wx, wy, wt, ce, ce0)
    q = 0
    if method == PRETENSION:
        # least lateral load: min sum (l^2 + eps t^2) with t_min <= t_i <= t_max
        for k in range(m):
            gd[2 * k] = PRETENSION_EPS
            gd[2 * k + 1] = 1.0
            ci[q, 2 * k] = 1.0
            ci0[q] = -level
            q += 1
            if t_hi < math.inf:
                ci[q, 2 * k] = -1.0
                ci0[q] = t_hi
                q += 1
            if tau_hi < math.inf:          # |l| b <= tau_hi
                ci[q, 2 * k + 1] = -1.0
                ci0[q] = tau_hi / b[idx[k]]
                q += 1
                ci[q, 2 * k + 1] = 1.0
                ci0[q] = tau_hi / b[idx[k]]
                q += 1
    else:
        tau_lim = settings[S_TORQUE_LIMIT]
        mu = settings[S_MU]
        f_adh = settings[S_ADHESION]
        grip = settings[S_GRIP] > 0.0
        fos = settings[S_FOS]
        inv = 1.0 / math.sqrt(1.0 + mu * mu)
        for k in range(m):
            i = idx[k]
            c0 = 2 * k
            c1 = 2 * k + 1
            gd[c0] = 1.0
            gd[c1] = settings[S_KAPPA]
            g0[c0] = -level
            lo, hi, p_cr = tension_bounds(settings, b[i])
            if hi < math.inf:          # t <= hi
                ci[q, c0] = -1.0
                ci0[q] = hi
                q += 1
            if lo > -math.inf:         # t >= lo
                ci[q, c0] = 1.0
                ci0[q] = -lo
                q += 1
            if tau_lim < math.inf:     # |l| b <= tau_lim
                lat = tau_lim / b[i]
                ci[q, c1] = -1.0
                ci0[q] = lat
                q += 1
                ci[q, c1] = 1.0
                ci0[q] = lat
                q += 1
            m_y = settings[S_M_YIELD]
            if m_y < math.inf:
                # |l| b + (S/A) t <= M_y/FoS  and  |l| b - (S/A + M_y/P_cr) t <= M_y/FoS
                sa = settings[S_S_OVER_A]
                for sgn in (1.0, -1.0):
                    ci[q, c1] = -sgn * b[i]
                    ci[q, c0] = -sa
                    ci0[q] = m_y / fos
                    q += 1
                    ci[q, c1] = -sgn * b[i]
                    ci[q, c0] = sa + m_y / p_cr
                    ci0[q] = m_y / fos
                    q += 1
            if grip:
                # mu (x_n + F) -+ x_t >= 0 with x = t u + l u_perp, rows normalised
                nx = normals[i, 0]
                ny = normals[i, 1]
                ux = u[i, 0]
                uy = u[i, 1]
                n_u = nx * ux + ny * uy            # n . u
                n_p = -nx * uy + ny * ux           # n . u_perp
                t_u = -ny * ux + nx * uy           # t . u
                t_p = ny * uy + nx * ux            # t . u_perp
                for sgn in (1.0, -1.0):
                    ci[q, c0] = (mu * n_u - sgn * t_u) * inv
                    ci[q, c1] = (mu * n_p - sgn * t_p) * inv
                    ci0[q] = mu * f_adh * inv
                    q += 1
    scale = 1.0 + abs(wx) + abs(wy) + abs(wt) + abs(level)
    y = np.empty(nv)
    status, it = gi_qp(gd, g0, ce, ce0, 3, ci, ci0, q, y, 1e-9 * scale)
    if status != OPTIMAL:
        min_norm_distribution(r, mask, wx, wy, wt, out)
        return status, it
    _write_y(u, idx, m, y, out)
    return OPTIMAL, it


@jit
def pretension_distribution(r, u, mask, wx, wy, wt, t_min, out, t_max=math.inf):
    """Distribution that keeps every anchored boom at or above a tension (see the module notes).

    Parameters
    ----------
    r : numpy.ndarray, shape (n_booms, 2)
        Grip points relative to the body centre of mass, m, ``C_w``.
    u : numpy.ndarray, shape (n_booms, 2)
        Unit boom axes (shoulder to tip), ``C_w`` (rows of free booms are ignored).
    mask : numpy.ndarray of bool, shape (n_booms,)
        Anchored booms.
    wx, wy, wt : float
        Resultant body wrench the booms must produce, N, N, N m.
    t_min : float
        Tension floor, N.
    out : numpy.ndarray, shape (n_booms, 2)
        Receives the contact forces ``x_i`` (N); zero for free booms.
    t_max : float
        Largest tension, N (a controller passes its prismatic actuator limit).

    Returns
    -------
    int
        :data:`OPTIMAL`, or :data:`INFEASIBLE` / :data:`NUMERICAL` with ``H^dagger w`` in ``out``.
    """
    status, _ = _distribute(PRETENSION, r, u, u[:, 0], u, mask, wx, wy, wt, t_min, t_max,
                            math.inf, u[0], out)
    return status


@jit
def qp_distribution(r, u, b, normals, mask, wx, wy, wt, settings, out):
    """Constrained optimal distribution (module notes, ``qp``).

    Parameters
    ----------
    r : numpy.ndarray, shape (n_booms, 2)
        Grip points relative to the body centre of mass, m.
    u : numpy.ndarray, shape (n_booms, 2)
        Unit boom axes (shoulder to tip).
    b : numpy.ndarray, shape (n_booms,)
        Boom lengths, m.
    normals : numpy.ndarray, shape (n_booms, 2)
        Wall normal at each grip, out of the wall (:func:`reachbot.model.gripper.wall_normal`).
    mask : numpy.ndarray of bool, shape (n_booms,)
        Anchored booms.
    wx, wy, wt : float
        Resultant body wrench, N, N, N m.
    settings : numpy.ndarray, shape (N_SETTINGS,)
        :func:`distribution_settings`; the target is ``settings[S_PRETENSION]``.
    out : numpy.ndarray, shape (n_booms, 2)
        Receives the contact forces (N); ``H^dagger w`` if the status is not ``OPTIMAL``.

    Returns
    -------
    (int, int)
        Status and the number of active-set iterations.
    """
    return _distribute(QP, r, u, b, normals, mask, wx, wy, wt, settings[S_PRETENSION], math.inf,
                       math.inf, settings, out)


# --- controller entry point ------------------------------------------------------------------------------
@jit
def stance_distribution_cs(method, pose, c, s, corners, grips, mask, normals, settings,
                           wx, wy, wt, r, u, b, x, efforts):
    """Joint efforts of the anchored booms for a body wrench, by any distribution method.

    The drop-in generalisation of :func:`reachbot.control.body.stance_efforts_cs`: with
    ``method = PINV`` it gives the same efforts.

    Parameters
    ----------
    method : int
        :data:`PINV`, :data:`PRETENSION` (floor ``settings[S_PRETENSION]``) or :data:`QP`.
    pose : numpy.ndarray, shape (>= 2,)
        Body position first (``pose[0], pose[1]``), m.
    c, s : float
        ``cos(phi), sin(phi)`` of the body heading.
    corners : numpy.ndarray, shape (n_booms, 2)
        Shoulder corners in the body frame, m.
    grips : numpy.ndarray, shape (n_booms, 2)
        Held grip points, ``C_w``, m.
    mask : numpy.ndarray of bool, shape (n_booms,)
        Anchored booms.
    normals : numpy.ndarray, shape (n_booms, 2)
        Wall normals at the grips (read by ``QP`` only).
    settings : numpy.ndarray, shape (N_SETTINGS,)
        :func:`distribution_settings`.
    wx, wy, wt : float
        Desired resultant wrench, N, N, N m.
    r, u : numpy.ndarray, shape (n_booms, 2)
        Scratch: receive the grip points relative to the centre of mass and the boom axes.
    b : numpy.ndarray, shape (n_booms,)
        Scratch: receives the boom lengths.
    x : numpy.ndarray, shape (n_booms, 2)
        Receives the contact forces, N.
    efforts : numpy.ndarray, shape (n_booms, 2)
        Receives ``(f_b, tau_theta)`` of the anchored booms (rows of free booms untouched).

    Returns
    -------
    int
        Status of the distribution (always :data:`OPTIMAL` for ``PINV``).
    """
    px = pose[0]
    py = pose[1]
    for i in range(corners.shape[0]):
        r[i, 0] = grips[i, 0] - px
        r[i, 1] = grips[i, 1] - py
        if mask[i]:
            bi, ux, uy = boom_axis_cs(px, py, c, s, corners[i, 0], corners[i, 1],
                                      grips[i, 0], grips[i, 1])
            b[i] = bi
            u[i, 0] = ux
            u[i, 1] = uy
        else:
            b[i] = 1.0
            u[i, 0] = 1.0
            u[i, 1] = 0.0
    t_hi = min(settings[S_T_MAX], settings[S_FORCE_LIMIT])
    status, _ = _distribute(method, r, u, b, normals, mask, wx, wy, wt, settings[S_PRETENSION],
                            t_hi, settings[S_TORQUE_LIMIT], settings, x)
    for i in range(corners.shape[0]):
        if mask[i]:
            f, t = joint_efforts(u[i, 0], u[i, 1], b[i], x[i, 0], x[i, 1])
            efforts[i, 0] = f
            efforts[i, 1] = t
    return status


@jit_cold
def stance_distribution_call(method, pose, c, s, corners, grips, mask, normals, settings,
                             wx, wy, wt, r, u, b, x, efforts):
    """The controllers' distribution: :func:`stance_distribution_cs`, relaxed step by step when
    the wrench cannot be given within the limits.

    1. As asked. If that is infeasible:
    2. ``PRETENSION`` with a floor: the largest feasible floor in ``[0, t_min)`` for the full
       wrench (status :data:`RELAXED`). Three booms, for instance after a grip is lost, cannot
       hold an internal tension without lateral loads, and the actuators may not reach it.
    3. Otherwise (and for ``QP``, whose pretension is a target, not a floor): the largest
       feasible fraction ``alpha in [0, 1)`` of the wrench (floor 0; status :data:`SCALED`).
       The body then follows its reference more slowly but within every limit.
    4. If not even ``alpha = 0`` is feasible: ``INFEASIBLE``, with the full wrench's
       ``H^dagger w`` as in :func:`stance_distribution_cs`.

    Each search is a bisection of :data:`SCALE_STEPS` steps, started at the feasible end.
    Compiled as a function of its own (not inlined), so that the simulation loop pays the QP's
    compile time and size only when it uses it (see :mod:`reachbot._jit`); the QP is called
    from one place. Arguments and return as in :func:`stance_distribution_cs`.
    """
    st = settings.copy()
    level0 = settings[S_PRETENSION]
    relax = method == PRETENSION and level0 > 0.0
    level_b = 0.0 if method == PRETENSION else level0   # the level while scaling the wrench
    phase = 0            # 0 as asked, 1 floor search, 2 wrench search, 3 final pass
    it = 0
    alpha = 1.0
    level = level0
    lo = 0.0
    hi = 1.0
    final = OPTIMAL
    while True:
        st[S_PRETENSION] = level
        status = stance_distribution_cs(method, pose, c, s, corners, grips, mask, normals, st,
                                        alpha * wx, alpha * wy, alpha * wt, r, u, b, x, efforts)
        if phase == 3:
            return final if status == OPTIMAL else status
        if phase == 0:
            if status != INFEASIBLE:
                return status
            phase = 1 if relax else 2
            it = 0
            level = 0.0 if relax else level_b
            alpha = 1.0 if relax else 0.0
            continue
        if status != OPTIMAL and status != INFEASIBLE:
            return status
        if it == 0 and status == INFEASIBLE:
            if phase == 1:       # not even without a floor: scale the wrench
                phase = 2
                level = level_b
                alpha = 0.0
                continue
            phase = 3            # not even internal forces alone: report, H^dagger w
            final = INFEASIBLE
            alpha = 1.0
            level = level0
            continue
        span = level0 if phase == 1 else 1.0
        if it == 0:
            lo = 0.0
            hi = span
        elif status == OPTIMAL:
            lo = level if phase == 1 else alpha
        else:
            hi = level if phase == 1 else alpha
        it += 1
        mid = lo if it > SCALE_STEPS else 0.5 * (lo + hi)
        if it > SCALE_STEPS:
            final = RELAXED if phase == 1 else SCALED
            phase = 3
        if final == RELAXED or (phase == 1):
            level = mid
        else:
            alpha = mid


def anchored_efforts(method, pose, c, s, corners, grips, mask, normals, settings, wx, wy, wt,
                     r, u, b, x, efforts):
    """Joint efforts of the anchored booms for a body wrench: the controllers' one entry point.

    ``PINV``, or ``settings=None``, runs the paper's closed form
    (:func:`reachbot.control.body.stance_efforts_cs`); the other methods call
    :func:`stance_distribution_call`. In compiled code the choice of implementation is made on
    the *type* of ``settings`` (numba ``overload``): with ``None`` the QP is not compiled into
    the caller at all, which keeps the default simulation loop's compile time and size.

    Parameters
    ----------
    method : int
        :data:`PINV`, :data:`PRETENSION` or :data:`QP`.
    pose, c, s, corners, grips, mask, normals, wx, wy, wt
        As in :func:`stance_distribution_cs`.
    settings : numpy.ndarray, shape (N_SETTINGS,), or None
        :func:`distribution_settings`; ``None`` forces ``PINV``.
    r, u, b, x, efforts
        As in :func:`stance_distribution_cs` (``u`` and ``b`` are not written by ``PINV``).

    Returns
    -------
    int
        Status of the distribution (:data:`OPTIMAL` for ``PINV``).
    """
    impl = _pinv_efforts if settings is None else _any_efforts
    return impl(method, pose, c, s, corners, grips, mask, normals, settings, wx, wy, wt, r, u, b,
                x, efforts)


def _pinv_efforts(method, pose, c, s, corners, grips, mask, normals, settings, wx, wy, wt, r, u,
                  b, x, efforts):
    """:func:`anchored_efforts` without settings: the paper's ``H^dagger`` only."""
    stance_efforts_cs(pose, c, s, corners, grips, mask, wx, wy, wt, r, x, efforts)
    return OPTIMAL


def _any_efforts(method, pose, c, s, corners, grips, mask, normals, settings, wx, wy, wt, r, u,
                 b, x, efforts):
    """:func:`anchored_efforts` with settings: any method."""
    if method == PINV:
        stance_efforts_cs(pose, c, s, corners, grips, mask, wx, wy, wt, r, x, efforts)
        return OPTIMAL
    return stance_distribution_call(method, pose, c, s, corners, grips, mask, normals, settings,
                                    wx, wy, wt, r, u, b, x, efforts)


@overload(anchored_efforts, inline="always")
def _anchored_efforts_compiled(method, pose, c, s, corners, grips, mask, normals, settings, wx,
                               wy, wt, r, u, b, x, efforts):
    """In compiled code the implementation is chosen from the type of ``settings``."""
    if isinstance(settings, (types.NoneType, types.Omitted)):
        return _pinv_efforts
    return _any_efforts


@jit
def boom_loads(u, x, mask, tension, lateral):
    """Axial tension ``u . x`` and lateral load ``u_perp . x`` of each anchored boom (N); zero
    for free booms. Feed them to :func:`reachbot.model.structure.robot_fos`."""
    for i in range(u.shape[0]):
        if mask[i]:
            tension[i] = u[i, 0] * x[i, 0] + u[i, 1] * x[i, 1]
            lateral[i] = -u[i, 1] * x[i, 0] + u[i, 0] * x[i, 1]
        else:
            tension[i] = 0.0
            lateral[i] = 0.0
