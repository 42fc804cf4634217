"""Process noise: the kernel's Gaussian generator and the noise on every applied effort.

Every check is statistical with a bound derived from the sampling distribution (chi-square for
the standard deviation, normal for means and correlations), at a false-alarm level of about
1e-6, and tight enough to reject a deviation off by a factor sqrt(2) either way (with 1e5
samples the relative standard error of ``s`` is ~0.22 %, the bound ~1.1 %, sqrt(2) is 41 %).
The seeds are fixed, so the tests are deterministic; the bounds only say that they are fair.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

import reachbot
from reachbot.simulation.noise import fill_normal, seed_state

SHORT = Path(__file__).resolve().parents[1] / "data" / "short.toml"
ALPHA = 1e-6                    # two-sided false-alarm level of every bound
Z = stats.norm.isf(ALPHA / 2)   # ~4.9


def std_bounds(n: int, sigma: float) -> tuple[float, float]:
    """Two-sided (1 - ALPHA) interval of the sample deviation of n normal draws of deviation
    sigma: (n - 1) s^2 / sigma^2 is chi-square with n - 1 degrees of freedom."""
    lo, hi = stats.chi2.ppf([ALPHA / 2, 1 - ALPHA / 2], n - 1)
    return sigma * math.sqrt(lo / (n - 1)), sigma * math.sqrt(hi / (n - 1))


def assert_deviation(x: np.ndarray, sigma: float, what: str = "") -> None:
    x = np.asarray(x, float).ravel()
    lo, hi = std_bounds(x.size, sigma)
    # the bound must be able to tell sigma from sigma * sqrt(2) and sigma / sqrt(2)
    assert sigma / math.sqrt(2) < lo < sigma < hi < sigma * math.sqrt(2)
    s = np.std(x, ddof=1)
    assert lo <= s <= hi, f"{what}: sample deviation {s:.6g} outside [{lo:.6g}, {hi:.6g}] for sigma {sigma}"


def assert_zero_mean(x: np.ndarray, sigma: float, what: str = "") -> None:
    x = np.asarray(x, float).ravel()
    bound = Z * sigma / math.sqrt(x.size)
    assert abs(np.mean(x)) <= bound, f"{what}: mean {np.mean(x):.3g} beyond {bound:.3g}"


def assert_uncorrelated(a: np.ndarray, b: np.ndarray, what: str = "") -> None:
    """Sample correlation of independent samples is ~N(0, 1/n)."""
    r = np.corrcoef(a, b)[0, 1]
    bound = Z / math.sqrt(len(a))
    assert abs(r) <= bound, f"{what}: correlation {r:.3g} beyond {bound:.3g}"


def draws(seed: int, sigma: float, rows: int) -> np.ndarray:
    out = np.full((rows, 2), np.nan)
    fill_normal(seed_state(seed), sigma, out)
    return out


# --- the generator -------------------------------------------------------------------------------
@pytest.mark.parametrize("sigma", [0.05, 1.0, 3.7])
def test_fill_normal_has_the_requested_deviation_and_zero_mean(sigma):
    x = draws(12345, sigma, 50_000)          # 1e5 samples
    assert np.all(np.isfinite(x))
    assert_deviation(x, sigma, "pooled")
    assert_deviation(x[:, 0], sigma, "first column")
    assert_deviation(x[:, 1], sigma, "second column")
    assert_zero_mean(x, sigma)


def test_fill_normal_is_gaussian():
    x = draws(7, 1.0, 50_000).ravel()
    # the whole distribution, not only its second moment (a uniform or Laplace of the right
    # deviation would pass the tests above)
    assert stats.kstest(x, "norm").pvalue > ALPHA
    # fourth moment: the sample kurtosis of n normal draws has deviation sqrt(24 / n)
    assert abs(stats.kurtosis(x, fisher=True)) <= Z * math.sqrt(24 / x.size)
    # one-sigma and two-sigma mass
    for k, p in ((1.0, 0.682689492), (2.0, 0.954499736)):
        frac = np.mean(np.abs(x) <= k)
        assert abs(frac - p) <= Z * math.sqrt(p * (1 - p) / x.size)


def test_fill_normal_draws_are_independent():
    x = draws(99, 1.0, 50_000)
    flat = x.ravel()
    # successive draws in the stream, and the two members of one Box-Muller pair (force and
    # torque of one boom share it): uncorrelated, and so are their squares (independence, not
    # only orthogonality: a pair sharing one radius wrongly would correlate the squares)
    assert_uncorrelated(flat[:-1], flat[1:], "lag 1")
    assert_uncorrelated(flat[:-2], flat[2:], "lag 2")
    assert_uncorrelated(x[:, 0], x[:, 1], "pair")
    assert_uncorrelated(x[:, 0] ** 2, x[:, 1] ** 2, "pair, squared")
    assert_uncorrelated(x[:-1, 0] ** 2, x[1:, 0] ** 2, "successive pairs, squared")


def test_successive_calls_continue_the_stream():
    """The kernel fills a (4, 2) array every step: the generator state advances, so steps get
    fresh, independent noise; and the deviation scales the same stream linearly."""
    rng = seed_state(3)
    steps = np.empty((20_000, 4, 2))
    buf = np.zeros((4, 2))
    for k in range(steps.shape[0]):
        fill_normal(rng, 0.5, buf)
        steps[k] = buf
    assert len({steps[k].tobytes() for k in range(50)}) == 50
    assert_deviation(steps, 0.5)
    assert_zero_mean(steps, 0.5)
    for i in range(4):
        for j in range(2):
            assert_uncorrelated(steps[:-1, i, j], steps[1:, i, j], f"actuator {i},{j} step to step")
    assert_uncorrelated(steps[:, 0, 0], steps[:, 1, 0], "boom 0 against boom 1")
    # the same seed with twice the deviation gives exactly twice the draws
    a, b = draws(5, 1.0, 1000), draws(5, 2.0, 1000)
    np.testing.assert_allclose(b, 2.0 * a, rtol=1e-14, atol=0)
    assert np.all(draws(5, 0.0, 10) == 0.0)


def test_seed_state_is_never_zero_and_seeds_differ():
    # xorshift has the absorbing state 0; different seeds must give different streams
    states = {int(seed_state(s)[0]) for s in range(1000)}
    assert 0 not in states and len(states) == 1000
    assert not np.array_equal(draws(1, 1.0, 100), draws(2, 1.0, 100))


# --- the noise on the applied efforts in a run --------------------------------------------------------
SIGMA = 0.05


@pytest.fixture(scope="module")
def noisy():
    """Short traversal logged every step with noise, clipping on (so the noise is checked to be
    added after clipping)."""
    return reachbot.simulate(SHORT, **{"sim.noise_std": SIGMA, "sim.seed": 4,
                                       "sim.log_interval": 0.001, "controller.clip": True,
                                       "sim.end_effector_stage": "frozen"})


def applied_noise(res) -> tuple[np.ndarray, np.ndarray]:
    """Per logged step (the last row, written when the run ends, repeats the efforts of the row
    before and is dropped) and actuator: applied effort minus the clipped command, and whether
    the command was clipped. Columns: force0, torque0, force1, ..."""
    d, r = res.data, res.scenario.robot
    noise, clipped = [], []
    for i in range(4):
        for kind, limit in (("force", r.prismatic_force_limit), ("torque", r.revolute_torque_limit)):
            cmd = d[f"{kind}_cmd{i}"][:-1]
            noise.append(d[f"{kind}{i}"][:-1] - np.clip(cmd, -limit, limit))
            clipped.append(np.abs(cmd) > limit)
    return np.column_stack(noise), np.column_stack(clipped)


def test_every_applied_effort_carries_noise_of_the_scenario_deviation(noisy):
    assert noisy.ok
    dt = noisy.scenario.sim.dt
    np.testing.assert_allclose(np.diff(noisy.data["t"][:-1]), dt, rtol=1e-9)
    noise, _ = applied_noise(noisy)
    n = noise.shape[0]
    assert n > 40_000
    assert_deviation(noise, SIGMA, "all actuators")
    assert_zero_mean(noise, SIGMA, "all actuators")
    for c in range(8):
        assert_deviation(noise[:, c], SIGMA, f"actuator column {c}")
        assert_zero_mean(noise[:, c], SIGMA, f"actuator column {c}")
        # drawn afresh each step
        assert_uncorrelated(noise[:-1, c], noise[1:, c], f"actuator column {c}, step to step")
    # the actuators get independent noise
    for a in range(8):
        for b in range(a + 1, 8):
            assert_uncorrelated(noise[:, a], noise[:, b], f"columns {a} and {b}")
    # both stages
    for stage in (0, 1):
        rows = noisy.data["stage"][:-1] == stage
        assert rows.sum() > 5000
        assert_deviation(noise[rows], SIGMA, f"stage {stage}")


def test_noise_is_added_after_clipping(noisy):
    """On clipped steps the applied effort is the limit plus noise (so it may exceed the limit):
    noise added before the clip would leave the applied effort on the limit."""
    noise, clipped = applied_noise(noisy)
    assert clipped.sum() >= 1000
    assert_deviation(noise[clipped], SIGMA, "clipped steps")
    r = noisy.scenario.robot
    limits = np.tile([r.prismatic_force_limit, r.revolute_torque_limit], 4)
    d = noisy.data
    applied = np.column_stack([d[f"{k}{i}"][:-1] for i in range(4) for k in ("force", "torque")])
    assert np.mean(np.abs(applied[clipped]) > np.broadcast_to(limits, applied.shape)[clipped]) > 0.3


def test_without_clipping_applied_minus_commanded_is_the_noise():
    res = reachbot.simulate(SHORT, **{"sim.noise_std": 0.2, "sim.seed": 8, "sim.log_interval": 0.001,
                                      "controller.clip": False, "sim.max_time": 20.0,
                                      "sim.end_effector_stage": "frozen"})
    d = res.data
    noise = np.column_stack([d[f"{k}{i}"][:-1] - d[f"{k}_cmd{i}"][:-1]
                             for i in range(4) for k in ("force", "torque")])
    assert noise.shape[0] > 15_000
    assert_deviation(noise, 0.2)
    assert_zero_mean(noise, 0.2)
    quiet = reachbot.simulate(SHORT, **{"sim.log_interval": 0.001, "controller.clip": False,
                                        "sim.max_time": 20.0})
    assert np.all(quiet.data["force0"] == quiet.data["force_cmd0"])
