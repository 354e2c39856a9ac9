"""How well a run went: the step, tracking, stop, command and estimator metrics and the hard / spec
classification (`pneutune.metrics`' docstring defines each)."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any, NamedTuple, cast

import numpy as np
from numpy.typing import ArrayLike

from pneutune._typing import FloatArray
from pneutune.metrics._trace import (
    MIN_HOLD_SAMPLES,
    STOP_BAND_MM,
    _col,
    _columns,
    _holds,
    _reference_time_position,
    _time,
)

#: Fraction of the step size the load must move, in the step's direction, to have followed it.
FOLLOW_FRACTION = 0.5

#: Names of the numbers `compute_metrics` returns, in order (floats; the flags are bools).
METRIC_NAMES = (
    "rms_error_mm",
    "max_abs_error_mm",
    "overshoot_up_pct",
    "overshoot_down_pct",
    "steady_error_mm",
    "limit_cycle_mm",
    "limit_cycle_min_level_mm",
    "rise_time_s",
    "rise_time_up_s",
    "rise_time_down_s",
    "steps_after_settle",
    "steps_followed_frac",
    "stop_contacts",
    "stop_contact_after_settle",
    "last_stop_contact_s",
    "ringing_kpa",
    "refused_redesigns",
    "refused_after_settle",
    "refused_after_s",
    "balance_error_pct",
    "diverged",
)
#: The metrics that are flags (bool) rather than numbers.
FLAG_NAMES = ("stop_contact_after_settle", "diverged")


@dataclass(frozen=True)
class Spec:
    """Thresholds of the classification (see the module docstring); all in the named units."""

    max_overshoot_pct: float = 25.0  #: worst overshoot allowed, up or down (%)
    max_steady_error_mm: float = 0.2  #: median steady error allowed (mm)
    max_rms_error_mm: float = math.inf  #: RMS error after settle allowed (mm); no limit by default
    limit_cycle_pp_mm: float = 0.4  #: peak-to-peak on every level above which the run limit-cycles (mm)

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or math.isnan(v) or v < 0:
                raise ValueError(f"Spec.{f.name} must be a number >= 0, got {v!r}")


#: Issue 9's spec per cylinder preset name; any other cylinder gets `Spec()`.
SPECS: dict[str, Spec] = {
    "airpel": Spec(max_steady_error_mm=0.2, limit_cycle_pp_mm=0.4),
    "lip-seal": Spec(max_steady_error_mm=1.0, limit_cycle_pp_mm=2.0),
}


class Step(NamedTuple):
    """One step of the reference and its hold (indices into the trace; times in s)."""

    k: int  #: first sample at the new level
    k_end: int  #: one past the last sample of the hold
    t_s: float  #: time of the change
    t_end_s: float  #: time of the hold's last sample
    from_mm: float  #: level before the change
    to_mm: float  #: level after the change

    @property
    def size_mm(self) -> float:
        """Signed step size r_new - r_old (mm): > 0 up, < 0 down."""
        return self.to_mm - self.from_mm


def step_segments(trace: object, *, sample_time_s: float | None = None) -> list[Step]:
    """The steps of the trace's reference and their holds (module docstring: "Steps and holds")."""
    data, ts = _columns(trace)
    if "reference_mm" not in data:
        raise ValueError("a trace needs a reference_mm column")
    r = cast(FloatArray, _col(data, "reference_mm"))  # present: checked above
    t = _time(data, sample_time_s or ts, len(r))
    if len(t) != len(r):
        raise ValueError(f"trace column 'reference_mm' has {len(r)} samples, time_s has {len(t)}")
    return _steps(t, r)


