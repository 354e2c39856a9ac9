"""`pneutune reproduce`: every experiment of `pneutune.experiments.EXPERIMENTS` into one report."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import typer

from pneutune.experiments import BACKGROUND
from pneutune.experiments.cli_common import _writable_dir


def reproduce(
    out: str = typer.Option(
        "report", "--out", metavar="DIR", help="Directory for index.html, figNN.png, metrics.json, traces/."
    ),
    quick: bool = typer.Option(False, "--quick", help="Shorter runs (for tests); the claims are still checked."),
    only: str = typer.Option(
        "",
        "--only",
        metavar="NAMES",
        help="Comma-separated experiments to run (default: all); "
        "into an existing report they replace their own sections and keep the rest.",
    ),
    seed: int = typer.Option(0, "--seed", min=0, help="Seed of every rig's sensor noise (>= 0)."),
) -> None:
    """Reproduce every figure of the paper into OUT: an HTML report with the numbers.

    Exit 1 when any of the paper's claims does not hold on the reproduced numbers (listed on stderr).
    """
    from pneutune.experiments import EXPERIMENTS, Context
    from pneutune.report import write_report
    from pneutune.validate import nonempty_path

    names = [n.strip() for n in only.split(",") if n.strip()] or list(EXPERIMENTS)
    for n in names:
        if n not in EXPERIMENTS:
            raise ValueError(f"unknown experiment {n!r}; choose from {', '.join(EXPERIMENTS)}")
    out_dir = _writable_dir(Path(nonempty_path("--out", out)))
    ctx = Context(quick=quick, seed=seed)
    results: list[Any] = []
    t0 = time.perf_counter()
    info: dict[str, Any] = {"quick": quick, "seed": seed}
    if only or len(names) < len(EXPERIMENTS):
        info["only"] = names
    # The studies that compute on worker processes (the envelope's sweep) start first, in a thread that only waits
    # for their workers, so this process computes the other experiments meanwhile (issue 27: the two cores busy);
    # each result is taken at its turn, in the order of the report.
    background = {n: _in_background(n, ctx) for n in names if n in BACKGROUND and len(names) > 1}
    try:
        _run_all(names, ctx, out_dir, background, results)
    except BaseException as exc:
        # nothing lost: the experiments finished before the failure (or Ctrl-C) keep their sections
        if results:
            write_report(
                results,
                out_dir,
                dict(info, wall_time_s=round(time.perf_counter() - t0, 1), interrupted=True),
                order=EXPERIMENTS,
            )
        if isinstance(exc, KeyboardInterrupt):
            _say_how_to_finish(results, names, out_dir, quick, seed)
            raise SystemExit(130) from None
        raise
    wall = time.perf_counter() - t0
    info["wall_time_s"] = round(wall, 1)
    index = write_report(results, out_dir, info, order=EXPERIMENTS)
    failed = [r.key for r in results if r.holds is False]
    kept = "" if not only else " (the other sections of the report kept)"
    typer.echo(f"wrote {index} ({len(results)} experiments, {wall:.1f} s){kept}")
    for r in results:
        mark = {True: "holds", False: "DOES NOT HOLD", None: "-"}[r.holds]
        typer.echo(f"  {r.key:<15} {mark:<14} {r.verdict}")
    if failed:
        typer.echo(f"pneutune: claims not reproduced: {', '.join(failed)}", err=True)
        raise SystemExit(1)


def _run_all(names: list[str], ctx: Any, out_dir: Path, background: dict[str, Any], results: list[Any]) -> None:
    """Run and plot the experiments `names` in order into `results` (appended one by one, so a failure keeps
    those done), with one progress bar each: simulate (2 parts) then plot (1 part), its own elapsed time."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from pneutune.experiments import run_experiment
    from pneutune.report.plots import print_copies

    with Progress(TextColumn("{task.description}"), BarColumn(), TimeElapsedColumn(), transient=False) as prog:
        tasks = {n: prog.add_task(f"{n:<15}", total=3, start=False) for n in names}
        for n in names:
            prog.start_task(tasks[n])
            r = background[n]() if n in background else run_experiment(n, ctx)
            prog.advance(tasks[n], 2)
            if r.plot is not None:
                with print_copies():
                    r.figures = r.plot(r, out_dir)
            prog.advance(tasks[n], 1)
            prog.stop_task(tasks[n])
            results.append(r)


def _say_how_to_finish(results: list[Any], names: list[str], out_dir: Path, quick: bool, seed: int) -> None:
    """After Ctrl-C: which experiments were kept and the command that runs the rest."""
    done = {r.key for r in results}
    rest = [n for n in names if n not in done]
    flags = " --quick" * quick + (f" --seed {seed}" if seed else "")
    typer.echo(
        f"interrupted: {len(done)} of {len(names)} experiments kept in {out_dir}"
        + (f" ({', '.join(r.key for r in results)})" if results else "")
        + f"; to finish: pneutune reproduce --out {out_dir}{flags} --only {','.join(rest)}",
        err=True,
    )


def _in_background(name: str, ctx: Any) -> Any:
    """Start experiment `name` in a daemon thread; returns a function that waits for its result (or re-raises its
    error). A daemon: an interrupted reproduction does not wait for it."""
    import threading

    from pneutune.experiments import run_experiment

    box: dict[str, Any] = {}

    def work() -> None:
        try:
            box["result"] = run_experiment(name, ctx)
        except BaseException as exc:  # noqa: BLE001 - handed to the main thread at the experiment's turn
            box["error"] = exc

    thread = threading.Thread(target=work, name=f"reproduce-{name}", daemon=True)
    thread.start()

    def result() -> Any:
        thread.join()
        if "error" in box:
            raise box["error"]
        return box["result"]

    return result
