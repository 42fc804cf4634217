"""``reachbot optimise``: a scenario's paths timed under every limit, into a trajectory
folder."""

from __future__ import annotations

from pathlib import Path
from typing import Optional


def register(app) -> None:
    """Add the ``optimise`` command to a typer application.

    ``reachbot optimise [SCENARIO] [-o DIR] [--objective time|margin] [--margin M]
    [--duration T] [--fos F] [--quiet]`` writes ``trajectory_plan.parquet``,
    ``trajectory.json`` and ``trajectory.png`` into ``DIR`` (default
    ``runs/<scenario>-trajectory``). Exit status: 0 written; 1 no timing meets the limits; 2 a
    bad scenario, bad input or a bad output place (checked before anything is computed).
    """
    import typer
    from rich.console import Console

    from reachbot.console import fail, literal, scenario_and_folder
    from reachbot.errors import FieldError, OutputError, ScenarioError

    out = Console(highlight=False)

    @app.command("optimise")
    def optimise_command(
        scenario: Optional[str] = typer.Argument(None, help="Scenario TOML file or built-in "
                                                 "name (default: the paper's hallway)."),
        out_dir: Optional[Path] = typer.Option(None, "--out", "-o", help="Trajectory folder "
                                               "(default: runs/<scenario>-trajectory)."),
        objective: str = typer.Option("time", "--objective", help="time: least time keeping "
                                      "--margin; margin: the largest margin within --duration; "
                                      "energy: the least joint energy within --duration; mix: the least "
                                      "energy + --time-weight x time."),
        margin: float = typer.Option(0.2, "--margin", help="Share of every actuator, boom and "
                                     "grip limit kept for feedback and noise, 0 to 0.95."),
        duration: Optional[float] = typer.Option(None, "--duration", help="Traversal time "
                                                 "allowed, s (objectives margin and energy)."),
        fos: Optional[float] = typer.Option(None, "--fos", help="Least boom factor of safety "
                                            "(default: controller.fos with qp, else 1)."),
        max_speed: float = typer.Option(0.1, "--max-speed", help="Body speed bound, m/s."),
        max_rate: float = typer.Option(0.2, "--max-rate", help="Body turn-rate bound, rad/s."),
        max_tip_speed: float = typer.Option(0.2, "--max-tip-speed", help="Moving tip's speed "
                                            "bound, m/s."),
        grip_probability: float = typer.Option(0.99, "--grip-probability", help="Least "
                                               "probability that no grip of a stance fails, "
                                               "where the world has a strength model."),
        time_weight: Optional[float] = typer.Option(None, "--time-weight", help="J per s: "
                                                    "the price of time (objective mix)."),
        quiet: bool = typer.Option(False, "--quiet", "-q", help="No summary."),
    ):
        """Time the scenario's paths as fast as every actuator, boom and grip limit allows."""
        sc, folder = scenario_and_folder(scenario, out_dir, "trajectory")   # checked before computing
        from reachbot.extras import require

        require("toppra")
        from reachbot.trajectory.optimise import SpeedBounds, TrajectoryError, optimise

        try:
            plan = optimise(sc, objective=objective, margin=margin, duration=duration, fos=fos,
                            bounds=SpeedBounds(max_speed, max_rate, max_tip_speed),
                            grip_probability=grip_probability, time_weight=time_weight)
        except TrajectoryError as exc:
            fail(str(exc), code=1, prefix="error:")
        except (FieldError, ScenarioError) as exc:
            fail(str(exc))
        try:
            plan.save(folder)
        except OutputError as exc:
            fail(str(exc))
        if quiet:
            return
        report = plan.check()
        out.print(plan.summary(), markup=False, soft_wrap=True)
        out.print(f"checked at {report.factor} times the optimiser's grid ({report.samples} "
                  f"samples): "
                  f"largest use of any limit {report.max_use:.3f} (kept at most "
                  f"{1 - plan.margin:.2f}), largest speed over its bound "
                  f"{report.max_speed_ratio:.3f}, joint energy {report.energy_J:.3g} J",
                  markup=False, soft_wrap=True)
        out.print(f"wrote {literal(folder)}", markup=False)
