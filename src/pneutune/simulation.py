"""Closed loop in simulation: any controller against the physics twin, sample by sample.

The step protocol (ARCHITECTURE.md): each sample the rig is read, the controller computes
the differential command u' (kPa, balance included, eq. 3) from the reference and the
measured position, the valve map turns u' into the two regulator voltages (eqs. 1-2),
and the rig holds those voltages for one sample interval (zero-order hold).

`run_closed_loop` is the one loop (`pneutune.loop.Runner`, the runtime's too) with the twin
behind a `TwinBackend`, a `FakeClock` and no supervisor: a simulated run and a rig run
share every step from the controller's call to the logged row.

The command logged is the one actually applied (after clipping to the valve span): it
is what an identification of the logged run must see.

An optional transport delay (`delay_samples`) holds each sample's voltages back by whole
samples before they reach the rig, as a slow fieldbus or a long pneumatic line would; the
log still shows the command at the sample it was computed, so the delay appears to an
identification of the log as extra plant dead time, as it would on a real rig.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from pneutune.loop import Controller, FakeClock, Runner, TwinBackend, Unsupervised
from pneutune.validate import sample_count

__all__ = [
    "IMPLS",
    "TRACE_COLUMNS",
    "Controller",
    "Trace",
    "c_loop_available",
    "has_c_port",
    "run_closed_loop",
    "without_noise",
]

#: The implementations of the loop: the Python loop (`pneutune.loop.Runner`) and the whole loop in C (issue 27).
IMPLS = ("python", "c")

if TYPE_CHECKING:
    from pneutune.rig import RigParams


def without_noise(params: RigParams) -> RigParams:
    """`params` (a RigParams) without sensor noise: what `pneutune simulate --noise off` runs, and what the plant
    FMU gives with its parameter noise = false, so the two compare bit for bit (issue 25)."""
    import dataclasses

    return dataclasses.replace(params, position_noise_mm=0.0, pressure_noise_kpa=0.0, force_noise_n=0.0)


#: Columns of a trace, in order; also the CSV columns of a simulated run.
TRACE_COLUMNS = (
    "time_s",
    "reference_mm",
    "position_mm",
    "p1_kpa",
    "p2_kpa",
    "force_n",
    "u_prime_kpa",
    "u1_volts",
    "u2_volts",
    "true_position_mm",
    "true_velocity_mm_s",
    "true_friction_n",
    "a1",
    "b2",
    "balance_kpa",
    "rejected_designs",
)


@dataclass
class Trace:
    """A closed-loop record: one row per sample, columns as in TRACE_COLUMNS (NaN when absent)."""

    data: dict[str, np.ndarray] = field(default_factory=dict)
    sample_time: float = float("nan")

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[name]

    def __len__(self) -> int:
        return len(self.data["time_s"]) if self.data else 0

    def to_csv(self, path: str | os.PathLike[str]) -> None:
        """Write every column to `path` as CSV with a header row."""
        cols = [c for c in TRACE_COLUMNS if c in self.data]
        arr = np.column_stack([self.data[c] for c in cols])
        # %.17g: every double round-trips, so a run can be compared bit for bit with another tool (issue 25)
        np.savetxt(path, arr, delimiter=",", header=",".join(cols), comments="", fmt="%.17g")


#: Trace columns taken from the loop's row as logged (the rest come from the twin's truth).
_ROW_COLUMNS = tuple(c for c in TRACE_COLUMNS if not c.startswith("true_") and c != "time_s")


class _TraceRecorder:
    """The loop's row sink for a simulation: each row into preallocated columns, with the twin's truth."""

    def __init__(self, n: int, twin: TwinBackend) -> None:
        self.data = {c: np.full(n, np.nan) for c in TRACE_COLUMNS}
        self.twin = twin
        self.t0 = twin.rig.time
        self.k = 0

    def write(self, row: dict[str, Any]) -> None:
        """Store one row (a column the row lacks stays NaN) and the truth the twin had when it was read."""
        k, d = self.k, self.data
        for c in _ROW_COLUMNS:
            v = row.get(c)
            if v is not None:
                d[c][k] = v
        truth = self.twin.truth
        d["time_s"][k] = self.twin.read_time_s - self.t0
        if truth is not None:
            d["true_position_mm"][k] = truth.position_mm
            d["true_velocity_mm_s"][k] = truth.velocity_mm_s
            d["true_friction_n"][k] = truth.friction_n
        self.k = k + 1

    def close(self, outcome: dict[str, Any] | None = None) -> None:
        """Nothing to release."""

    def trace(self, sample_time_s: float) -> Trace:
        """The rows recorded, as a `Trace`."""
        return Trace({c: v[: self.k] for c, v in self.data.items()}, sample_time_s)


def run_closed_loop(
    rig: Any,
    controller: Controller,
    valve_map: Any,
    reference_mm: Callable[[float], float],
    duration_s: float,
    *,
    on_sample: Callable[[int, Any], None] | None = None,
    delay_samples: int = 0,
    impl: str = "python",
) -> Trace:
    """Run `controller` against `rig` for `duration_s` seconds from the rig's current state.

    `reference_mm(t)` is the absolute reference position (mm) at time t (s since the
    start of this run).  `on_sample(k, rig)` is called before sample k is read (use it
    to change the plant mid-run).  The rig must have been `reset`; it provides `params`,
    `time`, `truth`, `last_measurement` and `step(u1_volts, u2_volts)`.

    `delay_samples` is a transport delay of the actuation: the voltage pair computed at
    sample k reaches the rig at sample k + delay_samples (a FIFO first filled with the
    voltages of the first command, so the rig holds that command until the delayed ones
    arrive).  The trace logs each command at the sample it was computed.

    Columns the controller cannot fill stay NaN: ``a1``, ``b2``, ``balance_kpa`` from its
    ``estimate``, ``rejected_designs`` from its ``rejected_designs`` counter (cumulative).

    ``impl="c"`` runs the whole loop in one C call (`pneutune.embedded.loop`, embedded/include/pt_loop.h): the
    same run as this loop's with the C twin (``Rig(..., integrator="c")``), bit for bit, for a controller with a C
    port (`CSelfTuningController`, `ProportionalController`, `PolePlacementController`; TypeError otherwise) and
    without `on_sample`. The twin then integrates on the C port whichever integrator `rig` was built with.
    """
    if not callable(reference_mm):
        raise TypeError(f"reference_mm must be a function of time (s) -> mm, got {type(reference_mm).__name__}")
    if impl not in IMPLS:
        raise ValueError(f"impl must be one of {', '.join(IMPLS)}, got {impl!r}")
    if impl == "c":
        return _run_c(rig, controller, valve_map, reference_mm, duration_s, on_sample, delay_samples)
    twin = TwinBackend(rig, delay_samples=delay_samples, before_read=on_sample)
    ts = rig.params.sample_time
    n = sample_count("duration_s", duration_s, ts, columns=len(TRACE_COLUMNS))
    recorder = _TraceRecorder(n, twin)
    runner = Runner(
        twin,
        controller,
        valve_map,
        Unsupervised(),
        reference_mm,
        duration_s=n * ts,
        period_s=ts,
        clock=FakeClock(),
        logger=recorder,
        reference_origin_mm=0.0,
        freeze_gc=False,
    )
    runner.run()
    return recorder.trace(ts)


def c_loop_available() -> bool:
    """True when the C loop's library is built, and the C core's (whose self-tuner it steps) and the C twin's
    (`Rig(integrator="c")`, the rig a C run leaves) with it."""
    from pneutune.embedded import available
    from pneutune.embedded.loop import available as loop_available
    from pneutune.rig import c_path

    return loop_available() and available("double") and c_path.available()


def has_c_port(controller: Any) -> bool:
    """True when `impl="c"` can run `controller` (`pneutune.embedded.loop.c_kind`)."""
    from pneutune.embedded.loop import c_kind

    return c_kind(controller) is not None


def _run_c(
    rig: Any,
    controller: Controller,
    valve_map: Any,
    reference_mm: Callable[[float], float],
    duration_s: float,
    on_sample: Callable[[int, Any], None] | None,
    delay_samples: int,
) -> Trace:
    """`run_closed_loop(..., impl="c")`: the run in C, its trace."""
    from pneutune.embedded.loop import run_loop

    if on_sample is not None:
        raise ValueError("on_sample is not available with impl='c' (the plant cannot change inside the C loop)")
    ts = rig.params.sample_time
    n = sample_count("duration_s", duration_s, ts, columns=len(TRACE_COLUMNS))
    return Trace(run_loop(rig, controller, valve_map, reference_mm, n, delay_samples=delay_samples), ts)
