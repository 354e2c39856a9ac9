"""Assemble one run — preset, rig TOML, valve map, controller, supervisor, backend, log — as `pneutune run` does.

`prepare_run(...)` takes the command line's choices as plain values and returns a
`RunSetup` whose `runner.run()` performs the run; tests and benchmarks use it to run
exactly the CLI's stack, with an injected clock if they like.

The controller is built by the one name table, `pneutune.factory`, through
`pneutune.runtime.run_controller.build_controller` (what a rig has instead of a twin: the model of a session
file, of `--model` or the paper's eqs. 5-6, and the configured balance); its names are re-exported here.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pneutune.control import PAPER_KP, ValveMap
from pneutune.factory import CONTROLLER_ALIASES, canonical_controller
from pneutune.loop.clock import Clock, FakeClock
from pneutune.loop.runner import Runner
from pneutune.loop.supervisor import Supervisor
from pneutune.reference import AnyReference
from pneutune.rig import RigParams
from pneutune.runtime.bringup import BringUp, bring_up
from pneutune.runtime.config import RigConfig
from pneutune.runtime.faults import FaultSpec
from pneutune.runtime.log import RunLogger
from pneutune.runtime.rig_backend import Backend
from pneutune.runtime.run_controller import (
    CONTROLLERS,
    SESSION_OBSERVER_POLE,
    approach_friction_kpa,
    build_controller,
    check_model,
    friction_prior_n,
    load_model,
)
from pneutune.runtime.session_file import Session, guard_device

__all__ = [
    "CONTROLLERS",
    "CONTROLLER_ALIASES",
    "SESSION_OBSERVER_POLE",
    "RunSetup",
    "build_controller",
    "canonical_controller",
    "Session",
    "check_model",
    "friction_prior_n",
    "load_model",
    "prepare_run",
]


@dataclass
class RunSetup:
    """Everything `prepare_run` built; `runner.run()` performs the run."""

    runner: Runner
    backend: Backend
    controller: Any
    valve_map: Any
    supervisor: Supervisor
    params: Any  #: the RigParams used (preset with the TOML's [rig] overrides)
    config: RigConfig
    armed: bool  #: commands reach the outputs
    balance_kpa: float  #: the configured balance (safe state until an estimate is validated)
    meta: dict[str, Any]  #: what the sidecar records
    #: what the user likely did not mean (`reference.reference_warnings`), one line each; the CLI prints them
    warnings: list[str] = dataclasses.field(default_factory=list)


#: Where else a hardware run's faults are injected (`bringup.fault_specs`).
_FAULT_HINT = " or its fault registers"


def prepare_run(
    *,
    controller: str = "self-tuning",
    backend: str = "sim",
    reference: str = "step:10",
    duration_s: float = 20.0,
    log_path: str | Path | None = None,
    arm: bool = False,
    cylinder: str = "airpel",
    config: str | Path | RigConfig | None = None,
    model_path: str | Path | None = None,
    kp: float = PAPER_KP,
    realtime: bool = True,
    faults: Sequence[str | FaultSpec] = (),
    seed: int = 0,
    overrun_policy: str | None = None,
    sample_time_s: float | None = None,
    start_position_mm: float | None = None,
    clock: Clock | None = None,
    argv: Sequence[str] = (),
    session_path: str | Path | None = None,
    force: bool = False,
    centre_mm: float | None = None,
    controller_args: dict[str, Any] | None = None,
) -> RunSetup:
    """Build the run `pneutune run` would do with these options (see its --help).

    `log_path` None runs without a log.  `clock` overrides the backend's default (MonotonicClock; FakeClock
    for a sim run with ``realtime=False``).  On the sim backend the run is always armed; `start_position_mm`
    places its twin.  `centre_mm` (``run --centre``) is the absolute position the reference is given about;
    default the session's mid-stroke with `session_path`, else the first position read.  `controller_args`
    (``run --controller-args``, `pneutune.controller_args.parse_controller_args`): the controller's keyword
    arguments over what the session sets (`build_controller`), recorded in the sidecar as ``controller_args``.

    The steps: the options checked (`_check_options`); the rig brought up (`bringup.bring_up`: rig TOML,
    backend class, faults, plant, loop period); the log path, the start, the balance and the session
    (`_balance`), the valve map, the controller (`build_controller`), the supervisor, the backend and its
    clock (`BringUp.backend`, `.clock`), the sidecar (`_sidecar`) and the runner (`_runner`).
    """
    ref = _check_options(reference, duration_s, seed, sample_time_s, kp)
    up = bring_up(
        backend, cylinder, config, faults, sample_time_s=sample_time_s, duration_s=duration_s, fault_hint=_FAULT_HINT
    )
    log_file = _log_file(log_path)
    params, cfg, period = up.params, up.config, up.period_s
    _check_start(ref, params, cfg, period, start_position_mm, sim=not up.hardware)
    balance, session, session_diffs = _balance(cfg, params, cylinder, period, model_path, session_path, force)
    vm = _valve_map(params, cfg, balance, cylinder, session, session_path)
    name = canonical_controller(controller, CONTROLLERS)
    model = Path(model_path) if model_path else None
    ctrl, ctrl_desc = build_controller(
        name, vm, balance, period, kp=kp, model_path=model, session=session, params=params, args=controller_args
    )
    sup = Supervisor(
        cfg.supervisor, cfg.transducers(), params.stroke_mm, vm.limits_kpa, balance, vm.p_eq_kpa, vm.rod_gain
    )
    be = up.backend(vm.volts(balance), seed=seed, start_position_mm=start_position_mm)
    if session is not None and up.hardware:  # the session's device checked at configure, before arming
        guard_device(be, session, session_path, force=force, diffs=session_diffs)
    armed, clk = up.armed(arm), up.clock(realtime=realtime, clock=clock)
    sup.armed = armed  # a frozen-readings trip names a dry run
    policy = overrun_policy or cfg.supervisor.overrun_policy
    meta = _sidecar(
        up, argv, name, ctrl_desc, be, armed, ref, duration_s, cylinder, vm, balance, policy, seed, realtime, clk
    )
    meta["controller_args"] = dict(controller_args or {})  # with the argv: the run reproducible from its log
    if session is not None:
        meta.update(session=str(session_path), session_forced=session_diffs)
    centre = _centre(centre_mm, session, params, cfg, ref, period)
    meta["reference_centre_mm"] = centre
    logger = RunLogger(log_file, meta) if log_file is not None else None
    slide = None  # what an approach slides against: the session's friction at the lift-off rate
    if session is not None and centre is not None:
        slide = approach_friction_kpa(session, cfg.supervisor.liftoff_rate_mm_s, params.area_cap_mm2)
    runner = _runner(be, ctrl, vm, sup, ref, duration_s, period, clk, policy, cfg, logger, armed, centre, slide)
    warnings = _reference_warnings(ref, params, cfg, sim=not up.hardware)
    if warnings:
        meta["warnings"] = list(warnings)
    return RunSetup(runner, be, ctrl, vm, sup, params, cfg, armed, balance, meta, warnings)


def _runner(
    be: Backend,
    ctrl: Any,
    vm: ValveMap,
    sup: Supervisor,
    ref: AnyReference,
    duration_s: float,
    period: float,
    clk: Clock,
    policy: str,
    cfg: RigConfig,
    logger: RunLogger | None,
    armed: bool,
    centre: float | None,
    slide: tuple[float, float] | None = None,
) -> Runner:
    """The loop of the run: real-time priority only on a real clock; about a centre the load first moves to
    the reference's start along the lift-off ramp, the estimator held through it and, with `slide` (the
    session's sliding friction at that speed, `approach_friction_kpa`), its balance restarted at its end."""
    return Runner(
        be,
        ctrl,
        vm,
        sup,
        ref,
        duration_s=duration_s,
        period_s=period,
        clock=clk,
        overrun_policy=policy,
        max_overruns=cfg.supervisor.max_overruns,
        logger=logger,
        arm=armed,
        rt_priority=0 if isinstance(clk, FakeClock) else cfg.loop.rt_priority,
        reference_origin_mm=centre,
        approach=centre is not None,
        approach_friction_kpa=slide,
    )


