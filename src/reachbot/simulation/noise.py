"""Process noise of the closed loop: a seeded generator that compiled code advances in place.

One home for both dimensions and every plant: :func:`seed_state` turns a scenario's seed into
the generator state (``rng``, one uint64), and :func:`fill_normal` draws the loop's process noise
from it, so that one seed gives one sequence of samples, bit for bit, on any plant.
"""

from __future__ import annotations

import math

import numpy as np

from reachbot._jit import jit


# --- the generator -------------------------------------------------------------------------
@jit
def _next_uniform(rng):
    """xorshift64* step on ``rng[0]``; a uniform double in (0, 1)."""
    x = rng[0]
    x ^= x >> np.uint64(12)
    x ^= x << np.uint64(25)
    x ^= x >> np.uint64(27)
    rng[0] = x
    y = x * np.uint64(2685821657736338717)
    return ((y >> np.uint64(11)) + np.uint64(1)) * (1.0 / 9007199254740994.0)


@jit
def fill_normal(rng, sigma, out):
    """Fill ``out`` (any contiguous shape, e.g. the (n, m) process noise of the efforts) with
    zero-mean Gaussian samples of deviation ``sigma`` (Box-Muller on :func:`_next_uniform`)."""
    flat = out.reshape(-1)
    for k in range(0, flat.shape[0], 2):
        u1 = _next_uniform(rng)
        u2 = _next_uniform(rng)
        rad = sigma * math.sqrt(-2.0 * math.log(u1))
        flat[k] = rad * math.cos(2.0 * math.pi * u2)
        if k + 1 < flat.shape[0]:
            flat[k + 1] = rad * math.sin(2.0 * math.pi * u2)


def seed_state(seed: int) -> np.ndarray:
    """Generator state for ``seed`` (splitmix64 of the seed, never zero)."""
    z = (int(seed) + 0x9E3779B97F4A7C15) & 0xFFFFFFFFFFFFFFFF
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & 0xFFFFFFFFFFFFFFFF
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & 0xFFFFFFFFFFFFFFFF
    z ^= z >> 31
    return np.array([z or 1], dtype=np.uint64)
