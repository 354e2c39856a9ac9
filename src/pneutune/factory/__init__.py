"""The one table of controllers by name: what `pneutune sweep` specs, `pneutune simulate` and `pneutune run` build.

`CONTROLLERS` maps a name to a `ControllerEntry`: a builder ``(params, valve_map, **kwargs) ->
controller``, a one-line description, and what every command needs to decide about it: whether it
needs a model of the plant (`identifies` / `needs_model`), its C99 port (`c_port`) and whether it runs
inside the C loop (`c_loop`), how `pneutune run` builds it on a rig (`run`; None: not on a rig) and which
controller FMU configuration holds it (`fmu`).  `build_controller` looks a name up and builds it for one
plant; `controller_entry` looks it up (an unknown name refused in one line).  The commands read the
table at each use (`TableNames`: `RIG_CONTROLLERS`, `C_LOOP_CONTROLLERS`, `FMU_CONTROLLERS`), so adding a
controller is its module and one entry here.  `CONTROLLER_ALIASES` holds the other names the docs and
users use, and `canonical_controller` turns any of them into a name of the table.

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

from collections.abc import Callable, Iterable, Iterator, Sequence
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
from pneutune.control.baselines import fixed_controller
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
    "C_LOOP_CONTROLLERS",
    "FMU_CONTROLLERS",
    "IDENT_EXCITATION",
    "RIG_CONTROLLERS",
    "RIG_RECIPES",
    "ControllerEntry",
    "TableNames",
    "build_controller",
    "c_port_of",
    "canonical_controller",
    "controller_entry",
    "commission_fixed",
    "identification_excitation",
    "identified_model",
    "identify_plant",
    "preset_excitation",
]


#: How `pneutune run` builds an entry on a rig (`ControllerEntry.run`; `pneutune.runtime.run_controller` holds
#: the recipes): ``"plant"`` the builder on the rig's RigParams at the loop's period, handed the rig's model
#: (``model=``: --model, the session's or the paper's eqs. 5-6) when it `needs_model`; ``"p"`` Kp about the
#: configured balance; ``"pole-placement"`` the rig's model, with an observer pole when a session's model needs
#: one; ``"self-tuner"`` / ``"self-tuner-paper"`` started from the session's fit or the configured balance (the
#: default also at the loop's period and with the session's friction prior).
RIG_RECIPES = ("plant", "p", "pole-placement", "self-tuner", "self-tuner-paper")


@dataclass(frozen=True)
class ControllerEntry:
    """A controller by name: how to build it for one plant, what it is, and what the commands need to know of it."""

    build: Callable[..., Any]  #: ``(params, valve_map, **kwargs) -> controller``
    doc: str  #: one line for listings and error messages
    #: The builder identifies a model on a twin of the plant (keyword ``seed``: that run's noise seed); on a rig it
    #: is given the rig's model instead (``model=``, `needs_model`).
    identifies: bool = False
    #: The table name of its C99 port: what ``impl="c"`` builds in its place (``self-tuning`` -> ``self-tuning-c``).
    c_port: str | None = None
    #: What it builds runs inside the C loop (`pneutune.embedded.loop`: its law is ported there, issue 27).
    c_loop: bool = False
    #: How `pneutune run` builds it on a rig: one of `RIG_RECIPES`; None: not on a rig.
    run: str | None = "plant"
    #: The controller FMU configuration that holds it (`pneutune fmu export controller`: ``"default"``, ``"paper"``
    #: or ``"seal"``, its parameters ``paper`` and ``seal``), or None: no FMU holds it.
    fmu: str | None = None

    def __post_init__(self) -> None:
        if self.run is not None and self.run not in RIG_RECIPES:
            raise ValueError(f"ControllerEntry.run = {self.run!r}: choose one of {', '.join(RIG_RECIPES)} or None")

    @property
    def needs_model(self) -> bool:
        """A model of the plant is what it is designed on: identified on a twin in a simulation, the rig's on a rig."""
        return self.identifies


class TableNames(Sequence[str]):
    """The names of `CONTROLLERS` whose entry passes `keep(name, entry)`, in table order, read from the table at
    each use: a controller added to the table is in every list a command reads, with nothing else to edit."""

    def __init__(self, keep: Callable[[str, ControllerEntry], bool], what: str) -> None:
        self._keep = keep
        self.what = what  #: what the names have in common, for docs and errors

    def _names(self) -> tuple[str, ...]:
        return tuple(n for n, e in CONTROLLERS.items() if self._keep(n, e))

    def __getitem__(self, i: Any) -> Any:
        return self._names()[i]

    def __len__(self) -> int:
        return len(self._names())

    def __iter__(self) -> Iterator[str]:
        return iter(self._names())

    def __contains__(self, name: object) -> bool:
        return name in self._names()

    def __repr__(self) -> str:
        return f"TableNames({self.what}: {', '.join(self._names())})"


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


def _self_tuning_seal(params: RigParams, vm: ValveMap, *, sample_time_s: float | None = None, **kwargs: Any) -> Any:
    """`SelfTuningController.for_seal` at the plant's sample time (or `sample_time_s`); kwargs go to its config."""
    ts = params.sample_time if sample_time_s is None else sample_time_s
    return SelfTuningController.for_seal(sample_time_s=ts, limits_kpa=vm.limits_kpa, **kwargs)


