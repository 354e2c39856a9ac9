"""Commands of the experiments room: `reproduce`, `simulate`, `identify`."""

from __future__ import annotations

import enum
import math
import os
import time
from pathlib import Path
from typing import Any

import numpy as np
import typer

from pneutune.metrics import MOVE_BAND_MM, MOVE_MONITORING_S
from pneutune.names import ControllerKind, Cylinder
from pneutune.reference import REFERENCE_HELP


class Impl(str, enum.Enum):
    """Which implementation of the closed loop runs: the Python loop (the numba twin, the Python controllers) or
    the whole loop in C (the C twin, the C core's self-tuner, P and pole placement ported: issue 27)."""

    python = "python"
    c = "c"


def _writable_dir(out: Path) -> Path:
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".pneutune-write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise OSError(f"cannot write to --out {out}: {exc.strerror or exc}") from None
    return out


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
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from pneutune.experiments import EXPERIMENTS, Context, run_experiment
    from pneutune.report import write_report
    from pneutune.report.plots import print_copies
    from pneutune.validate import nonempty_path

    names = [n.strip() for n in only.split(",") if n.strip()] or list(EXPERIMENTS)
    for n in names:
        if n not in EXPERIMENTS:
            raise ValueError(f"unknown experiment {n!r}; choose from {', '.join(EXPERIMENTS)}")
    out_dir = _writable_dir(Path(nonempty_path("--out", out)))
    ctx = Context(quick=quick, seed=seed)
    results = []
    t0 = time.perf_counter()
    # One bar per experiment: simulate (2 parts) then plot (1 part); its own elapsed time.
    info: dict[str, Any] = {"quick": quick, "seed": seed}
    if only or len(names) < len(EXPERIMENTS):
        info["only"] = names
    # The studies that compute on worker processes (the envelope's sweep) start first, in a thread that only waits
    # for their workers, so this process computes the other experiments meanwhile (issue 27: the two cores busy);
    # each result is taken at its turn, in the order of the report.
    background = {n: _in_background(n, ctx) for n in names if n in BACKGROUND and len(names) > 1}
    try:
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
            done = {r.key for r in results}
            rest = [n for n in names if n not in done]
            flags = " --quick" * quick + (f" --seed {seed}" if seed else "")
            typer.echo(
                f"interrupted: {len(done)} of {len(names)} experiments kept in {out_dir}"
                + (f" ({', '.join(r.key for r in results)})" if results else "")
                + f"; to finish: pneutune reproduce --out {out_dir}{flags} --only {','.join(rest)}",
                err=True,
            )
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


#: Experiments whose computation runs on worker processes (`pneutune.sweep.study`: a local process pool).
BACKGROUND = ("envelope",)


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


