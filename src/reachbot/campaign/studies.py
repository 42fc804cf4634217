"""The paper's robustness and design studies (Section 6B-C) as campaigns, and user sweeps.

Every study runs a :class:`reachbot.campaign.engine.Campaign` into a run folder and returns a
result object (a dataclass) with

- ``table``: the campaign's rows (:class:`pyarrow.Table`, one per run, sorted by ``run_id``;
  columns in :mod:`reachbot.campaign.rows`),
- ``summary()``: the study's numbers as plain data, beside the paper's,
- ``summary_markdown()``: the same as a Markdown report,
- ``plot(kind)`` / ``figures()``: the figures (:class:`matplotlib.figure.Figure`),
- ``save(folder)``: ``summary.md``, ``summary.json`` and one PNG per figure.

Studies
-------
:func:`model_error_study`
    True body mass and inertia at 70 %, 100 % and 200 % of the modelled values (the controller
    keeps the modelled ones), over the whole traversal; the first body-movement stage is cut out
    of the same runs. Paper: Figure model_error.
:func:`noise_study`
    Zero-mean Gaussian process noise of standard deviation sigma (N on the prismatic, N m on the
    revolute joints, drawn afresh each step) on every applied effort, over many seeds, plus the
    noise-free run. Paper: Figure noise ("at most 20 cm ... averaging less than 5 cm").
:func:`mass_trade_study`
    Body mass over a grid (10 to 100 kg) for four step movements from the scenario's start stance
    with the actuator limits fixed. Paper: Figure trade_study (fastest near 30 kg, limits slow it
    from about 60 kg).
:func:`sweep_study`
    Any grid or random sample over scenario keys (:mod:`reachbot.campaign.sweep`), and for a 3D
    robot over the number and placement of its booms (:mod:`reachbot.campaign.layout`).

Every study takes a planar or a 3D scenario (:class:`reachbot.scenario.spatial.Scenario3D`). A
3D study's rows carry the 3D columns (:mod:`reachbot.campaign.rows`, "3D runs"): its tables and
figures show the position error in x, y and z and the attitude error's rotation angle where a
planar one shows x, y and the heading; ``summary.json`` says ``"dimension": 3``. The mass trade
study moves a 3D body in x, y and z and turns it about z (:data:`MOVEMENTS`).
"""

from __future__ import annotations

import json
import math
import tempfile
import threading
from dataclasses import dataclass, field
from importlib import import_module
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pyarrow as pa

from reachbot.campaign.engine import Campaign, CampaignReport
from reachbot.campaign.sweep import SweepConfig, check_keys, check_metric, load_sweep
from reachbot.console import counted
from reachbot.errors import ScenarioError
from reachbot.scenario.limits import MAX_CAMPAIGN_RUNS, check_count
from reachbot.scenario.loader import load_scenario
from reachbot.scenario.schema import Scenario
from reachbot.scenario.spatial import Scenario3D

#: The paper's numbers (Schneider et al. 2022, Section 6B-C) that the studies report beside ours.
PAPER = {
    "model_error_scales": [0.7, 2.0],
    "noise_sigma": 0.05,
    "noise_max_deviation_m": 0.20,
    "noise_mean_deviation_m": 0.05,
    "trade_masses_kg": [10.0, 100.0],
    "trade_fastest_kg": 30.0,
    "trade_limits_slow_kg": 60.0,
    "force_limit_N": 5.0,
    "torque_limit_Nm": 2.5,
}

#: The step movements of the mass trade study from the start pose, by dimension. In the plane
#: ``(dx, dy, dphi)`` in m, m and rad: a move along the hallway, a move across it, a turn on the
#: spot and a diagonal. In 3D ``(dx, dy, dz, rx, ry, rz)``: a translation (m) and a rotation
#: vector (rad), both in the world frame, with a vertical move added.
MOVEMENTS = {2: {
    "+x 0.5 m": (0.5, 0.0, 0.0),
    "+y 0.3 m": (0.0, 0.3, 0.0),
    "rotation +0.2 rad": (0.0, 0.0, 0.2),
    "diagonal +0.35/+0.35 m": (0.35, 0.35, 0.0),
}, 3: {
    "+x 0.5 m": (0.5, 0.0, 0.0, 0.0, 0.0, 0.0),
    "+y 0.3 m": (0.0, 0.3, 0.0, 0.0, 0.0, 0.0),
    "+z 0.3 m": (0.0, 0.0, 0.3, 0.0, 0.0, 0.0),
    "rotation +0.2 rad about z": (0.0, 0.0, 0.0, 0.0, 0.0, 0.2),
    "diagonal +0.35/+0.35 m": (0.35, 0.35, 0.0, 0.0, 0.0, 0.0),
}}
#: Default mass grid of the trade study, kg.
MASSES = tuple(float(m) for m in range(10, 101, 10))
#: Planner spacing used for step movements: longer than any step, so the target jumps at once.
STEP_SPACING = 10.0


# --- helpers ------------------------------------------------------------------------------------

def _base(scenario) -> Scenario | Scenario3D:
    """A loaded scenario (planar or 3D) as it is, or the scenario a path or name gives."""
    return scenario if isinstance(scenario, (Scenario, Scenario3D)) else load_scenario(scenario)


#: Trace keys (``trace.body_e<key>``) of the error panels, planar and 3D.
_KEYS2 = ("x", "y", "phi")
_KEYS3 = ("x", "y", "z", "att")


def column(table: pa.Table, name: str) -> np.ndarray:
    """A numeric column as float64 with NaN for missing values (all NaN if absent)."""
    if name not in table.column_names:
        return np.full(table.num_rows, np.nan)
    values = table.column(name).to_pylist()
    return np.array([np.nan if v is None else float(v) for v in values], float)


