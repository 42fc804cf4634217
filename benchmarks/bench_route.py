"""Planner speed (issue 9): the hallway plan and 50-anchor, 30 m generated caves; and
(issue 19) generated 15 m hallways for the six-boom robot of ``tests/data/six_booms.toml``.

Prints, per problem, the planning wall time with the compiled stance model (numba kernels of
:mod:`reachbot.planning._geometry`, compiled and cached before timing), and for the hallway also
with the NumPy reference model (the same planner and search with every check run by the
``*_reference`` methods) and the ratio between the two, measured in this run. Targets of the
issue: the hallway under 1 s, a 50-anchor 30 m cave under 5 s.

Usage: ``python benchmarks/bench_route.py [--caves 5] [--six 2] [--search auto]``
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from reachbot.planning.planner import NoRoute, plan_route
from reachbot.planning.result import load_plan_input
from reachbot.planning.stance_model import PlanarStanceModel
from reachbot.planning.worlds import goal_of, world_toml


class ReferenceModel(PlanarStanceModel):
    """The stance model with its NumPy references in place of the compiled checks."""

    def move_candidates(self, stance, boom, anchor):
        booms = list(range(self.n_booms))
        new = stance[:boom] + (anchor,) + stance[boom + 1:]
        cand = self.candidate_poses(booms + [boom], list(stance) + [anchor])
        codes = self.check_poses(booms, stance, cand)
        ok = codes == 0
        if ok.any():
            codes[ok] = self.check_poses(booms, new, cand[ok])
        return cand, codes, None

    def check_poses(self, booms, anchor_ids, poses):
        return self.check_poses_reference(booms, anchor_ids, poses)

    def candidate_poses(self, booms, anchor_ids):
        return self.candidate_poses_reference(booms, anchor_ids)

    def body_path_reason(self, anchor_ids, start, end):
        return self.body_path_reason_reference(anchor_ids, start, end)

    def tip_path_reason(self, stance, boom, new_anchor, pose):
        return self.tip_path_reason_reference(stance, boom, new_anchor, pose)

    def move_quality(self, boom, stance, new, poses):
        import numpy as np

        holding = [i for i in range(self.n_booms) if i != boom]
        q = self.hold_quality(holding, [stance[i] for i in holding], poses)
        if self.check_commands:
            q = np.minimum(q, np.minimum(self.pinv_capability(stance, poses),
                                         self.pinv_capability(new, poses)))
        return q


def timed(base, goal, search, model=None, repeat=3):
    best = float("inf")
    route = None
    for _ in range(repeat):
        started = time.perf_counter()
        route = plan_route(base, goal, search_mode=search,
                           model=None if model is None else model(base))
        best = min(best, time.perf_counter() - started)
    return best, route


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--caves", type=int, default=5)
    ap.add_argument("--six", type=int, default=2, help="six-boom 15 m hallways (seeds 0, 1, ...)")
    ap.add_argument("--search", default="auto")
    args = ap.parse_args()
    hallway = load_plan_input(None)
    goal = (7.0, 2.0, 0.0)
    plan_route(hallway, goal)                        # compile (or load) the kernels first
    t_fast, route = timed(hallway, goal, args.search)
    t_ref, ref = timed(hallway, goal, args.search, ReferenceModel, repeat=1)
    assert ref.cost == route.cost, "the reference model planned another route"
    print(f"hallway plan: {t_fast:.3f} s ({len(route.moves)} moves, "
          f"{'optimal' if route.extra.get('optimal') else 'not proven optimal'}); NumPy "
          f"reference model {t_ref:.3f} s; compiled / reference speed-up {t_ref / t_fast:.1f}x "
          f"(target: under 1 s)")
    times = []
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(__file__).parents[1] / "tests" / "data" / "six_booms.toml"
        shoulders = load_plan_input(data).robot.shoulders()
        for seed in range(args.six):
            text = world_toml("hallway", seed, 15.0, None, shoulders)
            path = Path(tmp) / f"six-{seed}.toml"
            path.write_text(text)
            t, r = timed(load_plan_input(path), goal_of(text, 15.0), args.search, repeat=1)
            print(f"six-boom hallway 15 m, seed {seed}: {t:.3f} s ({len(r.moves)} moves, "
                  f"{r.expanded} stances, "
                  f"{'optimal' if r.extra.get('optimal') else 'not proven optimal'})", flush=True)
        for seed in range(args.caves):
            text = world_toml("cave", seed, 30.0, 50)
            path = Path(tmp) / f"cave-{seed}.toml"
            path.write_text(text)
            base = load_plan_input(path)
            try:
                t, r = timed(base, goal_of(text, 30.0), args.search, repeat=1)
                times.append(t)
                note = (f"{len(r.moves)} moves, "
                        f"{'optimal' if r.extra.get('optimal') else 'not proven optimal'}")
            except NoRoute as exc:
                t = float("nan")
                note = exc.message[:80]
            print(f"cave 30 m, 50 anchors, seed {seed}: {t:.3f} s ({note})", flush=True)
    if times:
        print(f"caves: median {statistics.median(times):.3f} s, worst {max(times):.3f} s "
              f"(target: under 5 s)")


if __name__ == "__main__":
    main()
