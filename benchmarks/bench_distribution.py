"""Per-call cost of the force distributions and of the factor-of-safety map.

Measured in this run:

- ``pinv``, ``pretension`` and ``qp`` (:mod:`reachbot.control.distribution`), each called in a
  compiled loop over random stances (random poses, anchors 1 to 4.5 m from the shoulders,
  random wrenches and wall normals; all four booms anchored, or three with ``--booms 3``) with
  the paper's actuator limits (5 N, 2.5 N m), a 2 N tension target/floor and the default boom
  section and gripper; best of ``--repeat`` passes;
- the same QPs solved by Clarabel from Python (problem set-up included), with the agreement
  between the two (status and largest difference of the optimal contact forces);
- ``fos_map`` on the hallway start, 201 x 201 grid, two panels (compilation excluded).

Usage: ``python benchmarks/bench_distribution.py [--stances N] [--repeat N] [--booms 3|4]
[--reference N]``
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
from numba import njit

from reachbot.analysis.fos import fos_map
from reachbot.control import distribution as D
from reachbot.model.grasp import min_norm_distribution
from reachbot.model.kinematics import body_corners, boom_axis

CORNERS = body_corners(0.30, 0.20)


def rot(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s], [s, c]])


def stances(n, booms, seed=0):
    rng = np.random.default_rng(seed)
    r = np.empty((n, 4, 2))
    u = np.empty((n, 4, 2))
    b = np.empty((n, 4))
    normals = np.empty((n, 4, 2))
    w = np.empty((n, 3))
    masks = np.ones((n, 4), dtype=np.bool_)
    for j in range(n):
        pose = np.array([rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-math.pi, math.pi)])
        for i in range(4):
            shoulder = pose[:2] + rot(pose[2]) @ CORNERS[i]
            a, d = rng.uniform(-math.pi, math.pi), rng.uniform(1.0, 4.5)
            g = shoulder + d * np.array([math.cos(a), math.sin(a)])
            b[j, i], u[j, i, 0], u[j, i, 1] = boom_axis(*pose, *CORNERS[i], *g)
            r[j, i] = g - pose[:2]
            normals[j, i] = rot(rng.uniform(-1.2, 1.2)) @ (-u[j, i])
        if booms == 3:
            masks[j, rng.integers(4)] = False
        w[j] = rng.normal(size=3) * rng.uniform(0, 6)
    return r, u, b, normals, masks, w


@njit(cache=True)
def run_loop(method, r, u, b, normals, masks, w, settings, reps, out_status):
    out = np.zeros((4, 2))
    acc = 0.0
    for _ in range(reps):
        for j in range(r.shape[0]):
            if method == 0:
                min_norm_distribution(r[j], masks[j], w[j, 0], w[j, 1], w[j, 2], out)
                st = 0
            elif method == 1:
                st = D.pretension_distribution(r[j], u[j], masks[j], w[j, 0], w[j, 1], w[j, 2],
                                               settings[D.S_PRETENSION], out)
            else:
                st, _ = D.qp_distribution(r[j], u[j], b[j], normals[j], masks[j], w[j, 0],
                                          w[j, 1], w[j, 2], settings, out)
            out_status[j] = st
            acc += out[0, 0]
    return acc


def clarabel_solve(r, u, b, normals, mask, w, st):
    import clarabel
    from scipy import sparse

    idx = np.flatnonzero(mask)
    m = len(idx)
    p = np.zeros((2 * m, 2 * m))
    q = np.zeros(2 * m)
    a_eq = np.zeros((3, 2 * m))
    g, h = [], []
    for k, i in enumerate(idx):
        uu, up = u[i], np.array([-u[i, 1], u[i, 0]])
        sl = slice(2 * k, 2 * k + 2)
        p[sl, sl] = np.outer(uu, uu) + st[D.S_KAPPA] * np.outer(up, up)
        q[sl] = -st[D.S_PRETENSION] * uu
        a_eq[0, 2 * k], a_eq[1, 2 * k + 1] = 1.0, 1.0
        a_eq[2, sl] = -r[i, 1], r[i, 0]
        p_cr = st[D.S_KNOCKDOWN] * math.pi ** 2 * st[D.S_EI] / (st[D.S_K] * b[i]) ** 2
        n = normals[i]
        t = np.array([-n[1], n[0]])
        mu, fa = st[D.S_MU], st[D.S_ADHESION]
        m_y, sa, fos = st[D.S_M_YIELD], st[D.S_S_OVER_A], st[D.S_FOS]
        for vec, rhs in ((uu, min(st[D.S_T_MAX], st[D.S_FORCE_LIMIT])),
                         (-uu, min(p_cr / fos, st[D.S_FORCE_LIMIT])),
                         (b[i] * up, st[D.S_TORQUE_LIMIT]), (-b[i] * up, st[D.S_TORQUE_LIMIT]),
                         # bending: tension side and the beam-column tangent in compression
                         (b[i] * up + sa * uu, m_y / fos), (-b[i] * up + sa * uu, m_y / fos),
                         (b[i] * up - (sa + m_y / p_cr) * uu, m_y / fos),
                         (-b[i] * up - (sa + m_y / p_cr) * uu, m_y / fos),
                         (t - mu * n, mu * fa), (-t - mu * n, mu * fa)):
            row = np.zeros(2 * m)
            row[sl] = vec
            g.append(row)
            h.append(rhs)
    s = clarabel.DefaultSettings()
    s.verbose = False
    s.tol_gap_abs = s.tol_gap_rel = s.tol_feas = 1e-10
    solver = clarabel.DefaultSolver(sparse.csc_matrix(np.triu(p)), q,
                                    sparse.csc_matrix(np.vstack([a_eq, np.array(g)])),
                                    np.concatenate([w, h]),
                                    [clarabel.ZeroConeT(3), clarabel.NonnegativeConeT(len(h))], s)
    res = solver.solve()
    return str(res.status), np.array(res.x)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stances", type=int, default=5000)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--booms", type=int, default=4, choices=(3, 4))
    parser.add_argument("--reference", type=int, default=1000,
                        help="stances also solved by Clarabel")
    args = parser.parse_args()

    r, u, b, normals, masks, w = stances(args.stances, args.booms)
    st = D.distribution_settings(2.0, force_limit=5.0, torque_limit=2.5)
    status = np.zeros(args.stances, dtype=np.int64)
    print(f"{args.stances} random stances, {args.booms} anchored booms, best of {args.repeat}")
    results = {}
    for method, name in ((0, "pinv"), (1, "pretension"), (2, "qp")):
        run_loop(method, r[:2], u[:2], b[:2], normals[:2], masks[:2], w[:2], st, 1, status)
        best = math.inf
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            run_loop(method, r, u, b, normals, masks, w, st, 1, status)
            best = min(best, time.perf_counter() - t0)
        results[name] = status.copy()
        counts = {D.STATUS_NAMES[k]: int((status == k).sum()) for k in range(3)}
        print(f"  {name:10s} {1e6 * best / args.stances:7.3f} us per call   {counts}")

    n = min(args.reference, args.stances)
    out = np.zeros((4, 2))
    agree = 0
    worst = 0.0
    t_ref = 0.0
    for j in range(n):
        t0 = time.perf_counter()
        ref_status, ref_x = clarabel_solve(r[j], u[j], b[j], normals[j], masks[j], w[j], st)
        t_ref += time.perf_counter() - t0
        s, _ = D.qp_distribution(r[j], u[j], b[j], normals[j], masks[j], *w[j], st, out)
        agree += (s == D.OPTIMAL) == (ref_status == "Solved")
        if s == D.OPTIMAL and ref_status == "Solved":
            worst = max(worst, float(np.abs(out[masks[j]].ravel() - ref_x).max()))
    print(f"  clarabel   {1e6 * t_ref / n:7.1f} us per call (Python, set-up included), "
          f"status agrees on {agree}/{n}, largest force difference {worst:.2e} N")

    fos_map(grid=201)      # compile / load the cache
    best = math.inf
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        res = fos_map(grid=201)
        best = min(best, time.perf_counter() - t0)
    frac = ", ".join(f"{res.label(k, tex=False)} {100 * f:.1f}%"
                     for k, f in enumerate(res.failure_fraction))
    print(f"fos_map hallway 201 x 201, 2 panels: {1e3 * best:.0f} ms per call "
          f"(maps {1e3 * res.elapsed:.0f} ms); FoS < 1 on: {frac}")


if __name__ == "__main__":
    main()