def distribution(values) -> dict:
    """``n``, ``median``, ``p95`` (95th percentile) and ``worst`` (largest) of the finite values;
    ``None`` entries when there are none."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return {"n": 0, "median": None, "p95": None, "worst": None}
    return {"n": int(v.size), "median": float(np.median(v)), "p95": float(np.percentile(v, 95)),
            "worst": float(v.max())}


def _fmt(value, scale: float = 1.0, digits: int = 2) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    return f"{value * scale:.{digits}f}"


def _md_table(header: list[str], rows: list[list[str]], align: str | None = None) -> str:
    """A Markdown (GitHub) table: ``header`` cells, one delimiter cell per column aligned by
    ``align`` (``"l"`` or ``"r"`` per column; default the first left, the rest right) and the
    ``rows``.

    Raises
    ------
    ValueError
        If ``align`` or a row has another number of cells than ``header``.
    """
    align = align or "l" + "r" * (len(header) - 1)
    bad = [len(r) for r in rows if len(r) != len(header)]
    if len(align) != len(header) or bad:
        raise ValueError(f"a table of {len(header)} columns given {len(align)} alignments and "
                         f"rows of {sorted(set(bad))} cells")
    sep = ["---:" if a == "r" else "---" for a in align]
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join(sep) + " |"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def _percent(scale: float) -> str:
    return f"{100 * scale:g} %"


def _float_list(values, what: str, positive: bool = True) -> list[float]:
    out = []
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
            raise TypeError(f"{what}: {v!r} is not a number")
        v = float(v)
        if not math.isfinite(v) or (positive and v <= 0):
            raise ValueError(f"{what}: {v!r} must be a finite{' positive' if positive else ''} "
                             "number")
        out.append(v)
    if not out:
        raise ValueError(f"{what}: needs at least one value")
    return out


def _run(campaign: Campaign, out, study: str, workers, scheduler, client, progress,
         batch_size, figures: bool = False) -> tuple[Path, CampaignReport]:
    """Run a study's campaign into its folder. With ``figures`` (the study will draw them), the
    plotting modules are imported in a background thread once the first task is back, while
    the workers run, instead of after the last run."""
    folder = Path(out) if out is not None else Path(tempfile.mkdtemp(prefix=f"reachbot-{study}-"))
    if figures:
        progress = _importing_plots(progress)
    report = campaign.run(folder, workers=workers, scheduler=scheduler, client=client,
                          progress=progress, batch_size=batch_size)
    return folder, report


def _importing_plots(progress):
    """``progress``, that also starts importing :mod:`reachbot.campaign.plots` (matplotlib) in a
    daemon thread on its second call: the first task's rows, so after a local cluster's workers
    were forked (they do not import it)."""
    calls = [0]

    def call(done: int, total: int, failed: int) -> None:
        calls[0] += 1
        if calls[0] == 2:
            threading.Thread(target=import_module, args=("reachbot.campaign.plots",),
                             daemon=True, name="reachbot-import-plots").start()
        if progress is not None:
            progress(done, total, failed)

    return call


def unsafe_runs(rows: "_Rows", ids) -> int:
    """How many of the runs ``ids`` were unsafe (the row's ``safety.unsafe``: least factor of
    safety below 1 or a grip slipped); a row without the column (a run of an older version, a
    run that produced no result) is not counted."""
    return sum(bool(rows.get(rid, "safety.unsafe")) for rid in ids)


class _Rows:
    """Row lookup by run id."""

    def __init__(self, table: pa.Table):
        self.table = table
        ids = table.column("run_id").to_pylist() if table.num_rows else []
        self.index = {rid: i for i, rid in enumerate(ids)}
        self.names = set(table.column_names)
        self._cache: dict[str, list] = {}

    def get(self, rid: str, name: str):
        if rid not in self.index or name not in self.names:
            return None
        if name not in self._cache:
            self._cache[name] = self.table.column(name).to_pylist()
        return self._cache[name][self.index[rid]]

    def num(self, rid: str, name: str) -> float:
        v = self.get(rid, name)
        return np.nan if v is None else float(v)

    def trace(self, rid: str, name: str) -> np.ndarray:
        v = self.get(rid, name)
        return np.empty(0) if v is None else np.asarray(v, float)


def _stack(vectors: list[np.ndarray]) -> np.ndarray:
    n = max((len(v) for v in vectors), default=0)
    out = np.full((len(vectors), n), np.nan)
    for i, v in enumerate(vectors):
        out[i, : len(v)] = v
    return out


def _stage_slice(rows: _Rows, rid: str, wp: int | None, keys=_KEYS2) -> dict | None:
    """Body error traces of one run cut to waypoint ``wp`` (from its start to its reach time, or
    the end of the run), with times relative to its start; ``keys`` of the traces
    (``trace.body_e<key>``)."""
    if wp is None:
        return None
    dt = rows.num(rid, "trace.dt")
    start = rows.num(rid, f"wp{wp}.start_time")
    if not (np.isfinite(dt) and np.isfinite(start)):
        return None
    end = rows.num(rid, f"wp{wp}.reach_time")
    if not np.isfinite(end):
        end = rows.num(rid, "sim_time")
    a = round(start / dt)
    b = round(end / dt) + 1
    out = {key: rows.trace(rid, f"trace.body_e{key}")[a:b] for key in keys}
    out["t"] = np.arange(len(out["x"])) * dt
    return out


def _error_norm(rows: _Rows, rid: str, dimension: int) -> np.ndarray:
    """Body position error norm trace of a run (NaN outside body movement)."""
    ex, ey = rows.trace(rid, "trace.body_ex"), rows.trace(rid, "trace.body_ey")
    if dimension != 3:
        return np.hypot(ex, ey)
    ez = rows.trace(rid, "trace.body_ez")
    return np.sqrt(ex * ex + ey * ey + ez * ez)


@dataclass
class StudyResult:
    """What every study returns (see the module docstring).

    Attributes
    ----------
    folder : pathlib.Path
        The run folder (Parquet dataset under ``runs/``; ``save`` adds the summary and figures).
    table : pyarrow.Table
        The campaign's rows.
    report : CampaignReport or None
        What the campaign run did.
    scenario : str
        Name of the base scenario.
    dimension : int
        2 for a planar scenario, 3 for a 3D one.
    """

    folder: Path
    table: pa.Table
    report: CampaignReport | None
    scenario: str
    dimension: int = 2

    #: Study name, as in ``reachbot study NAME``.
    name: ClassVar[str] = ""
    #: Figure kinds, the first being the default of :meth:`plot`; saved as ``<kind>.png``.
    FIGURES: ClassVar[tuple[str, ...]] = ()

    @property
    def failed(self) -> int:
        """Runs that did not reach every waypoint."""
        return int(sum(not ok for ok in self.table.column("ok").to_pylist())) \
            if self.table.num_rows else 0

    def summary(self) -> dict:
        """The study's numbers as plain (JSON-ready) data."""
        raise NotImplementedError

    def summary_markdown(self) -> str:
        """The study's report as Markdown (what ``summary.md`` holds)."""
        raise NotImplementedError

    def plot(self, kind: str | None = None):
        """Draw one of the study's figures.

        Parameters
        ----------
        kind : str, optional
            One of :attr:`FIGURES`; by default the first (the paper's figure).

        Returns
        -------
        matplotlib.figure.Figure
        """
        kind = kind or self.FIGURES[0]
        if kind not in self.FIGURES:
            raise ValueError(f"unknown figure {kind!r}; one of {', '.join(self.FIGURES)}")
        return getattr(self, f"_plot_{kind}")()

    def figures(self) -> dict:
        """Every figure of the study, by kind."""
        return {kind: self.plot(kind) for kind in self.FIGURES}

    def save(self, folder: str | Path | None = None, figures: bool = True) -> dict[str, Path]:
        """Write ``summary.md``, ``summary.json`` and the PNG figures.

        Parameters
        ----------
        folder : str or pathlib.Path, optional
            Default: the run folder.
        figures : bool
            Also write the figures.

        Returns
        -------
        dict of str to pathlib.Path
            The files written, by name.

        Raises
        ------
        reachbot.errors.OutputError
            If ``folder`` is not a study folder, a new or an empty one (see
            :mod:`reachbot.outputs`).
        """
        from reachbot.figures._style import save_figure
        from reachbot.outputs import json_text, prepare_folder

        folder = Path(folder) if folder is not None else self.folder
        prepare_folder(folder, "study", field="folder")  # a study folder, new or empty
        out = {}
        for name, text in (("summary.md", self.summary_markdown()),
                           ("summary.json", json_text(self.summary(), indent=2) + "\n")):
            tmp = folder / f".{name}.tmp"
            tmp.write_text(text)
            tmp.replace(folder / name)
            out[name] = folder / name
        if figures:
            for kind in self.FIGURES:
                path = folder / f"{kind}.png"
                save_figure(self.plot(kind), path)
                out[path.name] = path
        return out

    def _keys(self) -> tuple[str, ...]:
        return _KEYS3 if self.dimension == 3 else _KEYS2

    def _components(self):
        from reachbot.campaign.plots import COMPONENTS

        return COMPONENTS[self.dimension]

    def _tag(self, summary: dict) -> dict:
        """``summary`` with ``"dimension": 3`` after ``"study"`` for a 3D study (a planar
        summary is left as it was)."""
        if self.dimension != 3:
            return summary
        return {"study": summary["study"], "dimension": 3,
                **{k: v for k, v in summary.items() if k != "study"}}

    @property
    def unsafe(self) -> int:
        """Runs whose least factor of safety fell below 1 or whose grips slipped
        (:func:`unsafe_runs`)."""
        if not self.table.num_rows:
            return 0
        return unsafe_runs(_Rows(self.table), self.table.column("run_id").to_pylist())

    def _counts(self) -> str:
        r = self.report
        n = self.table.num_rows
        text = (f"{n} runs, {n - self.failed} finished, {self.failed} failed, {self.unsafe} "
                "unsafe (a boom's factor of safety below 1 or a grip slipped)")
        if r is not None and r.skipped:
            text += f" ({r.skipped} taken from an earlier run of this campaign)"
        return text


# --- model error --------------------------------------------------------------------------------

