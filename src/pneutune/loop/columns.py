"""The row a closed-loop sample fills: the columns of a run log, in order.

The first part is the trace a rig can measure (the columns of `pneutune.simulation.TRACE_COLUMNS` but the twin's
``true_*``), so every reader of simulated runs reads a hardware run unchanged; the runtime's own columns follow.
`pneutune.runtime.log` writes these rows; `pneutune.loop.runner` fills them.
"""

from __future__ import annotations

from pneutune.measurement import ROLE_FIELDS

#: The trace columns shared with `pneutune.simulation.TRACE_COLUMNS` (same names, same meaning).
TRACE_PART = (
    "time_s",  # scheduled sample time since the start of the run (s)
    "reference_mm",  # absolute reference position (mm)
    "position_mm",  # measured position (mm)
    "p1_kpa",  # cap-side pressure (kPa gauge)
    "p2_kpa",  # rod-side pressure (kPa gauge)
    "force_n",  # rod force (N)
    "u_prime_kpa",  # differential command u' applied (kPa, balance included, after clipping)
    "u1_volts",  # cap-side regulator command (V)
    "u2_volts",  # rod-side regulator command (V)
    "a1",  # estimate of a1 (self-tuning only, else NaN)
    "b2",  # estimate of b2 (mm/kPa/sample^2)
    "balance_kpa",  # estimate of the balance (kPa)
    "rejected_designs",  # redesigns the self-tuner refused so far (cumulative; NaN for a fixed controller)
)
#: The runtime's own columns, after the trace part.
RUNTIME_PART = (
    "position_v",  # raw sensor voltages (V) as read
    "p1_v",
    "p2_v",
    "force_v",
    "wake_time_s",  # when the loop woke, since the start (s)
    "wake_latency_s",  # wake time minus the absolute deadline (s)
    "period_error_s",  # measured period minus the nominal one (s); NaN on the first sample / after a skip
    "compute_time_s",  # wake to end of the sample's work (read + control + write) (s)
    "io_read_s",  # duration of the read (s)
    "io_write_s",  # duration of the write (s); NaN when nothing was written
    "overruns",  # overruns so far
    "armed",  # 1 when commands were written to the outputs, 0 in a dry run
    "safe_balance_kpa",  # the balance the safe state would hold at this sample (kPa)
    "supervisor_state",  # ok | io-miss | tripped | stopped
    "trip_reason",  # why the run tripped (empty otherwise)
)
#: Every column of a run log, in order.
LOG_COLUMNS = TRACE_PART + RUNTIME_PART
#: Columns holding text, not numbers.
TEXT_COLUMNS = ("supervisor_state", "trip_reason")
#: The columns a reading fills, engineering values then voltages (`Measurement`'s fields, by `ROLE_FIELDS`).
MEASUREMENT_COLUMNS = tuple(f for f, _ in ROLE_FIELDS.values()) + tuple(v for _, v in ROLE_FIELDS.values())
