"""`pneutune simulate`: one closed-loop run against the physics twin, its plant from the preset and options."""

from __future__ import annotations

import enum
import math
import os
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


class Noise(str, enum.Enum):
    """The twin's sensor noise in `pneutune simulate`: the preset's, or none (issue 25)."""

    on = "on"
    off = "off"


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


# The plant options of `simulate` (those of a sweep spec's plant table), apart so the command reads in one screen.
_MASS_KG = typer.Option(
    None, "--mass-kg", metavar="KG", help="The plant: load mass M (kg); default the preset's 4.5 kg (Table I)."
)
_SUPPLY_KPA = typer.Option(
    None,
    "--supply-kpa",
    metavar="KPA",
    help="The plant: supply pressure (kPa gauge); default the rig TOML's \\[rig] supply_kpa, else the preset's 700.",
)
_SAMPLE_TIME = typer.Option(
    None,
    "--sample-time",
    metavar="S",
    help="The plant: sample time (s, <= 1); default the rig TOML's \\[loop] sample_time_s, else the preset's "
    "0.0365 (as a sweep's sample_time: the twin's RK4 sub-steps per sample are the preset's).",
)
_CONDUCTANCE_SCALE = typer.Option(
    None,
    "--conductance-scale",
    metavar="X",
    help="The plant: factor on the regulators' sonic conductance C (ISO 6358; the envelope spans 0.5-2).",
)
_NOISE_SCALE = typer.Option(
    None,
    "--noise-scale",
    metavar="X",
    help="The plant: factor on every sensor's noise (LVDT, pressures, force; 0 = none, the ADC's quantization stays).",
)
_FRICTION_SCALE = typer.Option(
    None,
    "--friction-scale",
    metavar="X",
    help="The plant: factor on the Coulomb and breakaway friction (as a sweep's friction_scale).",
)
_DELAY_SAMPLES = typer.Option(
    0, "--delay-samples", metavar="N", help="The plant: transport delay of the actuation (whole samples, >= 0)."
)
_CONFIG = typer.Option(
    None,
    "--config",
    metavar="TOML",
    help="A rig TOML (docs/runtime.md): its \\[rig] stroke_mm, supply_kpa, balance_kpa and \\[loop] sample_time_s "
    "set the twin and the valve map; the plant options above override it.",
)
# The run's options.
_CONTROLLER = typer.Option(
    ControllerKind.self_tuning.value,
    "--controller",
    metavar="NAME",
    help=CONTROLLER_HELP,
    autocompletion=complete_controller,
)
#: --controller-args of `simulate` and `run` (the same option on both: `pneutune.controller_args`).
CONTROLLER_ARGS_OPTION = typer.Option(
    None,
    "--controller-args",
    metavar="JSON|@FILE",
    help="Keyword arguments of the controller (its settings, docs/control.md): inline JSON such as "
    '\'{"fine_positioning": false, "fine_settings": {"pulse_samples": 3}}\', or @FILE, a .json or .toml file '
    "whose top level is that table (as a sweep spec's \\[[controllers]] args).",
)
_OUT = typer.Option(
    None,
    "--out",
    metavar="CSV",
    help="CSV of every sample (default sim-YYYYmmdd-HHMMSS.csv); an older file of that name is replaced "
    "only by the complete new one.",
)
_IMPL = typer.Option(
    Impl.python,
    "--impl",
    help="python: the Python loop (numba twin, Python controllers); c: the whole loop in C (the C twin and the "
    "controller's C port; the same run as the Python loop on the C twin, bit for bit).",
)
_NOISE = typer.Option(
    Noise.on,
    "--noise",
    help="on: the preset's sensor noise; off: none, so another tool reproduces the run bit for bit "
    "(the FMUs with noise = false, docs/fmu.md).",
)
_BAND = typer.Option(
    MOVE_BAND_MM, "--band", metavar="MM", help="Move complete: tolerance band about each target (mm, >= 0)."
)
_MONITORING = typer.Option(
    MOVE_MONITORING_S, "--monitoring", metavar="S", help="Move complete: time the load stays in the band (s)."
)


