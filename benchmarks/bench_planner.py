"""Time of the published single-stance program (reachbot_manipulation) solved to proven optimality.

For 8, 10, 15, 20, 25 and 30 grasp sites (seeded cylinder sampling, seed = number of sites) the
stance program of :mod:`reachbot.stance_program.program` is solved by its branch and bound
(:func:`~reachbot.stance_program.program.solve_stance_bb`: a complete search, so the optimum is
proven up to its 1e-9 relative tolerance) and the wall and CPU time of the solve are printed beside
the published MOSEK time (other hardware). The time includes the starting local search, the
restricted search and the LP re-evaluation of the returned stance; the one-off numba compilation
(or loading of its cache) is done before the clock starts and printed on its own line. The search
runs in two parts on up to two threads (``--threads``); the same solve on one thread is timed
beside it (same result, bit for bit) and the ratio printed. Each time is the least of
``--repeat`` solves (this machine's speed varies by a third from minute to minute).

Each optimum is checked against an independent solve:

- up to ``--exhaustive-max`` sites (default 10): enumeration of every one-to-one assignment that
  respects the cone rule, one scipy linprog per direction per assignment (a proof);
- up to ``--milp-max`` sites (default 20): the published big-M MILP solved by HiGHS through
  scipy.optimize.milp (a proof by another solver; 20 s for 15 sites, 30 s for 20, 214 s for 25 and
  289 s for 30 on this machine, hence the default);
- above: the returned stance is re-evaluated with independent LPs (must equal the optimum) and the
  optimum must lie between the best of ``--samples`` random allowed assignments (a lower bound)
  and the MILP's LP relaxation (an upper bound). This sandwich is not a proof.

Usage: ``python benchmarks/bench_planner.py [--sizes 8 10 ...] [--exhaustive-max N] [--milp-max N]
[--samples N] [--repeat N] [--threads N]``
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from reachbot.stance_program import program as sp

PUBLISHED = {8: 0.64, 10: 2.19, 15: 5.15, 20: 9.65, 25: 11.0, 30: 30.8}
TOL = 1e-6


def random_lower_bound(sites, n_samples, rng):
    """Best objective over random cone-respecting one-to-one assignments (a lower bound)."""
    corners = sp.cube_corners()
    ok = sp.allowed_pairs(corners, sites, np.pi / 2)
    best = -np.inf
    for _ in range(n_samples):
        free = np.ones(len(sites), dtype=bool)
        perm = []
        for c in rng.permutation(len(corners)):
            cand = np.flatnonzero(ok[c] & free)
            if cand.size == 0:
                break
            s = rng.choice(cand)
            free[s] = False
            perm.append((c, s))
        if len(perm) < len(corners):
            continue
        a = np.empty(len(corners), dtype=int)
        for c, s in perm:
            a[c] = s
        best = max(best, sp.evaluate_assignment(a, sites, corners, stop_below=best))
    return best


def timed(sites, repeat, **kw):
    """Least wall time of ``repeat`` solves and that solve's CPU time, with the (identical) result."""
    best = None
    for _ in range(max(1, repeat)):
        t0, c0 = time.perf_counter(), time.process_time()
        res = sp.solve_stance_bb(sites, **kw)
        dt = (time.perf_counter() - t0, time.process_time() - c0)
        best = dt if best is None or dt[0] < best[0] else best
    return best, res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=sorted(PUBLISHED))
    ap.add_argument("--exhaustive-max", type=int, default=10)
    ap.add_argument("--milp-max", type=int, default=20)
    ap.add_argument("--samples", type=int, default=200)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--threads", type=int, default=None, help="threads for the two parts (default: up to 2)")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    sp.solve_stance_bb(sp.sample_sites(8, seed=0))  # compile, or load the compiled cache
    print(f"stance program: numba compilation or cache load {time.perf_counter() - t0:.2f} s (once per process)")
    failed = False
    for n in args.sizes:
        sites = sp.sample_sites(n, seed=n)
        (dt, dc), res = timed(sites, args.repeat, threads=args.threads)
        (d1, _), res1 = timed(sites, args.repeat, threads=1)
        same = (res1.status == res.status and res1.nodes == res.nodes and res1.objective == res.objective
                and np.array_equal(res1.assignment, res.assignment))
        pub = f"published {PUBLISHED[n]} s" if n in PUBLISHED else "no published time"
        head = (f"stance program, {n} sites: {dt:.3f} s ({pub}; {dc:.3f} s CPU, {res.nodes} nodes; "
                f"one thread {d1:.3f} s, {d1 / dt:.2f}x, {'same stance' if same else 'DIFFERENT STANCE'})")
        failed |= not same
        if res.status != "optimal":
            print(f"{head}, {res.status}")
            continue
        again = sp.evaluate_assignment(res.assignment, sites)
        ok_eval = abs(again - res.objective) <= TOL * max(1.0, abs(res.objective))
        if n <= args.exhaustive_max:
            ex, _ = sp.exhaustive_optimum(sites)
            good = ok_eval and abs(ex - res.objective) <= TOL * max(1.0, abs(ex))
            how = ("optimum checked (exhaustive enumeration)" if good
                   else f"CHECK FAILED (exhaustive {ex:.6f})")
        elif n <= args.milp_max:
            t1 = time.perf_counter()
            ref = sp.solve_stance_program(sites)
            tm = time.perf_counter() - t1
            good = ok_eval and abs(ref.objective - res.objective) <= TOL * max(1.0, abs(ref.objective))
            how = (f"optimum checked (HiGHS MILP {ref.objective:.6f} N in {tm:.1f} s)" if good
                   else f"CHECK FAILED (HiGHS MILP {ref.objective:.6f})")
        else:
            lb = random_lower_bound(sites, args.samples, rng)
            ub = sp.solve_stance_program(sites, relax=True).objective
            good = ok_eval and lb <= res.objective + TOL and res.objective <= ub + TOL
            how = (f"bounds consistent, not a proof ({lb:.3f} <= {res.objective:.3f} <= {ub:.3f} N from "
                   f"{args.samples} random assignments / LP relaxation; assignment re-evaluated)")
            if not good:
                how = "CHECK FAILED " + how
        failed |= not good
        print(f"{head}, {how}", flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
