"""The pull task of the paper (Section 3A, Figure ``manipulation``), in both dimensions and on
every plant: one anchored boom pulls the anchor it holds (the target) away from the wall along
the anchor's surface normal, while the body holds its pose.

A pull waypoint (``[[waypoint]] pull = {boom = B, force = F, duration = T}``) is the stage
:data:`reachbot.simulation.layout.PULL`. Its physics is that of a body stage (every boom
anchored, the body under their efforts); what differs is the controller: the body's
computed-torque wrench ``w_d`` (the pose held) is met by the force distribution with boom
``B``'s contact force a known term,

    x_B = -F(t) n_B,        sum_{i != B} G_i x_i = w_d - G_B x_B,

where ``x_i`` is the wall's force on boom ``i``'s tip (:mod:`reachbot.model.grasp`), ``n_B``
the unit normal at ``B``'s anchor (out of the wall, into the free space) and ``G_i`` the contact
map (``G_i x = (x, r_i x x)`` about the centre of mass). So boom ``B`` pulls its anchor with
``F(t)`` along ``n_B`` (its tip force on the anchor is ``-x_B``), the grip's reaction is fixed,
and the other booms balance the rest by whichever distribution the scenario names (``pinv``,
``weighted``, ``pretension``, ``qp``). The force is ramped in by a smooth step over the first
:data:`RAMP_FRACTION` of ``T`` (:func:`pull_force`) so the body is not jerked; the waypoint ends
after ``T`` (:func:`pull_over`), not on a tolerance.

The plan carries the pull as its stage (``plan_kind``), its boom (``plan_boom``), the anchor it
holds (``plan_anchor``), the pose to hold (``plan_target``) and ``(F, T)`` (``plan_pull``,
shape (K, 2), N and s; zero for other targets), the same arrays in every plant.
"""

from __future__ import annotations

import math

from reachbot._jit import jit

#: The share of the pull's duration over which its force is ramped in.
RAMP_FRACTION = 0.2


@jit
def smooth_step(s):
    """The quintic smooth step ``6 s^5 - 15 s^4 + 10 s^3`` on ``[0, 1]`` (0 before, 1 after):
    zero first and second derivatives at both ends, so the ramped force has no jump in its
    rate."""
    if s <= 0.0:
        return 0.0
    if s >= 1.0:
        return 1.0
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


@jit
def pull_force(force, duration, elapsed):
    """The pull's force ``elapsed`` seconds into the waypoint, N: ``force`` (N) ramped in by
    :func:`smooth_step` over the first :data:`RAMP_FRACTION` of ``duration`` (s)."""
    ramp = RAMP_FRACTION * duration
    if ramp <= 0.0:
        return force
    return force * smooth_step(elapsed / ramp)


@jit
def pull_steps(duration, dt):
    """Whole steps of ``dt`` (s) that a pull of ``duration`` (s) lasts."""
    return int(math.ceil(duration / dt - 1e-9))


@jit
def pull_over(plan_pull, k, elapsed_steps, dt):
    """Whether pull target ``k`` (``plan_pull[k] = (F, T)``) has lasted its duration after
    ``elapsed_steps`` steps of ``dt``."""
    return elapsed_steps >= pull_steps(plan_pull[k, 1], dt)
