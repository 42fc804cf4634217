"""Compiled kernels of the stance program's branch and bound (see :mod:`reachbot.stance_program.program`).

Notation (shared with :mod:`reachbot.stance_program.program`)
----------------------------------------------------------------
``G[c, s]`` (shape (n_members, n_sites, 6)) is the unit-tension wrench of member ``c`` on site ``s``
in the world frame (N and N m per N); ``H[c, s] = cap_s G[c, s]`` (shape (n_members, n_sites, 6))
is the same column scaled by the site's tension limit ``cap_s = t_max w_s`` (N). ``Bl[k] = b_k /
lambda_k`` (shape (n_directions, 6)) are the task directions divided by their weights and ``w0``
(shape (6,)) is the applied wrench. A stance ``a`` (site of each member) spans the wrench zonotope
``Z(a) = {sum_c t_c G[c, a_c] : 0 <= t_c <= cap}``.

The bound
---------
For any wrench-space vector ``y`` (N^-1 units do not matter: everything below is homogeneous of
degree 0 in ``y``) and any stance ``a``, weak LP duality of the direction LP
``max s : w0 + s b_k in Z(a)`` gives ``s_k(a) <= (h_a(y) - y.w0) / (y.b_k)`` whenever ``y.b_k > 0``,
with the support function ``h_a(y) = sum_c max(0, y.H[c, a_c])``. Hence the objective
``min_k lambda_k s_k(a)`` is at most

    phi_a(y) = (h_a(y) - y.w0) / rho(y),     rho(y) = max_k y.Bl[k]   (when rho(y) > 0),

and replacing, for every member not yet fixed, its term by the largest term over the sites still
open to it gives a bound valid for every completion of a partial stance. A member on one site
pulls on one side of ``y`` only (its term in ``h(y)`` or in ``h(-y)`` is zero), so the bound of the
pair ``+y, -y`` is the largest, over the ways of sending each free member to one side, of the
lesser of the two side bounds (:func:`_pattern_bound`); this is what makes the bounds tight. This holds for *any*
``y``: the choice of ``y`` only decides how tight the bound is, never whether it is valid. Every
member's term (fixed or not) is summed, except in the look-aheads the terms of the members whose
columns ``y`` is built orthogonal to (zero by construction, up to rounding ~1e-15 of a term).
The tight choices are the facet normals of ``Z``: when the columns are in general position, the
facets of the full-dimensional zonotope ``Z(a)`` have the normals of the 5-subsets of its columns,
and ``min_k lambda_k s_k(a)`` is exactly the least ``phi_a`` over the ``C(n_members, 5)`` normals and
their negatives (``-inf`` when one of them has ``h_a(y) < y.w0``, i.e. ``w0`` is outside ``Z(a)``).

The search
----------
Depth-first over members: first the caller's ``lead`` members in their order (the caller passes
four spread-out corners: fewer facet evaluations in the pair look-ahead below), then the member
with the fewest open sites. At a node with ``d`` members fixed:

- every 5-subset of the fixed members gives a facet normal; its bound, with the free members at
  their best open site, prunes the node, and a free member's site is closed when the bound with the
  member on it cannot beat the incumbent (repeated until nothing changes);
- look-ahead (``4 <= d <= n_members - 2``): every 4-subset ``S`` of the fixed members (with the
  newest one) together with one free member ``c`` on an open site ``s`` gives the facet normal the
  child would have; ``s`` is closed for ``c`` when that bound cannot beat the incumbent;
- pair look-ahead (``d == 4`` and ``d == 5``, after the look-ahead, :func:`_pair_ac`): every 3-subset ``T`` of the
  fixed members with two free members on open sites ``c1@s1``, ``c2@s2`` gives a facet normal;
  ``s1`` is closed for ``c1`` when some other free member has no open site ``s2`` for which every
  such bound beats the incumbent (arc consistency, repeated while sites close). With 4 members
  fixed, this is what prunes: at 30 sites it discards 99 % of the depth-4 nodes, whose facets
  otherwise leave three free members outside; at depth 5 it discards most of the survivors'
  children when the incumbent is still poor;
- Hall's condition (a system of distinct open sites for the free members) must hold;
- at a leaf the facet bounds are the exact objective (see above), which becomes the incumbent when
  it beats the old one by more than ``tol``.

Parts
-----
The search splits into ``n_parts`` independent parts that can run on as many threads (the kernels
release the GIL): the nodes made at ``split_depth`` are dealt out in turn. For every part to build
the same tree above that depth, those nodes are pruned against the common starting value ``z0`` and
branch the starting incumbent's site first; below it each part prunes against the best it has found
itself. The parts share nothing while they run, so each one's result depends only on the problem,
the start and its number, never on threads or timing; the caller keeps the best (the lowest part on
ties).

A node is pruned when its bound is ``<= incumbent + tol``: the search proves that no stance beats the
returned one by more than ``tol`` (plus floating-point rounding of the bounds, ~1e-13 relative).
The caller re-evaluates the returned stance with independent LPs, which guards the one place where
the facet formula needs general position (the exact value at a leaf).
"""

from __future__ import annotations

import numpy as np
from numba import njit

_INF = np.inf


@njit(cache=True, error_model="numpy")
def _dot6(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3] + a[4] * b[4] + a[5] * b[5]


@njit(cache=True, error_model="numpy")
def _rho_pm(n, Bl):
    """``(max_k n.Bl[k], max_k -n.Bl[k])``."""
    hi = -_INF
    lo = _INF
    for k in range(Bl.shape[0]):
        v = _dot6(n, Bl[k])
        if v > hi:
            hi = v
        if v < lo:
            lo = v
    return hi, -lo


@njit(cache=True, error_model="numpy")
def _side_bound(supply, wn, rho):
    """Bound from one side ``y`` of a normal: ``(h(y) - y.w0) / rho(y)``; no bound (inf) when ``rho(y) <= 0``."""
    if rho > 1e-12:
        return (supply - wn) / rho
    return _INF


@njit(cache=True, error_model="numpy")
def _facet_bound(sp, sm, n, w0, Bl):
    """Bound of the normal pair ``+n, -n`` with supports ``sp = h(n)``, ``sm = h(-n)``."""
    wn = _dot6(n, w0)
    rp, rm = _rho_pm(n, Bl)
    return min(_side_bound(sp, wn, rp), _side_bound(sm, -wn, rm))


