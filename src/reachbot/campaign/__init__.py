"""Monte Carlo campaigns and the paper's robustness and design studies, on Dask.

- :class:`Campaign` (:mod:`reachbot.campaign.engine`): a scenario and per-run overrides, run on a
  local or remote Dask cluster into a resumable Parquet run table.
- :func:`noise_study`, :func:`model_error_study`, :func:`mass_trade_study`,
  :func:`sweep_study` (:mod:`reachbot.campaign.studies`): the paper's Section 6B-C studies and
  user sweeps, each returning a result with ``table``, ``summary_markdown()``, ``plot()`` and
  ``save()``; :func:`grasp_failure_study` (:mod:`reachbot.campaign.grasp_failure`): one grip
  lets go during a body movement, across distributions and pretension.
  Every study takes a planar or a 3D scenario; a 3D sweep can vary the number and
  placement of the booms (:mod:`reachbot.campaign.layout`).
- :func:`register` (:mod:`reachbot.campaign.cli`) adds ``reachbot study ...`` to the command line.

Examples
--------
>>> from reachbot.campaign import noise_study
>>> if __name__ == "__main__":                       # spawned workers re-import the script
...     res = noise_study(seeds=8, out="runs/noise")  # doctest: +SKIP
...     fig = res.plot()                             # doctest: +SKIP
"""

from importlib import import_module

#: Public names and the module that defines each; imported on first use, so that importing the
#: command line (``reachbot.campaign.cli``) stays cheap.
_EXPORTS = {
    "Campaign": "engine", "CampaignError": "engine", "CampaignReport": "engine",
    "RunStore": "engine", "drop_nondeterministic": "engine", "run_id": "engine",
    "MassTradeStudy": "studies", "ModelErrorStudy": "studies", "NoiseStudy": "studies",
    "StudyResult": "studies", "SweepStudy": "studies", "mass_trade_study": "studies",
    "model_error_study": "studies", "noise_study": "studies", "sweep_study": "studies",
    "SweepConfig": "sweep", "SweepConfigError": "sweep", "load_sweep": "sweep",
    "GraspFailureStudy": "grasp_failure", "grasp_failure_study": "grasp_failure",
}

__all__ = ["Campaign", "CampaignError", "CampaignReport", "GraspFailureStudy", "MassTradeStudy",
           "ModelErrorStudy",
           "NoiseStudy", "RunStore", "StudyResult", "SweepConfig", "SweepConfigError",
           "SweepStudy", "drop_nondeterministic", "grasp_failure_study", "load_sweep", "mass_trade_study",
           "model_error_study", "noise_study", "run_id", "sweep_study"]
assert sorted(__all__) == sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        value = getattr(import_module(f"reachbot.campaign.{_EXPORTS[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'reachbot.campaign' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))