def simulate(
    controller: ControllerKind = typer.Option(ControllerKind.self_tuning, "--controller", help="Which controller."),
    cylinder: Cylinder = typer.Option(Cylinder.airpel, "--cylinder", help="Which cylinder preset."),
    reference: str = typer.Option("step:10", "--reference", metavar="SPEC", help=REFERENCE_HELP),
    duration: float = typer.Option(20.0, "--duration", help="Simulated time (s): at least one sample."),
    out: str | None = typer.Option(
        None,
        "--out",
        metavar="CSV",
        help="CSV of every sample (default sim-YYYYmmdd-HHMMSS.csv); an older file of that name is replaced "
        "only by the complete new one.",
    ),
    plot: str | None = typer.Option(None, "--plot", metavar="PNG", help="Also draw the run into this PNG."),
    impl: Impl = typer.Option(
        Impl.python,
        "--impl",
        help="python: the Python loop (numba twin, Python controllers); c: the whole loop in C (the C twin and the "
        "controller's C port; the same run as the Python loop on the C twin, bit for bit).",
    ),
    seed: int = typer.Option(0, "--seed", min=0, help="Seed of the rig's sensor noise (>= 0)."),
    band: float = typer.Option(
        MOVE_BAND_MM, "--band", metavar="MM", help="Move complete: tolerance band about each target (mm, >= 0)."
    ),
    monitoring: float = typer.Option(
        MOVE_MONITORING_S, "--monitoring", metavar="S", help="Move complete: time the load stays in the band (s)."
    ),
) -> None:
    """Simulate one closed-loop run against the physics twin and log it to CSV.

    Pole placement uses the model identified on the same twin under P control (as the
    paper did); P control and the fixed design are told the preset's static balance.
    When the reference has moves or steps, prints their "move complete" figures
    (`pneutune.metrics.move_metrics`: error during the moves, overshoot, settling into --band
    held for --monitoring).
    """
    from pneutune.experiments.runs import make_controller, simulate_run
    from pneutune.reference import check_reference, parse_reference
    from pneutune.rig import preset
    from pneutune.runtime.log import part_path, unique_path
    from pneutune.simulation import TRACE_COLUMNS
    from pneutune.validate import nonempty_path, number, sample_count

    out_path = unique_path("sim") if out is None else Path(nonempty_path("--out", out))
    plot_path = Path(nonempty_path("--plot", plot)) if plot is not None else None
    ref = parse_reference(reference)
    number("--band", band, ge=0.0, unit="mm")
    number("--monitoring", monitoring, ge=0.0, unit="s")
    p0 = preset(cylinder.value)
    sample_count("--duration", duration, p0.sample_time, columns=len(TRACE_COLUMNS))
    check_reference(ref, stroke_mm=p0.stroke_mm, sample_time_s=p0.sample_time, start_mm=p0.mid_stroke_mm)
    for flag, path in (("--out", out_path), ("--plot", plot_path)):
        if path is not None and not path.parent.exists():
            raise OSError(f"cannot write {flag} {path}: directory {path.parent} does not exist")
    ctrl, params, vm = make_controller(controller.value, cylinder.value, impl=impl.value, seed=seed)
    trace = simulate_run(params, ctrl, vm, ref, duration, seed=seed, impl=impl.value)
    part = part_path(out_path)  # the whole trace, then renamed: an older file is never left truncated
    try:
        trace.to_csv(part)
        os.replace(part, out_path)
    except OSError as exc:
        raise OSError(f"cannot write --out {out_path}: {exc.strerror or exc}") from None
    finally:
        part.unlink(missing_ok=True)
    e = trace["reference_mm"] - trace["position_mm"]
    typer.echo(
        f"wrote {out_path}: {len(trace)} samples at {params.sample_time * 1e3:.1f} ms, "
        f"RMS error {np.sqrt(np.mean(e**2)):.3f} mm"
    )
    line = move_summary(trace, band_mm=band, monitoring_s=monitoring)
    if line:
        typer.echo(line)
    if plot_path is not None:
        from pneutune.experiments.runs import plot_run

        plot_run(trace, plot_path, f"{controller.value}, {cylinder.value}, {ref.spec()}")
        typer.echo(f"wrote {plot_path}")


def move_summary(trace, *, band_mm: float, monitoring_s: float) -> str:
    """One line of the "move complete" figures of a run (`pneutune.metrics.move_metrics`); "" without moves."""
    from pneutune.metrics import move_metrics

    m = move_metrics(trace, band_mm=band_mm, monitoring_s=monitoring_s)
    n = int(m["moves"])
    if not n:
        return ""
    parts = [f"{n} move{'s' if n > 1 else ''}"]
    if math.isfinite(m["move_error_during_mm"]):
        parts.append(f"error during the moves max {m['move_error_during_mm']:.3f} mm")
    parts.append(f"overshoot past the target max {m['move_overshoot_mm']:.3f} mm")
    done = int(m["moves_completed"])
    complete = f"complete (+-{band_mm:g} mm held {monitoring_s:g} s) {done} of {n}"
    if done:
        complete += (
            f", in the band at worst {m['move_settling_time_s']:.3f} s after the profile's end "
            f"(complete {monitoring_s:g} s later)"
        )
    parts.append(complete)
    return ": ".join(parts[:1]) + ": " + ", ".join(parts[1:])


