"""Speed of our compiled closed loop against MuJoCo stepping the same robot, measured in one run.

All three are measured on the same scenario (default: the paper's hallway traversal, in the
end-effector stage mode given by ``--mode``):

- ``mujoco mj_step``: MuJoCo's raw step of the model of :mod:`reachbot.mujoco.mjcf` (RK4, the
  scenario's ``dt``), on the states of that traversal: the MuJoCo closed loop is run once and its
  full integration state (positions, velocities, controls, active grips, solver warm start) and
  grip sites are saved every ``--sample-every`` steps; each saved state is then restored and
  stepped ``--burst`` times with its efforts held, by ``mj_step(model, data, nstep)`` (a C loop,
  no Python per step);
- ``mujoco + reachbot controller``: the whole traversal with MuJoCo as the plant and our
  controller, state machine and logging in the loop (:class:`reachbot.mujoco.plant.MujocoLoop`,
  compiled: numba calls ``mj_step`` directly), best of ``--repeat``;
- ``reachbot compiled loop``: the whole traversal in our compiled loop
  (:class:`reachbot.simulation.runner.KernelState`), best of ``--repeat``.

Everything is warmed up (compiled or loaded from the cache) before it is timed, and the three are
measured in ``--repeat`` interleaved rounds, keeping each one's best. Times are the process's CPU
time (``time.process_time``; all three run on one thread), so that other work on a busy machine
does not count.

Usage: ``python benchmarks/bench_mujoco.py [SCENARIO] [--mode frozen|coupled|scenario]
[--repeat N] [--sample-every N] [--burst N]``
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import reachbot
from reachbot.simulation import layout as L
from reachbot.simulation.runner import KernelState


def compiled_rate(scenario) -> tuple[float, int]:
    """Steps/s of our compiled loop over the whole traversal, and the step count."""
    state = KernelState(scenario)
    t0 = time.process_time()
    state.advance(10**9)
    elapsed = time.process_time() - t0
    steps = int(state.istate[L.S_STEP])
    return steps / elapsed, steps


def closed_loop_rate(scenario) -> tuple[float, int]:
    """Steps/s of the MuJoCo plant with our controller in the loop, and the step count."""
    from reachbot.mujoco.plant import MujocoLoop

    loop = MujocoLoop(scenario)
    t0 = time.process_time()
    loop.advance(10**9)
    elapsed = time.process_time() - t0
    steps = int(loop.istate[L.S_STEP])
    return steps / elapsed, steps


def traversal_states(scenario, every: int):
    """The MuJoCo closed loop's integration state (and grip sites) every ``every`` steps."""
    from reachbot.mujoco.plant import MujocoLoop

    return loop_states(MujocoLoop(scenario), every)


def loop_states(loop, every: int, limit: int | None = None):
    """A MuJoCo closed loop's (planar or 3D) integration state and grip sites every ``every``
    steps, until it ends or has taken ``limit`` steps: ``(loop, spec, states)`` for
    :func:`raw_rate`."""
    import mujoco

    m, d = loop.model, loop.data
    spec = int(mujoco.mjtState.mjSTATE_INTEGRATION)
    size = mujoco.mj_stateSize(m, spec)
    states = []
    while ((limit is None or loop.istate[L.S_STEP] < limit)
           and loop.advance(every) == L.STATUS_RUNNING):
        buf = np.empty(size)
        mujoco.mj_getState(m, d, buf, spec)
        states.append((buf, m.site_pos.copy()))
    return loop, spec, states


def raw_rate(loop, spec, states, burst: int) -> float:
    """Steps/s of ``mj_step`` bursts from the saved traversal states."""
    import mujoco

    m, d = loop.model, loop.data
    elapsed = 0.0
    for buf, site_pos in states:
        m.site_pos[:] = site_pos
        mujoco.mj_setState(m, d, buf, spec)
        t0 = time.process_time()
        mujoco.mj_step(m, d, nstep=burst)
        elapsed += time.process_time() - t0
    return len(states) * burst / elapsed


def rest_rate(scenario, n: int = 20000) -> float:
    """``mj_step`` at the start keyframe with zero efforts (the robot at rest), steps/s."""
    import mujoco

    from reachbot.mujoco.mjcf import load_model

    m, d, _ = load_model(scenario, visual_booms=False)   # as the plant runs it
    mujoco.mj_step(m, d, nstep=1000)
    t0 = time.process_time()
    mujoco.mj_step(m, d, nstep=n)
    return n / (time.process_time() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?", default=None)
    parser.add_argument("--mode", choices=("frozen", "coupled", "scenario"), default="scenario",
                        help="sim.end_effector_stage of all three (default: the scenario's)")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--sample-every", type=int, default=2000)
    parser.add_argument("--burst", type=int, default=200)
    args = parser.parse_args()
    over = {} if args.mode == "scenario" else {"sim.end_effector_stage": args.mode}
    scenario = reachbot.load_scenario(args.scenario, **over)
    import mujoco

    from reachbot.mujoco.plant import MujocoLoop

    KernelState(scenario).advance(10**9)            # warm up: compile or load the caches
    MujocoLoop(scenario).advance(100)
    loop, spec, states = traversal_states(scenario, args.sample_every)
    fast = closed = raw = 0.0
    for _ in range(args.repeat):
        rate, steps = compiled_rate(scenario)
        fast = max(fast, rate)
        raw = max(raw, raw_rate(loop, spec, states, args.burst))
        rate, mj_steps = closed_loop_rate(scenario)
        closed = max(closed, rate)
    rest = rest_rate(scenario)
    sim = scenario.sim
    print(f"scenario: {scenario.name}, end-effector stage {sim.end_effector_stage}, "
          f"dt {sim.dt * 1e3:g} ms, {sim.integrator}; ours {steps} steps, MuJoCo {mj_steps} steps; "
          f"MuJoCo {mujoco.__version__}, {loop.model.nv} dofs")
    print(f"mujoco mj_step: {raw:.0f} steps/s  ({len(states)} traversal states x {args.burst} "
          f"steps; at rest at the start keyframe: {rest:.0f} steps/s)")
    print(f"mujoco + reachbot controller: {closed:.0f} steps/s")
    print(f"reachbot compiled loop: {fast:.0f} steps/s")
    print(f"ratio compiled/mj_step: {fast / raw:.1f}")
    print(f"ratio compiled/mujoco+controller: {fast / closed:.1f}")


if __name__ == "__main__":
    main()
