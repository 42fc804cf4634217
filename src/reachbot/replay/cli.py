"""``reachbot view``, ``reachbot export-html`` and ``reachbot animate``: replays of a run folder.

Add the commands to the main application with :func:`register`. All three read the run folder
only (:func:`reachbot.replay.scene.load_scene`), and accept a planned scenario too (a folder
with only ``scenario.toml``, a scenario file or a built-in name: the stances, no motion), and a
study folder: ``--run RUN_ID`` picks one of its runs, simulated again from the study's base
scenario and the run's overrides (:mod:`reachbot.replay.study`); ``view`` without ``--run``
starts with the first and lets you pick another in the page.

Exit status: 0 done; 2 a broken run folder (a missing or truncated Parquet file, a metrics file
of another run, a malformed scenario), a bad option, a bad output place or, for ``view``, a busy
port: one line on standard error; 130 / 143 interrupted (``view`` runs until Ctrl-C).
"""

from __future__ import annotations

import time
from pathlib import Path

import typer

from reachbot.console import err_console, fail, literal
from reachbot.errors import InputError, OutputError


def _scene(run_dir: str):
    from reachbot.replay.scene import load_scene

    try:
        return load_scene(run_dir)
    except InputError as exc:
        fail(str(exc))


_SCALE_HELP = ("The load at full boom colour: run (this run's largest |tension|) or limit (the "
               "prismatic force limit); the colour bar states it.")


def _load_scale(value: str) -> str:
    if value not in ("run", "limit"):
        fail(f"--load-scale: must be run or limit (got {value!r})")
    return value


_RUN_HELP = "Of a study folder: the run to replay (its id, or the id's first digits), " \
    "simulated again from the study's base scenario and the run's overrides."


def _study(run_dir: str, run: str | None, required: bool):
    """For a study folder: ``(scene, runs, chosen, base)``, the chosen run simulated again
    (``--run``, or without it the first valid run unless ``required``); ``None`` for any other
    source (where ``--run`` is refused)."""
    from reachbot.replay.scene import resolve_source
    from reachbot.replay.study import base_scenario, choose_hint, is_study_folder, pick
    from reachbot.replay.study import study_runs, study_scene

    try:
        path = resolve_source(run_dir)
    except InputError as exc:
        fail(str(exc))
    if not is_study_folder(path):
        if run is not None:
            fail(f"--run: only for a study folder; {run_dir} is not one")
        return None
    try:
        runs = study_runs(path)
        base = base_scenario(path, runs)
        valid = [r for r in runs if r.status != "invalid"]
        if run is None:
            if required or not valid:
                fail(choose_hint(run_dir, runs))
            chosen = valid[0]
        else:
            chosen = pick(runs, run, run_dir)
        err_console().print(f"simulating run {chosen.run_id[:12]} ({literal(chosen.label)}) of "
                            f"{literal(run_dir)} again", soft_wrap=True)
        scene = study_scene(path, chosen, base)
    except InputError as exc:
        fail(str(exc))
    return scene, valid, chosen, base


def view(
    run_dir: str = typer.Argument(..., help="Run folder, folder of run folders, study folder, "
                                  "planned scenario folder or file, or built-in scenario name."),
    port: int = typer.Option(8080, "--port", help="Port on 127.0.0.1."),
    browser: bool = typer.Option(True, "--browser/--no-browser",
                                 help="Open the page in the default browser."),
    run: str = typer.Option(None, "--run", help=_RUN_HELP + " Default: the first; the page "
                            "lets you pick another."),
    load_scale: str = typer.Option("run", "--load-scale", help=_SCALE_HELP),
):
    """Serve an interactive 3D replay of a run on 127.0.0.1 (viser); Ctrl-C stops it."""
    if not 1 <= port <= 65535:
        fail(f"--port: must be 1..65535 (got {port})")
    _load_scale(load_scale)
    from reachbot.replay.scene import find_runs, is_run_folder, resolve_source

    runs, current = [], None
    study = _study(run_dir, run, required=False)
    if study is not None:  # a study: pick a run in the page, each simulated again when picked
        from reachbot.replay.study import study_scene

        scene, valid, chosen, base = study
        study_path = resolve_source(run_dir)
        runs = [(r.label, r) for r in valid]
        current = chosen.label

        def load(r):
            return study_scene(study_path, r, base)
    else:
        load = None
        try:
            path = resolve_source(run_dir)
        except InputError as exc:
            fail(str(exc))
        if path.is_dir() and not is_run_folder(path) and not (path / "scenario.toml").exists():
            runs = [(str(r.relative_to(path)), r) for r in find_runs(path)]
        if runs:  # a folder of run folders: pick one in the page, the first to start with
            current, first = runs[0]
            scene = _scene(first)
        else:
            scene = _scene(run_dir)
    from reachbot.replay.viewer import PortBusy, Replay

    replay = Replay(scene, port=port, runs=runs, current=current, load=load,
                    load_scale=load_scale)
    try:
        try:
            replay.start()
        except PortBusy:
            fail(f"--port: port {port} on 127.0.0.1 is in use by another program; give another "
                 "with --port")
        except OSError as exc:
            fail(f"--port: cannot listen on 127.0.0.1:{port} ({exc.strerror or exc})")
        out = err_console()
        what = "planned scenario" if scene.kind == "plan" else (
            f"run ({[lb for lb, _ in runs].index(current) + 1} of {len(runs)} in "
            f"{literal(run_dir)})" if runs else "run")
        out.print(f"replaying {what} {literal(scene.name)} ({scene.n_frames} frames) at "
                  f"{replay.url} - Ctrl-C to stop", soft_wrap=True)
        if browser:
            import webbrowser

            webbrowser.open(replay.url)
        replay.wait()
    finally:
        replay.stop()


