"""Monte Carlo campaigns on Dask: many runs of one scenario with per-run overrides.

A :class:`Campaign` is a base scenario and a list of override dicts (``{"sim.seed": 3}``,
``{"robot.body_mass": 60.0}``, any dotted scenario key). Each run is resolved into a full,
validated scenario on the client; its **run id** is the SHA-256 of the canonical JSON of that
resolved scenario (``Scenario.model_dump(mode="json")``, keys sorted), so it is the same in every
process and on every machine, and two override dicts that give the same scenario are one run.
The base scenario is planar or 3D (:class:`reachbot.scenario.spatial.Scenario3D`; its rows then
carry the 3D columns of :func:`reachbot.campaign.rows.result_row`).

:meth:`Campaign.run` sends the runs that are not yet in the run folder to Dask workers, by
default on a :class:`distributed.LocalCluster` with one single-threaded process per core, or on
an existing cluster given by its scheduler address. Workers need no shared file system: each
task returns its rows (:mod:`reachbot.campaign.rows`) to the client, which writes the rows of
the tasks completed over :data:`PART_SECONDS` as a new Parquet part under ``<folder>/runs/``
(written to a temporary name and renamed, so a part is either complete or absent). A campaign that is interrupted (Ctrl-C, a killed client, a
killed worker) and started again reads the parts, skips every finished run and submits the
rest; a killed worker's task is re-run by Dask on another worker. When every run is present the
parts are merged into one. Reading de-duplicates by run id, so the dataset holds each run once.

A task is a batch of runs (:mod:`reachbot.campaign.worker`), about :data:`TASK_SECONDS` of work
once the run time is known, so that Dask's cost per task is paid about once a second per
worker, not once per run.

On the default local cluster the client first loads the compiled simulator of each kind of run
(:func:`reachbot.campaign.worker.warm`: from the numba cache on disk or, on a machine that has
none, compiling it once), then starts the workers forked from itself (:data:`START_METHOD`, on
Linux): they start with the package imported and the simulator loaded. On an existing cluster
the first run on each worker loads the simulator from that machine's cache (or compiles it
once there).

Where the local workers are spawned instead of forked (not Linux), scripts that run a campaign
on the default local cluster must do it under ``if __name__ == "__main__":``, because the
worker processes are started afresh and import the main script (:class:`CampaignError` says so
otherwise); the guard does no harm on Linux.

A run that fails (times out, diverges, drives a boom out of range) is a row like any other, with
``ok = False``, its status and its reason; it does not stop the campaign. Only a Python exception
on the worker (status ``"error"``) or a worker that keeps dying under a run (status ``"lost"``)
is tried again by the next run of the campaign.

The same campaign gives the same rows (sorted by run id), bit for bit on one machine, whatever
the number of workers, the batching or the interruptions, apart from the ``wall_s`` column.

Examples
--------
>>> from reachbot.campaign import Campaign
>>> camp = Campaign(None, [{"sim.noise_std": 0.05, "sim.seed": s} for s in range(8)])
>>> report = camp.run("runs/my-noise", workers=2)          # doctest: +SKIP
>>> report.table.column("body.track_max")                  # doctest: +SKIP
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import logging
import math
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from reachbot.campaign.rows import NONDETERMINISTIC, RETRYABLE, TRACE_COLUMNS, error_row
from reachbot.campaign.worker import run_batch, warm
from reachbot.errors import ScenarioError
from reachbot.scenario.limits import MAX_CAMPAIGN_RUNS, check_count
from reachbot.scenario.loader import apply_overrides, load_scenario, validate
from reachbot.scenario.schema import Scenario
from reachbot.scenario.spatial import Scenario3D

#: Version of the run-folder layout and row format written to ``campaign.json``.
FORMAT = 1
#: Name of the folder of Parquet parts inside a run folder.
PARTS = "runs"
#: The campaign's description file inside a run folder.
MANIFEST = "campaign.json"
#: Key of ``campaign.json`` holding the resolved base scenario (written since the replay of a
#: study's runs; older study folders lack it).
BASE_KEY = "base_scenario"
#: Tables of a scenario that the physical checks (:func:`reachbot.planning.feasibility.
#: check_scenario`) do not read; runs that differ only there share one check.
_CHECK_FREE = ("name", "description", "sim", "controller")
#: The keys of those tables that the checks do read, by dimension (the planar pretension floor's
#: check; :func:`reachbot.planning.feasibility3d.check_spatial` reads no controller or
#: simulation key).
_CHECKED_KEYS = {2: {"controller": ("distribution", "pretension", "clip")}, 3: {}}
#: Seconds of runs a task holds once the run time is known: Dask's cost per task is paid about
#: once a second per worker.
TASK_SECONDS = 1.0
#: Most runs in one task.
MAX_BATCH = 16
#: Seconds of returned rows the client holds before it writes them as a Parquet part: a part
#: costs the client about 20 ms whatever its rows (the schema's hundreds of columns), CPU taken
#: from the workers on a machine with one worker per core, and an interrupted campaign loses at
#: most this much of its runs (they run again when it resumes).
PART_SECONDS = 2.0

log = logging.getLogger(__name__)

_MAIN_GUARD = ("worker processes are started afresh and import the main script, so a script "
               "that runs a campaign must do it under `if __name__ == \"__main__\":`")
#: How the local cluster starts its worker processes: forked from the client where the platform
#: has it (Linux), so that a worker starts with the package imported and the compiled loop
#: loaded (:func:`reachbot.campaign.worker.warm`); spawned elsewhere (fresh interpreters that
#: import the main script, hence :data:`_MAIN_GUARD`).
START_METHOD = "fork" if sys.platform.startswith("linux") else "spawn"
#: Module that every local worker runs at its start (``dask_setup``: the signals of a worker).
_PRELOAD = "reachbot.campaign.worker"
#: Dask settings of the local cluster: none of the periodic work whose cost grows with the wall
#: time rather than with the runs (the workers' statistical profiler, sampling every 10 ms;
#: work stealing, which a sliding window of equal tasks does not need; the event-loop and
#: system monitors, every 20 ms and 500 ms in every process): on a loaded machine, where a
#: 31-run noise study took 130 s of wall time, they were a seventh of its CPU time.
LOCAL_CLUSTER_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.scheduler.work-stealing": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.admin.system-monitor.disk": False,
    "distributed.admin.system-monitor.gil.enabled": False,
}


class CampaignError(RuntimeError):
    """A campaign that cannot start: unreachable scheduler, no workers, a run folder in use by a
    different kind of campaign."""


def canonical_json(data: Any) -> str:
    """The canonical JSON text of plain data: keys sorted, no spaces, ASCII, no NaN."""
    return json.dumps(data, sort_keys=True, separators=(",", ":"), ensure_ascii=True,
                      allow_nan=False)


def run_id(scenario: Scenario) -> str:
    """Stable id of a run: SHA-256 (hex) of the canonical JSON of the resolved scenario.

    Parameters
    ----------
    scenario : Scenario
        The resolved scenario (every override applied).

    Returns
    -------
    str
        64 hexadecimal digits.
    """
    return hashlib.sha256(canonical_json(scenario.model_dump(mode="json")).encode()).hexdigest()


def _invalid_id(base: Mapping, overrides: Mapping) -> str:
    text = canonical_json({"base": base, "invalid_overrides": _jsonable(overrides)})
    return hashlib.sha256(text.encode()).hexdigest()


def _jsonable(value: Any) -> Any:
    """Plain JSON data from override values (NumPy scalars and arrays, tuples)."""
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def get_path(data: Mapping, key: str) -> Any:
    """The value at a dotted key of nested data (``None`` when absent)."""
    node: Any = data
    for part in key.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return None
        node = node[part]
    return node


def param_value(value: Any) -> Any:
    """A parameter as a Parquet cell: scalars and flat lists of numbers as they are, anything
    else (tables, lists of tables) as canonical JSON text."""
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, list) and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                       for v in value):
        return [float(v) for v in value]
    return canonical_json(value)


@dataclass(frozen=True)
class Run:
    """One run of a campaign.

    Attributes
    ----------
    run_id : str
    overrides : dict
        The dotted-key overrides as given.
    scenario : dict or None
        The resolved scenario as ``model_dump(mode="json")``; ``None`` if it did not validate.
    error : str or None
        Why the overrides did not give a valid scenario.
    labels : dict
        Values shown as ``param.<key>`` columns that are not scenario keys (a sweep's
        ``layout.*`` keys, :mod:`reachbot.campaign.layout`); empty for most runs.
    """

    run_id: str
    overrides: dict
    scenario: dict | None
    error: str | None = None
    labels: dict = field(default_factory=dict)


class _Resolver:
    """Apply overrides to a base scenario and validate, re-running the physical checks only when
    a table they read has changed."""

    def __init__(self, base: Scenario | Scenario3D):
        self._spatial = base.dimension == 3
        if self._spatial:
            from reachbot.planning.feasibility3d import check_spatial

            self._check, self._model, self._keys = check_spatial, Scenario3D, _CHECKED_KEYS[3]
        else:
            from reachbot.planning.feasibility import check_scenario

            self._check, self._model, self._keys = check_scenario, Scenario, _CHECKED_KEYS[2]
        self._data = base.model_dump(mode="python", exclude_none=True)
        self._checked: dict[str, str | None] = {}

    def __call__(self, overrides: Mapping[str, Any]) -> Scenario | Scenario3D:
        from pydantic import ValidationError

        data = apply_overrides(copy.deepcopy(self._data), dict(_jsonable(dict(overrides))))
        try:
            scenario = self._model.model_validate(data)
        except (ValidationError, ArithmeticError, RecursionError, MemoryError):
            validate(data)  # raises the ScenarioError naming the field
            raise
        dump = scenario.model_dump(mode="json")
        read = {k: v for k, v in dump.items() if k not in _CHECK_FREE}
        for table, keys in self._keys.items():
            read[table] = {k: dump[table][k] for k in keys}
        key = canonical_json(read)
        if key not in self._checked:
            try:
                self._check(scenario)
                self._checked[key] = None
            except ScenarioError as exc:
                self._checked[key] = (exc.field, exc.reason)
        failed = self._checked[key]
        if failed is not None:
            raise ScenarioError(*failed)
        return scenario


@dataclass
class CampaignReport:
    """What :meth:`Campaign.run` did.

    Attributes
    ----------
    folder : pathlib.Path
        The run folder.
    total : int
        Distinct runs in the campaign.
    skipped : int
        Runs already in the folder and not run again.
    completed : int
        Runs completed by this call (including failed ones).
    failed : int
        Runs of the campaign whose row says ``ok = False`` (in the folder, after this call).
    missing : int
        Runs of the campaign still absent from the folder (non-zero only after an error).
    wall_s : float
        Duration of the call, s.
    cluster_s : float
        Part of ``wall_s`` spent starting or connecting to the cluster, s.
    workers : int
        Workers the campaign ran on (0 if nothing had to run).
    table : pyarrow.Table
        The campaign's rows, one per run, sorted by ``run_id``.
    """

    folder: Path
    total: int
    skipped: int
    completed: int
    failed: int
    missing: int
    wall_s: float
    cluster_s: float
    workers: int
    table: pa.Table = field(repr=False)


class Campaign:
    """A scenario and the per-run overrides of a set of runs.

    Parameters
    ----------
    scenario : Scenario, Scenario3D, str, pathlib.Path or None
        The base scenario: loaded (planar or 3D), a TOML path or built-in name, or ``None`` for
        the hallway.
    runs : iterable of mapping
        One dict of dotted-key overrides per run, e.g. ``{"sim.seed": 3}``; ``{}`` is the base
        scenario itself.
    traces : bool
        Rows also carry the body error traces (``trace.*`` columns).
    trace_dt : float
        Spacing of the trace samples, s.
    invalid : {"raise", "record"}
        What to do with overrides that do not give a valid scenario: raise the
        :class:`~reachbot.errors.ScenarioError`, or record the run as a row with status
        ``"invalid"`` and the error as its message.
    prepare : callable, optional
        ``prepare(overrides) -> (overrides, labels, error)``, applied to each run's overrides
        before they are resolved: the overrides to apply, values to show as ``param.<key>``
        columns that are not scenario keys (a sweep's ``layout.*`` keys, which
        :mod:`reachbot.campaign.layout` turns into ``robot.booms`` and ``start.grasp``), and
        ``None`` or why the run cannot be made (then treated like an invalid scenario).

    Raises
    ------
    reachbot.errors.ScenarioError
        If the base scenario is invalid, or a run's overrides are and ``invalid="raise"``.
    reachbot.errors.LimitError
        If there are more than :data:`reachbot.scenario.limits.MAX_CAMPAIGN_RUNS` runs.
    """

    def __init__(self, scenario: Scenario | str | Path | None, runs: Iterable[Mapping[str, Any]],
                 *, traces: bool = False, trace_dt: float = 0.1, invalid: str = "raise",
                 prepare: Callable[[dict], tuple[dict, dict, str | None]] | None = None):
        if invalid not in ("raise", "record"):
            raise ValueError(f"invalid must be 'raise' or 'record', got {invalid!r}")
        if not (isinstance(trace_dt, (int, float)) and math.isfinite(trace_dt) and trace_dt > 0):
            raise ValueError(f"trace_dt must be a positive number of seconds, got {trace_dt!r}")
        self.base = (scenario if isinstance(scenario, (Scenario, Scenario3D))
                     else load_scenario(scenario))
        self.traces = bool(traces)
        self.trace_dt = float(trace_dt)
        resolve = _Resolver(self.base)
        base_json = self.base.model_dump(mode="json")
        self.specs: list[Run] = []
        # bounded before any run is resolved (a generator is read one past the limit at most)
        if not hasattr(runs, "__len__"):
            runs = list(itertools.islice(runs, MAX_CAMPAIGN_RUNS + 1))
        check_count("runs", len(runs), MAX_CAMPAIGN_RUNS, "runs in the campaign")
        for overrides in runs:
            overrides = dict(overrides)
            tags: dict = {}
            try:
                if prepare is not None:
                    overrides, tags, problem = prepare(overrides)
                    if problem is not None:
                        raise ScenarioError("", problem)
                sc = resolve(overrides)
            except ScenarioError as exc:
                if invalid == "raise":
                    raise
                self.specs.append(Run(_invalid_id(base_json, {**overrides, **tags}), overrides,
                                      None, str(exc), tags))
                continue
            self.specs.append(Run(run_id(sc), overrides, sc.model_dump(mode="json"), None, tags))
        self.runs: dict[str, Run] = {}
        for spec in self.specs:
            self.runs.setdefault(spec.run_id, spec)
        self.param_keys = sorted({k for spec in self.specs for k in spec.overrides}
                                 | {k for spec in self.specs for k in spec.labels})

    def __len__(self) -> int:
        return len(self.runs)

    @property
    def run_ids(self) -> list[str]:
        """Distinct run ids, in the order of the runs given."""
        return list(self.runs)

    @property
    def outputs(self) -> dict:
        """What each row carries beyond the metrics (recorded in ``campaign.json``)."""
        return {"traces": self.traces, "trace_dt": self.trace_dt if self.traces else None}

    def params(self, spec: Run) -> dict:
        """``param.<key>`` cells of a run: the resolved value of every overridden key."""
        out = {}
        for key in self.param_keys:
            if key in spec.labels:
                out[f"param.{key}"] = param_value(spec.labels[key])
            elif spec.scenario is not None:
                out[f"param.{key}"] = param_value(get_path(spec.scenario, key))
            else:
                out[f"param.{key}"] = None
        out["overrides"] = canonical_json(_jsonable(spec.overrides))
        return out

    def table(self, folder: str | Path) -> pa.Table:
        """The campaign's rows found in a run folder, one per run present, sorted by run id.

        The ``param.*`` and ``overrides`` columns are those of this campaign.

        Parameters
        ----------
        folder : str or pathlib.Path

        Returns
        -------
        pyarrow.Table
        """
        stored = RunStore(folder).read()
        return self._own(stored)

    def _own(self, stored: pa.Table) -> pa.Table:
        if stored.num_rows == 0:
            return stored
        ids = stored.column("run_id").to_pylist()
        keep = [i for i, rid in enumerate(ids) if rid in self.runs]
        table = stored.take(pa.array(keep, pa.int64()))
        drop = [c for c in table.column_names if c.startswith("param.") or c == "overrides"]
        table = table.drop_columns(drop)
        cells = [self.params(self.runs[rid]) for rid in table.column("run_id").to_pylist()]
        names = [f"param.{k}" for k in self.param_keys] + ["overrides"]
        for j, name in enumerate(names):
            table = table.add_column(1 + j, name, _column([c[name] for c in cells], name))
        return table

    def run(self, folder: str | Path, *, workers: int | None = None, scheduler: str | None = None,
            client=None, progress: Callable[[int, int, int], None] | None = None,
            batch_size: int | None = None, compact: bool = True,
            part_seconds: float = PART_SECONDS) -> CampaignReport:
        """Run every run not yet in ``folder`` and return the campaign's rows.

        Parameters
        ----------
        folder : str or pathlib.Path
            The run folder; created (with the marker ``.reachbot.json``) if needed, or an
            empty folder, or a study folder written before. Rows go to
            ``folder/runs/part-*.parquet``. A folder this call created is removed again if the
            call fails (or is interrupted) before any run is stored.
        workers : int, optional
            Size of the local cluster (default: one process per core, one thread each).
        scheduler : str, optional
            Address of an existing Dask scheduler (``tcp://host:port``), or the path of a
            scheduler file; the local cluster is not started.
        client : distributed.Client, optional
            An existing client to use (it is not closed).
        progress : callable, optional
            ``progress(done, total, failed)``, called once at the start (``done`` counts the
            runs already in the folder) and after every completed task.
        batch_size : int, optional
            Runs per Dask task. By default it adapts to the measured run time so that a task
            takes about half a second (single runs for runs that long).
        compact : bool
            Merge the parts into one when every run is present.
        part_seconds : float
            Returned rows are written as a part once this many seconds have passed since the
            last part (and at the end, also when interrupted); 0 writes each task's rows at
            once. Default :data:`PART_SECONDS`.

        Returns
        -------
        CampaignReport

        Raises
        ------
        CampaignError
            If the scheduler cannot be reached, it has no workers, or the folder holds a campaign
            written with other outputs.
        reachbot.errors.OutputError
            If ``folder`` is a file, a symbolic link, a folder with other files, or cannot be
            written (see :mod:`reachbot.outputs`).
        """
        store = RunStore(folder)
        fresh = store.prepare(self.outputs, base=self.base.model_dump(mode="json",
                                                                      exclude_none=True))
        try:
            return self._run(store, workers, scheduler, client, progress, batch_size, compact,
                             part_seconds)
        except BaseException:
            if fresh and store.part_count() == 0:
                store.discard()
            raise

    def _run(self, store, workers, scheduler, client, progress, batch_size, compact,
             part_seconds=PART_SECONDS):
        started = time.perf_counter()
        present = store.finished_ids()
        todo = [rid for rid in self.runs if rid not in present]
        invalid = [rid for rid in todo if self.runs[rid].scenario is None]
        if invalid:
            store.write([{**error_row("invalid", self.runs[rid].error), "run_id": rid,
                          "wall_s": 0.0, **self.params(self.runs[rid])} for rid in invalid])
        todo = [rid for rid in todo if self.runs[rid].scenario is not None]
        total = len(self.runs)
        skipped = total - len(todo) - len(invalid)
        failed_before = self._count_failed(store, present)
        done, failed = total - len(todo), failed_before + len(invalid)
        if progress is not None:
            progress(done, total, failed)
        cluster_s, n_workers = 0.0, 0
        if todo:
            t0 = time.perf_counter()
            if client is None and scheduler is None:
                # the local workers are forked from this process: load the loop here, once
                warm(self.runs[rid].scenario for rid in todo)
            with open_client(workers=workers, scheduler=scheduler, client=client) as cl:
                cluster_s = time.perf_counter() - t0
                n_workers = _worker_count(cl)
                pending: list = []  # rows not yet in a part: at most PART_SECONDS of them
                written = time.monotonic()
                try:
                    for rows in self._execute(cl, todo, batch_size):
                        for row in rows:
                            row.update(self.params(self.runs[row["run_id"]]))
                        pending.extend(rows)
                        if time.monotonic() - written >= part_seconds:
                            store.write(pending)
                            pending, written = [], time.monotonic()
                        done += len(rows)
                        failed += sum(not r["ok"] for r in rows)
                        if progress is not None:
                            progress(done, total, failed)
                finally:  # also on Ctrl-C or a lost cluster: what came back is kept
                    store.write(pending)
        stored = store.read()
        table = self._own(stored)
        missing = total - table.num_rows
        if compact and missing == 0 and store.part_count() > 1:
            store.compact(stored)
        failed = sum(not ok for ok in table.column("ok").to_pylist()) if table.num_rows else 0
        return CampaignReport(folder=store.folder, total=total, skipped=skipped,
                              completed=len(todo) + len(invalid), failed=failed, missing=missing,
                              wall_s=time.perf_counter() - started, cluster_s=cluster_s,
                              workers=n_workers, table=table)

    def _count_failed(self, store, present) -> int:
        if not present:
            return 0
        ids = [rid for rid in self.runs if rid in present]
        return sum(1 for rid in ids if not store.ok.get(rid, True))

    def _execute(self, client, todo: Sequence[str], batch_size: int | None):
        """Submit the runs in a sliding window of tasks; yield each task's rows as it completes.

        Without ``batch_size``, the first tasks hold one run each; then a task holds about
        :data:`TASK_SECONDS` of runs at their measured mean (at most :data:`MAX_BATCH`), and at
        most an equal share of what is left among twice the workers, so that the workers finish
        together."""
        from distributed import as_completed

        queue = list(todo)
        queue.reverse()  # pop() from the end keeps the campaign's order
        in_flight: dict = {}
        mean_run = None
        workers = max(_worker_count(client), 1)
        last_check = time.monotonic()
        window = 2 * workers
        ac = as_completed()
        opts = {"traces": self.traces, "trace_dt": self.trace_dt}

        def submit() -> None:
            if batch_size is not None:
                n = batch_size
            elif mean_run is None:
                n = 1
            else:
                n = int(min(MAX_BATCH, max(1, TASK_SECONDS / max(mean_run, 1e-6))))
                n = min(n, max(1, math.ceil(len(queue) / (2 * workers))))
            items = [queue.pop() for _ in range(min(n, len(queue)))]
            payload = [(rid, self.runs[rid].scenario) for rid in items]
            fut = client.submit(run_batch, payload, pure=False, key=f"reachbot-run-{items[0][:12]}-"
                                f"{os.urandom(4).hex()}", **opts)
            in_flight[fut] = items
            ac.add(fut)

        try:
            while queue and len(in_flight) < window:
                submit()
            for fut in ac:
                items = in_flight.pop(fut)
                try:
                    rows = fut.result()
                except Exception as exc:  # noqa: BLE001 - KilledWorker, lost connection ...
                    text = " ".join(str(exc).split())
                    rows = [{**error_row("lost", f"{type(exc).__name__}: {text}"), "run_id": rid,
                             "wall_s": 0.0} for rid in items]
                else:
                    times = [r["wall_s"] for r in rows]
                    batch_mean = sum(times) / max(len(times), 1)
                    mean_run = batch_mean if mean_run is None else 0.7 * mean_run + 0.3 * batch_mean
                yield rows
                if time.monotonic() - last_check > 2.0:
                    workers = max(_worker_count(client), 1)
                    window = 2 * workers
                    last_check = time.monotonic()
                while queue and len(in_flight) < window:
                    submit()
        finally:
            if in_flight:
                client.cancel(list(in_flight), force=True)


def default_workers() -> int:
    """One worker per core available to this process."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def _worker_count(client) -> int:
    try:
        return len(client.scheduler_info(n_workers=-1)["workers"])
    except TypeError:  # older distributed
        return len(client.scheduler_info()["workers"])


@contextmanager
def open_client(workers: int | None = None, scheduler: str | None = None, client=None,
                timeout: float = 15.0):
    """A Dask client: the given one, one connected to ``scheduler``, or a new local cluster.

    Parameters
    ----------
    workers : int, optional
        Processes of the local cluster (default :func:`default_workers`), one thread each.
    scheduler : str, optional
        ``tcp://host:port`` of a running scheduler, or the path of its scheduler file.
    client : distributed.Client, optional
        Used as it is and left open.
    timeout : float
        Seconds to wait for the scheduler and for its first worker.

    Yields
    ------
    distributed.Client

    Raises
    ------
    CampaignError
        If the scheduler cannot be reached or has no worker within ``timeout``.
    """
    from distributed import Client, LocalCluster

    if client is not None:
        yield client
        return
    if scheduler is not None:
        if workers is not None:
            raise CampaignError("give either the number of local workers or a scheduler, not both")
        try:
            if Path(scheduler).is_file():
                cl = Client(scheduler_file=str(scheduler), timeout=timeout)
            else:
                cl = Client(scheduler, timeout=timeout)
        except (OSError, TimeoutError, ValueError) as exc:
            text = " ".join(str(exc).split())
            raise CampaignError(f"cannot connect to the Dask scheduler at {scheduler}: {text}") from None
        try:
            try:
                cl.wait_for_workers(1, timeout=timeout)
            except (TimeoutError, OSError):
                raise CampaignError(f"the Dask scheduler at {scheduler} has no workers "
                                    f"(waited {timeout:g} s)") from None
            yield cl
        finally:
            cl.close()
        return
    n = default_workers() if workers is None else int(workers)
    if n < 1:
        raise CampaignError(f"the number of workers must be at least 1, got {n}")
    if getattr(multiprocessing.current_process(), "_inheriting", False):
        raise CampaignError(_MAIN_GUARD)
    import dask

    preload = [*dask.config.get("distributed.worker.preload", []), _PRELOAD]
    # for the cluster's lifetime: a worker that dies is started again the same way
    with dask.config.set({"distributed.worker.multiprocessing-method": START_METHOD,
                          "distributed.worker.preload": preload, **LOCAL_CLUSTER_CONFIG}):
        try:
            with _workers_ignore_sigint():
                cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                       dashboard_address="127.0.0.1:0",
                                       silence_logs=logging.CRITICAL)
        except RuntimeError as exc:
            raise CampaignError(f"cannot start {n} local Dask workers ({exc}); "
                                f"{_MAIN_GUARD}") from exc
        try:
            cl = Client(cluster)
            try:
                yield cl
            finally:
                cl.close()
        finally:
            cluster.close()


