"""Commands of the runtime room: `pneutune run` and `pneutune rig-server`.

Exit codes of `run`: 0 completed; 2 bad input / configuration / cannot connect (the
main wrapper's one line); 3 the supervisor tripped or the rig failed an exchange beyond the
loop's tolerance (one line with the reason, `cli_options.is_rig_fault`); 130
interrupted (SIGINT/SIGTERM; the outputs were left in the safe state); 4 an internal
error (one line; set PNEUTUNE_DEBUG=1 for the traceback).

The codes are raised as SystemExit, not typer.Exit: `pneutune.cli.main` runs the app with
standalone_mode=False, where click returns a typer.Exit's code instead of exiting, and
main does not pass that return value on.
"""

from __future__ import annotations

import enum
import math
import os
import signal
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import typer

from pneutune.control import PAPER_KP
from pneutune.names import ControllerKind, Cylinder
from pneutune.reference import REFERENCE_HELP
from pneutune.runtime.cli_options import (
    BACKEND_OPTION,
    CONFIG_OPTION,
    EXIT_RIG_FAULT,
    REALTIME_OPTION,
    SEED_OPTION,
    is_rig_fault,
)
from pneutune.runtime.live import LiveLine, field

#: Exit code of a run stopped by the supervisor or a rig fault.
EXIT_TRIP = EXIT_RIG_FAULT
#: Exit code of an internal error.
EXIT_INTERNAL = 4
#: Exit code of a run stopped by SIGINT / SIGTERM.
EXIT_INTERRUPTED = 130
#: Run time between two status lines when stdout is not a terminal (s).
STATUS_EVERY_S = 5.0
#: `run --arm` on hardware warns when the host's period error p99 (`probe_timing`, ~1 s before arming)
#: exceeds this fraction of the I/O watchdog: a margin of 4 between the host's routine stalls and the one
#: that trips (62.5 ms at the default 250 ms watchdog, ~1.7 samples of the Airpel's 36.5 ms).
PROBE_WARN_FRACTION = 0.25


class Policy(str, enum.Enum):
    """Overrun policies (see `pneutune.loop.clock.OverrunPolicy`)."""

    skip = "skip"
    warn = "warn"
    trip = "trip"


class _Live(LiveLine):
    """The rich live line of a run: position, reference, command, estimates, overruns, state."""

    def update(self, row: dict) -> None:
        """Show `row` (at most every 0.1 s)."""
        if self.live is None:
            return
        self.show(
            f"t {field(row, 'time_s', '6.2f')} s  y {field(row, 'position_mm', '6.2f')} mm  "
            f"r {field(row, 'reference_mm', '6.2f')} mm  u' {field(row, 'u_prime_kpa', '7.1f')} kPa  "
            f"a1 {field(row, 'a1', '6.3f')}  b2 {field(row, 'b2', '6.4f')}  "
            f"Bp {field(row, 'balance_kpa', '6.1f')} kPa  "
            f"overruns {row.get('overruns', 0)}  [{row.get('supervisor_state', '')}]"
        )


class _Status:
    """The run's state as a plain line every `every_s` of run time (stdout not a terminal: no live line there)."""

    def __init__(self, every_s: float = STATUS_EVERY_S) -> None:
        self.every_s = every_s
        self.next_s = every_s

    def update(self, row: dict) -> None:
        """Print `row` when the run has passed the next multiple of `every_s`."""
        t = row.get("time_s", math.nan)
        if not t >= self.next_s:
            return
        self.next_s = (math.floor(t / self.every_s) + 1) * self.every_s
        typer.echo(
            f"run: t {field(row, 'time_s', '.1f')} s  y {field(row, 'position_mm', '.2f')} mm  "
            f"r {field(row, 'reference_mm', '.2f')} mm  u' {field(row, 'u_prime_kpa', '.1f')} kPa  "
            f"overruns {row.get('overruns', 0)}  [{row.get('supervisor_state', '')}]"
        )
        sys.stdout.flush()


