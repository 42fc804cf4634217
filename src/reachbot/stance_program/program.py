"""Single-stance site assignment (reachbot_manipulation's stance program): the MILP and a branch and bound.

This rebuilds the stance program of the published ReachBot manipulation planner
(StanfordASL/reachbot_manipulation, ``optimization/stance_planner.py`` and ``core/env.py``) for one
pose and solves it to proven optimality with HiGHS through :func:`scipy.optimize.milp`. The code is
written from the published description; nothing is copied.

Frames and units
----------------
World frame W: metres, newtons. The robot body B is a cube of side ``side`` (1 m) centred at the
origin of W with identity orientation, so B and W coincide; a wrench is ``(f_x, f_y, f_z, tau_x,
tau_y, tau_z)`` in N and N m about the body centre, expressed in W. The 8 tension members start at
the cube corners ``p_c`` (shape (8, 3)) and end at a grasp site ``q_s`` (shape (n_sites, 3)); member
``c`` on site ``s`` pulls the body along ``u_cs = (q_s - p_c) / |q_s - p_c|`` with tension
``t in [0, t_max w_s]`` and gives the wrench column ``g_cs = (u_cs, p_c x u_cs)`` (shape (6,)).

Formulation (as published)
--------------------------
Variables: assignment ``a_cs in {0, 1}`` (shape (n_members, n_sites)); for every task direction ``k``
(12 of them, ``b_k`` in R^6, default the +/- unit wrench basis) a separate set of tensions
``t_kcs`` (shape (12, n_members, n_sites)) and a scale ``s_k >= 0``; the least resisted task wrench
``z``.

    maximise    z
    subject to  z <= lambda_k s_k                          k = 1..12  (lambda_k = 1 / task stdev)
                sum_cs t_kcs g_cs = w_applied + s_k b_k    k = 1..12  (6 rows each)
                0 <= t_kcs <= t_max w_s a_cs               (the big-M link; M = t_max w_s is exact)
                sum_s a_cs == 1                            each member on exactly one site
                sum_c a_cs <= 1                            at most one member per site
                a_cs = 0 if u_cs . n_c < cos(cone_angle)   member direction within its cone

The inner problem "largest multiple of ``b_k`` the stance resists with tensions in [0, t_max]" is an
LP per direction; the published program embeds the 12 LPs as constraints with their own tension
copies, linked to the shared assignment by the upper bound ``t_max a_cs``, and maximises the
minimum of the 12 scales through the epigraph variable ``z`` -- exactly what is built here. The
published cone normals are the unit corner directions ``n_c = p_c / |p_c|``; the cone constraint
only depends on data, so it is applied by fixing the disallowed ``a_cs`` to 0. Site normals are
not part of the published stance program (they only shape the grasp-quality model, entering here
through the optional ``site_weights``). The published time table used a cone angle not recorded in
the sources read; ``cone_angle`` defaults to pi/2 (member pulls into its corner's half-space).

Two solvers, one problem
------------------------
:func:`solve_stance_program` builds the published MILP above and hands it to HiGHS (30 sites:
about 290 s here). :func:`solve_stance_bb` solves the same problem (same optimum, checked against
the MILP and against enumeration in the tests) by a dedicated branch and bound over the assignment
(:mod:`reachbot.stance_program._bb`): for a fixed stance the objective is the least, over the facet
normals ``y`` of the wrench zonotope, of ``(h(y) - y.w_applied) / max_k (y.b_k / lambda_k)``, and
replacing the members not yet placed by their best open site bounds a whole subtree by weak LP
duality, with any ``y``. The returned stance is re-evaluated with one scipy ``linprog`` per
direction.

Sites (:func:`sample_sites`) are drawn, as in the published environment model, on the round
surface of a cylinder of radius 10 m and length 40 m along the world x axis, centred on the robot,
from a scrambled 2-D Halton sequence seeded with :func:`numpy.random.default_rng`.
"""

from __future__ import annotations

import itertools
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.optimize import Bounds, LinearConstraint, linprog, milp
from scipy.stats import qmc

MAX_TENSION = 30.0  # N
CUBE_SIDE = 1.0  # m


def cube_corners(side: float = CUBE_SIDE) -> np.ndarray:
    """Member attachment points at the corners of a cube centred on the body origin.

    Returns
    -------
    numpy.ndarray
        Corner positions in the body frame (= world frame here), metres, shape (8, 3).
    """
    h = side / 2.0
    return np.array(list(itertools.product((-h, h), repeat=3)), dtype=float)


