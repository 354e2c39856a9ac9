"""Commands of the experiments room: `reproduce`, `simulate`, `identify`, `report` (one run log's report)."""

from __future__ import annotations

import enum
import math
import os
import time
from pathlib import Path
from typing import Any

import numpy as np
import typer

from pneutune.ident import HOLDOUT_FRACTION
from pneutune.metrics import MOVE_BAND_MM, MOVE_MONITORING_S
from pneutune.names import ControllerKind, Cylinder
from pneutune.reference import REFERENCE_HELP


class Impl(str, enum.Enum):
    """Which implementation of the closed loop runs: the Python loop (the numba twin, the Python controllers) or
    the whole loop in C (the C twin, the C core's self-tuner, P and pole placement ported: issue 27)."""

    python = "python"
    c = "c"


class Noise(str, enum.Enum):
    """The twin's sensor noise in `pneutune simulate`: the preset's, or none (issue 25)."""

    on = "on"
    off = "off"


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


def _controller_help() -> str:
    """The --controller help of `simulate`: every name of the factory table (`pneutune.factory.CONTROLLERS`)."""
    from pneutune.factory import CONTROLLER_ALIASES, CONTROLLERS

    aliases = ", ".join(a for a in CONTROLLER_ALIASES if "_" not in a)
    return f"{' | '.join(CONTROLLERS)} (aliases: {aliases}): pneutune.factory.CONTROLLERS."


#: The --controller help of `simulate`: every name of the factory table (`pneutune.factory.CONTROLLERS`).
CONTROLLER_HELP = _controller_help()


def complete_controller(incomplete: str) -> list[str]:
    """Shell completion of --controller: the names of the factory table starting with `incomplete` (read from the
    table now: a controller added to it is completed too)."""
    from pneutune.factory import CONTROLLERS

    return [name for name in CONTROLLERS if name.startswith(incomplete)]


