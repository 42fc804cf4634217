"""The default hallway's kernel log, bit for bit: a SHA-256 regression digest.

The digest was taken at commit b8732f4 (before the kernel layouts were derived from one
declaration, issue 11 item 5, and before any 3D work), by ``reachbot.simulate()`` on the default
hallway, with

- numba 0.68.1, llvmlite 0.50.0, numpy 2.4.6 (Python 3, x86_64, glibc 2.36, host CPU
  ``rocketlake``).

It covers the raw float64 log the kernel wrote (every row and every column, in
:data:`reachbot.simulation.layout.COLUMNS` order, little-endian, C order), the step at which each
target was reached, the clip counts, and the run's end (status, steps, time, last target). Issue
11 requires that no change to the planar robot alters this trajectory by a bit.

A different numba / llvmlite / numpy can legitimately change the last bits (another LLVM, another
libm path), and so can another CPU: the kernel is compiled for the host with fastmath (fused
multiply-add, reassociation, see :mod:`reachbot._jit`). The test is therefore skipped, saying why,
unless the installed versions and the CPU numba compiles for are the recorded ones. :func:`test_digest_sees_a_gain_change_of_1e_12` shows the digest is sensitive enough to fail:
a body gain changed by 1e-12 gives another log.
"""

from __future__ import annotations

import hashlib
import platform

import numpy as np
import pytest

import reachbot
from reachbot.simulation import layout as L

#: Versions the digest was taken with (commit b8732f4).
RECORDED_VERSIONS = {"numba": "0.68.1", "llvmlite": "0.50.0", "numpy": "2.4.6",
                     "machine": "x86_64", "cpu": "rocketlake"}

#: What the default hallway's kernel left behind at commit b8732f4.
LOG_SHAPE = (69103, 81)
LOG_SHA256 = "c33451fc192a340f084248ce8832f23aa51323e530cac7ebdf7f44b26c210a51"
REACHED_STEP_SHA256 = "23a344ccc14cfc16f9dce1282c3123c4d9eb1e4c51d7ab266de5824a1ff254f5"
CLIP_COUNT_SHA256 = "921400e0b44e57d05456de236747f48dc44807686b750be00cf171e594272014"
#: SHA-256 of ",".join(COLUMNS): the column names and their order.
COLUMNS_SHA256 = "c66a22f2f2d06f40fb5875a1f70224c62cfcb922776460cbdf5a6b22b4b54c85"
END = {"status": "done", "steps": 691018, "sim_time": 691.018, "target": 326}


def installed_versions() -> dict:
    import llvmlite
    import llvmlite.binding
    import numba

    return {"numba": numba.__version__, "llvmlite": llvmlite.__version__,
            "numpy": np.__version__, "machine": platform.machine(),
            "cpu": numba.config.CPU_NAME or llvmlite.binding.get_host_cpu_name()}


def sha256(array, dtype) -> str:
    """SHA-256 of an array's bytes as ``dtype`` in C order."""
    return hashlib.sha256(np.ascontiguousarray(array, dtype=dtype).tobytes()).hexdigest()


@pytest.fixture(scope="module")
def hallway():
    return reachbot.simulate()


def test_columns_are_the_recorded_ones():
    # the names and order of the log columns do not depend on the compiler
    assert len(L.COLUMNS) == LOG_SHAPE[1]
    assert hashlib.sha256(",".join(L.COLUMNS).encode()).hexdigest() == COLUMNS_SHA256


def test_default_hallway_log_is_bit_identical(hallway):
    installed = installed_versions()
    if installed != RECORDED_VERSIONS:
        pytest.skip(f"the log digest was recorded with {RECORDED_VERSIONS}, installed are "
                    f"{installed}: another compiler, numpy or CPU may change the last bits")
    run = hallway.run
    m = hallway.metrics
    assert {"status": m["status"], "steps": run.steps, "sim_time": m["sim_time"],
            "target": run.target} == END
    assert run.log.shape == LOG_SHAPE
    assert run.log.dtype == np.float64
    assert sha256(run.log, "<f8") == LOG_SHA256
    assert sha256(run.reached_step, "<i8") == REACHED_STEP_SHA256
    assert sha256(run.clip_count, "<i8") == CLIP_COUNT_SHA256


def test_digest_sees_a_gain_change_of_1e_12(hallway):
    # the digest is able to fail: a change far below anything the metrics show gives another log
    kp = list(hallway.scenario.controller.body_kp)
    kp[0] += 1e-12
    perturbed = reachbot.simulate(**{"controller.body_kp": kp})
    assert perturbed.metrics["status"] == "done"
    assert sha256(perturbed.run.log, "<f8") != sha256(hallway.run.log, "<f8")
