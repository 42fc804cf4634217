"""Metrics of a 3D run: per-waypoint reach times and errors, totals, clipping, loads, holding."""

from __future__ import annotations

import numpy as np

from reachbot.planning.waypoints import BODY, STAGE_NAMES
from reachbot.simulation import layout as L


def segment_distance3(points, start, end) -> np.ndarray:
    """Distance of points, shape (n, 3), to the segment ``start -> end`` (each shape (3,)), m;
    shape (n,)."""
    d = end - start
    den = float(d @ d)
    if den == 0.0:
        return np.linalg.norm(points - start, axis=1)
    s = np.clip((points - start) @ d / den, 0.0, 1.0)
    return np.linalg.norm(points - (start + s[:, None] * d), axis=1)


def waypoint_metrics3(data: dict, run) -> list[dict]:
    """Per-waypoint entries as in the plane (:func:`reachbot.analysis.metrics.
    waypoint_metrics`), with ``peak_attitude_error`` (rad) for body waypoints and 3D errors."""
    dt = run.dt
    out = []
    prev_reach = 0.0
    for wp in run.plan.waypoints:
        last = wp.first_target + wp.n_targets - 1
        reached = bool(run.reached_step[last] >= 0)
        reach_time = float(run.reached_step[last] * dt) if reached else None
        rows = data["waypoint"] == wp.number
        entry = {"number": wp.number, "kind": STAGE_NAMES[wp.kind],
                 "boom": None if wp.kind == BODY else int(wp.boom),
                 "anchor": None if wp.kind == BODY else int(wp.anchor),
                 "target": [float(v) for v in (wp.end if wp.kind == BODY else wp.end[:3])],
                 "reached": reached, "start_time": None, "reach_time": reach_time,
                 "duration": None, "peak_tracking_error": None, "peak_path_deviation": None,
                 "peak_attitude_error": None, "final_error": None}
        if rows.any():
            start_time = float(data["t"][rows][0])
            entry["start_time"] = start_time
            if reached:
                entry["duration"] = reach_time - max(start_time, prev_reach)
            if wp.kind == BODY:
                pts = np.column_stack([data["body_x"][rows], data["body_y"][rows],
                                       data["body_z"][rows]])
                entry["peak_tracking_error"] = float(data["pos_error"][rows].max())
                entry["peak_attitude_error"] = float(data["att_error"][rows].max())
            else:
                b = wp.boom
                pts = np.column_stack([data[f"tip{b}_x"][rows], data[f"tip{b}_y"][rows],
                                       data[f"tip{b}_z"][rows]])
                ref = np.column_stack([data["ee_ref_x"][rows], data["ee_ref_y"][rows],
                                       data["ee_ref_z"][rows]])
                err = np.linalg.norm(pts - ref, axis=1)
                entry["peak_tracking_error"] = float(np.nanmax(err)) if np.isfinite(err).any() \
                    else None
            # the nominal path: the body's straight segment, or the move's lift-off, crossing
            # and approach (its targets lie on the corners and along the pieces)
            nominal = np.vstack([wp.start[:3], run.plan.target[
                wp.first_target:wp.first_target + wp.n_targets, :3]])
            dev = np.min([segment_distance3(pts, a, b)
                          for a, b in zip(nominal[:-1], nominal[1:])], axis=0)
            entry["peak_path_deviation"] = float(dev.max())
            entry["final_error"] = float(np.linalg.norm(pts[-1] - wp.end[:3]))
        if reached:
            prev_reach = reach_time
        out.append(entry)
    return out


def boom_loads(data: dict, scenario) -> dict:
    """Per boom: the largest tension and lateral load of the log and the least factor of safety
    (today's structure model, :func:`reachbot.model.structure.boom_fos`, with the lateral load's
    magnitude on the section's weaker axis: conservative in 3D)."""
    from reachbot.model.structure import boom_fos

    args = scenario.robot.boom.section().fos_args()
    out = []
    for i in range(scenario.n_booms):
        b = data[f"b{i}"]
        ten = data[f"tension{i}"]
        lat = data[f"lateral{i}"]
        att = data[f"attached{i}"] > 0.5
        fos = np.array([boom_fos(b[k], ten[k], lat[k], *args)[0] if att[k] else np.inf
                        for k in range(len(b))])
        k = int(np.argmin(fos)) if len(fos) else 0
        out.append({"boom": i, "max_tension": float(ten.max()) if len(ten) else 0.0,
                    "max_compression": float(-ten.min()) if len(ten) else 0.0,
                    "max_lateral": float(lat.max()) if len(lat) else 0.0,
                    "least_fos": float(fos[k]) if len(fos) else None,
                    "least_fos_time": float(data["t"][k]) if len(fos) else None})
    return {"booms": out,
            "least_fos": min((e["least_fos"] for e in out if e["least_fos"] is not None),
                             default=None)}