def _self_tuning_paper(params: RigParams, vm: ValveMap, **kwargs: Any) -> Any:
    """The paper's self-tuner as published; kwargs (initial estimates, ...) override its settings."""
    return SelfTuningController.paper(limits_kpa=vm.limits_kpa, **kwargs)


def _self_tuning_c(params: RigParams, vm: ValveMap, *, sample_time_s: float | None = None, **kwargs: Any) -> Any:
    """`_self_tuning` on the C99 core (`pneutune.embedded.CSelfTuningController`)."""
    from pneutune.embedded import CSelfTuningController

    ts = params.sample_time if sample_time_s is None else sample_time_s
    return CSelfTuningController(sample_time_s=ts, limits_kpa=vm.limits_kpa, **kwargs)


def _self_tuning_seal_c(params: RigParams, vm: ValveMap, *, sample_time_s: float | None = None, **kwargs: Any) -> Any:
    """`_self_tuning_seal` on the C99 core (`CSelfTuningController.for_seal`, pt_str_seal_config's settings)."""
    from pneutune.embedded import CSelfTuningController

    ts = params.sample_time if sample_time_s is None else sample_time_s
    return CSelfTuningController.for_seal(sample_time_s=ts, limits_kpa=vm.limits_kpa, **kwargs)


def _self_tuning_paper_c(params: RigParams, vm: ValveMap, **kwargs: Any) -> Any:
    """`_self_tuning_paper` on the C99 core."""
    from pneutune.embedded import CSelfTuningController

    return CSelfTuningController.paper(limits_kpa=vm.limits_kpa, **kwargs)


def _commissioned(kind: str) -> Callable[..., Any]:
    """The builder of the fixed baseline `kind` commissioned once on a twin of the plant (`commission_fixed`), or
    designed on ``model=`` as given (a rig's model: on a rig the twin is not the plant)."""

    def build(params: RigParams, vm: ValveMap, *, model: IntegratingModel | None = None, **kwargs: Any) -> Any:
        if model is None:
            return commission_fixed(params, vm, kind=kind, **kwargs)
        kwargs.setdefault("sample_time_s", params.sample_time)
        return fixed_controller(model, kind, limits_kpa=vm.limits_kpa, **kwargs)

    return build


#: Every controller by name (the names of `pneutune sweep` specs, `--controller` of `simulate` and `run`).
CONTROLLERS: dict[str, ControllerEntry] = {
    "p": ControllerEntry(
        _p, "proportional control, Kp = 2.5 kPa/mm (Fig. 5), told the plant's true balance", c_loop=True, run="p"
    ),
    "pole-placement": ControllerEntry(
        _pole_placement,
        "fixed pole placement (poles 0.4 +- 0.1i) on the model identified under P control on this plant (Fig. 7)",
        identifies=True,
        c_loop=True,
        run="pole-placement",
    ),
    "self-tuning": ControllerEntry(
        _self_tuning,
        "the default self-tuner (no plant knowledge but the sample time)",
        c_port="self-tuning-c",
        run="self-tuner",
        fmu="default",
    ),
    "self-tuning-seal": ControllerEntry(
        _self_tuning_seal,
        "the default self-tuner for a sealed cylinder: fine positioning, slow tracking by pulses, the friction "
        "observed from the pressures",
        c_port="self-tuning-seal-c",
        run="self-tuner",
        fmu="seal",
    ),
    "self-tuning-paper": ControllerEntry(
        _self_tuning_paper,
        "the paper's self-tuning pole placement as published",
        c_port="self-tuning-paper-c",
        run="self-tuner-paper",
        fmu="paper",
    ),
    "self-tuning-c": ControllerEntry(
        _self_tuning_c, "the default self-tuner on the C99 core (cffi)", c_loop=True, run="self-tuner", fmu="default"
    ),
    "self-tuning-seal-c": ControllerEntry(
        _self_tuning_seal_c,
        "the sealed cylinder's self-tuner on the C99 core (cffi)",
        c_loop=True,
        run="self-tuner",
        fmu="seal",
    ),
    "self-tuning-paper-c": ControllerEntry(
        _self_tuning_paper_c,
        "the paper's self-tuner on the C99 core (cffi)",
        c_loop=True,
        run="self-tuner-paper",
        fmu="paper",
    ),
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

#: What `pneutune run` builds on a rig (an entry's `run` is not None).
RIG_CONTROLLERS = TableNames(lambda n, e: e.run is not None, "run on a rig")
#: What ``impl="c"`` runs inside the C loop, itself or as its C port (`c_port`).
C_LOOP_CONTROLLERS = TableNames(lambda n, e: CONTROLLERS[e.c_port or n].c_loop, "run inside the C loop")
#: What the controller FMU holds (an entry's `fmu` is not None).
FMU_CONTROLLERS = TableNames(lambda n, e: e.fmu is not None, "held by the controller FMU")


def controller_entry(name: str) -> ControllerEntry:
    """The entry of table name `name`; ValueError (one line, the closest name and the choices) for another name."""
    try:
        return CONTROLLERS[name]
    except KeyError:
        hint = did_you_mean(name, CONTROLLERS)
        raise ValueError(f"unknown controller {name!r}{hint}; choose from {', '.join(CONTROLLERS)}") from None


def c_port_of(name: str) -> str:
    """The table name ``impl="c"`` builds for `name`: its C99 port (`ControllerEntry.c_port`), else `name` itself."""
    return controller_entry(name).c_port or name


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
    return controller_entry(name).build(params, valve_map, **kwargs)
