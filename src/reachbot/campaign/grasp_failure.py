"""The grasp-failure study: one grip lets go during a body movement (paper Section 3B).

The paper argues that pretension keeps ReachBot safe against disturbances "such as the impulse
of a grasp failure". This study makes the case computable. For each force distribution (and
pretension level) it runs the scenario twice, as one campaign:

- a *baseline*, nothing fails;
- a *failure* run: the scenario's ``[failure]`` (boom, body waypoint, delay; see
  :class:`reachbot.scenario.schema.FailureConfig`) lets that grip go. The body then moves with
  the free end-effector; the controller learns of the loss after
  ``controller.grip_loss_detection`` seconds, shares the wrench among the three other booms,
  holds the free tip at its anchor and grips it again once the waypoint is reached
  (``controller.regrasp``). Every run has ``sim.grip_release`` on, so that any other grip whose
  embedded cone is exceeded lets go too (and ends the run: two booms cannot hold the body).

The study runs on planar and 3D scenarios alike (the same state machine drives both
simulators): in 3D the heading error is the rotation angle of the attitude error, the path
deviation is measured in space, and the factor of safety is the robot's least over its anchored
booms (the log's ``fos``, as in the plane) and the grip margin
that of the 3D cone (:func:`reachbot.model.gripper.grip_margin3`).

Both runs are identical, bit for bit, up to the release, so their difference afterwards is the
failure's effect. Per case the study reports:

``peak_deviation`` / ``baseline_peak_deviation`` (m)
    Largest distance of the body centre from the waypoint's nominal straight path, from the
    release until the waypoint is reached (or the run ends), and in the baseline over its own
    rest of the waypoint.
``peak_heading_error`` / ``baseline_peak_heading_error`` (rad)
    Largest heading error from the active body target over the same windows.
``least_fos`` / ``baseline_least_fos``
    Least factor of safety of the robot (:mod:`reachbot.model.structure`, every boom and mode)
    from the release to the end of the waypoint, in the failure run and in the baseline over the
    same window.
``least_grip_margin`` (N)
    Least grip margin of the remaining grips in that window; ``grips_held`` says whether every
    other grip held (no slip, no run ended by a lost grip).
``recovered``, ``recovery_delay`` (s), ``regrasp_time`` (s), ``completed``
    The waypoint was reached after the failure, how much later than in the baseline, when the
    lost grip closed again, and whether the whole traversal finished.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np

from reachbot.analysis.metrics import point_segment_distance
from reachbot.campaign.engine import Campaign
from reachbot.campaign.studies import StudyResult, _fmt, _md_table, _Rows, _run, unsafe_runs
from reachbot.errors import ScenarioError
from reachbot.planning.waypoints import plan_waypoints
from reachbot.scenario.loader import load_scenario
from reachbot.scenario.schema import Scenario

#: Distributions compared by default (``[controller] distribution``).
DISTRIBUTIONS = ("pinv", "pretension", "qp")
#: Pretension levels (N) of the ``pretension`` and ``qp`` cases by default.
PRETENSIONS = (0.0, 2.0)
#: Default boom that lets go (front-left: in the hallway it pulls the body forwards).
BOOM = 0
#: Default seconds after the body waypoint begins.
DELAY = 10.0
#: Time before the release shown in the figure, s.
LEAD = 2.0
#: Seconds after the release in the figure's zoomed column.
ZOOM = 2.0


def _last_sample(t: float, dt: float) -> int:
    """One past the last trace sample at or before ``t`` (samples at ``k dt``)."""
    return math.floor(t / dt + 1e-9) + 1


def _peak(values: np.ndarray) -> float | None:
    values = values[np.isfinite(values)]
    return float(values.max()) if values.size else None


#: Distributions without a pretension level: each is one case.
NO_PRETENSION = ("pinv", "weighted")


def cases(distributions=DISTRIBUTIONS, pretensions=PRETENSIONS,
          dimension: int = 2) -> list[tuple[str, float]]:
    """``(distribution, pretension)`` pairs: ``pinv`` (and in 3D ``weighted``) once (they have
    no pretension), the others at every level.

    Raises
    ------
    reachbot.errors.LimitError
        If the study would have more than :data:`reachbot.scenario.limits.MAX_CAMPAIGN_RUNS`
        runs (two per case: with and without the failure), counted before any pair is built.
    """
    from reachbot.scenario.limits import MAX_CAMPAIGN_RUNS, check_count

    distributions, pretensions = list(distributions), list(pretensions)
    check_count("pretensions", 2 * len(distributions) * len(pretensions), MAX_CAMPAIGN_RUNS,
                f"runs ({len(distributions)} distributions x {len(pretensions):,} pretensions x "
                "2, with and without the failure)")
    from reachbot.control.methods import METHODS_OF

    known = METHODS_OF[dimension]
    out, seen = [], set()
    for d in distributions:
        if d not in known:
            raise ValueError(f"distributions: {d!r} is not one of {', '.join(known)}"
                             + (" (weighted is 3D only)" if d == "weighted" else ""))
        levels = [0.0] if d in NO_PRETENSION else pretensions
        for p in levels:
            if (d, float(p)) not in seen:
                seen.add((d, float(p)))
                out.append((d, float(p)))
    if not out:
        raise ValueError("distributions: needs at least one")
    return out


def case_label(dist: str, pretension: float) -> str:
    """``"pinv"``, ``"qp 2 N"``."""
    return dist if dist in NO_PRETENSION else f"{dist} {pretension:g} N"


@dataclass
class GraspFailureStudy(StudyResult):
    """Result of :func:`grasp_failure_study`.

    Attributes
    ----------
    cases : list of (str, float)
        ``(distribution, pretension)`` of each case.
    failure_ids, baseline_ids : list of str
        Run ids of each case's failure and baseline runs.
    boom, waypoint : int
        The grip that lets go and the body waypoint (from 1) it lets go in.
    delay, detection : float
        Seconds after the waypoint begins; seconds until the controller knows.
    segment : list
        Nominal start and end poses of that waypoint: ``[[x, y, phi], [x, y, phi]]``, in 3D
        ``[[x, y, z, qw, qx, qy, qz], ...]``.
    """

    cases: list = field(default_factory=list)
    failure_ids: list = field(default_factory=list)
    baseline_ids: list = field(default_factory=list)
    boom: int = BOOM
    waypoint: int = 1
    delay: float = DELAY
    detection: float = 0.05
    segment: list = field(default_factory=list)

    name: ClassVar[str] = "grasp-failure"
    FIGURES: ClassVar[tuple[str, ...]] = ("grasp_failure", "grasp_failure_summary")

    @property
    def failed(self) -> int:
        """Baselines that did not finish (a failure run that does not finish is a result)."""
        rows = _Rows(self.table)
        return sum(1 for rid in self.baseline_ids if not rows.get(rid, "ok"))

    # -- numbers -----------------------------------------------------------------------------
    def _window(self, rows: _Rows, fail: str, base: str):
        """Traces of both runs from ``LEAD`` s before the release to the later reach of the
        waypoint, and the indices of the release and of the comparison's end."""
        dt = rows.num(fail, "trace.dt")
        t_rel = rows.num(fail, "grips.release_time")
        if not (np.isfinite(dt) and np.isfinite(t_rel)):
            return None
        wp = self.waypoint
        ends = [rows.num(rid, f"wp{wp}.reach_time") for rid in (fail, base)]
        ends = [e if np.isfinite(e) else rows.num(rid, "sim_time") for e, rid in zip(ends, (fail, base))]
        if self.dimension == 3:
            keys = ("body_x", "body_y", "body_z", "body_eatt", "fos")
        else:
            keys = ("body_x", "body_y", "body_phi", "body_ephi", "fos")
        tr = {rid: {k: rows.trace(rid, f"trace.{k}") for k in keys} for rid in (fail, base)}
        start, end = (np.asarray(p, float) for p in self.segment)
        for rid in (fail, base):
            if self.dimension == 3:
                pts = np.column_stack([tr[rid]["body_x"], tr[rid]["body_y"], tr[rid]["body_z"]])
                tr[rid]["path_dev"] = point_segment_distance(pts, start[:3], end[:3])
                tr[rid]["angle_error"] = tr[rid]["body_eatt"]
            else:
                tr[rid]["path_dev"] = point_segment_distance(
                    np.column_stack([tr[rid]["body_x"], tr[rid]["body_y"]]), start[:2], end[:2])
                tr[rid]["angle_error"] = tr[rid]["body_ephi"]
        # sample k is at t = k dt: the window holds the samples with t_rel <= t <= end
        a = max(0, math.ceil((t_rel - LEAD) / dt - 1e-9))
        k_rel = math.ceil(t_rel / dt - 1e-9)
        b = _last_sample(max(ends), dt)
        return {"dt": dt, "t_rel": t_rel, "a": a, "k_rel": k_rel, "b": b, "traces": tr,
                "ends": ends}

    def case_summary(self, i: int) -> dict:
        """The numbers of case ``i`` (see the module notes)."""
        rows = _Rows(self.table)
        dist, pre = self.cases[i]
        fail, base = self.failure_ids[i], self.baseline_ids[i]
        out = {"distribution": dist, "pretension": pre, "label": case_label(dist, pre),
               "failure_run": fail, "baseline_run": base,
               "release_time": rows.get(fail, "grips.release_time"),
               "release_boom": rows.get(fail, "grips.release_boom"),
               "release_cause": rows.get(fail, "grips.release_cause"),
               "status": rows.get(fail, "status"), "message": rows.get(fail, "message"),
               "baseline_status": rows.get(base, "status")}
        w = self._window(rows, fail, base)
        wp = self.waypoint
        reach_f = rows.get(fail, f"wp{wp}.reach_time")
        reach_b = rows.get(base, f"wp{wp}.reach_time")
        for key in ("peak_deviation", "baseline_peak_deviation", "peak_heading_error",
                    "baseline_peak_heading_error", "baseline_least_fos"):
            out[key] = None
        if w is not None:
            k0 = w["k_rel"]
            for rid, end, prefix in ((fail, w["ends"][0], ""), (base, w["ends"][1], "baseline_")):
                tr = w["traces"][rid]
                k1 = min(_last_sample(end, w["dt"]), len(tr["body_x"]))
                out[prefix + "peak_deviation"] = _peak(tr["path_dev"][k0:k1])
                out[prefix + "peak_heading_error"] = _peak(np.abs(tr["angle_error"][k0:k1]))
                if prefix:
                    fb = tr["fos"][k0:k1]
                    fb = fb[np.isfinite(fb)]
                    out["baseline_least_fos"] = float(fb.min()) if fb.size else None
        out["least_fos"] = rows.get(fail, "after_release.least_fos")
        out["least_grip_margin"] = rows.get(fail, "after_release.least_grip_margin")
        slips = rows.get(fail, "grips.slips") or 0
        out["grips_held"] = bool(slips == 0 and out["status"] != "grip_lost")
        out["recovered"] = reach_f is not None
        out["recovery_delay"] = (None if reach_f is None or reach_b is None
                                 else float(reach_f - reach_b))
        out["regrasp_time"] = rows.get(fail, "grips.regrasp_time")
        out["completed"] = bool(rows.get(fail, "ok"))
        out["nonoptimal_steps"] = rows.get(fail, "dist.nonoptimal_steps")
        out["unsafe_runs"] = unsafe_runs(rows, [fail, base])
        return out

    def summary(self) -> dict:
        """The study's numbers; in 3D ``"dimension": 3`` and ``peak_heading_error`` is the
        rotation angle of the attitude error."""
        return self._tag({"study": self.name, "scenario": self.scenario,
                          "failure": {"boom": self.boom, "waypoint": self.waypoint,
                                      "delay": self.delay, "detection": self.detection},
                          "cases": [self.case_summary(i) for i in range(len(self.cases))]})

    def summary_markdown(self) -> str:
        s = self.summary()
        f = s["failure"]
        turn = "attitude" if self.dimension == 3 else "heading"
        head = ["case", "released (s)", "peak path deviation (mm)", f"peak {turn} error (mrad)",
                "least FoS", "baseline least FoS", "least grip margin (N)", "other grips held",
                "waypoint recovered", "recovery delay (s)", "re-gripped (s)", "traversal done",
                "unsafe runs"]
        body = []
        for c in s["cases"]:
            dev = (f"{_fmt(c['peak_deviation'], 1e3, 1)} ({_fmt(c['baseline_peak_deviation'], 1e3, 1)})")
            head_err = (f"{_fmt(c['peak_heading_error'], 1e3, 1)} "
                        f"({_fmt(c['baseline_peak_heading_error'], 1e3, 1)})")
            released = _fmt(c["release_time"], 1, 2)
            if c["release_cause"] == "slip":
                released += f" (slip, boom {c['release_boom']})"
            body.append([c["label"], released, dev, head_err,
                         _fmt(c["least_fos"], 1, 2),
                         _fmt(c["baseline_least_fos"], 1, 2), _fmt(c["least_grip_margin"], 1, 1),
                         "yes" if c["grips_held"] else "**no**",
                         "yes" if c["recovered"] else "**no**", _fmt(c["recovery_delay"], 1, 1),
                         _fmt(c["regrasp_time"], 1, 1), "yes" if c["completed"] else "**no**",
                         str(c["unsafe_runs"])])
        lines = [f"# Grasp failure: {self.scenario}", "",
                 f"The grip of boom {f['boom']} lets go {f['delay']:g} s into body waypoint "
                 f"{f['waypoint']}; the controller knows {f['detection']:g} s later. From the "
                 "release to the end of the waypoint: path deviation, the body centre's "
                 f"largest distance from the waypoint's nominal straight path; {turn} error, "
                 "from the active target; least FoS, the robot's factor of safety (buckling, "
                 "yield, axial + bending; every boom). In brackets, and in the baseline column, "
                 "the same run without the failure over its own rest of the waypoint. Unsafe "
                 "runs: of the case's two runs (with and without the failure), those whose least "
                 "factor of safety fell below 1 or whose grips slipped, over the whole run.", "",
                 _md_table(head, body, "l" + "r" * 6 + "llrrlr"), ""]
        for c in s["cases"]:
            if c["message"]:
                lines.append(f"- {c['label']}: {c['message']}")
        if self.failed:
            lines.append(f"- {self.failed} baseline run(s) did not finish; their cases compare "
                         "against an unfinished run.")
        return "\n".join(lines) + "\n"

    # -- figures -----------------------------------------------------------------------------
    def _plot_grasp_failure(self):
        from reachbot.figures._style import BOOM_COLORS, grid, new_figure

        rows = _Rows(self.table)
        fig = new_figure((11.0, 7.4))
        axes = fig.subplots(3, 2, sharey="row", gridspec_kw={
            **grid(fig, 3, 2, left=0.85, right=1.9, top=0.5, bottom=0.55, hgap=0.15, wgap=0.15),
            "width_ratios": [1.0, 2.2]})
        colors = list(BOOM_COLORS) + ["#555555", "#e0a800", "#56b4e9"]
        for i, (dist, pre) in enumerate(self.cases):
            w = self._window(rows, self.failure_ids[i], self.baseline_ids[i])
            if w is None:
                continue
            color = colors[i % len(colors)]
            label = case_label(dist, pre)
            for rid, ls, lab in ((self.failure_ids[i], "-", label), (self.baseline_ids[i], ":", None)):
                tr = w["traces"][rid]
                a = w["a"]
                k1 = min(w["b"], len(tr["body_x"]))
                t = np.arange(a, k1) * w["dt"] - w["t_rel"]
                lw = 1.3 if ls == "-" else 0.9
                fos = tr["fos"][a:k1]
                series = (1e3 * tr["path_dev"][a:k1], 1e3 * np.abs(tr["angle_error"][a:k1]),
                          np.where(np.isfinite(fos), fos, np.nan))
                for row, y in enumerate(series):
                    for ax in axes[row]:
                        ax.plot(t, y, color=color, lw=lw, ls=ls, label=lab if row == 0 else None)
        for ax in axes.flat:
            ax.axvline(0.0, color="#c0392b", lw=1.0, ls="--")
            ax.axvline(self.detection, color="#8c8c8c", lw=0.8, ls="-.")
            ax.grid(True, alpha=0.3)
        for ax in axes[:, 0]:
            ax.set_xlim(-0.5, ZOOM)
        for ax in axes[2]:
            ax.axhline(1.0, color="#c0392b", lw=1.2)
            ax.set_yscale("log")
            ax.set_ylim(0.2, 50.0)
        for ax in axes[:2].flat:
            ax.tick_params(labelbottom=False)
        axes[0, 0].set_ylabel("body distance from\nnominal path (mm)")
        axes[1, 0].set_ylabel(("attitude" if self.dimension == 3 else "heading")
                              + " error\n(mrad)")
        axes[2, 0].set_ylabel("robot factor\nof safety")
        axes[2, 0].set_xlabel("first seconds (s)")
        axes[2, 1].set_xlabel(f"time since boom {self.boom}'s grip let go, to the end of the "
                              "waypoint (s)")
        axes[0, 1].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False, fontsize=8,
                          title="solid: failure\ndotted: none", title_fontsize=7)
        fig.suptitle(f"{self.scenario}: boom {self.boom} lets go {self.delay:g} s into body "
                     f"waypoint {self.waypoint} (dashed), detected after "
                     f"{1e3 * self.detection:g} ms (dash-dot); FoS = 1 in red", fontsize=9)
        return fig

    def _plot_grasp_failure_summary(self):
        from reachbot.figures._style import grid, new_figure

        s = self.summary()["cases"]
        fig = new_figure((9.0, 3.6))
        axes = fig.subplots(1, 3, gridspec_kw=grid(fig, 1, 3, left=0.6, right=0.2, top=0.45,
                                                   bottom=1.1, wgap=0.75))
        x = np.arange(len(s))
        labels = [c["label"] for c in s]

        def val(c, key, scale=1.0):
            v = c[key]
            return np.nan if v is None else v * scale

        axes[0].bar(x - 0.2, [val(c, "peak_deviation", 1e3) for c in s], 0.4, color="#1f4e9c",
                    label="with failure")
        axes[0].bar(x + 0.2, [val(c, "baseline_peak_deviation", 1e3) for c in s], 0.4,
                    color="#9ab3de", label="no failure")
        axes[0].set_ylabel("peak path deviation (mm)")
        axes[0].legend(frameon=False, fontsize=7)
        axes[1].bar(x - 0.2, [val(c, "least_fos") for c in s], 0.4, color="#c0392b",
                    label="with failure")
        axes[1].bar(x + 0.2, [val(c, "baseline_least_fos") for c in s], 0.4, color="#f0b27a",
                    label="no failure")
        axes[1].axhline(1.0, color="k", lw=0.8)
        axes[1].set_ylabel("least factor of safety")
        axes[1].legend(frameon=False, fontsize=7)
        axes[2].bar(x, [val(c, "recovery_delay") for c in s], color="#2e8b57")
        axes[2].set_ylabel("waypoint reached later by (s)")
        for ax in axes:
            ax.set_xticks(x, labels, rotation=35, ha="right", fontsize=8)
            ax.grid(True, axis="y", alpha=0.3)
        for k, c in enumerate(s):
            if not c["recovered"]:
                axes[2].text(k, 0, "not\nrecovered", ha="center", va="bottom", fontsize=7,
                             color="#c0392b")
        fig.suptitle(f"{self.scenario}: grasp failure of boom {self.boom} in waypoint "
                     f"{self.waypoint}", fontsize=9)
        return fig