@njit(cache=True, error_model="numpy")
def _pattern_bound(Fp, Fm, A, Bv, m, wn, rp, rm, zt):
    """Bound of a normal pair when ``m`` free members each pull on one side only.

    A member on one site contributes to ``h(n)`` or to ``h(-n)``, never to both; ``A[i]`` and
    ``Bv[i]`` are free member ``i``'s largest contribution to each side over its open sites and
    ``Fp``, ``Fm`` the fixed members' sum. The bound is the largest, over the ``2**m`` choices of a
    side for each free member, of the lesser side bound. Stops as soon as one choice exceeds ``zt``
    (then the value returned is only some value above ``zt``). A unit normal's case of
    :func:`_pattern_bound_h`.
    """
    return _pattern_bound_h(Fp, Fm, A, Bv, m, wn, rp, rm, 1.0, zt)


@njit(cache=True, error_model="numpy")
def _pattern_bound_h(Fp, Fm, A, Bv, m, wn, rp, rm, nrm, zt):
    """:func:`_pattern_bound` for a normal of norm ``nrm`` (not 1): the same value, by homogeneity.

    ``rp``, ``rm`` are ``max_k +-n.Bl[k]`` of that normal; a side whose ``rho <= 1e-12 nrm`` gives no
    bound (as ``rho <= 1e-12`` for a unit normal). One division per side instead of one per mask.
    """
    ip = 1.0 / rp if rp > 1e-12 * nrm else 0.0
    im = 1.0 / rm if rm > 1e-12 * nrm else 0.0
    xp = Fp - wn
    xm = Fm + wn
    best = -_INF
    for mask in range(1 << m):
        sp = xp
        sm = xm
        for i in range(m):
            if (mask >> i) & 1:
                sp += A[i]
            else:
                sm += Bv[i]
        bp = sp * ip if ip > 0 else _INF
        bm = sm * im if im > 0 else _INF
        b = min(bp, bm)
        if b > best:
            best = b
            if best > zt:
                return best
    return best


@njit(cache=True, error_model="numpy")
def _leaf_value(asg, normals, nf, H, B, lam, w0):
    """Objective of a full stance from the normals ``normals[:nf]`` of its 5-subsets, per direction.

    For each direction ``k`` the scales ``s`` with ``w0 + s b_k`` in the zonotope form the interval
    cut out by the facet inequalities ``+-n.(w0 + s b_k) <= h(+-n)`` and ``s >= 0``; the stance is
    infeasible (``-inf``) when an interval is empty, and otherwise the objective is
    ``min_k lambda_k`` (upper end). A facet nearly parallel to ``b_k`` (``|n.b_k| <= 1e-12``) is
    skipped, so that doubt always errs upwards: an overestimate is caught by the caller's LP check
    of the returned stance, an underestimate could not be.
    """
    nc = asg.shape[0]
    nk = B.shape[0]
    hi = np.full(nk, _INF)
    lo = np.zeros(nk)
    for f in range(nf):
        n = normals[f]
        sp = 0.0
        sm = 0.0
        for c in range(nc):
            v = _dot6(n, H[c, asg[c]])
            if v > 0:
                sp += v
            else:
                sm -= v
        wn = _dot6(n, w0)
        nump = sp - wn  # +n: s q <= nump
        numm = sm + wn  # -n: -s q <= numm
        for k in range(nk):
            q = _dot6(n, B[k])
            if q > 1e-12:
                hi[k] = min(hi[k], nump / q)
                lo[k] = max(lo[k], -numm / q)
            elif q < -1e-12:
                hi[k] = min(hi[k], numm / -q)
                lo[k] = max(lo[k], nump / q)
    val = _INF
    for k in range(nk):
        if lo[k] > hi[k] + 1e-9 * max(1.0, abs(hi[k])):
            return -_INF
        val = min(val, lam[k] * hi[k])
    return val


@njit(cache=True, error_model="numpy")
def _complement(rows, m, out_basis):
    """Orthonormal basis of the orthogonal complement of ``rows[:m]`` (each shape (6,)), ``1 <= m <= 5``.

    Householder QR of the ``6 x m`` matrix whose columns are the rows: ``Q = H_0 ... H_{m-1}`` and the
    complement is spanned by ``Q e_m, ..., Q e_5``. Writes these ``6 - m`` unit vectors into
    ``out_basis[:6 - m]`` (shape (6, 6); its last ``m`` rows hold the reflection vectors on return) and
    returns the smallest relative residual met on the rows, ``|R_jj| / |row_j|`` (the part of row ``j``
    orthogonal to the rows before it). When that is 0 (dependent rows) the basis is not computed;
    callers skip such subsets (they test the residual against 1e-12).
    """
    cond = 1.0
    tmp = out_basis[0]
    for j in range(m):
        for t in range(6):
            tmp[t] = rows[j, t]
        n0 = np.sqrt(_dot6(tmp, tmp))
        for i in range(j):  # the reflections so far
            v = out_basis[6 - m + i]
            d = 2.0 * _dot6(v, tmp)
            for t in range(6):
                tmp[t] -= d * v[t]
        s2 = 0.0
        for t in range(j, 6):
            s2 += tmp[t] * tmp[t]
        nx = np.sqrt(s2)
        r = nx / n0 if n0 > 0 else 0.0
        if r < cond:
            cond = r
        if not nx > 0:
            return 0.0
        alpha = -nx if tmp[j] >= 0 else nx
        v = out_basis[6 - m + j]
        for t in range(j):
            v[t] = 0.0
        v[j] = tmp[j] - alpha
        for t in range(j + 1, 6):
            v[t] = tmp[t]
        vn = np.sqrt(_dot6(v, v))
        for t in range(6):
            v[t] /= vn
    for k in range(6 - m):
        x = out_basis[k]
        for t in range(6):
            x[t] = 0.0
        x[m + k] = 1.0
        for i in range(m - 1, -1, -1):
            v = out_basis[6 - m + i]
            d = 2.0 * _dot6(v, x)
            for t in range(6):
                x[t] -= d * v[t]
    return cond


@njit(cache=True, error_model="numpy")
def _normal5(rows, out, work):
    """Unit normal of five 6-vectors ``rows[:5]`` into ``out`` (``work``: scratch, shape (6, 6)).

    Returns the conditioning of the rows (0 when they are dependent).
    """
    cond = _complement(rows, 5, work)
    for t in range(6):
        out[t] = work[0, t]
    return cond


@njit(cache=True, error_model="numpy")
def stance_value(asg, G, H, B, lam, w0, comb5):
    """Objective ``min_k lambda_k s_k`` of a full stance from the normals of its 5-subsets.

    Parameters
    ----------
    asg : numpy.ndarray
        Site of each member, shape (n_members,), int.
    G, H, B, lam, w0
        See the module notes (``B`` unweighted directions (n_directions, 6), ``lam`` (n_directions,)).
    comb5 : numpy.ndarray
        All 5-subsets of ``range(n_members)``, shape (C(n_members, 5), 5), int.

    Returns
    -------
    float
        The objective (exact for columns in general position, never below it), ``-inf`` when the
        stance cannot hold ``w0`` together with every task direction.
    """
    nf = comb5.shape[0]
    rows = np.empty((5, 6))
    work = np.empty((6, 6))
    normals = np.empty((nf, 6))
    k = 0
    for f in range(nf):
        for i in range(5):
            c = comb5[f, i]
            for t in range(6):
                rows[i, t] = G[c, asg[c], t]
        if _normal5(rows, normals[k], work) > 1e-12:
            k += 1
    return _leaf_value(asg, normals, k, H, B, lam, w0)