@contextmanager
def _workers_ignore_sigint():
    """Start worker processes with SIGINT ignored (an ignored signal stays ignored across exec).

    Ctrl-C in a terminal interrupts the whole process group; the client alone should handle it
    (stop submitting, keep what is written, shut the cluster down) instead of every worker
    printing its own traceback.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.getsignal(signal.SIGINT)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous if previous is not None else signal.SIG_DFL)


def _column(values: list, name: str) -> pa.Array:
    if name in TRACE_COLUMNS:
        return pa.array([None if v is None else np.asarray(v, np.float32) for v in values],
                        type=pa.list_(pa.float32()))
    if all(v is None for v in values):
        return pa.nulls(len(values))
    return pa.array(values)


def rows_to_table(rows: Sequence[Mapping]) -> pa.Table:
    """Rows (dicts) to a table: ``run_id`` first, then the columns in order of appearance."""
    names: dict[str, None] = {"run_id": None}
    for row in rows:
        for key in row:
            names.setdefault(key, None)
    return pa.table({name: _column([row.get(name) for row in rows], name) for name in names})


class RunStore:
    """The Parquet dataset of a run folder: ``<folder>/runs/part-*.parquet``.

    Parameters
    ----------
    folder : str or pathlib.Path
        The run folder.
    """

    def __init__(self, folder: str | Path):
        self.folder = Path(folder)
        self.parts = self.folder / PARTS
        self._counter = 0
        self._fresh = False
        self._created: list[Path] = []
        #: The tables of the parts this store wrote, by path: read back from memory, not disk.
        self._written: dict[Path, pa.Table] = {}
        #: ``run_id -> ok`` of the rows last read by :meth:`finished_ids`.
        self.ok: dict[str, bool] = {}

    def prepare(self, outputs: dict, base: dict | None = None) -> bool:
        """Check the place, create and mark the folder, remove temporary files of an
        interrupted write, check and write ``campaign.json``.

        ``base`` is the campaign's resolved base scenario (``model_dump(mode="json",
        exclude_none=True)``), kept in ``campaign.json`` as ``base_scenario`` so that any run
        can be rebuilt from it and its row's ``overrides`` (:mod:`reachbot.replay.study`).

        Returns
        -------
        bool
            Whether the folder was new or empty (then :meth:`discard` can undo this call).

        Raises
        ------
        CampaignError
            If the folder holds runs written with different outputs (traces).
        reachbot.errors.OutputError
            If the place cannot hold a study folder (see :func:`reachbot.outputs.check_folder`).
        """
        from reachbot.outputs import prepare_folder

        try:
            with os.scandir(self.folder) as entries:
                fresh = not any(True for _ in entries)
        except OSError:
            fresh = True
        _, created = prepare_folder(self.folder, "study", field="out")
        self._created = created if fresh else []
        self._fresh = fresh
        try:
            self._prepare(outputs, base)
        except BaseException:
            self.discard()
            raise
        return fresh

    def discard(self) -> None:
        """Undo :meth:`prepare` on a folder that was new or empty and got no run: remove what
        it wrote and the folders it created."""
        from reachbot.outputs import MARKER, remove_created

        if not getattr(self, "_fresh", False) or self.part_count():
            return
        (self.folder / MANIFEST).unlink(missing_ok=True)
        try:
            self.parts.rmdir()
        except OSError:
            pass
        try:
            if os.listdir(self.folder) == [MARKER]:
                (self.folder / MARKER).unlink()
        except OSError:
            pass
        remove_created(self._created)

    def _prepare(self, outputs: dict, base: dict | None = None) -> None:
        self.parts.mkdir(parents=True, exist_ok=True)
        for tmp in self.parts.glob(".part-*.tmp"):
            tmp.unlink(missing_ok=True)
        manifest = self.folder / MANIFEST
        want = {"format": FORMAT, "outputs": outputs}
        if manifest.exists():
            from reachbot.scenario.loader import parse_json, read_text

            def refuse(field, reason):
                return CampaignError(f"{manifest} cannot be read: {reason}; use another run "
                                     "folder")

            try:  # bounded and regular files only, as every run folder is read
                have = parse_json(read_text(manifest, "campaign manifest", refuse), "", refuse,
                                  "campaign manifest")
                if not isinstance(have, dict):
                    raise refuse("", "not a JSON object")
            except CampaignError:
                if self.part_count():  # runs whose outputs cannot be checked: never mixed
                    raise
                have = None            # a folder without runs: the manifest is written anew
            if have is not None and self.part_count() and (
                    have.get("format") != FORMAT or have.get("outputs") != outputs):
                    raise CampaignError(
                        f"{self.folder} holds runs written with {have.get('outputs')}, not "
                        f"{outputs}; use another run folder")
        import reachbot

        want["reachbot"] = reachbot.__version__
        if base is not None:
            want[BASE_KEY] = base
        from reachbot.outputs import json_text

        _atomic_write_text(manifest, json_text(want, indent=2) + "\n")

    def part_files(self) -> list[Path]:
        """The complete part files, oldest first."""
        if not self.parts.is_dir():
            return []
        return sorted(self.parts.glob("part-*.parquet"))

    def part_count(self) -> int:
        return len(self.part_files())

    def write(self, rows: Sequence[Mapping]) -> Path | None:
        """Write rows as a new part, atomically (temporary file, then rename)."""
        if not rows:
            return None
        self.parts.mkdir(parents=True, exist_ok=True)
        self._counter += 1
        name = f"part-{time.time_ns():020d}-{os.getpid()}-{self._counter:06d}.parquet"
        path = self.parts / name
        tmp = self.parts / f".{name}.tmp"
        table = rows_to_table(rows)
        write_parquet(table, tmp)
        os.replace(tmp, path)
        self._written[path] = table
        return path

    def _read_parts(self, columns=None) -> pa.Table | None:
        """The complete parts as one table; a part this store wrote is taken from memory (what
        was written; Parquet gives it back the same)."""
        tables = []
        for path in self.part_files():
            if path in self._written:
                table = self._written[path]
                tables.append(table if columns is None else table.select(
                    [c for c in columns if c in table.column_names]))
                continue
            try:
                tables.append(pq.read_table(path, columns=columns))
            except (OSError, pa.ArrowInvalid) as exc:  # a damaged part: its runs are re-run
                log.warning("skipping unreadable part %s: %s", path, exc)
        if not tables:
            return None
        return pa.concat_tables(tables, promote_options="permissive")

    def finished_ids(self) -> set[str]:
        """Run ids with a row that need not run again (any status but ``error`` or ``lost``)."""
        table = self._read_parts(columns=["run_id", "status", "ok"])
        self.ok = {}
        if table is None:
            return set()
        done = set()
        for rid, status, ok in zip(table.column("run_id").to_pylist(),
                                   table.column("status").to_pylist(),
                                   table.column("ok").to_pylist()):
            if status not in RETRYABLE:
                done.add(rid)
                self.ok[rid] = bool(ok)
        return done

    def read(self) -> pa.Table:
        """Every stored run once (a finished row before a retryable one, the newest among
        equals), sorted by ``run_id``.

        Returns
        -------
        pyarrow.Table
            Empty (no columns) when nothing is stored.
        """
        table = self._read_parts()
        if table is None:
            return pa.table({})
        ids = table.column("run_id").to_pylist()
        status = table.column("status").to_pylist()
        best: dict[str, int] = {}
        for i, (rid, st) in enumerate(zip(ids, status)):
            j = best.get(rid)
            if j is None or not (st in RETRYABLE and status[j] not in RETRYABLE):
                best[rid] = i
        order = [best[rid] for rid in sorted(best)]
        return table.take(pa.array(order, pa.int64()))

    def compact(self, table: pa.Table | None = None) -> None:
        """Merge every part into one (the old parts are removed after the new one is in place)."""
        old = self.part_files()
        if table is None:
            table = self.read()
        if table.num_rows == 0:
            return
        self._counter += 1
        name = f"part-{time.time_ns():020d}-{os.getpid()}-{self._counter:06d}.parquet"
        tmp = self.parts / f".{name}.tmp"
        write_parquet(table, tmp)
        os.replace(tmp, self.parts / name)
        for path in old:
            path.unlink(missing_ok=True)
            self._written.pop(path, None)


def write_parquet(table: pa.Table, path: Path) -> None:
    """Write a table of campaign rows as Parquet (zstd), dictionary-encoding only the columns
    whose values repeat (text, integers, flags), not the float columns and the float traces.

    A dictionary of the distinct values of a float trace is as large as the trace and costs most
    of the write: a part of five hallway rows with traces took 67 ms with every column
    dictionary-encoded and a third of that without the traces' dictionaries, on the client,
    between the workers' results. The values read back are the same.
    """
    def repeats(dtype) -> bool:
        while pa.types.is_list(dtype) or pa.types.is_large_list(dtype):
            dtype = dtype.value_type
        return not pa.types.is_floating(dtype)

    pq.write_table(table, path, compression="zstd",
                   use_dictionary=[f.name for f in table.schema if repeats(f.type)])


def _atomic_write_text(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def drop_nondeterministic(table: pa.Table) -> pa.Table:
    """The table without the columns that change between executions (``wall_s``)."""
    return table.drop_columns([c for c in NONDETERMINISTIC if c in table.column_names])


__all__ = ["Campaign", "CampaignError", "CampaignReport", "Run", "RunStore", "canonical_json",
           "default_workers", "drop_nondeterministic", "get_path", "open_client", "param_value",
           "rows_to_table", "run_id"]
