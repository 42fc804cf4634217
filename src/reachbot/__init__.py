"""reachbot: model, control, simulate and analyse ReachBot (Schneider et al., IEEE Aerospace 2022)."""

__version__ = "0.1.0"

__all__ = ["Scenario", "__version__", "load_scenario", "simulate"]


def __getattr__(name):
    # imported on first use, so that ``import reachbot`` (and the command line's start-up,
    # which must answer Ctrl-C at once) does not load NumPy, numba and pydantic
    if name == "load_scenario":
        from reachbot.scenario.loader import load_scenario as value
    elif name == "Scenario":
        from reachbot.scenario.schema import Scenario as value
    else:
        raise AttributeError(f"module 'reachbot' has no attribute {name!r}")
    globals()[name] = value
    return value


def simulate(scenario=None, **kwargs):
    """Run a scenario; see :func:`reachbot.api.simulate`."""
    from reachbot.api import simulate as _simulate

    return _simulate(scenario, **kwargs)
