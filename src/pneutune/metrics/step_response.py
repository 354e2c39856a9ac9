"""The paper's figures' step response: overshoot, 10-90 % rise and steady error of one step in a window.

Used by the figures (`pneutune.experiments.fig05` and those built on it); moved here from
`pneutune.experiments.base` (issue 24) so every metric lives in `pneutune.metrics`.  It differs from
`compute_metrics`' step metrics on purpose, as the paper's figures read a step:
- overshoot (%): peak excursion past the new reference, as a percentage of the step
  actually travelled (from the position at the step to the new reference), where
  `compute_metrics` takes the reference's step size;
- rise time (s): time from 10 % to 90 % of that travel (first crossings, each interpolated
  linearly between the two samples around it, `rise_time(interpolate=True)`, so it is not
  quantised to the sample time), where `compute_metrics` counts whole samples (unless `interpolate_rise`);
- steady-state error (mm): |mean position over the last quarter of the step's window
  minus the reference|;
- RMS error (mm): root mean square of reference minus measured position (`rms`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from pneutune.metrics.run import rise_time


@dataclass(frozen=True)
class StepMetrics:
    """Response to one step of the reference (see the module docstring for definitions)."""

    direction: str  #: "up" or "down"
    overshoot_pct: float
    rise_time_s: float
    steady_state_error_mm: float


def step_metrics(
    time_s: ArrayLike, position_mm: ArrayLike, reference_mm: ArrayLike, t_step: float, t_end: float
) -> StepMetrics:
    """Overshoot, 10-90 % rise time and steady-state error of the step at `t_step` (window to `t_end`)."""
    t = np.asarray(time_s)
    y = np.asarray(position_mm)
    r = np.asarray(reference_mm)
    win = (t >= t_step) & (t < t_end)
    if win.sum() < 8:
        raise ValueError(f"step window {t_step}..{t_end} s holds too few samples")
    k0 = int(np.argmax(win))
    y0 = y[max(k0 - 1, 0)]
    r1 = r[k0]
    travel = r1 - y0
    if travel == 0:
        raise ValueError(f"no step at t = {t_step} s")
    s = (y[win] - y0) / travel  # normalised response, 1 = at the reference
    tw = t[win]
    overshoot = max(0.0, float(s.max()) - 1.0) * 100.0

    rise = rise_time(tw, s, interpolate=True)
    tail = y[win][-max(2, win.sum() // 4) :]
    return StepMetrics("up" if travel > 0 else "down", overshoot, rise, float(abs(tail.mean() - r1)))


def rms(x: ArrayLike) -> float:
    """Root mean square of `x`."""
    a = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(a * a)))
