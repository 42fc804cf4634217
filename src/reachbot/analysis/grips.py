"""How close a simulated traversal came to pulling its grips off: the largest load each held grip
carried, and the probability that every grip held it under a strength model."""

from __future__ import annotations

import numpy as np

from reachbot.model.grasp import boom_tip_force
from reachbot.model.gripper import strength_utilisation
from reachbot.model.stance_quality import grip_hold_probability


def grip_holds(result, strength=None) -> dict:
    """The largest load on each grip of a run, and the probability that none failed.

    For every logged row where boom ``i`` is anchored, the force of the wall on the end-effector
    is ``-(f u_i + (tau / b) u_perp_i)`` (:func:`reachbot.model.grasp.boom_tip_force` of the
    applied efforts). Per grip (a boom on an anchor, over its whole hold) the row of largest
    utilisation at the mean strengths is kept; the probability that the grip holds that load is
    :func:`reachbot.model.stance_quality.grip_hold_probability`, and the run's probability of
    no grip failure is their product (independent anchors).

    Parameters
    ----------
    result : reachbot.api.SimulationResult
    strength : array_like, shape (N, 4), optional
        ``(mu_n, sigma_n, mu_t, sigma_t)`` per anchor, N; default the scenario's
        ``world.anchor_strength`` (None: only the loads are reported).

    Returns
    -------
    dict
        ``grips``: one entry per (boom, anchor) hold, ``{"boom", "anchor", "pull", "shear",
        "utilisation", "probability"}`` (N; utilisation at the mean strengths);
        ``least_probability``, ``probability_no_failure`` (None without a strength model) and
        ``largest_utilisation``.
    """
    sc = result.scenario
    data = result.data
    st = strength if strength is not None else sc.world.anchor_strength
    st = None if st is None else np.asarray(st, float).reshape(-1, 4)
    anchors = np.asarray(sc.world.anchors, float)
    normals = result.run.anchor_normals if hasattr(result.run, "anchor_normals") else None
    if normals is None:
        from reachbot.simulation.runner import scenario_anchor_normals

        normals = scenario_anchor_normals(sc)
    corners = sc.robot.shoulders()
    x, y, phi = data["body_x"], data["body_y"], data["body_phi"]
    c, s = np.cos(phi), np.sin(phi)
    holds = {}
    for i in range(len(corners)):
        on = data[f"attached{i}"] > 0.5
        if not on.any():
            continue
        tx, ty = data[f"tip{i}_x"][on], data[f"tip{i}_y"][on]
        # the anchor each row's grip is on: the nearest to the logged tip
        d = np.hypot(tx[:, None] - anchors[None, :, 0], ty[:, None] - anchors[None, :, 1])
        which = np.argmin(d, axis=1)
        sx = x[on] + c[on] * corners[i, 0] - s[on] * corners[i, 1]
        sy = y[on] + s[on] * corners[i, 0] + c[on] * corners[i, 1]
        b = np.hypot(tx - sx, ty - sy)
        ux, uy = (tx - sx) / b, (ty - sy) / b
        fx, fy = boom_tip_force(ux, uy, b, data[f"force{i}"][on], data[f"torque{i}"][on])
        wall = np.stack([-fx, -fy], axis=1)              # force of the wall on the end-effector
        n = normals[which]
        pull = np.maximum(0.0, -np.sum(n * wall, axis=1))
        shear = np.abs(-n[:, 1] * wall[:, 0] + n[:, 0] * wall[:, 1])
        if st is not None:
            util = strength_utilisation(n, wall, st[which, 0], st[which, 2])
        else:
            util = np.hypot(pull, shear)
        for a in np.unique(which):
            rows = np.flatnonzero(which == a)
            k = rows[int(np.argmax(util[rows]))]
            key = (i, int(a))
            if key not in holds or util[k] > holds[key]["utilisation"]:
                holds[key] = {"boom": i, "anchor": int(a), "pull": float(pull[k]),
                              "shear": float(shear[k]),
                              "utilisation": float(util[k]) if st is not None else None}
    out = list(holds.values())
    prob = None
    if st is not None:
        for h in out:
            row = st[h["anchor"]]
            h["probability"] = float(grip_hold_probability(h["pull"], h["shear"], row[0], row[1],
                                                           row[2], row[3]))
        prob = float(np.prod([h["probability"] for h in out])) if out else 1.0
    return {"grips": out, "probability_no_failure": prob,
            "least_probability": min((h["probability"] for h in out), default=None)
            if st is not None else None,
            "largest_utilisation": max((h["utilisation"] for h in out), default=None)
            if st is not None else None}