def check_impl_c(kind: str) -> None:
    """Refuse ``--impl c`` for a table name without a C port (`pneutune.factory.C_LOOP_CONTROLLERS`), one line
    naming the ones that have one, before anything is built (a design identified on the twin costs seconds)."""
    from pneutune.factory import C_LOOP_CONTROLLERS, CONTROLLERS

    if kind not in C_LOOP_CONTROLLERS:
        ported = ", ".join(e.c_port for e in CONTROLLERS.values() if e.c_port)
        raise ValueError(
            f"--impl c: --controller {kind} has no C port ({', '.join(C_LOOP_CONTROLLERS)} have; {ported} "
            "name the C self-tuners, also in the Python loop)"
        )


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
    controller: str = typer.Option(
        ControllerKind.self_tuning.value,
        "--controller",
        metavar="NAME",
        help=CONTROLLER_HELP,
        autocompletion=complete_controller,
    ),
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
    noise: Noise = typer.Option(
        Noise.on,
        "--noise",
        help="on: the preset's sensor noise; off: none, so another tool reproduces the run bit for bit "
        "(the FMUs with noise = false, docs/fmu.md).",
    ),
    band: float = typer.Option(
        MOVE_BAND_MM, "--band", metavar="MM", help="Move complete: tolerance band about each target (mm, >= 0)."
    ),
    monitoring: float = typer.Option(
        MOVE_MONITORING_S, "--monitoring", metavar="S", help="Move complete: time the load stays in the band (s)."
    ),
    mass_kg: float | None = typer.Option(
        None, "--mass-kg", metavar="KG", help="The plant: load mass M (kg); default the preset's 4.5 kg (Table I)."
    ),
    supply_kpa: float | None = typer.Option(
        None,
        "--supply-kpa",
        metavar="KPA",
        help="The plant: supply pressure (kPa gauge); default the rig TOML's \\[rig] supply_kpa, "
        "else the preset's 700.",
    ),
    sample_time: float | None = typer.Option(
        None,
        "--sample-time",
        metavar="S",
        help="The plant: sample time (s, <= 1); default the rig TOML's \\[loop] sample_time_s, else the preset's "
        "0.0365 (as a sweep's sample_time: the twin's RK4 sub-steps per sample are the preset's).",
    ),
    conductance_scale: float | None = typer.Option(
        None,
        "--conductance-scale",
        metavar="X",
        help="The plant: factor on the regulators' sonic conductance C (ISO 6358; the envelope spans 0.5-2).",
    ),
    noise_scale: float | None = typer.Option(
        None,
        "--noise-scale",
        metavar="X",
        help="The plant: factor on every sensor's noise (LVDT, pressures, force; 0 = none, the ADC's "
        "quantization stays).",
    ),
    friction_scale: float | None = typer.Option(
        None,
        "--friction-scale",
        metavar="X",
        help="The plant: factor on the Coulomb and breakaway friction (as a sweep's friction_scale).",
    ),
    delay_samples: int = typer.Option(
        0, "--delay-samples", metavar="N", help="The plant: transport delay of the actuation (whole samples, >= 0)."
    ),
    config: Path | None = typer.Option(
        None,
        "--config",
        metavar="TOML",
        help="A rig TOML (docs/runtime.md): its \\[rig] stroke_mm, supply_kpa, balance_kpa and \\[loop] sample_time_s "
        "set the twin and the valve map; the plant options above override it.",
    ),
) -> None:
    """Simulate one closed-loop run against the physics twin and log it to CSV.

    Pole placement, PID and pole-placement-commissioned use the model identified on the same
    twin under P control (as the paper did); P control is told the plant's static balance (or
    the rig TOML's balance_kpa).  The plant options (--mass-kg, --supply-kpa,
    --sample-time, --conductance-scale, --noise-scale, --friction-scale, --delay-samples) are
    those of a sweep spec's plant table.  When the reference has moves or steps, prints their
    "move complete" figures (`pneutune.metrics.move_metrics`: error during the moves,
    overshoot, settling into --band held for --monitoring).
    """
    from pneutune.experiments.runs import make_controller, simulate_run
    from pneutune.factory import canonical_controller
    from pneutune.reference import check_reference, parse_reference, reference_warnings
    from pneutune.runtime.log import part_path, unique_path
    from pneutune.simulation import TRACE_COLUMNS
    from pneutune.validate import nonempty_path, number, sample_count

    kind = canonical_controller(controller)
    if impl is Impl.c:
        check_impl_c(kind)
    out_path = unique_path("sim") if out is None else Path(nonempty_path("--out", out))
    plot_path = Path(nonempty_path("--plot", plot)) if plot is not None else None
    ref = parse_reference(reference)
    number("--band", band, ge=0.0, unit="mm")
    number("--monitoring", monitoring, ge=0.0, unit="s")
    params, balance_kpa, plant_note = plant_from_options(
        cylinder.value,
        mass_kg=mass_kg,
        supply_kpa=supply_kpa,
        sample_time_s=sample_time,
        conductance_scale=conductance_scale,
        noise_scale=noise_scale,
        friction_scale=friction_scale,
        config=config,
    )
    from pneutune.validate import whole

    whole("--delay-samples", delay_samples, ge=0, le=MAX_DELAY_SAMPLES)
    sample_count("--duration", duration, params.sample_time, columns=len(TRACE_COLUMNS))
    check_reference(ref, stroke_mm=params.stroke_mm, sample_time_s=params.sample_time, start_mm=params.mid_stroke_mm)
    for warning in reference_warnings(
        ref, resolution_mm=params.position_resolution_mm, noise_mm=params.position_noise_mm, stroke_mm=params.stroke_mm
    ):
        typer.echo(f"pneutune: warning: {warning}", err=True)
    for flag, path in (("--out", out_path), ("--plot", plot_path)):
        if path is not None and not path.parent.exists():
            raise OSError(f"cannot write {flag} {path}: directory {path.parent} does not exist")
    changed = plant_note is not None
    if changed:  # a load the supply cannot hold: say which options made the plant
        from pneutune.control import ValveMap

        try:
            ValveMap.for_rig(params, balance_kpa=balance_kpa, choked=False)
        except ValueError as exc:
            raise ValueError(f"the plant ({plant_note}): {exc}") from None
    try:
        ctrl, params, vm = make_controller(
            kind,
            cylinder.value,
            impl=impl.value,
            seed=seed,
            params=params if changed else None,
            balance_kpa=balance_kpa,
        )
    except ValueError as exc:
        if not changed:
            raise
        # a controller that cannot start on this plant (e.g. the self-tuner's defaults at a 0.2 s sample time)
        raise ValueError(f"--controller {kind} on the plant ({plant_note}): {exc}") from None
    if impl is Impl.c:
        from pneutune.simulation import has_c_port

        if not has_c_port(ctrl):  # the table (`ControllerEntry.c_loop`) says otherwise: a bug, not the user's
            raise RuntimeError(f"pneutune.factory.CONTROLLERS[{kind!r}] runs in the C loop, but {ctrl!r} has no C port")
    if noise is Noise.off:
        from pneutune.simulation import without_noise

        params = without_noise(params)  # the run's twin only: a controller's identification keeps its own
    trace = simulate_run(params, ctrl, vm, ref, duration, seed=seed, delay_samples=delay_samples, impl=impl.value)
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
        f"RMS error {np.sqrt(np.mean(e**2)):.3f} mm" + (f" ({plant_note})" if plant_note else "")
    )
    line = move_summary(trace, band_mm=band, monitoring_s=monitoring)
    if line:
        typer.echo(line)
    if plot_path is not None:
        from pneutune.experiments.runs import plot_run

        plot_run(
            trace, plot_path, f"{kind}, {cylinder.value}, {ref.spec()}" + (f"; {plant_note}" if plant_note else "")
        )
        typer.echo(f"wrote {plot_path}")


