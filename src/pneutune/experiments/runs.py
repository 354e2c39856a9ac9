"""Building blocks shared by the experiments and `pneutune simulate`.

- `simulate_run`: reset a twin at mid-stroke and run a controller on a reference;
- `identify_preset`: the paper's commissioning step (Section III-B) — P control on a
  square wave, then batch least squares on eq. (11) (`pneutune.factory.identify_plant`);
- `make_controller`: a controller of `pneutune.factory.CONTROLLERS` for a cylinder preset,
  configured as in the paper.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from pneutune.control import ValveMap
from pneutune.factory import CONTROLLERS, IDENT_EXCITATION, build_controller, c_port_of, identify_plant
from pneutune.ident import IntegratingModel
from pneutune.reference import AnyReference
from pneutune.rig import RigParams, preset
from pneutune.simulation import Controller, Trace, run_closed_loop

__all__ = [
    "IDENT_EXCITATION",
    "C_PORTS",
    "POOR_GUESS",
    "Commissioned",
    "commission",
    "identify_preset",
    "make_controller",
    "plot_run",
    "poor_initial_str",
    "session_str",
    "simulate_run",
]


def simulate_run(
    params,
    controller,
    valve_map,
    reference: AnyReference,
    duration_s: float,
    *,
    seed: int = 0,
    start_mm: float | None = None,
    on_sample=None,
    delay_samples: int = 0,
    impl: str = "python",
    integrator: str | None = None,
) -> Trace:
    """A fresh twin at rest at `start_mm` (default mid-stroke) under `controller` for `duration_s`.

    `delay_samples`: transport delay of the actuation in samples (`run_closed_loop`). ``impl="c"``: the whole loop
    in C (`run_closed_loop`; the twin built with ``integrator="c"``, the C port it runs on); `integrator` picks the
    twin's integrator of the Python loop (default numba).
    """
    from pneutune.rig import Rig

    if not callable(reference):
        raise TypeError(
            f"reference must be a Reference (parse_reference('step:10')) or a function of time, "
            f"got {type(reference).__name__} {reference!r}"
        )
    rig = Rig(params, seed=seed, integrator="c" if impl == "c" else (integrator or "numba"))
    y0 = params.mid_stroke_mm if start_mm is None else start_mm
    rig.reset(position_mm=y0)
    return run_closed_loop(
        rig,
        controller,
        valve_map,
        OffsetReference(y0, reference),
        duration_s,
        on_sample=on_sample,
        delay_samples=delay_samples,
        impl=impl,
    )


class OffsetReference:
    """``y0 + reference(t)``: an absolute reference from one relative to the start; with ``values(t_array)`` when
    the reference has it (the C loop evaluates it at once, bit for bit: `pneutune.embedded.loop.references`)."""

    def __init__(self, y0_mm: float, reference: Any) -> None:
        self.y0_mm = y0_mm
        self.reference = reference

    def __call__(self, t: float) -> float:
        """The absolute reference (mm) at time `t` (s)."""
        return self.y0_mm + self.reference(t)

    def values(self, t: np.ndarray) -> np.ndarray | None:
        """The reference at every time of `t`, or None when it can only be evaluated point by point."""
        vals = getattr(self.reference, "values", None)
        v = vals(t) if vals is not None else None
        return None if v is None else self.y0_mm + v


def identify_preset(name: str, seed: int = 0, quick: bool = False) -> tuple[IntegratingModel, Trace]:
    """Commission a cylinder as the paper does: P control (Kp = 2.5) on a square wave, fit eq. (11)."""
    return _identify_cached(name, seed, quick)


@lru_cache(maxsize=8)
def _identify_cached(name: str, seed: int, quick: bool) -> tuple[IntegratingModel, Trace]:
    params = preset(name)
    amp, freq, dur = IDENT_EXCITATION[name]
    return identify_plant(
        params,
        ValveMap.for_rig(params),  # the paper's map, Peq in the choked range
        seed=seed,
        excitation=(amp, freq, dur * (0.5 if quick else 1.0)),
        balance_kpa=params.nominal_balance_kpa,
    )


@dataclass(frozen=True)
class Commissioned:
    """A cylinder as the paper commissions it: preset, valve map and the model identified under P control."""

    params: RigParams  #: the RigParams preset
    valve_map: ValveMap  #: eqs. (1)-(3), Peq in the choked range
    model: IntegratingModel  #: eq. (11) fitted to `trace`
    trace: Trace  #: the P-control identification run


def commission(name: str, seed: int = 0, quick: bool = False) -> Commissioned:
    """`preset(name)`, its valve map and `identify_preset(name)`: what every figure starts from."""
    params = preset(name)
    model, trace = identify_preset(name, seed=seed, quick=quick)
    return Commissioned(params, ValveMap.for_rig(params), model, trace)


#: The self-tuners that have a C99 port, by name: ``impl="c"`` builds the port's table entry (read from the
#: table, `ControllerEntry.c_port`; `pneutune.factory.c_port_of` reads it at each use).
C_PORTS = {name: entry.c_port for name, entry in CONTROLLERS.items() if entry.c_port}


def make_controller(
    kind: str,
    cylinder: str,
    *,
    impl: str = "python",
    seed: int = 0,
    params: RigParams | None = None,
    balance_kpa: float | None = None,
    **str_kwargs: Any,
) -> tuple[Controller, RigParams, ValveMap]:
    """(controller, params, valve_map) for a controller name of `pneutune.factory.CONTROLLERS`, configured as in
    the paper: the preset `cylinder`, its valve map ``ValveMap.for_rig(params)`` (Peq in the choked range).

    ``impl="c"`` builds a self-tuner on the C99 core (``self-tuning`` -> ``self-tuning-c``, ``self-tuning-paper``
    -> ``self-tuning-paper-c``); the other controllers have one implementation (P and pole placement: their laws
    are ported into the C loop, `pneutune.embedded.loop`).  `seed` is the noise seed of
    the identification run of the controllers that identify a model on the twin (``pole-placement``: the same
    model as `identify_preset(cylinder, seed=seed)`).  `str_kwargs` go to the builder (the self-tuners' settings,
    e.g. ``delay_samples``).

    `params` replaces the preset (another load, supply, sample time...: `pneutune simulate --mass-kg` etc.);
    its valve map is then the sweep's, ``ValveMap.for_rig(params, choked=False)`` (the choked one wherever it
    exists, so a heavy load or a low supply still gets a map).  `balance_kpa` (a rig TOML's ``[rig]
    balance_kpa``) is what the valve map's Peq and P control are given instead of the plant's M g / A1.
    """
    if params is None and balance_kpa is None:
        params = preset(cylinder)
        vm = ValveMap.for_rig(params)
    else:
        params = preset(cylinder) if params is None else params
        vm = ValveMap.for_rig(params, balance_kpa=balance_kpa, choked=False)
        if balance_kpa is not None and kind == "p":
            str_kwargs.setdefault("balance_kpa", balance_kpa)
    name = c_port_of(kind) if impl == "c" else kind
    kwargs = dict(str_kwargs)
    entry = CONTROLLERS.get(name)
    if entry is not None and entry.identifies:
        kwargs.setdefault("seed", seed)
    ctrl: Controller = build_controller(name, params, vm, **kwargs)
    return ctrl, params, vm


def plot_run(trace: Trace, path: Path, title: str) -> Path:
    """Position, reference and command of one run (for `simulate --plot`)."""
    from pneutune.report.plots import Panel, Series, save_figure

    t = trace["time_s"]
    panels = [
        Panel(
            [Series(t, trace["reference_mm"], "reference", "k--"), Series(t, trace["position_mm"], "position")],
            "position (mm)",
        ),
        Panel([Series(t, trace["u_prime_kpa"], "u' (balance included)")], "command u' (kPa)"),
    ]
    if np.isfinite(trace["balance_kpa"]).any():
        panels.append(Panel([Series(t, trace["balance_kpa"], "balance estimate")], "balance (kPa)"))
    return save_figure(Path(path), title, panels)


#: Figs. 9-12's poor initial guess: a1, b2 (mm/kPa/sample^2) and balance (kPa), far from the
#: batch values (-0.75, 0.059, 177 kPa) — the balance guess lets the load sag at first.
POOR_GUESS = (-0.3, 0.02, 100.0)


def poor_initial_str(vm: ValveMap, **kwargs):
    """The self-tuning controller of Figs. 9-12, started from `POOR_GUESS` (kwargs go to the constructor)."""
    from pneutune.control import SelfTuningController

    # By hand, not `build_controller("self-tuning-paper", ...)`: the table has no entry for a poor
    # initial guess, and its builders want the plant's RigParams, which the callers (fig09_12,
    # design_margin) do not pass.
    a1, b2, bal = POOR_GUESS
    return SelfTuningController.paper(limits_kpa=vm.limits_kpa, a1_0=a1, b2_0=b2, balance0_kpa=bal, **kwargs)


def session_str(vm: ValveMap, sample_time_s: float, *, paper: bool = False):
    """The self-tuning controller of the session-change study from no plant knowledge: the default
    (or, with `paper`, the paper's algorithm as published)."""
    from pneutune.control import SelfTuningController

    # By hand, not `build_controller("self-tuning[-paper]", ...)` (which builds the same): that wants
    # the plant's RigParams, and the caller (session_change) passes only the sample time.
    if paper:
        return SelfTuningController.paper(limits_kpa=vm.limits_kpa)
    return SelfTuningController(sample_time_s=sample_time_s, limits_kpa=vm.limits_kpa)
