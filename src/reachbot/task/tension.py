"""Tension planning under the world's grip strength model, and the Monte Carlo of a task.

Grip strength (``world.strength`` / ``world.anchor_strength``, :mod:`reachbot.scenario.schema`):
anchor ``a`` holds a tip force whose pull along its normal ``L_n`` and transverse part ``L_t``
satisfy ``(L_n / S_n)^2 + (L_t / S_t)^2 <= 1``, ``S_n ~ N(mu_n, sigma_n)`` and
``S_t ~ N(mu_t, sigma_t)`` independent. For the force ``w_i`` a tip applies to the world (the
rock's force on the tip is ``-w_i``, :mod:`reachbot.task.capacity`), ``L_n = max(0, n . w)``
and ``L_t = |w - (n . w) n|``.

The planner (:func:`plan_tensions`, after Morton et al., IROS 2024) chooses, for one task
wrench, the tip forces (the booms' tensions and lateral loads) of the stance's LP that maximise
the log-probability that no grip fails. The exact probability of the ellipsoid
(:func:`reachbot.model.stance_quality.grip_hold_probability`) is not known to be log-concave;
the planner maximises its lower bound

    log P >= sum_i log Phi((mu_n - sqrt(2) L_n) / sigma_n) + log Phi((mu_t - sqrt(2) L_t) / sigma_t)

(a grip with ``S_n >= sqrt(2) L_n`` and ``S_t >= sqrt(2) L_t`` holds: ``1/2 + 1/2 <= 1``),
concave in the forces: ``log Phi`` is concave and increasing, the loads convex. It is solved by
Clarabel as a second-order cone program with ``log Phi`` replaced by the least of its tangents
(an outer approximation, so the program's optimum bounds the true one from above), tangents
added at the solution until the program's value and the true bound at its solution agree within
:data:`LOG_TOL` nats (Kelley's cutting planes): the answer is optimal to that gap. Both the
bound and the exact ellipsoid probability are reported.

The baseline distribution is the least-norm one (:func:`least_norm`): the least ``sum |w_i|^2``
within the same limits (Clarabel's QP).

The Monte Carlo (:func:`monte_carlo`): ``n`` random tasks, each a task wrench (a random unit
direction of the task's set, or uniform on the circle / sphere of forces, times a magnitude
uniform in ``[0, magnitude]``) and a draw of every anchor's strengths (common to the stances
compared, so they meet the same draws); a task succeeds when the stance can give the wrench
within its limits (the LP) and, with the planned forces, every grip holds its drawn strength.
``numpy.random.default_rng(seed)``: bit-reproducible.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import log_ndtr

from reachbot.task.capacity import StanceLP, task_column

#: Gap (nats) at which the cutting planes stop.
LOG_TOL = 1e-6
#: Most cutting-plane rounds.
MAX_ROUNDS = 60
#: Most Monte Carlo samples.
MAX_SAMPLES = 20_000
SQRT2 = math.sqrt(2.0)


def _settings():
    from reachbot.extras import require

    clarabel = require("clarabel")
    s = clarabel.DefaultSettings()
    s.verbose = False
    s.max_threads = 1
    s.tol_gap_abs = s.tol_gap_rel = s.tol_feas = 1e-10
    s.max_iter = 400
    return s


def grip_loads(forces, normals):
    """Pull ``L_n = max(0, n . w)`` and transverse load ``L_t = |w - (n . w) n|`` of tip forces
    ``w`` (shape (m, dim), N) on anchors of unit normals ``n``: two arrays of shape (m,), N."""
    w = np.asarray(forces, float)
    n = np.asarray(normals, float)
    wn = np.sum(w * n, axis=-1)
    return np.maximum(0.0, wn), np.linalg.norm(w - wn[..., None] * n, axis=-1)


def log_bound(load_n, load_t, strength) -> float:
    """``sum log Phi((mu_n - sqrt2 L_n)/sigma_n) + log Phi((mu_t - sqrt2 L_t)/sigma_t)``, nats
    (the planner's objective, module notes); ``strength`` rows ``(mu_n, sigma_n, mu_t,
    sigma_t)``, shape (m, 4)."""
    st = np.asarray(strength, float).reshape(-1, 4)
    zn = (st[:, 0] - SQRT2 * np.asarray(load_n)) / st[:, 1]
    zt = (st[:, 2] - SQRT2 * np.asarray(load_t)) / st[:, 3]
    return float(np.sum(log_ndtr(zn)) + np.sum(log_ndtr(zt)))


def exact_probability(load_n, load_t, strength) -> float:
    """The probability that no grip fails under the ellipsoid model
    (:func:`reachbot.model.stance_quality.grip_hold_probability`, independent anchors)."""
    from reachbot.model.stance_quality import grip_hold_probability

    st = np.asarray(strength, float).reshape(-1, 4)
    p = grip_hold_probability(load_n, load_t, st[:, 0], st[:, 1], st[:, 2], st[:, 3])
    return float(np.prod(p))


@dataclass
class TensionPlan:
    """Tip forces of a stance for one task wrench.

    Attributes
    ----------
    feasible : bool
        The stance gives the wrench within its limits.
    forces : numpy.ndarray, shape (m, dim) or None
        ``w_i``, N (the tip's force on the world).
    tensions : numpy.ndarray, shape (m,) or None
        The booms' prismatic efforts, N (negative: the boom pulls, in tension).
    log_bound : float
        The planner's objective at the forces, nats (``-inf`` infeasible; NaN without a
        strength model).
    probability : float
        The exact ellipsoid probability that no grip fails (NaN without a strength model).
    gap : float
        The cutting planes' last gap, nats (0 for the least-norm plan).
    rounds : int
    """

    feasible: bool
    forces: np.ndarray | None = None
    tensions: np.ndarray | None = None
    log_bound: float = -math.inf
    probability: float = 0.0
    gap: float = 0.0
    rounds: int = 0


def _rows(lp: StanceLP, wrench, point):
    """The LP's rows over the tip forces ``w`` for a given task wrench: ``A w = b'`` and
    ``G w <= h``."""
    dim = lp.tips.shape[1]
    A = lp.A[:, :-1]
    b = lp.b - task_column(lp.pose, wrench, point, dim)
    return A, b, lp.G[:, :-1], lp.h


def _finish(lp, w, strength, gap, rounds) -> TensionPlan:
    m, dim = lp.tips.shape
    w = np.asarray(w, float).reshape(m, dim)
    tau = (lp.E[:, :-1] @ w.reshape(-1) + lp.e0).reshape(m, -1)
    if strength is None:
        lb, prob = math.nan, math.nan
    else:
        ln, lt = grip_loads(w, lp.normals)
        lb, prob = log_bound(ln, lt, strength), exact_probability(ln, lt, strength)
    return TensionPlan(True, w, tau[:, -1].copy(), lb, prob, gap, rounds)


def least_norm(lp: StanceLP, wrench, point, strength=None) -> TensionPlan:
    """The least ``sum |w_i|^2`` tip forces giving the task wrench within the stance's limits
    (Clarabel); ``strength`` (shape (m, 4)) scores them."""
    import clarabel
    from scipy import sparse

    A, b, G, h = _rows(lp, wrench, point)
    n = A.shape[1]
    M = sparse.csc_matrix(np.vstack([A, G]))
    cones = [clarabel.ZeroConeT(len(b)), clarabel.NonnegativeConeT(len(h))]
    sol = clarabel.DefaultSolver(sparse.csc_matrix(2.0 * np.eye(n)), np.zeros(n), M,
                                 np.concatenate([b, h]), cones, _settings()).solve()
    if str(sol.status) not in ("Solved", "AlmostSolved"):
        return TensionPlan(False)
    return _finish(lp, np.array(sol.x), strength, 0.0, 1)


def _tangent(z):
    """Tangent of ``log Phi`` at ``z``: ``(a, b)`` with ``log Phi(x) <= a + b x``."""
    z = np.asarray(z, float)
    lp = log_ndtr(z)
    slope = np.exp(-0.5 * z * z - 0.5 * math.log(2.0 * math.pi) - lp)
    return lp - slope * z, slope


def plan_tensions(lp: StanceLP, wrench, point, strength) -> TensionPlan:
    """The tip forces of largest :func:`log_bound` giving the task wrench within the stance's
    limits (module notes: Clarabel, cutting planes to :data:`LOG_TOL`).

    Parameters
    ----------
    lp : reachbot.task.capacity.StanceLP
    wrench : array_like, shape (3,) or (6,)
        The task wrench ``(f, tau)`` at ``point``, N and N m.
    point : array_like, shape (dim,)
    strength : array_like, shape (m, 4)
        ``(mu_n, sigma_n, mu_t, sigma_t)`` of each boom's anchor, N.
    """
    import clarabel
    from scipy import sparse

    m, dim = lp.tips.shape
    st = np.asarray(strength, float).reshape(m, 4)
    mu = np.stack([st[:, 0], st[:, 2]])                       # (2, m): normal, transverse
    sig = np.maximum(np.stack([st[:, 1], st[:, 3]]), 1e-9)
    A, b, G, h = _rows(lp, wrench, point)
    nw = A.shape[1]
    # x = (w, L (2m: L_n then L_t), y (2m))
    iL, iy = nw, nw + 2 * m
    nx = nw + 4 * m
    tangents = list(np.linspace(-8.0, 8.0, 33))
    settings = _settings()
    normals = np.asarray(lp.normals, float)
    gap, rounds, best = math.inf, 0, None
    while rounds < MAX_ROUNDS:
        rounds += 1
        eq = np.hstack([A, np.zeros((len(b), 4 * m))])
        ineq, rhs = [np.hstack([G, np.zeros((len(h), 4 * m))])], [h]
        # L_n >= n . w and L_n >= 0
        for i in range(m):
            r = np.zeros(nx)
            r[dim * i:dim * i + dim] = normals[i]
            r[iL + i] = -1.0
            ineq.append(r[None])
            rhs.append([0.0])
        r = np.zeros((2 * m, nx))
        r[np.arange(2 * m), iL + np.arange(2 * m)] = -1.0
        ineq.append(r)
        rhs.append(np.zeros(2 * m))
        # y_j <= a_k + b_k (mu_j - sqrt2 L_j) / sigma_j for every tangent
        a_k, b_k = _tangent(np.array(tangents))
        for j in range(2 * m):
            kind, i = divmod(j, m)
            r = np.zeros((len(tangents), nx))
            r[:, iy + j] = 1.0
            r[:, iL + j] = b_k * SQRT2 / sig[kind, i]
            ineq.append(r)
            rhs.append(a_k + b_k * mu[kind, i] / sig[kind, i])
        soc, soc_rhs = [], []
        for i in range(m):                                    # (L_t, P_t w_i) in the cone
            n_i = normals[i]
            P = np.eye(dim) - np.outer(n_i, n_i)
            blk = np.zeros((dim + 1, nx))
            blk[0, iL + m + i] = -1.0
            blk[1:, dim * i:dim * i + dim] = -P
            soc.append(blk)
            soc_rhs.append(np.zeros(dim + 1))
        Gin = np.vstack(ineq)
        hin = np.concatenate([np.ravel(v) for v in rhs])
        M = sparse.csc_matrix(np.vstack([eq, Gin] + soc))
        q = np.zeros(nx)
        q[iy:] = -1.0
        cones = ([clarabel.ZeroConeT(len(b)), clarabel.NonnegativeConeT(len(hin))]
                 + [clarabel.SecondOrderConeT(dim + 1)] * m)
        sol = clarabel.DefaultSolver(sparse.csc_matrix((nx, nx)), q, M,
                                     np.concatenate([b, hin] + soc_rhs), cones,
                                     settings).solve()
        if str(sol.status) not in ("Solved", "AlmostSolved"):
            if best is None:
                return TensionPlan(False)
            break
        x = np.array(sol.x)
        w = x[:nw].reshape(m, dim)
        ln, lt = grip_loads(w, normals)
        true = log_bound(ln, lt, st)
        gap = max(0.0, float(np.sum(x[iy:])) - true)
        if best is None or true > best[1]:
            best = (w, true)
        if gap <= LOG_TOL:
            break
        z = np.concatenate([(mu[0] - SQRT2 * ln) / sig[0], (mu[1] - SQRT2 * lt) / sig[1]])
        tangents.extend(float(v) for v in z)
    return _finish(lp, best[0], st, gap, rounds)


def wilson(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion (95 % by default)."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    den = 1.0 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return max(0.0, mid - half), min(1.0, mid + half)


def random_wrenches(rng, n: int, dim: int, magnitude: float, directions=None) -> np.ndarray:
    """``n`` random task wrenches (module notes), shape (n, 3 or 6)."""
    size = 3 if dim == 2 else 6
    if directions is not None:
        d = np.asarray(directions, float)[rng.integers(0, len(directions), n)]
    else:
        v = rng.standard_normal((n, dim))
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        d = np.zeros((n, size))
        d[:, :dim] = v
    return d * rng.uniform(0.0, magnitude, n)[:, None]


def draw_strengths(rng, strength, n: int) -> np.ndarray:
    """``n`` draws of every anchor's ``(S_n, S_t)`` (at least 0), shape (n, N, 2)."""
    st = np.asarray(strength, float).reshape(-1, 4)
    z = rng.standard_normal((n, len(st), 2))
    s = np.stack([st[:, 0] + st[:, 1] * z[..., 0], st[:, 2] + st[:, 3] * z[..., 1]], -1)
    return np.maximum(s, 0.0)