def task_basis() -> np.ndarray:
    """The 12 published task wrench directions: the +/- unit basis of R^6, shape (12, 6)."""
    return np.vstack([np.eye(6), -np.eye(6)])


def sample_sites(n_sites: int, seed=None, radius: float = 10.0, length: float = 40.0) -> np.ndarray:
    """Grasp sites on the round surface of a cylinder along the world x axis, centred at the origin.

    Parameters
    ----------
    n_sites : int
        Number of sites.
    seed : int or numpy.random.Generator, optional
        Seed for :func:`numpy.random.default_rng` (drives the scrambled Halton sequence).
    radius, length : float
        Cylinder radius and length in metres (published defaults 10 m and 40 m).

    Returns
    -------
    numpy.ndarray
        Site positions in the world frame, metres, shape (n_sites, 3).
    """
    rng = np.random.default_rng(seed)
    pts = qmc.Halton(d=2, scramble=True, seed=rng).random(n_sites)
    theta = 2.0 * np.pi * pts[:, 0]
    axial = length * (pts[:, 1] - 0.5)
    return np.column_stack([axial, radius * np.cos(theta), radius * np.sin(theta)])


def wrench_columns(corners: np.ndarray, sites: np.ndarray) -> np.ndarray:
    """Unit-tension wrench of every member-site pair.

    Returns
    -------
    numpy.ndarray
        ``g[c, s] = (u_cs, p_c x u_cs)`` in N and N m per newton of tension, shape (n_members, n_sites, 6).
    """
    d = sites[None, :, :] - corners[:, None, :]
    u = d / np.linalg.norm(d, axis=-1, keepdims=True)
    tau = np.cross(np.broadcast_to(corners[:, None, :], u.shape), u)
    return np.concatenate([u, tau], axis=-1)


def allowed_pairs(corners: np.ndarray, sites: np.ndarray, cone_angle: float | None) -> np.ndarray:
    """Member-site pairs whose direction lies within the member's cone about ``corners / |corners|``.

    Returns a boolean array of shape (n_members, n_sites); all True when ``cone_angle`` is None.
    """
    if cone_angle is None:
        return np.ones((len(corners), len(sites)), dtype=bool)
    d = sites[None, :, :] - corners[:, None, :]
    u = d / np.linalg.norm(d, axis=-1, keepdims=True)
    n = corners / np.linalg.norm(corners, axis=-1, keepdims=True)
    return np.einsum("csj,cj->cs", u, n) >= np.cos(cone_angle) - 1e-12


@dataclass
class StanceResult:
    """Solution of the stance program.

    Attributes
    ----------
    status : str
        ``"optimal"`` or ``"infeasible"`` (no assignment satisfies the one-to-one and cone rules).
    assignment : numpy.ndarray or None
        Site index of each member, shape (n_members,) (int); None when infeasible.
    objective : float
        Least resisted task wrench ``min_k lambda_k s_k`` (N or N m); ``nan`` when infeasible.
    scales : numpy.ndarray or None
        Largest resisted multiple ``s_k`` of each task direction, shape (n_directions,).
    mip_gap : float
        Relative gap HiGHS reports at termination (0 for the branch and bound, whose search is
        complete up to its tolerance ``tol``: see :func:`solve_stance_bb`).
    method : str
        ``"milp"`` (:func:`solve_stance_program`) or ``"bb"`` (:func:`solve_stance_bb`).
    nodes : int
        Branch-and-bound nodes visited (0 for the MILP, whose HiGHS node count is not reported).
    """

    status: str
    assignment: np.ndarray | None
    objective: float
    scales: np.ndarray | None
    mip_gap: float = 0.0
    method: str = "milp"
    nodes: int = 0


