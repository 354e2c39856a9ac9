"""A trace's columns as the metrics read them, and the holds of its reference (`pneutune.metrics`)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, cast

import numpy as np

from pneutune._typing import FloatArray

#: Shortest hold (samples) after a change of the reference for the change to count as a step.
MIN_HOLD_SAMPLES = 4
#: Distance (mm) from an end of the stroke within which the load is in contact with the stop.
STOP_BAND_MM = 0.05


def _columns(trace: object) -> tuple[Mapping[str, Any], float | None]:
    data = getattr(trace, "data", trace)
    if not isinstance(data, Mapping):
        raise TypeError(f"expected a Trace or a mapping of columns, got {type(trace).__name__}")
    ts = getattr(trace, "sample_time", None)
    ts = float(ts) if ts is not None and math.isfinite(ts) else None
    return data, ts


def _col(data: Mapping[str, Any], name: str, n: int | None = None) -> FloatArray | None:
    if name not in data:
        return None
    a = np.asarray(data[name], dtype=float).ravel()
    if n is not None and len(a) != n:
        raise ValueError(f"trace column {name!r} has {len(a)} samples, time_s has {n}")
    return a


def _time(data: Mapping[str, Any], ts: float | None, n_hint: int | None) -> FloatArray:
    t = _col(data, "time_s")
    if t is not None:
        return t
    if ts is None or n_hint is None:
        raise ValueError("a trace needs a time_s column (or a sample time)")
    return np.arange(n_hint, dtype=np.float64) * ts


def _reference_time_position(data: Mapping[str, Any], ts: float | None) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(r, t, y) of a trace's columns: y the true position when the trace has it (the twin), else the measured
    one (module docstring); ValueError when a column is missing or time and reference differ in length."""
    if "reference_mm" not in data or ("position_mm" not in data and "true_position_mm" not in data):
        raise ValueError("a trace needs the columns reference_mm and position_mm")
    r = cast(FloatArray, _col(data, "reference_mm"))  # present: checked above
    n = len(r)
    t = _time(data, ts, n)
    if len(t) != n:
        raise ValueError(f"trace column 'reference_mm' has {n} samples, time_s has {len(t)}")
    y = _col(data, "true_position_mm", n)
    if y is None or not np.isfinite(y).any():
        y = cast(FloatArray, _col(data, "position_mm", n))  # one of the two is present: checked above
    return r, t, y


def _holds(r: FloatArray) -> tuple[np.ndarray, np.ndarray]:
    """(starts, ends) of the maximal runs of constant r (relative tolerance 1e-9)."""
    n = len(r)
    tol = 1e-9 * np.maximum(1.0, np.abs(r[:-1]))
    # a NaN reference sample starts a new hold on both sides, so it never joins a level
    change = ~(np.abs(np.diff(r)) <= tol)
    starts = np.concatenate(([0], np.nonzero(change)[0] + 1))
    ends = np.concatenate((starts[1:], [n]))
    return starts, ends
