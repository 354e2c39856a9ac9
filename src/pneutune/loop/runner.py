"""The one closed loop: any controller on any backend, supervised and logged — on a rig and in simulation.

One sample (ros2_control's read -> update -> write, with the supervisor crossed twice):

1. wait for the absolute deadline (`DeadlineScheduler`);
2. **read**: ``backend.read()``; an I/O failure goes to the watchdog until it trips: meanwhile
   each such sample drives the safe balance, is logged as ``io-miss`` and tells the
   controller (``mark_gap``, when it has one) that it saw no measurement;
3. **check_input**: the supervisor's checks on the reading, the operator's stop and the reference
   (``origin + reference(t)``, `pneutune.loop.shaping`);
4. **step**: the reference kept inside the soft limits (and ramped for a load lifting off an end stop),
   the controller's ``step(reference_mm, position_mm) -> u'`` (kPa);
5. **check_output**: the command (before clipping) and the estimator's sanity when the controller has an
   ``estimate``; u' clipped to the valve span;
6. **map** and **write**: the valve map turns u' into the two regulator voltages; written if armed;
   the safe voltages follow the supervisor's validated balance;
7. **log**: the row is logged; an overrun is counted and handled by the policy.

A trip at step 2-6 or 7 drives ``backend.safe_state()`` in that same sample, logs the
row with the reason and ends the run.  Whatever ends the run (duration, trip, Ctrl-C,
an exception), the backend is deactivated through the safe state and cleaned up.

`pneutune.simulation.run_closed_loop` is this same loop with the twin behind a
`TwinBackend`, a `FakeClock`, `Unsupervised` (no checks: a research run may hit the stops)
and a fixed reference origin of 0 mm: a simulated run and a rig run share every step from
the controller's call to the logged row.  The protocols (`Controller`, `RowSink`, `LoopSupervisor`,
`Unsupervised`, `Trip`) live in `pneutune.loop.protocols`, the reference shaping in `pneutune.loop.shaping`;
both are re-exported here.
"""

from __future__ import annotations

import gc
import math
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from pneutune.loop.approach import MIN_APPROACH_MM, Approach, held_half_mean
from pneutune.loop.backend import Backend, BackendIOError, LifecycleState
from pneutune.loop.clock import Clock, DeadlineScheduler, MonotonicClock, OverrunPolicy, Tick
from pneutune.loop.columns import MEASUREMENT_COLUMNS
from pneutune.loop.protocols import (
    OPERATOR_STOP,
    Controller,
    Estimate,
    LoopSupervisor,
    ReferenceLimits,
    RowSink,
    Trip,
    Unsupervised,
)
from pneutune.loop.shaping import ReferenceShaper
from pneutune.measurement import Measurement

__all__ = [
    "MIN_APPROACH_MM",
    "Controller",
    "Estimate",
    "LoopSupervisor",
    "ReferenceLimits",
    "ReferenceShaper",
    "RowSink",
    "RunInterrupted",
    "RunResult",
    "Runner",
    "Trip",
    "Unsupervised",
    "log_measurement",
    "new_row",
    "overrun_trip",
    "read_row",
]

#: The old private name of `ReferenceShaper` (kept for callers that imported it from here).
_ReferenceShaper = ReferenceShaper


def new_row(tick: Tick, t0: float, *, armed: bool, safe_balance_kpa: float) -> dict[str, Any]:
    """A sample's row as it starts: its times from `tick` (s since the start `t0`), the arming, the safe balance."""
    return {
        "time_s": tick.deadline_s - t0,
        "wake_time_s": tick.wake_s - t0,
        "wake_latency_s": tick.wake_latency_s,
        "period_error_s": tick.period_error_s,
        "armed": armed,
        "safe_balance_kpa": safe_balance_kpa,
        "trip_reason": "",
    }


def log_measurement(row: dict[str, Any], m: Measurement, io_read_s: float) -> None:
    """A reading into a sample's row: its eight sensor columns (`MEASUREMENT_COLUMNS`) and the read's duration."""
    for name in MEASUREMENT_COLUMNS:
        row[name] = getattr(m, name)
    row["io_read_s"] = io_read_s