def identify(
    log: Path = typer.Argument(..., help="CSV of a run (from `simulate`, `run` or `commission`)."),
    start: float | None = typer.Option(None, "--start", help="Fit only samples at time_s >= this (s)."),
    end: float | None = typer.Option(None, "--end", help="Fit only samples at time_s < this (s)."),
    phase: str | None = typer.Option(
        None,
        "--phase",
        metavar="NAME",
        help="A commissioning log: fit this phase only (names in its sidecar; 'all' = the whole log). "
        "Default (without --start/--end): its last identification phase, the one the session's model was fitted on.",
    ),
) -> None:
    """Fit the paper's integrating model, eq. (11), to a logged run and print it; warn when the fit is poor."""
    from pneutune.ident import fit_integrating_model
    from pneutune.runtime.log import read_log_lines
    from pneutune.validate import number

    for flag, v in (("--start", start), ("--end", end)):
        if v is not None:
            number(flag, v, unit="s")
    if start is not None and end is not None and not end > start:
        raise ValueError(f"--end {end:g} s: must be after --start {start:g} s")
    cols, lines = read_log_lines(log, numeric=("position_mm", "u_prime_kpa"), numeric_if_present=("time_s",))
    y_all, u_all = cols["position_mm"], cols["u_prime_kpa"]
    t = cols.get("time_s")
    breaks = np.zeros(len(y_all), dtype=bool)  # breaks[k]: sample k does not follow sample k-1
    ts = None
    if t is not None:
        ts, breaks = _timebase(log, t, lines)
    sel, what = _selection(log, len(y_all), t, start, end, phase)
    ok = np.isfinite(y_all) & np.isfinite(u_all) & sel
    run = _longest_stretch(ok, breaks)  # skip I/O misses and skipped deadlines
    y, u = y_all[run], u_all[run]
    try:
        m = fit_integrating_model(y, u, sample_time=ts)
    except ValueError as exc:
        where = f"lines {lines[run.start]}-{lines[run.stop - 1]}" if run.stop > run.start else "no usable rows"
        raise ValueError(f"{log}: {where}{f' of {what}' if what else ''}: {exc}") from None
    n_all = int(sel.sum())
    if what:
        typer.echo(f"selection    {what}")
    typer.echo(
        f"samples      {len(y)}"
        + (f" at {ts * 1e3:.2f} ms" if ts else "")
        + (
            f" (longest unbroken stretch of {n_all}, lines {lines[run.start]}-{lines[run.stop - 1]})"
            if len(y) < n_all
            else ""
        )
    )
    typer.echo(f"a1           {m.a1:.4f}")
    typer.echo(f"b2           {m.b2:.5f} mm/kPa/sample²")
    typer.echo(f"balance      {m.balance_kpa:.2f} kPa")
    typer.echo(f"residual std {m.residual_std:.4g} mm/sample")
    typer.echo(f"A(z^-1)      {_poly(m.A, 4)}")
    typer.echo(f"B(z^-1)      {_poly(m.B, 5)}")
    typer.echo(
        f"model        A(z^-1) y(k) = B(z^-1) u'(k) + d, d = {m.d:.4g} mm"
        + (f", Ts = {ts * 1e3:.2f} ms" if ts else "")
        + " (eq. 11)"
    )
    for warning in _fit_warnings(log, m, y, u, ts):
        typer.echo(f"warning: {warning}", err=True)


#: The share of the velocity's variance a usable eq. (11) fit explains at least: the commissioning's own
#: identification travel on the twin reaches 0.997, a fit across a whole commissioning log (rest, lift-off,
#: balance search and travel together) 0.86 with b2 a hundredth of the travel's (measured, issue 23).
MIN_EXPLAINED = 0.95


