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

import math
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from pneutune.loop import Controller, FakeClock, ReferenceShaper, Runner, TwinBackend, Unsupervised
from pneutune.loop.approach import Approach, ApproachStep
from pneutune.validate import number, sample_count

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
    approach_mm_s: float | None = None,
    approach_friction_kpa: tuple[float, float] | None = None,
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

    `approach_mm_s` (> 0 mm/s; None: none) starts the run with the runtime's approach (`pneutune.loop.Runner`'s
    ``approach``, `pneutune run` about a centre): from wherever the rig stands, the reference slides to the run's
    start at that rate, then follows it; the controller's estimator is held through the slide, or, with
    `approach_friction_kpa` (the sliding friction up, down; kPa of u', magnitudes), its ``end_approach`` restarts
    the balance at the slide's end (`pneutune.loop.approach`). ``impl="c"`` runs the same approach in C: the same
    shaped reference, the same samples held, ``end_approach`` (pt_str_end_approach) at the same sample.
    """
    if not callable(reference_mm):
        raise TypeError(f"reference_mm must be a function of time (s) -> mm, got {type(reference_mm).__name__}")
    if impl not in IMPLS:
        raise ValueError(f"impl must be one of {', '.join(IMPLS)}, got {impl!r}")
    if approach_mm_s is not None:
        number("approach_mm_s", approach_mm_s, gt=0.0)
    elif approach_friction_kpa is not None:
        raise ValueError("approach_friction_kpa needs approach_mm_s (the rate of the slide it is the friction of)")
    if approach_friction_kpa is not None:
        approach_friction_kpa = _friction_pair(approach_friction_kpa)
    if impl == "c":
        return _run_c(
            rig,
            controller,
            valve_map,
            reference_mm,
            duration_s,
            on_sample,
            delay_samples,
            approach_mm_s,
            approach_friction_kpa,
        )
    twin = TwinBackend(rig, delay_samples=delay_samples, before_read=on_sample)
    ts = rig.params.sample_time
    n = sample_count("duration_s", duration_s, ts, columns=len(TRACE_COLUMNS))
    recorder = _TraceRecorder(n, twin)
    runner = Runner(
        twin,
        controller,
        valve_map,
        Unsupervised() if approach_mm_s is None else Unsupervised(approach_mm_s=approach_mm_s),
        reference_mm,
        duration_s=n * ts,
        period_s=ts,
        clock=FakeClock(),
        logger=recorder,
        reference_origin_mm=0.0,
        freeze_gc=False,
        approach=approach_mm_s is not None,
        approach_friction_kpa=approach_friction_kpa,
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
    approach_mm_s: float | None = None,
    approach_friction_kpa: tuple[float, float] | None = None,
) -> Trace:
    """`run_closed_loop(..., impl="c")`: the run in C, its trace."""
    from pneutune.embedded.loop import run_loop

    if on_sample is not None:
        raise ValueError("on_sample is not available with impl='c' (the plant cannot change inside the C loop)")
    ts = rig.params.sample_time
    n = sample_count("duration_s", duration_s, ts, columns=len(TRACE_COLUMNS))
    plan = None
    if approach_mm_s is not None:
        plan = plan_approach(rig, controller, reference_mm, n, approach_mm_s, approach_friction_kpa)
    return Trace(run_loop(rig, controller, valve_map, reference_mm, n, delay_samples=delay_samples, plan=plan), ts)


def _friction_pair(friction_kpa: Any) -> tuple[float, float]:
    """`approach_friction_kpa` as two finite magnitudes (up, down; kPa), or a ValueError naming it."""
    try:
        up, down = (float(v) for v in friction_kpa)
    except (TypeError, ValueError):
        raise ValueError(f"approach_friction_kpa must be two numbers (up, down; kPa), got {friction_kpa!r}") from None
    for name, v in (("up", up), ("down", down)):
        number(f"approach_friction_kpa ({name})", v, ge=0.0)
    return up, down


def plan_approach(
    rig: Any,
    controller: Any,
    reference_mm: Callable[[float], float],
    n: int,
    approach_mm_s: float,
    friction_kpa: tuple[float, float] | None,
) -> Any:
    """The approach of a run of `n` samples from the rig's last reading, as the Python loop takes it
    (`run_closed_loop`'s `Runner` with ``approach``): the reference its controller gets at each sample, the one its
    preview passes, and each sample's `ApproachStep` — the one shaper (`pneutune.loop.ReferenceShaper`) and the one
    rule (`pneutune.loop.approach.Approach`), evaluated before the run. They read only the reference and the first
    reading (the position at the slide's first sample: the run's first, where a slide begins), so the C loop
    (`pneutune.embedded.loop.run_loop`'s `plan`) acts at the very samples the Python loop does; the pressures the
    balance restarts from are read in C, from its own run."""
    from pneutune.embedded import loop as c_loop

    ts = float(rig.params.sample_time)
    sup = Unsupervised(approach_mm_s=approach_mm_s)
    shaper = ReferenceShaper(reference_mm, -math.inf, math.inf, 0.0, sup.config.liftoff_rate_mm_s, True)
    first = float(rig.last_measurement.position_mm)
    shaper.observe(first)
    approach = Approach(friction_kpa, ts)
    ahead, full = c_loop.preview_shape(controller)
    r = np.empty(n)
    ra = None if not ahead else np.empty((n, ahead) if full else n)
    codes = np.zeros(n, dtype=np.uint8)
    for k in range(n):
        t = k * ts  # the Runner's run time under a FakeClock: float(k) * Ts
        r[k] = shaper(t, False, ts)
        codes[k] = _approach_code(approach.step(shaper, first, float(r[k]), t))
        if ra is not None:
            row = shaper.ahead(t, ahead, ts)
            ra[k] = row if full else row[ahead - 1]
    return c_loop.ApproachPlan(r, ra, codes, friction_kpa if friction_kpa is not None else (math.nan, math.nan))


def _approach_code(step: ApproachStep) -> int:
    """One sample's `ApproachStep` as pt_loop.h's approach flags (PT_LOOP_APPROACH_*)."""
    from pneutune.embedded import loop as c_loop

    code = (c_loop.APPROACH_SLIDE if step.slide else 0) | (c_loop.APPROACH_GAP if step.gap else 0)
    if step.end is not None:
        code |= c_loop.APPROACH_END_UP if step.end[0] > 0 else c_loop.APPROACH_END_DOWN
    return code