def solve_stance_program(sites, corners=None, max_tension: float = MAX_TENSION, directions=None,
                         task_weights=None, site_weights=None, applied_wrench=None,
                         cone_angle: float | None = np.pi / 2, time_limit: float | None = None,
                         mip_rel_gap: float = 1e-9, relax: bool = False) -> StanceResult:
    """Build the published stance MILP and solve it with HiGHS (:func:`scipy.optimize.milp`).

    Parameters
    ----------
    sites : array_like
        Grasp site positions in the world frame, metres, shape (n_sites, 3).
    corners : array_like, optional
        Member attachment points, metres, shape (n_members, 3); default :func:`cube_corners`.
    max_tension : float
        Upper tension bound ``t_max`` in N (lower bound 0).
    directions : array_like, optional
        Unit task wrench directions, shape (n_directions, 6); default :func:`task_basis`.
    task_weights : array_like, optional
        ``lambda_k = 1 / task stdev``, shape (n_directions,); default ones.
    site_weights : array_like, optional
        Fraction of ``t_max`` available at each site, shape (n_sites,); default ones.
    applied_wrench : array_like, optional
        Wrench the members must balance besides the task wrench, shape (6,); default zero.
    cone_angle : float or None
        Cone half-angle in radians about each corner's outward direction; None drops the constraint.
    time_limit : float, optional
        HiGHS time limit in seconds; a solve that stops early raises RuntimeError.
    mip_rel_gap : float
        Relative gap at which HiGHS declares optimality.
    relax : bool
        Solve the LP relaxation (``a_cs in [0, 1]``) instead: its ``objective`` is an upper bound on
        the optimum and its ``assignment`` is only the rounded largest weight of each member.

    Returns
    -------
    StanceResult
    """
    sites = np.atleast_2d(np.asarray(sites, dtype=float))
    corners = cube_corners() if corners is None else np.atleast_2d(np.asarray(corners, dtype=float))
    B = task_basis() if directions is None else np.atleast_2d(np.asarray(directions, dtype=float))
    nc, ns, nk = len(corners), len(sites), len(B)
    lam = np.ones(nk) if task_weights is None else np.asarray(task_weights, dtype=float)
    w_site = np.ones(ns) if site_weights is None else np.asarray(site_weights, dtype=float)
    w0 = np.zeros(6) if applied_wrench is None else np.asarray(applied_wrench, dtype=float)
    ok = allowed_pairs(corners, sites, cone_angle)
    if nc > ns or not _has_matching(ok):
        return StanceResult("infeasible", None, float("nan"), None)

    G = wrench_columns(corners, sites).reshape(nc * ns, 6)  # (P, 6), P = member-site pairs
    P = nc * ns
    # variable layout: [a (P) | t (nk * P) | s (nk) | z]
    ia, it, isc, iz = 0, P, P + nk * P, P + nk * P + nk
    nv = iz + 1
    rows, cols, vals, lo, hi = [], [], [], [], []
    r = 0

    def add(rr, cc, vv, l, h):
        rows.append(np.asarray(rr)); cols.append(np.asarray(cc)); vals.append(np.asarray(vv, float))
        lo.append(np.asarray(l, float)); hi.append(np.asarray(h, float))

    # equilibrium: sum_p G[p, j] t_kp - s_k B[k, j] = w0[j]
    Gt = sparse.coo_matrix(G.T)  # (6, P)
    for k in range(nk):
        add(r + Gt.row, it + k * P + Gt.col, Gt.data, [], [])
        nzj = np.flatnonzero(B[k])
        add(r + nzj, np.full(nzj.size, isc + k), -B[k, nzj], [], [])
        lo.append(w0.copy()); hi.append(w0.copy())
        r += 6
    # link: t_kp - t_max w_s a_p <= 0
    cap = (max_tension * np.tile(w_site, nc))  # (P,)
    for k in range(nk):
        idx = np.arange(P)
        add(r + idx, it + k * P + idx, np.ones(P), [], [])
        add(r + idx, ia + idx, -cap, np.full(P, -np.inf), np.zeros(P))
        r += P
    # epigraph: z - lambda_k s_k <= 0
    kk = np.arange(nk)
    add(r + kk, np.full(nk, iz), np.ones(nk), [], [])
    add(r + kk, isc + kk, -lam, np.full(nk, -np.inf), np.zeros(nk))
    r += nk
    # each member on exactly one site; each site at most one member
    pc = np.repeat(np.arange(nc), ns)
    ps = np.tile(np.arange(ns), nc)
    add(r + pc, ia + np.arange(P), np.ones(P), np.ones(nc), np.ones(nc))
    r += nc
    add(r + ps, ia + np.arange(P), np.ones(P), np.zeros(ns), np.ones(ns))
    r += ns

    A = sparse.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                          shape=(r, nv))
    lb = np.zeros(nv)
    ub = np.full(nv, np.inf)
    ub[ia:ia + P] = ok.reshape(-1).astype(float)  # cone rule fixes a_cs = 0
    ub[it:isc] = np.tile(cap * ok.reshape(-1), nk)
    lb[iz] = -np.inf
    c = np.zeros(nv)
    c[iz] = -1.0
    integrality = np.zeros(nv)
    integrality[ia:ia + P] = 0 if relax else 1
    opts = {"mip_rel_gap": mip_rel_gap, "disp": False}
    if time_limit is not None:
        opts["time_limit"] = time_limit
    res = milp(c, constraints=LinearConstraint(A, np.concatenate(lo), np.concatenate(hi)),
               integrality=integrality, bounds=Bounds(lb, ub), options=opts)
    if res.status == 2:
        return StanceResult("infeasible", None, float("nan"), None)
    if res.status != 0 or res.x is None:
        raise RuntimeError(f"stance program not solved to optimality: {res.message}")
    a = np.rint(res.x[ia:ia + P]).reshape(nc, ns)
    assignment = np.argmax(a, axis=1).astype(int)
    scales = res.x[isc:isc + nk]
    gap = float(getattr(res, "mip_gap", 0.0) or 0.0)
    return StanceResult("optimal", assignment, float(-res.fun), scales, gap)


