"""`pneutune commission`: the session start on a rig or the twin (docs/commissioning.md).

Exit codes: 0 commissioned (session file written); 2 bad input / configuration / cannot
connect; 3 a check failed, the supervisor tripped or the rig failed an exchange beyond the
loop's tolerance (one line naming the fault; the outputs at the safe state; the log
intact); 130 interrupted; 4 an internal error.
"""

from __future__ import annotations

import math
import os
import signal
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import typer

from pneutune.loop.protocols import Trip, Unsupervised
from pneutune.names import Cylinder
from pneutune.runtime.cli_options import (
    BACKEND_OPTION,
    CONFIG_OPTION,
    EXIT_RIG_FAULT,
    REALTIME_OPTION,
    SEED_OPTION,
    is_rig_fault,
)
from pneutune.runtime.live import LiveLine, field

if TYPE_CHECKING:
    from pneutune.rig import RigParams
    from pneutune.runtime.commission import CommissionResult, CommissionSetup
    from pneutune.runtime.config import RigConfig

#: Exit code of a commissioning stopped by a failed check, a supervisor trip or a rig fault.
EXIT_FAULT = EXIT_RIG_FAULT
EXIT_INTERNAL = 4
EXIT_INTERRUPTED = 130


class _Progress(LiveLine):
    """The phases as they start (rich, on a terminal), and a live line of the rig at most ~8 times a second."""

    def __init__(self, enabled: bool) -> None:
        super().__init__(enabled, min_interval_s=0.12)
        self._phase = ""

    def phase(self, name: str, what: str) -> None:
        self._phase = name
        if self.console is not None:
            self.console.print(f"[bold cyan]{name}[/]: {what}")

    def sample(self, row: dict) -> None:
        if self.live is None:
            return
        self.show(
            f"[{self._phase}] t {field(row, 'time_s', '6.2f')} s  y {field(row, 'position_mm', '6.2f')} mm  "
            f"p1 {field(row, 'p1_kpa', '6.1f')}  p2 {field(row, 'p2_kpa', '6.1f')} kPa  "
            f"u' {field(row, 'u_prime_kpa', '7.1f')} kPa"
        )


def commission_cmd(
    backend: str = BACKEND_OPTION,
    out: str = typer.Option(
        "session.json", "--out", metavar="JSON", help="The session file written when commissioning finishes."
    ),
    arm: bool = typer.Option(
        False,
        "--arm",
        help="Hardware backends: move the rig. "
        "Without it nothing is written to the outputs: the sensors are read for 1 s and shown.",
    ),
    cylinder: Cylinder = typer.Option(
        Cylinder.airpel,
        "--cylinder",
        help="Cylinder preset: sample time, stroke, supply (the rig table of --config overrides them). "
        "Its load and balance are not used.",
    ),
    config: Path | None = CONFIG_OPTION,
    log: str | None = typer.Option(
        None,
        "--log",
        metavar="CSV",
        help="Every sample of the commissioning (CSV + .json sidecar); "
        "default: the --out name with .log.csv (session.log.csv).",
    ),
    realtime: bool = REALTIME_OPTION,
    fault: list[str] = typer.Option(
        [],
        "--fault",
        metavar="KIND",
        help="sim: inject a fault (swap-cylinder-lines, swap-pressure-sensors, unplugged-regulator:1|2, blocked, "
        "lvdt-reversed, or a sensor fault as for run). Repeatable.",
    ),
    mass_kg: float | None = typer.Option(
        None, "--mass-kg", help="sim: the twin's true load (kg), unknown to the commissioning; default the preset's."
    ),
    supply_kpa: float | None = typer.Option(
        None, "--supply-kpa", help="sim: the twin's true supply (kPa gauge); default the preset's (or the TOML's)."
    ),
    seed: int = SEED_OPTION,
    quiet: bool = typer.Option(False, "--quiet", help="No progress display."),
) -> None:
    """Commission a rig: movement test, balance search, identification travel, friction, session file.

    Starts with the load at rest on its bottom stop.  Each regulator alone (its own
    transducer must follow), the lift-off (raising P1 must lift the load and the LVDT read
    up), the balance that holds the load still mid-stroke (searched, not told), then the
    paper's P-control square wave about mid-stroke and a fit of eq. (11), then slow
    constant-speed passes (5, 10, 20 mm/s) and a fit of the seal's friction (a fit the
    checks refuse is reported, not a fault).  A failed check
    stops at the safe state with one line naming the fault (exit 3).  Then:
    pneutune run --session session.json --controller pole-placement|self-tuning.
    """
    from pneutune.runtime.bringup import backend_class, rig_config
    from pneutune.runtime.commission import prepare_commission

    out_path, log_path = _output_paths(out, log)
    cfg = rig_config(config)
    hardware = backend_class(backend, cfg).hardware
    twin = _twin_params(hardware, cylinder.value, cfg, mass_kg, supply_kpa)
    if hardware and not arm:
        _dry_look(backend, cfg, cylinder.value)
        return
    setup = prepare_commission(
        backend=backend,
        cylinder=cylinder.value,
        config=cfg,
        log_path=log_path,
        realtime=realtime,
        seed=seed,
        faults=fault,
        twin_params=twin,
        argv=sys.argv[1:],
    )
    result = _run(setup, quiet, log_path)
    _exit_unless_finished(result, log_path)
    _write_and_report(result, setup, out_path, log_path)


