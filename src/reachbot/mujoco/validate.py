"""Cross-validation: the same scenario on our analytic plant and on MuJoCo, compared.

Both runs use the same plan, controller, state machine and noise sequence
(:func:`reachbot.api.simulate` and :func:`reachbot.api.simulate_mujoco`); only the
plant differs. Their logs are compared at the same instants (rows at the same step), and each
row is counted in the waypoint our plant was tracking then. Reported per waypoint, per stage kind
and over the whole traversal:

- body pose difference: position (m) and heading (rad; in 3D the rotation angle between the
  attitudes);
- tip position difference, largest over the booms (m);
- MuJoCo's constraint drift: distance of an anchored tip from its grip point (m);
- commanded-effort difference, largest over the booms: prismatic force (N), revolute torque (N m);
- the reach-time offset of each waypoint (MuJoCo minus ours, s).

What differs, and why
---------------------
With RK4 the plants integrate the same equations, so what differs is what MuJoCo cannot leave
out: booms with mass (it rejects moving bodies without mass and inertia; ours are massless),
end-effectors with a tiny rotational inertia, and soft grip constraints (a few micrometres of
drift just after a gripper closes on a still-moving tip, nanometres otherwise). The boom mass
dominates and acts linearly: on one body move the bodies differ by 2.2e-6 m at 1e-3 kg per boom,
2.2e-7 m at 1e-4 kg and 2.5e-9 m at the default 1e-6 kg.

Compared at equal times, a second, larger effect appears once those perturbations move a target
switch. The controller moves on to the next intermediate target when a threshold test on
position and speed passes; near it the speed falls slowly, so a velocity perturbation ``dv``
moves the switch by ``dv / |dv/dt|``, and a whole step once that exceeds half a step. After a
shifted switch both runs follow the same path displaced in time, and they differ by the body's
speed times the accumulated shift. On the coupled hallway traversal: 1e-2 kg booms shift 262 of
327 targets by up to 87 ms (7.6 mm), 1e-3 kg shift 152 by up to 11 ms (0.96 mm); from 1e-4 kg
down no target moves and the bodies agree within 3e-7 m (4e-9 m at 1e-6 kg). The report's reach
offsets show which case a run is in.

``sim.integrator = "euler"`` adds a third: ours is explicit Euler, MuJoCo's is semi-implicit,
and two first-order integrators differ by O(dt) (millimetres on the short scenario).

In 3D (:mod:`reachbot.mujoco.plant3d`, always coupled) the same holds, with two more parts.
On the whole ``module`` traversal (660.7 s, 261 targets, zero gravity) at the default 1e-6 kg
per boom link the bodies agree within 5.9e-9 m and the tips within 6.1e-9 m, every target reached
at the same step. On ``lava-tube`` (760.7 s, 342 targets, Mars gravity) the bodies differ by
6.4e-7 m: MuJoCo's eight boom links weigh 3e-5 N that our controller does not compensate, and
its position gain holds them with a sag of ``2 n m_link g / (m K_P)`` = 6.2e-7 m (linear in the
boom mass; 1.6e-9 m at 1e-9 kg); its tips differ by 3.3e-7 m, the soft grip constraints' give
under the boom loads (0.29 um). The end-effectors' rotational inertia matters more than in the
plane (the end-effector turns with both shoulder joints): at the planar 1e-6 kg m^2 one
end-effector switch of ``module`` moved by a step and 138 of 261 followed (0.18 mm), hence
:data:`reachbot.mujoco.mjcf.EE_INERTIA` ``[3]`` = 1e-9 kg m^2. The boom mass too: 1e-4 kg per link
shifts 188 of the 261 targets by up to 8 ms (0.70 mm). A closing gripper: the MuJoCo plant
stops the end-effector as ours does (``stop_tip``); left to the soft constraint the tip settles
3.7 um off its grip point (the bodies do not notice: 6.1e-9 m).

Grips that let go, the force distributions, any planar boom count
-----------------------------------------------------------------
Both plants take the same decisions from the same state machine and slip test, so a run with a
``[failure]``, ``sim.grip_release``, the ``pretension`` or ``qp`` distribution or a planar robot
of 3 to 16 booms is compared like a nominal one; :attr:`ValidationResult.compared` (and
``validation.json``'s ``compared``) names what the run exercises and gives both runs' grip and
distribution events, with whether they are the same. Measured (``reachbot validate``, boom
links 1e-6 kg): ``module`` with boom 0 failing 5 s into its first body move (released at step
5000, re-gripped at step 22868 on both plants) within 7.2e-9 m, ``module`` with ``qp`` within
5.9e-9 m (the same 19001 steps on which the QP fell back to ``H^dagger`` on both), the planar
six-boom robot (``tests/data/six_booms.toml``) within 3.8e-9 m, every target on the same step;
``lava-tube`` with ``qp`` within 8.7e-5 m (tips 1.7e-4 m): there the boom links' weight (the
6e-7 m sag above) moved target switches by one step (1 ms), the threshold effect described
above.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from reachbot.mujoco.mjcf import BOOM_MASS
from reachbot.planning.waypoints import BODY, PULL, STAGE_NAMES

#: Agreement of the body trajectories the issue asks for on the default traversal, m.
TOLERANCE = 1e-3

#: Quantities compared (both dimensions), with their report label and unit scale. The attitude
#: difference is the rotation angle between the two attitudes (in the plane, the heading
#: difference wrapped to [0, pi]); the torque, the largest over every revolute joint.
QUANTITIES = (
    ("body_position", "body pos (mm)", 1e3),
    ("body_attitude", "attitude (mrad)", 1e3),
    ("tip_position", "tips (mm)", 1e3),
    ("drift", "MuJoCo drift (um)", 1e6),
    ("force_cmd", "force cmd (N)", 1.0),
    ("torque_cmd", "torque cmd (N m)", 1.0),
)


def _nanmax(values) -> float | None:
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    return float(v.max()) if v.size else None


def compared_features(sc) -> dict:
    """What a validation of ``sc`` compares besides the nominal motion (both dimensions).

    Returns
    -------
    dict
        ``dimension`` (2 or 3), ``booms`` (count), ``distribution`` (``controller.distribution``),
        ``failure`` (the ``[failure]`` table as a dict, or ``None``), ``grip_release``
        (``sim.grip_release``), ``grip_loss_detection`` (s) and ``regrasp``.
    """
    failure = sc.failure.model_dump() if sc.failure is not None else None
    return {"dimension": sc.dimension, "booms": sc.n_booms,
            "distribution": sc.controller.distribution, "failure": failure,
            "grip_release": bool(sc.sim.grip_release),
            "grip_loss_detection": float(sc.controller.grip_loss_detection),
            "regrasp": bool(sc.controller.regrasp)}


def aligned_rows(a: dict, b: dict, dt: float):
    """Row indices of two logs at the same step: ``(ia, ib)``."""
    sa = np.rint(a["t"] / dt).astype(np.int64)
    sb = np.rint(b["t"] / dt).astype(np.int64)
    # (rows are unique per step; np.unique only guards against a repeated final row)
    _, ia = np.unique(sa, return_index=True)
    _, ib = np.unique(sb, return_index=True)
    _, ja, jb = np.intersect1d(sa[ia], sb[ib], return_indices=True)
    return ia[ja], ib[jb]


def _attitudes(d: dict, rows, dimension: int) -> np.ndarray:
    """The body attitudes of a log's ``rows`` as unit quaternions ``(w, x, y, z)``, shape
    (rows, 4) (a planar heading ``phi`` is the rotation by ``phi`` about z)."""
    if dimension == 3:
        return np.column_stack([d[f"body_q{c}"][rows] for c in "wxyz"])
    half = 0.5 * np.asarray(d["body_phi"][rows], float)
    zero = np.zeros_like(half)
    return np.column_stack([np.cos(half), zero, zero, np.sin(half)])


def differences(a: dict, b: dict, ia, ib, n_booms: int, dimension: int) -> dict:
    """Per aligned row of two logs of one scenario (either dimension): the compared quantities
    of :data:`QUANTITIES` over ``n_booms`` booms, except the drift (m, rad, N, N m)."""
    axes = "xyz"[:dimension]
    pos = np.sqrt(sum((a[f"body_{c}"][ia] - b[f"body_{c}"][ib]) ** 2 for c in axes))
    qa, qb = _attitudes(a, ia, dimension), _attitudes(b, ib, dimension)
    # rotation angle of conj(qa) (x) qb, by atan2 (acos of the dot product loses half the digits)
    w = np.sum(qa * qb, axis=1)
    v = (qa[:, :1] * qb[:, 1:] - qb[:, :1] * qa[:, 1:] - np.cross(qa[:, 1:], qb[:, 1:]))
    attitude = 2.0 * np.arctan2(np.linalg.norm(v, axis=1), np.abs(w))
    tips = np.max([np.sqrt(sum((a[f"tip{i}_{c}"][ia] - b[f"tip{i}_{c}"][ib]) ** 2
                               for c in axes)) for i in range(n_booms)], axis=0)
    force = np.max([np.abs(a[f"force_cmd{i}"][ia] - b[f"force_cmd{i}"][ib])
                    for i in range(n_booms)], axis=0)
    revolute = ("torque_cmd",) if dimension == 2 else ("torque_az_cmd", "torque_el_cmd")
    torque = np.max([np.abs(a[f"{j}{i}"][ia] - b[f"{j}{i}"][ib])
                     for i in range(n_booms) for j in revolute], axis=0)
    return {"t": a["t"][ia], "waypoint": a["waypoint"][ia], "stage": a["stage"][ia],
            "body_position": pos, "body_attitude": attitude, "tip_position": tips,
            "force_cmd": force, "torque_cmd": torque}


@dataclass
class ValidationResult:
    """Both runs and their comparison.

    Attributes
    ----------
    scenario : reachbot.scenario.Scenario
        The scenario both plants ran (with the end-effector stage mode applied).
    analytic, mujoco : reachbot.api.SimulationResult
        Our plant's run and MuJoCo's.
    diff : dict of numpy.ndarray
        Per aligned row: time, waypoint and stage (ours), and the compared quantities (m, rad, N,
        N m).
    waypoints : list of dict
        Per waypoint: ``number``, ``kind``, the maxima of :data:`QUANTITIES` (SI units, ``None``
        where nothing was compared) and ``reach_offset`` (s, MuJoCo minus ours).
    stages : dict
        The maxima per stage kind (``"body"``, ``"end_effector"``) and over the whole traversal
        (``"all"``).
    boom_mass : float
        Boom mass of the MuJoCo model, kg.
    tolerance : float
        Body agreement asked for, m.
    wall_time : dict
        Seconds each run took.
    quantities : tuple
        What was compared: :data:`QUANTITIES`.
    """

    scenario: object
    analytic: object
    mujoco: object
    diff: dict
    waypoints: list
    stages: dict
    boom_mass: float
    tolerance: float = TOLERANCE
    wall_time: dict = field(default_factory=dict)
    quantities: tuple = QUANTITIES

    @property
    def max_body_difference(self) -> float:
        """Largest body position difference over the traversal, m."""
        return self.stages["all"]["body_position"] or 0.0

    @property
    def agree(self) -> bool:
        """Whether both runs finished and the bodies agree within :attr:`tolerance`."""
        return (self.analytic.ok and self.mujoco.ok
                and self.max_body_difference <= self.tolerance)

    @property
    def compared(self) -> dict:
        """What the runs exercise (:func:`compared_features`) and whether both plants took the
        same decisions: ``grip_events`` and ``distribution_events`` of each run
        (:attr:`reachbot.simulation.runner.KernelRun.grips`, ``.distribution``: releases,
        re-grasps, slips, lost stances; steps on which the distribution was not optimal) with
        ``same`` (equal on every key, steps included)."""
        ga, gb = self.analytic.run.grips, self.mujoco.run.grips
        da, db = self.analytic.run.distribution, self.mujoco.run.distribution
        return {**compared_features(self.scenario),
                "grip_events": {"analytic": ga, "mujoco": gb, "same": ga == gb},
                "distribution_events": {"analytic": da, "mujoco": db, "same": da == db}}

    def compared_text(self) -> str:
        """:attr:`compared` in one sentence (the report's and the figure's)."""
        c = self.compared
        dt = self.scenario.sim.dt
        parts = [f"{c['booms']} booms", f"distribution {c['distribution']!r}"]
        f = c["failure"]
        if f is not None:
            parts.append(f"forced failure of boom {f['boom']} in waypoint {f['waypoint']} after "
                         f"{f['delay']:g} s")
        if c["grip_release"]:
            parts.append("grips let go when their cone is exceeded")
        g = c["grip_events"]["analytic"]
        if g["release_step"] >= 0:
            ev = (f"boom {g['release_boom']} let go ({g['release_cause']}) at "
                  f"t = {g['release_step'] * dt:.4g} s")
            if g["regrasp_step"] >= 0:
                ev += f", re-gripped at t = {g['regrasp_step'] * dt:.4g} s"
            if g["lost_boom"] >= 0:
                ev += f", stance lost by boom {g['lost_boom']} ({g['lost_cause']})"
            same = "on both plants" if c["grip_events"]["same"] else \
                "in ours (MuJoCo's differ: see validation.json)"
            parts.append(f"{ev} {same}")
        elif f is not None or c["grip_release"]:
            parts.append("no grip let go" + ("" if c["grip_events"]["same"] else
                                              " in ours (MuJoCo's differ)"))
        return "Compared: " + "; ".join(parts) + "."

    @property
    def max_reach_offset(self) -> float:
        """Largest reach-time offset of any intermediate target, s."""
        ra, rb = self.analytic.run.reached_step, self.mujoco.run.reached_step
        both = (ra >= 0) & (rb >= 0)
        if not both.any():
            return 0.0
        return float(np.max(np.abs(ra[both] - rb[both])) * self.scenario.sim.dt)

    def explanation(self) -> str:
        """A few sentences on the size and the cause of the differences."""
        body = self.max_body_difference
        lines = [(f"Body trajectories agree within {1e3 * body:.3g} mm over the traversal "
                  f"(asked: {1e3 * self.tolerance:g} mm; MuJoCo booms {self.boom_mass:g} kg, "
                  f"end-effector stage {self.scenario.sim.end_effector_stage!r}).")]
        if not (self.analytic.ok and self.mujoco.ok):
            lines.append(f"A run did not finish: ours: {self.analytic.message or 'done'}; "
                         f"MuJoCo: {self.mujoco.message or 'done'}.")
        off = self.max_reach_offset
        n_shift = int(np.sum(self.analytic.run.reached_step != self.mujoco.run.reached_step))
        if off > 0.0:
            lines.append(
                f"{n_shift} of {len(self.analytic.run.reached_step)} intermediate targets were "
                f"reached at a different step, by up to {1e3 * off:.0f} ms: the reach test is a "
                "threshold on position and speed, so the tiny plant differences (boom mass, "
                "soft grip constraints) shift a switch by whole steps, and the runs then differ "
                "by the body's speed times the shift. A smaller boom mass removes it "
                "(--boom-mass).")
        else:
            lines.append("Every intermediate target was reached at the same step in both plants; "
                         "what remains is the boom mass, the end-effectors' tiny rotational "
                         "inertia and the softness of MuJoCo's grip constraints.")
        if self.scenario.sim.integrator == "euler":
            lines.append("With sim.integrator = 'euler' the plants also integrate differently: "
                         "ours is explicit Euler, MuJoCo's Euler is semi-implicit (velocity "
                         "first); both are first-order, so they differ by O(dt), far more than "
                         "with RK4.")
        sc = self.scenario
        spatial = sc.dimension == 3
        if spatial and any(sc.world.gravity):
            # the boom links hang on the body; our controller compensates only the body's weight
            g = float(np.linalg.norm(sc.world.gravity))
            kp = min(sc.controller.body_kp[:3])
            sag = 2 * sc.n_booms * self.boom_mass * g / (sc.robot.body_mass * kp)
            lines.append(f"Under gravity MuJoCo's {2 * sc.n_booms} boom links weigh "
                         f"{2 * sc.n_booms * self.boom_mass * g:.3g} N that our controller does "
                         f"not know of; its position gain holds them with a sag of about "
                         f"{1e3 * sag:.3g} mm (2 n m_link g / (m K_P)).")
        c = self.compared
        if not (c["grip_events"]["same"] and c["distribution_events"]["same"]):
            lines.append("The plants did not take the same grip or distribution decisions "
                         "(validation.json, compared): a threshold (a slip margin, a reach test) "
                         "fell on a different step.")
        elif c["grip_events"]["analytic"]["release_step"] >= 0:
            lines.append("Both plants let the same grip go and gripped it again on the same "
                         "steps; in MuJoCo the freed end-effector moves with its boom (its grip "
                         "equality switched off).")
        drift = self.stages["all"]["drift"]
        if drift is not None and spatial:
            lines.append(f"MuJoCo's grip constraints hold the anchored tips within "
                         f"{1e6 * drift:.3g} um of their grip points (the soft constraints' give "
                         "under the boom loads; a closing gripper stops its end-effector as ours "
                         "does).")
        elif drift is not None:
            lines.append(f"MuJoCo's grip constraints drift by at most {1e6 * drift:.3g} um "
                         "(largest just after a gripper closes on a still-moving tip).")
        return " ".join(lines)

    def rows(self) -> list[tuple[str, dict]]:
        """Report rows: per waypoint, then per stage kind and overall."""
        out = []
        for w in self.waypoints:
            what = ("body" if w["kind"] == "body"
                    else f"EE boom {w['boom']} -> anchor {w['anchor']}" if w["kind"] == "end_effector"
                    else f"pull boom {w['boom']} on anchor {w['anchor']}")
            out.append((f"{w['number']}: {what}", w))
        out.append(("body stage", self.stages["body"]))
        out.append(("end-effector stage", self.stages["end_effector"]))
        if "pull" in self.stages:
            out.append(("pull stage", self.stages["pull"]))
        out.append(("whole traversal", self.stages["all"]))
        return out

    def table(self) -> str:
        """The comparison as a Markdown table."""
        head = ["waypoint"] + [label for _, label, _ in self.quantities] + ["reach offset (ms)"]
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for name, entry in self.rows():
            cells = [name]
            for key, _, scale in self.quantities:
                v = entry.get(key)
                cells.append("-" if v is None else f"{scale * v:.3g}")
            off = entry.get("reach_offset")
            cells.append("-" if off is None else f"{1e3 * off:+.0f}")
            lines.append("| " + " | ".join(cells) + " |")
        return "\n".join(lines)

    def markdown(self) -> str:
        """Title, table and explanation as Markdown."""
        sc = self.scenario
        return (f"# reachbot validate: {sc.name}\n\n"
                f"Our analytic plant against MuJoCo {self.mujoco._versions.get('mujoco', '')}, "
                f"same controller and plan; end-effector stage {sc.sim.end_effector_stage!r}, "
                f"dt = {sc.sim.dt:g} s, {sc.sim.integrator}; MuJoCo booms {self.boom_mass:g} kg. "
                f"{self.compared_text()}\n\n"
                f"{self.table()}\n\n{self.explanation()}\n")

    def to_dict(self) -> dict:
        """The report as JSON-ready data (SI units)."""
        return {"scenario": self.scenario.name,
                "end_effector_stage": self.scenario.sim.end_effector_stage,
                "boom_mass": self.boom_mass, "tolerance": self.tolerance, "agree": self.agree,
                "max_body_difference": self.max_body_difference,
                "max_reach_offset": self.max_reach_offset,
                "compared": self.compared,
                "analytic": {"status": self.analytic.metrics["status"],
                             "message": self.analytic.message,
                             "sim_time": self.analytic.metrics["sim_time"]},
                "mujoco": {"status": self.mujoco.metrics["status"],
                           "message": self.mujoco.message,
                           "sim_time": self.mujoco.metrics["sim_time"],
                           **self.mujoco.metrics.get("mujoco", {})},
                "wall_time": self.wall_time,
                "waypoints": self.waypoints, "stages": self.stages,
                "explanation": self.explanation(), "versions": self.mujoco._versions}

    def figure(self):
        """Overlay figure: both traversals (in the plane, or two views of the 3D paths), and the
        differences over time."""
        from reachbot.mujoco.figure import plot_validation

        return plot_validation(self)

    def save(self, out: str | Path, runs: bool = True) -> Path:
        """Write ``validation.md``, ``validation.json``, ``overlay.png`` and (``runs``) both run
        folders (``analytic/``, ``mujoco/``, without figures) into ``out``.

        The folder is built under a temporary name and moved into place; an existing ``out``
        is replaced only if it is a reachbot validation folder (or empty).

        Raises
        ------
        reachbot.errors.OutputError
            A bad place (see :func:`reachbot.outputs.check_folder`) or a failed write.
        """
        from reachbot.figures._style import save_figure
        from reachbot.outputs import json_text, replace_folder

        with replace_folder(out, "validation", field="out") as tmp:
            (tmp / "validation.md").write_text(self.markdown())
            (tmp / "validation.json").write_text(json_text(self.to_dict(), indent=2) + "\n")
            save_figure(self.figure(), tmp / "overlay.png")
            if runs:
                self.analytic.save(tmp / "analytic", figures=False)
                self.mujoco.save(tmp / "mujoco", figures=False)
        return Path(out)


def _maxima(diff: dict, mask: np.ndarray, drift: np.ndarray | None,
            quantities: tuple = QUANTITIES) -> dict:
    entry = {key: _nanmax(diff[key][mask]) for key, _, _ in quantities if key != "drift"}
    entry["drift"] = None if drift is None else _nanmax(drift)
    return entry


def compare(analytic, mujoco, tolerance: float = TOLERANCE, boom_mass: float | None = None,
            wall_time: dict | None = None) -> ValidationResult:
    """Compare two finished runs of one scenario (ours first, MuJoCo's second).

    ``boom_mass`` (kg) is only reported; by default it is read from MuJoCo's metrics.
    """
    sc = analytic.scenario
    if boom_mass is None:
        boom_mass = mujoco.metrics.get("mujoco", {}).get("boom_mass", BOOM_MASS)
    a, b = analytic.data, mujoco.data
    ia, ib = aligned_rows(a, b, sc.sim.dt)
    quantities = QUANTITIES
    diff = differences(a, b, ia, ib, sc.n_booms, sc.dimension)
    drift_all = b.get("mj_constraint_drift", np.full(len(b["t"]), np.nan))
    dt = sc.sim.dt
    waypoints = []
    ra, rb = analytic.run.reached_step, mujoco.run.reached_step
    for wp in analytic.plan.waypoints:
        last = wp.first_target + wp.n_targets - 1
        mask = diff["waypoint"] == wp.number
        entry = {"number": wp.number, "kind": STAGE_NAMES[wp.kind],
                 "boom": None if wp.kind == BODY else int(wp.boom),
                 "anchor": None if wp.kind == BODY else int(wp.anchor)}
        entry.update(_maxima(diff, mask, drift_all[b["waypoint"] == wp.number], quantities))
        entry["reach_offset"] = (float((rb[last] - ra[last]) * dt)
                                 if ra[last] >= 0 and rb[last] >= 0 else None)
        waypoints.append(entry)
    stages = {}
    # the body and end-effector stages always, a pull stage where the plan has one
    kinds = [k for k, _ in enumerate(STAGE_NAMES)
             if k != PULL or any(w.kind == PULL for w in analytic.plan.waypoints)]
    for kind in kinds:
        name = STAGE_NAMES[kind]
        stages[name] = _maxima(diff, diff["stage"] == kind, drift_all[b["stage"] == kind],
                               quantities)
    stages["all"] = _maxima(diff, np.ones(len(diff["t"]), bool), drift_all, quantities)
    offsets = [w["reach_offset"] for w in waypoints if w["reach_offset"] is not None]
    stages["all"]["reach_offset"] = max(offsets, key=abs) if offsets else None
    for name in (STAGE_NAMES[k] for k in kinds):
        sel = [w["reach_offset"] for w in waypoints if w["kind"] == name and w["reach_offset"] is not None]
        stages[name]["reach_offset"] = max(sel, key=abs) if sel else None
    return ValidationResult(scenario=sc, analytic=analytic, mujoco=mujoco, diff=diff,
                            waypoints=waypoints, stages=stages, boom_mass=boom_mass,
                            tolerance=tolerance, wall_time=dict(wall_time or {}),
                            quantities=quantities)


def validate(scenario=None, out: str | Path | None = None, *, mode: str | None = "coupled",
             boom_mass: float = BOOM_MASS, tolerance: float = TOLERANCE, progress=None,
             **overrides) -> ValidationResult:
    """Run a scenario on both plants and compare them.

    Parameters
    ----------
    scenario : Scenario, str, pathlib.Path or None
        As for :func:`reachbot.api.simulate` (``None``: the default hallway).
    out : str, pathlib.Path or None
        If given, the report folder (see :meth:`ValidationResult.save`).
    mode : {"coupled", "frozen"} or None
        End-effector stage mode for both runs (``sim.end_effector_stage``); ``None`` keeps the
        scenario's. The default is ``"coupled"``, the physical one: the body is free while a boom
        moves, as it is in MuJoCo without the holding constraint.
    boom_mass : float
        Boom mass of the MuJoCo model, kg.
    tolerance : float
        Body agreement asked for, m (for :attr:`ValidationResult.agree`).
    progress : callable or None
        ``progress(plant, sim_time, targets_done, n_targets)``.
    **overrides
        Further dotted-key scenario overrides.

    Returns
    -------
    ValidationResult

    Raises
    ------
    reachbot.errors.OutputError
        If ``out`` cannot hold the report folder (checked before either plant runs).
    reachbot.errors.ScenarioError
        If the scenario (with overrides) is malformed or impossible.
    """
    from reachbot.api import simulate, simulate_mujoco
    from reachbot.scenario.loader import load_scenario
    from reachbot.scenario.schema import Scenario
    from reachbot.scenario.spatial import Scenario3D

    if mode is not None:
        overrides = {**overrides, "sim.end_effector_stage": mode}
    if isinstance(scenario, (Scenario, Scenario3D)):
        sc = scenario.with_overrides(**overrides) if overrides else scenario
    else:
        sc = load_scenario(scenario, **overrides)

    if out is not None:
        from reachbot.outputs import check_folder

        check_folder(out, "validation", field="out")
    def relay(plant):
        if progress is None:
            return None
        return lambda t, done, total: progress(plant, t, done, total)

    t0 = time.perf_counter()
    analytic = simulate(sc, progress=relay("analytic"))
    t1 = time.perf_counter()
    mujoco = simulate_mujoco(sc, progress=relay("mujoco"), boom_mass=boom_mass)
    t2 = time.perf_counter()
    result = compare(analytic, mujoco, tolerance=tolerance, boom_mass=boom_mass,
                     wall_time={"analytic": t1 - t0, "mujoco": t2 - t1})
    if out is not None:
        result.save(out)
    return result
