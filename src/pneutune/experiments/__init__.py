"""One module per figure of the paper (and per study beyond it), each citing its figure.

Each module has ``run(ctx: Context) -> ExperimentResult``; `EXPERIMENTS` lists them in
report order.  Runs shared between figures (the identification data, the sine runs)
are cached on the `Context`, so a full reproduction simulates each once.

`EXPERIMENTS` holds this room's studies, each reached by a plain import inside its entry (so
`import pneutune.experiments` stays light and tests/test_architecture.py sees every arrow); a room
above that holds a study registers it with `register_experiment` when it is imported: the sweep room's
``envelope`` (`pneutune.sweep`, which the `pneutune` command imports with every room).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any

from pneutune.experiments.base import Context, ExperimentResult

#: One experiment: its ``run``.
Experiment = Callable[[Context], ExperimentResult]


def _fig05(ctx: Context) -> ExperimentResult:
    from pneutune.experiments import fig05

    return fig05.run(ctx)


def _fig07(ctx: Context) -> ExperimentResult:
    from pneutune.experiments import fig07

    return fig07.run(ctx)


def _fig09_12(ctx: Context) -> ExperimentResult:
    from pneutune.experiments import fig09_12

    return fig09_12.run(ctx)


def _fig13_14(ctx: Context) -> ExperimentResult:
    from pneutune.experiments import fig13_14

    return fig13_14.run(ctx)


def _fig15_16(ctx: Context) -> ExperimentResult:
    from pneutune.experiments import fig15_16

    return fig15_16.run(ctx)


def _session_change(ctx: Context) -> ExperimentResult:
    from pneutune.experiments import session_change

    return session_change.run(ctx)


def _design_margin(ctx: Context) -> ExperimentResult:
    from pneutune.experiments import design_margin

    return design_margin.run(ctx)


def _controllers(ctx: Context) -> ExperimentResult:
    from pneutune.experiments import controllers

    return controllers.run(ctx)


#: Experiment name -> its run (report order); the rooms above add theirs with `register_experiment`.
EXPERIMENTS: dict[str, Experiment] = {
    "fig05": _fig05,
    "fig07": _fig07,
    "fig09_12": _fig09_12,
    "fig13_14": _fig13_14,
    "fig15_16": _fig15_16,
    "session_change": _session_change,
    "design_margin": _design_margin,
    "controllers": _controllers,
}
#: Experiments whose computation runs on worker processes: `pneutune reproduce` starts them first, in a thread.
BACKGROUND: set[str] = set()


def register_experiment(name: str, run: Experiment, *, background: bool = False) -> None:
    """Add experiment `name` (after those registered before it, in the report's order); `background`: it computes
    on worker processes, so `pneutune reproduce` starts it first. Registering a name again replaces its run."""
    EXPERIMENTS[name] = run
    if background:
        BACKGROUND.add(name)
    else:
        BACKGROUND.discard(name)


def run_experiment(name: str, ctx: Context | None = None) -> ExperimentResult:
    """Run one experiment by name (see `EXPERIMENTS`); ValueError for an unknown name."""
    if name not in EXPERIMENTS:
        raise ValueError(f"unknown experiment {name!r}; choose from {', '.join(EXPERIMENTS)}")
    return EXPERIMENTS[name](ctx or Context())


#: The names the removed shim `pneutune.experiments.baselines` held: deprecated aliases of `pneutune.factory`'s.
_DEPRECATED = ("IDENT_EXCITATION", "commission_fixed", "identification_excitation", "identify_plant")


def __getattr__(name: str) -> Any:
    """The removed `pneutune.experiments.baselines`' names, with a DeprecationWarning (import them from
    `pneutune.factory`)."""
    if name in _DEPRECATED:
        warnings.warn(
            f"pneutune.experiments.{name} (formerly pneutune.experiments.baselines.{name}) is deprecated: "
            f"import it from pneutune.factory",
            DeprecationWarning,
            stacklevel=2,
        )
        from pneutune import factory

        return getattr(factory, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "BACKGROUND",
    "EXPERIMENTS",
    "Context",
    "Experiment",
    "ExperimentResult",
    "register_experiment",
    "run_experiment",
]