#: Longest transport delay `simulate --delay-samples` takes (samples): the envelope studies 0-1; 20 samples
#: (0.73 s at 36.5 ms) is far past what any of the controllers holds, and bounds the delay line's memory.
MAX_DELAY_SAMPLES = 20
#: Upper bounds of the plant options (a typo, not a plant): the rig-server's for mass and supply, and a factor
#: of 100 for the scales (the envelope spans 0.5-3).
_PLANT_BOUNDS = {"--mass-kg": 100.0, "--supply-kpa": 1000.0}
_MAX_SCALE = 100.0


def plant_from_options(
    cylinder: str,
    *,
    mass_kg: float | None = None,
    supply_kpa: float | None = None,
    sample_time_s: float | None = None,
    conductance_scale: float | None = None,
    noise_scale: float | None = None,
    friction_scale: float | None = None,
    config: Path | None = None,
) -> tuple[Any, float | None, str | None]:
    """(RigParams, balance_kpa or None, a note of what differs from the preset or None) of `simulate`'s plant
    options over the preset `cylinder` and a rig TOML's [rig] / [loop] values; an error names the option."""
    import dataclasses

    from pneutune.rig import preset
    from pneutune.validate import number, sample_time

    params = preset(cylinder)
    over, balance_kpa = _config_overrides(config)
    if mass_kg is not None:
        v = number("--mass-kg", mass_kg, gt=0.0, le=_PLANT_BOUNDS["--mass-kg"], unit="kg")
        over.append(("--mass-kg", v, {"mass_kg": v}))
    if supply_kpa is not None:
        v = number("--supply-kpa", supply_kpa, gt=0.0, le=_PLANT_BOUNDS["--supply-kpa"], unit="kPa")
        over.append(("--supply-kpa", v, {"supply_kpa": v}))
    if sample_time_s is not None:
        v = sample_time("--sample-time", sample_time_s)
        over.append(("--sample-time", v, {"sample_time": v}))
    over.extend(_scale_overrides(params, conductance_scale, noise_scale, friction_scale))
    notes = []
    for src, v, fields_ in over:
        try:
            params = dataclasses.replace(params, **fields_)
        except ValueError as exc:  # RigParams' own check, blamed on the option (or the TOML key) that set it
            raise ValueError(f"{src} {v:g}: {exc}" if src.startswith("--") else f"{src} = {v:g}: {exc}") from None
        if not src.startswith("--"):
            notes.append(f"{src.rsplit(' ', 1)[-1]} {v:g} from {config}")
        elif not src.endswith("-scale"):
            notes.append(f"{src[2:]} {v:g}")
    if balance_kpa is not None:
        notes.append(f"balance {balance_kpa:g} kPa from {config}")
    factors = (("conductance", conductance_scale), ("noise", noise_scale), ("friction", friction_scale))
    notes.extend(f"{what} x{x:g}" for what, x in factors if x is not None)
    return params, balance_kpa, ", ".join(notes) or None