def holds(forces, normals, drawn) -> bool:
    """Whether every grip holds tip forces ``w`` with drawn strengths ``(S_n, S_t)`` (shape
    (m, 2)): ``(L_n / S_n)^2 + (L_t / S_t)^2 <= 1``."""
    ln, lt = grip_loads(forces, normals)
    with np.errstate(divide="ignore", invalid="ignore"):
        un = np.where(ln > 0.0, ln / drawn[:, 0], 0.0)
        ut = np.where(lt > 0.0, lt / drawn[:, 1], 0.0)
    return bool(np.all(np.hypot(un, ut) <= 1.0))


@dataclass
class MonteCarlo:
    """The Monte Carlo of one stance: ``successes`` of ``samples`` tasks, the planned
    (``planned``) or least-norm (``least_norm``) forces; ``feasible`` the tasks the stance can
    give at all; the 95 % Wilson intervals."""

    samples: int
    successes: int
    feasible: int
    least_norm_successes: int

    def summary(self) -> dict:
        lo, hi = wilson(self.successes, self.samples)
        lo2, hi2 = wilson(self.least_norm_successes, self.samples)
        n = max(self.samples, 1)
        return {"samples": self.samples, "successes": self.successes,
                "probability": self.successes / n, "ci95": [lo, hi],
                "feasible": self.feasible, "feasible_fraction": self.feasible / n,
                "least_norm_successes": self.least_norm_successes,
                "least_norm_probability": self.least_norm_successes / n,
                "least_norm_ci95": [lo2, hi2]}


