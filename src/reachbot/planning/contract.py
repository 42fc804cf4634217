"""The stance-model contract: what the generic planner asks of a robot in its world.

:class:`reachbot.planning.planner.StanceGraph` and its searches know stances (the anchor held by
each boom, a tuple of ints), body poses and costs, and nothing of geometry. Everything else they
ask a *stance model*, through the members of :class:`StanceModel`:
:class:`reachbot.planning.stance_model.PlanarStanceModel` (poses ``(x, y, phi)``, shape (3,))
and :class:`reachbot.planning.spatial_model.SpatialStanceModel` (poses
``(x, y, z, w, qx, qy, qz)``, shape (7,)) give them all.

Conventions of every member: poses stack as shape (K, pose size); ``booms`` and ``anchor_ids``
are sequences of the same length pairing a boom (0 to ``n_booms - 1``) with the index of the
anchor it holds in ``anchors``; a reason code is an int, 0 (``OK``) when nothing is in the way,
else a key of ``reasons``.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class StanceModel(Protocol):
    """A robot in its world as the stance planner sees it (a structural type: a model satisfies
    it by having these members, no base class needed).

    Attributes
    ----------
    n_booms : int
        Booms of the robot; a stance holds one anchor per boom.
    anchors : numpy.ndarray, shape (N, d)
        Anchor positions, ``C_w``, m (``d`` 2 in the plane, 3 in space).
    reach_radius : float
        m: a boom's largest reach plus the farthest shoulder from the body centre. A boom can
        hold an anchor only within this distance of the body centre, so one move carries an
        anchor at most ``2 reach_radius`` (the search's heuristic and neighbourhoods).
    reasons : dict of int to str
        One line per reason code, for the "no route" message.
    auto_optimal_states : int
        States the bounded optimal search of ``search="auto"`` may expand after the greedy
        search (a budget of wall time: a 3D edge costs 10 to 100 times a planar one).
    """

    n_booms: int
    anchors: np.ndarray
    reach_radius: float
    reasons: dict
    auto_optimal_states: int

    def check_poses(self, booms, anchor_ids, poses) -> np.ndarray:
        """Reason code per pose of booms ``booms`` holding ``anchor_ids`` there, shape (K,)
        int64."""
        ...

    def goal_poses(self, goal) -> np.ndarray:
        """Body poses to try at the goal (a position, or a planar ``(x, y, phi)``), shape
        (K, pose size)."""
        ...

    def move_candidates(self, stance, boom, anchor):
        """Candidate transition poses for boom ``boom`` of ``stance`` moving to ``anchor``:
        ``(poses, codes, quality)``, shapes (K, pose size), (K,) and (K,) or None; ``codes`` is
        the reason code of every boom on ``stance`` at each pose or, where that is 0, on the
        new stance; ``quality`` None when the planner is to ask :meth:`move_quality` for the
        poses whose code is 0."""
        ...

    def move_quality(self, boom, stance, new, poses) -> np.ndarray:
        """Quality (larger is better, 0 or less refused) of each transition pose for boom
        ``boom`` moving from ``stance`` to ``new``, shape (K,)."""
        ...

    def tip_path_reason(self, stance, boom, new_anchor, pose) -> int:
        """Reason code of boom ``boom``'s end-effector path from its anchor in ``stance`` to
        ``new_anchor`` with the body held at ``pose``, shape (pose size,)."""
        ...

    def body_path_reason(self, anchor_ids, start, end) -> int:
        """Reason code of the straight body path from pose ``start`` to pose ``end`` while
        every boom holds ``anchor_ids``."""
        ...

    def hold_quality(self, booms, anchor_ids, poses) -> np.ndarray:
        """Quality of booms ``booms`` holding ``anchor_ids`` at each pose, shape (K,)."""
        ...

    def stance_quality(self, stance, poses) -> np.ndarray:
        """Quality of every boom holding ``stance`` at each pose (how the goal pose is
        chosen), shape (K,)."""
        ...

    def hold_risk(self, booms, anchor_ids, poses) -> np.ndarray:
        """``-sum log P(grip holds)`` over the grips of booms ``booms`` on ``anchor_ids`` at each
        pose, nats, shape (K,) (zero without a strength model)."""
        ...


#: The members of :class:`StanceModel`, attributes first, in the order declared.
MEMBERS = tuple(StanceModel.__annotations__) + tuple(
    k for k, v in vars(StanceModel).items() if callable(v) and not k.startswith("_"))

__all__ = ["StanceModel", "MEMBERS"]
