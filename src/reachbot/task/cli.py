"""``reachbot task``: task-driven manipulation on a scenario's world into a task folder."""

from __future__ import annotations

from pathlib import Path
from typing import Optional


def register(app) -> None:
    """Add the ``task`` command to a typer application.

    ``reachbot task [SCENARIO] --point X,Y[,Z] [--wrenches FILE] [--directions N] [--moments]
    [--body X,Y[,Z]] [--samples N] [--magnitude F] [--seed S] [-o DIR] [--quiet]`` writes
    ``task.json`` and ``task.png`` into ``DIR`` (default ``runs/<scenario>-task``). Exit
    status: 0 written; 2 a bad scenario, bad input (a point outside the world, a bad wrench
    file, no stance that holds the body, too many candidate stances) or a bad output place
    (checked before anything is computed).
    """
    import typer
    from rich.console import Console

    from reachbot.console import fail, literal, scenario_and_folder
    from reachbot.errors import FieldError, OutputError

    out = Console(highlight=False)

    @app.command("task")
    def task_command(
        scenario: Optional[str] = typer.Argument(None, help="Scenario TOML file or built-in "
                                                 "name (default: the paper's hallway)."),
        point: Optional[str] = typer.Option(None, "--point", help="Task point X,Y (plane) or "
                                            "X,Y,Z (3D), m."),
        wrenches: Optional[Path] = typer.Option(None, "--wrenches", help="Task wrenches: a "
                                                "TOML (wrenches = [[...]]) or CSV file of "
                                                "forces or force-and-moment rows."),
        directions: Optional[int] = typer.Option(None, "--directions", help="Unit force "
                                                 "directions spread evenly (default 16 in "
                                                 "the plane, 26 in 3D)."),
        moments: bool = typer.Option(False, "--moments", help="Also unit moment directions."),
        body: Optional[str] = typer.Option(None, "--body", help="Body position (default the "
                                           "start's), m; the start attitude."),
        samples: int = typer.Option(200, "--samples", help="Monte Carlo samples per stance."),
        magnitude: Optional[float] = typer.Option(None, "--magnitude", help="Task magnitude, "
                                                  "N (default the booms' prismatic limit)."),
        seed: int = typer.Option(0, "--seed", help="Monte Carlo seed."),
        out_dir: Optional[Path] = typer.Option(None, "--out", "-o", help="Task folder "
                                               "(default: runs/<scenario>-task)."),
        quiet: bool = typer.Option(False, "--quiet", "-q", help="No summary."),
    ):
        """Choose the stance that applies the largest least task wrench at a point."""
        from reachbot.extras import require

        sc, folder = scenario_and_folder(scenario, out_dir, "task")   # checked before computing
        require("clarabel")
        from reachbot.task.study import task

        try:
            result = task(sc, point=point, wrenches=wrenches, directions=directions,
                          moments=moments, body=body, samples=samples, magnitude=magnitude,
                          seed=seed)
            result.save(folder)
        except (OutputError, FieldError) as exc:
            fail(str(exc))
        if quiet:
            return
        out.print(result.text(), markup=False, soft_wrap=True)
        out.print(f"wrote {literal(folder)}", markup=False)
