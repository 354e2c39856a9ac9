"""`pneutune commission`: the session start the paper describes, on a rig or on the twin (docs/commissioning.md).

The paper's self-tuner "provides a method of obtaining correct operating parameters at
the start of a session", its fixed pole placement needs a model identified for the
session.  Industrial servo-pneumatics (Festo CMAX, Soft Stop) start a new axis the same
way: a movement test that catches wrong wiring, an identification travel, then control
with the values found.  Phases, each bounded in pressure, travel and time:

1. **rest** — the load must read at rest on its bottom stop; both regulators at 0 kPa
   (vented); the sensor noise is measured here.
2. **regulator 2 alone**, then **regulator 1 alone** — a `test_kpa` step of one
   set-point: its own transducer must follow (>= `follow_fraction` of the step) and the
   other not (< `cross_fraction`).  Catches swapped transducers, an unplugged regulator
   or a line off.  The differential stays far below any load's balance: the load stays on
   its stop (a lift here is only possible with the cylinder lines crossed: named so).
3. **lift-off** — regulator 1 ramps alone (`ramp_kpa_s`) with regulator 2 held at
   `test_kpa` until the load moves `motion_mm`: up is right; a reading below the bottom
   stop is an LVDT read reversed (the load cannot go below its stop).  If regulator 1
   reaches its limit without motion, regulator 2 ramps alone instead: a lift then means
   the cylinder lines are crossed; no motion either way means the load is blocked.
4. **balance search** — P control with a slow integral on the balance, the mean pressure
   moved from the lift-off's to the valve map's Peq over `blend_s`, the reference ramped to
   mid-stroke at the supervisor's lift-off rate and held; the balance is the mean command
   over the last `balance_window_s` of the hold (the load still).
5. **identification travel** — the paper's P control (Kp 2.5 kPa/mm) about mid-stroke with
   a square-wave reference (+-`amplitude_mm` at `frequency_hz`, inside the soft limits); a
   travel that reaches less than `min_reach_fraction` of the asked amplitude is repeated
   with the amplitude doubled, up to the soft limits (a lip seal needs +-15-25 mm to move).
   Eq. (11) is fitted (`pneutune.ident.fit_integrating_model`) with the excitation checks
   (regressor condition number, amplitude reached) and refused when implausible (b2 <= 0,
   |a1| >= 1, balance outside the valve span); ARX orders are compared by AIC.
6. **friction** — P control with the identified balance drives `FrictionExcitation`'s slow constant-speed passes
   about mid-stroke (up, down and back at each of `friction_speeds_mm_s`, 0.5 s holds at the ends), as far as the
   soft limits allow (no passes when they leave less than `friction_min_span_mm`); the seal's friction is fitted
   (`pneutune.ident.fit_friction`: Coulomb per direction, breakaway, viscous, Stribeck velocity, the pressure
   slope where the data shows it) from the pressures, plus the force channel when the rig TOML declares one,
   over the last identification travel and the passes together.  The excitation and plausibility checks
   (`excitation_problem`, `implausible_friction`) give a one-line reason; a refused fit is recorded in the
   session with its reason, not a fault (the controllers work without it).
7. **hold-mid** — P control with the identified balance brings the load back to mid-stroke along
   the lift-off ramp and holds it `end_hold_s`; the outputs are left holding that balance, and the
   session's ``end`` says where the load was.

Each phase is a law (`pneutune.loop.phases`: the two valve voltages from the sample's row) that the
loop's `Runner` drives (`PhaseRunner`): a missed read or write, an overrun and a trip behave exactly as
in a run (the safe state for a missed sample, a trip after `max_write_failures` missed writes in a
row).  Any failed check or supervisor trip drives the safe state at once — vented regulators
before a balance is known (the load settles on its stop), the balance through the valve map
after — and ends with one line naming the fault (`CommissionFault`).  Every sample goes to
the log (CSV as `pneutune run` writes it, phases in the sidecar).  The result is a
`session.json` (`SESSION_FORMAT`, `pneutune.runtime.session_file`).

The parts: `pneutune.runtime.commission_settings` (`CommissionSettings`, `CommissionFault`, `CommissionResult`),
`pneutune.runtime.commission_movement` (`MovementTest`: the steps of a phase, phases 1-3),
`pneutune.runtime.commission_phases` (`Commissioner(MovementTest)`: phases 4-7), `pneutune.runtime.commission_fit`
(the fits and the session's tables); this module assembles one as the CLI does (`prepare_commission`) and
re-exports the parts' names.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from pneutune.control import PAPER_KP as PAPER_KP
from pneutune.devices import GRAVITY_M_S2 as GRAVITY_M_S2
from pneutune.ident.friction import PASS_SPEEDS_MM_S as PASS_SPEEDS_MM_S
from pneutune.loop.clock import Clock, FakeClock
from pneutune.loop.phases import Output as Output
from pneutune.loop.phases import PhaseRunner as PhaseRunner
from pneutune.loop.phases import PhaseStopped as PhaseStopped
from pneutune.loop.phases import hold as hold
from pneutune.loop.runner import Trip as Trip
from pneutune.loop.supervisor import Supervisor as Supervisor
from pneutune.loop.supervisor import implausible_model as implausible_model
from pneutune.runtime.backends import Backend
from pneutune.runtime.commission_fit import _fit as _fit
from pneutune.runtime.commission_fit import _order_selection as _order_selection
from pneutune.runtime.commission_fit import session_valve_map as session_valve_map
from pneutune.runtime.commission_movement import _mean as _mean
from pneutune.runtime.commission_movement import _moved as _moved
from pneutune.runtime.commission_movement import _std as _std
from pneutune.runtime.commission_phases import Commissioner
from pneutune.runtime.commission_settings import CommissionFault as CommissionFault
from pneutune.runtime.commission_settings import CommissionResult as CommissionResult
from pneutune.runtime.commission_settings import CommissionSettings
from pneutune.runtime.log import RunLogger

# ---------------------------------------------------------------------- assembling one, as the CLI does


@dataclass
class CommissionSetup:
    """Everything `prepare_commission` built; `commissioner.run()` performs it."""

    commissioner: Commissioner
    backend: Backend
    params: Any
    config: Any
    meta: dict
    logger: RunLogger | None


def prepare_commission(
    *,
    backend: str = "sim",
    cylinder: str = "airpel",
    config=None,
    log_path=None,
    realtime: bool = True,
    seed: int = 0,
    faults=(),
    twin_params=None,
    start_position_mm: float = 0.0,
    settings: CommissionSettings | None = None,
    clock: Clock | None = None,
    argv=(),
) -> CommissionSetup:
    """Build the commissioning `pneutune commission` would do (see its --help).

    The rig is brought up as for a run (`pneutune.runtime.bringup.bring_up`: rig TOML, backend, faults, the
    preset with the TOML's overrides, the loop period); the safe state vents both regulators (no balance is
    known yet).  `twin_params` (sim only) is the twin's true plant, when it differs from what the rig
    TOML and the preset tell the commissioning (an unknown load: mass, supply).
    """
    from pathlib import Path

    from pneutune.runtime.bringup import bring_up, vent_volts

    up = bring_up(backend, cylinder, config, faults)
    cfg, params, period = up.config, up.params, up.period_s
    if twin_params is not None and up.hardware:
        raise ValueError("twin_params is for --backend sim (a rig-server takes --mass-kg / --supply-kpa)")
    # re-times the twin only when the period differs from the preset's
    be = up.backend(vent_volts(cfg), params=twin_params, seed=seed, start_position_mm=start_position_mm)
    clk = up.clock(realtime=realtime, clock=clock)
    settings = settings or CommissionSettings()
    meta = {
        "command": "pneutune commission",
        "argv": list(argv),
        "backend": be.describe(),
        "armed": True,
        "cylinder": cylinder,
        "sample_time_s": period,
        "params": dataclasses.asdict(params),
        "settings": dataclasses.asdict(settings),
        "faults": [f.spec() for f in up.faults],
        "seed": None if up.hardware else seed,
        "realtime": not isinstance(clk, FakeClock),
        "supervisor": dataclasses.asdict(cfg.supervisor),
        "rig_config_source": cfg.source,
        "rig_config": cfg.raw,
    }
    logger = RunLogger(Path(log_path), meta) if log_path is not None else None
    com = Commissioner(be, params, cfg, clock=clk, period_s=period, settings=settings, logger=logger)
    return CommissionSetup(com, be, params, cfg, meta, logger)
