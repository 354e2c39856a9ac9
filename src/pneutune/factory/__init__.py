"""The one table of controllers by name: what `pneutune sweep` specs, `pneutune simulate` and `pneutune run` build.

`CONTROLLERS` maps a name to a `ControllerEntry`: a builder ``(params, valve_map, **kwargs) ->
controller`` and a one-line description.  `build_controller` looks a name up and builds it for
one plant.  Adding a controller is one line in `CONTROLLERS`.  `CONTROLLER_ALIASES` holds the
other names the docs and users use, and `canonical_controller` turns any of them into a name
of the table.

Builders get the plant's `RigParams` and its `ValveMap`; the keyword arguments are the
controller's own (for the self-tuners, e.g. ``delay_samples`` = the delay the controller is
*told*, apart from any transport delay of the plant; ``sample_time_s``, ``balance0_kpa``,
``a1_0``, ... override what they start from).  A builder that needs a model of the plant
identifies it on a twin of that plant, as a commissioning engineer would, and caches it per
plant (`pneutune.factory.commissioning`), unless it is given one: ``pole-placement`` takes
``model=`` as is (on a real rig the twin is not the plant).

Who builds through it: the sweep worker (`pneutune.sweep`), `pneutune.experiments.runs.make_controller`
(`pneutune simulate`, the presets' valve maps) and `pneutune.runtime.session.build_controller`
(`pneutune run`, with the rig's own model and balance).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from pneutune.control import (
    PAPER_KP,
    PAPER_POLES,
    PolePlacementController,
    ProportionalController,
    SelfTuningController,
    ValveMap,
)
from pneutune.errors import closest, did_you_mean
from pneutune.factory.commissioning import (
    IDENT_EXCITATION,
    commission_fixed,
    identification_excitation,
    identified_model,
    identify_plant,
    preset_excitation,
)
from pneutune.ident import IntegratingModel
from pneutune.rig import RigParams

__all__ = [
    "CONTROLLERS",
    "CONTROLLER_ALIASES",
    "IDENT_EXCITATION",
    "ControllerEntry",
    "build_controller",
    "canonical_controller",
    "commission_fixed",
    "identification_excitation",
    "identified_model",
    "identify_plant",
    "preset_excitation",
]


@dataclass(frozen=True)
class ControllerEntry:
    """A controller by name: how to build it for one plant, and what it is."""

    build: Callable[..., Any]  #: ``(params, valve_map, **kwargs) -> controller``
    doc: str  #: one line for listings and error messages
    #: The builder identifies a model on a twin of the plant (keyword ``seed``: that run's noise seed).
    identifies: bool = False


def _p(
    params: RigParams, vm: ValveMap, *, kp: float = PAPER_KP, balance_kpa: float | None = None, **kwargs: Any
) -> Any:
    """P control, Kp (kPa/mm) about `balance_kpa` (default the plant's true balance M g / A1)."""
    bal = params.nominal_balance_kpa if balance_kpa is None else balance_kpa
    return ProportionalController(kp, balance_kpa=bal, limits_kpa=vm.limits_kpa, **kwargs)


def _pole_placement(
    params: RigParams,
    vm: ValveMap,
    *,
    model: IntegratingModel | None = None,
    seed: int = 0,
    poles: Iterable[complex] = PAPER_POLES,
    observer_poles: Iterable[complex] = (),
    **kwargs: Any,
) -> Any:
    """Fixed pole placement on `model`, used as given; without one, on `identified_model(params, seed)`."""
    m = identified_model(params, seed) if model is None else model
    return PolePlacementController.from_model(
        m, tuple(poles), observer_poles=tuple(observer_poles), limits_kpa=vm.limits_kpa, **kwargs
    )


def _self_tuning(params: RigParams, vm: ValveMap, *, sample_time_s: float | None = None, **kwargs: Any) -> Any:
    """The default self-tuner at the plant's sample time (or `sample_time_s`); kwargs go to its config."""
    ts = params.sample_time if sample_time_s is None else sample_time_s
    return SelfTuningController(sample_time_s=ts, limits_kpa=vm.limits_kpa, **kwargs)


def _self_tuning_paper(params: RigParams, vm: ValveMap, **kwargs: Any) -> Any:
    """The paper's self-tuner as published; kwargs (initial estimates, ...) override its settings."""
    return SelfTuningController.paper(limits_kpa=vm.limits_kpa, **kwargs)


def _self_tuning_c(params: RigParams, vm: ValveMap, *, sample_time_s: float | None = None, **kwargs: Any) -> Any:
    """`_self_tuning` on the C99 core (`pneutune.embedded.CSelfTuningController`)."""
    from pneutune.embedded import CSelfTuningController

    ts = params.sample_time if sample_time_s is None else sample_time_s
    return CSelfTuningController(sample_time_s=ts, limits_kpa=vm.limits_kpa, **kwargs)


def _self_tuning_paper_c(params: RigParams, vm: ValveMap, **kwargs: Any) -> Any:
    """`_self_tuning_paper` on the C99 core."""
    from pneutune.embedded import CSelfTuningController

    return CSelfTuningController.paper(limits_kpa=vm.limits_kpa, **kwargs)


def _commissioned(kind: str) -> Callable[..., Any]:
    """The builder of the fixed baseline `kind` commissioned once on a twin of the plant (`commission_fixed`)."""

    def build(params: RigParams, vm: ValveMap, **kwargs: Any) -> Any:
        return commission_fixed(params, vm, kind=kind, **kwargs)

    return build


#: Every controller by name (the names of `pneutune sweep` specs, `--controller` of `simulate` and `run`).
CONTROLLERS: dict[str, ControllerEntry] = {
    "p": ControllerEntry(_p, "proportional control, Kp = 2.5 kPa/mm (Fig. 5), told the plant's true balance"),
    "pole-placement": ControllerEntry(
        _pole_placement,
        "fixed pole placement (poles 0.4 +- 0.1i) on the model identified under P control on this plant (Fig. 7)",
        identifies=True,
    ),
    "self-tuning": ControllerEntry(_self_tuning, "the default self-tuner (no plant knowledge but the sample time)"),
    "self-tuning-paper": ControllerEntry(_self_tuning_paper, "the paper's self-tuning pole placement as published"),
    "self-tuning-c": ControllerEntry(_self_tuning_c, "the default self-tuner on the C99 core (cffi)"),
    "self-tuning-paper-c": ControllerEntry(_self_tuning_paper_c, "the paper's self-tuner on the C99 core (cffi)"),
    "pid": ControllerEntry(
        _commissioned("pid"),
        "PID with gravity feed-forward, tuned once (SIMC) from a "
        "commissioning fit on this plant (the balance from the fit)",
        identifies=True,
    ),
    "pole-placement-commissioned": ControllerEntry(
        _commissioned("pole-placement"),
        "fixed pole placement with an observer pole, from a one-time commissioning fit on this plant",
        identifies=True,
    ),
}

#: Other names the docs and users use for the table's controllers (case-insensitive; "_" and "-" alike).
CONTROLLER_ALIASES = {
    "proportional": "p",
    "pole_placement": "pole-placement",
    "pp": "pole-placement",
    "str": "self-tuning",
    "self_tuning": "self-tuning",
    "self-tuning-default": "self-tuning",
    "str-paper": "self-tuning-paper",
    "paper": "self-tuning-paper",
}


def canonical_controller(name: str, choices: Iterable[str] | None = None) -> str:
    """The table name of controller `name` (a name of `CONTROLLERS` or an alias, case-insensitive, "_" = "-").

    `choices` restricts the names accepted (default: all of `CONTROLLERS`; `pneutune run` passes the ones
    it can run on a rig).  ValueError naming the choices and their aliases.
    """
    names = tuple(CONTROLLERS if choices is None else choices)
    key = str(name).strip().lower()
    for cand in (key, key.replace("_", "-")):
        if cand in names:
            return cand
        if CONTROLLER_ALIASES.get(cand) in names:
            return CONTROLLER_ALIASES[cand]
    for cand in (key, key.replace("_", "-")):
        full = CONTROLLER_ALIASES.get(cand, cand)
        if full in CONTROLLERS:  # a controller of the table this command cannot run
            raise ValueError(f"--controller {name!r}: not available here; choose {', '.join(names)}")
    aliases = {a: c for a, c in CONTROLLER_ALIASES.items() if c in names}
    match = closest(key, names) or closest(key, aliases)  # a table name first: an alias only says less
    hint = ""
    if match is not None:
        hint = f" (did you mean {match!r}" + (f" = {aliases[match]!r}" if match in aliases else "") + "?)"
    listed = ", ".join(f"{a} = {c}" for a, c in aliases.items())
    raise ValueError(f"--controller {name!r}: unknown controller{hint}; choose {', '.join(names)} (aliases: {listed})")


def build_controller(name: str, params: RigParams, valve_map: ValveMap, **kwargs: Any) -> Any:
    """The controller `name` of `CONTROLLERS` for the plant `params` with `valve_map`.

    ValueError names the choices for an unknown name; the builder's own errors (a bad keyword
    argument) pass through.
    """
    try:
        entry = CONTROLLERS[name]
    except KeyError:
        hint = did_you_mean(name, CONTROLLERS)
        raise ValueError(f"unknown controller {name!r}{hint}; choose from {', '.join(CONTROLLERS)}") from None
    return entry.build(params, valve_map, **kwargs)