#: One change of the preset: (where from: an option or a TOML key, its value, the RigParams fields it sets).
_Override = tuple[str, float, dict[str, Any]]


def _config_overrides(config: Path | None) -> tuple[list[_Override], float | None]:
    """(the changes, balance_kpa) of a rig TOML's [rig] and [loop] values."""
    if config is None:
        return [], None
    from pneutune.runtime.config import load_rig_config

    cfg = load_rig_config(config)
    over: list[_Override] = [
        (f"{config}: [rig] {fname}", v, {fname: v})
        for fname, v in (("stroke_mm", cfg.rig.stroke_mm), ("supply_kpa", cfg.rig.supply_kpa))
        if v is not None
    ]
    if cfg.loop.sample_time_s is not None:
        from pneutune.validate import sample_time

        ts = sample_time(f"{config}: [loop] sample_time_s =", cfg.loop.sample_time_s)
        over.append((f"{config}: [loop] sample_time_s", ts, {"sample_time": ts}))
    return over, cfg.rig.balance_kpa


def _scale_overrides(params, conductance: float | None, noise: float | None, friction: float | None) -> list[_Override]:
    """The changes of the factor options, each on the preset's values of its fields (set together: friction's
    breakaway stays >= its Coulomb level)."""
    from pneutune.rig.params import FRICTION_FIELDS
    from pneutune.validate import number

    out: list[_Override] = []
    for flag, v, fields_ in (
        ("--conductance-scale", conductance, ("sonic_conductance_dm3_s_bar",)),
        ("--noise-scale", noise, ("position_noise_mm", "pressure_noise_kpa", "force_noise_n")),
        ("--friction-scale", friction, FRICTION_FIELDS),
    ):
        if v is None:
            continue
        if flag == "--conductance-scale":  # no conductance is no plant; no noise or no friction is one
            x = number(flag, v, gt=0.0, le=_MAX_SCALE)
        else:
            x = number(flag, v, ge=0.0, le=_MAX_SCALE)
        out.append((flag, x, {f: x * getattr(params, f) for f in fields_}))
    return out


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
    holdout: float = typer.Option(
        HOLDOUT_FRACTION,
        "--holdout",
        metavar="FRACTION",
        help="Share of the samples (the last ones) held out to validate on: the fit % is the model fitted to the "
        "rest predicting their velocity (between 0.05 and 0.9).",
    ),
    plot: str | None = typer.Option(
        None,
        "--plot",
        metavar="PNG",
        help="Draw the measured and predicted velocity and the residuals (fitted and held-out samples) into this PNG.",
    ),
    as_json: bool = typer.Option(
        False, "--json", help="Print the model, the fit % and the transfer function as one JSON object on stdout."
    ),
) -> None:
    """Fit the paper's integrating model, eq. (11), to a logged run and print it; warn when the fit is poor.

    Also prints the fit % on held-out data (the model fitted to the first part of the samples
    predicting the velocity of the last --holdout, which it never saw) and, with the `control`
    extra installed, the model as a python-control TransferFunction from u' (kPa) to y (mm).
    """
    from pneutune.ident import fit_integrating_model, holdout_fit
    from pneutune.runtime.log import read_log_lines
    from pneutune.validate import nonempty_path, number

    for flag, v in (("--start", start), ("--end", end)):
        if v is not None:
            number(flag, v, unit="s")
    if start is not None and end is not None and not end > start:
        raise ValueError(f"--end {end:g} s: must be after --start {start:g} s")
    number("--holdout", holdout, ge=0.05, le=0.9)
    plot_path = Path(nonempty_path("--plot", plot)) if plot is not None else None
    if plot_path is not None and not plot_path.parent.exists():
        raise OSError(f"cannot write --plot {plot_path}: directory {plot_path.parent} does not exist")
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
    try:
        held = holdout_fit(y, u, holdout=holdout, sample_time=ts)
        held_note = ""
    except ValueError as exc:  # too short to hold a part out, or its first part does not excite the model
        held, held_note = None, str(exc)
    n_all = int(sel.sum())
    warnings = _fit_warnings(log, m, y, u, ts)
    tf, tf_note = _transfer_function(m)
    stretch = (
        f" (longest unbroken stretch of {n_all}, lines {lines[run.start]}-{lines[run.stop - 1]})"
        if len(y) < n_all
        else ""
    )
    if as_json:
        typer.echo(_identify_json(log, m, y, ts, what, stretch, held, held_note, tf, tf_note, warnings))
    else:
        _identify_text(m, y, ts, what, stretch, held, held_note, tf, tf_note)
    for warning in warnings:
        typer.echo(f"warning: {warning}", err=True)
    if plot_path is not None:
        t_run = t[run] if t is not None else np.arange(len(y)) * (ts or 1.0)
        _plot_residuals(plot_path, log, m, y, u, t_run, held, ts)
        if not as_json:
            typer.echo(f"wrote {plot_path}")