def _reference_warnings(ref: AnyReference, params: RigParams, cfg: RigConfig, *, sim: bool) -> list[str]:
    """`reference_warnings` with the position sensor of this run: the twin's (resolution and noise) on the sim
    backend, else one count of the rig TOML's LVDT scaling on the twin's ADC over the channel's range."""
    from pneutune.reference import reference_warnings

    if sim:
        res, noise = params.position_resolution_mm, params.position_noise_mm
    else:
        sc = cfg.sensors["position"]
        range_v = sc.range_v or 10.0  # 0 = the T7's default +-10 V
        res = abs((sc.hi - sc.lo) / (sc.v_hi - sc.v_lo)) * 2.0 * range_v / 2.0**params.adc_bits
        noise = 0.0
    return reference_warnings(ref, resolution_mm=res, noise_mm=noise, stroke_mm=params.stroke_mm)


def _centre(
    centre_mm: float | None,
    session: dict[str, Any] | None,
    params: RigParams,
    cfg: RigConfig,
    ref: AnyReference,
    period: float,
) -> float | None:
    """The absolute centre of the reference (mm): --centre, else the session's mid-stroke, else None (relative to
    the first position read); --centre refused outside the range the reference may use (the soft limits less the
    margin), and the reference about a centre refused outside the stroke less the margins."""
    from pneutune.reference import check_reference
    from pneutune.validate import number

    centre: float | None = None
    if centre_mm is None and session is not None:
        mid = (session.get("end") or {}).get("mid_mm", (session.get("identification") or {}).get("mid_mm"))
        centre = float(mid) if mid is not None and math.isfinite(float(mid)) else None
    elif centre_mm is not None:
        lo = cfg.supervisor.stroke_margin_mm + cfg.supervisor.reference_margin_mm
        centre = number("--centre", centre_mm, ge=lo, le=params.stroke_mm - lo, unit="mm")
    if centre is not None:
        check_reference(
            ref,
            stroke_mm=params.stroke_mm,
            sample_time_s=period,
            start_mm=centre,
            margin_mm=cfg.supervisor.stroke_margin_mm,
        )
    return centre