def _output_paths(out: str, log: str | None) -> tuple[Path, Path]:
    """Step 1 of `commission_cmd`: the session file and the log, checked before anything moves.

    The session file must be a JSON name in an existing directory; the log (default: the --out name with
    .log.csv) must be neither it nor have it as its .json sidecar.
    """
    from pneutune.validate import nonempty_path

    out_path = Path(nonempty_path("--out", out))
    if out_path.suffix.lower() == ".csv":
        raise ValueError(f"--out {out_path}: the session file is JSON (use a .json name; the log takes --log)")
    if out_path.parent and not out_path.parent.exists():
        raise OSError(f"cannot write --out {out_path}: directory {out_path.parent} does not exist")
    log_path = Path(nonempty_path("--log", log)) if log is not None else out_path.with_name(out_path.stem + ".log.csv")
    if out_path.resolve() in (log_path.resolve(), log_path.with_suffix(".json").resolve()):
        raise ValueError(f"--log {log_path}: it (or its .json sidecar) is the --out file {out_path}")
    return out_path, log_path


def _twin_params(
    hardware: bool, cylinder: str, cfg: RigConfig, mass_kg: float | None, supply_kpa: float | None
) -> RigParams | None:
    """Step 2 of `commission_cmd`: the twin's true plant when --mass-kg / --supply-kpa make it differ from what
    the commissioning is told (the preset with the TOML's supply), else None; sim only."""
    import dataclasses

    from pneutune.rig import preset
    from pneutune.runtime.bringup import twin_params

    if mass_kg is None and supply_kpa is None:
        return None
    if hardware:
        raise ValueError("--mass-kg / --supply-kpa set the twin of --backend sim; a rig-server takes them itself")
    base = preset(cylinder)
    if cfg.rig.supply_kpa is not None:
        base = dataclasses.replace(base, supply_kpa=cfg.rig.supply_kpa)
    return twin_params(base, mass_kg, supply_kpa)


def _run(setup: CommissionSetup, quiet: bool, log_path: Path) -> CommissionResult:
    """Step 3 of `commission_cmd`: run the commissioning with the progress display, SIGTERM taken as Ctrl-C.

    The log is closed with the result's summary. ValueError and OSError pass (exit 2); any other error is one
    line on stderr and exit 4 (PNEUTUNE_DEBUG set: the traceback).
    """
    com = setup.commissioner

    def _term(signum, frame):
        raise KeyboardInterrupt()

    old_term = signal.signal(signal.SIGTERM, _term)
    progress = _Progress(enabled=not quiet and sys.stderr.isatty())
    com.on_phase, com.on_sample = progress.phase, progress.sample
    result: CommissionResult | None = None
    error = "internal"
    try:
        with progress:
            result = com.run()
    except OSError as exc:
        error = f"{type(exc).__name__}: {' '.join(str(exc).split())}"
        if not is_rig_fault(exc):
            raise
        safe = (
            "safe state NOT written" if setup.backend.safe_state_error else "outputs at the safe state, or never armed"
        )
        typer.echo(f"pneutune: commissioning stopped by a rig fault: {error} ({safe}; log: {log_path})", err=True)
        raise SystemExit(EXIT_FAULT) from None
    except ValueError:
        raise
    except Exception as exc:  # one line, the log keeps the samples
        error = f"{type(exc).__name__}: {' '.join(str(exc).split())}"
        if os.environ.get("PNEUTUNE_DEBUG"):
            raise
        typer.echo(f"pneutune: commissioning failed: {error} (log: {log_path})", err=True)
        raise SystemExit(EXIT_INTERNAL) from None
    finally:
        signal.signal(signal.SIGTERM, old_term)
        if setup.logger is not None:
            setup.logger.close(result.summary() if result is not None else dict(com.result.summary(), error=error))
    return result


