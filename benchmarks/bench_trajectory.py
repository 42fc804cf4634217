"""Speed of the trajectory optimiser (``reachbot optimise``) against the simulator.

For each scenario (default the hallway, ``module`` and ``lava-tube``), measured in this run and
in the process's CPU time (``time.process_time``; the machine may be shared), best of
``--repeat``:

- ``optimise``: timing every piece of the traversal (:func:`reachbot.trajectory.optimise.
  optimise`, least time), with its per-piece median and largest;
- ``check``: the independent check at ten times the grid (:func:`reachbot.trajectory.check.
  check_plan`);
- ``simulate``: the paper's traversal of the same scenario in the compiled loop (the cache
  loaded first), the peer: ``optimise / simulate`` says how many of the simulator's own
  traversals one optimisation costs.

Usage: ``python benchmarks/bench_trajectory.py [--repeat N] [SCENARIO ...]``
"""

from __future__ import annotations

import argparse
import statistics
import time


def _cpu(fn, repeat):
    best, out = float("inf"), None
    for _ in range(repeat):
        c0 = time.process_time()
        out = fn()
        best = min(best, time.process_time() - c0)
    return best, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scenarios", nargs="*", default=["hallway", "module", "lava-tube"])
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args()

    from reachbot.api import simulate
    from reachbot.trajectory.check import check_plan
    from reachbot.trajectory.loads import loads_of
    from reachbot.trajectory.optimise import optimise, pieces_of, time_piece

    print(f"{'scenario':12s} {'pieces':>6s} {'optimise s':>10s} {'piece med/max s':>16s} "
          f"{'check s':>8s} {'simulate s':>10s} {'optimise/simulate':>18s} {'plan s':>7s}")
    for name in args.scenarios:
        source = None if name == "hallway" else name
        simulate(source, stance=False, rows=True)              # the loop's cache loaded
        t_sim, _ = _cpu(lambda: simulate(source, stance=False, rows=True), args.repeat)
        t_opt, plan = _cpu(lambda: optimise(source), args.repeat)
        loads = loads_of(plan.scenario, plan.fos)
        per = []
        for p in pieces_of(plan.scenario):
            c0 = time.process_time()
            time_piece(loads, p)
            per.append(time.process_time() - c0)
        t_chk, _ = _cpu(lambda: check_plan(plan, 10), 1)
        print(f"{name:12s} {len(plan.pieces):6d} {t_opt:10.2f} "
              f"{statistics.median(per):7.3f}/{max(per):7.3f} {t_chk:8.2f} {t_sim:10.2f} "
              f"{t_opt / t_sim:18.1f} {plan.duration:7.1f}")


if __name__ == "__main__":
    main()