@dataclass
class ModelErrorStudy(StudyResult):
    """Result of :func:`model_error_study`.

    Attributes
    ----------
    scales : list of float
        True over modelled body mass (and inertia) of each run.
    ids : list of str
        Run id of each scale.
    first_body : int or None
        Number of the first body waypoint (the paper's "first body movement stage").
    waypoints : list of str
        What each waypoint is ("body" or "boom b -> anchor a").
    """

    scales: list = field(default_factory=list)
    ids: list = field(default_factory=list)
    first_body: int | None = None
    waypoints: list = field(default_factory=list)

    name: ClassVar[str] = "model-error"
    FIGURES: ClassVar[tuple[str, ...]] = ("model_error", "model_error_traversal")

    def _rows(self) -> _Rows:
        return _Rows(self.table)

    def _nominal(self) -> int | None:
        return next((i for i, s in enumerate(self.scales) if s == 1.0), None)

    def summary(self) -> dict:
        rows = self._rows()
        k = self.first_body
        runs = []
        n_wp = 0
        for s, rid in zip(self.scales, self.ids):
            n_wp = max(n_wp, int(rows.num(rid, "waypoints") or 0))
            entry = {"scale": s, "run_id": rid, "status": rows.get(rid, "status"),
                     "message": rows.get(rid, "message"),
                     "waypoints_reached": rows.get(rid, "waypoints_reached"),
                     "traversal_time_s": rows.get(rid, "traversal_time"),
                     "max_overshoot_m": rows.get(rid, "body.overshoot_max"),
                     "max_error_m": rows.get(rid, "body.track_max"),
                     "mean_error_m": rows.get(rid, "body.track_mean"),
                     "unsafe_runs": unsafe_runs(rows, [rid])}
            last = int(rows.num(rid, "waypoints")) if np.isfinite(rows.num(rid, "waypoints")) else 0
            entry["final_error_m"] = rows.get(rid, f"wp{last}.final_error") if last else None
            if k is not None:
                entry["first_stage"] = {
                    "waypoint": k,
                    "reach_time_s": rows.get(rid, f"wp{k}.reach_time"),
                    "duration_s": rows.get(rid, f"wp{k}.duration"),
                    "overshoot_m": rows.get(rid, f"wp{k}.overshoot"),
                    "heading_overshoot_rad": rows.get(rid, f"wp{k}.heading_overshoot"),
                    "final_error_m": rows.get(rid, f"wp{k}.final_error"),
                    "peak_error_m": rows.get(rid, f"wp{k}.peak_tracking_error")}
                if self.dimension == 3:
                    stage = entry["first_stage"]
                    del stage["heading_overshoot_rad"]
                    stage["attitude_overshoot_rad"] = rows.get(rid, f"wp{k}.attitude_overshoot")
                    stage["peak_attitude_error_rad"] = rows.get(rid, f"wp{k}.peak_attitude_error")
            entry["reach_times_s"] = [rows.get(rid, f"wp{n}.reach_time")
                                      for n in range(1, n_wp + 1)]
            runs.append(entry)
        return self._tag({"study": self.name, "scenario": self.scenario, "runs": runs,
                          "first_body_waypoint": k, "paper": self._paper_checks(runs)})

    def _paper_checks(self, runs) -> list[dict]:
        by = {r["scale"]: r for r in runs}
        nominal = by.get(1.0)
        checks = []

        def stage(r, key):
            return (r.get("first_stage") or {}).get(key)

        for s, claim in ((0.7, "reaches the waypoint faster than nominal"),
                         (2.0, "slower convergence than nominal")):
            r = by.get(s)
            if r is None or nominal is None:
                continue
            a, b = stage(r, "duration_s"), stage(nominal, "duration_s")
            holds = None if a is None or b is None else (a < b if s < 1 else a > b)
            checks.append({"scale": s, "paper": claim, "ours": f"first body stage {_fmt(a, 1, 2)} s "
                           f"vs {_fmt(b, 1, 2)} s nominal", "holds": holds})
        r = by.get(2.0)
        if r is not None and nominal is not None:
            a, b = stage(r, "overshoot_m"), stage(nominal, "overshoot_m")
            holds = None if a is None or b is None else a > b
            checks.append({"scale": 2.0, "paper": "minor overshoot", "ours":
                           f"overshoot past the active target {_fmt(a, 1e3, 2)} mm vs "
                           f"{_fmt(b, 1e3, 2)} mm nominal", "holds": holds})
        for r in runs:
            if r["scale"] in (0.7, 2.0):
                checks.append({"scale": r["scale"], "paper": "still converges to the waypoints",
                               "ours": f"{counted(r['waypoints_reached'], 'waypoint')} reached "
                               f"({r['status']})", "holds": r["status"] == "done"})
        return checks

    def summary_markdown(self) -> str:
        s = self.summary()
        k = s["first_body_waypoint"]
        scales = ", ".join(_percent(x) for x in self.scales)
        lines = [f"# Model-error study: {self.scenario}", "",
                 (f"True body mass and inertia at {scales} of the modelled values (the controller "
                 "keeps the modelled ones), one run each over the whole traversal. "
                 f"{self._counts()}."), ""]
        turn = "attitude" if self.dimension == 3 else "heading"
        if k is not None:
            lines += [f"## First body-movement stage (waypoint {k})", "",
                      _md_table(["true / modelled mass", "reached at (s)", "stage duration (s)",
                                 "overshoot (mm)", f"{turn} overshoot (mrad)", "final error (mm)",
                                 "peak error (cm)"],
                                [[_percent(r["scale"]), _fmt(r["first_stage"]["reach_time_s"]),
                                  _fmt(r["first_stage"]["duration_s"]),
                                  _fmt(r["first_stage"]["overshoot_m"], 1e3),
                                  _fmt(r["first_stage"][f"{turn}_overshoot_rad"], 1e3),
                                  _fmt(r["first_stage"]["final_error_m"], 1e3),
                                  _fmt(r["first_stage"]["peak_error_m"], 1e2)]
                                 for r in s["runs"]]), ""]
        lines += ["## Whole traversal", "",
                  _md_table(["true / modelled mass", "status", "waypoints reached",
                             "traversal time (s)", "max overshoot (mm)", "final error (mm)",
                             "max error (cm)", "mean error (cm)", "unsafe runs"],
                            [[_percent(r["scale"]), str(r["status"]), str(r["waypoints_reached"]),
                              _fmt(r["traversal_time_s"]), _fmt(r["max_overshoot_m"], 1e3),
                              _fmt(r["final_error_m"], 1e3), _fmt(r["max_error_m"], 1e2),
                              _fmt(r["mean_error_m"], 1e2), str(r["unsafe_runs"])]
                             for r in s["runs"]]), ""]
        n_wp = max((len(r["reach_times_s"]) for r in s["runs"]), default=0)
        if n_wp:
            kinds = self._kinds(n_wp)
            lines += ["## Time to reach each waypoint (s)", "",
                      _md_table(["waypoint", "kind"] + [_percent(x) for x in self.scales],
                                [[str(n), kinds[n - 1]] + [_fmt(r["reach_times_s"][n - 1])
                                                           for r in s["runs"]]
                                 for n in range(1, n_wp + 1)], "ll" + "r" * len(self.scales)), ""]
        if s["paper"]:
            mark = {True: "yes", False: "**no**", None: "–"}
            lines += ["## Beside the paper (Section 6B, Figure model_error)", "",
                      _md_table(["true / modelled mass", "paper", "ours", "agrees"],
                                [[_percent(c["scale"]), c["paper"], c["ours"], mark[c["holds"]]]
                                 for c in s["paper"]], "llll"), ""]
        lines += [("Definitions: *overshoot* is the largest distance the body centre travelled past "
                  "its active intermediate target along the waypoint's direction of travel; "
                  "*final error* is the distance from the waypoint when it was reached (the "
                  "planner accepts 5 mm at under 2 mm/s); *error* is the body centre's distance "
                  "from its active target during body movement, as in the paper's plots."), ""]
        return "\n".join(lines)

    def _kinds(self, n_wp: int) -> list[str]:
        kinds = list(self.waypoints[:n_wp])
        return kinds + ["?"] * (n_wp - len(kinds))

    def _colors(self) -> list[str]:
        from reachbot.campaign.plots import NOMINAL_COLOR, SERIES_COLORS

        out, k = [], 0
        for s in self.scales:
            if s == 1.0:
                out.append(NOMINAL_COLOR)
            else:
                out.append(SERIES_COLORS[k % len(SERIES_COLORS)])
                k += 1
        return out

    def _plot_model_error(self):
        from reachbot.campaign.plots import plot_overlay

        rows = self._rows()
        t_list, series = [], []
        for s, rid, c in zip(self.scales, self.ids, self._colors()):
            cut = _stage_slice(rows, rid, self.first_body, self._keys())
            if cut is None:
                continue
            t_list.append(cut["t"])
            series.append({"label": f"true mass {_percent(s)}", "color": c,
                           **{key: cut[key] for key in self._keys()}})
        return plot_overlay(t_list, series, xlabel="time since the stage started (s)",
                            title=f"{self.scenario}: body error during the first body movement "
                                  f"stage (waypoint {self.first_body}) with model error",
                            components=self._components())

    def _plot_model_error_traversal(self):
        from reachbot.campaign.plots import plot_model_error_traversal

        rows = self._rows()
        t_list, norms, labels = [], [], []
        for s, rid in zip(self.scales, self.ids):
            norm = _error_norm(rows, rid, self.dimension)
            dt = rows.num(rid, "trace.dt")
            t_list.append(np.arange(len(norm)) * (dt if np.isfinite(dt) else 1.0))
            norms.append(norm)
            labels.append(f"true mass {_percent(s)}")
        n_wp = int(max((rows.num(rid, "waypoints") for rid in self.ids), default=0) or 0)
        wps = np.arange(1, n_wp + 1)
        nominal = self._nominal()
        ref_id = self.ids[nominal] if nominal is not None else self.ids[0]
        ref = np.array([rows.num(ref_id, f"wp{n}.reach_time") for n in wps])
        reach = [np.array([rows.num(rid, f"wp{n}.reach_time") for n in wps]) - ref
                 for rid in self.ids]
        return plot_model_error_traversal(
            t_list, norms, labels, self._colors(), wps, reach,
            title=f"{self.scenario}: body error over the traversal, and reach times against "
                  f"{'the nominal run' if nominal is not None else labels[0]}")


