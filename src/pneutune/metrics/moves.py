"""Moves and "move complete" (issue 21; `pneutune.metrics`' docstring, "Moves")."""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import NamedTuple, cast

import numpy as np

from pneutune._typing import FloatArray
from pneutune.metrics._trace import MIN_HOLD_SAMPLES, _col, _columns, _holds, _reference_time_position, _time

#: Default tolerance band (mm) of the move-complete check: issue 21's positioning acceptance (+-0.02 mm).
MOVE_BAND_MM = 0.02
#: Default monitoring time (s) the load must stay inside the band: our choice, about 3 samples at 36.5 ms
#: (Festo CMAX has the user set it per axis).
MOVE_MONITORING_S = 0.1

#: Names of the numbers `move_metrics` returns, in order.
MOVE_METRIC_NAMES = (
    "moves",
    "moves_completed",
    "move_error_during_mm",
    "move_overshoot_mm",
    "move_settling_time_s",
)


class Move(NamedTuple):
    """One move of the reference between two holds (indices into the trace; times in s)."""

    k0: int  #: first sample off the old level
    k_end: int  #: first sample at the target: the profile's end (= k0 for a step)
    k_hold_end: int  #: one past the last sample of the hold at the target
    t_start_s: float  #: time of sample k0
    t_end_s: float  #: time of sample k_end
    from_mm: float  #: level before the move
    to_mm: float  #: the target

    @property
    def size_mm(self) -> float:
        """Signed move r_target - r_old (mm)."""
        return self.to_mm - self.from_mm


class MoveResult(NamedTuple):
    """How the load followed one `Move` (module docstring: "Moves")."""

    move: Move
    error_max_mm: float  #: max |e| while the profile moves (NaN for a step)
    overshoot_mm: float  #: past the target in the move's direction, >= 0
    settling_time_s: float  #: from the profile's end into the band, held for the monitoring time (NaN: never)


def move_segments(trace: object, *, sample_time_s: float | None = None) -> list[Move]:
    """The moves of the trace's reference (module docstring: "Moves")."""
    data, ts = _columns(trace)
    if "reference_mm" not in data:
        raise ValueError("a trace needs a reference_mm column")
    r = cast(FloatArray, _col(data, "reference_mm"))
    t = _time(data, sample_time_s or ts, len(r))
    if len(t) != len(r):
        raise ValueError(f"trace column 'reference_mm' has {len(r)} samples, time_s has {len(t)}")
    if len(r) < 2:
        return []
    starts, ends = _holds(r)
    long = [i for i in range(len(starts)) if ends[i] - starts[i] >= MIN_HOLD_SAMPLES and math.isfinite(r[starts[i]])]
    moves = []
    for i, j in zip(long, long[1:], strict=False):
        k0, k_end = int(ends[i]), int(starts[j])
        if not np.isfinite(r[k0:k_end]).all():
            continue
        moves.append(Move(k0, k_end, int(ends[j]), float(t[k0]), float(t[k_end]), float(r[k0 - 1]), float(r[k_end])))
    return moves


def move_results(
    trace: object,
    *,
    band_mm: float = MOVE_BAND_MM,
    monitoring_s: float = MOVE_MONITORING_S,
    sample_time_s: float | None = None,
) -> list[MoveResult]:
    """Per move of `move_segments`: the error during it, the overshoot and the settling time (docstring)."""
    for name, v in (("band_mm", band_mm), ("monitoring_s", monitoring_s)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v >= 0):
            raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
    data, ts = _columns(trace)
    moves = move_segments(trace, sample_time_s=sample_time_s)
    if not moves:
        return []
    r, t, y = _reference_time_position(data, sample_time_s or ts)
    out = []
    with np.errstate(invalid="ignore"):
        for m in moves:
            sign = 1.0 if m.size_mm > 0 else -1.0
            err = float(np.max(np.abs(r[m.k0 : m.k_end + 1] - y[m.k0 : m.k_end + 1]))) if m.k_end > m.k0 else math.nan
            past = float(np.max(sign * (y[m.k0 : m.k_hold_end] - m.to_mm)))
            settle = math.nan
            inside = np.abs(y[m.k_end : m.k_hold_end] - m.to_mm) <= band_mm
            tw = t[m.k_end : m.k_hold_end]
            a = 0
            while a < len(inside):
                if not inside[a]:
                    a += 1
                    continue
                b = a
                while b + 1 < len(inside) and inside[b + 1]:
                    b += 1
                if tw[b] - tw[a] >= monitoring_s - 1e-9:
                    settle = float(tw[a] - m.t_end_s)
                    break
                a = b + 1
            out.append(MoveResult(m, err, max(0.0, past) if math.isfinite(past) else math.nan, settle))
    return out


def move_metrics(
    trace: object,
    *,
    band_mm: float = MOVE_BAND_MM,
    monitoring_s: float = MOVE_MONITORING_S,
    settle_s: float = 0.0,
    sample_time_s: float | None = None,
) -> dict[str, float]:
    """`MOVE_METRIC_NAMES` over the moves starting at t >= `settle_s` (NaN where no move can tell)."""
    res = [
        m
        for m in move_results(trace, band_mm=band_mm, monitoring_s=monitoring_s, sample_time_s=sample_time_s)
        if m.move.t_start_s >= settle_s
    ]
    done = [m.settling_time_s for m in res if math.isfinite(m.settling_time_s)]

    def worst(values: Iterable[float]) -> float:
        v = [x for x in values if math.isfinite(x)]
        return float(max(v)) if v else math.nan

    return {
        "moves": float(len(res)),
        "moves_completed": float(len(done)),
        "move_error_during_mm": worst(m.error_max_mm for m in res),
        "move_overshoot_mm": worst(m.overshoot_mm for m in res),
        "move_settling_time_s": worst(done),
    }
