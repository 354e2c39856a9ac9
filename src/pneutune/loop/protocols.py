"""What the loop needs of the parts it connects: a controller, a row sink, a supervisor — and the trip that ends a run.

`LoopSupervisor` is crossed twice per sample (`pneutune.loop.runner`): ``check_input`` on what was read (the
read's liveness, the sensor checks, the operator's stop, the reference the controller is about to get) and
``check_output`` on what the controller returned (the command, the estimator's sanity).  The watchdog's
``io_failed`` / ``io_ok`` hear of failed exchanges and accepted writes, ``force_trip`` of an overrun.
`pneutune.runtime.Supervisor` is the rig's; `Unsupervised` a simulation's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

from pneutune.measurement import Measurement

#: (a1, b2, balance_kpa) of eq. (11), as a self-tuner's ``estimate`` gives it.
Estimate = tuple[float, float, float]
#: The check name and reason of a trip the operator asked for (the dashboard's stop button).
OPERATOR_STOP = ("operator-stop", "operator-stop (dashboard)")


@dataclass(frozen=True)
class Trip:
    """Why a run stopped: the check that failed, a one-line reason, when (s since start)."""

    #: watchdog | sensor-nan | sensor-range | sensor-stuck | stroke | pressure | supply | command | estimator |
    #: overrun | interrupt | operator-stop
    check: str
    reason: str  #: human-readable, one line, with the numbers
    time_s: float  #: run time of the sample that tripped (s)


class Controller(Protocol):
    """What the loop needs of a controller (every controller of `pneutune.control` qualifies).

    Optional attributes the loop uses when present: ``estimate`` ``(a1, b2, balance_kpa)``
    (logged and checked by the supervisor), ``rejected_designs`` (cumulative count, logged),
    ``mark_gap()`` (told when a sample brought no usable measurement), and (issue 21):

    - ``start(measurement)``: called once with the first `Measurement` read (position, both chamber
      pressures, force), before the first ``step`` — a controller starts from what the rig holds now; not
      called for a load that starts on an end stop (the supervisor's lift-off: the stop carries part of it);
    - ``preview_samples`` (int) and ``preview(reference_ahead_mm)``: with ``preview_samples`` = N > 0, each
      sample before ``step`` the loop passes the reference of the next N samples (a tuple, element i at
      t + (i + 1) Ts), shaped as the reference itself is (the same origin, kept inside the soft limits);
      none while the load lifts off an end stop;
    - ``observe(measurement)`` (issue 22): each stepped sample, before ``preview`` and ``step``, that sample's
      whole `Measurement` (the pressures too: `pneutune.control.fine_positioning` fits the seal's friction on
      them); the Python loop only (the C loop does not call it).
    """

    def step(self, reference_mm: float, position_mm: float) -> float:  # pragma: no cover - protocol
        """The differential command u' (kPa, balance included) for this sample."""
        ...


class RowSink(Protocol):
    """Where the loop logs its rows: a `RunLogger` (CSV + sidecar) or a simulation's trace recorder."""

    def write(self, row: dict[str, Any]) -> None:  # pragma: no cover - protocol
        """Take one sample's row."""
        ...

    def close(self, outcome: dict[str, Any] | None = None) -> None:  # pragma: no cover - protocol
        """The run ended with `outcome` (`RunResult.summary`)."""
        ...


class ReferenceLimits(Protocol):
    """What the loop reads of a supervisor's configuration."""

    @property
    def reference_margin_mm(self) -> float:  # pragma: no cover - protocol
        """How far inside the soft stroke limits the reference is kept (mm)."""
        ...

    @property
    def liftoff_rate_mm_s(self) -> float:  # pragma: no cover - protocol
        """The lift-off ramp's rate (mm/s)."""
        ...


class LoopSupervisor(Protocol):
    """What the loop needs of a supervisor: `pneutune.runtime.Supervisor` on a rig, `Unsupervised` in simulation."""

    safe_balance_kpa: float
    trip: Trip | None
    io_misses: int
    liftoff_done_s: float
    stroke_min_mm: float
    stroke_max_mm: float

    @property
    def config(self) -> ReferenceLimits:  # pragma: no cover - protocol
        """The thresholds (the loop reads the reference limits)."""
        ...

    @property
    def tripped(self) -> bool:  # pragma: no cover - protocol
        """True once a trip has latched."""
        ...

    @property
    def lifting_off(self) -> bool:  # pragma: no cover - protocol
        """True while a load that started on an end stop has not yet been inside the soft limits."""
        ...

    def start(self, now_s: float) -> None:  # pragma: no cover - protocol
        """Arm the watchdog at clock time `now_s`."""

    def check_input(
        self,
        m: Measurement,
        reference_mm: float,
        time_s: float,
        *,
        read_at_s: float | None = None,
        stop_requested: bool = False,
    ) -> Trip | None:  # pragma: no cover - protocol
        """A good read (at clock time `read_at_s`, for the watchdog), the checks on the reading, the operator's
        stop, and the reference (mm, before the soft limits and the lift-off ramp) — in that order."""

    def check_output(
        self, u_prime_kpa: float, estimate: Estimate | None, time_s: float
    ) -> Trip | None:  # pragma: no cover - protocol
        """The controller's command (kPa, before clipping), then its estimate (a1, b2, balance_kpa) if it has one."""

    def io_ok(self, now_s: float, kind: str = "read") -> None:  # pragma: no cover - protocol
        """A good exchange (the loop reports accepted writes; ``check_input`` takes the reads)."""

    def io_failed(
        self, error: BaseException, now_s: float, time_s: float, kind: str = "read"
    ) -> Trip | None:  # pragma: no cover - protocol
        """A failed exchange: a trip once the watchdog runs out."""

    def force_trip(self, check: str, reason: str, time_s: float) -> Trip:  # pragma: no cover - protocol
        """Latch a trip found outside the supervisor (an overrun, an operator's stop during an I/O miss)."""
        ...


@dataclass(frozen=True)
class _FreeLimits:
    """The reference limits of an unsupervised run: none; the ramp of an approach at `liftoff_rate_mm_s` (none at
    the default, infinite: the ramp meets the reference at once)."""

    reference_margin_mm: float = 0.0
    liftoff_rate_mm_s: float = math.inf


class Unsupervised:
    """The supervisor of a simulation: no check, no trip, no limit on the reference, no lift-off ramp.

    A research run must be free to do what a rig's supervisor forbids — the paper's algorithm
    overshoots into the end stops in Fig. 9 — and the twin has no failing I/O to watch.  It has
    the attributes the loop reads of a `Supervisor`; only `force_trip` (an overrun under the
    ``trip`` policy) and an operator's stop can end its run.  ``check_input`` and ``check_output``
    are made of the per-check hooks (`check_measurement`, `check_reference`, `check_command`,
    `check_estimate`), so a subclass that adds one check overrides that hook alone.
    """

    stroke_min_mm = -math.inf
    stroke_max_mm = math.inf
    lifting_off = False
    io_misses = 0
    liftoff_done_s = math.nan

    def __init__(self, safe_balance_kpa: float = 0.0, approach_mm_s: float = math.inf) -> None:
        #: `approach_mm_s`: the rate of a `Runner`'s approach (``approach``), as a rig's supervisor lifts off
        self.config = _FreeLimits(liftoff_rate_mm_s=float(approach_mm_s))
        self.safe_balance_kpa = float(safe_balance_kpa)  #: what a safe state would hold (kPa)
        self.trip: Trip | None = None

    @property
    def tripped(self) -> bool:
        """True after `force_trip`."""
        return self.trip is not None

    def force_trip(self, check: str, reason: str, time_s: float) -> Trip:
        """Latch a trip found outside the supervisor (an overrun)."""
        if self.trip is None:
            self.trip = Trip(check, reason, time_s)
        return self.trip

    def start(self, now_s: float) -> None:
        """Nothing to arm."""

    def check_input(
        self,
        m: Measurement,
        reference_mm: float,
        time_s: float,
        *,
        read_at_s: float | None = None,
        stop_requested: bool = False,
    ) -> Trip | None:
        """The hooks in the rig's order: the reading, the operator's stop, the reference (none checks anything)."""
        if read_at_s is not None:
            self.io_ok(read_at_s, "read")
        return (
            self.check_measurement(m, time_s)
            or (self.force_trip(*OPERATOR_STOP, time_s) if stop_requested else None)
            or self.check_reference(reference_mm, time_s)
        )

    def check_output(self, u_prime_kpa: float, estimate: Estimate | None, time_s: float) -> Trip | None:
        """The hooks in the rig's order: the command, then the estimate (none checks anything)."""
        trip = self.check_command(u_prime_kpa, time_s)
        if trip is None and estimate is not None:
            trip = self.check_estimate(*estimate, time_s)
        return trip

    def io_ok(self, now_s: float, kind: str = "read") -> None:
        """Nothing to watch."""

    def io_failed(self, error: BaseException, now_s: float, time_s: float, kind: str = "read") -> Trip | None:
        """A failed exchange in a simulation is a bug: it ends the run at once."""
        return self.force_trip("watchdog", f"{kind} failed: {error}", time_s)

    def check_measurement(self, m: Measurement, time_s: float) -> Trip | None:
        """No check (the hook of `check_input`)."""
        return None

    def check_reference(self, reference_mm: float, time_s: float) -> Trip | None:
        """No check: a non-finite reference is the controller's to refuse (the hook of `check_input`)."""
        return None

    def check_command(self, u_prime_kpa: float, time_s: float) -> Trip | None:
        """No check: the valve map clips what the controller returns (the hook of `check_output`)."""
        return None

    def check_estimate(self, a1: float, b2: float, balance_kpa: float, time_s: float) -> Trip | None:
        """No check (the hook of `check_output`)."""
        return None