def monte_carlo(lps: dict, point, strength, samples: int, magnitude: float, seed: int,
                directions=None) -> dict:
    """The Monte Carlo of each stance of ``lps`` (name -> :class:`StanceLP`) over the same
    ``samples`` random tasks (module notes); ``strength`` the world's rows (shape (N, 4)) or
    None (a task then succeeds when the stance gives the wrench). Returns name ->
    :class:`MonteCarlo`."""
    if not 1 <= samples <= MAX_SAMPLES:
        from reachbot.errors import InputError

        raise InputError("--samples", f"needs 1 to {MAX_SAMPLES:,} samples, got {samples}")
    first = next(iter(lps.values()))
    dim = first.tips.shape[1]
    rng = np.random.default_rng(seed)
    wrenches = random_wrenches(rng, samples, dim, magnitude, directions)
    drawn = None if strength is None else draw_strengths(rng, strength, samples)
    out = {}
    for name, lp in lps.items():
        ids = list(lp.anchors)
        st = None if strength is None else np.asarray(strength, float)[ids]
        ok = ok_ln = feas = 0
        for k in range(samples):
            base = least_norm(lp, wrenches[k], point, st)
            if not base.feasible:
                continue
            feas += 1
            if strength is None:
                ok += 1
                ok_ln += 1
                continue
            plan = plan_tensions(lp, wrenches[k], point, st)
            ok += holds(plan.forces, lp.normals, drawn[k][ids])
            ok_ln += holds(base.forces, lp.normals, drawn[k][ids])
        out[name] = MonteCarlo(samples, int(ok), int(feas), int(ok_ln))
    return out


__all__ = ["LOG_TOL", "MAX_SAMPLES", "MonteCarlo", "TensionPlan", "draw_strengths",
           "exact_probability", "grip_loads", "holds", "least_norm", "log_bound",
           "monte_carlo", "plan_tensions", "random_wrenches", "wilson"]