def _check_options(
    reference: str, duration_s: float, seed: int, sample_time_s: float | None, kp: float
) -> AnyReference:
    """The reference parsed, and the numbers of the command line checked (one line naming the option)."""
    from pneutune.reference import parse_reference
    from pneutune.validate import number, sample_time, whole

    ref = parse_reference(reference)
    number("--duration", duration_s, gt=0.0, unit="s")
    whole("--seed", seed, ge=0)
    if sample_time_s is not None:
        sample_time("--sample-time", sample_time_s)
    number("--kp", kp, gt=0.0, unit="kPa/mm")
    return ref


def _log_file(log_path: str | Path | None) -> Path | None:
    """The --log path, refused (OSError) when its directory does not exist; None runs without a log."""
    if log_path is None:
        return None
    path = Path(log_path)
    if path.parent and not path.parent.exists():
        raise OSError(f"cannot write --log {path}: directory {path.parent} does not exist")
    return path


def _check_start(
    ref: AnyReference,
    params: RigParams,
    cfg: RigConfig,
    period: float,
    start_position_mm: float | None,
    *,
    sim: bool,
) -> None:
    """The twin's start inside the stroke, and the reference inside the stroke less the margins and below
    Nyquist (from where the twin starts, on the sim backend; on hardware the start is not known)."""
    from pneutune.reference import check_reference
    from pneutune.validate import number

    if start_position_mm is not None:
        number("start_position_mm", start_position_mm, ge=0.0, le=params.stroke_mm, unit="mm")
    sim_start = (params.mid_stroke_mm if start_position_mm is None else start_position_mm) if sim else None
    check_reference(
        ref,
        stroke_mm=params.stroke_mm,
        sample_time_s=period,
        start_mm=sim_start,
        margin_mm=cfg.supervisor.stroke_margin_mm,
    )


