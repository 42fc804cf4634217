"""Python side of a run: the model and data of a scenario, chunked execution, raw outputs.

:class:`KernelState` is the run of either dimension: a model built once from the scenario and
the data the run changes (:mod:`reachbot.simulation.model`, chosen by the scenario's dimension),
advanced chunk by chunk by :func:`drive` through the one loop
(:func:`reachbot.simulation.loop.run_loop`) and packaged by :meth:`KernelState.finish`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from reachbot.planning.waypoints import Plan
from reachbot.simulation import layout as L
import reachbot.simulation.kernel  # noqa: F401  (registers the planar plant)
import reachbot.simulation.kernel3d  # noqa: F401  (registers the 3D plant)
from reachbot.simulation.loop import run_loop
# (MAX_BODY_SPEED, MAX_BODY_RATE, parameter_vector and the scenario helpers are imported from here by the
# MuJoCo plant, the API and the analysis)
from reachbot.simulation.model import (
    MAX_BODY_RATE, MAX_BODY_SPEED, data2, data3, model2, model3, parameter_vector,
    scenario_anchor_normals, scenario_distribution_settings,
)

#: The model and data builders of each dimension: ``(scenario, plan or None) -> (model,
#: plan)`` and ``(model, scenario) -> data``.
BUILDERS = {2: (model2, data2), 3: (model3, data3)}

CHUNK_STEPS = 50_000


#: A fresh planar integer run state (:meth:`reachbot.simulation.layout.Layout.new_istate`).
new_istate = L.LAYOUT.new_istate


@dataclass
class KernelRun:
    """Everything a finished kernel run leaves behind.

    Attributes
    ----------
    plan : Plan
    log : numpy.ndarray, shape (rows, layout.n_columns(n_booms))
    status : int
        ``layout.STATUS_*``.
    steps : int
        Steps taken.
    target : int
        Active target index at the end.
    fail_boom, fail_joint : int
        Boom with a joint that left its range, and that joint in the efforts' column order
        (planar 0: length; 3D 0: azimuth, 1: elevation, 2: length); ``-1`` otherwise.
    reached_step : numpy.ndarray of int64, shape (K,)
    clip_count : numpy.ndarray of int64, shape (n_booms, 2)
    dt : float
    grips : dict
        What happened to the grips: ``release_step`` and ``release_boom`` (the first grip that
        let go, -1 if none), ``release_cause`` (``"forced"``, ``"slip"`` or ``None``),
        ``regrasp_step`` (when it closed again, -1 if not), ``slips``
        (grips that let go because their cone was exceeded), ``lost_boom`` (the grip whose loss
        ended the run, -1) and ``lost_cause`` (``"slip"``, ``"forced"``, ``"plan"``: the plan
        would have moved it; ``None``), ``free_boom`` (a boom without its grip at the end, -1),
        ``failure_fired`` (the scenario's forced failure happened).
    distribution : dict
        ``bad_steps`` (steps whose distribution was not optimal and fell back: to ``H^dagger``
        in the plane, to the effort-weighted distribution in 3D)
        and ``first_bad_step`` (-1 if none); ``limited_steps`` and ``first_limited_step``
        (steps on which a boom without a grip had its command limited to its strength, ``qp``).
    held : dict
        What the held body of the frozen end-effector stage violates (:func:`held_events`);
        ``None`` where the plant does not record it (MuJoCo).
    """

    plan: Plan
    log: np.ndarray
    status: int
    steps: int
    target: int
    fail_boom: int
    reached_step: np.ndarray
    clip_count: np.ndarray
    dt: float
    grips: dict
    distribution: dict
    held: dict | None = None
    fail_joint: int = -1


class KernelState:
    """One run of the compiled closed loop, in either dimension: a model, its data and its plan.

    The model (:class:`reachbot.simulation.model.Model2` or :class:`~reachbot.simulation.model.
    Model3`, by the scenario's dimension, :data:`BUILDERS`) is built once from the scenario and
    never changed; the data (:class:`reachbot.simulation.model.Data2`,
    :class:`~reachbot.simulation.model.Data3`) is what the run changes, in place, so that a run
    split into chunks gives the same bits. Each array of either is an attribute of the run by
    its name (``state.istate``, ``state.log``, ``state.prm``).
    """

    def __init__(self, scenario, plan: Plan | None = None, model=None):
        """A fresh run of ``scenario`` (on ``plan``, else the scenario's own); ``model``: this
        scenario's model, built before for ``plan`` and shared with other runs (a study's runs
        that differ only in their data, such as the seed)."""
        build_model, build_data = BUILDERS[scenario.dimension]
        if model is None:
            model, plan = build_model(scenario, plan)
        self.model, self.plan = model, plan
        self.data = build_data(self.model, scenario)

    def __getattr__(self, name):
        # called only for a name that is not an attribute: a field of the model or the data
        for part in ("model", "data"):
            tup = self.__dict__.get(part)
            if tup is not None and name in tup._fields:
                return getattr(tup, name)
        raise AttributeError(f"{type(self).__name__} has no attribute {name!r}")

    def advance(self, n_steps: int) -> int:
        """Run up to ``n_steps`` more steps (:func:`reachbot.simulation.loop.run_loop`); returns
        the status code."""
        return run_loop(n_steps, self.model, self.data)

    def events(self) -> dict:
        """The entries of :class:`KernelRun` besides the common ones, once the run has ended:
        ``distribution`` and ``held`` (``None`` in 3D, whose end-effector stage is coupled)."""
        d = self.data
        held = held_events(d.istate, d.fstate) if hasattr(d, "fstate") else None
        return {"distribution": distribution_events(d.istate), "held": held}

    def finish(self) -> KernelRun:
        """Package the outputs (the log trimmed to the rows written)."""
        events = self.events()
        istate = self.data.istate
        return KernelRun(plan=self.plan, log=self.data.log[: istate[L.S_NLOG]],
                         status=int(istate[L.S_STATUS]), steps=int(istate[L.S_STEP]),
                         target=int(istate[L.S_TARGET]), fail_boom=int(istate[L.S_FAIL_BOOM]),
                         fail_joint=int(istate[L.S_FAIL_JOINT]),
                         reached_step=self.data.reached_step.copy(),
                         clip_count=self.data.clip_count.copy(),
                         dt=float(self.model.prm[L.P_DT]), grips=grip_events(istate), **events)


def grip_events(istate) -> dict:
    """The grip entries of :attr:`KernelRun.grips` from a kernel's integer state."""
    return {"release_step": int(istate[L.S_RELEASE_STEP]),
            "release_boom": int(istate[L.S_RELEASE_BOOM]),
            "regrasp_step": int(istate[L.S_REGRASP_STEP]), "slips": int(istate[L.S_SLIPS]),
            "lost_boom": int(istate[L.S_LOST_BOOM]), "failure_fired": bool(istate[L.S_FAILED]),
            "free_boom": int(istate[L.S_FREE]),
            "release_cause": L.LOST_NAMES.get(int(istate[L.S_RELEASE_CAUSE])),
            "lost_cause": L.LOST_NAMES.get(int(istate[L.S_LOST_CAUSE]))}


def distribution_events(istate) -> dict:
    """The entries of :attr:`KernelRun.distribution` from a kernel's integer state."""
    return {"bad_steps": int(istate[L.S_DIST_BAD]),
            "first_bad_step": int(istate[L.S_DIST_FIRST]),
            "limited_steps": int(istate[L.S_LIMITED]),
            "first_limited_step": int(istate[L.S_LIMITED_FIRST])}


def held_events(istate, fstate) -> dict:
    """What the held body of the frozen end-effector stage violated, from a kernel's state.

    Returns
    -------
    dict
        ``stops`` (times a moving body was stopped in one step), ``momentum_removed`` and
        ``angular_momentum_removed`` (sums of ``|m v|``, N s, and ``|I omega|``, N m s),
        ``largest_momentum_removed`` (N s) at ``largest_momentum_step``,
        ``largest_angular_momentum_removed`` (N m s), ``largest_unbalanced_force`` (N) and
        ``largest_unbalanced_moment`` (N m) ignored while the body was held, at
        ``largest_unbalanced_force_step`` / ``largest_unbalanced_moment_step`` (-1: none). All
        zero for a coupled run.
    """
    return {"stops": int(istate[L.S_STOPS]),
            "momentum_removed": float(fstate[L.F_MOMENTUM]),
            "angular_momentum_removed": float(fstate[L.F_ANG_MOMENTUM]),
            "largest_momentum_removed": float(fstate[L.F_MOMENTUM_MAX]),
            "largest_momentum_step": int(istate[L.S_STOP_MAX_STEP]),
            "largest_angular_momentum_removed": float(fstate[L.F_ANG_MOMENTUM_MAX]),
            "largest_unbalanced_force": float(fstate[L.F_UNBAL_FORCE]),
            "largest_unbalanced_force_step": int(istate[L.S_UNBAL_F_STEP]),
            "largest_unbalanced_moment": float(fstate[L.F_UNBAL_MOMENT]),
            "largest_unbalanced_moment_step": int(istate[L.S_UNBAL_M_STEP])}


def run_kernel(scenario, progress=None, chunk_steps: int = CHUNK_STEPS) -> KernelRun:
    """Run a scenario's closed loop to the end.

    Parameters
    ----------
    scenario : reachbot.scenario.Scenario or reachbot.scenario.spatial.Scenario3D
        A validated scenario.
    progress : callable or None
        Called after every chunk as ``progress(sim_time, targets_done, n_targets)``.
    chunk_steps : int
        Steps per kernel call; results do not depend on it.

    Returns
    -------
    KernelRun
    """
    return drive(KernelState(scenario), scenario.sim.dt, progress, chunk_steps)


def drive(state, dt: float, progress=None, chunk_steps: int = CHUNK_STEPS):
    """Advance a plant loop chunk by chunk to its end and return ``state.finish()``.

    Parameters
    ----------
    state : KernelState or any loop with ``advance(n) -> status``, ``istate``, ``plan`` and
        ``finish()`` (the MuJoCo plant's loop has them too)
    dt : float
        Step, s, for the progress callback.
    progress : callable or None
        ``progress(sim_time, targets_done, n_targets)`` after every chunk.
    chunk_steps : int
    """
    while True:
        status = state.advance(chunk_steps)
        if progress is not None:
            done = int(state.istate[L.S_TARGET]) + (1 if status == L.STATUS_DONE else 0)
            progress(state.istate[L.S_STEP] * dt, done, len(state.plan.kind))
        if status != L.STATUS_RUNNING:
            break
    return state.finish()
