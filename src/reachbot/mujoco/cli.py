"""Command line: ``reachbot export-mjcf`` and ``reachbot validate``.

:func:`register` adds both commands to the ``reachbot`` Typer app. Exit status as for ``reachbot
run``: 0 success, 1 a run that failed (or, with ``validate --strict``, plants that disagree beyond
the tolerance), 2 a bad scenario, bad command-line input or a bad output place (checked before
anything runs; see :mod:`reachbot.outputs`).

``python -m reachbot.mujoco.cli ...`` runs the ``reachbot`` command line with these commands
registered.
"""

from __future__ import annotations

import sys
import time
from enum import Enum
from pathlib import Path

import typer
from rich.console import Console
from rich.table import Table

from reachbot.console import fail, literal
from reachbot.errors import OutputError, ScenarioError
from reachbot.extras import require
from reachbot.mujoco.mjcf import BOOM_MASS

err = Console(stderr=True, highlight=False)
out = Console(highlight=False)


class StageMode(str, Enum):
    coupled = "coupled"
    frozen = "frozen"
    scenario = "scenario"


def _fail_scenario(exc: ScenarioError) -> None:
    fail(f"scenario {exc}")


def _load(scenario: str | None, **overrides):
    from reachbot.scenario.loader import load_scenario

    try:
        return load_scenario(scenario, **overrides)
    except ScenarioError as exc:
        _fail_scenario(exc)


def _positive(value: float, option: str) -> None:
    if not value > 0.0:
        fail(f"{option} must be positive (got {value:g})")


def _boom_mass(value: float) -> None:
    """``--boom-mass`` positive and within the range MuJoCo can use
    (:data:`reachbot.scenario.limits.MUJOCO_BOOM_MASS_MIN` and ``_MAX``)."""
    from reachbot.scenario.limits import MUJOCO_BOOM_MASS_MAX, MUJOCO_BOOM_MASS_MIN

    _positive(value, "--boom-mass")
    if not MUJOCO_BOOM_MASS_MIN <= value <= MUJOCO_BOOM_MASS_MAX:
        fail(f"--boom-mass must be within {MUJOCO_BOOM_MASS_MIN:g} to {MUJOCO_BOOM_MASS_MAX:g} kg "
             f"(got {value:g})")


def export_mjcf(
    scenario: str | None = typer.Argument(None, help="Scenario TOML file or built-in name "
                                             "(default: the paper's hallway)."),
    output: Path | None = typer.Option(None, "--output", "--out", "-o", help="MJCF file to write "
                                          "(default: standard output); an existing file is "
                                          "replaced only if reachbot wrote it."),
    boom_mass: float = typer.Option(BOOM_MASS, help="Mass of each boom, kg (MuJoCo needs one)."),
):
    """Write the scenario's robot, walls and anchors as a MuJoCo model (MJCF)."""
    import mujoco

    from reachbot.mujoco.mjcf import build_mjcf

    from reachbot.outputs import check_file, write_file

    _boom_mass(boom_mass)
    sc = _load(scenario)
    if output is not None:
        try:
            check_file(output, field="--output")
            _not_the_scenario(output, scenario)
        except OutputError as exc:
            fail(str(exc))
    xml = build_mjcf(sc, boom_mass)
    try:
        model = mujoco.MjModel.from_xml_string(xml)  # never write a file MuJoCo would not load
    except ValueError as exc:
        fail(f"MuJoCo does not load the model of this scenario: {' '.join(str(exc).split())}")
    if output is None:
        sys.stdout.write(xml)
        return
    try:
        write_file(output, xml, field="--output")
    except OutputError as exc:
        fail(str(exc))
    active = int(model.eq_active0.sum())
    err.print(f"wrote {literal(output)}: {model.nv} degrees of freedom, {model.nu} actuators, "
              f"{model.neq} equalities ({active} active at the start keyframe); view it with "
              f"python -m mujoco.viewer --mjcf {literal(output)}", soft_wrap=True)


def _not_the_scenario(output: Path, scenario: str | None) -> None:
    """Refuse to write the model over the scenario file it comes from."""
    if scenario is None:
        return
    try:
        same = Path(scenario).is_file() and output.exists() and output.samefile(scenario)
    except (OSError, ValueError):
        same = False
    if same:
        raise OutputError("--output", str(output), "is the scenario file; not overwriting it")