def read_row(
    backend: Backend, supervisor: Any, clock: Clock, row: dict[str, Any], t: float
) -> tuple[Measurement | None, Trip | None]:
    """Read one sample into `row` and check the reading: (the reading or None after an I/O failure, the trip or None).

    Deprecated: the `Runner` reads and calls ``supervisor.check_input`` (which also checks the reference); this
    is kept for outside callers.  A good read feeds the watchdog and goes through the measurement checks
    (``supervisor.check_measurement``); a failed one goes to the watchdog, which tolerates it (no trip) until
    its timeout.
    """
    try:
        m = backend.read()
    except BackendIOError as exc:
        row["io_read_s"] = backend.last_read_s
        return None, supervisor.io_failed(exc, clock.now(), t, "read")
    supervisor.io_ok(clock.now(), "read")
    log_measurement(row, m, backend.last_read_s)
    return m, supervisor.check_measurement(m, t)


def overrun_trip(
    scheduler: DeadlineScheduler, supervisor: LoopSupervisor, max_overruns: int, tick: Tick, time_s: float
) -> Trip | None:
    """After `scheduler.finish(tick)` found an overrun: the trip its policy asks for (``trip``, or the
    `max_overruns`-th overrun; 0 = no limit), latched on `supervisor`; None to go on."""
    if supervisor.tripped:
        return None
    policy_trip = scheduler.policy is OverrunPolicy.trip
    if not (policy_trip or (max_overruns and scheduler.overruns >= max_overruns)):
        return None
    why = "policy trip" if policy_trip else f"limit {max_overruns}"
    late_ms = (scheduler.clock.now() - scheduler.deadline(tick.index + 1)) * 1e3
    return supervisor.force_trip(
        "overrun",
        f"sample overran its deadline by {late_ms:.2f} ms (overrun {scheduler.overruns}, {why})",
        time_s,
    )


class RunInterrupted(Exception):
    """Raised inside the loop by a SIGTERM handler (SIGINT raises KeyboardInterrupt)."""


@dataclass
class RunResult:
    """How a run ended."""

    samples: int = 0  #: rows logged
    overruns: int = 0  #: samples that finished after the next deadline
    skipped: int = 0  #: deadlines dropped by the skip policy
    io_misses: int = 0  #: failed exchanges tolerated by the watchdog
    trip: Trip | None = None  #: why the supervisor stopped the run (None: it completed)
    interrupted: bool = False  #: stopped by SIGINT / SIGTERM
    armed: bool = True  #: commands were written to the outputs
    start_position_mm: float = math.nan  #: the position the reference is relative to (mm)
    last: dict[str, Any] = field(default_factory=dict)  #: the last logged row
    safe_state_written: bool = False  #: the final safe state reached the outputs
    error: str | None = None  #: an exception that ended the run (it is re-raised)
    #: what the backend's device check read (T-series identity, AIN settings)
    device: dict[str, Any] = field(default_factory=dict)
    hw_watchdog: dict[str, Any] = field(default_factory=dict)  #: the DAQ's own watchdog as armed and disarmed
    liftoff_s: float = math.nan  #: run time the load first read inside the soft limits (s)

    @property
    def ok(self) -> bool:
        """True when the run completed its duration without trip or interrupt."""
        return self.trip is None and not self.interrupted

    def summary(self) -> dict[str, Any]:
        """JSON-friendly outcome for the log sidecar."""
        out = {
            "samples": self.samples,
            "overruns": self.overruns,
            "skipped": self.skipped,
            "io_misses": self.io_misses,
            "interrupted": self.interrupted,
            "armed": self.armed,
            "start_position_mm": self.start_position_mm,
            "safe_state_written": self.safe_state_written,
            "error": self.error,
            "device": self.device,
            "hw_watchdog": self.hw_watchdog,
            "liftoff_s": self.liftoff_s,
            "trip": None
            if self.trip is None
            else {"check": self.trip.check, "reason": self.trip.reason, "time_s": self.trip.time_s},
        }
        for k in ("a1", "b2", "balance_kpa", "position_mm", "reference_mm"):
            if k in self.last:
                out[f"final_{k}"] = self.last[k]
        return out


