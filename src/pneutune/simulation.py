"""Closed loop in simulation: any controller against the physics twin, sample by sample.

The step protocol (ARCHITECTURE.md): each sample the rig is read, the controller computes
the differential command u' (kPa, balance included, eq. 3) from the reference and the
measured position, the valve map turns u' into the two regulator voltages (eqs. 1-2),
and the rig holds those voltages for one sample interval (zero-order hold).

The command logged is the one actually applied (after clipping to the valve span): it
is what an identification of the logged run must see.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np


class Controller(Protocol):
    """What the loop needs of a controller."""

    def step(self, reference_mm: float, position_mm: float) -> float:  # pragma: no cover - protocol
        """Return the differential command u' (kPa) for this sample."""
        ...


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

    def to_csv(self, path) -> None:
        """Write every column to `path` as CSV with a header row."""
        cols = [c for c in TRACE_COLUMNS if c in self.data]
        arr = np.column_stack([self.data[c] for c in cols])
        np.savetxt(path, arr, delimiter=",", header=",".join(cols), comments="", fmt="%.10g")


def run_closed_loop(
    rig,
    controller: Controller,
    valve_map,
    reference_mm: Callable[[float], float],
    duration_s: float,
    *,
    on_sample: Callable[[int, object], None] | None = None,
) -> Trace:
    """Run `controller` against `rig` for `duration_s` seconds from the rig's current state.

    `reference_mm(t)` is the absolute reference position (mm) at time t (s since the
    start of this run).  `on_sample(k, rig)` is called before sample k is read (use it
    to change the plant mid-run).  The rig must have been `reset`; it provides `params`,
    `time`, `truth`, `last_measurement` and `step(u1_volts, u2_volts)`.
    """
    ts = rig.params.sample_time
    n = int(round(duration_s / ts))
    rows = {c: np.full(n, np.nan) for c in TRACE_COLUMNS}
    t0 = rig.time
    for k in range(n):
        if on_sample is not None:
            on_sample(k, rig)
        m = rig.last_measurement
        t = k * ts
        r = reference_mm(t)
        u = valve_map.clip(controller.step(r, m.position_mm))
        v1, v2 = valve_map.volts(u)
        truth = rig.truth
        rows["time_s"][k] = rig.time - t0
        rows["reference_mm"][k] = r
        rows["position_mm"][k] = m.position_mm
        rows["p1_kpa"][k] = m.p1_kpa
        rows["p2_kpa"][k] = m.p2_kpa
        rows["force_n"][k] = m.force_n
        rows["u_prime_kpa"][k] = u
        rows["u1_volts"][k] = v1
        rows["u2_volts"][k] = v2
        rows["true_position_mm"][k] = truth.position_mm
        rows["true_velocity_mm_s"][k] = truth.velocity_mm_s
        rows["true_friction_n"][k] = truth.friction_n
        est = getattr(controller, "estimate", None)
        if est is not None:
            rows["a1"][k], rows["b2"][k], rows["balance_kpa"][k] = est
        rig.step(v1, v2)
    return Trace(rows, ts)
