"""Replays of the runs of a study folder (``reachbot study ...``).

A study folder keeps one row per run (``runs/part-*.parquet``: ``run_id``, ``ok``, ``status``,
``param.*`` and ``overrides`` as canonical JSON) and ``campaign.json``, which holds the resolved
base scenario (``base_scenario``) since this module exists. No trajectory is stored, so a run is
simulated again when it is picked: base scenario + the row's overrides
(:meth:`~reachbot.scenario.schema.Scenario.with_overrides`), checked against the row's run id
(the same resolved scenario, so the same run), then :func:`reachbot.simulate` (about a second
for a short scenario) into a temporary run folder read back by
:func:`~reachbot.replay.scene.load_scene`, so the scene is exactly that of a run folder.

``campaign.json`` and each run's overrides are read as the files of a run folder are
(:func:`reachbot.scenario.loader.read_text` and :func:`~reachbot.scenario.loader.parse_json`: a
regular file of at most 1 MiB opened without blocking, JSON without NaN or infinity, integers
within 64 bits, nesting within the scenario limit). The manifests reachbot writes are some 8 kB;
a base scenario at every size limit of the schema (1,000 waypoints, anchors with strengths and
walls, 16 booms) some 0.7 MB.

Every problem is an :class:`~reachbot.errors.InputError` with a one-line reason: a study folder
written by an older version (no base scenario), a ``campaign.json`` that is missing, special,
too large or not bounded JSON, an unknown or ambiguous run id, a run whose overrides did not
give a valid scenario.
"""

from __future__ import annotations

import json
import math
import shutil
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path

from reachbot.errors import InputError


@dataclass(frozen=True)
class StudyRun:
    """One row of a study's table.

    Attributes
    ----------
    run_id : str
    ok : bool
    status : str
    params : dict
        ``param.<key>`` cells without the prefix.
    overrides : dict
    label : str
        For a picker: the parameters, ok status and the run id's first 12 digits.
    """

    run_id: str
    ok: bool
    status: str
    params: dict
    overrides: dict
    label: str


def is_study_folder(path) -> bool:
    """Whether ``path`` is a study folder (``campaign.json`` and its ``runs/``).

    A file or a run folder (what a replay is most often given; a study writes its runs below
    its root, never in it) is answered without importing the campaign engine (about half a
    second of a replay's start-up)."""
    from reachbot.replay.scene import is_run_folder

    p = Path(path)
    if not p.is_dir() or is_run_folder(p):
        return False
    from reachbot.campaign.engine import MANIFEST, PARTS

    return (p / MANIFEST).is_file() and (p / PARTS).is_dir()


def _cell(v) -> str:
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, list):
        return "[" + ", ".join(_cell(x) for x in v) + "]"
    return str(v)


def _sort_key(run: StudyRun):
    key = []
    for v in run.params.values():
        if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
            key.append((0, float(v), ""))
        else:
            key.append((1, 0.0, _cell(v)))
    return (tuple(key), run.run_id)


def _refuse(_field, reason):
    return InputError("STUDY", reason)


def study_runs(folder) -> list[StudyRun]:
    """The runs of a study folder, ordered by their parameters.

    Raises
    ------
    reachbot.errors.InputError
        If the folder holds no readable run.
    """
    from reachbot.campaign.engine import RunStore
    from reachbot.scenario.loader import parse_json

    folder = Path(folder)
    table = RunStore(folder).read()
    if table.num_rows == 0 or "run_id" not in table.column_names:
        raise InputError("STUDY", f"{folder} is a study folder without any readable run")
    data = table.to_pydict()
    names = [c for c in table.column_names if c.startswith("param.")]
    out = []
    for i, rid in enumerate(data["run_id"]):
        params = {c[len("param."):]: data[c][i] for c in names}
        try:
            cell = data["overrides"][i] if "overrides" in data else "{}"
            overrides = parse_json(cell, "", _refuse, "overrides") if isinstance(cell, str) \
                else None
        except InputError:
            overrides = None
        ok = bool(data["ok"][i]) if "ok" in data else False
        status = str(data["status"][i]) if "status" in data else "unknown"
        what = ", ".join(f"{k}={_cell(v)}" for k, v in params.items()) or "base scenario"
        label = f"{what} - {'ok' if ok else status} - {rid[:12]}"
        out.append(StudyRun(rid, ok, status, params, overrides, label))
    return sorted(out, key=_sort_key)


def _short(ids, n=5) -> str:
    shown = ", ".join(r[:12] for r in ids[:n])
    return shown + (f", ... ({len(ids)} runs)" if len(ids) > n else "")