def _waypoint_kinds(sc: Scenario) -> list[str]:
    return ["body" if w.body is not None else f"boom {w.boom} → anchor {w.anchor}"
            for w in sc.waypoint]


def model_error_study(scenario: Scenario | str | Path | None = None, *,
                      scales=(0.7, 1.0, 2.0), out: str | Path | None = None,
                      workers: int | None = None, scheduler: str | None = None, client=None,
                      progress=None, trace_dt: float = 0.1, batch_size: int | None = None,
                      save: bool = True, figures: bool = True) -> ModelErrorStudy:
    """The paper's model-error study: true mass and inertia scaled, modelled values kept.

    Parameters
    ----------
    scenario : Scenario, str, pathlib.Path or None
        Base scenario (default: the hallway).
    scales : sequence of float
        True over modelled body mass; the inertia gets the same scale (``sim.mass_scale`` and
        ``sim.inertia_scale``).
    out : str or pathlib.Path, optional
        Run folder (default: a new temporary folder).
    workers, scheduler, client, progress, batch_size
        See :meth:`reachbot.campaign.engine.Campaign.run`.
    trace_dt : float
        Spacing of the stored body error traces, s.
    save : bool
        Write ``summary.md``, ``summary.json`` (and, with ``figures``, the PNGs) to ``out``.
    figures : bool
        Write the figures when saving.

    Returns
    -------
    ModelErrorStudy
    """
    scales = _float_list(scales, "scales")
    check_count("scales", len(scales), MAX_CAMPAIGN_RUNS, "runs (one per scale)")
    base = _base(scenario)
    runs = [{"sim.mass_scale": s, "sim.inertia_scale": s} for s in scales]
    camp = Campaign(base, runs, traces=True, trace_dt=trace_dt)
    folder, report = _run(camp, out, "model-error", workers, scheduler, client, progress,
                          batch_size, save and figures)
    first = next((i for i, w in enumerate(base.waypoint, 1) if w.body is not None), None)
    res = ModelErrorStudy(folder=folder, table=report.table, report=report, scenario=base.name,
                          dimension=base.dimension,
                          scales=scales, ids=[sp.run_id for sp in camp.specs], first_body=first,
                          waypoints=_waypoint_kinds(base))
    if save:
        res.save(figures=figures)
    return res


# --- process noise ------------------------------------------------------------------------------

#: The per-run quantities of the noise study, by dimension: column, description, unit shown,
#: scale to it, and the paper's statement about it. In 3D the distances are 3D and the heading
#: is the attitude error's rotation angle; the paper's statements are those of its hallway.
NOISE_METRICS = {2: (
    ("body.track_max", "max body error from the active target", "cm", 1e2,
     "at most 20 cm (deviation from the nominal trajectory, single run)"),
    ("body.track_mean", "mean body error from the active target", "cm", 1e2,
     "under 5 cm on average (single run)"),
    ("body.path_dev_max", "max deviation from the nominal straight path", "mm", 1e3, ""),
    ("body.path_dev_mean", "mean deviation from the nominal straight path", "mm", 1e3, ""),
    ("body.heading_max", "max heading error from the active target", "mrad", 1e3, ""),
    ("traversal_time", "traversal time", "s", 1.0, ""),
), 3: (
    ("body.track_max", "max body error from the active target", "cm", 1e2,
     "at most 20 cm (planar hallway, single run)"),
    ("body.track_mean", "mean body error from the active target", "cm", 1e2,
     "under 5 cm on average (planar hallway, single run)"),
    ("body.path_dev_max", "max deviation from the nominal straight path", "mm", 1e3, ""),
    ("body.path_dev_mean", "mean deviation from the nominal straight path", "mm", 1e3, ""),
    ("body.attitude_max", "max attitude error from the active target", "mrad", 1e3, ""),
    ("traversal_time", "traversal time", "s", 1.0, ""),
)}


