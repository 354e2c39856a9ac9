"""What `pneutune commission` is told and what it hands back: its bounds (`CommissionSettings`), the one-line fault
of a failed check (`CommissionFault`) and the outcome (`CommissionResult`).

The phases these bound are described in `pneutune.runtime.commission`'s docstring (and docs/commissioning.md);
they run in `pneutune.runtime.commission_phases`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

from pneutune.control import PAPER_KP
from pneutune.ident.friction import PASS_SPEEDS_MM_S
from pneutune.ident.models import REST_SPEED_MM_S, STICK_FRACTION
from pneutune.loop.runner import Trip


@dataclass(frozen=True)
class CommissionSettings:
    """Bounds and thresholds of the phases (`pneutune.runtime.commission`); every field has a unit."""

    test_kpa: float = 50.0  #: the movement test's set-point step (kPa gauge)
    settle_s: float = 1.0  #: time a pressure step is given to settle (s)
    follow_fraction: float = 0.5  #: a chamber follows its regulator: rises by >= this x test_kpa
    cross_fraction: float = 0.25  #: ...and the other chamber by < this x test_kpa
    ramp_kpa_s: float = 100.0  #: the lift-off ramp of one regulator's set-point (kPa/s)
    motion_mm: float = 0.5  #: a position change this large is motion (mm)
    p_max_margin_kpa: float = 20.0  #: the ramps stop this far below the supervisor's p_max_kpa (kPa)
    kp: float = PAPER_KP  #: P gain of the balance search and the identification travel (kPa/mm)
    integral_time_s: float = 1.5  #: the balance search's integral time (s): the balance moves by kp/Ti per mm per s
    kd: float = 0.15  #: the balance search's velocity feedback (kPa per mm/s): damping for the lift-off's momentum
    blend_s: float = 1.0  #: the mean chamber pressure moves to the valve map's Peq over this (s)
    hold_s: float = 4.0  #: hold at mid-stroke after the reference has arrived (s)
    balance_window_s: float = 2.0  #: the balance is the mean command over the last this of the hold (s)
    still_mm: float = 1.0  #: in the balance window the load moves less than this (mm)...
    mid_band_fraction: float = (
        0.1  #: ...and rests within this x the stroke of mid-stroke (a seal's stiction holds it off)
    )
    amplitude_mm: float = 5.0  #: first identification travel: +- this about mid-stroke (mm), the paper's
    frequency_hz: float = 0.25  #: its square wave's frequency (Hz), the paper's
    travel_s: float = 20.0  #: duration of one identification travel (s)
    min_reach_fraction: float = 0.6  #: a travel whose load moves less than this x the amplitude is repeated, larger
    max_travels: int = 3  #: identification travels at most
    stick_fraction: float = (
        STICK_FRACTION  #: a travel whose load the seal holds for more than this share of its rows is fitted
    )
    #: on the rows where it slides, with a Coulomb term (`pneutune.ident.fit_sliding_model`)
    rest_speed_mm_s: float = (
        REST_SPEED_MM_S  #: a load slower than this (or than 3 x its velocity's noise at rest) is still
    )
    max_condition: float = 1.0e4  #: refuse a fit whose scaled regressor has a larger condition number
    scale_band: tuple[float, float] = (0.2, 5.0)  #: b2 / (1000 g T^2 / balance) must lie inside (LVDT scale)
    rest_s: float = 1.0  #: the first phase: vented regulators, noise measured (s)
    end_hold_s: float = 2.0  #: the last phase holds the load at mid-stroke this long once it has arrived (s)
    friction_speeds_mm_s: tuple[float, ...] = PASS_SPEEDS_MM_S  #: the friction phase's pass speeds (mm/s)
    friction_hold_s: float = 0.5  #: its hold at each end of a pass (s): the break-free after it reads the breakaway
    friction_min_span_mm: float = 2.0  #: passes only when the soft limits leave at least this half travel (mm)

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            vals = v if isinstance(v, tuple) else (v,)
            if not all(isinstance(x, (int, float)) and math.isfinite(x) and x > 0 for x in vals):
                raise ValueError(f"commission setting {f.name} = {v!r}: must be finite and > 0")
        if not self.cross_fraction < self.follow_fraction <= 1.0:
            raise ValueError("commission settings: need cross_fraction < follow_fraction <= 1")
        if self.balance_window_s > self.hold_s:
            raise ValueError("commission settings: balance_window_s must not exceed hold_s")


class CommissionFault(Exception):
    """A check of the commissioning failed: `check` names it, the message is one line naming the fault."""

    def __init__(self, check: str, message: str) -> None:
        super().__init__(message)
        self.check = check
        self.message = message


@dataclass
class CommissionResult:
    """What a commissioning found (`session` when it finished) and how it ended."""

    session: dict | None = None  #: the session file's content (None unless finished)
    fault: CommissionFault | None = None  #: the failed check
    trip: Trip | None = None  #: the supervisor trip that ended it
    interrupted: bool = False
    samples: int = 0
    phases: list = field(default_factory=list)  #: [{name, start_s, end_s, first_row, rows}]
    checks: list = field(default_factory=list)  #: the movement test's checks with their numbers
    safe_state_written: bool = False
    device: dict = field(default_factory=dict)
    hw_watchdog: dict = field(default_factory=dict)
    wall_s: float = math.nan  #: wall-clock duration (s)

    @property
    def ok(self) -> bool:
        return self.session is not None

    def summary(self) -> dict[str, Any]:
        return {
            "samples": self.samples,
            "finished": self.ok,
            "fault": None if self.fault is None else {"check": self.fault.check, "message": self.fault.message},
            "trip": None
            if self.trip is None
            else {"check": self.trip.check, "reason": self.trip.reason, "time_s": self.trip.time_s},
            "interrupted": self.interrupted,
            "safe_state_written": self.safe_state_written,
            "phases": self.phases,
            "movement_test": self.checks,
            "device": self.device,
            "hw_watchdog": self.hw_watchdog,
            "wall_s": self.wall_s,
        }