def _transfer_function(m) -> tuple[Any, str]:
    """(the python-control TransferFunction of `m`, "") or (None, why not: the extra is not installed)."""
    try:
        return m.to_control(), ""
    except ImportError:
        return None, "install the control extra (pip install 'pneutune[control]') for a python-control TransferFunction"


def _identify_text(m, y, ts, what, stretch, held, held_note, tf, tf_note) -> None:
    """`identify`'s printout: the selection, the parameters, the polynomials, the fit % and the transfer function."""
    if what:
        typer.echo(f"selection    {what}")
    typer.echo(f"samples      {len(y)}" + (f" at {ts * 1e3:.2f} ms" if ts else "") + stretch)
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
    if held is not None:
        typer.echo(
            f"fit          {held.fit_pct:.1f} % on held-out data: the model fitted to the first {held.n_fit} samples "
            f"predicts the velocity of the last {held.n_holdout} one step ahead ({held.fit_pct_train:.1f} % on "
            "those it was fitted on; 100 % = exact, 0 % = no better than their mean)"
        )
    else:
        typer.echo(f"fit          no held-out fit: {held_note}")
    if tf is not None:
        body = str(tf).split("\n\n", 1)[-1]  # the fraction, without python-control's header of signal names
        where = f", Ts {ts * 1e3:.2f} ms" if ts else ""
        typer.echo(f"transfer fn  python-control TransferFunction from u' (kPa) to y (mm), balance removed{where}:")
        typer.echo(body.rstrip("\n"))
    else:
        typer.echo(f"transfer fn  {tf_note}")


