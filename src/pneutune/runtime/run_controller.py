"""The controller of a rig run: `build_controller` (`pneutune run`'s choice of what a rig has instead of a twin).

The controller is built by the one name table, `pneutune.factory` (`build_controller` here only
chooses what a rig has instead of a twin: the model of a session file, of `--model` or the paper's
eqs. 5-6, and the configured balance the self-tuners start from).  `check_model` and `load_model`
read and check a fixed design's model; `friction_prior_n` the session's friction fit.
`pneutune.runtime.session` re-exports every name.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any, cast

from pneutune.control import PAPER_A1, PAPER_B2, PAPER_KP, PAPER_POLES, ValveMap
from pneutune.control.self_tuning_config import SEAL_SETTINGS, session_prior_settings
from pneutune.factory import RIG_CONTROLLERS, canonical_controller, controller_entry
from pneutune.factory import build_controller as factory_build
from pneutune.ident import IntegratingModel
from pneutune.loop.supervisor import implausible_model
from pneutune.rig import RigParams, preset
from pneutune.runtime.session_file import Session

__all__ = [
    "CONTROLLERS",
    "SESSION_OBSERVER_POLE",
    "build_controller",
    "check_model",
    "friction_prior_n",
    "load_model",
]

#: The observer pole a session's fixed design adds when the paper's poles alone give an unstable controller
#: polynomial F (a heavy load: 9 kg on the Airpel puts F's root at -1.04; with it at -0.54).
SESSION_OBSERVER_POLE = 0.5
#: The names of `pneutune.factory.CONTROLLERS` that `pneutune run` builds on a rig (an entry's ``run`` is not
#: None), read from the table at each use: the ones that need a model of the plant take the rig's instead of
#: identifying one on a twin (`_rig_model`: --model, the session's or the paper's eqs. 5-6).
CONTROLLERS = RIG_CONTROLLERS


def friction_prior_n(
    session: dict[str, Any], p1_kpa: float | None = None, p2_kpa: float | None = None
) -> tuple[float, float] | None:
    """The commissioned Coulomb friction (up, down; N, magnitudes) at chamber pressures `p1_kpa`, `p2_kpa`
    (kPa gauge), or None when the session has no usable friction fit (an older file, or a fit refused).

    The fit's levels at its reference pressure sum moved along its pressure slope (`FrictionFit.coulomb_at`,
    the lip's load grows with p1 + p2).  Without pressures: the chambers' where commissioning left the load
    held at its balance (``end.hold_p1_kpa`` / ``hold_p2_kpa``), the run's operating point; where those are missing
    (a /1 file) or not finite, the fit's own reference pressure sum.
    ValueError (one line) for a non-finite pressure.
    """
    fit = Session(session).friction
    if fit is None:
        return None
    for name, value in (("p1_kpa", p1_kpa), ("p2_kpa", p2_kpa)):
        if value is not None and not (isinstance(value, (int, float)) and math.isfinite(value)):
            raise ValueError(f"friction_prior_n: {name} = {value!r} must be a finite number (kPa gauge)")
    end = session.get("end") or {}
    p1 = end.get("hold_p1_kpa") if p1_kpa is None else p1_kpa
    p2 = end.get("hold_p2_kpa") if p2_kpa is None else p2_kpa
    finite = all(isinstance(v, (int, float)) and math.isfinite(v) for v in (p1, p2))
    total = float(p1) + float(p2) if finite else fit.pressure_sum_kpa  # type: ignore[arg-type]
    # magnitudes: a seal-free cylinder's fit scatters about 0 N (-0.006 N on an Airpel at 700 kPa) and is 0
    return max(0.0, fit.coulomb_at(total, 1)), max(0.0, fit.coulomb_at(total, -1))


def approach_friction_kpa(session: dict[str, Any], speed_mm_s: float, area_mm2: float) -> tuple[float, float] | None:
    """The commissioned sliding friction (up, down; kPa of u', magnitudes) at `speed_mm_s` over the cap-side
    `area_mm2`: the fit's whole law (`FrictionFit.friction_at`: Coulomb at the run's pressures as
    `friction_prior_n`, the Stribeck rise, viscous), N / mm^2 x 1000 for kPa (force = A1 u', eqs. 1-3).  What an
    approach at that speed slides against (`pneutune.loop.Runner`'s ``approach_friction_kpa``).  None when the
    session has no usable friction fit."""
    fit = Session(session).friction
    if fit is None or not (speed_mm_s > 0 and area_mm2 > 0):
        return None
    end = session.get("end") or {}
    p1, p2 = end.get("hold_p1_kpa"), end.get("hold_p2_kpa")
    finite = all(isinstance(v, (int, float)) and math.isfinite(v) for v in (p1, p2))
    total = float(p1) + float(p2) if finite else fit.pressure_sum_kpa  # type: ignore[arg-type]
    up = max(0.0, fit.friction_at(speed_mm_s, total))
    down = max(0.0, -fit.friction_at(-speed_mm_s, total))
    return up / area_mm2 * 1e3, down / area_mm2 * 1e3


def check_model(model, limits_kpa: tuple[float, float], source) -> None:
    """Refuse a fixed-design model the plant cannot have, as the supervisor refuses such estimates and the
    rig TOML such a balance: b2 > 0, |a1| < 1 (eq. 7's pole), balance inside the valve span."""
    why = implausible_model(float(model.a1), float(model.b2), float(model.balance_kpa), limits_kpa)
    if why is not None:
        raise ValueError(f"--model {source}: {why}; nothing was armed")


def load_model(path: Path, sample_time: float, balance_kpa: float):
    """A pole-placement model from `path`: a JSON with a1, b2 (and balance_kpa), or a run log CSV fitted by eq. (11)
    as `pneutune identify` and the commissioning fit it (`pneutune.ident.fit_plant_model`: on a log whose load a
    seal held, on the rows where it slid)."""
    from pneutune.ident import IntegratingModel, fit_plant_model, longest_finite_run
    from pneutune.runtime.log import read_log

    path = Path(path)
    if path.suffix.lower() == ".json":
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except OSError as exc:
            raise OSError(f"cannot read --model {path}: {exc.strerror or exc}") from None
        except json.JSONDecodeError as exc:
            raise ValueError(f"--model {path}: not valid JSON ({exc})") from None
        if isinstance(data, dict) and isinstance(data.get("model"), dict):
            data = data["model"]
        try:
            a1, b2 = float(data["a1"]), float(data["b2"])
            bal = float(data.get("balance_kpa", balance_kpa))
        except (KeyError, TypeError, ValueError, AttributeError):
            raise ValueError(f"--model {path}: needs numeric a1 and b2 (and optionally balance_kpa)") from None
        return IntegratingModel(
            a1=a1, b2=b2, d=-b2 * bal, balance_kpa=bal, residual_std=math.nan, sample_time=sample_time
        )
    try:
        log = read_log(path, numeric=("position_mm", "u_prime_kpa"))
    except ValueError as exc:
        raise ValueError(f"--model: {exc} (expected a run log or a simulated trace)") from None
    y, u = log["position_mm"], log["u_prime_kpa"]
    run = longest_finite_run(y, u)  # eq. (11) needs consecutive samples: skip I/O-miss rows
    return fit_plant_model(y[run], u[run], sample_time=sample_time).model


def build_controller(
    kind: str,
    valve_map: ValveMap,
    balance_kpa: float,
    sample_time: float,
    *,
    kp: float = PAPER_KP,
    model_path: Path | None = None,
    session: dict[str, Any] | None = None,
    params: RigParams | None = None,
    args: dict[str, Any] | None = None,
) -> tuple[Any, str]:
    """(controller, description) for a CLI controller name, built by `pneutune.factory.build_controller` the way
    its table entry says (`ControllerEntry.run`, one of `pneutune.factory.RIG_RECIPES`):

    - ``p``: Kp (kPa/mm) with the configured balance (Fig. 4);
    - ``pole-placement``: poles 0.4 +- 0.1i on `model_path` or the paper's eqs. (5)-(6), the model used as
      given (nothing is identified on the twin: on a rig the twin is not the plant);
    - ``self-tuner`` (``self-tuning``, ``self-tuning-c``): the robust default self-tuner (issue 9) at this sample
      time, its balance estimate starting at `balance_kpa`;
    - ``self-tuner-paper`` (``self-tuning-paper``, ``self-tuning-paper-c``): the paper's STR as published, balance
      estimate from `balance_kpa`;
    - ``plant`` (``pid``, ``pole-placement-commissioned``, and a controller added to the table): the builder on
      the rig's RigParams at this sample time; one that needs a model (`ControllerEntry.needs_model`) is designed
      once on the model pole placement uses (`model_path`, the session's or the paper's), not on a twin's
      commissioning fit.

    `session` (a `pneutune commission` session file's content): pole placement is designed on its
    model, the self-tuners start from its fit (`session_file.self_tuning_init`).

    `params`: the plant's `RigParams` the factory's builders get (`prepare_run` passes the run's; default
    the Airpel preset).  What they would take from it (balance, sample time, model) is all given here,
    from the rig's configuration.  A name the table does not know, or cannot run on a rig, is refused
    (ValueError, one line naming the choices): never built as another controller.

    `args` (``run --controller-args``): keyword arguments of the builder over the ones chosen here (the
    session's start, its friction prior, kp...), the user's winning, a table (``fine_settings``) merged key by
    key (`pneutune.controller_args.merge_args`); one it refuses is one line naming the key and the value.  The
    description then ends with them.
    """
    kind = canonical_controller(kind, RIG_CONTROLLERS)
    recipe = controller_entry(kind).run
    plant = preset("airpel") if params is None else params
    over = dict(args or {})
    if recipe == "p":
        ctrl = _build(kind, plant, valve_map, over, kp=kp, balance_kpa=balance_kpa)
        ctrl_desc = f"P, kp = {kp:g} kPa/mm"
    elif recipe == "pole-placement":
        ctrl, ctrl_desc = _pole_placement(kind, plant, valve_map, balance_kpa, sample_time, model_path, session, over)
    elif recipe in ("self-tuner", "self-tuner-paper"):
        paper = recipe == "self-tuner-paper"
        ctrl, ctrl_desc = _self_tuner(kind, paper, plant, valve_map, balance_kpa, sample_time, session, over)
    else:
        ctrl, ctrl_desc = _on_plant(kind, plant, valve_map, balance_kpa, sample_time, model_path, session, over)
    if over:
        ctrl_desc += f"; --controller-args {json.dumps(over, sort_keys=True)}"
    return ctrl, ctrl_desc


def _build(kind: str, plant: RigParams, valve_map: ValveMap, args: dict[str, Any], **kwargs: Any) -> Any:
    """`pneutune.factory.build_controller` with `args` (--controller-args) merged over `kwargs`, the user's
    winning; a refused argument is one line naming it (`blamed_on_args`)."""
    from pneutune.controller_args import blamed_on_args, merge_args

    with blamed_on_args(kind, args):
        return factory_build(kind, plant, valve_map, **merge_args(kwargs, args))


def _on_plant(
    kind: str,
    plant: RigParams,
    valve_map: ValveMap,
    balance_kpa: float,
    sample_time: float,
    model_path: Path | None,
    session: dict[str, Any] | None,
    args: dict[str, Any],
) -> tuple[Any, str]:
    """The ``plant`` recipe: the table's builder on the rig's RigParams at the loop's period, given the rig's model
    (`_rig_model`) when the entry needs one (the fixed baselines: designed once on it, as the table's builder
    designs them on a twin's commissioning fit)."""
    if plant.sample_time != sample_time:  # the loop's period (--sample-time, the TOML's [loop]) is the plant's
        plant = dataclasses.replace(plant, sample_time=sample_time)
    entry = controller_entry(kind)
    if not entry.needs_model:
        return _build(kind, plant, valve_map, args), f"{kind}: {entry.doc}"
    model, src = _rig_model(valve_map, balance_kpa, sample_time, model_path, session)
    ctrl = _build(kind, plant, valve_map, args, model=model)
    return ctrl, (
        f"{kind} designed once on {src} (a1 = {model.a1:.3f}, b2 = {model.b2:.4f}, balance {model.balance_kpa:.1f} kPa)"
    )


def _rig_model(
    valve_map: ValveMap,
    balance_kpa: float,
    sample_time: float,
    model_path: Path | None,
    session: dict[str, Any] | None,
) -> tuple[IntegratingModel, str]:
    """The model a rig's pole placement is designed on, and where it is from.

    `model_path` (a JSON, or a log fitted by eq. 11) first, else the session file's model, else the paper's
    eqs. (5)-(6) at the configured balance.  A model from a file is refused (`check_model`) when the plant
    cannot have it.
    """
    lim = valve_map.limits_kpa
    if model_path is not None:
        model = load_model(model_path, sample_time, balance_kpa)
        check_model(model, lim, model_path)
        return model, f"the model from {model_path}"
    if session is not None:
        from pneutune.runtime.session_file import session_model

        model = session_model(session, sample_time)
        check_model(model, lim, "(the session file)")
        return model, "the session's model"
    model = IntegratingModel(
        a1=PAPER_A1,
        b2=PAPER_B2,
        d=-PAPER_B2 * balance_kpa,
        balance_kpa=balance_kpa,
        residual_std=math.nan,
        sample_time=sample_time,
    )
    return model, "the paper's model, eqs. (5)-(6)"


def _pole_placement(
    kind: str,
    plant: RigParams,
    valve_map: ValveMap,
    balance_kpa: float,
    sample_time: float,
    model_path: Path | None,
    session: dict[str, Any] | None,
    args: dict[str, Any],
) -> tuple[Any, str]:
    """The fixed pole placement of a rig on `_rig_model`'s model, with its description.

    On the session's model, a design whose F is unstable (a heavy load) gets one observer pole at
    `SESSION_OBSERVER_POLE`, which moves F's root inside the unit circle.
    """
    model, src = _rig_model(valve_map, balance_kpa, sample_time, model_path, session)
    obs = ""
    try:
        ctrl = _build(kind, plant, valve_map, args, model=model, poles=PAPER_POLES)
    except ValueError:
        if model_path is not None or session is None:
            raise
        ctrl = _build(
            kind, plant, valve_map, args, model=model, poles=PAPER_POLES, observer_poles=(SESSION_OBSERVER_POLE,)
        )
        obs = f" and an observer pole at {SESSION_OBSERVER_POLE:g} (without it F would be unstable)"
    return ctrl, (
        f"pole placement at 0.4 +- 0.1i{obs} on {src} (a1 = {model.a1:.3f}, b2 = {model.b2:.4f}, "
        f"balance {model.balance_kpa:.1f} kPa)"
    )


def _self_tuner(
    kind: str,
    paper: bool,
    plant: RigParams,
    valve_map: ValveMap,
    balance_kpa: float,
    sample_time: float,
    session: dict[str, Any] | None,
    args: dict[str, Any],
) -> tuple[Any, str]:
    """The self-tuner `kind` of a rig, with its description: started from the session's fit, or with its
    balance estimate at the configured balance (from mid-span, 0 kPa, the load would fall onto the end
    stop before the estimator had seen anything).  The default self-tuner (not the paper's) also gets the
    session's friction prior (`friction_prior_n`) with `session_prior_settings`: the Coulomb levels fed forward,
    a seal's with `SESSION_PRIOR_SETTINGS` (the whole of them while the reference tracks, no cautious start; with
    ``self-tuning-seal`` the caution kept), a seal-free fit's (an air bearing's, below `MIN_PRIOR_KPA`) at half, as
    before them."""
    init: dict[str, Any] = {"balance0_kpa": balance_kpa}
    if session is not None:
        from pneutune.runtime.session_file import self_tuning_init

        init = self_tuning_init(session)
    extra: dict[str, Any] = {} if paper else {"sample_time_s": sample_time}
    prior = None if session is None or paper else friction_prior_n(session)
    # the Coulomb friction from the fit, fed forward (a seal's: the whole of it while the reference tracks)
    fed = {} if prior is None else session_prior_settings(prior, plant.area_cap_mm2)
    # the seal self-tuner's slow tracking by pulses keeps the caution: without it one slow sine of five threw the load
    # about (RMS 1.59 mm, max 6.97 mm; with it 0.23-0.29 mm)
    if kind in ("self-tuning-seal", "self-tuning-seal-c"):
        fed.pop("cautious_rate_mm_s", None)
        if "fine_settings" in fed:  # over the seal's own (its slow tracking by pulses), not in place of them
            fed["fine_settings"] = {**cast(dict, SEAL_SETTINGS["fine_settings"]), **fed["fine_settings"]}
    ctrl = _build(kind, plant, valve_map, args, **extra, **fed, **init)
    if session is not None:
        who = "the paper's self-tuner" if paper else "the default self-tuner"
        cov = ", covariance of the fit" if "covariance0" in init else ""
        fr = ""
        if prior is not None:
            fr = f"; session friction {prior[0]:.2f} N up / {prior[1]:.2f} N down"
            seal = "friction_tracking_fraction" in fed
            caution = "no cautious start" if "cautious_rate_mm_s" in fed else "the cautious start kept"
            fr += f", fed forward (whole while tracking), {caution}" if seal else ", fed forward (no seal: half)"
        return ctrl, (
            f"{who} started from the session (a1 {init['a1_0']:.3f}, b2 {init['b2_0']:.4f}, balance "
            f"{init['balance0_kpa']:.1f} kPa{cov}{fr})"
        )
    if paper:
        return ctrl, f"the paper's self-tuner at 0.4 +- 0.1i, balance estimate from {balance_kpa:.1f} kPa"
    return ctrl, (
        f"self-tuning pole placement (default: {ctrl.config.bandwidth_rad_s:g} rad/s, damping "
        f"{ctrl.config.damping:g}, integral action), balance estimate from {balance_kpa:.1f} kPa"
    )