def _timing_probe(setup) -> None:
    """Before arming: `probe_timing` over ~1 s at the loop's period on its clock; a warning when the period
    error's p99 exceeds `PROBE_WARN_FRACTION` of the I/O watchdog (a stall that long trips the run)."""
    from pneutune.loop.clock import probe_timing

    runner = setup.runner
    probe = probe_timing(runner.clock, runner.scheduler.period_s)
    watchdog_s = setup.config.supervisor.watchdog_timeout_s
    limit = PROBE_WARN_FRACTION * watchdog_s
    if runner.logger is not None and hasattr(runner.logger, "meta"):
        runner.logger.meta["timing_probe"] = dict(probe.as_dict(), warn_above_s=limit)
    if probe.p99_s > limit:
        typer.echo(
            f"pneutune: warning: this host's timing: period error p99 {probe.p99_s * 1e3:.1f} ms "
            f"(max {probe.max_s * 1e3:.1f} ms) over {probe.samples} periods of {probe.period_s * 1e3:.1f} ms, "
            f"above {PROBE_WARN_FRACTION:g} x the I/O watchdog's {watchdog_s * 1e3:g} ms: a stall that long trips "
            "the run (stop other load, or raise [supervisor] watchdog_timeout_s)",
            err=True,
        )


def _both(
    first: Callable[[dict[str, Any]], None] | None, then: Callable[[dict[str, Any]], None]
) -> Callable[[dict[str, Any]], None]:
    """One per-sample callback calling `first` (when there is one), then `then`."""

    def on_sample(row: dict[str, Any]) -> None:
        if first is not None:
            first(row)
        then(row)

    return on_sample


def _complete_controller(incomplete: str) -> list[str]:
    """Shell completion of --controller: the names of the factory table `run` builds on a rig starting with
    `incomplete` (read from the table now: a controller added to it is completed too)."""
    from pneutune.factory import RIG_CONTROLLERS

    return [name for name in RIG_CONTROLLERS if name.startswith(incomplete)]


def _controller_help() -> str:
    """The --controller help of `run`: the table's names a rig runs, its aliases, and which are designed on a model."""
    from pneutune.factory import CONTROLLER_ALIASES, CONTROLLERS, RIG_CONTROLLERS

    on_model = ", ".join(n for n in RIG_CONTROLLERS if CONTROLLERS[n].needs_model)
    aliases = ", ".join(a for a, n in CONTROLLER_ALIASES.items() if n in RIG_CONTROLLERS and "_" not in a)
    return (
        f"{' | '.join(RIG_CONTROLLERS)} (aliases: {aliases}): pneutune.factory.CONTROLLERS; {on_model} are "
        "designed on --model, the --session's model or the paper's."
    )


#: `run`'s options, declared once here (each a `typer.Option` description, the default of its parameter).
_CONTROLLER: str = typer.Option(
    ControllerKind.self_tuning.value,
    "--controller",
    metavar="NAME",
    help=_controller_help(),
    autocompletion=_complete_controller,
)
_REFERENCE: str = typer.Option("step:10", "--reference", metavar="SPEC", help=REFERENCE_HELP)
_RUN_LOG: str | None = typer.Option(
    None,
    "--log",
    metavar="CSV",
    help="CSV of every sample (flushed per sample) + a .json sidecar; default run-YYYYmmdd-HHMMSS.csv. "
    "It replaces an older file of that name only once the first sample is logged.",
)
_ARM: bool = typer.Option(
    False,
    "--arm",
    help="Hardware backends: write commands to the outputs. "
    "Without it, a dry run (reads, computes, logs, writes nothing).",
)
_RUN_CYLINDER: Cylinder = typer.Option(
    Cylinder.airpel,
    "--cylinder",
    help="Cylinder preset: sample time, stroke, supply, nominal balance (the rig table of --config overrides them).",
)
_MODEL: Path | None = typer.Option(
    None,
    "--model",
    help="Pole placement: a run log CSV to fit (eq. 11) or a JSON with a1, b2, balance_kpa. "
    "Default: the paper's model, eqs. (5)-(6), with the preset's balance.",
)
_KP: float = typer.Option(PAPER_KP, "--kp", help="P control gain (kPa/mm); the paper's 2.5 by default.")
_RUN_FAULT: list[str] = typer.Option(
    [],
    "--fault",
    metavar="KIND:SENSOR@T",
    help="sim: inject a fault KIND:SENSOR@T (nan, stuck, wire-break; supply-loss@T takes no sensor), "
    "e.g. nan:p1@5. Repeatable.",
)
_OVERRUN_POLICY: Policy | None = typer.Option(
    None, "--overrun-policy", help="skip | warn | trip (default from the rig TOML: warn)."
)
_SAMPLE_TIME: float | None = typer.Option(
    None,
    "--sample-time",
    help="Loop period (s, <= 1); default the rig TOML's \\[loop] sample_time_s, else the preset's.",
)
_SESSION: Path | None = typer.Option(
    None,
    "--session",
    help="Start from a `pneutune commission` session file: its balance; pole placement designed on its "
    "model; the self-tuner's initial estimates and covariance from its fit. "
    "Refused from another rig config, cylinder or device.",
)
_FORCE: bool = typer.Option(
    False, "--force", help="With --session: accept a session file from another rig config, cylinder or device."
)
_CENTRE: float | None = typer.Option(
    None,
    "--centre",
    metavar="MM",
    help="The absolute position (mm) the reference is given about; the load first moves to the reference's "
    "start along the lift-off ramp. Default: the session's mid-stroke with --session, else where the load "
    "is first read.",
)
_RUN_DASHBOARD: str | None = typer.Option(
    None,
    "--dashboard",
    metavar="[HOST:]PORT",
    help="Serve a live view of every sample in the browser, with an operator stop "
    "(loopback unless HOST is given; docs/dashboard.md).",
)
_CONTROLLER_ARGS: str | None = typer.Option(
    None,
    "--controller-args",
    metavar="JSON|@FILE",
    help="Keyword arguments of the controller (its settings, docs/control.md) over what --session sets, the "
    "user's winning: inline JSON, or @FILE (.json or .toml, its top level that table); as `pneutune simulate`'s.",
)
_DASHBOARD_CONTROL: bool = typer.Option(
    False,
    "--dashboard-control",
    help="With --dashboard: the page may also set a new reference, with the run's token printed here.",
)