@njit(cache=True, error_model="numpy")
def _hall(dn, dl, free_m, nfree, ns):
    """Whether the free members ``free_m[:nfree]`` can take distinct open sites (augmenting paths)."""
    owner = np.full(ns, -1, dtype=np.int64)
    held = np.full(dn.shape[0], -1, dtype=np.int64)
    from_m = np.empty(ns, dtype=np.int64)
    seen = np.empty(ns, dtype=np.bool_)
    queue = np.empty(nfree + 1, dtype=np.int64)
    for i in range(nfree):
        c0 = free_m[i]
        seen[:] = False
        head = 0
        tail = 1
        queue[0] = c0
        found = -1
        while head < tail and found < 0:
            c = queue[head]
            head += 1
            for j in range(dn[c]):
                s = dl[c, j]
                if seen[s]:
                    continue
                seen[s] = True
                from_m[s] = c
                if owner[s] < 0:
                    found = s
                    break
                queue[tail] = owner[s]
                tail += 1
        if found < 0:
            return False
        s = found
        while True:
            c = from_m[s]
            prev = held[c]
            owner[s] = c
            held[c] = s
            if c == c0:
                break
            s = prev
    return True


@njit(cache=True, error_model="numpy")
def _facet_sides(n, H, asg, dn_d, dl_d, free_m, nfree, skip_c, skip_s, A, Bv):
    """Fixed supports ``(h(n), h(-n))`` of the fixed members, and each other free member's best sides.

    Member ``skip_c`` (if >= 0) is taken as fixed on site ``skip_s``, which the other free members may
    not use. ``A[i]``, ``Bv[i]`` receive the largest ``max(0, +-n.H)`` over the open sites of the
    ``i``-th other free member; returns ``(Fp, Fm, m)`` with ``m`` the number of other free members.
    """
    tp = 0.0
    tm = 0.0
    nc = asg.shape[0]
    for c in range(nc):
        if asg[c] >= 0:
            v = _dot6(n, H[c, asg[c]])
            if v > 0:
                tp += v
            else:
                tm -= v
    if skip_c >= 0:
        v = _dot6(n, H[skip_c, skip_s])
        if v > 0:
            tp += v
        else:
            tm -= v
    m = 0
    for i in range(nfree):
        c = free_m[i]
        if c == skip_c:
            continue
        a1 = 0.0
        a2 = 0.0
        for j in range(dn_d[c]):
            s = dl_d[c, j]
            if s == skip_s:
                continue
            v = _dot6(n, H[c, s])
            if v > a1:
                a1 = v
            elif -v > a2:
                a2 = -v
        A[m] = a1
        Bv[m] = a2
        m += 1
    return tp, tm, m


