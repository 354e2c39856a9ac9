"""The start of a run (issue 21; `pneutune.metrics`' docstring, "The start")."""

from __future__ import annotations

import math

import numpy as np

from pneutune.metrics._trace import STOP_BAND_MM, _columns, _holds, _reference_time_position

#: Soft stroke limits [margin, stroke - margin] (mm): the runtime's default ``[supervisor] stroke_margin_mm``
#: (`pneutune.runtime.config`; tests hold the two equal).
SOFT_LIMIT_MARGIN_MM = 1.0

#: Names of the numbers `start_metrics` returns, in order.
START_METRIC_NAMES = (
    "start_window_s",
    "start_stop_contacts",
    "start_soft_limit_passages",
    "start_max_excursion_mm",
    "soft_limit_passages",
)


def _entries(flag: np.ndarray) -> int:
    """Number of entries into a condition (a run starting in it counts one)."""
    return int(np.count_nonzero(flag[1:] & ~flag[:-1]) + int(bool(len(flag) and flag[0])))


def start_metrics(
    trace: object,
    *,
    stroke_mm: float,
    until_s: float | None = None,
    margin_mm: float = SOFT_LIMIT_MARGIN_MM,
    sample_time_s: float | None = None,
) -> dict[str, float]:
    """`START_METRIC_NAMES` of one trace: the start up to `until_s` (default: the first change of the
    reference; the whole run when it never changes) and the soft-limit passages of the whole run."""
    data, ts = _columns(trace)
    r, t, y = _reference_time_position(data, sample_time_s or ts)
    n = len(r)
    if until_s is None:
        starts = _holds(r)[0] if n >= 2 else np.zeros(1, dtype=int)
        until_s = float(t[starts[1]]) if len(starts) > 1 else math.inf
    first = t < until_s
    with np.errstate(invalid="ignore"):
        contact = (y <= STOP_BAND_MM) | (y >= stroke_mm - STOP_BAND_MM)
        soft = (y < margin_mm) | (y > stroke_mm - margin_mm)
        exc = np.abs(y[first] - r[first])
    return {
        "start_window_s": float(until_s) if math.isfinite(until_s) else (float(t[-1]) if n else 0.0),
        "start_stop_contacts": float(_entries(contact[first])),
        "start_soft_limit_passages": float(_entries(soft[first])),
        "start_max_excursion_mm": float(np.max(exc)) if exc.size else math.nan,
        "soft_limit_passages": float(_entries(soft)),
    }