def run_cmd(
    controller: str = _CONTROLLER,
    backend: str = BACKEND_OPTION,
    reference: str = _REFERENCE,
    duration: float = typer.Option(20.0, "--duration", help="Run length (s)."),
    log: str | None = _RUN_LOG,
    arm: bool = _ARM,
    cylinder: Cylinder = _RUN_CYLINDER,
    config: Path | None = CONFIG_OPTION,
    model: Path | None = _MODEL,
    kp: float = _KP,
    realtime: bool = REALTIME_OPTION,
    fault: list[str] = _RUN_FAULT,
    seed: int = SEED_OPTION,
    overrun_policy: Policy | None = _OVERRUN_POLICY,
    sample_time: float | None = _SAMPLE_TIME,
    quiet: bool = typer.Option(False, "--quiet", help="No live line."),
    session: Path | None = _SESSION,
    force: bool = _FORCE,
    centre: float | None = _CENTRE,
    dashboard: str | None = _RUN_DASHBOARD,
    dashboard_control: bool = _DASHBOARD_CONTROL,
    controller_args: str | None = _CONTROLLER_ARGS,
) -> None:
    """Run a controller on the twin or on hardware, supervised, logging every sample.

    Pole placement without --model uses the paper's model, eqs. (5)-(6) (a1 = -0.75,
    b2 = 0.0591, identified on the Airpel rig) with the preset's balance.  The safe
    state — on a trip, at the end, on Ctrl-C — holds the last validated balance
    through the valve map, so the load does not drop.  --controller-args: the controller's keyword
    arguments over what --session sets (the user's winning; a table such as fine_settings merged key by key),
    recorded in the log's sidecar.
    """
    from pneutune.controller_args import parse_controller_args
    from pneutune.runtime.log import unique_path
    from pneutune.runtime.session import prepare_run
    from pneutune.validate import nonempty_path

    log_file = unique_path("run") if log is None else Path(nonempty_path("--log", log))
    setup = prepare_run(
        controller=controller,
        backend=backend,
        reference=reference,
        duration_s=duration,
        log_path=log_file,
        arm=arm,
        cylinder=cylinder.value,
        config=config,
        model_path=model,
        kp=kp,
        realtime=realtime,
        faults=fault,
        seed=seed,
        overrun_policy=overrun_policy.value if overrun_policy else None,
        sample_time_s=sample_time,
        argv=sys.argv[1:],
        session_path=session,
        force=force,
        centre_mm=centre,
        controller_args=parse_controller_args(controller_args),
    )
    runner = setup.runner
    for warning in setup.warnings:
        typer.echo(f"pneutune: warning: {warning}", err=True)
    try:
        _run_and_report(setup, log_file, quiet, dashboard, dashboard_control)
    finally:
        if runner.logger is not None:
            runner.logger.close()  # a start that failed before its first sample: the part file goes, not the log


