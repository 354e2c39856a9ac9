"""One definition of how well a closed-loop run went: shared by `pneutune sweep`, the report and the tests.

Every number is computed from a trace (`pneutune.simulation.Trace`, or any mapping of
column name to array with at least ``time_s``, ``reference_mm`` and ``position_mm``).

Position
    y is the true position ``true_position_mm`` when the trace has it (the twin), else the
    measured ``position_mm`` (a real rig's log): the metrics judge where the load went, not
    the sensor noise.  r is ``reference_mm``; the error is e = r - y.

Steps and holds (`step_segments`)
    The reference is cut into holds: maximal runs of constant r.  Each change of r that is
    followed by a hold of at least `MIN_HOLD_SAMPLES` samples is a step, from the old level to
    the new one; its hold runs until the next change.  A last hold cut short by the end of the
    trace (shorter than 0.9 x the median of the other holds) is dropped: its response is
    unfinished.  A sine reference has no holds, so its step metrics are NaN.  "After settle"
    means steps whose change happens at t >= settle_s.

The metrics (`compute_metrics`; NaN when the trace cannot tell)
    rms_error_mm
        sqrt(mean(e^2)) over the samples at t >= settle_s.
    max_abs_error_mm
        max |e| over the samples at t >= settle_s.
    overshoot_up_pct, overshoot_down_pct
        Worst over the upward (downward) steps after settle: the peak of y beyond the new
        level in the step's direction during the hold, in % of the step size |r_new - r_old|;
        0 when y never passes the new level.  NaN when there is no such step.
    steady_error_mm
        Median over the steps after settle of |mean(y - r)| over the last quarter of each hold.
    limit_cycle_mm
        Median over the steps after settle of the peak-to-peak of y over the last quarter of
        each hold, after removing the straight line fitted to it (a slow creep towards the
        level is not a cycle).  limit_cycle_min_level_mm: per target level, the median of those
        peak-to-peaks; then the smallest over the levels.  It exceeds a threshold exactly when
        the load is still oscillating at the end of the holds on every level (`classify`): a
        sustained cycle, or a ring so lightly damped that the load never comes to rest between
        steps (P control at Kp = 2.5 on the Airpel keeps ~1.4 mm of its ring after 1.5 s).
    rise_time_s, rise_time_up_s, rise_time_down_s
        Median over the steps after settle (all, upward, downward) of the 10-90 % rise time:
        from the first sample where y has covered 10 % of the step (from r_old towards r_new)
        to the first where it has covered 90 %.  Steps that never reach 90 % are left out.
    steps_after_settle, steps_followed_frac
        Number of steps after settle, and the fraction of them the load followed: it moved at
        least half the step size in the step's direction from where it was at the change.
    stop_contacts, stop_contact_after_settle, last_stop_contact_s
        Contact with an end stop: y within `STOP_BAND_MM` (0.05 mm) of 0 or of the stroke
        (the top only when ``stroke_mm`` is given).  The number of contacts (entries into the
        band over the whole run), whether any sample at t >= settle_s is in contact, and the
        time of the last sample in contact (NaN when none).
    ringing_kpa
        Command ringing: RMS over t >= settle_s of the second difference of u' divided by 4,
        (u'[k] - 2 u'[k-1] + u'[k-2]) / 4 (kPa).  For a chatter u' = c + A (-1)^k at the
        Nyquist frequency it is A exactly; a sinusoid of amplitude A at w counts A sin^2(w Ts/2)
        / sqrt(2), so slow motion and steps count little.
    refused_redesigns, refused_after_settle, refused_after_s
        From the cumulative counter ``rejected_designs`` (the self-tuner's refused designs): the
        total over the run, the number refused at t >= settle_s, and the time (s) of the last
        refusal (none was refused after it; 0 when none was refused).  NaN when the trace has no
        such counter (controllers that never redesign).
    balance_error_pct
        (final balance estimate - true balance) / true balance x 100, signed: the last finite
        ``balance_kpa`` against ``true_balance_kpa`` (the twin's M g / A1).  NaN when either is
        unknown.
    diverged
        Any non-finite y or u', or |e| larger than the stroke at any sample.

Moves and "move complete" (`move_segments`, `move_metrics`; issue 21)
    A move is what the reference does between two holds of at least `MIN_HOLD_SAMPLES`
    samples: from the first sample off the old level (k0) to the first sample at the new one
    (the profile's end, k_end); a step is a move of zero duration (k0 = k_end), a motion profile
    (`pneutune.reference.TrapezoidalMove`, a CSV ramp) one of several samples.  A sine has no
    holds, hence no moves.  Per move:
    error during the move
        max |e| over the samples k0..k_end while the profile moves; NaN for a step (nothing moves).
    overshoot past the target
        max(0, peak of y beyond the target in the move's direction), from k0 to the end of the
        hold at the target (mm).
    settling time
        Festo CMAX's "exact stop": a tolerance band about the target and a monitoring time.  The
        time from the profile's end to the first sample from which y stays inside +-band for at
        least the monitoring time (0 when it is already there at the end); the move is complete
        one monitoring time later.  NaN when that never happens before the hold at the target ends.
    `move_metrics` reports, over the moves that start at t >= settle_s, the number of moves, the
    worst error during a move, the worst overshoot, the worst settling time of the completed
    moves and how many completed.

The start (`start_metrics`; issue 21)
    How the run began, judged before the first change of the reference (the reference is held
    there; or before `until_s`): the stop contacts (entries into the stop band, as above), the
    soft-limit passages (entries of y below `SOFT_LIMIT_MARGIN_MM` or above the stroke less it:
    where the runtime's supervisor trips) and the largest excursion |y - r| from the held
    reference; and the soft-limit passages over the whole run.

Classification (`classify`, thresholds in `Spec`)
    Hard failure, any of: diverged; stuck (there are steps after settle and the load followed
    none of them); stop contact after settle; limit cycle on every level
    (limit_cycle_min_level_mm > Spec.limit_cycle_pp_mm).
    Spec failure: a hard failure, or worst overshoot (up or down) > Spec.max_overshoot_pct, or
    steady error > Spec.max_steady_error_mm, or RMS error > Spec.max_rms_error_mm.  A metric
    that is NaN (nothing to judge, e.g. no steps) is not checked.
    Defaults (`SPECS`) are issue 9's envelope spec: worst overshoot <= 25 %, median steady error
    <= 0.2 mm for the Airpel air bearing, <= 1.0 mm for the lip seal; a limit cycle counts when
    its peak-to-peak exceeds twice the steady-error allowance (its amplitude exceeds it).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any, NamedTuple, cast

import numpy as np
from numpy.typing import ArrayLike

from pneutune._typing import FloatArray

#: Shortest hold (samples) after a change of the reference for the change to count as a step.
MIN_HOLD_SAMPLES = 4
#: Distance (mm) from an end of the stroke within which the load is in contact with the stop.
STOP_BAND_MM = 0.05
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


def rise_time(time_s: ArrayLike, fraction: ArrayLike, *, interpolate: bool = False) -> float:
    """10-90 % rise time of a normalised step response (`fraction`: 0 at the start, 1 at the reference), in s.

    By default the time between the first samples at or past 10 % and 90 % (what the sweeps and the
    controllers' metrics report); ``interpolate=True`` interpolates linearly between the samples either side of
    each crossing (what the paper's figures report: finer than one sample). NaN if 90 % is never reached.
    """
    t = np.asarray(time_s, dtype=float)
    s = np.asarray(fraction, dtype=float)

    def first(level: float) -> float:
        idx = np.nonzero(s >= level)[0]
        if not idx.size:
            return math.nan
        i = int(idx[0])
        if not interpolate or i == 0 or s[i] == s[i - 1]:
            return float(t[i])
        return float(t[i - 1] + (level - s[i - 1]) / (s[i] - s[i - 1]) * (t[i] - t[i - 1]))

    return float(first(0.9) - first(0.1))


def _rise_time(t: FloatArray, y: FloatArray, s: Step) -> float:
    return rise_time(t[s.k : s.k_end], (y[s.k : s.k_end] - s.from_mm) / s.size_mm)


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
) -> dict[str, float | bool]:
    """Every metric of the module docstring for one trace, keyed as `METRIC_NAMES`.

    `trace` is a `Trace` or a mapping of columns: ``reference_mm`` and ``position_mm``
    required, ``time_s`` too unless a sample time is known (`sample_time_s`, or the Trace's
    ``sample_time``: then t = k Ts); ``true_position_mm``, ``u_prime_kpa``, ``balance_kpa`` and
    ``rejected_designs`` used when present.  `stroke_mm` enables the top-stop and divergence
    checks; `true_balance_kpa` the balance error.  A log with I/O-miss rows (NaN position)
    counts as diverged: pass its unbroken stretch.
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

        # --- steps ------------------------------------------------------------------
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
            rt = _rise_time(t, y, s)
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

        # --- end stops ----------------------------------------------------------------
        contact = y <= STOP_BAND_MM
        if stroke_mm is not None:
            contact |= y >= stroke_mm - STOP_BAND_MM
        entries = np.count_nonzero(contact[1:] & ~contact[:-1]) + int(bool(n and contact[0]))
        out["stop_contacts"] = float(entries)
        out["stop_contact_after_settle"] = bool((contact & after).any())
        out["last_stop_contact_s"] = float(t[np.nonzero(contact)[0][-1]]) if contact.any() else math.nan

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


# --- moves and "move complete" (issue 21; the module docstring's "Moves") -------------------------------------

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


def _holds(r: FloatArray) -> tuple[np.ndarray, np.ndarray]:
    """(starts, ends) of the maximal runs of constant r (relative tolerance 1e-9)."""
    n = len(r)
    tol = 1e-9 * np.maximum(1.0, np.abs(r[:-1]))
    # a NaN reference sample starts a new hold on both sides, so it never joins a level
    change = ~(np.abs(np.diff(r)) <= tol)
    starts = np.concatenate(([0], np.nonzero(change)[0] + 1))
    ends = np.concatenate((starts[1:], [n]))
    return starts, ends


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


# --- the start (issue 21; the module docstring's "The start") -------------------------------------------------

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