def export_html(
    run_dir: str = typer.Argument(..., help="Run folder or planned scenario."),
    output: Path = typer.Option(..., "--output", "-o", help="The HTML file to write."),
    fps: float = typer.Option(20.0, "--fps", help="Frames kept per simulated second."),
    run: str = typer.Option(None, "--run", help=_RUN_HELP),
    load_scale: str = typer.Option("run", "--load-scale", help=_SCALE_HELP + " The page "
                                   "offers the other too."),
):
    """Write one self-contained HTML file that replays a run offline (open replay.html#t=120
    for a paused view at 120 s)."""
    from reachbot.outputs import check_file
    from reachbot.replay.html import SIGNATURE
    from reachbot.replay.html import export_html as write

    if not (fps > 0 and fps <= 1000):
        fail(f"--fps: must be in (0, 1000] (got {fps})")
    _load_scale(load_scale)
    try:
        check_file(output, "--output", signature=SIGNATURE)  # before reading anything
    except OutputError as exc:
        fail(str(exc))
    started = time.perf_counter()
    study = _study(run_dir, run, required=True)
    scene = study[0] if study is not None else _scene(run_dir)
    try:
        info = write(scene, output, fps=fps, load_scale=load_scale)
    except (OutputError, InputError) as exc:
        fail(str(exc))
    err_console().print(f"wrote {literal(output)}: {info['bytes'] / 1e6:.2f} MB, "
                        f"{info['frames']} frames, in {time.perf_counter() - started:.2f} s",
                        soft_wrap=True)


def animate(
    run_dir: str = typer.Argument(..., help="Run folder or planned scenario."),
    output: Path = typer.Option(..., "--output", "-o", help="run.mp4 (H.264) or run.gif."),
    fps: float = typer.Option(30.0, "--fps", help="Video frames per second."),
    speed: float = typer.Option(10.0, "--speed", help="Simulated seconds per video second."),
    color: str = typer.Option("load", "--color", help="Booms coloured by load or fos."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar."),
    run: str = typer.Option(None, "--run", help=_RUN_HELP),
    load_scale: str = typer.Option("run", "--load-scale", help=_SCALE_HELP),
):
    """Render a video of a run: H.264 MP4 (ffmpeg from imageio-ffmpeg) or GIF."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn
    from rich.progress import TimeElapsedColumn, TimeRemainingColumn

    from reachbot.replay.video import check_video, frame_times, write_video

    if color not in ("load", "fos"):
        fail(f"--color: must be load or fos (got {color!r})")
    _load_scale(load_scale)
    if not (0 < fps <= 240):
        fail(f"--fps: must be in (0, 240] (got {fps})")
    try:
        check_video(output, "--output")
    except OutputError as exc:
        fail(str(exc))
    study = _study(run_dir, run, required=True)
    scene = study[0] if study is not None else _scene(run_dir)
    started = time.perf_counter()
    try:
        total = len(frame_times(scene, fps, speed))
        with Progress(TextColumn("[bold]rendering"), BarColumn(), MofNCompleteColumn(),
                      TimeElapsedColumn(), TimeRemainingColumn(), console=err_console(),
                      disable=quiet, transient=True) as bar:
            task = bar.add_task("frames", total=total)
            info = write_video(scene, output, fps=fps, speed=speed, mode=color,
                               load_scale=load_scale,
                               progress=lambda done, n: bar.update(task, completed=done))
    except (OutputError, InputError) as exc:
        fail(str(exc))
    if not quiet:
        err_console().print(f"wrote {literal(output)}: {info['frames']} frames, "
                            f"{info['duration']:.1f} s at {fps:g} fps ({speed:g}x), "
                            f"{info['bytes'] / 1e6:.2f} MB, in "
                            f"{time.perf_counter() - started:.1f} s", soft_wrap=True)


def register(app: typer.Typer) -> None:
    """Add ``view``, ``export-html`` and ``animate`` to a Typer application."""
    app.command("view")(view)
    app.command("export-html")(export_html)
    app.command("animate")(animate)


__all__ = ["animate", "export_html", "register", "view"]

