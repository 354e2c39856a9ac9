"""Scripted phases on the one loop: each phase a law computing the two valve voltages from the sample's row.

A commissioning (`pneutune.runtime.commission`) is a script of phases — vented rest, a
pressure step of one regulator, a ramp until the load moves, P control to mid-stroke, an
identification square wave — whose outputs are not a controller's u' through a fixed valve
map: the movement test sets each chamber's set-point alone.  `PhaseRunner` is the loop's
`Runner` with the controller step replaced by a `Law` (``law(row) -> Output``, the row holding
this sample's reading): the deadline, the read, the supervisor's checks, the write, the log and
the overrun policy are the runner's own code, so a missed read or write (the safe state for
that sample, the watchdog's count, a trip after ``max_write_failures`` in a row), an overrun
and a trip behave in a commissioning exactly as in a run.

The script is a function of the runner, called between bring-up and wind-down (`Runner.run`);
it calls `drive(law, samples, until)` for each phase and decides from the rows what comes
next.  A sample that ends the run (a trip, an overrun under the ``trip`` policy, an operator
stop) raises `PhaseStopped`; `abort` ends it from the script (a failed check) through the safe
state with one logged row.  Until `hold_balance` gives it a valve map, the safe state is the
fixed voltages of `vent` (a load that has not been balanced is let down onto its stop).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, NamedTuple, Protocol

from pneutune.loop.backend import Backend
from pneutune.loop.clock import Clock, OverrunPolicy
from pneutune.loop.protocols import LoopSupervisor, RowSink, Trip
from pneutune.loop.runner import Runner, RunResult
from pneutune.loop.shaping import ReferenceShaper
from pneutune.measurement import Measurement


class Output(NamedTuple):
    """What a law asks for this sample: the two regulator voltages, and what the row logs beside them."""

    u1_volts: float  #: regulator 1 (cap side) command (V)
    u2_volts: float  #: regulator 2 (rod side) command (V)
    u_prime_kpa: float = math.nan  #: the differential command (kPa); NaN: computed from the volts (`u_prime_of`)
    reference_mm: float = math.nan  #: the position the law steers to (mm), if any
    balance_kpa: float = math.nan  #: the balance the law holds (kPa), if any


class Law(Protocol):
    """A phase's control law: this sample's outputs from its row (``position_mm``, ``p1_kpa``... read)."""

    def __call__(self, row: dict[str, Any]) -> Output:  # pragma: no cover - protocol
        """The outputs for this sample."""
        ...


def hold(u1_volts: float, u2_volts: float) -> Law:
    """The law of a phase that holds two fixed voltages."""
    out = Output(float(u1_volts), float(u2_volts))

    def law(row: dict[str, Any]) -> Output:
        return out

    return law


class PhaseStopped(Exception):
    """A sample ended the run (supervisor trip, overrun policy, operator stop): `trip` says why."""

    def __init__(self, trip: Trip | None) -> None:
        super().__init__(trip.reason if trip is not None else "stopped")
        self.trip = trip


class PhaseRunner(Runner):
    """The loop's `Runner` driving a script of phases (module docstring).

    Parameters
    ----------
    backend, supervisor, clock, logger:
        As for `Runner`; the log is not closed here (the script's owner closes it with its own outcome).
    valve_map:
        The valve map the safe balance goes through once `hold_balance` is called (it may give another).
    script:
        ``script(runner)``: the phases; called once the backend is configured, activated and the clock started.
    u_prime_of:
        ``(u1_volts, u2_volts) -> u'`` (kPa): what a row logs as the command of a law that gives only volts.
    """

    def __init__(
        self,
        backend: Backend,
        valve_map: Any,
        supervisor: LoopSupervisor,
        script: Callable[[PhaseRunner], None],
        *,
        period_s: float,
        u_prime_of: Callable[[float, float], float],
        clock: Clock | None = None,
        overrun_policy: OverrunPolicy | str = OverrunPolicy.warn,
        max_overruns: int = 0,
        logger: RowSink | None = None,
        on_sample: Callable[[dict[str, Any]], None] | None = None,
        freeze_gc: bool = True,
    ) -> None:
        super().__init__(
            backend,
            _NoController(),
            valve_map,
            supervisor,
            _no_reference,
            duration_s=period_s,  # unused: the script decides how long each phase runs
            period_s=period_s,
            clock=clock,
            overrun_policy=overrun_policy,
            max_overruns=max_overruns,
            logger=logger,
            on_sample=on_sample,
            reference_origin_mm=0.0,
            freeze_gc=freeze_gc,
        )
        self.script = script
        self.u_prime_of = u_prime_of
        self._vent: tuple[float, float] | None = None  #: the fixed safe voltages before a balance is known
        self._law: Law | None = None
        self._out = (math.nan, math.nan)
        self._t0 = 0.0
        self._shaper: ReferenceShaper | None = None
        self._result = RunResult()

    # ------------------------------------------------------------------ the safe state

    def vent(self, u1_volts: float, u2_volts: float) -> None:
        """From now on the safe state is these fixed voltages (vented regulators: the load settles on its stop)."""
        self._vent = (float(u1_volts), float(u2_volts))
        self.backend.set_safe_volts(*self._vent)

    def hold_balance(self, valve_map: Any) -> None:
        """From now on the safe state is the supervisor's safe balance through `valve_map`, followed every sample."""
        self._vent = None
        self.valve_map = valve_map
        self._safe_balance_set = math.nan
        self._follow_safe_balance()

    def _follow_safe_balance(self) -> None:
        if self._vent is None:
            super()._follow_safe_balance()

    def _safe_u(self, row: dict[str, Any]) -> None:
        """A row holding the safe state logs the differential of the safe voltages (the vent's, not a balance)."""
        if self._vent is not None and math.isfinite(row.get("u1_volts", math.nan)):
            row["u_prime_kpa"] = self.u_prime_of(row["u1_volts"], row["u2_volts"])

    def _safe_row(self, row: dict[str, Any], trip: Trip) -> None:
        super()._safe_row(row, trip)
        self._safe_u(row)

    def _hold_safe(self, row: dict[str, Any]) -> None:
        super()._hold_safe(row)
        self._safe_u(row)

    def _missed_write(self, row: dict[str, Any]) -> None:
        super()._missed_write(row)
        self._safe_u(row)

    # ------------------------------------------------------------------ one sample: the law in place of the controller

    def _update(
        self, m: Measurement, r_raw: float, t: float, row: dict[str, Any], shaper: ReferenceShaper
    ) -> tuple[float, Trip | None]:
        """The law's outputs for this sample; a non-finite one trips (check ``command``) as a controller's does."""
        assert self._law is not None  # drive() set it
        out = self._law(row)
        v1, v2 = float(out.u1_volts), float(out.u2_volts)
        u = float(out.u_prime_kpa) if math.isfinite(out.u_prime_kpa) else self.u_prime_of(v1, v2)
        if not (math.isfinite(v1) and math.isfinite(v2)):
            u = math.nan
        row.update(reference_mm=out.reference_mm, balance_kpa=out.balance_kpa)
        trip = self.supervisor.check_output(u, None, t)  # a law has no estimate
        if trip is not None:
            return math.nan, trip
        row["u_prime_kpa"] = u
        self._out = (v1, v2)
        return u, None

    def _volts(self, u: float) -> tuple[float, float]:
        return self._out

    # ------------------------------------------------------------------ the script

    def _loop(self, result: RunResult) -> None:
        """Start the clock and the watchdog, then the script (in place of the runner's fixed-length loop)."""
        self._result = result
        self._shaper = self._reference_shaper()
        self._t0 = self.scheduler.start()
        self.supervisor.start(self._t0)
        self.script(self)

    def _wind_down(self, result: RunResult) -> None:
        """The runner's wind-down (safe state, deactivate, release) without closing the log."""
        logger, self.logger = self.logger, None
        try:
            super()._wind_down(result)
        finally:
            self.logger = logger

    @property
    def samples(self) -> int:
        """Rows logged so far."""
        return self._result.samples

    @property
    def last_time_s(self) -> float:
        """Run time of the last logged row (s; 0 before the first)."""
        return float(self._result.last.get("time_s", 0.0))

    @property
    def last_position_mm(self) -> float:
        """The position of the last logged row (mm; NaN when it read none)."""
        return float(self._result.last.get("position_mm", math.nan))

    def drive(
        self, law: Law, samples: int, until: Callable[[dict[str, Any]], bool] | None = None
    ) -> list[dict[str, Any]]:
        """Run `law` for up to `samples` samples, stopping after the first row for which `until(row)` holds.

        Returns the rows logged; raises `PhaseStopped` when a sample ended the run (its row logged, the safe
        state driven in it).  A sample whose read failed does not call the law (the runner holds the safe state).
        """
        assert self._shaper is not None, "drive() is called from the script"
        self._law = law
        rows: list[dict[str, Any]] = []
        for _ in range(max(0, int(samples))):
            go = self._sample(self.scheduler.wait(), self._t0, self._shaper, self._result)
            row = self._result.last
            rows.append(row)
            if not go:
                raise PhaseStopped(self.supervisor.trip)
            if until is not None and until(row):
                break
        return rows

    def abort(self, reason: str) -> bool:
        """End the run from the script (a failed check): the safe state now and a row logging `reason` one period
        after the last; True if the safe state was written."""
        be = self.backend
        written = be.safe_state()
        self._result.safe_state_written = self._result.safe_state_written or written
        v1, v2 = be.safe_volts
        row = {
            "time_s": self.last_time_s + self.scheduler.period_s if self._result.samples else 0.0,
            "armed": True,
            "safe_balance_kpa": self.supervisor.safe_balance_kpa,
            "u1_volts": v1,
            "u2_volts": v2,
            "u_prime_kpa": self.supervisor.safe_balance_kpa,
            "supervisor_state": "tripped",
            "trip_reason": reason,
        }
        self._safe_u(row)
        self._emit(row, self._result)
        return written


class _NoController:
    """The controller slot of a `PhaseRunner`: never stepped (the law computes the outputs)."""

    def step(self, reference_mm: float, position_mm: float) -> float:  # pragma: no cover - never called
        raise AssertionError("a PhaseRunner's law computes the outputs")


def _no_reference(t: float) -> float:
    """The reference slot of a `PhaseRunner`: each law has its own."""
    return 0.0