@dataclass
class NoiseStudy(StudyResult):
    """Result of :func:`noise_study`.

    Attributes
    ----------
    sigmas : list of float
        Noise standard deviations, N (prismatic) and N m (revolute).
    seeds : list of int
    ids : dict
        ``sigma -> [run id per seed]``.
    nominal_id : str
        Run id of the noise-free run.
    first_body : int or None
        Number of the first body waypoint.
    """

    sigmas: list = field(default_factory=list)
    seeds: list = field(default_factory=list)
    ids: dict = field(default_factory=dict)
    nominal_id: str = ""
    first_body: int | None = None

    name: ClassVar[str] = "noise"
    FIGURES: ClassVar[tuple[str, ...]] = ("noise", "noise_traversal", "noise_distributions")

    def summary(self) -> dict:
        rows = _Rows(self.table)
        metrics = list(NOISE_METRICS[self.dimension])
        if self.first_body is not None:
            k = self.first_body
            metrics.insert(2, (f"wp{k}.peak_tracking_error",
                               f"max body error, first body stage (waypoint {k})", "cm", 1e2, ""))
        out = {"study": self.name, "scenario": self.scenario, "seeds": list(self.seeds),
               "nominal": {"run_id": self.nominal_id, "status": rows.get(self.nominal_id, "status"),
                           **{m[0]: rows.get(self.nominal_id, m[0]) for m in metrics}},
               "sigmas": [], "paper": {"sigma": PAPER["noise_sigma"],
                                       "max_deviation_m": PAPER["noise_max_deviation_m"],
                                       "mean_deviation_m": PAPER["noise_mean_deviation_m"]},
               "metrics": [{"column": m[0], "description": m[1], "unit": m[2], "scale": m[3],
                            "paper": m[4]} for m in metrics]}
        for sigma in self.sigmas:
            ids = self.ids[sigma]
            status = [rows.get(rid, "status") for rid in ids]
            entry = {"sigma": sigma, "runs": len(ids),
                     "finished": sum(s == "done" for s in status),
                     "unsafe_runs": unsafe_runs(rows, ids),
                     "failed": [{"seed": seed, "status": st, "message": rows.get(rid, "message")}
                                for seed, rid, st in zip(self.seeds, ids, status) if st != "done"],
                     "metrics": {m[0]: distribution([rows.num(rid, m[0]) for rid in ids])
                                 for m in metrics}}
            out["sigmas"].append(entry)
        return self._tag(out)

    def summary_markdown(self) -> str:
        s = self.summary()
        seeds = self.seeds
        seed_text = (f"seeds {seeds[0]}–{seeds[-1]}" if seeds == list(range(seeds[0], seeds[0] + len(seeds)))
                     else f"seeds {', '.join(map(str, seeds))}") if seeds else "no seeds"
        lines = [f"# Process-noise study: {self.scenario}", "",
                 ("Zero-mean Gaussian noise of standard deviation σ added to every applied actuator "
                 "effort (N on the prismatic, N m on the revolute joints, drawn afresh every "
                 f"simulation step); {len(seeds)} runs per σ ({seed_text}) and the noise-free run. "
                 f"{self._counts()}."), ""]
        for entry in s["sigmas"]:
            lines += [(f"## σ = {entry['sigma']:g} ({entry['runs']} runs, {entry['finished']} "
                      f"reached every waypoint, {entry['unsafe_runs']} unsafe)"), ""]
            rows = []
            for m in s["metrics"]:
                d = entry["metrics"][m["column"]]
                rows.append([f"{m['description']} ({m['unit']})",
                             _fmt(s["nominal"].get(m["column"]), m["scale"]),
                             _fmt(d["median"], m["scale"]), _fmt(d["p95"], m["scale"]),
                             _fmt(d["worst"], m["scale"]), m["paper"] or ""])
            where = "planar hallway, " if self.dimension == 3 else ""
            lines += [_md_table(["per run", "noise-free", "median", "95th pct", "worst",
                                 f"paper ({where}σ = {PAPER['noise_sigma']:g})"], rows,
                                "lrrrrl"), ""]
            if entry["failed"]:
                lines += ["Failed runs: " + "; ".join(f"seed {f['seed']}: {f['status']} "
                                                     f"({f['message']})" for f in entry["failed"]),
                          ""]
        lines += [("Definitions: the *error from the active target* is the body centre's distance "
                  "from the intermediate target it is tracking, over body movement: the quantity "
                  "of the paper's Figures nominal and noise, jumps at target switches included "
                  "(targets are 0.1 m apart by default, which bounds it). The *deviation from the "
                  "nominal straight path* is the body centre's distance from its waypoint's "
                  "straight nominal segment, the part of the error that is not lag along the "
                  "path. Median, 95th percentile and worst are over the seeds; the paper reports "
                  "one run."), ""]
        return "\n".join(lines)

    def _plot_noise(self):
        from reachbot.campaign.plots import plot_error_bands

        rows = _Rows(self.table)
        keys = self._keys()
        series = []
        t = np.empty(0)
        for sigma in self.sigmas:
            cuts = [c for c in (_stage_slice(rows, rid, self.first_body, keys)
                                for rid in self.ids[sigma]) if c is not None]
            if not cuts:
                continue
            mats = {key: _stack([c[key] for c in cuts]) for key in keys}
            dt = cuts[0]["t"][1] if len(cuts[0]["t"]) > 1 else 1.0
            if mats["x"].shape[1] > len(t):
                t = np.arange(mats["x"].shape[1]) * dt
            series.append({"label": f"σ = {sigma:g}", **mats})
        nom = _stage_slice(rows, self.nominal_id, self.first_body, keys)
        nominal = None if nom is None else {"label": "noise-free", **nom}
        if nom is not None and len(nom["t"]) > len(t):
            # the noise-free run is drawn over its whole stage, noisy runs or not
            t = nom["t"]
        n = len(t)
        for s in series:
            for key in keys:
                m = s[key]
                if m.shape[1] < n:
                    s[key] = np.pad(m, ((0, 0), (0, n - m.shape[1])), constant_values=np.nan)
        return plot_error_bands(
            t, series, nominal=nominal, xlabel="time since the stage started (s)",
            title=f"{self.scenario}: body error during the first body movement stage "
                  f"(waypoint {self.first_body}), {len(self.seeds)} seeds per σ",
            components=self._components(),
            empty=f"no run reached the first body movement stage (waypoint {self.first_body})")

    def _plot_noise_traversal(self):
        from reachbot.campaign.plots import plot_norm_bands

        rows = _Rows(self.table)

        def norm(rid):
            return _error_norm(rows, rid, self.dimension)

        dt = rows.num(self.nominal_id, "trace.dt")
        dt = dt if np.isfinite(dt) else 1.0
        series = [{"label": f"σ = {sigma:g}", "norm": _stack([norm(r) for r in self.ids[sigma]])}
                  for sigma in self.sigmas]
        n = max([s["norm"].shape[1] for s in series] + [len(norm(self.nominal_id))])
        for s in series:
            s["norm"] = np.pad(s["norm"], ((0, 0), (0, n - s["norm"].shape[1])),
                               constant_values=np.nan)
        return plot_norm_bands(np.arange(n) * dt, series,
                               nominal={"label": "noise-free", "norm": norm(self.nominal_id)},
                               title=f"{self.scenario}: body position error during body movement, "
                                     "whole traversal")

    def _plot_noise_distributions(self):
        from reachbot.campaign.plots import plot_distributions

        rows = _Rows(self.table)

        def groups(col, scale):
            return [(f"σ = {sigma:g}", scale * np.array([rows.num(r, col) for r in self.ids[sigma]]))
                    for sigma in self.sigmas]

        panels = [
            {"label": "max error from the active target (cm)",
             "groups": groups("body.track_max", 1e2),
             "paper": (1e2 * PAPER["noise_max_deviation_m"], "paper: at most 20 cm")},
            {"label": "mean error from the active target (cm)",
             "groups": groups("body.track_mean", 1e2),
             "paper": (1e2 * PAPER["noise_mean_deviation_m"], "paper: under 5 cm")},
            {"label": "max deviation from the nominal path (mm)",
             "groups": groups("body.path_dev_max", 1e3)},
        ]
        return plot_distributions(panels, title=f"{self.scenario}: per-run deviations over "
                                                f"{len(self.seeds)} seeds",
                                  empty="no noisy run reached every waypoint (see summary.md)")


def _check_noise_runs(n_sigmas: int, n_seeds: int) -> None:
    check_count("seeds", 1 + n_sigmas * n_seeds, MAX_CAMPAIGN_RUNS,
                f"runs ({n_sigmas} sigmas x {n_seeds:,} seeds + the noise-free run)")


def noise_study(scenario: Scenario | str | Path | None = None, *, sigmas=(0.05,), seeds=100,
                out: str | Path | None = None, workers: int | None = None,
                scheduler: str | None = None, client=None, progress=None, trace_dt: float = 0.1,
                batch_size: int | None = None, save: bool = True,
                figures: bool = True) -> NoiseStudy:
    """The paper's process-noise study over many seeds.

    Parameters
    ----------
    scenario : Scenario, str, pathlib.Path or None
        Base scenario (default: the hallway).
    sigmas : sequence of float
        Noise standard deviations (``sim.noise_std``), N and N m; the paper's is 0.05.
    seeds : int or sequence of int
        Number of seeds (``0 .. seeds - 1``) or the seeds themselves (``sim.seed``).
    out, workers, scheduler, client, progress, trace_dt, batch_size, save, figures
        See :func:`model_error_study`.

    Returns
    -------
    NoiseStudy
    """
    sigmas = _float_list(sigmas, "sigmas")
    if isinstance(seeds, (int, np.integer)) and not isinstance(seeds, bool):
        if seeds < 1:
            raise ValueError(f"seeds: needs at least one seed, got {seeds}")
        _check_noise_runs(len(sigmas), int(seeds))   # before the list of seeds is built
        seeds = list(range(int(seeds)))
    else:
        seeds = [int(s) for s in seeds]
        if not seeds or any(s < 0 for s in seeds):
            raise ValueError("seeds: needs at least one seed, each >= 0")
        _check_noise_runs(len(sigmas), len(seeds))
    base = _base(scenario)
    runs = [{"sim.noise_std": 0.0}]
    runs += [{"sim.noise_std": sg, "sim.seed": sd} for sg in sigmas for sd in seeds]
    camp = Campaign(base, runs, traces=True, trace_dt=trace_dt)
    folder, report = _run(camp, out, "noise", workers, scheduler, client, progress, batch_size,
                          save and figures)
    ids = [sp.run_id for sp in camp.specs]
    by_sigma = {sg: ids[1 + i * len(seeds): 1 + (i + 1) * len(seeds)] for i, sg in enumerate(sigmas)}
    first = next((i for i, w in enumerate(base.waypoint, 1) if w.body is not None), None)
    res = NoiseStudy(folder=folder, table=report.table, report=report, scenario=base.name,
                     dimension=base.dimension,
                     sigmas=sigmas, seeds=seeds, ids=by_sigma, nominal_id=ids[0],
                     first_body=first)
    if save:
        res.save(figures=figures)
    return res