def _has_matching(ok: np.ndarray) -> bool:
    """Whether every member (row) can get its own allowed site (Kuhn's augmenting paths)."""
    nc, ns = ok.shape
    owner = -np.ones(ns, dtype=int)

    def augment(c, seen):
        for s in np.flatnonzero(ok[c]):
            if not seen[s]:
                seen[s] = True
                if owner[s] < 0 or augment(owner[s], seen):
                    owner[s] = c
                    return True
        return False

    return all(augment(c, np.zeros(ns, dtype=bool)) for c in range(nc))


# ---------------------------------------------------------------- branch and bound


# depth at which the branch and bound's tree is dealt out to its parts: at 30 sites ~1,900 nodes,
# ~11 children each (the whole solve 1.86x faster on two threads than on one:
# benchmarks/bench_planner.py)
_SPLIT_DEPTH = 3


def _in_parts(run, parts: int, threads: int) -> list:
    """``[run(0), ..., run(parts - 1)]``, on up to ``threads`` threads (the kernels release the GIL)."""
    if threads <= 1 or parts == 1:
        return [run(p) for p in range(parts)]
    with ThreadPoolExecutor(max_workers=min(threads, parts)) as pool:
        return list(pool.map(run, range(parts)))


def _spread_order(corners: np.ndarray, ok: np.ndarray) -> np.ndarray:
    """Members in farthest-point order of their corners, from the one with the fewest allowed sites.

    Each next member is the one whose least distance to those already chosen is largest (then the
    largest summed distance, the fewest allowed sites, the lowest index). The branch and bound
    branches on the first four in this order: spread-out members make the pair look-ahead at depth
    4 refute with fewer facet evaluations (30 published sites, seeds 1-5 and 30: 16 % less time
    than fewest-open-sites first).

    Returns
    -------
    numpy.ndarray
        Member indices, shape (n_members,), int64.
    """
    count = ok.sum(axis=1)
    order = [int(np.argmin(count))]
    while len(order) < len(corners):
        dist = np.linalg.norm(corners[:, None, :] - corners[order][None, :, :], axis=-1)
        keys = [(-dist[c].min(), -dist[c].sum(), count[c], c) for c in range(len(corners)) if c not in order]
        order.append(min(keys)[3])
    return np.array(order, dtype=np.int64)


def _subsets(n: int, k: int) -> np.ndarray:
    """All k-subsets of range(n) in colex order (those of range(m) come first), shape (C(n, k), k)."""
    combos = sorted(itertools.combinations(range(n), k), key=lambda t: t[::-1])
    return np.array(combos, dtype=np.int64).reshape(-1, k)


