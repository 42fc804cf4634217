"""An independent check of a timed plan: every limit, sampled finer than the optimiser's grid.

:func:`check_plan` samples each piece's time parametrisation (``toppra``'s spline, the
trajectory a controller would track) at ``factor`` times the grid's resolution and recomputes,
at every sample, the demand from the sampled motion with the package's own dynamics, not from
the optimiser's affine rows: the planar computed-torque law's feed-forward wrench
(:func:`reachbot.control.body.desired_wrench` with zero error: ``M q''``); in 3D the weight and
the inertial wrench ``m (p'' - g)``, ``I_w omega' + omega x I_w omega``
(:func:`reachbot.model.spatial.inertia_times`, :func:`~reachbot.model.spatial.gyroscopic_moment`);
for a move, the tip's ``m_e (p'' - g)``. Its cost is the use of
:mod:`reachbot.trajectory.loads` (the controller's distribution, every joint effort, every
boom's factor of safety and every grip cone). Speeds are compared with their bounds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


#: Most samples one check evaluates: past it, fewer per grid interval (at least 2), and the
#: report says how many (``factor``).
MAX_SAMPLES = 100_000


@dataclass
class CheckReport:
    """What :func:`check_plan` found.

    Attributes
    ----------
    max_use : float
        The largest use ``rho`` over every sample (``<= 1``: every limit met; the optimiser
        aims at ``<= 1 - margin``).
    worst : dict
        ``{"waypoint", "kind", "t"}`` of the sample with ``max_use``.
    max_speed_ratio : float
        Largest speed over its bound (body speed, turn rate, tip speed).
    samples : int
    t, use, speed, piece, power : numpy.ndarray, shape (samples,)
        Per sample: time from the traversal's start (s), use, speed over its bound, the
        index of its piece, and the joints' ``sum |tau q_dot|`` (W).
    energy_J : float
        ``integral sum |tau q_dot| dt`` over the traversal (trapezoids per piece), J: the
        energy the joints spend, as :func:`reachbot.analysis.energy.joint_energy` counts it
        for a run.
    """

    max_use: float
    worst: dict
    max_speed_ratio: float
    samples: int
    t: np.ndarray = None
    use: np.ndarray = None
    speed: np.ndarray = None
    piece: np.ndarray = None
    power: np.ndarray = None
    energy_J: float = math.nan
    factor: int = 0

    def facts(self) -> dict:
        return {"max_use": self.max_use, "worst": self.worst,
                "max_speed_ratio": self.max_speed_ratio, "samples": self.samples,
                "samples_per_grid_interval": self.factor, "energy_J": self.energy_J}


def sample_demand(loads, piece, q, qd, qdd) -> tuple:
    """The demand (wrench or tip force), the body pose and the tip at one sample of a piece
    (path coordinates ``q``, ``q'``, ``q''`` in time), from the package's dynamics."""
    three = loads.dof == 6
    if piece.kind == "body":
        if three:
            from reachbot.model.rotations import quat_multiply, quat_to_matrix, rotvec_to_quat
            from reachbot.model.spatial import gyroscopic_moment, inertia_times

            q_start = piece.pose[3:]
            qa = quat_multiply(q_start, rotvec_to_quat(q[3:] - piece.q0[3:]))
            R = quat_to_matrix(qa)
            R0 = quat_to_matrix(q_start)
            w, wd = R0 @ qd[3:], R0 @ qdd[3:]      # a turn about one fixed axis
            m = np.array(inertia_times(R, loads.inertia, *wd)) + \
                np.array(gyroscopic_moment(R, loads.inertia, *w))
            d = np.concatenate([loads.mass * (qdd[:3] - loads.gravity), m])
            return d, np.concatenate([q[:3], qa]), None
        from reachbot.control.body import desired_wrench

        state = np.concatenate([q, qd])
        ref = np.concatenate([q, qd, qdd])
        zero = np.zeros(3)
        d = np.array(desired_wrench(loads.mass, loads.inertia, zero, zero, state, ref))
        return d, q, None
    d = loads.ee_mass * (qdd - loads.gravity[:len(qdd)])
    return d, piece.pose, q


def piece_samples(loads, piece, bounds, factor: int = 10, scale: float = 1.0,
                  power: bool = False):
    """One piece sampled at ``factor`` times its grid's resolution, run ``scale`` times faster:
    ``(t, use, speed)`` arrays (local time, s; the use; speed over its bound), and with
    ``power`` a fourth, the joints' ``sum |tau q_dot|`` (W): each sample's efforts times the
    joint rates (the joints of every boom at every sample, differentiated in time, second
    order)."""
    n = max(2, factor * (len(piece.grid) - 1) + 1)
    t = np.linspace(0.0, piece.duration, n)
    q, qd, qdd = (piece.trajectory(t, order) for order in (0, 1, 2))
    three = loads.dof == 6
    use = np.empty(n)
    speed = np.empty(n)
    everyone = np.ones(loads.model.n_booms, bool)
    if power:
        efforts = np.empty((n,) + loads.efforts.shape)
        joints = np.empty_like(efforts)
    for j in range(n):
        d, pose, tip = sample_demand(loads, piece, q[j], qd[j] * scale, qdd[j] * scale ** 2)
        if piece.kind == "body":
            use[j] = loads.hold_use(pose, piece.stance, everyone, d)
            pos = np.linalg.norm(qd[j][:3] if three else qd[j][:2])
            rate = np.linalg.norm(qd[j][3:]) if three else abs(qd[j][2])
            speed[j] = scale * max(pos / bounds.body, rate / bounds.rate)
        else:
            use[j] = loads.tip_use(pose, piece.stance, piece.boom, tip, d)
            speed[j] = scale * float(np.linalg.norm(qd[j])) / bounds.tip
        if power:
            efforts[j] = loads.efforts
            joints[j] = loads.joint_values(pose, piece.stance, piece.boom, tip)
    if not power:
        return t / scale, use, speed
    angles = [0, 1] if loads.dof == 6 else [1]          # unwrapped before differentiating
    joints[..., angles] = np.unwrap(joints[..., angles], axis=0)
    rates = np.gradient(joints, t / scale, axis=0) if n > 1 else np.zeros_like(joints)
    return t / scale, use, speed, np.sum(np.abs(efforts * rates), axis=(1, 2))


def check_plan(plan, factor: int = 10, scale: float = 1.0) -> CheckReport:
    """Check a :class:`~reachbot.trajectory.optimise.TrajectoryPlan` (module notes).

    Parameters
    ----------
    plan : TrajectoryPlan
    factor : int
        Samples per grid interval of each piece, at most (fewer where the plan has more than
        :data:`MAX_SAMPLES` of them in all; the report's ``factor`` is the one used).
    scale : float
        Run the plan ``scale`` times faster (speeds times ``scale``, accelerations times
        ``scale ** 2``): a least-time plan run faster must break a limit somewhere.
    """
    from reachbot.trajectory.loads import loads_of

    from reachbot.trajectory.loads import GRIP_PROBABILITY

    loads = loads_of(plan.scenario, plan.fos, plan.grip_probability or GRIP_PROBABILITY)
    intervals = sum(len(p.grid) - 1 for p in plan.pieces)
    factor = int(max(2, min(factor, MAX_SAMPLES // max(intervals, 1))))
    ts, uses, speeds, which, powers = [], [], [], [], []
    t0 = energy = 0.0
    for i, p in enumerate(plan.pieces):
        t, use, speed, pw = piece_samples(loads, p, plan.bounds, factor, scale, power=True)
        ts.append(t0 + t)
        uses.append(use)
        speeds.append(speed)
        powers.append(pw)
        which.append(np.full(len(t), i))
        energy += float(np.sum(0.5 * (pw[1:] + pw[:-1]) * np.diff(t)))
        t0 += p.duration / scale
    t, use, speed, which, power = (np.concatenate(v) for v in (ts, uses, speeds, which, powers))
    k = int(np.argmax(use))
    worst = plan.pieces[int(which[k])]
    where = {"waypoint": worst.waypoint, "kind": worst.kind, "t": float(t[k])}
    return CheckReport(float(use[k]), where, float(speed.max()), len(t), t, use, speed, which,
                       power, energy, factor)


__all__ = ["MAX_SAMPLES", "CheckReport", "check_plan", "piece_samples", "sample_demand"]
