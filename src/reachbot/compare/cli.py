"""``reachbot compare``: the paper's design claims measured on a scenario (ReachBot against an
articulated-arm robot) into a compare folder."""

from __future__ import annotations

from pathlib import Path
from typing import Optional


def register(app) -> None:
    """Add the ``compare`` command to a typer application.

    ``reachbot compare [SCENARIO] [-o DIR] [--resolution H] [--quiet]`` writes ``compare.json``,
    ``workspace.png``, ``manipulation.png`` and ``scaling.png`` into ``DIR`` (default
    ``runs/<scenario>-compare``). Exit status: 0 written; 2 a bad scenario, bad input or a bad
    output place (checked before anything is computed).
    """
    import typer
    from rich.console import Console

    from reachbot.console import fail, literal, scenario_and_folder
    from reachbot.errors import FieldError, OutputError

    out = Console(highlight=False)

    @app.command("compare")
    def compare_command(
        scenario: Optional[str] = typer.Argument(None, help="Scenario TOML file or built-in "
                                                 "name (default: the paper's hallway)."),
        out_dir: Optional[Path] = typer.Option(None, "--out", "-o", help="Compare folder "
                                               "(default: runs/<scenario>-compare)."),
        resolution: Optional[float] = typer.Option(None, "--resolution", help="Workspace "
                                                   "grid spacing, m (default: about 250,000 "
                                                   "cells in the plane, 120,000 in 3D)."),
        quiet: bool = typer.Option(False, "--quiet", "-q", help="No summary."),
    ):
        """Compare ReachBot with an articulated-arm robot: reach, anchors, pull, mass."""
        sc, folder = scenario_and_folder(scenario, out_dir, "compare")   # checked before computing
        from reachbot.compare.study import compare

        try:
            result = compare(sc, resolution=resolution)
            result.save(folder)
        except OutputError as exc:
            fail(str(exc))
        except FieldError as exc:
            fail(str(exc))
        if quiet:
            return
        s = result.summary()
        unit = "m2" if sc.dimension == 2 else "m3"
        key = "workspace_area_m2" if sc.dimension == 2 else "workspace_volume_m3"
        for kind in ("reachbot", "arm"):
            r = s["robots"][kind]
            pull = "-" if r["max_pull_N"] is None else f"{r['max_pull_N']:.3g} N"
            tq = "-" if r["torque_for_pull_Nm"] is None else f"{r['torque_for_pull_Nm']:.3g} N m"
            route = {True: "yes", False: "no", None: "not searched"}[r["route_found"]]
            out.print(f"{kind:8s} mass {r['mass_kg']:.1f} kg, reach {r['reach_m']:.2f} m, "
                      f"workspace {r[key]:.3g} {unit}, anchors from start "
                      f"{r['anchors_reachable_from_start']}, route {route}, largest pull {pull}, "
                      f"torque for {s['common_pull_N']:.3g} N {tq}, traversal energy "
                      f"{'-' if r['traversal_energy_J'] is None else format(r['traversal_energy_J'], '.3g') + ' J'}",
                      markup=False)
        out.print(f"wrote {literal(folder)}", markup=False)