@njit(cache=True, error_model="numpy")
def _cross3(a, b, out):
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@njit(cache=True, error_model="numpy")
def _pair_ac(G, H, capv, Bl, w0, asg, path_c, path_s, dcur, dn_d, dl_d, free_m, nfree, zt, comb3, key, stat,
             PG, PHx, PHy, PHz, PO, PL, PW, nout, okT, rows, basis, A, Bv):
    """Pair look-ahead: close site ``s1`` of free member ``c1`` when some other free member ``c2`` has no
    open site ``s2`` such that every facet (3 fixed members, c1@s1, c2@s2) can beat ``zt``.

    For each 3-subset ``T`` of the fixed members everything is done in the 3-D orthogonal complement
    of their columns: the candidate normal is the cross product of the projected columns of
    ``c1@s1`` and ``c2@s2`` (the fixed members of ``T`` and the pair pull orthogonally to it), the
    other fixed members contribute their exact terms and the other free members their best open
    site per side (:func:`_pattern_bound`). Members are taken fewest-``key`` first (the open-site
    count); the 3-subset and the member ``c2`` that refuted the last site are tried first. Closing
    sites shrinks the other members' best terms, so the sweep repeats until nothing closes.

    ``capv`` (shape (n_sites,)) is the tension cap of each site (``H[c, s] = capv[s] G[c, s]``).
    ``stat[0]`` counts facet evaluations and ``stat[1]`` calls; ``PG`` ... ``Bv`` are work arrays
    of the caller (shapes in :func:`branch_and_bound`). Returns False when a free member is left
    without an open site.
    """
    nc = asg.shape[0]
    nk = Bl.shape[0]
    ncomb = 1
    for i in range(3):
        ncomb = ncomb * (dcur - i) // (i + 1)
    # task directions that come in +- pairs (the default basis): half of them give rho
    nkr = nk
    if nk % 2 == 0:
        sym = True
        for kk in range(nk // 2):
            for t in range(6):
                if Bl[kk + nk // 2, t] != -Bl[kk, t]:
                    sym = False
        if sym:
            nkr = nk // 2
    for f in range(ncomb):
        okT[f] = False
        for i in range(3):
            pi = comb3[f, i]
            for t in range(6):
                rows[i, t] = G[path_c[pi], path_s[pi], t]
        if _complement(rows, 3, basis) < 1e-12:
            continue
        okT[f] = True
        for i in range(nfree):
            c = free_m[i]
            for j in range(dn_d[c]):
                s = dl_d[c, j]
                g0 = _dot6(basis[0], G[c, s])
                g1 = _dot6(basis[1], G[c, s])
                g2 = _dot6(basis[2], G[c, s])
                PG[f, c, j, 0] = g0
                PG[f, c, j, 1] = g1
                PG[f, c, j, 2] = g2
                PHx[f, c, j] = capv[s] * g0  # H = cap G
                PHy[f, c, j] = capv[s] * g1
                PHz[f, c, j] = capv[s] * g2
        k = 0
        for c in range(nc):  # the fixed members outside T (those of T pull in its plane)
            if asg[c] >= 0 and c != path_c[comb3[f, 0]] and c != path_c[comb3[f, 1]] and c != path_c[comb3[f, 2]]:
                for r in range(3):
                    PO[f, k, r] = _dot6(basis[r], H[c, asg[c]])
                k += 1
        nout[f] = k
        for kk in range(nk):
            for r in range(3):
                PL[f, kk, r] = _dot6(basis[r], Bl[kk])
        for r in range(3):
            PW[f, r] = _dot6(basis[r], w0)
    # free members by open sites, fewest first (the likeliest to run out); T and c2 move to the
    # front of their order when they refute a pair (the likeliest to refute the next one)
    stat[1] += 1
    ordm = np.empty(nfree, dtype=np.int64)
    for i in range(nfree):
        ordm[i] = free_m[i]
    for i in range(1, nfree):
        c = ordm[i]
        j = i - 1
        while j >= 0 and key[ordm[j]] > key[c]:
            ordm[j + 1] = ordm[j]
            j -= 1
        ordm[j + 1] = c
    ord2 = ordm.copy()
    ordT = np.empty(ncomb, dtype=np.int64)
    nT = 0
    for f in range(ncomb):
        if okT[f]:
            ordT[nT] = f
            nT += 1
    changed = True
    while changed:
        changed = False
        for i1 in range(nfree):
            c1 = ordm[i1]
            k1 = 0
            for j1 in range(dn_d[c1]):
                s1 = dl_d[c1, j1]
                keep = True
                for i2 in range(nfree):
                    c2 = ord2[i2]
                    if c2 == c1:
                        continue
                    supported = False
                    for j2 in range(dn_d[c2]):
                        s2 = dl_d[c2, j2]
                        if s2 == s1:
                            continue
                        good = True
                        for iT in range(nT):
                            f = ordT[iT]
                            ax = PG[f, c1, j1, 0]
                            ay = PG[f, c1, j1, 1]
                            az = PG[f, c1, j1, 2]
                            bx = PG[f, c2, j2, 0]
                            by = PG[f, c2, j2, 1]
                            bz = PG[f, c2, j2, 2]
                            m0 = ay * bz - az * by
                            m1 = az * bx - ax * bz
                            m2 = ax * by - ay * bx
                            nm = np.sqrt(m0 * m0 + m1 * m1 + m2 * m2)
                            if nm < 1e-9:
                                continue
                            # the bound is homogeneous of degree 0 in m: m is left unnormalised and the
                            # thresholds of unit m are scaled by its norm
                            tp = 0.0
                            tm = 0.0
                            for k in range(nout[f]):
                                v = m0 * PO[f, k, 0] + m1 * PO[f, k, 1] + m2 * PO[f, k, 2]
                                if v > 0:
                                    tp += v
                                else:
                                    tm -= v
                            mm = 0
                            for i3 in range(nfree):
                                c3 = free_m[i3]
                                if c3 == c1 or c3 == c2:
                                    continue
                                a1 = 0.0
                                a2 = 0.0
                                X = PHx[f, c3]
                                Y = PHy[f, c3]
                                Z = PHz[f, c3]
                                for j3 in range(dn_d[c3]):
                                    v = m0 * X[j3] + m1 * Y[j3] + m2 * Z[j3]
                                    a1 = max(a1, v)
                                    a2 = min(a2, v)
                                A[mm] = a1
                                Bv[mm] = -a2
                                mm += 1
                            hi = -_INF
                            lo = _INF
                            for kk in range(nkr):
                                v = m0 * PL[f, kk, 0] + m1 * PL[f, kk, 1] + m2 * PL[f, kk, 2]
                                hi = max(hi, v)
                                lo = min(lo, v)
                            if nkr < nk:  # directions in +- pairs: the other half is the negation
                                hi = max(hi, -lo)
                                lo = -hi
                            wn = m0 * PW[f, 0] + m1 * PW[f, 1] + m2 * PW[f, 2]
                            stat[0] += 1
                            if mm == 2 and hi > 1e-12 * nm and -lo > 1e-12 * nm:
                                # the four ways of sending the two other free members to a side; each
                                # side bound (x / rho) compared with zt without dividing
                                xp = tp - wn
                                xm = tm + wn
                                hz = zt * hi
                                mz = -zt * lo
                                refuted = ((xp + A[0] + A[1] <= hz or xm <= mz)
                                           and (xp + A[0] <= hz or xm + Bv[1] <= mz)
                                           and (xp + A[1] <= hz or xm + Bv[0] <= mz)
                                           and (xp <= hz or xm + Bv[0] + Bv[1] <= mz))
                            elif mm == 1 and hi > 1e-12 * nm and -lo > 1e-12 * nm:
                                xp = tp - wn
                                xm = tm + wn
                                hz = zt * hi
                                mz = -zt * lo
                                refuted = ((xp + A[0] <= hz or xm <= mz) and (xp <= hz or xm + Bv[0] <= mz))
                            else:
                                inv = 1.0 / nm
                                for i3 in range(mm):
                                    A[i3] *= inv
                                    Bv[i3] *= inv
                                refuted = _pattern_bound(tp * inv, tm * inv, A, Bv, mm, wn * inv, hi * inv,
                                                         -lo * inv, zt) <= zt
                            if refuted:
                                good = False
                                for t2 in range(iT, 0, -1):
                                    ordT[t2] = ordT[t2 - 1]
                                ordT[0] = f
                                break
                        if good:
                            supported = True
                            break
                    if not supported:
                        keep = False
                        # c2 refuted s1: try it first for the next site
                        for t2 in range(i2, 0, -1):
                            ord2[t2] = ord2[t2 - 1]
                        ord2[0] = c2
                        break
                if keep:
                    dl_d[c1, k1] = s1
                    for f in range(ncomb):
                        for r in range(3):
                            PG[f, c1, k1, r] = PG[f, c1, j1, r]
                        PHx[f, c1, k1] = PHx[f, c1, j1]
                        PHy[f, c1, k1] = PHy[f, c1, j1]
                        PHz[f, c1, k1] = PHz[f, c1, j1]
                    k1 += 1
            if k1 < dn_d[c1]:
                changed = True
                dn_d[c1] = k1
                if k1 == 0:
                    return False
    return True


@njit(cache=True, error_model="numpy", nogil=True)
def branch_and_bound(G, H, ok, B, lam, w0, z0, asg0, tol_rel, comb3, comb4, max_nodes, pair_depth,
                     bound_scale, part, n_parts, split_depth, lead):
    """Best stance by depth-first branch and bound with facet bounds (see the module notes).

    Parameters
    ----------
    G, H : numpy.ndarray
        Unit and capped wrench columns, shape (n_members, n_sites, 6).
    ok : numpy.ndarray
        Allowed member-site pairs, shape (n_members, n_sites), bool.
    B, lam, w0 : numpy.ndarray
        Task directions (n_directions, 6), their weights (n_directions,) and the applied wrench (6,).
    z0 : float
        The value to beat: a stance is only returned when its value exceeds ``z0`` by the tolerance
        (the value of the starting incumbent ``asg0``, or slightly below 0 for none).
    asg0 : numpy.ndarray
        Starting incumbent, shape (n_members,), int (its sites are tried first).
    tol_rel : float
        A node is pruned when its bound is ``<= z + tol_rel * max(1, |z|)``.
    comb3, comb4 : numpy.ndarray
        3- and 4-subsets of ``range(n_members)`` in colex order, shapes (C(n, 3), 3), (C(n, 4), 4).
    max_nodes : int
        Give up (status 1) after this many nodes.
    pair_depth : int
        The pair look-ahead (:func:`_pair_ac`) runs at this depth and the next (4: depths 4 and 5;
        -1 for none).
    bound_scale : float
        Every bound is multiplied by this before pruning (1; below 1 only to test that a wrong bound
        is caught).
    part, n_parts, split_depth : int
        Search only part ``part`` of ``n_parts`` (see "Parts" in the module notes): the nodes made at
        depth ``split_depth`` are numbered in the order made and this call keeps those whose number
        is ``part`` modulo ``n_parts``. Above that depth every node is pruned against ``z0`` (not
        the best value found so far) and branches the starting incumbent's site first, so every
        part builds the same tree there and the parts cover the search exactly once between them.
        ``0, 1, 0``: the whole search.
    lead : numpy.ndarray
        Members to branch on first, in this order (shape (n_lead,), int, distinct); below depth
        ``n_lead`` the free member with the fewest open sites. Any order gives the same optimum;
        it changes the work (see "The search" in the module notes).

    Returns
    -------
    tuple
        ``(value, stance (n_members,), nodes, leaves, status, made, kept, stat)``: the best value
        found (``z0`` when nothing beat it), its stance (``asg0`` then), nodes and leaves visited,
        status 0 when the search is complete; nodes made and kept per depth (shape (n_members + 1,))
        and the pair look-ahead's facet evaluations and calls (``stat[:2]``).
    """
    nc, ns = ok.shape
    Bl = np.empty_like(B)
    for k in range(B.shape[0]):
        for t in range(6):
            Bl[k, t] = B[k, t] / lam[k]
    # the tension cap of each site: H[c, s] = capv[s] G[c, s] (the look-aheads project G only)
    capv = np.zeros(ns)
    for s in range(ns):
        gg = _dot6(G[0, s], G[0, s])
        if gg > 0:
            capv[s] = _dot6(H[0, s], G[0, s]) / gg
        for c in range(nc):
            for t in range(6):
                if abs(H[c, s, t] - capv[s] * G[c, s, t]) > 1e-12 * (1.0 + abs(H[c, s, t])):
                    raise ValueError("H must be G times a tension cap per site")
    dn = np.zeros((nc + 1, nc), dtype=np.int64)
    dl = np.zeros((nc + 1, nc, ns), dtype=np.int64)
    for c in range(nc):
        k = 0
        for s in range(ns):
            if ok[c, s]:
                dl[0, c, k] = s
                k += 1
        dn[0, c] = k
    asg = np.full(nc, -1, dtype=np.int64)
    path_c = np.zeros(nc, dtype=np.int64)
    path_s = np.zeros(nc, dtype=np.int64)
    br_c = np.zeros(nc + 1, dtype=np.int64)
    br_sites = np.zeros((nc + 1, ns), dtype=np.int64)
    br_n = np.zeros(nc + 1, dtype=np.int64)
    br_i = np.zeros(nc + 1, dtype=np.int64)
    max_f = 1
    for i in range(5):
        max_f = max_f * (nc - i) // (i + 1)
    fnorm = np.zeros((max_f + 1, 6))
    fcount = np.zeros(nc + 1, dtype=np.int64)
    lab = np.full((nc, ns), _INF)
    best_z = z0
    best_a = asg0.copy()
    free_m = np.zeros(nc, dtype=np.int64)
    rows = np.zeros((5, 6))
    basis = np.zeros((6, 6))
    work = np.zeros((6, 6))
    Mp = np.zeros(nc)
    Mm = np.zeros(nc)
    A = np.zeros(nc)
    Bv = np.zeros(nc)
    nk = B.shape[0]
    nkr = nk  # rows of Bl needed for rho: half when they come in +- pairs (the default basis)
    if nk % 2 == 0:
        sym = True
        for k in range(nk // 2):
            for t in range(6):
                if Bl[k + nk // 2, t] != -Bl[k, t]:
                    sym = False
        if sym:
            nkr = nk // 2
    PG0 = np.zeros((nc, ns))
    PG1 = np.zeros((nc, ns))
    PH0 = np.zeros((nc, ns))
    PH1 = np.zeros((nc, ns))
    drop = np.zeros((nc, ns), dtype=np.bool_)
    FX0 = np.zeros(nc)
    FX1 = np.zeros(nc)
    L0 = np.zeros(nk)
    L1 = np.zeros(nk)
    vp = np.zeros((nc, ns))
    vm = np.zeros((nc, ns))
    nodes = 0
    n_split = 0
    leaves = 0
    status = 0
    made = np.zeros(nc + 1, dtype=np.int64)
    stat = np.zeros(4, dtype=np.int64)
    key = np.zeros(nc)
    nT = 1
    for i in range(3):
        nT = nT * (max(pair_depth + 1, 3) - i) // (i + 1)
    pPG = np.zeros((nT, nc, ns, 3))
    pPHx = np.zeros((nT, nc, ns))
    pPHy = np.zeros((nT, nc, ns))
    pPHz = np.zeros((nT, nc, ns))
    pPO = np.zeros((nT, nc, 3))
    pPL = np.zeros((nT, B.shape[0], 3))
    pPW = np.zeros((nT, 3))
    pnout = np.zeros(nT, dtype=np.int64)
    pokT = np.zeros(nT, dtype=np.bool_)
    kept = np.zeros(nc + 1, dtype=np.int64)

    for c in range(nc):
        free_m[c] = c
    if not _hall(dn[0], dl[0], free_m, nc, ns):
        return (best_z, best_a, 0, 0, 0, np.zeros(nc + 1, dtype=np.int64), np.zeros(nc + 1, dtype=np.int64),
                np.zeros(4, dtype=np.int64))
    d = 0
    state = 1  # 1: set up the branching of the node at depth d; 2: its next child; 3: backtrack
    while True:
        if state == 1:
            cbest = -1
            nbest = ns + 1
            if d < lead.shape[0]:
                cbest = lead[d]
            else:
                for c in range(nc):
                    if asg[c] < 0 and dn[d, c] < nbest:
                        nbest = dn[d, c]
                        cbest = c
            br_c[d] = cbest
            m = dn[d, cbest]
            for i in range(m):
                br_sites[d, i] = dl[d, cbest, i]
            if d >= 4:  # largest look-ahead bound first
                for i in range(1, m):
                    s = br_sites[d, i]
                    v = lab[cbest, s]
                    j = i - 1
                    while j >= 0 and lab[cbest, br_sites[d, j]] < v:
                        br_sites[d, j + 1] = br_sites[d, j]
                        j -= 1
                    br_sites[d, j + 1] = s
            s0 = best_a[cbest] if d >= split_depth else asg0[cbest]
            for i in range(m):  # the incumbent's site first
                if br_sites[d, i] == s0:
                    for j in range(i, 0, -1):
                        br_sites[d, j] = br_sites[d, j - 1]
                    br_sites[d, 0] = s0
                    break
            br_n[d] = m
            br_i[d] = 0
            state = 2
            continue
        if state == 3:
            if d == 0:
                break
            d -= 1
            asg[br_c[d]] = -1
            state = 2
            continue
        # state 2
        if br_i[d] >= br_n[d]:
            state = 3
            continue
        c = br_c[d]
        s = br_sites[d, br_i[d]]
        br_i[d] += 1
        dc = d + 1
        if dc == split_depth:
            n_split += 1
            if (n_split - 1) % n_parts != part:  # another part's node
                continue
        asg[c] = s
        path_c[d] = c
        path_s[d] = s
        nodes += 1
        if nodes > max_nodes:
            status = 1
            break
        made[dc] += 1
        zt = best_z + tol_rel * max(1.0, abs(best_z))
        if dc < split_depth:  # the tree every part shares: pruned against the common start only
            zt = z0 + tol_rel * max(1.0, abs(z0))
        zp = zt / bound_scale  # pruning threshold (bound_scale = 1: the bounds as derived)
        nfree = 0
        alive = True
        for c2 in range(nc):
            if asg[c2] >= 0:
                dn[dc, c2] = 0
                continue
            k = 0
            for i in range(dn[d, c2]):
                s2 = dl[d, c2, i]
                if s2 != s:
                    dl[dc, c2, k] = s2
                    k += 1
            dn[dc, c2] = k
            free_m[nfree] = c2
            nfree += 1
            if k == 0:
                alive = False
        if not alive:
            asg[c] = -1
            continue
        # new full facets: the newest member with every 4-subset of the earlier path
        fc = fcount[d]
        if dc >= 5:
            ncomb = 1
            for i in range(4):
                ncomb = ncomb * (dc - 1 - i) // (i + 1)
            for f in range(ncomb):
                for i in range(4):
                    pi = comb4[f, i]
                    for t in range(6):
                        rows[i, t] = G[path_c[pi], path_s[pi], t]
                for t in range(6):
                    rows[4, t] = G[c, s, t]
                if _normal5(rows, fnorm[fc], work) > 1e-12:
                    fc += 1
        fcount[dc] = fc
        # full facets: prune, and close the sites of free members that cannot beat zt (to a fixpoint)
        for it in range(50):
            changed = False
            for f in range(fc):
                tp = 0.0
                tm = 0.0
                for c2 in range(nc):
                    if asg[c2] >= 0:
                        v = _dot6(fnorm[f], H[c2, asg[c2]])
                        if v > 0:
                            tp += v
                        else:
                            tm -= v
                for i in range(nfree):
                    c2 = free_m[i]
                    a1 = 0.0
                    a2 = 0.0
                    for j in range(dn[dc, c2]):
                        v = _dot6(fnorm[f], H[c2, dl[dc, c2, j]])
                        if v > 0:
                            vp[c2, j] = v
                            vm[c2, j] = 0.0
                            if v > a1:
                                a1 = v
                        else:
                            vp[c2, j] = 0.0
                            vm[c2, j] = -v
                            if -v > a2:
                                a2 = -v
                    Mp[i] = a1
                    Mm[i] = a2
                wn = _dot6(fnorm[f], w0)
                rp, rm = _rho_pm(fnorm[f], Bl)
                if _pattern_bound(tp, tm, Mp, Mm, nfree, wn, rp, rm, zp) <= zp:
                    alive = False
                    break
                for i in range(nfree):
                    c2 = free_m[i]
                    # the other free members' sides, member i left out
                    for i2 in range(nfree - 1):
                        src = i2 if i2 < i else i2 + 1
                        A[i2] = Mp[src]
                        Bv[i2] = Mm[src]
                    k = 0
                    m = dn[dc, c2]
                    for j in range(m):
                        b2 = _pattern_bound(tp + vp[c2, j], tm + vm[c2, j], A, Bv, nfree - 1,
                                            wn, rp, rm, zp)
                        if b2 > zp:
                            dl[dc, c2, k] = dl[dc, c2, j]
                            vp[c2, k] = vp[c2, j]
                            vm[c2, k] = vm[c2, j]
                            k += 1
                    if k < m:
                        changed = True
                        dn[dc, c2] = k
                        if k == 0:
                            alive = False
                            break
                if not alive:
                    break
            if not alive or not changed:
                break
        if alive and dc == nc:
            leaves += 1
            val = _leaf_value(asg, fnorm, fc, H, B, lam, w0)
            if val > zt:
                best_z = val
                for c2 in range(nc):
                    best_a[c2] = asg[c2]
            asg[c] = -1
            continue
        if alive and dc >= 4 and dc <= nc - 2:
            # look-ahead: each 4-subset (newest member + 3 earlier) with one free member on an open site
            for i in range(nfree):
                c2 = free_m[i]
                for j in range(dn[dc, c2]):
                    lab[c2, dl[dc, c2, j]] = _INF
            ncomb = 1
            for i in range(3):
                ncomb = ncomb * (dc - 1 - i) // (i + 1)
            for f in range(ncomb):
                for i in range(3):
                    pi = comb3[f, i]
                    for t in range(6):
                        rows[i, t] = G[path_c[pi], path_s[pi], t]
                for t in range(6):
                    rows[3, t] = G[c, s, t]
                if _complement(rows, 4, basis) < 1e-12:
                    continue
                # everything in the 2-D complement (b0, b1) of the 4 columns: a candidate normal is
                # n = q0 b1 - q1 b0 with (q0, q1) = (b0.G, b1.G) of the fifth column, and
                # n.x = q0 (b1.x) - q1 (b0.x) for any wrench x
                for i in range(nfree):
                    c2 = free_m[i]
                    for j in range(dn[dc, c2]):
                        s2 = dl[dc, c2, j]
                        PG0[c2, j] = _dot6(basis[0], G[c2, s2])
                        PG1[c2, j] = _dot6(basis[1], G[c2, s2])
                        PH0[c2, j] = capv[s2] * PG0[c2, j]  # H = cap G
                        PH1[c2, j] = capv[s2] * PG1[c2, j]
                        drop[c2, j] = False
                # the fixed members outside the 4-subset (those in it pull in its plane: zero terms)
                nfx = 0
                for c3 in range(nc):
                    if asg[c3] >= 0 and c3 != c:
                        inside = False
                        for i in range(3):
                            if path_c[comb3[f, i]] == c3:
                                inside = True
                        if not inside:
                            FX0[nfx] = _dot6(basis[0], H[c3, asg[c3]])
                            FX1[nfx] = _dot6(basis[1], H[c3, asg[c3]])
                            nfx += 1
                for k in range(nk):
                    L0[k] = _dot6(basis[0], Bl[k])
                    L1[k] = _dot6(basis[1], Bl[k])
                W0 = _dot6(basis[0], w0)
                W1 = _dot6(basis[1], w0)
                for i in range(nfree):
                    c2 = free_m[i]
                    for j in range(dn[dc, c2]):
                        s2 = dl[dc, c2, j]
                        # the candidate normal is left unnormalised (the bound is homogeneous of
                        # degree 0 in it); the thresholds of a unit normal are scaled by its norm
                        q0 = PG0[c2, j]
                        q1 = PG1[c2, j]
                        nrm = np.sqrt(q0 * q0 + q1 * q1)
                        if nrm <= 1e-9:
                            continue
                        tp = 0.0
                        tm = 0.0
                        for i3 in range(nfx):
                            v = q0 * FX1[i3] - q1 * FX0[i3]
                            if v > 0:
                                tp += v
                            else:
                                tm -= v
                        # (the candidate itself pulls in the facet plane: no term)
                        m = 0
                        for i3 in range(nfree):
                            c3 = free_m[i3]
                            if c3 == c2:
                                continue
                            a1 = 0.0
                            a2 = 0.0
                            for j3 in range(dn[dc, c3]):
                                v = q0 * PH1[c3, j3] - q1 * PH0[c3, j3]
                                if dl[dc, c3, j3] == s2:
                                    v = 0.0
                                a1 = max(a1, v)
                                a2 = min(a2, v)
                            A[m] = a1
                            Bv[m] = -a2
                            m += 1
                        hi = -_INF
                        lo = _INF
                        for k in range(nkr):
                            v = q0 * L1[k] - q1 * L0[k]
                            hi = max(hi, v)
                            lo = min(lo, v)
                        if nkr < nk:  # directions in +- pairs
                            hi = max(hi, -lo)
                            lo = -hi
                        b = _pattern_bound_h(tp, tm, A, Bv, m, q0 * W1 - q1 * W0, hi, -lo, nrm, zp)
                        if b < lab[c2, s2]:
                            lab[c2, s2] = b
                        if b <= zp:
                            drop[c2, j] = True
                for i in range(nfree):
                    c2 = free_m[i]
                    k = 0
                    for j in range(dn[dc, c2]):
                        if not drop[c2, j]:
                            dl[dc, c2, k] = dl[dc, c2, j]
                            k += 1
                    dn[dc, c2] = k
                    if k == 0:
                        alive = False
                if not alive:
                    break
        if alive and (dc == pair_depth or (dc == pair_depth + 1 and pair_depth > 0)):
            for c2 in range(nc):  # fewest open sites first
                key[c2] = dn[dc, c2]
            alive = _pair_ac(G, H, capv, Bl, w0, asg, path_c, path_s, dc, dn[dc], dl[dc], free_m, nfree, zp, comb3,
                             key, stat, pPG, pPHx, pPHy, pPHz, pPO, pPL, pPW, pnout, pokT, rows, basis, A, Bv)
        if alive and not _hall(dn[dc], dl[dc], free_m, nfree, ns):
            alive = False
        if alive:
            kept[dc] += 1
            d = dc
            state = 1
        else:
            asg[c] = -1
    return best_z, best_a, nodes, leaves, status, made, kept, stat


@njit(cache=True, error_model="numpy")
def _refresh_normals(asg, G, comb5, nrm_cur, okf, rows, work, c1, c2):
    """Normals of the 5-subsets of stance ``asg`` into ``nrm_cur`` (``okf``: independent columns).

    Only the subsets holding member ``c1`` or ``c2`` are recomputed; all of them when ``c1 < 0``.
    """
    for f in range(comb5.shape[0]):
        if c1 >= 0:
            hit = False
            for i5 in range(5):
                if comb5[f, i5] == c1 or comb5[f, i5] == c2:
                    hit = True
            if not hit:
                continue
        for i5 in range(5):
            c = comb5[f, i5]
            for t in range(6):
                rows[i5, t] = G[c, asg[c], t]
        okf[f] = _normal5(rows, nrm_cur[f], work) > 1e-12


@njit(cache=True, error_model="numpy")
def _facet_order(asg, H, w0, Bl, nrm_cur, okf, fb, forder):
    """``forder``: the 5-subsets by their facet bound for stance ``asg``, least first (``fb`` scratch)."""
    nf = nrm_cur.shape[0]
    nc = asg.shape[0]
    for f in range(nf):
        if okf[f]:
            sp = 0.0
            sm = 0.0
            for c in range(nc):
                v = _dot6(nrm_cur[f], H[c, asg[c]])
                if v > 0:
                    sp += v
                else:
                    sm -= v
            fb[f] = _facet_bound(sp, sm, nrm_cur[f], w0, Bl)
        else:
            fb[f] = _INF
    o = np.argsort(fb)
    for f in range(nf):
        forder[f] = o[f]


@njit(cache=True, error_model="numpy")
def _value_above(asg, G, H, B, Bl, lam, w0, comb5, thr, rows, work, normals, first, nrm_cur, okf, c1, c2,
                 forder):
    """:func:`stance_value`, except that it stops with a value ``<= thr`` once a facet bound shows one.

    ``asg`` differs from the stance whose normals are in ``nrm_cur``/``okf`` (:func:`_refresh_normals`)
    only in members ``c1`` and ``c2`` (-1: none): the other subsets' normals are reused (same columns,
    same normals). The 5-subset ``first`` is tried first, then the others in the order ``forder``
    (:func:`_facet_order`: tightest for the current stance first); returns ``(value, f)`` with ``f``
    the subset that stopped it (the likeliest to stop the next call), or ``first`` when none did.
    """
    nf = comb5.shape[0]
    nc = asg.shape[0]
    k = 0
    for i in range(nf + 1):
        if i == 0:
            f = first
        else:
            f = forder[i - 1]
            if f == first:
                continue
        hit = False
        for i5 in range(5):
            if comb5[f, i5] == c1 or comb5[f, i5] == c2:
                hit = True
        if hit:
            for i5 in range(5):
                c = comb5[f, i5]
                for t in range(6):
                    rows[i5, t] = G[c, asg[c], t]
            good = _normal5(rows, normals[k], work) > 1e-12
        else:
            good = okf[f]
            if good:
                for t in range(6):
                    normals[k, t] = nrm_cur[f, t]
        if good:
            sp = 0.0
            sm = 0.0
            for c in range(nc):
                v = _dot6(normals[k], H[c, asg[c]])
                if v > 0:
                    sp += v
                else:
                    sm -= v
            b = _facet_bound(sp, sm, normals[k], w0, Bl)
            if b <= thr:
                return b, f
            k += 1
    return _leaf_value(asg, normals, k, H, B, lam, w0), first


@njit(cache=True, error_model="numpy", nogil=True)
def local_search(G, H, ok, B, lam, w0, comb5, n_starts, n_kicks, seed, part, n_parts):
    """Good starting stance: first-improvement local search (move a member, swap two) with kicks.

    Each of ``n_starts`` random one-to-one stances that respect ``ok`` is improved until no move
    (a member to another allowed open site) or swap (two members exchange sites) improves it, then
    kicked ``n_kicks`` times (two members moved at random, improved again, kept if better). Start
    ``i`` draws its random numbers from its own seed ``(seed * 1000003 + i) mod 2**32``, so the
    starts are independent: this call runs the starts ``part, part + n_parts, ...`` (``0, 1``: all
    of them), and the best over the parts, the earliest start on ties, is the same as one call's.

    Returns
    -------
    tuple
        ``(value, stance (n_members,), evaluations, start)``: the best value, its stance and the
        first start that reached it; value ``-inf``, stance of -1 and start -1 when no random start
        was found.
    """
    nc, ns = ok.shape
    Bl = np.empty_like(B)
    for k in range(B.shape[0]):
        for t in range(6):
            Bl[k, t] = B[k, t] / lam[k]
    rows = np.empty((5, 6))
    work = np.empty((6, 6))
    normals = np.empty((comb5.shape[0], 6))
    nrm_cur = np.empty((comb5.shape[0], 6))
    okf = np.zeros(comb5.shape[0], dtype=np.bool_)
    fb = np.empty(comb5.shape[0])
    forder = np.arange(comb5.shape[0])
    best_v = -_INF
    best_a = np.full(nc, -1, dtype=np.int64)
    asg = np.full(nc, -1, dtype=np.int64)
    owner = np.full(ns, -1, dtype=np.int64)
    evals = 0
    first = 0
    order = np.arange(nc)
    sites = np.arange(ns)
    best_start = -1
    for start in range(part, n_starts, n_parts):
        np.random.seed((seed * 1000003 + start) % 4294967296)
        for c in range(nc):  # shuffled in place below: from the same order at every start
            order[c] = c
        for c in range(ns):
            sites[c] = c
        # random start
        got = False
        for attempt in range(20):
            owner[:] = -1
            np.random.shuffle(order)
            got = True
            for c in order:
                np.random.shuffle(sites)
                asg[c] = -1
                for s in sites:
                    if ok[c, s] and owner[s] < 0:
                        asg[c] = s
                        owner[s] = c
                        break
                if asg[c] < 0:
                    got = False
                    break
            if got:
                break
        if not got:
            continue
        cur_v = stance_value(asg, G, H, B, lam, w0, comb5)
        evals += 1
        cur_a = asg.copy()
        for kick in range(n_kicks + 1):
            if kick > 0:
                # kick the current best of this start: two members to random allowed sites
                asg[:] = cur_a
                owner[:] = -1
                for c in range(nc):
                    owner[asg[c]] = c
                for r in range(2):
                    c = np.random.randint(nc)
                    np.random.shuffle(sites)
                    for s in sites:
                        if ok[c, s] and owner[s] < 0:
                            owner[asg[c]] = -1
                            asg[c] = s
                            owner[s] = c
                            break
                v = stance_value(asg, G, H, B, lam, w0, comb5)
                evals += 1
            else:
                v = cur_v
            _refresh_normals(asg, G, comb5, nrm_cur, okf, rows, work, -1, -1)
            _facet_order(asg, H, w0, Bl, nrm_cur, okf, fb, forder)
            improved = True
            while improved:
                improved = False
                for c in range(nc):
                    s0 = asg[c]
                    for s in range(ns):
                        if s == s0 or not ok[c, s]:
                            continue
                        o = owner[s]
                        if o >= 0 and not ok[o, s0]:
                            continue
                        asg[c] = s
                        if o >= 0:
                            asg[o] = s0
                        thr = v + 1e-9 * max(1.0, abs(v))
                        w, first = _value_above(asg, G, H, B, Bl, lam, w0, comb5, thr, rows, work, normals,
                                                first, nrm_cur, okf, c, o, forder)
                        evals += 1
                        if w > thr:
                            v = w
                            owner[s] = c
                            owner[s0] = o
                            _refresh_normals(asg, G, comb5, nrm_cur, okf, rows, work, c, o)
                            _facet_order(asg, H, w0, Bl, nrm_cur, okf, fb, forder)
                            improved = True
                            break
                        asg[c] = s0
                        if o >= 0:
                            asg[o] = s
                    if improved:
                        break
            if v > cur_v or kick == 0:
                cur_v = v
                cur_a[:] = asg
        if cur_v > best_v:
            best_v = cur_v
            best_a[:] = cur_a
            best_start = start
    return best_v, best_a, evals, best_start


@njit(cache=True, error_model="numpy")
def exact_polish(G, H, ok, B, lam, w0, z, asg, tol_rel, comb3, comb4, max_nodes):
    """Improve a stance by exact re-assignment of any three members (the others kept where they are).

    For every 3-subset of the members, :func:`branch_and_bound` finds the best sites for those three
    given the other members' sites (a proven optimum of that neighbourhood); the first improvement is
    taken and the sweep starts again, until no 3-subset improves the stance. Only changes the
    starting incumbent of the full search, never its optimum.

    Returns
    -------
    tuple
        ``(value, stance (n_members,), searches)``.
    """
    nc, ns = ok.shape
    a = asg.copy()
    ok2 = np.zeros((nc, ns), dtype=np.bool_)
    freed = np.zeros(nc, dtype=np.bool_)
    searches = 0
    improved = True
    while improved:
        improved = False
        for f in range(comb3.shape[0]):
            freed[:] = False
            for i in range(3):
                freed[comb3[f, i]] = True
            ok2[:, :] = False
            for c in range(nc):
                if freed[c]:
                    for s in range(ns):
                        ok2[c, s] = ok[c, s]
                else:
                    ok2[c, a[c]] = True
            for c in range(nc):
                if freed[c]:
                    for c2 in range(nc):
                        if not freed[c2]:
                            ok2[c, a[c2]] = False
            z2, a2, nodes, leaves, status, made, kept, stat = branch_and_bound(
                G, H, ok2, B, lam, w0, z, a, tol_rel, comb3, comb4, max_nodes, 4, 1.0, 0, 1, 0,
                np.zeros(0, dtype=np.int64))
            searches += 1
            if z2 > z + tol_rel * max(1.0, abs(z)):
                z = z2
                for c in range(nc):
                    a[c] = a2[c]
                improved = True
                break
    return z, a, searches
