"""Issue 9, item 4: plan and run the hallway and generated worlds; print the tables.

1. The built-in hallway's world planned from its start to its end (7, 2, 0) beside its
   hand-made 14 waypoints: end-effector moves, simulated time, least factor of safety, least
   grip margin, and the probability that no grip fails (each grip holding the largest load it
   carried under reachbot_manipulation's generated-site strengths, normal N(40, 3) N and
   transverse N(20, 5) N, since the hallway itself has no strength model).
2. ``--hallways`` generated hallways and ``--caves`` generated caves (15 m, seeded, with
   strength models; :mod:`reachbot.planning.worlds`): planned and then traversed by the
   simulator, with the reason for each failure.

Usage: ``python benchmarks/plan_worlds.py [--hallways 10] [--caves 10] [--objective moves]``
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import reachbot
from reachbot.analysis.grips import grip_holds
from reachbot.planning.worlds import goal_of, plan_and_run, world_toml

STRENGTH = [40.0, 3.0, 20.0, 5.0]


def hallway_rows():
    hand = reachbot.simulate()
    plan = reachbot.plan()
    planned = plan.simulate()
    rows = []
    for name, run, moves in (("hand-made (14 waypoints)", hand, 8),
                             (f"planned ({len(plan.scenario.waypoint)} waypoints)", planned,
                              len(plan.route.moves))):
        st = [STRENGTH] * len(run.scenario.world.anchors)
        s = run.metrics["safety"]
        rows.append((name, moves, run.ok, run.metrics["sim_time"], s["least_fos"],
                     s["least_grip_margin"], grip_holds(run, st)["probability_no_failure"]))
    return rows, plan.seconds


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hallways", type=int, default=10)
    ap.add_argument("--caves", type=int, default=10)
    ap.add_argument("--objective", default="moves")
    args = ap.parse_args()
    rows, seconds = hallway_rows()
    print(f"hallway world, start to (7, 2, 0); planning took {seconds:.3f} s")
    print(f"{'':28s} {'moves':>5s} {'ok':>3s} {'sim time s':>10s} {'least FoS':>9s} "
          f"{'grip margin N':>13s} {'P(no grip fails)':>16s}")
    for name, moves, ok, t, fos, margin, p in rows:
        print(f"{name:28s} {moves:5d} {'yes' if ok else 'no':>3s} {t:10.1f} {fos:9.3f} "
              f"{margin:13.1f} {p:16.6f}")
    print()
    worlds = [("hallway", s) for s in range(args.hallways)] + \
             [("cave", s) for s in range(args.caves)]
    done = 0
    planned = 0
    with tempfile.TemporaryDirectory() as tmp:
        print(f"{'world':12s} {'planned':>7s} {'moves':>5s} {'plan s':>7s} {'search':>7s} "
              f"{'run':>4s} {'sim time s':>10s}  reason")
        for kind, seed in worlds:
            text = world_toml(kind, seed)
            path = Path(tmp) / f"{kind}-{seed}.toml"
            path.write_text(text)
            started = time.perf_counter()
            row = plan_and_run(path, goal_of(text), args.objective)
            planned += row["planned"]
            done += row["traversed"]
            search = "-" if row["optimal"] is None else ("optimal" if row["optimal"] else "greedy")
            print(f"{kind}-{seed:<4d} {'yes' if row['planned'] else 'no':>7s} "
                  f"{row['moves'] if row['moves'] is not None else '-':>5} "
                  f"{row['plan_seconds'] if row['plan_seconds'] is not None else 0.0:7.2f} "
                  f"{search:>7s} {'ok' if row['traversed'] else '-':>4s} "
                  f"{row['sim_time'] if row['sim_time'] is not None else 0.0:10.1f}  "
                  f"{row['reason'] or ''}  [{time.perf_counter() - started:.1f} s]", flush=True)
    n = len(worlds)
    print(f"\nplanned {planned}/{n} ({100 * planned / n:.0f} %), traversed {done}/{n} "
          f"({100 * done / n:.0f} %)")


if __name__ == "__main__":
    main()