def _run_and_report(setup, log_file: Path, quiet: bool, dashboard: str | None, dashboard_control: bool) -> None:
    """`run`'s run: the dashboard (if asked), the loop with its live line, and the one-line outcome / exit code."""
    from pneutune.loop.clock import MonotonicClock
    from pneutune.loop.runner import RunInterrupted
    from pneutune.runtime.log import RunLogger

    runner, be, armed = setup.runner, setup.backend, setup.armed
    feed = None
    if dashboard is not None:  # the view's server runs in its own process (pneutune.runtime.dashboard)
        from pneutune.runtime.dashboard import attach

        feed = attach(setup, dashboard, control=dashboard_control)
        typer.echo(f"dashboard: {feed.url}" + (f" (control token {feed.token})" if feed.token else ""), err=True)

    def _term(signum, frame):  # SIGTERM ends the run like Ctrl-C: through the safe state
        raise RunInterrupted()

    old_term = signal.signal(signal.SIGTERM, _term)
    live = _Live(enabled=not quiet and sys.stderr.isatty())
    runner.on_sample = live.update if feed is None else _both(runner.on_sample, live.update)
    if not quiet and not sys.stdout.isatty():  # a log file or a pipe: a plain line every few seconds
        runner.on_sample = _both(runner.on_sample, _Status().update)
    if armed and be.hardware and isinstance(runner.clock, MonotonicClock):
        _timing_probe(setup)
    try:
        with live:
            result = runner.run()
    except OSError as exc:
        if not is_rig_fault(exc):
            raise
        typer.echo(
            f"pneutune: run stopped by a rig fault: {' '.join(str(exc).split())} "
            f"({'safe state NOT written' if be.safe_state_error else 'outputs at the safe state, or never armed'}; "
            f"log: {log_file})",
            err=True,
        )
        raise SystemExit(EXIT_TRIP) from None
    except ValueError:
        raise
    except Exception as exc:  # one line, the log keeps the samples
        if os.environ.get("PNEUTUNE_DEBUG"):
            raise
        why = " ".join(str(exc).split())
        typer.echo(f"pneutune: run failed: {type(exc).__name__}: {why} ({_log_note(runner, log_file)})", err=True)
        raise SystemExit(EXIT_INTERNAL) from None
    finally:
        signal.signal(signal.SIGTERM, old_term)
        if feed is not None:
            feed.close(runner.logger.meta.get("outcome") if isinstance(runner.logger, RunLogger) else None)
    _report(result, setup, log_file)


def _report(result, setup, log_file: Path) -> None:
    """The run's outcome in one line: a trip (exit 3) or an interrupt (exit 130) on stderr, else the summary."""
    runner, armed = setup.runner, setup.armed
    wd = result.hw_watchdog.get("status")
    wd_note = f"; {wd}" if wd else ""
    if result.trip is not None:
        typer.echo(
            f"pneutune: run tripped at t = {result.trip.time_s:.3f} s: {result.trip.reason} "
            f"(safe state {'held' if result.safe_state_written else 'NOT written'}{wd_note}; "
            f"{_log_note(runner, log_file)})",
            err=True,
        )
        raise SystemExit(EXIT_TRIP)
    if result.interrupted:
        outputs = "outputs left in the safe state" if result.safe_state_written else "safe state NOT written"
        typer.echo(
            f"pneutune: run interrupted after {result.samples} samples; {outputs}{wd_note} "
            f"({_log_note(runner, log_file)})",
            err=True,
        )
        raise SystemExit(EXIT_INTERRUPTED)
    last = result.last
    est = ""
    if not armed:
        # unarmed, nothing reached the valves: the estimator saw no response to its commands
        est = "; nothing estimated (dry run: no command reached the valves)"
    elif math.isfinite(last.get("balance_kpa", math.nan)):
        est = f", a1 {last['a1']:.3f}, b2 {last['b2']:.4f}, balance {last['balance_kpa']:.1f} kPa"
    typer.echo(
        f"run: {result.samples} samples ({'armed' if armed else 'dry run'}) on {setup.backend.describe()}, "
        f"{result.overruns} overruns, {result.io_misses} I/O misses; "
        f"final position {last.get('position_mm', math.nan):.2f} mm "
        f"(reference {last.get('reference_mm', math.nan):.2f}){est}; log {log_file}"
    )