def _selection(
    log: Path, n: int, t: np.ndarray | None, start: float | None, end: float | None, phase: str | None
) -> tuple[np.ndarray, str]:
    """(rows to fit, what they are): the --phase (or a commissioning log's identification phase) within the
    --start / --end window."""
    from pneutune.runtime.log import read_sidecar, sidecar_path

    sel = np.ones(n, dtype=bool)
    what: list[str] = []
    phases: list[dict] = []
    if sidecar_path(log).exists():
        try:
            meta = read_sidecar(log)
            found = (meta.get("outcome") or {}).get("phases") or meta.get("phases") or []
            phases = [p for p in found if isinstance(p, dict) and "name" in p and "first_row" in p]
        except (OSError, ValueError, AttributeError):
            phases = []
    names = [str(p["name"]) for p in phases]
    if phase is None:  # a time window alone selects from the whole log
        ident = [p for p in phases if str(p["name"]).startswith("identification")]
        chosen = ident[-1] if ident and start is None and end is None else None
    elif phase == "all":
        chosen = None
        what.append("the whole log (--phase all)")
    else:
        if not phases:
            raise ValueError(
                f"--phase {phase!r}: {log} has no phases (its sidecar lists none: not a commissioning log)"
            )
        if phase not in names:
            raise ValueError(f"--phase {phase!r}: not a phase of {log} (its phases: {', '.join(names)}, or all)")
        chosen = phases[len(names) - 1 - names[::-1].index(phase)]
    if chosen is not None:
        first = int(chosen["first_row"])
        rows = int(chosen.get("rows", n - first))
        sel[:] = False
        sel[first : first + rows] = True
        default = " (the commissioning's fit; --phase all for the whole log)" if phase is None else ""
        what.append(f"phase {chosen['name']}, rows {first + 1}-{first + rows} of {n}{default}")
    if start is not None or end is not None:
        if t is None:
            raise ValueError(f"--start / --end: {log} has no time_s column")
        lo = -np.inf if start is None else start
        hi = np.inf if end is None else end
        sel &= (t >= lo) & (t < hi)
        what.append(f"time {lo:g}-{hi:g} s")
        if not sel.any():
            raise ValueError(f"--start / --end: no sample of {log} lies in {lo:g}-{hi:g} s")
    return sel, ", ".join(what)


def _fit_warnings(log: Path, m, y: np.ndarray, u: np.ndarray, ts: float | None) -> list[str]:
    """Why the fit may not be the plant's: implausible (`runtime.supervisor.implausible_model`), b2 far from what
    gravity predicts, little of the velocity explained, an ill-conditioned regressor (the commissioning's bounds)."""
    from pneutune.devices import GRAVITY_M_S2
    from pneutune.runtime.commission import CommissionSettings
    from pneutune.runtime.log import read_sidecar, sidecar_path
    from pneutune.runtime.supervisor import implausible_model

    settings = CommissionSettings()
    limits = (-math.inf, math.inf)
    if sidecar_path(log).exists():
        try:
            lim = (read_sidecar(log).get("valve_map") or {}).get("limits_kpa")
            limits = (float(lim[0]), float(lim[1])) if lim else limits
        except (OSError, ValueError, TypeError, AttributeError, IndexError):
            pass
    out = []
    why = implausible_model(float(m.a1), float(m.b2), float(m.balance_kpa), limits)
    if why is not None:
        out.append(f"implausible model: {why}")
    if ts and m.b2 > 0 and m.balance_kpa > 0:
        gravity_b2 = 1e3 * GRAVITY_M_S2 * ts**2 / m.balance_kpa  # a free mass M = A1 Bp / g
        lo, hi = settings.scale_band
        if not lo <= m.b2 / gravity_b2 <= hi:
            out.append(
                f"b2 = {m.b2:.5f} is {m.b2 / gravity_b2:.3g} x what gravity predicts from the fitted balance "
                f"({gravity_b2:.4f} mm/kPa/sample^2; outside {lo:g}-{hi:g} x): not this plant's gain?"
            )
    dy = np.diff(y)
    var = float(np.var(dy[1:])) if dy.size > 2 else 0.0
    explained = 1.0 - m.residual_std**2 / var if var > 0 else math.nan
    if math.isfinite(explained) and explained < MIN_EXPLAINED:
        out.append(
            f"poor fit: the model explains {100 * explained:.0f} % of the velocity's variance (residual std "
            f"{m.residual_std:.3g} mm/sample; a usable fit explains >= {100 * MIN_EXPLAINED:.0f} %): "
            "does the data mix phases? (--phase, --start/--end)"
        )
    if dy.size > 2:
        phi = np.column_stack([dy[:-1], u[: len(dy) - 1], np.ones(len(dy) - 1)])
        cond = float(np.linalg.cond(phi / np.maximum(np.abs(phi).max(axis=0), 1e-300)))
        if not cond <= settings.max_condition:
            out.append(
                f"ill-conditioned: the regressor's condition number {cond:.3g} exceeds {settings.max_condition:g} "
                "(not enough excitation)"
            )
    return out