def _balance(
    cfg: RigConfig,
    params: RigParams,
    cylinder: str,
    period: float,
    model_path: str | Path | None,
    session_path: str | Path | None,
    force: bool,
) -> tuple[float, dict[str, Any] | None, list[str]]:
    """(balance kPa, session, differences --force let through): the rig TOML's [rig] balance_kpa, else the
    preset's M g / A1; with --session, the session file's (checked against this rig config, cylinder and
    sample time)."""
    balance = cfg.rig.balance_kpa if cfg.rig.balance_kpa is not None else params.nominal_balance_kpa
    if session_path is None:
        return balance, None, []
    from pneutune.runtime.session_file import check_session, load_session

    if model_path is not None:
        raise ValueError("--model and --session: give one (the session holds the model)")
    session = load_session(session_path)
    diffs = check_session(session, session_path, config=cfg, cylinder=cylinder, sample_time_s=period, force=force)
    return float(session["model"]["balance_kpa"]), session, diffs


def _valve_map(
    params: RigParams,
    cfg: RigConfig,
    balance: float,
    cylinder: str,
    session: dict[str, Any] | None,
    session_path: str | Path | None,
) -> ValveMap:
    """Eqs. (1)-(3) for this rig: Peq for `balance` (choked range, else the deliverable one), the TOML's rod
    gain and regulator, and a session's Peq and supply (the ones it was identified at)."""
    try:
        vm = ValveMap.for_rig(params, balance_kpa=balance, rod_gain=cfg.regulators.rod_gain, choked=False)
    except ValueError as exc:
        src = (
            "the session's balance_kpa"
            if session is not None
            else "[rig] balance_kpa"
            if cfg.rig.balance_kpa is not None
            else f"the {cylinder} preset's balance"
        )
        raise ValueError(f"{src} = {balance:g}: {exc}") from None
    vm = dataclasses.replace(vm, regulator=cfg.regulators.regulator())
    if session is not None and isinstance(session.get("valve_map"), dict):
        sv = session["valve_map"]
        try:
            vm = dataclasses.replace(
                vm, p_eq_kpa=float(sv["p_eq_kpa"]), supply_kpa=float(sv.get("supply_kpa") or params.supply_kpa)
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"--session {session_path}: valve_map unusable ({exc})") from None
    return vm


def _sidecar(
    up: BringUp,
    argv: Sequence[str],
    controller: str,
    controller_description: str,
    backend: Backend,
    armed: bool,
    reference: AnyReference,
    duration_s: float,
    cylinder: str,
    valve_map: ValveMap,
    balance: float,
    policy: str,
    seed: int,
    realtime: bool,
    clock: Clock,
) -> dict[str, Any]:
    """What the log's JSON sidecar records of the run, before its first sample (the seed and the pace: the
    twin's; a hardware run is real time)."""
    cfg = up.config
    return {
        "command": "pneutune run",
        "argv": list(argv),
        "controller": controller,
        "controller_description": controller_description,
        "backend": backend.describe(),
        "armed": armed,
        "reference": reference.spec(),
        "duration_s": duration_s,
        "sample_time_s": up.period_s,
        "io_timeout_s": getattr(backend, "timeout_s", None),
        "setup_timeout_s": getattr(backend, "setup_timeout_s", None),
        "cylinder": cylinder,
        "params": dataclasses.asdict(up.params),
        "valve_map": {
            "p_eq_kpa": valve_map.p_eq_kpa,
            "rod_gain": valve_map.rod_gain,
            "limits_kpa": list(valve_map.limits_kpa),
        },
        "initial_balance_kpa": balance,
        "overrun_policy": policy,
        "faults": [f.spec() for f in up.faults],
        "seed": None if up.hardware else seed,
        "realtime": (realtime or up.hardware) and not isinstance(clock, FakeClock),
        "loop": dataclasses.asdict(cfg.loop),
        "supervisor": dataclasses.asdict(cfg.supervisor),
        "rig_config_source": cfg.source,
        "rig_config": cfg.raw,
    }