def _log_note(runner, log_file: Path) -> str:
    """'log: FILE', or, when no sample was logged, that FILE was left as it was."""
    logger = runner.logger
    if logger is None or getattr(logger, "placed", True):
        return f"log: {log_file}"
    kept = " (the older file of that name kept)" if log_file.exists() else ""
    return f"no sample logged: {log_file} not written{kept}"


#: `rig-server`'s options with long help, declared once here.
_SERVER_HOST: str = typer.Option(
    "127.0.0.1", "--host", help="Address to bind (loopback by default; 0.0.0.0 exposes the twin on the network)."
)
_SERVER_CONFIG: Path | None = typer.Option(
    None, "--config", help="Rig TOML: which AIN carries which sensor, which DAC which regulator."
)
_SERVER_FAULT: list[str] = typer.Option(
    [],
    "--fault",
    metavar="KIND:SENSOR@T",
    help="Inject a fault KIND:SENSOR@T, T s after start: nan, stuck, wire-break, clear "
    "(supply-loss@T takes no sensor); wiring faults swap-cylinder-lines, swap-pressure-sensors, "
    "unplugged-regulator:1|2, blocked, lvdt-reversed. Repeatable.",
)
_LOCKSTEP: bool = typer.Option(
    False,
    "--lockstep",
    help="Advance the twin one sample at each sensor read after a DAC write instead of in real time: "
    "deterministic HIL over the real protocol (tests, CI on machines that stall).",
)
_VENTED: bool = typer.Option(
    False,
    "--vented",
    help="Start as after power-up: DACs at 0 V, chambers vented, the load on its stop "
    "(with --start-position 0: the bottom stop).",
)
_SERVER_DASHBOARD: str | None = typer.Option(
    None,
    "--dashboard",
    metavar="[HOST:]PORT",
    help="Serve the twin's truth (position, velocity, friction) beside what the client wrote, "
    "in the browser (loopback unless HOST is given).",
)
_MASS_KG: float | None = typer.Option(
    None,
    "--mass-kg",
    help="The twin's load mass (kg); default the preset's 4.5 kg (an unknown load to commission).",
)
_REPLY_DELAY: str | None = typer.Option(
    None,
    "--reply-delay",
    metavar="MS:FRACTION",
    help="Answer that fraction of the requests MS ms late (chosen at random with --seed), e.g. 30:0.05: "
    "tests a client's patience on loopback.",
)


def rig_server_cmd(
    cylinder: Cylinder = typer.Option(Cylinder.airpel, "--cylinder", help="Which twin to serve."),
    host: str = _SERVER_HOST,
    port: int = typer.Option(5020, "--port", help="TCP port (0 = any free port; the ready line says which)."),
    config: Path | None = _SERVER_CONFIG,
    fault: list[str] = _SERVER_FAULT,
    tick: float = typer.Option(0.001, "--tick", help="Twin step in real time (s); DAC values are held over a tick."),
    seed: int = typer.Option(0, "--seed", min=0, help="Seed of the twin's sensor noise (>= 0)."),
    lockstep: bool = _LOCKSTEP,
    start_position: float | None = typer.Option(
        None, "--start-position", help="Where the load rests at start (mm); default mid-stroke."
    ),
    vented: bool = _VENTED,
    duration: float | None = typer.Option(
        None, "--duration", help="Stop after this many seconds (default: until SIGINT/SIGTERM)."
    ),
    dashboard: str | None = _SERVER_DASHBOARD,
    mass_kg: float | None = _MASS_KG,
    supply_kpa: float | None = typer.Option(
        None, "--supply-kpa", help="The twin's supply pressure (kPa gauge); default the preset's 700."
    ),
    reply_delay: str | None = _REPLY_DELAY,
    settle: float = typer.Option(
        1.0,
        "--settle",
        help="Lockstep: twin time (s) that passes, the DACs held, when a client connects after another "
        "(as between two runs on a rig: each run starts from rest); 0 = none.",
    ),
) -> None:
    """Serve the physics twin over Modbus TCP with the LabJack T-series map (docs/runtime.md).

    Sensor voltages on AIN0-AIN3 (FLOAT32 from register 0), regulator commands from
    DAC0/DAC1 (registers 1000/1002), fault injection and telemetry at 46000-46021.
    Stops cleanly on SIGINT/SIGTERM.
    """
    from pneutune.rig import preset
    from pneutune.runtime.bringup import fault_specs, rig_config, twin_params
    from pneutune.runtime.server import RigServer, parse_reply_delay, serve
    from pneutune.validate import number

    if not (0 <= port <= 65535):
        raise ValueError(f"--port must be in 0..65535, got {port}")
    if duration is not None:
        number("--duration", duration, gt=0.0, unit="s")
    number("--tick", tick, gt=0.0, le=1.0, unit="s")
    number("--settle", settle, ge=0.0, le=60.0, unit="s")
    params = twin_params(preset(cylinder.value), mass_kg, supply_kpa)  # the preset, not the TOML's [rig]
    if start_position is not None:
        number("--start-position", start_position, ge=0.0, le=params.stroke_mm, unit="mm")
    delay = None if reply_delay is None else parse_reply_delay(reply_delay)
    cfg = rig_config(config)
    faults = fault_specs(fault)  # the server injects every kind
    _check_listen(host, port)
    server = RigServer(
        params,
        cfg,
        host=host,
        port=port,
        seed=seed,
        tick_s=tick,
        faults=faults,
        start_position_mm=start_position,
        lockstep=lockstep,
        vented=vented,
        reply_delay=delay,
        settle_s=settle,
    )
    feed = None
    if dashboard is not None:
        from pneutune.runtime.dashboard import attach_rig_server

        feed = attach_rig_server(server, dashboard)
        typer.echo(f"dashboard: {feed.url}", err=True)
    try:
        serve(server, duration)
    finally:
        if feed is not None:
            feed.close({"ticks": server.steps, "late_ticks": server.late_ticks})


