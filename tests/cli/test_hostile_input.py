"""Hostile input on the command line: one line on standard error naming the field, exit status 2,
never a traceback, fast and in bounded memory (limits: :mod:`reachbot.scenario.limits`)."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from reachbot.cli import app

DATA = Path(__file__).parents[1] / "data"
SHORT = (DATA / "short.toml").read_text()
HANG_GUARD = 10.0          # s, in-process: only to catch a hang
MEMORY_LIMIT = 2 << 30     # address space of the subprocesses, bytes


def waypoints(n: int) -> str:
    head = SHORT.split("[[waypoint]]")[0]
    return head + "".join(f"[[waypoint]]\nbody = [{0.001 * (k % 2)}, 2.0, 0.0]\n"
                          for k in range(n))


def one_error_line(stderr: str) -> str:
    lines = stderr.splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith("error:"), stderr
    assert "Traceback" not in stderr
    return lines[0]


def invoke(*args):
    started = time.perf_counter()
    res = CliRunner().invoke(app, [str(a) for a in args])
    assert time.perf_counter() - started < HANG_GUARD
    assert not (res.exception and not isinstance(res.exception, SystemExit)), repr(res.exception)
    return res


SCENARIOS = [
    ("denormal dt", SHORT + "[sim]\ndt = 5e-324\n", "sim.dt"),
    ("dt 1e-9", SHORT + "[sim]\ndt = 1e-9\n", "sim.dt"),
    ("denormal step", SHORT + "[planner]\nstep = 5e-324\n", "planner.step"),
    ("denormal angle_step", SHORT + "[planner]\nangle_step = 5e-324\n", "planner.angle_step"),
    ("tiny step", SHORT + "[planner]\nstep = 1e-5\n", "planner.step"),
    ("huge max_time", SHORT + "[sim]\nmax_time = 1e300\n", "sim.max_time"),
    ("huge log_interval", SHORT + "[sim]\nlog_interval = 1e299\n", "sim.log_interval"),
    ("too many log rows", SHORT + "[sim]\nmax_time = 3000.0\nlog_interval = 0.001\n",
     "sim.log_interval"),
    ("huge radius", SHORT + "[robot.boom]\nradius = 1e200\n", "robot.boom.radius"),
    ("denormal thickness", SHORT + "[robot.boom]\nthickness = 5e-324\n", "robot.boom.thickness"),
    ("5000-digit integer", SHORT + "[sim]\nseed = " + "9" * 5000 + "\n", "sim.seed"),
    ("arrays 10,000 deep", SHORT + "[sim]\nseed = " + "[" * 10_000 + "]" * 10_000 + "\n",
     "sim.seed"),
    ("inline tables 10,000 deep",
     SHORT + "[sim]\nseed = " + "{a=" * 10_000 + "1" + "}" * 10_000 + "\n", "sim.seed"),
    ("20,000 waypoints", waypoints(20_000), "waypoint"),
]


@pytest.mark.parametrize("text,field", [s[1:] for s in SCENARIOS], ids=[s[0] for s in SCENARIOS])
def test_check_refuses_hostile_scenarios_in_one_line(tmp_path, text, field):
    path = tmp_path / "hostile.toml"
    path.write_text(text)
    res = invoke("check", path)
    assert res.exit_code == 2
    line = one_error_line(res.stderr)
    assert f"scenario {field}: " in line, line
    assert len(line) < 400


@pytest.mark.parametrize("option,value,field", [
    ("--dt", "5e-324", "sim.dt"), ("--dt", "1e-9", "sim.dt"), ("--max-time", "1e300", "sim.max_time"),
    ("--seed", str(10**30), "sim.seed"), ("--mass-scale", "1e300", "sim.mass_scale"),
])
def test_run_refuses_hostile_options_before_simulating(tmp_path, option, value, field):
    res = invoke("run", DATA / "short.toml", option, value, "--out", tmp_path / "run", "-q")
    assert res.exit_code == 2
    assert f"scenario {field}: " in one_error_line(res.stderr)
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("args,field", [
    (["fos", "--grid", "100000"], "--grid: "),
    (["fos", "--grid", "2001", "--pretension", "0,1,2,3,4"], "--grid: "),
    (["fos", "--pretension", ",".join(map(str, range(40)))], "--pretension: "),
    (["fos", "--force-range", "1e300"], "--force-range: "),
    (["study", "noise", "--seeds", "1000000000"], "--seeds: "),
    (["study", "noise", "--sigmas", "0:1e300:1e-300"], "--sigmas: "),
    (["study", "mass-trade", "--masses", "1:100000:1"], "--masses: "),
    (["study", "grasp-failure", "--pretension", "0:60:0.001"], "--pretension: "),
    (["validate", str(DATA / "short.toml"), "--boom-mass", "5e-324"], "--boom-mass must be within"),
    (["export-mjcf", str(DATA / "short.toml"), "--boom-mass", "1e300"], "--boom-mass must be within"),
])
def test_analysis_and_study_sizes_past_the_limits_exit_2(tmp_path, args, field):
    res = invoke(*args, "--out", tmp_path / "out")
    assert res.exit_code == 2
    assert field in one_error_line(res.stderr)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("body,field", [
    ('[grid]\n"sim.seed" = [' + ", ".join(map(str, range(1000))) + ']\n"sim.mass_scale" = ['
     + ", ".join(["1.0"] * 1000) + "]\n", "sweep grid: "),
    ('[random]\nsamples = 1000000000000\n"sim.noise_std" = { uniform = [0.0, 0.1] }\n',
     "sweep random.samples: "),
    ('trace_dt = "x"\n[grid]\n"sim.seed" = [1, 2]\n', "sweep trace_dt: "),
    ('[grid]\n"sim.seed" = ' + "[" * 10_000 + "]" * 10_000 + "\n", "sweep grid"),
])
def test_sweep_files_past_the_limits_exit_2(tmp_path, body, field):
    path = tmp_path / "sweep.toml"
    path.write_text(body)
    res = invoke("study", "sweep", path, str(DATA / "short.toml"), "--out", tmp_path / "out")
    assert res.exit_code == 2
    line = one_error_line(res.stderr)
    assert field in line and "random.trace_dt" not in line, line


# --- the real console script, in a subprocess with bounded memory ---------------------------

def _bounded():
    import resource

    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))


def reachbot(*args, timeout=60):
    exe = Path(sys.executable).with_name("reachbot")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "reachbot.cli"]
    return subprocess.run(cmd + [str(a) for a in args], capture_output=True, text=True,
                          timeout=timeout, preexec_fn=_bounded if os.name == "posix" else None)


@pytest.mark.skipif(os.name != "posix", reason="devices, FIFOs and rlimits")
@pytest.mark.parametrize("kind", ["dev_zero", "fifo", "50 MB", "20,000 waypoints",
                                  "deep nesting", "fos grid"])
def test_console_script_refuses_in_one_line_with_bounded_memory(tmp_path, kind):
    if kind == "dev_zero":
        args, expect = ["check", "/dev/zero"], "is a device"
    elif kind == "fifo":
        fifo = tmp_path / "pipe.toml"
        os.mkfifo(fifo)
        args, expect = ["check", fifo], "is a FIFO"
    elif kind == "50 MB":
        big = tmp_path / "big.toml"
        with open(big, "wb") as f:
            f.truncate(50 * 2**20)
        args, expect = ["check", big], "larger than the limit of 1,048,576 bytes"
    elif kind == "20,000 waypoints":
        path = tmp_path / "many.toml"
        path.write_text(waypoints(20_000))
        args, expect = ["check", path], "scenario waypoint: 20,000 items"
    elif kind == "deep nesting":
        path = tmp_path / "deep.toml"
        path.write_text("[sim]\nseed = " + "{a=" * 10_000 + "1" + "}" * 10_000 + "\n" + SHORT)
        args, expect = ["check", path], "scenario sim.seed: "
    else:
        args, expect = ["fos", "--grid", "100000", "--out", tmp_path / "fos"], "--grid: "
    proc = reachbot(*args)
    assert proc.returncode == 2, proc.stderr
    assert expect in one_error_line(proc.stderr)
    assert proc.stdout == ""
