"""Speed of the compiled closed loop against the readable NumPy reference of the same step.

Both are measured in this run on the default hallway traversal:

- compiled loop: the whole traversal (state machine, controllers, clipping, RK4 at 1 kHz, logging
  every ``sim.log_interval`` as ``reachbot run`` does), best of ``--repeat`` runs;
- numpy reference: one control-and-plant step of :mod:`reachbot.simulation.reference` (command,
  limits, RK4 step) on states sampled from that traversal, body and end-effector stages in the
  proportion the traversal has them;
- with ``--distributions``: the same compiled traversal with the ``pretension`` (2 N floor) and
  ``qp`` (2 N target) force distributions, as a ratio to the default ``pinv`` loop, and the
  extra time per step that the distribution costs (its relaxation and wrench scaling included).

Usage: ``python benchmarks/bench_simulation.py [--repeat N] [--reference-steps N]
[--distributions]``
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import reachbot
from reachbot.simulation import layout as L
from reachbot.simulation import reference as ref
from reachbot.simulation.runner import KernelState


def compiled_rate(scenario, repeat: int) -> tuple[float, int]:
    KernelState(scenario).advance(10**9)  # compile / load the cache
    best = 0.0
    for _ in range(repeat):
        state = KernelState(scenario)
        t0 = time.perf_counter()
        state.advance(10**9)
        elapsed = time.perf_counter() - t0
        steps = int(state.istate[L.S_STEP])
        best = max(best, steps / elapsed)
    return best, steps


def reference_rate(scenario, n_steps: int, seed: int = 0) -> float:
    res = reachbot.simulate(scenario)
    d = res.data
    rng = np.random.default_rng(seed)
    rows = rng.integers(0, len(d["t"]), n_steps)
    r, c, sim = scenario.robot, scenario.controller, scenario.sim
    corners = reachbot.model.kinematics.body_corners(*r.body_size)
    kwargs = dict(mass=r.body_mass, inertia=r.inertia, kp=c.body_kp, kd=c.body_kd, ee_kp=c.ee_kp,
                  ee_kd=c.ee_kd, clip_on=c.clip, force_limit=r.prismatic_force_limit,
                  torque_limit=r.revolute_torque_limit)
    cases = []
    for j in rows:
        stage = int(d["stage"][j])
        moving = int(d["ee_boom"][j])
        body = np.array([d[k][j] for k in ("body_x", "body_y", "body_phi", "body_vx", "body_vy",
                                            "body_omega")])
        attached = np.array([d[f"attached{i}"][j] > 0.5 for i in range(4)])
        grips = np.array([[d[f"tip{i}_x"][j], d[f"tip{i}_y"][j]] for i in range(4)])
        tip = np.zeros(4)
        if stage == 1:
            tip = np.array([d[f"b{moving}"][j], d[f"theta{moving}"][j], d[f"b_dot{moving}"][j],
                            d[f"theta_dot{moving}"][j]])
        ref_body = np.zeros(9)
        ref_body[:3] = d["ref_x"][j], d["ref_y"][j], d["ref_phi"][j]
        target = np.array([d["ee_ref_x"][j], d["ee_ref_y"][j]])
        cases.append((stage, max(moving, 0), body, tip, ref_body, target, grips, attached))
    t0 = time.perf_counter()
    for stage, moving, body, tip, ref_body, target, grips, attached in cases:
        out = ref.reference_command(stage, moving, body, tip, ref_body, target, corners, grips,
                                    attached, **kwargs)
        applied, _ = ref.reference_apply_limits(out.efforts, clip_on=c.clip,
                                                force_limit=r.prismatic_force_limit,
                                                torque_limit=r.revolute_torque_limit)
        ref.reference_step(stage, moving, body, tip, corners, grips, attached, applied, dt=sim.dt,
                           mass=r.body_mass * sim.mass_scale, inertia=r.inertia * sim.mass_scale,
                           ee_mass=r.end_effector_mass, method=sim.integrator)
    return n_steps / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--reference-steps", type=int, default=3000)
    parser.add_argument("--distributions", action="store_true",
                        help="also time the pretension and qp distributions in the loop")
    args = parser.parse_args()
    scenario = reachbot.load_scenario()
    fast, steps = compiled_rate(scenario, args.repeat)
    slow = reference_rate(scenario, args.reference_steps)
    print(f"scenario: {scenario.name}, {steps} steps of {scenario.sim.dt * 1e3:g} ms, "
          f"{scenario.sim.integrator}, logging every {scenario.sim.log_interval * 1e3:g} ms")
    print(f"compiled loop: {fast:.0f} steps/s")
    print(f"numpy reference step: {slow:.0f} steps/s")
    print(f"ratio compiled/reference: {fast / slow:.0f}")
    if args.distributions:
        for dist in ("pretension", "qp"):
            sc = scenario.with_overrides(**{"controller.distribution": dist,
                                            "controller.pretension": 2.0})
            rate, n = compiled_rate(sc, args.repeat)
            extra = (n / rate - steps / fast) / n
            print(f"compiled loop ({dist} 2 N): {rate:.0f} steps/s, ratio to pinv "
                  f"{rate / fast:.2f}, distribution cost {extra * 1e6:.2f} us/step")


if __name__ == "__main__":
    main()