def _poly(c, digits: int) -> str:
    """A polynomial in z^-1 as text: ``1 - 1.75 z^-1 + 0.75 z^-2``."""
    terms: list[str] = []
    for i, v in enumerate(np.asarray(c, dtype=float)):
        if v == 0:
            continue
        mag = f"{abs(v):.{digits}g}"
        term = mag if i == 0 else f"{mag} z^-{i}"
        terms.append((("-" if v < 0 else "") if not terms else (" - " if v < 0 else " + ")) + term)
    return "".join(terms) or "0"


def _timebase(log: Path, t: np.ndarray, lines: np.ndarray) -> tuple[float | None, np.ndarray]:
    """(sample time, breaks) of a log's time column; ValueError names the line of a bad step.

    A step of a whole number of sample times (a deadline the runner skipped) breaks the data
    like an I/O miss; a time that does not increase, or a step that is not a whole number of
    sample times, is refused: eq. (11) needs a fixed sample time.
    """
    breaks = np.zeros(len(t), dtype=bool)
    if len(t) < 2:
        return None, breaks
    bad = np.nonzero(~np.isfinite(t))[0]
    if bad.size:
        raise ValueError(f"{log}: line {lines[bad[0]]}, column 'time_s': {t[bad[0]]} is not a finite time")
    dt = np.diff(t)
    back = np.nonzero(dt <= 0)[0]
    if back.size:
        k = back[0] + 1
        raise ValueError(
            f"{log}: line {lines[k]}, column 'time_s': {t[k]:g} s does not increase from "
            f"{t[k - 1]:g} s on line {lines[k - 1]} (time must run forwards)"
        )
    ts = float(np.median(dt))
    ratio = dt / ts
    whole_steps = np.round(ratio)
    off = np.nonzero(np.abs(ratio - whole_steps) > 0.02)[0]
    if off.size:
        k = off[0] + 1
        raise ValueError(
            f"{log}: line {lines[k]}, column 'time_s': a step of {dt[k - 1] * 1e3:.4g} ms where the "
            f"sample time is {ts * 1e3:.4g} ms (the median step): eq. (11) needs uniform samples"
        )
    breaks[1:] = whole_steps > 1
    return ts, breaks


def _longest_stretch(ok: np.ndarray, breaks: np.ndarray) -> slice:
    """The longest run of consecutive `ok` samples none of which (after its first) `breaks` the data."""
    best, start = slice(0, 0), None

    def close(stop: int) -> None:
        nonlocal best
        if start is not None and stop - start > best.stop - best.start:
            best = slice(start, stop)

    for k in range(len(ok)):
        if not ok[k]:
            close(k)
            start = None
        elif start is None:
            start = k
        elif breaks[k]:
            close(k)
            start = k
    close(len(ok))
    return best


def register(app: typer.Typer) -> None:
    """Attach this room's commands to the `pneutune` app."""
    app.command("reproduce")(reproduce)
    app.command("simulate")(simulate)
    app.command("identify")(identify)