def run_metrics3(data: dict, run, scenario) -> dict:
    """Everything ``metrics.json`` holds for a 3D run (the planar keys where they mean the same).

    Returns
    -------
    dict
        ``dimension`` (3), ``scenario``, ``status``, ``sim_time`` (s), ``steps``, ``seed``,
        ``waypoints`` (:func:`waypoint_metrics3`), ``totals`` (counts, body path length, peak
        efforts), ``clipped_fraction`` (share of steps each joint's command was clipped:
        ``torque_az{i}``, ``torque_el{i}``, ``force{i}``), ``loads`` (:func:`boom_loads`) and
        ``holding`` (effort use of holding the body against gravity at each planned stance,
        ``pinv`` and the best distribution, :func:`reachbot.planning.feasibility3d.hold_report`;
        a quality, reported), ``distribution`` (method; steps on which ``pretension`` or
        ``qp`` was not optimal and ``H^dagger`` was used, and the first such time) and
        ``grips`` (:func:`grip_metrics`: grasp failure, release, re-grasp, lost stance).
    """
    from reachbot.planning.feasibility3d import hold_report

    wps = waypoint_metrics3(data, run)
    steps = max(run.steps, 1)
    n = scenario.n_booms
    clipped = {}
    for i in range(n):
        for j, name in enumerate(("torque_az", "torque_el", "force")):
            clipped[f"{name}{i}"] = float(run.clip_count[i, j] / steps)
    body = np.column_stack([data["body_x"], data["body_y"], data["body_z"]])
    path = float(np.sum(np.linalg.norm(np.diff(body, axis=0), axis=1))) if len(body) else 0.0

    def peak(name):
        vals = [np.abs(data[f"{name}{i}"]) for i in range(n)]
        return float(np.nanmax(vals)) if len(data["t"]) else 0.0

    return {
        "dimension": 3,
        "scenario": scenario.name,
        "status": L.STATUS_NAMES.get(run.status, str(run.status)),
        "sim_time": run.steps * run.dt,
        "steps": run.steps,
        "seed": scenario.sim.seed,
        "waypoints": wps,
        "totals": {"waypoints": len(wps), "waypoints_reached": sum(w["reached"] for w in wps),
                   "targets": len(run.plan.kind),
                   "targets_reached": int((run.reached_step >= 0).sum()),
                   "traversal_time": wps[-1]["reach_time"] if wps and wps[-1]["reached"]
                   else None,
                   "body_path_length": path, "peak_force": peak("force"),
                   "peak_torque": max(peak("torque_az"), peak("torque_el")),
                   "clipped_steps_any": int(run.clip_count.sum())},
        "clipped_fraction": clipped,
        "loads": boom_loads(data, scenario),
        "holding": hold_report(scenario),
        "distribution": {
            "method": scenario.controller.distribution,
            "nonoptimal_steps": run.distribution.get("bad_steps", 0),
            "first_nonoptimal_time": (None if run.distribution.get("first_bad_step", -1) < 0
                                      else run.distribution["first_bad_step"] * run.dt)},
        "gravity": list(scenario.world.gravity),
        "grips": grip_metrics(data, run, scenario),
    }


def grip_metrics(data: dict, run, scenario) -> dict:
    """What happened to the grips (the planar ``safety.grips`` of
    :func:`reachbot.analysis.metrics.safety_metrics`): ``least_grip_margin`` (N, the 3D cone
    margin over the logged rows and anchored grips; ``None`` if none, e.g. on the MuJoCo plant)
    with its ``least_grip_margin_boom`` and ``least_grip_margin_time`` (s), ``failure`` (the scenario's forced
    failure: boom, waypoint, delay, or ``None``), ``failure_fired``, ``release_time`` (s) /
    ``release_boom`` / ``release_cause`` (``"forced"`` or ``"slip"``) of the first grip that let
    go, ``regrasp_time`` (s), ``slips`` (grips that let go because their cone was exceeded),
    ``lost_boom`` and ``lost_cause`` (``"slip"``, ``"forced"`` or ``"plan"``) when the stance
    was lost."""
    from reachbot.analysis.metrics import grip_events

    g = run.grips
    t = data["t"]
    margins = np.array([data[f"grip_margin{i}"] for i in range(scenario.n_booms)])
    least = where = None
    if margins.size and np.isfinite(margins).any():
        where = np.unravel_index(int(np.nanargmin(margins)), margins.shape)
        least = float(margins[where])
    events = grip_events(run, scenario.failure)
    events["lost_boom"] = g["lost_boom"] if g["lost_boom"] >= 0 else None
    return {
        "least_grip_margin": least,
        "least_grip_margin_boom": None if where is None else int(where[0]),
        "least_grip_margin_time": None if where is None else float(t[int(where[1])]),
        **events,
        "lost_cause": g["lost_cause"],
    }