# --- mass trade ---------------------------------------------------------------------------------

def _first_min(values: np.ndarray) -> int | None:
    finite = np.isfinite(values)
    if not finite.any():
        return None
    return int(np.flatnonzero(values == np.nanmin(values))[0])


def slow_onset(masses, times, threshold: float = 0.10) -> tuple[float | None, float | None]:
    """The fastest mass and the mass from which the response is slowed.

    Parameters
    ----------
    masses : sequence of float
        Body masses in increasing order, kg.
    times : sequence of float
        Response times, s (NaN for runs that did not finish).
    threshold : float
        Relative slow-down that counts.

    Returns
    -------
    fastest : float or None
        The mass of the shortest response time (the lightest of equals).
    onset : float or None
        The smallest mass above the fastest whose response time exceeds the minimum by more than
        ``threshold`` (or that did not finish); ``None`` if there is none on the grid.
    """
    m = np.asarray(masses, float)
    t = np.asarray(times, float)
    i = _first_min(t)
    if i is None:
        return None, None
    best = t[i]
    for j in range(i + 1, len(m)):
        if not np.isfinite(t[j]) or t[j] > (1.0 + threshold) * best:
            return float(m[i]), float(m[j])
    return float(m[i]), None


@dataclass
class MassTradeStudy(StudyResult):
    """Result of :func:`mass_trade_study`.

    Attributes
    ----------
    masses : list of float
        kg.
    movements : dict
        ``name -> (dx, dy, dphi)`` from the start pose, m, m, rad.
    ids : dict
        ``name -> [run id per mass]``.
    threshold : float
        Relative slow-down that marks where the limits start to slow the response.
    step : bool
        Whether the movements were true steps (one target).
    """

    masses: list = field(default_factory=list)
    movements: dict = field(default_factory=dict)
    ids: dict = field(default_factory=dict)
    threshold: float = 0.10
    step: bool = True

    name: ClassVar[str] = "mass-trade"
    FIGURES: ClassVar[tuple[str, ...]] = ("trade_study", "trade_clipping")

    def response(self) -> dict:
        """``name -> response time per mass`` (s; NaN where the target was not reached)."""
        rows = _Rows(self.table)
        return {name: np.array([rows.num(rid, "wp1.reach_time") for rid in ids])
                for name, ids in self.ids.items()}

    def clipping(self) -> dict:
        """``name -> largest share of steps with a clipped command, per mass``."""
        rows = _Rows(self.table)
        return {name: np.array([max(rows.num(rid, "clip.force"), rows.num(rid, "clip.torque"))
                                for rid in ids]) for name, ids in self.ids.items()}

    def mean_response(self) -> np.ndarray:
        """Mean response time over the movements, per mass (NaN if any failed)."""
        r = self.response()
        return np.mean(np.vstack(list(r.values())), axis=0) if r else np.empty(0)

    def summary(self) -> dict:
        r, c = self.response(), self.clipping()
        mean = self.mean_response()
        per = {}
        for name in self.movements:
            fastest, onset = slow_onset(self.masses, r[name], self.threshold)
            per[name] = {"move": list(self.movements[name]),
                         "response_time_s": [None if not np.isfinite(v) else float(v)
                                             for v in r[name]],
                         "clipped_fraction": [None if not np.isfinite(v) else float(v)
                                              for v in c[name]],
                         "fastest_kg": fastest, "slowed_from_kg": onset}
        fastest, onset = slow_onset(self.masses, mean, self.threshold)
        rows = _Rows(self.table)
        unsafe = [unsafe_runs(rows, [ids[i] for ids in self.ids.values()])
                  for i in range(len(self.masses))]
        out = {"study": self.name, "scenario": self.scenario, "masses_kg": list(self.masses),
               "threshold": self.threshold, "step": self.step, "movements": per,
               "mean": {"response_time_s": [None if not np.isfinite(v) else float(v)
                                            for v in mean],
                        "fastest_kg": fastest, "slowed_from_kg": onset},
               "unsafe_runs": unsafe,
               "paper": {"fastest_kg": PAPER["trade_fastest_kg"],
                         "slowed_from_kg": PAPER["trade_limits_slow_kg"]}}
        if self.dimension == 3:
            out["refused"] = [{"movement": name, "mass_kg": m,
                               "message": rows.get(rid, "message")}
                              for name, ids in self.ids.items()
                              for m, rid in zip(self.masses, ids)
                              if rows.get(rid, "status") == "invalid"]
        return self._tag(out)

    def summary_markdown(self) -> str:
        s = self.summary()
        names = list(self.movements)
        kind = ("step movements (the target jumps to the end at once)" if self.step
                else "movements through the planner's intermediate targets")
        if self.dimension == 3:
            moves = "; ".join(f"{n}: (Δx, Δy, Δz) = ({d[0]:g}, {d[1]:g}, {d[2]:g}) m, rotation "
                              f"({d[3]:g}, {d[4]:g}, {d[5]:g}) rad" for n, d in
                              self.movements.items())
            count = str(len(self.movements))
        else:
            moves = "; ".join(f"{n}: (Δx, Δy, Δφ) = ({d[0]:g} m, {d[1]:g} m, {d[2]:g} rad)"
                              for n, d in self.movements.items())
            count = "four"
        lines = [f"# Mass trade study: {self.scenario}", "",
                 f"Body mass over {len(self.masses)} values from {min(self.masses):g} to "
                 f"{max(self.masses):g} kg (a design change: the controller's model follows it, and the "
                 f"inertia scales with the mass), the actuator limits fixed, for {count} " + kind
                 + " from the start pose: "
                 + moves + f". {self._counts()}.", ""]
        if s.get("refused"):
            lines += ["Refused before running (the stance cannot hold that body, or another "
                      "check failed): " + "; ".join(f"{r['movement']} at {r['mass_kg']:g} kg: "
                                                    f"{r['message']}" for r in s["refused"][:12])
                      + (f"; ... ({len(s['refused'])} runs)" if len(s["refused"]) > 12 else ""),
                      ""]
        lines += ["## Response time (s): time to reach the target (within 5 mm, under 2 mm/s)",
                  ""]
        rows = []
        for i, m in enumerate(self.masses):
            cells = [f"{m:g}"]
            for n in names:
                t = s["movements"][n]["response_time_s"][i]
                cl = s["movements"][n]["clipped_fraction"][i]
                cells.append(f"{_fmt(t)} ({_fmt(cl, 100, 0)} %)")
            cells.append(_fmt(s["mean"]["response_time_s"][i]))
            cells.append(str(s["unsafe_runs"][i]))
            rows.append(cells)
        lines += [("In brackets: the largest share of steps on which an actuator command was "
                  "clipped to its limit. Unsafe runs: of the movements at that mass, those whose "
                  "least factor of safety fell below 1 or whose grips slipped."), "",
                  _md_table(["body mass (kg)"] + names + ["mean", "unsafe runs"], rows), "",
                  "## Beside the paper", ""]

        def kg(v):
            return "not on the grid" if v is None else f"{v:g} kg"

        res = [[n, kg(s["movements"][n]["fastest_kg"]), kg(s["movements"][n]["slowed_from_kg"])]
               for n in names]
        res.append([f"**mean of the {count}**", kg(s["mean"]["fastest_kg"]),
                    kg(s["mean"]["slowed_from_kg"])])
        res.append(["paper (Figure trade_study)", f"about {PAPER['trade_fastest_kg']:g} kg",
                    f"about {PAPER['trade_limits_slow_kg']:g} kg"])
        lines += [_md_table(["movement", "fastest response at", "limits slow it from"], res,
                            "lll"), "",
                  (f"Definitions: *fastest* is the mass with the shortest response time (the "
                  f"lightest of equals); the limits *slow it from* the smallest mass above the "
                  f"fastest whose response time exceeds the minimum by more than "
                  f"{100 * self.threshold:g} % (or that does not reach the target). The actuator "
                  f"limits are {PAPER['force_limit_N']:g} N (prismatic) and "
                  f"{PAPER['torque_limit_Nm']:g} N m (revolute) unless the scenario says "
                  "otherwise."), ""]
        return "\n".join(lines)

    def _plot_trade_study(self):
        from reachbot.campaign.plots import plot_trade

        s = self.summary()
        r = self.response()
        curves = [{"label": n, "values": r[n]} for n in self.movements]
        marks = {f"fastest (mean), {s['mean']['fastest_kg']:g} kg"
                 if s["mean"]["fastest_kg"] is not None else "fastest": s["mean"]["fastest_kg"],
                 f"slowed from (mean), {s['mean']['slowed_from_kg']:g} kg"
                 if s["mean"]["slowed_from_kg"] is not None else "slowed":
                 s["mean"]["slowed_from_kg"]}
        paper = {"paper: fastest ~30 kg": PAPER["trade_fastest_kg"],
                 "paper: limits slow from ~60 kg": PAPER["trade_limits_slow_kg"]}
        return plot_trade(np.array(self.masses), curves, mean=self.mean_response(), marks=marks,
                          paper=paper, ylabel="response time (s)",
                          title=f"{self.scenario}: response time versus body mass, actuator "
                                "limits fixed")

    def _plot_trade_clipping(self):
        from reachbot.campaign.plots import plot_trade

        c = self.clipping()
        curves = [{"label": n, "values": 100 * c[n]} for n in self.movements]
        return plot_trade(np.array(self.masses), curves, ylabel="steps with a clipped command (%)",
                          title=f"{self.scenario}: actuator clipping versus body mass")