def _exit_unless_finished(result: CommissionResult, log_path: Path) -> None:
    """Step 4 of `commission_cmd`: a failed check or a trip exits 3, an interrupt 130, each with one line."""
    safe = "safe state held" if result.safe_state_written else "safe state NOT written"
    if result.fault is not None:
        typer.echo(
            f"pneutune: commissioning stopped ({result.fault.check}): {result.fault.message} ({safe}; log: {log_path})",
            err=True,
        )
        raise SystemExit(EXIT_FAULT)
    if result.trip is not None:
        typer.echo(
            f"pneutune: commissioning tripped at t = {result.trip.time_s:.3f} s: {result.trip.reason} "
            f"({safe}; log: {log_path})",
            err=True,
        )
        raise SystemExit(EXIT_FAULT)
    if result.interrupted:
        typer.echo(
            f"pneutune: commissioning interrupted after {result.samples} samples; "
            f"outputs left in the safe state (log: {log_path})",
            err=True,
        )
        raise SystemExit(EXIT_INTERRUPTED)


def _write_and_report(result: CommissionResult, setup: CommissionSetup, out_path: Path, log_path: Path) -> None:
    """Step 5 of `commission_cmd`: write the session file; warn of overruns in the identification travel (a
    fit on a non-uniform grid); one line with what was found."""
    from pneutune.runtime.session_file import write_session

    s = result.session
    assert s is not None  # no fault, trip or interrupt: Commissioner.run built the session
    write_session(out_path, s)
    travel = s["identification"]["travels"][-1]
    if travel.get("overruns"):
        typer.echo(
            f"pneutune: warning: {travel['overruns']} samples of the identification travel overran their deadline "
            f"(period error up to {1e3 * travel['max_period_error_s']:.0f} ms): the fit saw a non-uniform grid; "
            "commission again on a quieter machine if the model looks off",
            err=True,
        )
    m = s["model"]
    travel = s["identification"]["travels"][-1]
    # a seal that held the load: the fit is the sliding rows' (docs/commissioning.md, "A seal in stick-slip")
    sliding = (
        f" (on the {travel['sliding_rows']} rows where the load slid: the seal held it in "
        f"{100 * travel['held_share']:.0f} % of the travel)"
        if "sliding_rows" in travel
        else ""
    )
    typer.echo(
        f"commission: {len(result.checks)} checks passed on {setup.backend.describe()}; "
        f"balance {m['balance_kpa']:.1f} kPa (hold {s['balance']['hold_kpa']:.1f}), "
        f"a1 {m['a1']:.3f}, b2 {m['b2']:.4f}{sliding}, residual {m['residual_std_mm']:.3f} mm, "
        f"{s['duration_s']:.1f} s of rig time; load left at {s['end']['position_mm']:.1f} mm (mid-stroke "
        f"{s['end']['mid_mm']:.1f} mm), the outputs holding the balance; session {out_path}, log {log_path}"
    )
    line, warning = friction_summary(s.get("friction"))
    typer.echo(line)
    if warning is not None:
        typer.echo(warning, err=True)