def _check_listen(host: str, port: int) -> None:
    """Refuse, naming the option and the cause, an address the server could not listen on."""
    import errno
    import socket

    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except socket.gaierror as exc:
        raise ValueError(f"--host {host!r}: cannot resolve the name ({exc.strerror})") from None
    family, _, _, _, addr = infos[0]
    probe = socket.socket(family, socket.SOCK_STREAM)
    try:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as the server binds
        probe.bind(addr)
    except PermissionError:
        raise ValueError(
            f"--port {port}: permission denied (ports below 1024 need root or CAP_NET_BIND_SERVICE; "
            "the default is 5020)"
        ) from None
    except OSError as exc:
        if exc.errno == errno.EADDRINUSE:
            raise ValueError(f"--port {port}: already in use on {host} (another rig-server?)") from None
        if exc.errno == errno.EADDRNOTAVAIL:
            raise ValueError(f"--host {host!r}: not an address of this machine") from None
        raise ValueError(f"--host {host!r} --port {port}: cannot listen ({exc.strerror or exc})") from None
    finally:
        probe.close()


def dashboard_cmd(
    log: str = typer.Argument(
        ..., metavar="LOG.csv", help="A run log of `pneutune run` (its .json sidecar beside it is shown too)."
    ),
    host: str = typer.Option("127.0.0.1", "--host", help="Address to bind (loopback by default)."),
    port: int = typer.Option(8050, "--port", help="TCP port (0 = any free port; the ready line says which)."),
    duration: float | None = typer.Option(
        None, "--duration", help="Stop serving after this many seconds (default: until Ctrl-C)."
    ),
) -> None:
    """Replay a logged run in the browser: the live page with a time slider (docs/dashboard.md)."""
    from pathlib import Path

    from pneutune.runtime.dashboard_server import serve_replay
    from pneutune.validate import nonempty_path, number

    path = Path(nonempty_path("LOG", log))
    if not path.is_file():
        raise ValueError(f"LOG {str(path)!r}: no such file")
    if not (0 <= port <= 65535):
        raise ValueError(f"--port must be in 0..65535, got {port}")
    if duration is not None:
        number("--duration", duration, gt=0.0, unit="s")
    serve_replay(path, host, port, duration_s=duration)


def register(app: typer.Typer) -> None:
    """Attach `run`, `rig-server`, `commission` and `dashboard` to the pneutune app."""
    app.command("run")(run_cmd)
    app.command("rig-server")(rig_server_cmd)
    from pneutune.runtime.commission_cli import commission_cmd

    app.command("commission")(commission_cmd)
    app.command("dashboard")(dashboard_cmd)
