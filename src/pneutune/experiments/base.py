"""What every experiment returns, the shared context that caches runs, and response metrics.

Metric definitions (stated in the report too):
- overshoot (%): peak excursion past the new reference, as a percentage of the step
  actually travelled (from the position at the step to the new reference);
- rise time (s): time from 10 % to 90 % of that travel (first crossings, each interpolated
  linearly between the two samples around it, so it is not quantised to the sample time);
- steady-state error (mm): |mean position over the last quarter of the step's window
  minus the reference|;
- RMS error (mm): root mean square of reference minus measured position.
Every number says the step direction (up = lifting the load, filling the cap side).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pneutune.metrics import rise_time


@dataclass
class ExperimentResult:
    """One experiment's outcome: numbers, the paper's claim and whether it holds, traces, plots."""

    key: str  #: e.g. "fig05"
    title: str  #: heading in the report
    caption: str  #: what the experiment's figures show and how they were made
    claim: str  #: the paper's claim (or, beyond the paper, the question asked)
    metrics: dict[str, Mapping[str, Any]]  #: metrics.json groups (e.g. "fig05") -> name -> value (a float or a str)
    holds: bool | None  #: whether the claim holds on our numbers (None: no claim to test)
    verdict: str  #: one sentence: our numbers against the claim
    traces: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)  #: name -> columns
    plot: Callable[[ExperimentResult, Path], list[Path]] | None = None  #: writes the PNGs
    figures: list[Path] = field(default_factory=list)  #: PNGs written by `plot`
    captions: dict[str, str] = field(default_factory=dict)  #: figure stem (e.g. "fig15") -> its own caption
    #: the study's tables as the report draws them (`pneutune.report.tables.Matrix.to_json`); none: its
    #: metrics key by key
    tables: list[dict] = field(default_factory=list)


@dataclass
class Context:
    """Options shared by one reproduction, and a cache so each run is simulated once.

    `quick` shortens the runs (for tests); `seed` seeds every rig's sensor noise.
    """

    quick: bool = False
    seed: int = 0
    cache: dict[str, object] = field(default_factory=dict)

    def once(self, key: str, make: Callable[[], object]):
        """Return the cached value for `key`, computing it with `make()` the first time."""
        if key not in self.cache:
            self.cache[key] = make()
        return self.cache[key]


@dataclass(frozen=True)
class StepMetrics:
    """Response to one step of the reference (see the module docstring for definitions)."""

    direction: str  #: "up" or "down"
    overshoot_pct: float
    rise_time_s: float
    steady_state_error_mm: float


def step_metrics(time_s, position_mm, reference_mm, t_step: float, t_end: float) -> StepMetrics:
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


def rms(x) -> float:
    """Root mean square of `x`."""
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(x * x)))
