"""ReachBot in MuJoCo: the same robot, scenario and controller on an independent physics engine.

- :mod:`reachbot.mujoco.mjcf`: the MJCF model of a scenario (:func:`build_mjcf`, :func:`load_model`);
- :mod:`reachbot.mujoco.plant`: MuJoCo as the plant of our closed loop (:func:`run_mujoco`; the
  result is made by :func:`reachbot.api.simulate_mujoco`);
- :mod:`reachbot.mujoco.validate`: both plants on one scenario, compared (:func:`validate`);
- :mod:`reachbot.mujoco.cli`: the ``export-mjcf`` and ``validate`` commands.
"""

__all__ = ["build_mjcf", "load_model", "simulate_mujoco", "validate"]


def simulate_mujoco(scenario=None, **kwargs):
    """Run a scenario with MuJoCo as the plant; see :func:`reachbot.api.simulate_mujoco`."""
    from reachbot.api import simulate_mujoco as _run

    return _run(scenario, **kwargs)


def validate(scenario=None, **kwargs):
    """Cross-validate both plants; see :func:`reachbot.mujoco.validate.validate`."""
    from reachbot.mujoco.validate import validate as _validate

    return _validate(scenario, **kwargs)


def build_mjcf(scenario, *args, **kwargs):
    """The MJCF text of a scenario; see :func:`reachbot.mujoco.mjcf.build_mjcf`."""
    from reachbot.mujoco.mjcf import build_mjcf as _build

    return _build(scenario, *args, **kwargs)


def load_model(scenario, *args, **kwargs):
    """Compiled model, data and index map; see :func:`reachbot.mujoco.mjcf.load_model`."""
    from reachbot.mujoco.mjcf import load_model as _load

    return _load(scenario, *args, **kwargs)