def _identify_json(log, m, y, ts, what, stretch, held, held_note, tf, tf_note, warnings) -> str:
    """`identify --json`: one object (strict JSON: NaN as null) with the model, the fit and the transfer function."""
    import json

    from pneutune._json import json_safe

    out: dict[str, Any] = {
        "log": str(log),
        "selection": what or None,
        "samples": len(y),
        "stretch": stretch.strip(" ()") or None,
        "sample_time_s": ts,
        "model": {
            "a1": m.a1,
            "b2": m.b2,
            "d": m.d,
            "balance_kpa": m.balance_kpa,
            "residual_std": m.residual_std,
            "A": [float(c) for c in m.A],
            "B": [float(c) for c in m.B],
        },
        "fit_pct_holdout": None if held is None else held.fit_pct,
        "fit_pct_train": None if held is None else held.fit_pct_train,
        "holdout_samples": None if held is None else held.n_holdout,
        "holdout_note": held_note or None,
        "transfer_function": None
        if tf is None
        else {
            "num": [float(c) for c in np.ravel(tf.num[0][0])],
            "den": [float(c) for c in np.ravel(tf.den[0][0])],
            "dt": ts,
            "input": "u_prime_kpa",
            "output": "position_mm",
        },
        "transfer_function_note": tf_note or None,
        "warnings": list(warnings),
    }
    return json.dumps(json_safe(out), indent=2, allow_nan=False)


def _plot_residuals(path: Path, log: Path, m, y, u, t, held, ts) -> None:
    """The measured and predicted velocity (one step ahead, eq. 11) and the residuals, fitted and held-out apart."""
    from pneutune.ident import predict_velocity
    from pneutune.report.plots import Panel, Series, save_figure

    dy = np.diff(y)[1:]
    pred = predict_velocity(m, y, u)
    tt = np.asarray(t, dtype=float)[2:]
    per = " / sample"
    split = None if held is None else held.n_fit - 2  # index of the first held-out prediction
    resid = dy - pred
    panels = [
        Panel(
            [Series(tt, dy, "measured y(k) - y(k-1)"), Series(tt, pred, "predicted (eq. 11, one step)", "--")],
            f"velocity (mm{per})",
        )
    ]
    dots = {"ms": 3}
    if held is not None and split is not None:
        r_held = dy - predict_velocity(held.model, y, u)  # the model that never saw the held-out part
        panels.append(
            Panel(
                [
                    Series(tt[:split], r_held[:split], f"fitted samples ({held.fit_pct_train:.1f} % fit)", ".", dots),
                    Series(tt[split:], r_held[split:], f"held-out samples ({held.fit_pct:.1f} % fit)", ".", dots),
                ],
                f"residual, held-out fit (mm{per})",
                hlines=[(0.0, "zero", ":")],
            )
        )
    panels.append(Panel([Series(tt, resid, "residual of the printed model", ".", dots)], f"residual (mm{per})"))
    title = f"identify {Path(log).name}: a1 {m.a1:.3f}, b2 {m.b2:.4f}, balance {m.balance_kpa:.1f} kPa"
    save_figure(path, title, panels)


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