def _steps(t: FloatArray, r: FloatArray) -> list[Step]:
    n = len(r)
    if n < 2:
        return []
    starts, ends = _holds(r)
    steps = []
    for i in range(1, len(starts)):
        k, k_end = int(starts[i]), int(ends[i])
        r_old, r_new = r[k - 1], r[k]
        if k_end - k < MIN_HOLD_SAMPLES or not (math.isfinite(r_old) and math.isfinite(r_new)):
            continue
        # the level left must have been held too (the trace's first level excepted), or this is
        # the end of a ramp, not a step
        if i > 1 and int(ends[i - 1]) - int(starts[i - 1]) < MIN_HOLD_SAMPLES:
            continue
        steps.append(Step(k, k_end, float(t[k]), float(t[k_end - 1]), float(r_old), float(r_new)))
    if len(steps) > 1 and steps[-1].k_end == n:
        full = np.median([s.k_end - s.k for s in steps[:-1]])
        if steps[-1].k_end - steps[-1].k < 0.9 * full:
            steps.pop()
    return steps


def _last_quarter(s: Step) -> slice:
    """The last quarter of the hold, at least 2 samples."""
    m = max(2, (s.k_end - s.k) // 4)
    return slice(max(s.k, s.k_end - m), s.k_end)


def _detrended_ptp(t: FloatArray, y: FloatArray) -> float:
    """Peak-to-peak of y about the straight line fitted to it (creep removed)."""
    if len(y) < 3:
        return float(np.ptp(y)) if len(y) else math.nan
    tc = t - t.mean()
    denom = float(np.dot(tc, tc))
    slope = float(np.dot(tc, y - y.mean())) / denom if denom > 0 else 0.0
    return float(np.ptp(y - slope * tc))


def crossing_time(time_s: ArrayLike, fraction: ArrayLike, level: float, *, interpolate: bool = False) -> float:
    """First time (s) a normalised step response (`fraction`: 0 at the start, 1 at the reference) reaches `level`:
    the first sample at or past it, or with ``interpolate=True`` the linear interpolation between the samples either
    side of the crossing (finer than one sample). NaN if it never does."""
    t = np.asarray(time_s, dtype=float)
    s = np.asarray(fraction, dtype=float)
    idx = np.nonzero(s >= level)[0]
    if not idx.size:
        return math.nan
    i = int(idx[0])
    if not interpolate or i == 0 or s[i] == s[i - 1]:
        return float(t[i])
    return float(t[i - 1] + (level - s[i - 1]) / (s[i] - s[i - 1]) * (t[i] - t[i - 1]))


def rise_time(time_s: ArrayLike, fraction: ArrayLike, *, interpolate: bool = False) -> float:
    """10-90 % rise time of a normalised step response (`fraction`: 0 at the start, 1 at the reference), in s.

    By default the time between the first samples at or past 10 % and 90 % (what the sweeps and the
    controllers' metrics report); ``interpolate=True`` interpolates linearly between the samples either side of
    each crossing (`crossing_time`; what the paper's figures and the minimum-time bound report: finer than one
    sample). NaN if 90 % is never reached.
    """
    return float(
        crossing_time(time_s, fraction, 0.9, interpolate=interpolate)
        - crossing_time(time_s, fraction, 0.1, interpolate=interpolate)
    )


def _rise_time(t: FloatArray, y: FloatArray, s: Step, interpolate: bool = False) -> float:
    return rise_time(t[s.k : s.k_end], (y[s.k : s.k_end] - s.from_mm) / s.size_mm, interpolate=interpolate)


def _median(values: Iterable[float]) -> float:
    v = [x for x in values if math.isfinite(x)]
    return float(np.median(v)) if v else math.nan


def _worst(values: Sequence[float]) -> float:
    return float(max(values)) if values else math.nan


def compute_metrics(
    trace: object,
    *,
    settle_s: float = 10.0,
    stroke_mm: float | None = None,
    true_balance_kpa: float | None = None,
    sample_time_s: float | None = None,
    interpolate_rise: bool = False,
) -> dict[str, float | bool]:
    """Every metric of the module docstring for one trace, keyed as `METRIC_NAMES`.

    `trace` is a `Trace` or a mapping of columns: ``reference_mm`` and ``position_mm``
    required, ``time_s`` too unless a sample time is known (`sample_time_s`, or the Trace's
    ``sample_time``: then t = k Ts); ``true_position_mm``, ``u_prime_kpa``, ``balance_kpa`` and
    ``rejected_designs`` used when present.  `stroke_mm` enables the top-stop and divergence
    checks; `true_balance_kpa` the balance error.  A log with I/O-miss rows (NaN position)
    counts as diverged: pass its unbroken stretch.  `interpolate_rise` interpolates the rise times' crossings
    (`rise_time(interpolate=True)`), for a comparison with an interpolated rise such as the minimum-time bound;
    by default they count whole samples, as the module docstring says.
    """
    data, ts = _columns(trace)
    r, t, y = _reference_time_position(data, sample_time_s or ts)
    n = len(r)
    u = _col(data, "u_prime_kpa", n)
    after = t >= settle_s
    out: dict[str, float | bool] = {name: math.nan for name in METRIC_NAMES}

    with np.errstate(invalid="ignore", over="ignore"):
        e = r - y
        out["diverged"] = bool(
            not np.isfinite(y).all()
            or (u is not None and not np.isfinite(u).all())
            or (stroke_mm is not None and bool((np.abs(e) > stroke_mm).any()))
        )
        if after.any():
            ea = e[after]
            out["rms_error_mm"] = float(np.sqrt(np.mean(ea * ea)))
            out["max_abs_error_mm"] = float(np.max(np.abs(ea)))

        out.update(_step_metrics(t, r, y, settle_s, interpolate_rise))

        # --- end stops ----------------------------------------------------------------
        contact = y <= STOP_BAND_MM
        if stroke_mm is not None:
            contact |= y >= stroke_mm - STOP_BAND_MM
        entries = np.count_nonzero(contact[1:] & ~contact[:-1]) + int(bool(n and contact[0]))
        out["stop_contacts"] = float(entries)
        out["stop_contact_after_settle"] = bool((contact & after).any())
        out["last_stop_contact_s"] = float(t[np.nonzero(contact)[0][-1]]) if contact.any() else math.nan

        out.update(_command_and_estimator(data, t, u, after, n, settle_s, true_balance_kpa))
    return out


def _step_metrics(t: FloatArray, r: FloatArray, y: FloatArray, settle_s: float, interpolate: bool) -> dict[str, float]:
    """The step metrics of `compute_metrics` (overshoot, steady error, limit cycle, rise time, steps followed)."""
    out: dict[str, float] = {}
    steps = [s for s in _steps(t, r) if s.t_s >= settle_s]
    out["steps_after_settle"] = float(len(steps))
    up_os: list[float] = []
    down_os: list[float] = []
    steady: list[float] = []
    pp: list[float] = []
    rise: list[float] = []
    rise_up: list[float] = []
    rise_down: list[float] = []
    level_pp: dict[float, list[float]] = {}  # target level -> last-quarter peak-to-peaks
    followed = 0
    for s in steps:
        hold = y[s.k : s.k_end]
        sign = 1.0 if s.size_mm > 0 else -1.0
        size = abs(s.size_mm)
        beyond = float(np.max(sign * (hold - s.to_mm)))
        (up_os if sign > 0 else down_os).append(max(0.0, beyond) / size * 100.0)
        y_at_change = y[s.k - 1]
        if float(np.max(sign * (hold - y_at_change))) >= FOLLOW_FRACTION * size:
            followed += 1
        q = _last_quarter(s)
        steady.append(abs(float(np.mean(y[q] - r[q]))))
        p = _detrended_ptp(t[q], y[q])
        pp.append(p)
        level_pp.setdefault(round(s.to_mm, 6), []).append(p)
        rt = _rise_time(t, y, s, interpolate)
        rise.append(rt)
        (rise_up if sign > 0 else rise_down).append(rt)
    out["overshoot_up_pct"] = _worst(up_os)
    out["overshoot_down_pct"] = _worst(down_os)
    out["steady_error_mm"] = _median(steady)
    out["limit_cycle_mm"] = _median(pp)
    if level_pp:
        out["limit_cycle_min_level_mm"] = min(_median(v) for v in level_pp.values())
    out["rise_time_s"] = _median(rise)
    out["rise_time_up_s"] = _median(rise_up)
    out["rise_time_down_s"] = _median(rise_down)
    out["steps_followed_frac"] = followed / len(steps) if steps else math.nan
    return out


def _command_and_estimator(
    data: Mapping[str, Any],
    t: FloatArray,
    u: FloatArray | None,
    after: np.ndarray,
    n: int,
    settle_s: float,
    true_balance_kpa: float | None,
) -> dict[str, float]:
    """The command ringing, the refused redesigns and the balance error of `compute_metrics` (those the trace can
    tell)."""
    out: dict[str, float] = {}
    # --- command ------------------------------------------------------------------
    if u is not None and n >= 3:
        d2 = (u[2:] - 2.0 * u[1:-1] + u[:-2]) / 4.0
        d2 = d2[after[2:]]
        if d2.size:
            out["ringing_kpa"] = float(np.sqrt(np.mean(d2 * d2)))

    # --- estimator ----------------------------------------------------------------
    rej = _col(data, "rejected_designs", n)
    if rej is not None and np.isfinite(rej).any():
        fin = np.isfinite(rej)
        rej_f, t_f = rej[fin], t[fin]
        out["refused_redesigns"] = float(rej_f[-1])
        before = rej_f[t_f < settle_s]
        out["refused_after_settle"] = float(rej_f[-1] - (before[-1] if before.size else 0.0))
        inc = np.nonzero(np.diff(np.concatenate(([0.0], rej_f))) > 0)[0]
        out["refused_after_s"] = float(t_f[inc[-1]]) if inc.size else 0.0
    bal = _col(data, "balance_kpa", n)
    if bal is not None and true_balance_kpa is not None and true_balance_kpa != 0:
        fin = bal[np.isfinite(bal)]
        if fin.size:
            out["balance_error_pct"] = float((fin[-1] - true_balance_kpa) / true_balance_kpa * 100.0)
    return out


def classify(metrics: Mapping[str, float | bool], spec: Spec | None = None) -> tuple[bool, bool, list[str]]:
    """(hard_failure, spec_failure, reasons) of one run's metrics under `spec` (default `Spec()`).

    A hard failure is also a spec failure.  `reasons` says each failed check with its number.
    """
    spec = Spec() if spec is None else spec

    def num(name: str) -> float:
        v = metrics.get(name, math.nan)
        return float(v) if v is not None else math.nan

    hard: list[str] = []
    if metrics.get("diverged"):
        hard.append("diverged")
    if num("steps_after_settle") > 0 and num("steps_followed_frac") == 0:
        hard.append("stuck: followed none of the steps after settling")
    if metrics.get("stop_contact_after_settle"):
        hard.append(f"stop contact after settling (last at {num('last_stop_contact_s'):.2f} s)")
    lc = num("limit_cycle_min_level_mm")
    if lc > spec.limit_cycle_pp_mm:
        hard.append(f"limit cycle on every level ({lc:.3g} mm peak-to-peak > {spec.limit_cycle_pp_mm:g} mm)")
    soft: list[str] = []
    for name, direction in (("overshoot_up_pct", "up"), ("overshoot_down_pct", "down")):
        v = num(name)
        if v > spec.max_overshoot_pct:
            soft.append(f"overshoot {direction} {v:.3g} % > {spec.max_overshoot_pct:g} %")
    v = num("steady_error_mm")
    if v > spec.max_steady_error_mm:
        soft.append(f"steady error {v:.3g} mm > {spec.max_steady_error_mm:g} mm")
    v = num("rms_error_mm")
    if v > spec.max_rms_error_mm:
        soft.append(f"RMS error {v:.3g} mm > {spec.max_rms_error_mm:g} mm")
    return bool(hard), bool(hard or soft), hard + soft