def _moved_waypoint(base: Scenario | Scenario3D, movement) -> dict:
    """The body waypoint of a movement from the start pose: planar ``(dx, dy, dphi)`` added to
    ``(x, y, phi)``; 3D ``(dx, dy, dz, rx, ry, rz)``, the position moved and, for a non-zero
    rotation vector (world frame, rad), the attitude turned by it (``q = r(rx, ry, rz) q0``)."""
    if base.dimension != 3:
        x0, y0, phi0 = base.start.body
        dx, dy, dphi = movement
        return {"body": [x0 + dx, y0 + dy, phi0 + dphi]}
    from reachbot.model.rotations import quat_multiply, rotvec_to_quat

    p0 = np.asarray(base.start.body, float)
    q0 = np.asarray(base.start.attitude, float)
    dp, rv = tuple(movement[:3]), tuple(movement[3:])
    wp: dict[str, Any] = {"body": [float(v) for v in p0 + dp]}
    if rv != (0.0, 0.0, 0.0):
        q = quat_multiply(rotvec_to_quat(rv), q0)
        wp["attitude"] = [float(v) for v in q / np.linalg.norm(q)]
    return wp


def _scaled_inertia(inertia, mass: float, base_mass: float):
    """A body inertia scaled with the body mass (the same shape, the mass spread the same way):
    the planar scalar about z, kg m^2, or the 3D tensor, 3 x 3 nested lists, kg m^2."""
    if np.ndim(inertia) == 0:
        return inertia * mass / base_mass
    scale = mass / base_mass
    return [[v * scale for v in row] for row in inertia]


def _movement_runs(base: Scenario | Scenario3D, masses, movements, step: bool,
                   max_time: float) -> list[tuple]:
    """The runs of a mass trade, ``(movement name, overrides)`` per movement and mass: one body
    waypoint, the start pose moved (:func:`_moved_waypoint`), the body mass set and its inertia
    (if given) scaled with it; with ``step`` the planner spacing longer than any move."""
    out = []
    for name, movement in movements.items():
        wp = _moved_waypoint(base, movement)
        for m in masses:
            ov: dict[str, Any] = {"robot.body_mass": float(m),
                                  "waypoint": [{k: list(v) for k, v in wp.items()}],
                                  "sim.max_time": float(max_time)}
            if base.robot.body_inertia is not None:
                ov["robot.body_inertia"] = _scaled_inertia(base.robot.body_inertia, float(m),
                                                           base.robot.body_mass)
            if step:
                ov["planner.step"] = STEP_SPACING
                ov["planner.angle_step"] = STEP_SPACING
            out.append((name, ov))
    return out


def mass_trade_study(scenario: Scenario | str | Path | None = None, *, masses=MASSES,
                     movements: dict | None = None, step: bool = True, max_time: float = 120.0,
                     threshold: float = 0.10, out: str | Path | None = None,
                     workers: int | None = None, scheduler: str | None = None, client=None,
                     progress=None, batch_size: int | None = None, save: bool = True,
                     figures: bool = True) -> MassTradeStudy:
    """The paper's mass trade study: response time of step movements versus body mass.

    Each run is the base scenario's world and start stance with one body waypoint, the start
    pose moved by one of ``movements``, and ``robot.body_mass`` set (the controller's model
    follows: this is a design change, not a model error). With ``step`` the planner spacing is
    made longer than the move, so the reference jumps to the target at once (a step response);
    otherwise the planner's intermediate targets are tracked. The response time is the time at
    which the target is reached (``wp1.reach_time``: within ``planner.position_tolerance`` at
    under ``planner.speed_tolerance``).

    Parameters
    ----------
    scenario : Scenario, str, pathlib.Path or None
        Base scenario (default: the hallway, whose start stance the movements leave).
    masses : sequence of float
        Body masses, kg (default 10, 20, ..., 100).
    movements : dict, optional
        ``name -> (dx, dy, dphi)`` from the start pose, m, m, rad (default: :data:`MOVEMENTS`
        of the scenario's dimension).
    step : bool
        Step movements (default) or the planner's intermediate targets.
    max_time : float
        Simulated time limit of each run, s.
    threshold : float
        Relative slow-down that marks where the limits start to slow the response (0.10: more
        than 10 % above the fastest).
    out, workers, scheduler, client, progress, batch_size, save, figures
        See :func:`model_error_study`.

    Returns
    -------
    MassTradeStudy
    """
    masses = sorted(_float_list(masses, "masses"))
    base = _base(scenario)
    spatial = base.dimension == 3
    shape = "(dx, dy, dz, rx, ry, rz)" if spatial else "(dx, dy, dphi)"
    movements = dict(MOVEMENTS[3 if spatial else 2] if movements is None else movements)
    if not movements:
        raise ValueError("movements: needs at least one movement")
    for name, d in movements.items():
        if len(d) != (6 if spatial else 3):
            raise ValueError(f"movements: {name!r} needs {shape}, got {d!r}")
        _float_list(d, f"movements[{name!r}]", positive=False)
    if not (isinstance(threshold, (int, float)) and threshold > 0):
        raise ValueError(f"threshold: must be positive, got {threshold!r}")
    check_count("masses", len(masses) * len(movements), MAX_CAMPAIGN_RUNS,
                f"runs ({len(masses):,} masses x {len(movements)} movements)")
    if spatial:
        pairs = _movement_runs(base, masses, movements, step, max_time)
        # a mass the stance cannot hold against gravity is a result (invalid), not an error
        camp = Campaign(base, [ov for _, ov in pairs], invalid="record")
        if all(sp.scenario is None for sp in camp.specs):
            raise ScenarioError("", f"no run of the mass trade gives a valid scenario; the "
                                f"first: {camp.specs[0].error}")
    else:
        pairs = _movement_runs(base, masses, movements, step, max_time)
        camp = Campaign(base, [ov for _, ov in pairs])
    folder, report = _run(camp, out, "mass-trade", workers, scheduler, client, progress,
                          batch_size, save and figures)
    ids: dict[str, list] = {name: [] for name in movements}
    for (name, _), spec in zip(pairs, camp.specs):
        ids[name].append(spec.run_id)
    res = MassTradeStudy(folder=folder, table=report.table, report=report, scenario=base.name,
                         dimension=base.dimension,
                         masses=masses, movements=movements, ids=ids, threshold=float(threshold),
                         step=step)
    if save:
        res.save(figures=figures)
    return res


# --- sweeps -------------------------------------------------------------------------------------

#: Columns a 3D sweep's summary shows beside the planar ones.
_SWEEP3_EXTRA = ("n_booms", "body.attitude_max", "hold.best_use", "safety.least_fos")


