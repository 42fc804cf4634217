"""Per-call cost of the 3D force distributions against Clarabel on the same problems.

Measured in this run:

- ``pinv`` (:func:`reachbot.control.spatial.distributed_forces`, unit weights), ``pretension``
  and ``qp`` (:func:`reachbot.control.distribution3d.distribute3`), each called in a compiled
  loop over random spatial stances (a 0.30 x 0.20 x 0.20 m box in a random pose, ``--booms``
  booms on its corners, anchors 1 to 4.5 m away, random surface normals and wrenches) with the
  paper's actuator limits (2.5 N m on both revolute joints, 5 N prismatic), a 2 N tension
  target/floor and the default boom section and gripper; best of ``--repeat`` passes;
- the same QPs (``qp``, and ``pretension``'s lateral stage; with six booms or more
  ``pretension`` may stop at its pure-tension stage, which this comparison does not cover)
  solved by Clarabel from Python, set-up included and ``solve()`` alone, with the agreement
  (status, largest difference of the optimal contact forces) and the ratio of the per-call
  times.

The problems are built by the reference of ``tests/control/test_distribution3d.py`` (in the
contact forces, from the oracle's Jacobians).

Usage: ``python benchmarks/bench_distribution3d.py [--stances N] [--repeat N] [--booms 4..8]
[--reference N]``
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np
from numba import njit

from reachbot.control import distribution as D
from reachbot.control import distribution3d as D3
from reachbot.control.spatial import distributed_forces

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "control"))
import test_distribution3d as T  # noqa: E402


def stances(n, booms, seed=0):
    rng = np.random.default_rng(seed)
    out = {"p": np.empty((n, 3)), "contacts": np.empty((n, booms, 3)),
           "bs": np.empty((n, booms, 7, 3)), "jac": np.empty((n, booms, 3, 3)),
           "normals": np.empty((n, booms, 3)), "w": np.empty((n, 6))}
    for j in range(n):
        (out["p"][j], out["contacts"][j], out["bs"][j], out["jac"][j],
         out["normals"][j]) = T.random_stance(rng, booms)
        out["w"][j] = rng.normal(size=6) * rng.uniform(0, 4)
    return out


@njit(cache=True)
def run_loop(method, p, contacts, bs, normals, mask, limits, settings, w, work, C, M, lam,
             out_status):
    n = contacts.shape[1]
    x = np.zeros((n, 3))
    acc = 0.0
    for j in range(p.shape[0]):
        if method == 0:
            distributed_forces(p[j], contacts[j], mask, C, w[j], M, lam, x)
            st = 0
        else:
            st = D3.distribute3(method, p[j], contacts[j], mask, bs[j], normals[j], limits,
                                settings, w[j], x, work)
        out_status[j] = st
        acc += x[0, 0]
    return acc


def clarabel_time(pr):
    """(status, x, seconds with set-up, seconds of solve() alone) of a reference problem."""
    import clarabel
    from scipy import sparse

    t0 = time.perf_counter()
    g, h = pr.arrays()
    a = sparse.csc_matrix(np.vstack([pr.A, g]))
    cones = [clarabel.ZeroConeT(6), clarabel.NonnegativeConeT(len(h))]
    s = clarabel.DefaultSettings()
    s.verbose = False
    s.tol_gap_abs = s.tol_gap_rel = s.tol_feas = 1e-10
    solver = clarabel.DefaultSolver(sparse.csc_matrix(np.triu(pr.P)), pr.q, a,
                                    np.concatenate([pr.w, h]), cones, s)
    t1 = time.perf_counter()
    res = solver.solve()
    t2 = time.perf_counter()
    return str(res.status), np.array(res.x), t2 - t0, t2 - t1


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stances", type=int, default=2000)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--booms", type=int, default=5, choices=range(4, 9))
    parser.add_argument("--reference", type=int, default=300,
                        help="stances also solved by Clarabel")
    args = parser.parse_args()

    n = args.booms
    data = stances(args.stances, n)
    mask = np.ones(n, dtype=np.bool_)
    limits = np.tile([2.5, 2.5, 5.0], (n, 1))
    st = D.distribution_settings(2.0)
    work = D3.scratch3d(n)
    C = np.zeros((n, 3, 3))
    C[:] = np.eye(3)
    M, lam = np.zeros((6, 6)), np.zeros(6)
    status = np.zeros(args.stances, dtype=np.int64)
    print(f"{args.stances} random stances, {n} anchored booms, best of {args.repeat}")
    per_call = {}
    statuses = {}
    for method, name in ((0, "pinv"), (D3.PRETENSION, "pretension"), (D3.QP, "qp")):
        sl = slice(0, 2)
        run_loop(method, data["p"][sl], data["contacts"][sl], data["bs"][sl],
                 data["normals"][sl], mask, limits, st, data["w"][sl], work, C, M, lam, status)
        best = math.inf
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            run_loop(method, data["p"], data["contacts"], data["bs"], data["normals"], mask,
                     limits, st, data["w"], work, C, M, lam, status)
            best = min(best, time.perf_counter() - t0)
        per_call[name] = best / args.stances
        statuses[name] = status.copy()
        counts = {D.STATUS_NAMES[k]: int((status == k).sum()) for k in range(3)}
        print(f"  {name:10s} {1e6 * per_call[name]:8.2f} us per call   {counts}")

    k = min(args.reference, args.stances)
    x = np.zeros((n, 3))
    for name, method in (("pretension", D3.PRETENSION), ("qp", D3.QP)):
        agree = 0
        worst = 0.0
        t_all = t_solve = 0.0
        for j in range(k):
            args_j = (data["p"][j], data["contacts"][j], data["jac"][j])
            if name == "qp":
                pr = T.qp_reference(*args_j, data["normals"][j], mask, limits, st, data["w"][j])
            else:
                pr = T.pretension_lateral_problem(*args_j, mask, limits, st, data["w"][j])
            ref_status, ref_x, ta, ts = clarabel_time(pr)
            t_all += ta
            t_solve += ts
            s = D3.distribute3(method, data["p"][j], data["contacts"][j], mask, data["bs"][j],
                               data["normals"][j], limits, st, data["w"][j], x, work)
            agree += (s == D.OPTIMAL) == (ref_status == "Solved")
            if s == D.OPTIMAL and ref_status == "Solved":
                worst = max(worst, float(np.abs(x[mask].ravel() - ref_x).max()))
        ours = per_call[name]
        print(f"  clarabel {name:10s} {1e6 * t_all / k:8.1f} us per call with set-up "
              f"({1e6 * t_solve / k:.1f} us solve() alone): {t_all / k / ours:.0f}x "
              f"({t_solve / k / ours:.0f}x) the compiled {name}; status agrees on {agree}/{k}, "
              f"largest force difference {worst:.2e} N")


if __name__ == "__main__":
    main()
