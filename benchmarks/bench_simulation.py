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
- with ``--mujoco``: MuJoCo's raw ``mj_step`` of the same planar robot (the plant model of
  :mod:`reachbot.mujoco.mjcf`, bursts of ``--burst`` steps from the states of its closed loop
  :class:`reachbot.mujoco.plant.MujocoLoop` every ``--sample-every`` steps of its first
  ``--mj-time`` simulated seconds, as below for 3D), against the compiled loop in CPU time, and
  their ratio;
- with ``--3d``: after the planar lines, the 3D robot on ``--scenario-3d`` (default the built-in
  ``module``: four booms, RK4 at 1 kHz, logging every 10 ms):

  - ``3d compiled loop``: the whole traversal in the compiled 3D loop
    (:class:`reachbot.simulation.runner.KernelState`);
  - ``3d mujoco mj_step``: MuJoCo's raw ``mj_step`` of the same robot with the same integrator
    (the plant model of :mod:`reachbot.mujoco.mjcf3d`, RK4 at the scenario's ``dt``) on states of
    that traversal: the MuJoCo closed loop (:class:`reachbot.mujoco.plant.MujocoLoop`) runs
    its first ``--mj-time`` simulated seconds and saves its full integration state (positions,
    velocities, controls, active grips, warm start) and grip sites every ``--sample-every``
    steps; each saved state is restored and stepped ``--burst`` times with its efforts held, by
    ``mj_step(model, data, nstep)`` (a C loop, no Python per step).

  Both are warmed up first and measured in ``--repeat`` interleaved rounds, keeping each one's
  best, in the process's CPU time (``time.process_time``; both run on one thread), so that other
  work on a busy machine counts as little as it can; the ratio is of the two figures of this run.

Usage: ``python benchmarks/bench_simulation.py [--repeat N] [--reference-steps N]
[--distributions] [--mujoco] [--3d [--scenario-3d NAME]] [--mj-time S] [--sample-every N]
[--burst N]``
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


def compiled_rate3(scenario) -> tuple[float, int]:
    """Steps/s (CPU time) of the compiled 3D loop over the whole traversal, and its steps."""
    from reachbot.simulation import layout3d as L3
    from reachbot.simulation.runner import KernelState

    state = KernelState(scenario)
    t0 = time.process_time()
    state.advance(10**9)
    elapsed = time.process_time() - t0
    steps = int(state.istate[L3.S_STEP])
    return steps / elapsed, steps


def mujoco_states3(scenario, sim_time: float, every: int):
    """The 3D MuJoCo closed loop's integration state and grip sites every ``every`` steps of its
    first ``sim_time`` seconds."""
    from bench_mujoco import loop_states

    from reachbot.mujoco.plant import MujocoLoop

    return loop_states(MujocoLoop(scenario), every, int(round(sim_time / scenario.sim.dt)))


def bench_mujoco_planar(args, scenario) -> None:
    """The ``--mujoco`` lines (see the module docstring)."""
    from bench_mujoco import compiled_rate as compiled_cpu_rate
    from bench_mujoco import loop_states, raw_rate

    from reachbot.mujoco.plant import MujocoLoop

    MujocoLoop(scenario).advance(100)                     # warm up: compile or load the cache
    loop, spec, states = loop_states(MujocoLoop(scenario), args.sample_every,
                                     int(round(args.mj_time / scenario.sim.dt)))
    if not states:
        raise SystemExit(f"the MuJoCo run of {scenario.name} ended before its first sample")
    fast = raw = 0.0
    for _ in range(args.repeat):
        fast = max(fast, compiled_cpu_rate(scenario)[0])
        raw = max(raw, raw_rate(loop, spec, states, args.burst))
    print(f"mujoco mj_step: {raw:.0f} steps/s ({loop.model.nv} dofs, {len(states)} states of "
          f"the first {args.mj_time:g} s x {args.burst} steps; compiled loop in CPU time: "
          f"{fast:.0f} steps/s)")
    print(f"ratio compiled/mj_step: {fast / raw:.1f}")


def bench3d(args) -> None:
    """The ``--3d`` lines (see the module docstring)."""
    import mujoco
    from bench_mujoco import raw_rate

    from reachbot.mujoco.plant import MujocoLoop

    sc = reachbot.load_scenario(args.scenario_3d)
    compiled_rate3(sc)                                     # warm up: compile or load the cache
    MujocoLoop(sc).advance(100)
    loop, spec, states = mujoco_states3(sc, args.mj_time, args.sample_every)
    if not states:
        raise SystemExit(f"the MuJoCo run of {sc.name} ended before its first sample")
    fast = raw = 0.0
    for _ in range(args.repeat):
        rate, steps = compiled_rate3(sc)
        fast = max(fast, rate)
        raw = max(raw, raw_rate(loop, spec, states, args.burst))
    sim = sc.sim
    print(f"3d scenario: {sc.name}, {sc.n_booms} booms, {steps} steps of {sim.dt * 1e3:g} ms, "
          f"{sim.integrator}, logging every {sim.log_interval * 1e3:g} ms; MuJoCo "
          f"{mujoco.__version__}, {loop.model.nv} dofs, mj_step on {len(states)} states of its "
          f"first {args.mj_time:g} s x {args.burst} steps; CPU time, best of {args.repeat}")
    print(f"3d compiled loop: {fast:.0f} steps/s")
    print(f"3d mujoco mj_step: {raw:.0f} steps/s")
    print(f"3d ratio compiled/mj_step: {fast / raw:.1f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--reference-steps", type=int, default=3000)
    parser.add_argument("--distributions", action="store_true",
                        help="also time the pretension and qp distributions in the loop")
    parser.add_argument("--mujoco", action="store_true",
                        help="also time MuJoCo's mj_step of the same planar robot")
    parser.add_argument("--3d", dest="three_d", action="store_true",
                        help="also time the 3D compiled loop and MuJoCo's mj_step of the same "
                             "robot")
    parser.add_argument("--scenario-3d", default="module", help="3D scenario of --3d")
    parser.add_argument("--mj-time", type=float, default=120.0,
                        help="simulated seconds of the MuJoCo run whose states mj_step starts "
                             "from (--mujoco, --3d)")
    parser.add_argument("--sample-every", type=int, default=500,
                        help="steps between the saved MuJoCo states (--mujoco, --3d)")
    parser.add_argument("--burst", type=int, default=200,
                        help="mj_step steps from each saved state (--mujoco, --3d)")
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
    if args.mujoco:
        bench_mujoco_planar(args, scenario)
    if args.three_d:
        bench3d(args)


if __name__ == "__main__":
    main()
