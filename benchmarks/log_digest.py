"""SHA-256 digests of the kernel logs of a fixed set of scenarios, on any machine.

The bit-identity guard of ``tests/simulation/test_log_digest.py`` runs only with the compiler and
CPU it was recorded on. This script is the portable half: run it on two checkouts on the same
machine (say HEAD and a branch) and compare the lines; equal lines mean the same bits.

    python benchmarks/log_digest.py                 # all scenarios
    python benchmarks/log_digest.py hallway module  # a subset
    python benchmarks/log_digest.py --json digests.json

Scenarios: the default planar ``hallway``; ``six-booms`` (a planar robot of six booms,
``tests/data/six_booms.toml``); ``short-failure`` (``tests/data/short.toml`` with a forced grasp
failure, grips released on their cone and re-grasp, so the grip-loss paths are hashed too); the 3D ``module`` and
``lava-tube``. Each line gives the log shape and the digests of

- ``log``: the raw float64 log (every row and column, little-endian, C order);
- ``efforts``: the log's columns of efforts and of the loads they give (:data:`EFFORT_COLUMNS`:
  the columns the 3D one-step shift of issue 19 moves), so a change confined to them is told
  apart from any other;
- ``state``: every other column;
- ``reached``/``clips``: the step each target was reached and the clip counts;
- ``end``: status, steps and last target.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

SCENARIOS = {
    "hallway": (None, {}),
    "six-booms": (ROOT / "tests" / "data" / "six_booms.toml", {}),
    "short-failure": (ROOT / "tests" / "data" / "short.toml",
                      {"sim.grip_release": True,
                       "failure": {"boom": 0, "waypoint": 1, "delay": 2.0}}),
    "module": ("module", {}),
    "lava-tube": ("lava-tube", {}),
}


#: Log columns made of the efforts (applied, commanded) and the loads they give.
EFFORT_COLUMNS = ("force", "torque", "tension", "lateral", "grip_margin", "fos", "dist_status")


def sha(array, dtype) -> str:
    return hashlib.sha256(np.ascontiguousarray(array, dtype=dtype).tobytes()).hexdigest()[:16]


def digest(name: str) -> dict:
    import reachbot

    source, overrides = SCENARIOS[name]
    t0 = time.perf_counter()
    res = reachbot.simulate(source, **overrides)
    wall = time.perf_counter() - t0
    run = res.run
    names = list(res.data)
    effort = [j for j, c in enumerate(names) if c.startswith(EFFORT_COLUMNS)]
    other = [j for j in range(len(names)) if j not in effort]
    return {"scenario": name, "shape": list(run.log.shape),
            "log": sha(run.log, "<f8"),
            "efforts": sha(run.log[:, effort], "<f8"),
            "state": sha(run.log[:, other], "<f8"),
            "reached": sha(run.reached_step, "<i8"), "clips": sha(run.clip_count, "<i8"),
            "end": f"{res.metrics['status']}/{run.steps}/{run.target}",
            "wall_s": round(wall, 1)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", help=f"scenarios (default all: {', '.join(SCENARIOS)})")
    ap.add_argument("--json", type=Path, help="also write the digests to this JSON file")
    args = ap.parse_args(argv)
    names = args.names or list(SCENARIOS)
    unknown = [n for n in names if n not in SCENARIOS]
    if unknown:
        print(f"unknown scenario {unknown[0]!r}: one of {', '.join(SCENARIOS)}", file=sys.stderr)
        return 2
    rows = []
    for name in names:
        d = digest(name)
        rows.append(d)
        print(f"{d['scenario']:16s} {d['shape'][0]:>7d}x{d['shape'][1]:<3d} log {d['log']} "
              f"efforts {d['efforts']} state {d['state']} reached {d['reached']} "
              f"clips {d['clips']} end {d['end']}  ({d['wall_s']} s)", flush=True)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
