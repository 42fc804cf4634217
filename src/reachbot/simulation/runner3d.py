"""Python side of a 3D run: :class:`reachbot.simulation.runner.KernelState` with the 3D model,
data and loop (:func:`reachbot.simulation.kernel3d.run_chunk3`)."""

from __future__ import annotations

from reachbot.simulation import layout3d as L
from reachbot.simulation.kernel3d import final_row3, run_chunk3
# (robot_arrays and parameter_vector3 are imported from here by the MuJoCo plant and the MJCF
# writer)
from reachbot.simulation.model import data3, model3, parameter_vector3, robot_arrays
from reachbot.simulation.runner import CHUNK_STEPS, KernelRun, KernelState, drive

parameter_vector = parameter_vector3


class KernelState3(KernelState):
    """The arrays of one 3D run (:class:`reachbot.simulation.model.Model3`,
    :class:`reachbot.simulation.model.Data3`), ready for
    :func:`reachbot.simulation.kernel3d.run_chunk3`."""

    build_model = staticmethod(model3)
    build_data = staticmethod(data3)

    def advance(self, n_steps: int) -> int:
        """Run up to ``n_steps`` more steps; returns the status code."""
        return run_chunk3(n_steps, **self.model._asdict(), **self.data._asdict())

    def events(self) -> dict:
        """Log the final row (the 3D loop leaves it to the runner), then the entries of
        :class:`reachbot.simulation.runner.KernelRun` the 3D loop has (no held-body record)."""
        m, d = self.model, self.data
        final_row3(d.log, d.istate, m.prm, m.plan_kind, m.plan_wp, m.shoulders, m.axes, d.z,
                   d.grips, d.attached, d.ref, d.tip_ref, d.efforts, d.normals)
        return {"distribution": {"bad_steps": int(d.istate[L.S_DIST_BAD]),
                                 "first_bad_step": int(d.istate[L.S_DIST_FIRST])},
                "held": None}


def run_kernel3(scenario, progress=None, chunk_steps: int = CHUNK_STEPS) -> KernelRun:
    """Run a 3D scenario's closed loop to the end (see :func:`reachbot.simulation.runner.
    run_kernel`)."""
    return drive(KernelState3(scenario), scenario.sim.dt, progress, chunk_steps)