def first_body_waypoint(scenario: Scenario) -> int:
    """Number (from 1) of the scenario's first body waypoint."""
    for n, w in enumerate(scenario.waypoint, 1):
        if w.body is not None:
            return n
    raise ScenarioError("waypoint", "the scenario has no body waypoint for a grip to fail in")


def grasp_failure_study(scenario: Scenario | str | Path | None = None, *, boom: int = BOOM,
                        waypoint: int | None = None, delay: float = DELAY,
                        detection: float | None = None, distributions=DISTRIBUTIONS,
                        pretensions=PRETENSIONS, out: str | Path | None = None,
                        workers: int | None = None, scheduler: str | None = None, client=None,
                        progress=None, batch_size: int | None = None, save: bool = True,
                        figures: bool = True) -> GraspFailureStudy:
    """One grip lets go during a body movement, with and without pretension, across
    distributions (see the module notes).

    Parameters
    ----------
    scenario : Scenario, Scenario3D, str, pathlib.Path or None
        Base scenario (default: the hallway), planar or 3D. Its own ``[failure]`` table is
        replaced.
    boom : int
        The boom whose grip lets go (0 to the robot's number of booms - 1).
    waypoint : int, optional
        The body waypoint (from 1) it lets go in; default the first body waypoint.
    delay : float
        Seconds after that waypoint begins.
    detection : float, optional
        ``controller.grip_loss_detection`` (s); default the scenario's.
    distributions : sequence of str
        Among ``"pinv"``, ``"pretension"``, ``"qp"`` (and ``"weighted"`` in 3D).
    pretensions : sequence of float
        Pretension levels (N) of the ``pretension`` and ``qp`` cases.
    out, workers, scheduler, client, progress, batch_size, save, figures
        As in :func:`reachbot.campaign.studies.model_error_study`.

    Returns
    -------
    GraspFailureStudy

    Raises
    ------
    reachbot.errors.ScenarioError
        If a case's scenario is impossible (for example a pretension floor at the actuator
        limit, or a waypoint that is not a body movement).
    ValueError
        For a bad study parameter.
    """
    from reachbot.scenario.spatial import Scenario3D

    base = scenario if isinstance(scenario, (Scenario, Scenario3D)) else load_scenario(scenario)
    n_booms = base.n_booms
    if not (isinstance(boom, int) and 0 <= boom < n_booms):
        raise ValueError(f"boom: must be 0 to {n_booms - 1}, got {boom!r}")
    if not (math.isfinite(delay) and delay >= 0):
        raise ValueError(f"delay: must be a non-negative number of seconds, got {delay!r}")
    if detection is not None and not (math.isfinite(detection) and detection >= 0):
        raise ValueError(f"detection: must be a non-negative number of seconds, got {detection!r}")
    pretensions = [float(p) for p in pretensions]
    if any(not (math.isfinite(p) and p >= 0) for p in pretensions):
        raise ValueError(f"pretensions: must be non-negative numbers of N, got {pretensions!r}")
    wp = first_body_waypoint(base) if waypoint is None else int(waypoint)
    pairs = cases(distributions, pretensions, base.dimension)
    common = {"sim.grip_release": True}
    if detection is not None:
        common["controller.grip_loss_detection"] = float(detection)
    failure = {"boom": boom, "waypoint": wp, "delay": float(delay)}
    if base.failure is not None:
        base = base.with_overrides(failure=None)
    runs = []
    for dist, pre in pairs:
        ov = {**common, "controller.distribution": dist, "controller.pretension": pre}
        runs.append(ov)                          # baseline
        runs.append({**ov, "failure": failure})
    # the campaign validates every case's scenario before anything runs (one clear error)
    camp = Campaign(base, runs, traces=True, trace_dt=base.sim.log_interval)
    folder, report = _run(camp, out, "grasp-failure", workers, scheduler, client, progress,
                          batch_size, save and figures)
    ids = [sp.run_id for sp in camp.specs]
    dimension = base.dimension
    seg = plan_waypoints(base).waypoints[wp - 1]
    res = GraspFailureStudy(folder=folder, table=report.table, report=report, scenario=base.name,
                            dimension=dimension,
                            cases=pairs, failure_ids=ids[1::2], baseline_ids=ids[0::2], boom=boom,
                            waypoint=wp, delay=float(delay),
                            segment=[[float(v) for v in seg.start], [float(v) for v in seg.end]],
                            detection=(base.controller.grip_loss_detection if detection is None
                                       else float(detection)))
    if save:
        res.save(figures=figures)
    return res


__all__ = ["DISTRIBUTIONS", "PRETENSIONS", "GraspFailureStudy", "case_label",
           "cases", "first_body_waypoint", "grasp_failure_study"]