def validate(
    scenario: str | None = typer.Argument(None, help="Scenario TOML file or built-in name "
                                             "(default: the paper's hallway)."),
    out_dir: Path | None = typer.Option(None, "--out", "-o", help="Report folder: "
                                           "validation.md/.json, overlay.png and both runs."),
    mode: StageMode = typer.Option(StageMode.coupled, "--mode", help="End-effector stage of both "
                                   "plants: coupled (body free), frozen (body held) or the "
                                   "scenario's own."),
    boom_mass: float = typer.Option(BOOM_MASS, help="Mass of each MuJoCo boom, kg."),
    tolerance: float = typer.Option(1.0, "--tolerance-mm", help="Body agreement asked for, mm."),
    strict: bool = typer.Option(False, "--strict", help="Exit 1 when the bodies differ by more "
                                "than the tolerance."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress or table."),
):
    """Run a scenario on our plant and on MuJoCo and compare them."""
    require("mujoco")  # before anything runs: one line naming the extra if it is missing
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from reachbot.mujoco.validate import validate as run_validation

    _boom_mass(boom_mass)
    _positive(tolerance, "--tolerance-mm")
    sc = _load(scenario)
    if out_dir is not None:
        from reachbot.outputs import check_folder

        try:  # before running either plant
            check_folder(out_dir, "validation", field="--out")
        except OutputError as exc:
            fail(str(exc))
    started = time.perf_counter()
    with Progress(TextColumn("[bold]{task.description}"), BarColumn(),
                  TextColumn("t = {task.completed:.0f} s"), TimeElapsedColumn(), console=err,
                  disable=quiet, transient=True) as bar:
        task = bar.add_task(f"{literal(sc.name)}: analytic plant", total=sc.sim.max_time)

        def progress(plant, t, done, total):
            bar.update(task, description=f"{literal(sc.name)}: {plant} plant", completed=t)

        try:
            result = run_validation(sc, out_dir, mode=None if mode == StageMode.scenario else mode.value,
                                    boom_mass=boom_mass, tolerance=1e-3 * tolerance,
                                    progress=progress)
        except ScenarioError as exc:
            _fail_scenario(exc)
        except OutputError as exc:
            fail(str(exc))
    if not quiet:
        out.print(_table(result))
        out.print(result.explanation(), soft_wrap=True)
        wall = time.perf_counter() - started
        where = f", wrote {literal(out_dir)}" if out_dir is not None else ""
        out.print(f"ours {result.wall_time['analytic']:.1f} s, MuJoCo "
                  f"{result.wall_time['mujoco']:.1f} s, {wall:.1f} s in all{where}")
    if not (result.analytic.ok and result.mujoco.ok):
        fail(f"ours: {result.analytic.message or 'done'}; MuJoCo: "
             f"{result.mujoco.message or 'done'}", code=1, prefix="run failed:")
    if strict and not result.agree:
        fail(f"bodies differ by {1e3 * result.max_body_difference:.3g} mm > {tolerance:g} mm",
             code=1, prefix="disagreement:")


#: Terminal column headers of the quantities of :data:`reachbot.mujoco.validate.QUANTITIES`.
HEADERS = {"body_position": "body\n(mm)", "body_attitude": "attitude\n(mrad)",
           "tip_position": "tips\n(mm)", "drift": "drift\n(um)", "force_cmd": "force\n(N)",
           "torque_cmd": "torque\n(N m)"}


def _table(result) -> Table:
    """The comparison as a compact rich table (fits 80 columns)."""
    from rich import box

    quantities = result.quantities
    table = Table(title=f"{literal(result.scenario.name)}: largest |ours - MuJoCo|", box=box.SIMPLE_HEAD,
                  header_style="bold", pad_edge=False)
    table.add_column("waypoint", no_wrap=True)
    for key, _, _ in quantities:
        table.add_column(HEADERS[key], justify="right", no_wrap=True)
    table.add_column("reach\n(ms)", justify="right", no_wrap=True)
    rows = result.rows()
    for k, (name, entry) in enumerate(rows):
        name = (name.replace("end-effector stage", "EE stage").replace("whole traversal", "all")
                .replace(" -> ", "->").replace(": EE boom", " EE").replace(": body", " body"))
        cells = ["-" if entry.get(key) is None else f"{s * entry[key]:.2g}"
                 for key, _, s in quantities]
        off = entry.get("reach_offset")
        cells.append("-" if off is None else f"{1e3 * off:+.0f}")
        table.add_row(name, *cells, end_section=(k == len(rows) - 4))
    return table


def register(app: typer.Typer) -> typer.Typer:
    """Add ``export-mjcf`` and ``validate`` to a Typer app; returns the app."""
    app.command("export-mjcf")(export_mjcf)
    app.command("validate")(validate)
    return app


def main() -> None:
    """``python -m reachbot.mujoco.cli``: the reachbot command line with these commands."""
    from reachbot import cli

    names = {c.name for c in cli.app.registered_commands}
    if "validate" not in names:
        register(cli.app)
    cli.main()


if __name__ == "__main__":
    main()
