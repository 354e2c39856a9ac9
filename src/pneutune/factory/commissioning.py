"""Commissioning on a twin of the plant: what the controllers that need a model of the plant build on.

The paper's identification (Section III-B): P control with Kp = 2.5 kPa/mm on a square wave
about mid-stroke, then batch least squares on eq. (11).  `identify_plant` runs it on a twin
of a `RigParams`; `identified_model` is the cached model the table's ``pole-placement``
designs on; `commission_fixed` designs the fixed baselines (`pneutune.control.baselines`)
on its fit: the industrial "identify once, then fixed gains".

The balance of a commissioned design comes from the fit, Bp = -d / b2 (eq. 12): the
one-time balance calibration.  The P controller that drives the excitation needs a balance
of its own to keep the load near mid-stroke (by default the plant's M g / A1); the fit does
not inherit it: a wrong guess only offsets the excitation (1 mm per 2.5 kPa under
Kp = 2.5) and the fitted balance is still the plant's.

On a real rig the twin is not the plant: the runtime gives the table's builders a model
(a session file, a fitted log, the paper's) instead of commissioning here.  This module
imports no experiment: `pneutune.experiments.runs` re-exports its names (and `pneutune.experiments` the removed
`pneutune.experiments.baselines`' as deprecated aliases).
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

from pneutune.control import PAPER_KP, ProportionalController, ValveMap
from pneutune.control.baselines import FIXED_KINDS, fixed_controller
from pneutune.ident import IntegratingModel, fit_integrating_model
from pneutune.reference import Reference
from pneutune.rig import Rig, RigParams
from pneutune.simulation import Trace, c_loop_available, run_closed_loop

#: Identification excitation per cylinder (square-wave amplitude mm, frequency Hz, duration s).
#: The lip seal needs a larger one to break free of its seal friction: +-5 mm under
#: Kp = 2.5 gives ~6 N of drive, below its breakaway force.
IDENT_EXCITATION = {"airpel": (5.0, 0.25, 24.0), "lip-seal": (20.0, 0.25, 24.0)}

Excitation = tuple[float, float, float]


def preset_excitation(params: RigParams) -> Excitation:
    """`IDENT_EXCITATION` by the preset's name; a `RigParams` of another name gets the lip seal's when
    it has stiction (a +-5 mm wave cannot break a seal free, physics notes), else the Airpel's."""
    if params.name in IDENT_EXCITATION:
        return IDENT_EXCITATION[params.name]
    return IDENT_EXCITATION["lip-seal" if params.stiction else "airpel"]


def identification_excitation(params: RigParams) -> Excitation:
    """(amplitude mm, frequency Hz, duration s) of the commissioning square wave of the fixed
    baselines for `params`: `preset_excitation`, the amplitude capped to a quarter of the
    stroke so the wave stays off the end stops."""
    amp, freq, dur = preset_excitation(params)
    return min(amp, 0.25 * params.stroke_mm), freq, dur


