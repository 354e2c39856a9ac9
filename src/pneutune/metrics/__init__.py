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

The paper's figures' step response (`step_metrics`, `StepMetrics`, `rms`; `pneutune.metrics.step_response`)
    One step in a window as the figures read it: overshoot over the travel actually made, the interpolated
    10-90 % rise time (`rise_time(interpolate=True)`, `crossing_time`, also the minimum-time bound's), the
    steady error over the window's last quarter.

Where the code is: `run` (`compute_metrics`, `classify`, the steps), `moves`, `start`, `step_response`, and
`_trace` (the columns a trace is read from, its holds); every name is importable from `pneutune.metrics`.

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

from pneutune.metrics._trace import MIN_HOLD_SAMPLES, STOP_BAND_MM
from pneutune.metrics.moves import (
    MOVE_BAND_MM,
    MOVE_METRIC_NAMES,
    MOVE_MONITORING_S,
    Move,
    MoveResult,
    move_metrics,
    move_results,
    move_segments,
)
from pneutune.metrics.run import (
    FLAG_NAMES,
    FOLLOW_FRACTION,
    METRIC_NAMES,
    SPECS,
    Spec,
    Step,
    _last_quarter,
    classify,
    compute_metrics,
    crossing_time,
    rise_time,
    step_segments,
)
from pneutune.metrics.start import SOFT_LIMIT_MARGIN_MM, START_METRIC_NAMES, start_metrics
from pneutune.metrics.step_response import StepMetrics, rms, step_metrics

__all__ = [
    "FLAG_NAMES",
    "FOLLOW_FRACTION",
    "METRIC_NAMES",
    "MIN_HOLD_SAMPLES",
    "MOVE_BAND_MM",
    "MOVE_METRIC_NAMES",
    "MOVE_MONITORING_S",
    "SOFT_LIMIT_MARGIN_MM",
    "SPECS",
    "START_METRIC_NAMES",
    "STOP_BAND_MM",
    "Move",
    "MoveResult",
    "Spec",
    "Step",
    "StepMetrics",
    "_last_quarter",
    "classify",
    "compute_metrics",
    "crossing_time",
    "move_metrics",
    "move_results",
    "move_segments",
    "rise_time",
    "rms",
    "start_metrics",
    "step_metrics",
    "step_segments",
]