def solve_stance_bb(sites, corners=None, max_tension: float = MAX_TENSION, directions=None,
                    task_weights=None, site_weights=None, applied_wrench=None,
                    cone_angle: float | None = np.pi / 2, tol: float = 1e-9,
                    max_nodes: int = 50_000_000, starts: int | None = None, kicks: int = 10, seed: int = 0,
                    polish: bool = True, restrict: int = 8, verify: bool = True, parts: int = 2,
                    threads: int | None = None, _bound_scale: float = 1.0) -> StanceResult:
    """The same stance program as :func:`solve_stance_program`, by a dedicated branch and bound.

    Same problem, same optimum: the best one-to-one, cone-respecting assignment of members to sites
    by ``min_k lambda_k s_k``, where ``s_k`` is the largest multiple of task direction ``b_k`` the
    stance resists (with ``w_applied``) within tensions ``0 <= t <= t_max w_s``. The search
    (:mod:`reachbot.stance_program._bb`) bounds every subtree by LP duality with facet normals of
    the wrench zonotope and is complete: a subtree is discarded only when its bound shows that no
    stance in it beats the incumbent by more than ``tol`` (relative, ``tol * max(1, |z|)``).

    Parameters
    ----------
    sites, corners, max_tension, directions, task_weights, site_weights, applied_wrench, cone_angle
        As in :func:`solve_stance_program` (world frame, metres, newtons; ``sites`` shape
        (n_sites, 3), ``corners`` (n_members, 3), ``directions`` (n_directions, 6)). Task weights
        must be positive.
    tol : float
        Relative optimality tolerance of the proof.
    max_nodes : int
        Node budget of each part; a search that exhausts it raises RuntimeError (no unproven answer
        is returned).
    starts, kicks, seed : int
        Local search that gives the first incumbent (:func:`reachbot.stance_program._bb.local_search`);
        it only changes the running time, never the optimum. ``starts`` defaults to 4 (the
        restricted search below finds better starts for less time).
    polish : bool
        Improve the starting stance by exact re-assignment of every three members
        (:func:`reachbot.stance_program._bb.exact_polish`); running time only, as above.
    restrict : int
        Before the full search, solve the problem restricted to each member's ``restrict`` allowed
        sites of largest moment at full tension (``|H[c, s, 3:]|``, the torque arm times the
        tension cap) by the same branch and bound, starting from the local search's stance: a
        better start (at 30 published sites it finds the optimum on 8 of 10 seeds where the local
        search finds it on 1), running time only; 0 for none.
    verify : bool
        Re-evaluate the returned stance with one scipy ``linprog`` per direction (independent of the
        facet formula) and fall back to the MILP if they disagree by more than 1e-6 relative.
    parts : int
        The local search's starts and the branch and bound's tree are dealt out to this many
        independent parts (see "Parts" in :mod:`reachbot.stance_program._bb`), the best of them
        kept. The stance returned depends on ``parts`` only among stances whose values agree to
        ``tol``; for given ``parts`` it is the same bit for bit on any machine.
    threads : int, optional
        Threads that run the parts (default: as many as parts, at most the processor count). Never
        changes the result.
    _bound_scale : float
        Test hook: multiplies every bound before pruning. Values below 1 make the bounds wrong (too
        low), so that tests can show the comparison with enumeration catches a wrong bound.

    Returns
    -------
    StanceResult
        ``method="bb"``; ``scales`` are the largest resisted multiples ``s_k`` of the returned
        stance (from the LPs when ``verify``), shape (n_directions,).

    Notes
    -----
    Fewer than 6 members cannot span the wrench space; those instances go to the MILP.
    """
    from reachbot.stance_program import _bb as kernel

    sites = np.atleast_2d(np.asarray(sites, dtype=float))
    corners = cube_corners() if corners is None else np.atleast_2d(np.asarray(corners, dtype=float))
    B = task_basis() if directions is None else np.atleast_2d(np.asarray(directions, dtype=float))
    nc, ns, nk = len(corners), len(sites), len(B)
    lam = np.ones(nk) if task_weights is None else np.asarray(task_weights, dtype=float)
    w_site = np.ones(ns) if site_weights is None else np.asarray(site_weights, dtype=float)
    w0 = np.zeros(6) if applied_wrench is None else np.asarray(applied_wrench, dtype=float)
    if lam.shape != (nk,) or np.any(lam <= 0):
        raise ValueError("task_weights must be positive, one per direction")
    if w_site.shape != (ns,) or np.any(w_site < 0) or B.shape[1] != 6 or w0.shape != (6,):
        raise ValueError("site_weights (n_sites,) >= 0, directions (n, 6), applied_wrench (6,)")
    common = dict(max_tension=max_tension, directions=B, task_weights=lam, site_weights=w_site,
                  applied_wrench=w0)
    ok = allowed_pairs(corners, sites, cone_angle)
    if nc > ns or not _has_matching(ok):
        return StanceResult("infeasible", None, float("nan"), None, method="bb")
    if nc < 6:
        return solve_stance_program(sites, corners, cone_angle=cone_angle, **common)
    G = np.ascontiguousarray(wrench_columns(corners, sites))
    H = np.ascontiguousarray(G * (max_tension * w_site)[None, :, None])
    B = np.ascontiguousarray(B)
    comb5 = _subsets(nc, 5)
    z0, a0 = -np.inf, np.full(nc, -1, dtype=np.int64)
    if starts is None:
        starts = 4
    if parts < 1:
        raise ValueError("parts must be at least 1")
    if threads is None:
        cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
        threads = min(parts, cpus)
    if starts > 0:
        found = _in_parts(lambda p: kernel.local_search(G, H, ok, B, lam, w0, comb5, starts, kicks, seed, p, parts),
                          parts, threads)
        # the best value, the earliest start on ties: what one pass over all starts returns
        z0, a0, _, _ = max(found, key=lambda r: (r[0], -r[3]))
    if not np.isfinite(z0) or z0 < 0:
        # a stance that holds w0 has every s_k >= 0: demand a value above -tol
        z0, a0 = -2.0 * tol, np.full(nc, -1, dtype=np.int64)
    comb3, comb4, a0 = _subsets(nc, 3), _subsets(nc, 4), a0.astype(np.int64)
    lead = _spread_order(corners, ok)[: min(4, nc)]
    nodes = 0

    def search(ok_search, z_start, a_start, bound_scale):
        nonlocal nodes
        split = _SPLIT_DEPTH if parts > 1 else 0
        searched = _in_parts(lambda p: kernel.branch_and_bound(
            G, H, ok_search, B, lam, w0, float(z_start), a_start, tol, comb3, comb4, int(max_nodes), 4,
            float(bound_scale), p, parts, split, lead), parts, threads)
        nodes += sum(int(r[2]) for r in searched)
        if max(int(r[4]) for r in searched) != 0:
            raise RuntimeError(f"stance branch and bound stopped after {nodes} nodes without a proof")
        # each part returns z_start and a_start unless it beat them: the best part, the lowest on ties
        best = max(range(parts), key=lambda p: (searched[p][0], -p))
        return searched[best][0], searched[best][1]

    if restrict > 0:
        arm = np.linalg.norm(H[:, :, 3:], axis=-1)
        ok_r = np.zeros_like(ok)
        for c in range(nc):
            allowed = np.flatnonzero(ok[c])
            ok_r[c, allowed[np.argsort(-arm[c, allowed], kind="stable")[:restrict]]] = True
        if not np.array_equal(ok_r, ok) and _has_matching(ok_r):
            z0, a0 = search(ok_r, z0, a0, 1.0)
    if np.all(a0 >= 0) and z0 >= 0 and polish:
        z0, a0, _ = kernel.exact_polish(G, H, ok, B, lam, w0, float(z0), a0, tol, comb3, comb4, int(max_nodes))
    z, a = search(ok, z0, a0, _bound_scale)
    if np.any(a < 0):
        return StanceResult("infeasible", None, float("nan"), None, method="bb", nodes=int(nodes))
    a = a.astype(int)
    scales = None
    if verify:
        scales = assignment_scales(a, sites, corners, **common)
        lp = float(np.min(lam * scales))
        if not abs(lp - z) <= 1e-6 * max(1.0, abs(z)):
            import warnings

            warnings.warn(f"stance branch and bound value {z!r} differs from its LP check {lp!r}; "
                          "solving the MILP instead", RuntimeWarning, stacklevel=2)
            return solve_stance_program(sites, corners, cone_angle=cone_angle, **common)
        z = lp
    return StanceResult("optimal", a, float(z), scales, 0.0, method="bb", nodes=int(nodes))


