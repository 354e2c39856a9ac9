"""The one closed loop, below both the simulation and the runtime.

`Runner` runs any controller on any `Backend` at absolute deadlines of a `Clock`, with a
supervisor crossed twice per sample (read -> check_input -> step -> check_output -> map -> write -> log, see
`pneutune.loop.runner`; the protocols in `pneutune.loop.protocols`, the reference shaping in `pneutune.loop.shaping`).
`pneutune.simulation.run_closed_loop` runs it on a `TwinBackend` with a `FakeClock` and
`Unsupervised`; `pneutune run` on a rig backend (`pneutune.runtime`) with a `MonotonicClock` and
the rig's `Supervisor`.  This room imports only the base modules (`measurement`), so the
simulation, the controller factory and the runtime can all stand on it.
"""

from pneutune.loop.backend import Backend, BackendIOError, LifecycleError, LifecycleState, TwinBackend
from pneutune.loop.clock import (
    Clock,
    DeadlineScheduler,
    FakeClock,
    MonotonicClock,
    OverrunPolicy,
    Tick,
    TimingProbe,
    probe_timing,
)
from pneutune.loop.phases import Law, Output, PhaseRunner, PhaseStopped
from pneutune.loop.protocols import Controller, Estimate, LoopSupervisor, RowSink, Trip, Unsupervised
from pneutune.loop.runner import RunInterrupted, Runner, RunResult, log_measurement, new_row, overrun_trip, read_row
from pneutune.loop.shaping import ReferenceShaper

__all__ = [
    "Backend",
    "BackendIOError",
    "Clock",
    "Controller",
    "DeadlineScheduler",
    "Estimate",
    "FakeClock",
    "LifecycleError",
    "LifecycleState",
    "Law",
    "LoopSupervisor",
    "MonotonicClock",
    "Output",
    "OverrunPolicy",
    "PhaseRunner",
    "PhaseStopped",
    "ReferenceShaper",
    "RowSink",
    "RunInterrupted",
    "RunResult",
    "Runner",
    "Tick",
    "TimingProbe",
    "Trip",
    "TwinBackend",
    "Unsupervised",
    "log_measurement",
    "new_row",
    "overrun_trip",
    "probe_timing",
    "read_row",
]