def base_scenario(folder, runs: list[StudyRun] | None = None):
    """The resolved base scenario recorded in the study folder's ``campaign.json``.

    Raises
    ------
    reachbot.errors.InputError
        If the study was written by an older version (no base scenario): the reason names its
        runs and their overrides so that one can be run again with ``reachbot run``.
    """
    from pydantic import ValidationError

    from reachbot.campaign.engine import BASE_KEY, MANIFEST
    from reachbot.scenario.schema import Scenario
    from reachbot.scenario.dimension import dimension_of
    from reachbot.scenario.spatial import Scenario3D

    from reachbot.scenario.loader import parse_json, read_text

    folder = Path(folder)
    path = folder / MANIFEST
    manifest = parse_json(read_text(path, "campaign manifest", _refuse), f" in {path}", _refuse,
                          "campaign manifest")
    base = manifest.get(BASE_KEY) if isinstance(manifest, dict) else None
    if not isinstance(base, dict):
        runs = study_runs(folder) if runs is None else runs
        listed = "; ".join(f"{r.run_id[:12]} ({json.dumps(r.overrides)})" for r in runs[:5])
        more = f"; ... ({len(runs)} runs)" if len(runs) > 5 else ""
        raise InputError("STUDY", f"{folder} was written by an older reachbot that did not keep "
                         "the base scenario, so its runs cannot be rebuilt; re-run the study, or "
                         f"one run with reachbot run and its overrides: {listed}{more}")
    try:  # a 3D study's base scenario says dimension = 3
        return (Scenario3D if dimension_of(base) == 3 else Scenario).model_validate(base)
    except (ValidationError, ValueError) as exc:
        text = " ".join(str(exc).split())[:200]
        raise InputError("STUDY", f"{folder / MANIFEST}: the base scenario is malformed "
                         f"({text})") from None


def pick(runs: list[StudyRun], run_id: str, folder="STUDY") -> StudyRun:
    """The run whose id is ``run_id`` or starts with it (at least 4 digits)."""
    key = str(run_id).strip().lower()
    hits = [r for r in runs if r.run_id == key] or (
        [r for r in runs if r.run_id.startswith(key)] if len(key) >= 4 else [])
    if len(hits) == 1:
        return hits[0]
    if len(hits) > 1:
        raise InputError("--run", f"{run_id!r} is the start of {len(hits)} run ids of {folder} "
                         f"({_short([r.run_id for r in hits])}); give more digits")
    raise InputError("--run", f"{run_id!r} is not a run of {folder}; its runs: "
                     f"{_short([r.run_id for r in runs])}")


def choose_hint(folder, runs: list[StudyRun]) -> str:
    """One line: the study's runs and how to choose one."""
    first = next((r for r in runs if r.status != "invalid"), runs[0])
    return (f"{folder} is a study folder of {len(runs)} runs: choose one with --run RUN_ID "
            f"(e.g. --run {first.run_id[:12]}; runs: {_short([r.run_id for r in runs])}; "
            f"reachbot view {folder} lists them with their parameters)")


def rebuild(folder, run: StudyRun, base=None):
    """The resolved scenario of a run: base scenario + its overrides, checked against its id.

    Raises
    ------
    reachbot.errors.InputError
        If the run did not give a valid scenario, or the rebuilt scenario is another run (the
        folder holds runs of another base scenario than the one recorded).
    """
    from reachbot.campaign.engine import run_id
    from reachbot.errors import ScenarioError

    base = base_scenario(folder) if base is None else base
    if run.status == "invalid" or run.overrides is None:
        raise InputError("--run", f"run {run.run_id[:12]} of {folder} has no valid scenario "
                         "(its overrides were refused), so it cannot be replayed")
    try:
        sc = base.with_overrides(**run.overrides)
    except ScenarioError as exc:
        raise InputError("--run", f"run {run.run_id[:12]} of {folder}: its overrides do not "
                         f"give a valid scenario ({exc})") from None
    if run_id(sc) != run.run_id:
        raise InputError("--run", f"run {run.run_id[:12]} of {folder} was not made from the "
                         "base scenario recorded in campaign.json (the folder holds runs of "
                         "another study); re-run the study into a new folder")
    return sc


def simulate_run(folder, run: StudyRun | str, base=None):
    """Simulate one run of a study again: a :class:`reachbot.api.SimulationResult`."""
    import reachbot

    folder = Path(folder)
    if isinstance(run, str):
        run = pick(study_runs(folder), run, folder)
    return reachbot.simulate(rebuild(folder, run, base))


def study_scene(folder, run: StudyRun | str, base=None):
    """The :class:`~reachbot.replay.scene.Scene` of one run of a study, simulated again and
    read back from a temporary run folder (removed afterwards).

    Parameters
    ----------
    folder : str or pathlib.Path
        The study folder.
    run : StudyRun or str
        The run, or its id (or the id's first digits, at least 4).
    base : Scenario, optional
        The base scenario, if already read (:func:`base_scenario`).
    """
    from reachbot.replay.scene import load_scene

    folder = Path(folder)
    if isinstance(run, str):
        run = pick(study_runs(folder), run, folder)
    result = simulate_run(folder, run, base)
    tmp = Path(tempfile.mkdtemp(prefix="reachbot-study-run-"))
    try:
        out = result.save(tmp / "run", figures=False)
        scene = load_scene(out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return replace(scene, source=f"{folder} (run {run.run_id[:12]})")


__all__ = ["StudyRun", "base_scenario", "choose_hint", "is_study_folder", "pick", "rebuild",
           "simulate_run", "study_runs", "study_scene"]