class Runner:
    """Runs `controller` on `backend` for `duration_s` at `period_s` (see the module docstring).

    Parameters
    ----------
    backend:
        An unconfigured `Backend`; the runner configures, activates (if `arm`),
        deactivates and cleans it up.
    controller:
        Anything with ``step(reference_mm, position_mm) -> u_prime_kpa`` (`Controller`).
    valve_map:
        `pneutune.control.ValveMap` (eqs. 1-3): clipping and u' -> volts.
    supervisor:
        The `pneutune.runtime.Supervisor` for this rig (`Unsupervised` for a simulation).
    reference:
        ``reference(t_s) -> offset_mm`` from the reference origin (`pneutune.reference`).
    clock:
        `MonotonicClock` (real time) or `FakeClock` (as fast as possible / tests).
    arm:
        False: a dry run — read, compute, log, but never activate the outputs.
    on_sample:
        Called with each logged row (the CLI's live line).
    rt_priority:
        1-99: run the loop under SCHED_FIFO at this priority (Linux, needs root or
        CAP_SYS_NICE; restored afterwards); 0: normal scheduling.  With a busy-wait
        tail a FIFO loop holds its core: use it on a machine dedicated to the rig.
    reference_origin_mm:
        None: references are offsets from the first position read (a rig run); a number:
        from that position (0: absolute references, as a simulation gives them).
    freeze_gc:
        Collect and freeze the heap before the loop, so no full collection lands in it (a
        real-time run); a simulation inside a sweep of thousands skips the collection.
    approach:
        True: from wherever the load is first read, the reference moves to its start along the
        lift-off ramp (the supervisor's ``liftoff_rate_mm_s``), then follows it — a bounded
        approach to an absolute reference (`reference_origin_mm`) the load does not start on.
        Without `approach_friction_kpa` the controller's estimator is held through it (``mark_gap``): on
        a sealed cylinder the slide's friction would go into its balance, and the seal's stiction hide
        that afterwards (docs/runtime.md, "The two paths").
    approach_friction_kpa:
        The sliding friction (up, down; kPa of u', magnitudes) at the approach's speed, when known (a session's
        fit): the estimator is not held, and at the approach's end the controller's optional ``end_approach``
        is told the chambers' mean pressures over the slide, its direction and that friction, to restart its
        balance from them (whatever the chambers held at rest before: a seal holds a load anywhere within its
        breakaway).
    """

    def __init__(
        self,
        backend: Backend,
        controller: Controller,
        valve_map: Any,
        supervisor: LoopSupervisor,
        reference: Callable[[float], float],
        *,
        duration_s: float,
        period_s: float,
        clock: Clock | None = None,
        overrun_policy: OverrunPolicy | str = OverrunPolicy.warn,
        max_overruns: int = 0,
        logger: RowSink | None = None,
        arm: bool = True,
        on_sample: Callable[[dict[str, Any]], None] | None = None,
        rt_priority: int = 0,
        reference_origin_mm: float | None = None,
        freeze_gc: bool = True,
        approach: bool = False,
        approach_friction_kpa: tuple[float, float] | None = None,
    ) -> None:
        if not (math.isfinite(duration_s) and duration_s > 0):
            raise ValueError(f"--duration must be > 0 s, got {duration_s!r}")
        self.backend = backend
        self.controller = controller
        self.valve_map = valve_map
        self.supervisor = supervisor
        self.reference = reference
        self.duration_s = float(duration_s)
        self.clock: Clock = clock or MonotonicClock()
        self.scheduler = DeadlineScheduler(period_s, self.clock, overrun_policy)
        self.max_overruns = int(max_overruns)
        self.logger = logger
        self.arm = bool(arm)
        self.on_sample = on_sample
        self.n_samples = int(round(self.duration_s / self.scheduler.period_s))
        if not (isinstance(rt_priority, int) and 0 <= rt_priority <= 99):
            raise ValueError(f"rt_priority must be an integer 0..99, got {rt_priority!r}")
        self.rt_priority = rt_priority
        self.rt_note = ""  #: what happened to the scheduling request (for the sidecar)
        #: polled once per sample (the dashboard's stop button): True trips the run, reason ``operator-stop``
        self.operator_stop: Callable[[], bool] | None = None
        self.reference_origin_mm = reference_origin_mm
        self.freeze_gc = bool(freeze_gc)
        self.approach = bool(approach)
        #: the seal's sliding friction (up, down; kPa of u', magnitudes) at the approach's speed, or None
        self.approach_friction_kpa = approach_friction_kpa
        self._safe_balance_set = math.nan  #: the balance the backend's safe voltages were set for
        self._started = False  #: the controller's ``start`` has had the first reading
        self._slide: list[tuple[float, float]] = []  #: (p1, p2) kPa read through an approach (`_approach`)
        #: which samples are on the slide, hold the estimator, end the approach (`pneutune.loop.approach`; made
        #: afresh at the loop's start, from `approach_friction_kpa` as it is then)
        self._approacher = Approach(approach_friction_kpa, self.scheduler.period_s)

    # ------------------------------------------------------------------ helpers

    def _safe_row(self, row: dict[str, Any], trip: Trip) -> None:
        """Fill `row` with the safe state's command and the trip."""
        bal = self.supervisor.safe_balance_kpa
        v1, v2 = self.backend.safe_volts
        row.update(u_prime_kpa=bal, u1_volts=v1, u2_volts=v2, supervisor_state="tripped", trip_reason=trip.reason)

    def _emit(self, row: dict[str, Any], result: RunResult) -> None:
        if self.logger is not None:
            self.logger.write(row)
        result.samples += 1
        result.last = row
        if self.on_sample is not None:
            self.on_sample(row)

    def _enter_realtime(self) -> tuple[int, os.sched_param] | None:
        """SCHED_FIFO if asked (returns what to restore) and a frozen GC heap."""
        if self.freeze_gc:
            # everything allocated so far (numpy, numba, pymodbus...) moves to a permanent
            # generation: a full collection in the loop then costs microseconds, not milliseconds
            gc.collect()
            gc.freeze()
        if not self.rt_priority:
            return None
        try:
            old = (os.sched_getscheduler(0), os.sched_getparam(0))
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.rt_priority))
            self.rt_note = f"SCHED_FIFO priority {self.rt_priority}"
            return old
        except (AttributeError, OSError) as exc:
            self.rt_note = f"SCHED_FIFO refused ({exc}); normal scheduling"
            return None

    def _leave_realtime(self, old: tuple[int, os.sched_param] | None) -> None:
        if self.freeze_gc:
            gc.unfreeze()
        if old is not None:
            try:
                os.sched_setscheduler(0, old[0], old[1])
            except OSError:
                pass

    def _stop_requested(self) -> bool:
        """Poll the operator's stop (every sample, before the reference is read: the dashboard's poll may also
        set a new one)."""
        return self.operator_stop is not None and not self.supervisor.tripped and bool(self.operator_stop())

    def _mark_gap(self) -> None:
        """Tell a controller that keeps data histories (the STR's estimator) about an I/O miss."""
        mark = getattr(self.controller, "mark_gap", None)
        if mark is not None:
            mark()

    # ------------------------------------------------------------------ the run

    def run(self) -> RunResult:
        """Run to the end (duration, trip, interrupt); always leaves the backend in the safe state."""
        old_sched = self._enter_realtime()
        try:
            return self._run()
        finally:
            self._leave_realtime(old_sched)

    def _run(self) -> RunResult:
        """Bring the backend up, loop, and whatever ends the loop, bring it down through the safe state."""
        result = RunResult(armed=self.arm)
        try:
            self._bring_up(result)
            self._loop(result)
        except (KeyboardInterrupt, RunInterrupted):
            result.interrupted = True
            result.safe_state_written = self.backend.safe_state()
        except BaseException as exc:
            result.error = f"{type(exc).__name__}: {' '.join(str(exc).split())}"
            self.backend.on_error()
            raise
        finally:
            self._wind_down(result)
        return result

    def _bring_up(self, result: RunResult) -> None:
        """Configure the backend (its device check) and, if armed, activate it at the safe balance."""
        be = self.backend
        be.configure()
        result.device = dict(getattr(be, "device_info", {}) or {})
        if self.arm:
            self._follow_safe_balance()
            be.activate()

    def _start_controller(self, m: Measurement) -> None:
        """The controller's optional ``start(measurement)``: once, with the first reading, before its first step
        — unless the load rests on an end stop (lifting off): the stop carries part of it, so the chambers do
        not say what holds it free, and the controller starts from its own priors."""
        self._started = True
        start = getattr(self.controller, "start", None)
        if start is not None and not self.supervisor.lifting_off:
            start(m)

    def _approach(self, shaper: ReferenceShaper, m: Measurement, r: float, t: float) -> None:
        """Through an approach (``approach``: the reference slides to the run's start at the lift-off rate).

        Without `approach_friction_kpa` the controller is told of a gap each sample while the run's reference
        holds (the slide to a square's first level, a step's start): the seal's sliding friction is no part of
        the balance its estimator should learn.  With it (a session: its friction is fed forward
        while the reference tracks, so the estimator keeps learning), at the end the controller's optional
        ``end_approach(p1_kpa, p2_kpa, direction, friction_kpa)`` gets the mean chamber pressures over the
        slide's second half (the first is the load getting up to speed) and the friction of that direction —
        when the approach ends on a reference at rest (a square's first level, a step's start; a sine is
        tracked on at once and its estimator has learnt through the slide, the compensation fed forward)."""
        step = self._approacher.step(shaper, m.position_mm, r, t)
        if step.gap:
            self._mark_gap()
        if step.slide:
            self._slide.append((m.p1_kpa, m.p2_kpa))
        end = getattr(self.controller, "end_approach", None)
        if step.end is not None and end is not None:
            p1, p2 = held_half_mean(self._slide)
            end(p1, p2, *step.end)

    def _preview(self, shaper: ReferenceShaper, t: float) -> None:
        """The controller's optional preview: the shaped reference of its next ``preview_samples`` samples (none
        while the load lifts off an end stop: the stop holds it, no model of the free load applies)."""
        n = int(getattr(self.controller, "preview_samples", 0) or 0)
        if n > 0 and not self.supervisor.lifting_off:
            self.controller.preview(shaper.ahead(t, n, self.scheduler.period_s))  # type: ignore[attr-defined]

    def _reference_shaper(self) -> ReferenceShaper:
        """The reference kept `reference_margin_mm` inside the soft stroke limits (the middle if they leave none)."""
        sup = self.supervisor
        margin = sup.config.reference_margin_mm
        lo, hi = sup.stroke_min_mm + margin, sup.stroke_max_mm - margin
        if lo > hi:
            lo = hi = 0.5 * (sup.stroke_min_mm + sup.stroke_max_mm)
        return ReferenceShaper(
            self.reference, lo, hi, self.reference_origin_mm, sup.config.liftoff_rate_mm_s, self.approach
        )

    def _loop(self, result: RunResult) -> None:
        """The samples, until the duration is done or a sample ends the run."""
        shaper = self._reference_shaper()
        self._approacher = Approach(self.approach_friction_kpa, self.scheduler.period_s)
        t0 = self.scheduler.start()
        self.supervisor.start(t0)
        if self.reference_origin_mm is not None:
            result.start_position_mm = float(self.reference_origin_mm)
        for _ in range(self.n_samples):
            if self.scheduler.next_index >= self.n_samples:
                break  # the skip policy jumped past the end
            if not self._sample(self.scheduler.wait(), t0, shaper, result):
                break

    def _sample(self, tick: Tick, t0: float, shaper: ReferenceShaper, result: RunResult) -> bool:
        """One sample: read -> check_input -> step -> check_output -> map -> write -> log (steps 2-7).  False ends
        the run."""
        be, sup = self.backend, self.supervisor
        t = tick.deadline_s - t0
        row = new_row(tick, t0, armed=be.state is LifecycleState.active, safe_balance_kpa=sup.safe_balance_kpa)
        m, r, trip = self._read(row, t, shaper, result)
        if m is None and trip is None:  # an I/O miss the watchdog still tolerates
            self._hold_safe(row)
            self._finish(tick, row, result)
            return not sup.tripped
        u = math.nan
        if trip is None and m is not None:
            u, trip = self._update(m, r, t, row, shaper)
        if trip is None:
            trip = self._write(u, t, row)
        if trip is not None:
            result.safe_state_written = be.safe_state()  # within this sample
            self._safe_row(row, trip)
            self._finish(tick, row, result)
            return False
        row.setdefault("supervisor_state", "ok")
        self._finish(tick, row, result)
        return not sup.tripped  # an overrun may have tripped while finishing

    def _read(
        self, row: dict[str, Any], t: float, shaper: ReferenceShaper, result: RunResult
    ) -> tuple[Measurement | None, float, Trip | None]:
        """Steps 2-3: the reading (None after an I/O failure), the raw reference (mm), and the trip of
        ``check_input`` (or of the watchdog), if any."""
        be, sup = self.backend, self.supervisor
        try:
            m = be.read()
        except BackendIOError as exc:
            row["io_read_s"] = be.last_read_s
            trip = sup.io_failed(exc, self.clock.now(), t, "read")
            if trip is None and self._stop_requested():  # the operator's stop holds during an I/O miss too
                trip = sup.force_trip(*OPERATOR_STOP, t)
            return None, math.nan, trip
        read_at_s = self.clock.now()
        log_measurement(row, m, be.last_read_s)
        if shaper.observe(m.position_mm) and self.reference_origin_mm is None:
            result.start_position_mm = m.position_mm
        stop = self._stop_requested()
        r = shaper.raw(t)
        trip = sup.check_input(m, r, t, read_at_s=read_at_s, stop_requested=stop)
        if trip is not None and trip.check == "command":  # the reference refused (check_input's only "command")
            row["reference_mm"] = r
        return m, r, trip

    def _hold_safe(self, row: dict[str, Any]) -> None:
        """An I/O miss: the outputs go to the safe balance, not the last command (a saturated command
        held through a hiccup flings the load into a stop), and the controller hears of the gap."""
        be, sup = self.backend, self.supervisor
        if be.safe_state():
            sup.io_ok(self.clock.now(), "write")
        v1, v2 = be.safe_volts
        row.update(supervisor_state="io-miss", u_prime_kpa=sup.safe_balance_kpa, u1_volts=v1, u2_volts=v2)
        self._mark_gap()

    def _update(
        self, m: Measurement, r_raw: float, t: float, row: dict[str, Any], shaper: ReferenceShaper
    ) -> tuple[float, Trip | None]:
        """Steps 4-5: the shaped reference, the controller's step, ``check_output`` on its command and estimate,
        the command clipped to the valve span."""
        sup = self.supervisor
        r = shaper.shape(r_raw, sup.lifting_off, self.scheduler.period_s)
        row["reference_mm"] = r
        if not self._started:
            self._start_controller(m)
        if sup.lifting_off:  # the stop holds the load: its samples say nothing of the plant
            self._mark_gap()
        else:
            self._approach(shaper, m, r, t)
        observe = getattr(self.controller, "observe", None)
        if observe is not None:  # the optional per-sample reading (issue 22: fine_positioning's friction fit)
            observe(m)
        self._preview(shaper, t)
        u_raw = self.controller.step(r, m.position_mm)
        est = self._estimate()
        trip = sup.check_output(u_raw, est, t)
        if trip is not None and trip.check == "command":  # the command refused: none of it is logged
            return math.nan, trip
        u = self.valve_map.clip(u_raw)
        row["u_prime_kpa"] = u
        rejected = getattr(self.controller, "rejected_designs", None)
        if rejected is not None:
            row["rejected_designs"] = rejected
        if est is not None:
            row["a1"], row["b2"], row["balance_kpa"] = est
        return u, trip

    def _estimate(self) -> Estimate | None:
        """The controller's (a1, b2, balance_kpa) as floats, or None for a controller without an estimate."""
        est = getattr(self.controller, "estimate", None)
        return None if est is None else (float(est[0]), float(est[1]), float(est[2]))

    def _write(self, u: float, t: float, row: dict[str, Any]) -> Trip | None:
        """Steps 5-6: u' through the valve map to the outputs (if active); the safe voltages follow the balance."""
        be, sup, clock = self.backend, self.supervisor, self.clock
        v1, v2 = self._volts(u)
        row.update(u1_volts=v1, u2_volts=v2)
        trip = None
        if be.state is LifecycleState.active:
            try:
                be.write(v1, v2)
                row["io_write_s"] = be.last_write_s
                sup.io_ok(clock.now(), "write")
            except BackendIOError as exc:
                row["io_write_s"] = be.last_write_s
                trip = sup.io_failed(exc, clock.now(), t, "write")
                if trip is None:
                    self._missed_write(row)
        if trip is None:
            self._follow_safe_balance()
            row["safe_balance_kpa"] = sup.safe_balance_kpa
        return trip

    def _volts(self, u: float) -> tuple[float, float]:
        """The two regulator voltages of this sample's command u' (the valve map, eqs. 1-3; a phase's law gives its
        own, `pneutune.loop.phases`)."""
        v1, v2 = self.valve_map.volts(u)
        return v1, v2

    def _missed_write(self, row: dict[str, Any]) -> None:
        """A write the watchdog still tolerates: the outputs go to the safe balance, as after a missed read, and
        the row logs what reached them — the safe command, or NaN when that write failed too (not known). The
        safe write does not count as an accepted write: command writes failing in a row still trip."""
        be = self.backend
        if be.safe_state():
            v1, v2 = be.safe_volts
            row.update(u_prime_kpa=self.supervisor.safe_balance_kpa, u1_volts=v1, u2_volts=v2)
        else:
            row.update(u_prime_kpa=math.nan, u1_volts=math.nan, u2_volts=math.nan)
        row["supervisor_state"] = "io-miss"
        self._mark_gap()  # the command it computed never reached the valves

    def _follow_safe_balance(self) -> None:
        """The safe voltages follow the supervisor's balance (recomputed only when it moved)."""
        bal = self.supervisor.safe_balance_kpa
        if self.arm and bal != self._safe_balance_set:
            self.backend.set_safe_volts(*self.valve_map.volts(bal))
            self._safe_balance_set = bal

    def _wind_down(self, result: RunResult) -> None:
        """The outcome into `result`, the backend deactivated through the safe state and released, the log closed."""
        be, sup, sched = self.backend, self.supervisor, self.scheduler
        result.trip = sup.trip
        result.overruns, result.skipped = sched.overruns, sched.skipped
        result.io_misses = sup.io_misses
        result.liftoff_s = sup.liftoff_done_s
        if be.state is LifecycleState.active:
            be.deactivate()  # through the safe state (again, if a trip already drove it)
            result.safe_state_written = result.safe_state_written or be.safe_state_error is None
        result.hw_watchdog = dict(getattr(be, "hw_watchdog", {}) or {})
        try:
            be.cleanup()
        except Exception:  # noqa: BLE001 - the run's outcome matters more than the close
            pass
        if self.logger is not None:
            self.logger.close(dict(result.summary(), scheduling=self.rt_note or "normal"))

    def _finish(self, tick: Tick, row: dict[str, Any], result: RunResult) -> None:
        """Close the sample: compute time, overrun policy, then log the row."""
        row["compute_time_s"] = self.clock.now() - tick.wake_s
        overran = self.scheduler.finish(tick)
        row["overruns"] = self.scheduler.overruns
        if overran:
            trip = overrun_trip(self.scheduler, self.supervisor, self.max_overruns, tick, row["time_s"])
            if trip is not None:
                result.safe_state_written = self.backend.safe_state()
                self._safe_row(row, trip)
        self._emit(row, result)