def simulate(
    controller: str = _CONTROLLER,
    cylinder: Cylinder = typer.Option(Cylinder.airpel, "--cylinder", help="Which cylinder preset."),
    reference: str = typer.Option("step:10", "--reference", metavar="SPEC", help=REFERENCE_HELP),
    duration: float = typer.Option(20.0, "--duration", help="Simulated time (s): at least one sample."),
    out: str | None = _OUT,
    plot: str | None = typer.Option(None, "--plot", metavar="PNG", help="Also draw the run into this PNG."),
    impl: Impl = _IMPL,
    seed: int = typer.Option(0, "--seed", min=0, help="Seed of the rig's sensor noise (>= 0)."),
    noise: Noise = _NOISE,
    band: float = _BAND,
    monitoring: float = _MONITORING,
    mass_kg: float | None = _MASS_KG,
    supply_kpa: float | None = _SUPPLY_KPA,
    sample_time: float | None = _SAMPLE_TIME,
    conductance_scale: float | None = _CONDUCTANCE_SCALE,
    noise_scale: float | None = _NOISE_SCALE,
    friction_scale: float | None = _FRICTION_SCALE,
    delay_samples: int = _DELAY_SAMPLES,
    config: Path | None = _CONFIG,
    controller_args: str | None = CONTROLLER_ARGS_OPTION,
) -> None:
    """Simulate one closed-loop run against the physics twin and log it to CSV.

    Pole placement, PID and pole-placement-commissioned use the model identified on the same
    twin under P control (as the paper did); P control is told the plant's static balance (or
    the rig TOML's balance_kpa).  The plant options (--mass-kg, --supply-kpa,
    --sample-time, --conductance-scale, --noise-scale, --friction-scale, --delay-samples) are
    those of a sweep spec's plant table.  When the reference has moves or steps, prints their
    "move complete" figures (`pneutune.metrics.move_metrics`: error during the moves,
    overshoot, settling into --band held for --monitoring).  --controller-args: the controller's keyword
    arguments, as `make_controller(kind, cylinder, **args)` takes them.
    """
    from pneutune.controller_args import parse_controller_args
    from pneutune.experiments.runs import simulate_run
    from pneutune.factory import canonical_controller
    from pneutune.reference import parse_reference
    from pneutune.runtime.log import unique_path
    from pneutune.simulation import TRACE_COLUMNS
    from pneutune.validate import nonempty_path, number, sample_count, whole

    kind = canonical_controller(controller)
    args = parse_controller_args(controller_args)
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
    whole("--delay-samples", delay_samples, ge=0, le=MAX_DELAY_SAMPLES)
    sample_count("--duration", duration, params.sample_time, columns=len(TRACE_COLUMNS))
    _check_reference(ref, params)
    for flag, path in (("--out", out_path), ("--plot", plot_path)):
        if path is not None and not path.parent.exists():
            raise OSError(f"cannot write {flag} {path}: directory {path.parent} does not exist")
    ctrl, params, vm = _controller(kind, cylinder.value, impl, seed, params, balance_kpa, plant_note, args)
    if noise is Noise.off:
        from pneutune.simulation import without_noise

        params = without_noise(params)  # the run's twin only: a controller's identification keeps its own
    trace = simulate_run(params, ctrl, vm, ref, duration, seed=seed, delay_samples=delay_samples, impl=impl.value)
    _write_csv(trace, out_path)
    what = f"{kind}, {cylinder.value}, {ref.spec()}"
    _tell(trace, params.sample_time, out_path, plot_path, what, plant_note, band, monitoring)


def _tell(trace, ts: float, out_path: Path, plot_path: Path | None, what: str, plant_note, band, monitoring) -> None:
    """`simulate`'s printout: the file, the RMS error, the "move complete" figures; the plot when asked for."""
    e = trace["reference_mm"] - trace["position_mm"]
    typer.echo(
        f"wrote {out_path}: {len(trace)} samples at {ts * 1e3:.1f} ms, "
        f"RMS error {np.sqrt(np.mean(e**2)):.3f} mm" + (f" ({plant_note})" if plant_note else "")
    )
    line = move_summary(trace, band_mm=band, monitoring_s=monitoring)
    if line:
        typer.echo(line)
    if plot_path is not None:
        from pneutune.experiments.runs import plot_run

        plot_run(trace, plot_path, what + (f"; {plant_note}" if plant_note else ""))
        typer.echo(f"wrote {plot_path}")


def _check_reference(ref, params) -> None:
    """The reference inside the stroke and below Nyquist (an error), and what the sensor cannot resolve (a
    warning on stderr)."""
    from pneutune.reference import check_reference, reference_warnings

    check_reference(ref, stroke_mm=params.stroke_mm, sample_time_s=params.sample_time, start_mm=params.mid_stroke_mm)
    for warning in reference_warnings(
        ref, resolution_mm=params.position_resolution_mm, noise_mm=params.position_noise_mm, stroke_mm=params.stroke_mm
    ):
        typer.echo(f"pneutune: warning: {warning}", err=True)


def _controller(
    kind: str,
    cylinder: str,
    impl: Impl,
    seed: int,
    params,
    balance_kpa: float | None,
    plant_note: str | None,
    args: dict[str, Any] | None = None,
) -> tuple[Any, Any, Any]:
    """(controller, params, valve map) of `simulate`: the factory's controller on the preset, or on the plant the
    options made (`plant_note` says which; an error names them), given `args` (--controller-args; an argument it
    refuses is one line naming it); with --impl c, refused without a C port."""
    from pneutune.controller_args import blamed_on_args
    from pneutune.experiments.runs import make_controller

    changed = plant_note is not None
    if changed:  # a load the supply cannot hold: say which options made the plant
        from pneutune.control import ValveMap

        try:
            ValveMap.for_rig(params, balance_kpa=balance_kpa, choked=False)
        except ValueError as exc:
            raise ValueError(f"the plant ({plant_note}): {exc}") from None
    args = args or {}
    try:
        with blamed_on_args(kind, args):
            ctrl, params, vm = make_controller(
                kind,
                cylinder,
                impl=impl.value,
                seed=seed,
                params=params if changed else None,
                balance_kpa=balance_kpa,
                **args,
            )
    except ValueError as exc:
        if not changed or str(exc).startswith("--controller-args"):
            raise
        # a controller that cannot start on this plant (e.g. the self-tuner's defaults at a 0.2 s sample time)
        raise ValueError(f"--controller {kind} on the plant ({plant_note}): {exc}") from None
    if impl is Impl.c:
        from pneutune.simulation import has_c_port

        if not has_c_port(ctrl):  # the table (`ControllerEntry.c_loop`) says otherwise: a bug, not the user's
            raise RuntimeError(f"pneutune.factory.CONTROLLERS[{kind!r}] runs in the C loop, but {ctrl!r} has no C port")
    return ctrl, params, vm


def _write_csv(trace, out_path: Path) -> None:
    """The whole trace into a part file, then renamed: an older file of that name is never left truncated."""
    from pneutune.runtime.log import part_path

    part = part_path(out_path)
    try:
        trace.to_csv(part)
        os.replace(part, out_path)
    except OSError as exc:
        raise OSError(f"cannot write --out {out_path}: {exc.strerror or exc}") from None
    finally:
        part.unlink(missing_ok=True)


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