# ---------------------------------------------------------------- independent evaluation


def direction_capacity(G_assigned: np.ndarray, direction: np.ndarray, caps: np.ndarray,
                       applied_wrench=None) -> float:
    """Largest ``s >= 0`` with ``G t = w0 + s b`` and ``0 <= t <= caps`` (one LP, scipy linprog).

    Parameters
    ----------
    G_assigned : numpy.ndarray
        Wrench columns of the assigned members, shape (n_members, 6).
    direction : numpy.ndarray
        Task direction ``b``, shape (6,).
    caps : numpy.ndarray
        Tension upper bounds in N, shape (n_members,).

    Returns
    -------
    float
        The scale in N (or N m), or ``-inf`` when even ``s = 0`` is infeasible.
    """
    m = len(G_assigned)
    w0 = np.zeros(6) if applied_wrench is None else np.asarray(applied_wrench, float)
    A_eq = np.hstack([G_assigned.T, -direction[:, None]])
    c = np.zeros(m + 1)
    c[-1] = -1.0
    bounds = [(0.0, float(cp)) for cp in caps] + [(0.0, None)]
    res = linprog(c, A_eq=A_eq, b_eq=w0, bounds=bounds, method="highs")
    if res.status == 2:
        return float("-inf")
    if res.status != 0:
        raise RuntimeError(f"direction LP failed: {res.message}")
    return float(-res.fun)