def friction_summary(table: dict | None) -> tuple[str, str | None]:
    """(the summary's friction line, a warning for stderr or None) from the session's ``friction`` table."""
    if not isinstance(table, dict):
        return "commission: friction not identified (no friction phase)", None
    fit = table.get("fit") or {}
    src = "pressures + force channel" if table.get("force_channel") else "pressures and the moving mass"
    passes = table.get("passes") or {}
    how = (
        f"{passes.get('duration_s', 0.0):.1f} s of passes +-{passes.get('span_mm', 0.0):.1f} mm at "
        f"{'/'.join(f'{v:g}' for v in passes.get('speeds_mm_s', []))} mm/s"
        if passes.get("span_mm")
        else "no room for passes"
    )
    if not table.get("usable"):
        why = table.get("problem") or "no fit"
        return (
            f"commission: friction not identified ({how}, {src}): {why}",
            f"pneutune: warning: friction not identified: {why}; run --session starts without a friction prior",
        )

    def num(key: str, fmt: str) -> str:
        v = fit.get(key)
        return "n/a" if not isinstance(v, (int, float)) or not math.isfinite(v) else format(v, fmt)

    slope = f" {fit['coulomb_n_per_kpa']:+.4f} N/kPa," if fit.get("pressure_dependent") else " no pressure slope,"
    vs = num("stribeck_velocity_mm_s", ".2g")
    return (
        f"commission: friction ({src}; {how} and the last travel): Coulomb {num('coulomb_up_n', '.2f')} N up / "
        f"{num('coulomb_down_n', '.2f')} N down at p1 + p2 = {num('pressure_sum_kpa', '.0f')} kPa,{slope} "
        f"breakaway {num('breakaway_n', '.2f')} N, viscous {num('viscous_n_s_m', '.3g')} N s/m, Stribeck "
        + ("not seen" if vs == "n/a" else f"{vs} mm/s")
        + f"; {fit.get('samples_up', 0)} / {fit.get('samples_down', 0)} samples sliding up / down, residual "
        f"{num('residual_std_n', '.2f')} N",
        None,
    )


def _dry_look(backend: str, cfg: RigConfig, cylinder: str) -> None:
    """Unarmed on hardware: configure (device check), read 1 s, show the rest position and pressures; outputs
    untouched.

    The samples are the loop's own (`pneutune.loop.phases.PhaseRunner`, unarmed: the backend configured, never
    activated, so nothing is written; the vent's voltages are only what a row logs), not a second sample loop; a
    failed read ends it with its error, as an exchange outside the loop's tolerance does."""
    import numpy as np

    from pneutune.control import ValveMap
    from pneutune.loop.phases import PhaseRunner, hold
    from pneutune.runtime.bringup import bring_up, vent_volts

    up = bring_up(backend, cylinder, cfg)
    period = up.period_s
    vent = vent_volts(cfg)
    regulator, rod_gain = cfg.regulators.regulator(), cfg.regulators.rod_gain
    be = up.backend(vent)
    rows: list[dict] = []
    runner = PhaseRunner(
        be,
        ValveMap.for_rig(up.params, rod_gain=rod_gain, choked=False),  # unused: unarmed, the safe state is the vent
        _DryLookSupervisor(),
        lambda r: rows.extend(r.drive(hold(*vent), max(1, int(round(1.0 / period))))),
        period_s=period,
        u_prime_of=lambda v1, v2: regulator.setpoint_kpa(v1) - regulator.setpoint_kpa(v2) / rod_gain,
        clock=up.clock(),  # hardware: real time
        freeze_gc=False,  # one second of reads: no deadline worth a frozen collector
    )
    runner.arm = False  # configure only: the outputs are never activated, nothing is written
    runner.vent(*vent)
    if runner.run().interrupted:
        raise KeyboardInterrupt  # Ctrl-C during the look: as before, no line
    y = np.mean([r["position_mm"] for r in rows])
    p1 = np.mean([r["p1_kpa"] for r in rows])
    p2 = np.mean([r["p2_kpa"] for r in rows])
    typer.echo(
        f"commission: dry run on {be.describe()} (nothing written): position {y:.2f} mm, p1 {p1:.1f} kPa, "
        f"p2 {p2:.1f} kPa over {len(rows)} samples; pass --arm to commission (the rig will move)"
    )


class _DryLookSupervisor(Unsupervised):
    """The dry look's supervisor: no check (nothing moves), and a failed read raises its own error (no tolerance
    for a missed sample in a 1 s look; the CLI reports it as for any exchange)."""

    def io_failed(self, error: BaseException, now_s: float, time_s: float, kind: str = "read") -> Trip | None:
        raise error