def identify_plant(
    params: RigParams,
    valve_map: ValveMap | None = None,
    *,
    seed: int = 0,
    excitation: Excitation | None = None,
    balance_kpa: float | None = None,
    kp: float = PAPER_KP,
    position_mm: float | None = None,
) -> tuple[IntegratingModel, Trace]:
    """The commissioning experiment on a twin of `params`: P control (Kp = 2.5), square wave, fit of eq. (11).

    Parameters
    ----------
    params:
        The plant (`RigParams`).
    valve_map:
        The valve map of the run; default ``ValveMap.for_rig(params, choked=False)``.
    seed:
        Sensor-noise seed of the twin.
    excitation:
        (amplitude mm, frequency Hz, duration s) of the square wave about mid-stroke (after
        `Reference`'s 1 s delay); default `identification_excitation`.
    balance_kpa:
        The excitation P controller's balance (kPa); default ``params.nominal_balance_kpa``.
        Not passed on to the model: its balance is fitted.
    kp:
        The excitation P controller's gain (kPa/mm); default the paper's 2.5.
    position_mm:
        The position the square wave is about (mm); default mid-stroke.

    Returns the model fitted to the logged, clipped command u' and the trace of the run.
    """
    vm = ValveMap.for_rig(params, choked=False) if valve_map is None else valve_map
    amp, freq, dur = identification_excitation(params) if excitation is None else excitation
    bal = params.nominal_balance_kpa if balance_kpa is None else balance_kpa
    # the whole loop in C where it is built (issue 27): the Python loop's run on the C twin bit for bit (and the
    # numba twin's: they round alike), at a third of the cost
    impl = "c" if c_loop_available() else "python"
    rig = Rig(params, seed=seed, integrator="c" if impl == "c" else "numba")
    y0 = params.mid_stroke_mm if position_mm is None else position_mm
    rig.reset(position_mm=y0)
    ref = Reference("square", amp, freq)
    ctrl = ProportionalController(kp, balance_kpa=bal, limits_kpa=vm.limits_kpa)
    trace = run_closed_loop(rig, ctrl, vm, lambda t: y0 + ref(t), dur, impl=impl)
    model = fit_integrating_model(trace["position_mm"], trace["u_prime_kpa"], sample_time=params.sample_time)
    return model, trace


def identified_model(params: RigParams, seed: int = 0) -> IntegratingModel:
    """The paper's commissioning (Sec. III-B) on *this* plant: P control (Kp = 2.5, told the true
    balance) on the `preset_excitation` square wave about mid-stroke (not capped to the stroke),
    then batch least squares on eq. (11): what the table's ``pole-placement`` designs on.

    The valve map is ``ValveMap.for_rig(params, choked=False)``, so heavy loads and low supplies
    can be commissioned too (for the presets it is the choked map the figures use: the same
    numbers as `pneutune.experiments.runs.identify_preset`).  Cached per (params, seed):
    `RigParams` is frozen and hashable.
    """
    return _identified(params, int(seed))


@lru_cache(maxsize=64)
def _identified(params: RigParams, seed: int) -> IntegratingModel:
    return identify_plant(params, seed=seed, excitation=preset_excitation(params))[0]


def commission_fixed(
    params: RigParams,
    valve_map: ValveMap | None = None,
    *,
    kind: str = "pid",
    seed: int = 0,
    excitation: Excitation | None = None,
    ident_balance_kpa: float | None = None,
    **design_kwargs: Any,
) -> Any:
    """Commission `params` once and return the fixed controller of `kind` ("pid" or "pole-placement").

    Runs `identify_plant` on a twin of `params`, then `fixed_controller(model, kind, ...)`
    with the plant's sample time and the valve map's limits; the controller's balance is
    the fitted one.

    Parameters
    ----------
    params:
        The plant (`RigParams`).
    valve_map:
        The valve map the controller will run with (its ``limits_kpa`` become the
        controller's); default ``ValveMap.for_rig(params, choked=False)``.
    kind:
        ``"pid"`` (SIMC, `PIDController.from_model`) or ``"pole-placement"`` (paper poles,
        observer pole 0.7); `pneutune.control.baselines` documents both.
    seed:
        Sensor-noise seed of the identification run.
    excitation, ident_balance_kpa:
        Passed to `identify_plant` (``excitation``, ``balance_kpa``).
    **design_kwargs:
        Further arguments of the design (e.g. ``observer_poles``, ``closed_loop_time_s``).
    """
    if kind not in FIXED_KINDS:
        raise ValueError(f"kind must be one of {', '.join(FIXED_KINDS)}, got {kind!r}")
    vm = ValveMap.for_rig(params, choked=False) if valve_map is None else valve_map
    model, _ = identify_plant(params, vm, seed=seed, excitation=excitation, balance_kpa=ident_balance_kpa)
    design_kwargs.setdefault("sample_time_s", params.sample_time)
    return fixed_controller(model, kind, limits_kpa=vm.limits_kpa, **design_kwargs)