def report(
    log: Path = typer.Argument(
        ...,
        metavar="LOG.csv",
        help="A run log: `simulate --out`, `run --log` or `commission --log` (any CSV with "
        "time_s, reference_mm, position_mm; its .json sidecar, when there is one, says the plant and the run).",
    ),
    out: str = typer.Option(..., "--out", metavar="DIR", help="Directory for index.html, the PNGs and metrics.json."),
    cylinder: Cylinder | None = typer.Option(
        None,
        "--cylinder",
        help="The plant's preset (stroke, spec thresholds) when the log has no sidecar; default the sidecar's, "
        "else airpel.",
    ),
    settle: float = typer.Option(
        0.0, "--settle", metavar="S", help="Judge tracking and steps after this time (s, >= 0), as a sweep's settle_s."
    ),
    band: float = typer.Option(
        MOVE_BAND_MM, "--band", metavar="MM", help="Move complete: tolerance band about each target (mm, >= 0)."
    ),
    monitoring: float = typer.Option(
        MOVE_MONITORING_S, "--monitoring", metavar="S", help="Move complete: time the load stays in the band (s)."
    ),
) -> None:
    """Draw and score one run log (simulated or from a rig) into OUT: the report's figures and metrics as an HTML
    page with PNGs, and metrics.json.

    The metrics are `pneutune.metrics`' (docs/sweeps.md): tracking, steps, "move complete", the start,
    end-stop contacts, the estimator, and the hard / spec failure classes of the cylinder's spec.
    """
    from pneutune.metrics import SPECS, Spec
    from pneutune.report.log_report import write_log_report
    from pneutune.rig import RigParams, preset
    from pneutune.runtime.log import read_log, read_sidecar, sidecar_path
    from pneutune.validate import nonempty_path, number

    number("--settle", settle, ge=0.0, unit="s")
    number("--band", band, ge=0.0, unit="mm")
    number("--monitoring", monitoring, ge=0.0, unit="s")
    path = Path(nonempty_path("LOG", str(log)))
    if not path.is_file():
        raise ValueError(f"LOG {str(path)!r}: no such file")
    cols = read_log(path, numeric=("time_s", "reference_mm", "position_mm"))
    meta: dict[str, Any] = {}
    if sidecar_path(path).exists():
        try:
            meta = read_sidecar(path)
        except (OSError, ValueError) as exc:
            typer.echo(f"pneutune: warning: {sidecar_path(path)} not read ({exc}); the log alone is scored", err=True)
    name = cylinder.value if cylinder is not None else str(meta.get("cylinder") or "airpel")
    params = preset(name if name in ("airpel", "lip-seal") else "airpel")
    true_balance = None
    recorded = False
    if isinstance(meta.get("params"), dict):
        try:
            params = RigParams(**meta["params"])
            recorded = True
            if meta.get("backend") == "sim":  # the twin's own balance: known only where the plant is the twin
                true_balance = params.nominal_balance_kpa
        except (TypeError, ValueError):
            pass
    out_dir = _writable_dir(Path(nonempty_path("--out", out)))
    about = [("log", str(path))]
    for key, label in (
        ("command", "made by"),
        ("controller_description", "controller"),
        ("backend", "backend"),
        ("reference", "reference"),
        ("start_time_iso", "started"),
    ):
        if meta.get(key) not in (None, ""):
            about.append((label, str(meta[key])))
    if recorded:
        about.append(("plant", f"{params.name}, {params.mass_kg:g} kg, {params.supply_kpa:g} kPa supply"))
    else:  # a trace of `simulate` has no sidecar: say what is assumed, not a load it may not have had
        assumed = f"not recorded with the log; the stroke and spec of the {params.name} preset (--cylinder)"
        about.append(("plant", assumed))
    res = write_log_report(
        cols,
        out_dir,
        title=f"pneutune report: {path.name}",
        figure_title=path.name,
        stroke_mm=params.stroke_mm,
        settle_s=settle,
        true_balance_kpa=true_balance,
        spec=SPECS.get(name, Spec()),
        band_mm=band,
        monitoring_s=monitoring,
        about=about,
    )
    m = res.metrics
    verdict = "hard failure" if m["hard_failure"] else "outside the spec" if m["spec_failure"] else "within the spec"
    why = f" ({'; '.join(m['reasons'])})" if m["reasons"] else ""
    typer.echo(
        f"wrote {res.index} ({len(res.figures)} figures, metrics.json): {m['samples_scored']} samples, RMS error "
        f"{m['rms_error_mm']:.3g} mm after {settle:g} s; {verdict}{why}"
    )


def register(app: typer.Typer) -> None:
    """Attach this room's commands to the `pneutune` app."""
    app.command("reproduce")(reproduce)
    app.command("simulate")(simulate)
    app.command("identify")(identify)
    app.command("report")(report)