def evaluate_assignment(assignment, sites, corners=None, max_tension: float = MAX_TENSION,
                        directions=None, task_weights=None, site_weights=None,
                        applied_wrench=None, stop_below: float = -np.inf):
    """Least resisted task wrench of a fixed assignment, with one LP per direction.

    Parameters
    ----------
    assignment : array_like
        Site index of each member, shape (n_members,).
    stop_below : float
        Stop early and return the first weighted scale ``<= stop_below`` (pruning in enumeration).

    Returns
    -------
    float
        ``min_k lambda_k s_k`` (``-inf`` if the applied wrench cannot be balanced).
    """
    sites = np.atleast_2d(np.asarray(sites, float))
    corners = cube_corners() if corners is None else np.atleast_2d(np.asarray(corners, float))
    B = task_basis() if directions is None else np.atleast_2d(np.asarray(directions, float))
    lam = np.ones(len(B)) if task_weights is None else np.asarray(task_weights, float)
    w_site = np.ones(len(sites)) if site_weights is None else np.asarray(site_weights, float)
    assignment = np.asarray(assignment, int)
    G = wrench_columns(corners, sites)[np.arange(len(corners)), assignment]
    caps = max_tension * w_site[assignment]
    best = np.inf
    for k in range(len(B)):
        v = lam[k] * direction_capacity(G, B[k], caps, applied_wrench)
        best = min(best, v)
        if best <= stop_below:
            break
    return best


def assignment_scales(assignment, sites, corners=None, max_tension: float = MAX_TENSION,
                      directions=None, task_weights=None, site_weights=None, applied_wrench=None):
    """Largest resisted multiple ``s_k`` of every task direction for a fixed stance (LPs, linprog).

    Returns
    -------
    numpy.ndarray
        ``s_k`` in N (or N m), shape (n_directions,); ``-inf`` where the direction LP is infeasible.
        ``task_weights`` is accepted for a common signature and not used.
    """
    sites = np.atleast_2d(np.asarray(sites, float))
    corners = cube_corners() if corners is None else np.atleast_2d(np.asarray(corners, float))
    B = task_basis() if directions is None else np.atleast_2d(np.asarray(directions, float))
    w_site = np.ones(len(sites)) if site_weights is None else np.asarray(site_weights, float)
    assignment = np.asarray(assignment, int)
    G = wrench_columns(corners, sites)[np.arange(len(corners)), assignment]
    caps = max_tension * w_site[assignment]
    return np.array([direction_capacity(G, b, caps, applied_wrench) for b in B])


def exhaustive_optimum(sites, corners=None, cone_angle: float | None = np.pi / 2, **kw):
    """Best assignment by enumerating every one-to-one member-to-site map (LPs per direction).

    Assignments breaking the cone rule are skipped; an assignment is abandoned as soon as one
    direction cannot beat the incumbent. Cost grows as n_sites! / (n_sites - n_members)!.

    Returns
    -------
    tuple
        ``(objective, assignment)``; ``(nan, None)`` when no assignment is allowed or none can
        balance the applied wrench.
    """
    sites = np.atleast_2d(np.asarray(sites, float))
    corners = cube_corners() if corners is None else np.atleast_2d(np.asarray(corners, float))
    ok = allowed_pairs(corners, sites, cone_angle)
    best, arg = -np.inf, None
    found = False
    for perm in itertools.permutations(range(len(sites)), len(corners)):
        if not all(ok[c, s] for c, s in enumerate(perm)):
            continue
        found = True
        v = evaluate_assignment(perm, sites, corners, stop_below=best, **kw)
        if v > best:
            best, arg = v, np.array(perm)
    if not found or arg is None:
        return float("nan"), None
    return float(best), arg