@dataclass
class SweepStudy(StudyResult):
    """Result of :func:`sweep_study`.

    Attributes
    ----------
    config : SweepConfig
    ids : list of str
        Run id of each run, in the sweep's order.
    overrides : list of dict
        Overrides of each run.
    metric : str
        The column the summary and figure focus on.
    """

    config: SweepConfig | None = None
    ids: list = field(default_factory=list)
    overrides: list = field(default_factory=list)
    metric: str = "traversal_time"

    name: ClassVar[str] = "sweep"
    FIGURES: ClassVar[tuple[str, ...]] = ("sweep",)

    def _numeric_keys(self) -> list[str]:
        keys = []
        for key in self.config.keys:
            vals = [o.get(key) for o in self.overrides]
            if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
                keys.append(key)
        return keys

    def summary(self) -> dict:
        rows = _Rows(self.table)
        runs = []
        for rid, ov in zip(self.ids, self.overrides):
            runs.append({"run_id": rid, "overrides": {k: ov.get(k) for k in self.config.keys},
                         "status": rows.get(rid, "status"), "message": rows.get(rid, "message"),
                         self.metric: rows.get(rid, self.metric),
                         "body.track_max": rows.get(rid, "body.track_max"),
                         "clip.torque": rows.get(rid, "clip.torque"),
                         "unsafe_runs": unsafe_runs(rows, [rid])})
            if self.dimension == 3:
                runs[-1].update({k: rows.get(rid, k) for k in _SWEEP3_EXTRA})
        values = [r[self.metric] for r in runs]
        return self._tag({"study": self.name, "name": self.config.name, "scenario": self.scenario,
                          "keys": self.config.keys, "metric": self.metric,
                          "runs": runs, "finished": sum(r["status"] == "done" for r in runs),
                          "metric_distribution": distribution([np.nan if v is None else v
                                                               for v in values])})

    def summary_markdown(self, max_rows: int = 200) -> str:
        s = self.summary()
        keys = s["keys"]
        d = s["metric_distribution"]
        lines = [f"# Sweep {s['name']}: {self.scenario}", "",
                 f"{len(s['runs'])} runs over {', '.join(f'`{k}`' for k in keys)}"
                 + (f" (grid {', '.join(self.config.grid)})" if self.config.grid else "")
                 + (f" ({self.config.samples} random samples, seed {self.config.seed})"
                    if self.config.random else "")
                 + f". {self._counts()}.", "",
                 (f"`{self.metric}`: median {_fmt(d['median'], 1, 4)}, 95th percentile "
                 f"{_fmt(d['p95'], 1, 4)}, largest {_fmt(d['worst'], 1, 4)} over {d['n']} runs "
                 "with a value."), ""]

        def cell(v):
            if isinstance(v, float):
                return f"{v:.6g}"
            if isinstance(v, (list, dict)):
                return json.dumps(v)
            return str(v)

        table_rows = [[cell(r["overrides"][k]) for k in keys]
                      + [str(r["status"]), _fmt(r[self.metric], 1, 4),
                         _fmt(r["body.track_max"], 1e2), _fmt(r["clip.torque"], 100, 1),
                         str(r["unsafe_runs"])]
                      for r in s["runs"][:max_rows]]
        header = [f"`{k}`" for k in keys] + ["status", f"`{self.metric}`",
                                             "max body error (cm)", "torque clipped (% steps)",
                                             "unsafe runs"]
        align = "l" * len(keys) + "lrrrr"
        if self.dimension == 3:
            for row, r in zip(table_rows, s["runs"]):
                row += [cell(r["n_booms"]) if r["n_booms"] is not None else "–",
                        _fmt(r["body.attitude_max"], 1e3, 1), _fmt(r["hold.best_use"], 100, 0),
                        _fmt(r["safety.least_fos"], 1, 2)]
            header += ["booms", "max attitude error (mrad)", "holding (% of a limit)",
                       "least factor of safety"]
            align += "rrrr"
        lines += [_md_table(header, table_rows, align), ""]
        if len(s["runs"]) > max_rows:
            lines += [f"({len(s['runs']) - max_rows} more runs in runs/ and summary.json)", ""]
        failed = [r for r in s["runs"] if r["status"] != "done"]
        if failed:
            lines += ["Failed runs: " + "; ".join(f"{r['run_id'][:12]}: {r['status']} "
                                                 f"({r['message']})" for r in failed[:20]), ""]
        return "\n".join(lines)

    def _plot_sweep(self):
        from reachbot.campaign.plots import plot_sweep

        rows = _Rows(self.table)
        params = [{"name": k, "values": [float(o[k]) for o in self.overrides]}
                  for k in self._numeric_keys()]
        values = np.array([rows.num(rid, self.metric) for rid in self.ids])
        ok = np.array([rows.get(rid, "status") == "done" for rid in self.ids], bool)
        return plot_sweep(params, self.metric, values, ok,
                          title=f"sweep {self.config.name}: {self.metric} ({self.scenario})")


def sweep_study(config: SweepConfig | str | Path, scenario: Scenario | str | Path | None = None,
                *, metric: str | None = None, out: str | Path | None = None,
                workers: int | None = None, scheduler: str | None = None, client=None,
                progress=None, batch_size: int | None = None, save: bool = True,
                figures: bool = True) -> SweepStudy:
    """A user's grid or random sweep over scenario keys (:mod:`reachbot.campaign.sweep`).

    Runs whose overrides give an invalid or impossible scenario are recorded with status
    ``"invalid"`` and the reason (they are not simulated).

    Parameters
    ----------
    config : SweepConfig, str or pathlib.Path
        The sweep, or the path of its TOML file.
    scenario : Scenario, str, pathlib.Path or None
        Base scenario; overrides the file's ``scenario`` (default: the hallway).
    metric : str, optional
        Column to focus on; overrides the file's ``metric``.
    out, workers, scheduler, client, progress, batch_size, save, figures
        See :func:`model_error_study`.

    Returns
    -------
    SweepStudy

    Raises
    ------
    reachbot.campaign.sweep.SweepConfigError
        If the file is not a valid sweep.
    reachbot.errors.ScenarioError
        If the base scenario is invalid, or no run of the sweep gives a valid scenario.
    """
    from reachbot.campaign.layout import LayoutExpander, is_layout_key

    cfg = config if isinstance(config, SweepConfig) else load_sweep(config)
    metric = check_metric(metric) if metric is not None else cfg.metric
    source = scenario if scenario is not None else cfg.scenario
    base = _base(source)
    check_keys(cfg, base)
    runs = cfg.runs()
    layout = any(is_layout_key(k) for k in (*cfg.fixed, *cfg.keys))
    camp = Campaign(base, runs, traces=cfg.traces, trace_dt=cfg.trace_dt, invalid="record",
                    prepare=LayoutExpander(base) if layout else None)
    if all(sp.scenario is None for sp in camp.specs):
        raise ScenarioError("", f"no run of the sweep gives a valid scenario; the first: "
                            f"{camp.specs[0].error}")
    folder, report = _run(camp, out, "sweep", workers, scheduler, client, progress, batch_size,
                          save and figures)
    res = SweepStudy(folder=folder, table=report.table, report=report, scenario=base.name,
                     dimension=base.dimension,
                     config=cfg, ids=[sp.run_id for sp in camp.specs], overrides=runs,
                     metric=metric)
    if save:
        res.save(figures=figures)
    return res


#: The studies by name, as in ``reachbot study NAME`` (the ``name`` of each result class): the
#: module and the function of each, imported by :func:`study_function` on first use
#: (:mod:`reachbot.campaign.grasp_failure` builds on this module, so it cannot be imported here).
STUDIES = {"model-error": ("reachbot.campaign.studies", "model_error_study"),
           "noise": ("reachbot.campaign.studies", "noise_study"),
           "mass-trade": ("reachbot.campaign.studies", "mass_trade_study"),
           "grasp-failure": ("reachbot.campaign.grasp_failure", "grasp_failure_study"),
           "sweep": ("reachbot.campaign.studies", "sweep_study")}


def study_function(name: str):
    """The function of the study called ``name`` in :data:`STUDIES`.

    Raises
    ------
    KeyError
        If there is no such study.
    """
    module, function = STUDIES[name]
    return getattr(import_module(module), function)

__all__ = ["MASSES", "MOVEMENTS", "PAPER", "STUDIES", "MassTradeStudy",
           "ModelErrorStudy",
           "NoiseStudy", "StudyResult", "SweepStudy", "column", "distribution",
           "mass_trade_study", "model_error_study", "noise_study", "slow_onset", "study_function",
           "sweep_study"]
