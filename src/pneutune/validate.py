"""One validation layer for every input: CLI options, reference specs, library entry points.

Each check takes the name the caller knows the value by (``--duration`` on the command line,
``duration_s`` in Python), returns the value converted, and raises with one line naming that
name, the value and what would be accepted:

- `TypeError` when the value is not of the kind asked for (a string where a number belongs);
- `ValueError` (a `ConfigError`) when it is of the right kind but not finite, out of range
  or physically meaningless (a run shorter than one sample, or too long to hold in memory).

The CLI turns both into one line on stderr and exit 2 (`pneutune.cli.main`).
"""

from __future__ import annotations

import math
import numbers
from typing import SupportsInt, cast

from pneutune.errors import ConfigError

#: Largest closed-loop record held in memory (bytes): a trace is a float64 column per quantity.
MAX_TRACE_BYTES = 1 << 30


def _fmt(value) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    return repr(value) if isinstance(value, str) else str(value)


def number(
    name: str,
    value,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    unit: str = "",
) -> float:
    """`value` as a finite float within the bounds given; `name` is how the caller knows it."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(
            f"{name} must be a number{f' ({unit})' if unit else ''}, got {type(value).__name__} {_fmt(value)}"
        )
    v = float(value)
    u = f" {unit}" if unit else ""
    if not math.isfinite(v):
        raise ConfigError(f"{name} {_fmt(v)}: must be a finite number{f' ({unit})' if unit else ''}")
    for bound, ok, word in (
        (gt, lambda b: v > b, ">"),
        (ge, lambda b: v >= b, ">="),
        (lt, lambda b: v < b, "<"),
        (le, lambda b: v <= b, "<="),
    ):
        if bound is not None and not ok(bound):
            raise ConfigError(f"{name} {_fmt(v)}{u}: must be {word} {bound:g}{u}")
    return v


def whole(name: str, value, *, ge: int | None = None, le: int | None = None) -> int:
    """`value` as an int within the bounds given (a bool or a fractional float is refused)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a whole number, got {type(value).__name__} {_fmt(value)}")
    # every numbers.Real converts with int() (the ABC does not declare __int__ for the type checker)
    if not (math.isfinite(float(value)) and float(value) == int(cast(SupportsInt, value))):
        raise ConfigError(f"{name} {_fmt(value)}: must be a whole number")
    v = int(cast(SupportsInt, value))
    if ge is not None and v < ge:
        raise ConfigError(f"{name} {v}: must be >= {ge}")
    if le is not None and v > le:
        raise ConfigError(f"{name} {v}: must be <= {le}")
    return v


#: Longest sample time accepted (s): the regulators answer in ~20 ms and the load crosses its stroke in well
#: under a second (the paper samples at 36.5 ms), so a period of seconds controls nothing; a value above it is
#: most likely milliseconds typed for seconds (``--sample-time 36.5``).
MAX_SAMPLE_TIME_S = 1.0


def sample_time(name: str, value) -> float:
    """`value` as a sample time in seconds: finite, > 0 and at most `MAX_SAMPLE_TIME_S`; a value that reads as
    milliseconds is answered with the seconds it likely means (``36.5 -> 0.0365 s``)."""
    v = number(name, value, gt=0.0, unit="s")
    if v > MAX_SAMPLE_TIME_S:
        hint = f" (in seconds: {v:g} ms is {v / 1e3:g} s)" if v <= 1e3 else ""
        raise ConfigError(f"{name} {v:g} s: must be <= {MAX_SAMPLE_TIME_S:g} s{hint}")
    return v


def sample_count(name: str, duration_s, sample_time_s: float, *, columns: int | None = None) -> int:
    """Samples in a run of `duration_s` at `sample_time_s`: at least one, and (with `columns`, the
    float64 columns held per sample) few enough to fit in `MAX_TRACE_BYTES`."""
    d = number(name, duration_s, gt=0.0, unit="s")
    ts = float(sample_time_s)
    if not math.isfinite(d / ts):  # a finite duration can still overflow the sample count
        raise ConfigError(f"{name} {d:g} s: too long to count in samples of {ts * 1e3:g} ms")
    n = round(d / ts)
    if n < 1:
        raise ConfigError(f"{name} {d:g} s: shorter than one sample ({ts * 1e3:g} ms); choose >= {ts:g} s")
    if columns is not None:
        n_max = MAX_TRACE_BYTES // (8 * columns)
        if n > n_max:
            raise ConfigError(
                f"{name} {d:g} s: {n} samples at {ts * 1e3:g} ms would not fit in memory "
                f"(at most {n_max} samples, {MAX_TRACE_BYTES >> 30} GiB); choose <= {n_max * ts:.0f} s"
            )
    return int(n)


def nonempty_path(name: str, value: str) -> str:
    """`value` unless it is empty (an empty path would silently mean the current directory)."""
    if not isinstance(value, str):
        raise TypeError(f"{name} must be a path, got {type(value).__name__}")
    if not value.strip():
        raise ConfigError(f"{name} {value!r}: must not be empty (an empty path would mean the current directory)")
    return value
