"""What runs on a campaign's Dask workers: batches of runs, each simulated and made a row.

A task is a batch of runs (:meth:`reachbot.campaign.engine.Campaign.run` sizes it to about a
second of work), so that Dask's per-task cost and the client's per-part write are paid once per
batch, not per run. Each run is simulated by :func:`reachbot.simulate` without the metrics that
no row reads (``rows=True``: the planar ``metrics["stance"]``, more than half of what a hallway
run costs beyond its loop, the boom loads and the distribution's counts by status) and flattened by the row builders of :mod:`reachbot.campaign.rows`, so a campaign's
row is the row of a single ``reachbot.simulate`` run of the same scenario, bit for bit.

:func:`warm` loads (or, on a machine without the cache, compiles) the compiled loop of each kind
of run in the calling process. The campaign calls it in the client before it starts a local
cluster, whose workers are then forked from the client with the loop already loaded: no worker
imports the package or loads the loop again, and a cold cache is compiled once, not once per
worker.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Sequence

#: Steps of the short run that :func:`warm` simulates.
WARM_STEPS = 10


def _scenario(data: dict):
    """A resolved scenario (``model_dump(mode="json")``, planar or 3D) validated again."""
    from reachbot.scenario.dimension import dimension_of
    from reachbot.scenario.schema import Scenario
    from reachbot.scenario.spatial import Scenario3D

    return (Scenario3D if dimension_of(data) == 3 else Scenario).model_validate(data)


def _row(scenario, traces: bool, trace_dt: float) -> dict:
    """Simulate one scenario and flatten the result into its campaign row."""
    from reachbot.api import simulate
    from reachbot.campaign.rows import result_row

    result = simulate(scenario, rows=True)
    return result_row(result, traces=traces, trace_dt=trace_dt)


def run_batch(items: Sequence[tuple[str, dict]], traces: bool = False,
              trace_dt: float = 0.1) -> list[dict]:
    """Simulate a batch of resolved scenarios; the Dask task of a campaign.

    Never raises for a run: an exception becomes a row with status ``"error"`` and the exception
    as its message.

    Parameters
    ----------
    items : sequence of (str, dict)
        ``(run_id, scenario)`` pairs, the scenario as ``model_dump(mode="json")`` of a planar or
        3D scenario.
    traces : bool
        Also return the body error traces.
    trace_dt : float
        Spacing of the trace samples, s.

    Returns
    -------
    list of dict
        One row per item, in order, each with its ``run_id`` and ``wall_s`` (s on the worker).
    """
    from reachbot.campaign.rows import error_row

    out = []
    for run_id, data in items:
        started = time.perf_counter()
        try:
            row = _row(_scenario(data), traces, trace_dt)
        except Exception as exc:  # noqa: BLE001 - a worker never raises for one run
            text = " ".join(str(exc).split()) or "no message"
            row = error_row("error", f"{type(exc).__name__}: {text}")
        row["run_id"] = run_id
        row["wall_s"] = time.perf_counter() - started
        out.append(row)
    return out


def warm(scenarios: Iterable[dict]) -> int:
    """Load or compile, in this process, the compiled loop of every kind of run given.

    Runs of one dimension and one force distribution share a compiled loop; one run of each such
    kind is simulated for :data:`WARM_STEPS` steps (``sim.max_time`` shortened). A scenario that
    does not validate, or a short run that raises, is left to the worker, which reports it on
    the run's row.

    Parameters
    ----------
    scenarios : iterable of dict
        Resolved scenarios, as ``model_dump(mode="json")``.

    Returns
    -------
    int
        Kinds of run found (one short run tried for each).
    """
    from reachbot.api import simulate
    from reachbot.errors import ScenarioError

    kinds: set = set()
    for data in scenarios:
        kind = (data.get("dimension"), (data.get("controller") or {}).get("distribution"))
        if kind in kinds:
            continue
        kinds.add(kind)
        try:
            sc = _scenario(data)
            short = sc.with_overrides(**{"sim.max_time": WARM_STEPS * sc.sim.dt})
            simulate(short, rows=True)
        except (ScenarioError, ValueError, ArithmeticError):
            continue
    return len(kinds)


def dask_setup(worker) -> None:
    """Dask's preload hook, run by every worker of a campaign's local cluster as it starts:
    SIGINT ignored (Ctrl-C is the client's: it stops submitting and keeps what is written) and
    SIGTERM at its default (a worker forked from the command line's client would otherwise
    inherit its handler), also for a worker started again after one died."""
    import signal
    import threading

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


__all__ = ["WARM_STEPS", "dask_setup", "run_batch", "warm"]
