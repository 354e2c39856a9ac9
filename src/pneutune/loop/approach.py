"""What an approach does to the controller, sample by sample: one rule for the Python loop and the C loop.

An approach (`Runner`'s ``approach``) slides the reference from the first reading to the run's start along the
lift-off ramp (`ReferenceShaper`).  `Approach.step` says, at each sample, whether the sample is on the slide, whether
the controller's estimator is held through it (``mark_gap``: the sliding friction unknown), and whether the approach
ends here onto a reference at rest (``end_approach`` with the direction and that direction's friction).  It reads
only the shaper and the position read at the slide's first sample, so a run's steps are known before it runs:
`pneutune.simulation` plans the C loop's approach with it (`pneutune.embedded.loop.run_loop`'s ``approach``), the
`Runner` follows it live, and the two act at the same samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pneutune.loop.shaping import ReferenceShaper

__all__ = ["MIN_APPROACH_MM", "Approach", "ApproachStep", "held_half_mean"]

#: An approach shorter than this (mm) is no slide to hold the estimator through, nor to restart the balance from
#: (its pressures may be the rest's, not a slide's): 0.5 mm at 5 mm/s is ~3 samples,
#: and held through them the nominal lip seal's square +-2.5 mm overshot 12-20 % against 7-13 % unheld
#: (docs/runtime.md, "The two paths").
MIN_APPROACH_MM = 1.0


@dataclass(frozen=True)
class ApproachStep:
    """One sample's part in an approach."""

    slide: bool = False  #: the sample is on the slide: its chamber pressures count towards the held balance
    gap: bool = False  #: the controller's estimator is held this sample (``mark_gap``)
    #: the approach ends here onto a reference at rest: (direction +1 up / -1 down, that direction's friction, kPa)
    #: for ``end_approach`` with the mean pressures over the slide's second half; None otherwise
    end: tuple[int, float] | None = None


_NOTHING = ApproachStep()


class Approach:
    """One run's approach steps (`step`), from the sliding friction (up, down; kPa of u', magnitudes) or None.

    Without the friction the estimator is held on each slide sample on the way to a reference at rest (a square's
    first level, a step's start) when the slide is longer than `MIN_APPROACH_MM`: the seal's sliding friction is
    no part of the balance it should learn.  With it (a session: the friction is fed forward while the reference
    tracks, so the estimator keeps learning) the approach ends in ``end_approach`` — when it ends on a reference at
    rest (a sine is tracked on at once and its estimator has learnt through the slide) at least `MIN_APPROACH_MM`
    from where the slide began.
    """

    def __init__(self, friction_kpa: tuple[float, float] | None, period_s: float) -> None:
        self.friction_kpa = friction_kpa
        self.period_s = float(period_s)
        self.slide_n = 0  #: samples on the slide so far
        self.slide_from_mm: float | None = None  #: the position read at the slide's first sample (mm)
        self._closed = False  #: the slide has ended (one per run)

    def step(self, shaper: ReferenceShaper, position_mm: float, r: float, t: float) -> ApproachStep:
        """This sample's step: `shaper` after it shaped `r` (mm, the reference the controller gets) for run time
        `t` (s); `position_mm` the sample's reading (only the slide's first one is kept)."""
        if shaper.approaching:
            target = shaper.raw(t)
            long = abs(target - shaper.first_mm) >= MIN_APPROACH_MM
            # unknown, the slide's friction would go into the balance — on the way to a reference at rest (a
            # square's first level); one that moves (a sine) the law meets tracking, its data no slide's
            gap = self.friction_kpa is None and long and shaper.raw(t + self.period_s) == target
            self.slide_n += 1
            if self.slide_from_mm is None:
                self.slide_from_mm = position_mm
            return ApproachStep(slide=True, gap=gap)
        if self.slide_n == 0 or self._closed:
            return _NOTHING
        self._closed = True
        first = self.slide_from_mm if self.slide_from_mm is not None else math.nan
        friction = self.friction_kpa
        # only onto a reference at rest: one that moves on (a sine) is tracked at once, the slide's end no rest
        holds = shaper.ahead(t, 1, self.period_s)[0] == r
        if friction is not None and holds and abs(r - first) >= MIN_APPROACH_MM:  # a slide: NaN compares False
            up = r > first
            return ApproachStep(end=(1 if up else -1, friction[0] if up else friction[1]))
        return _NOTHING


def held_half_mean(slide: list[tuple[float, float]]) -> tuple[float, float]:
    """The mean chamber pressures (p1, p2 kPa) over the slide's second half (the first is the load getting up to
    speed), its non-finite readings left out; NaN, NaN when none is left.  Summed one by one from 0 in order, as
    pt_loop.c sums them (Python 3.12's `sum` compensates: it would differ in the last bits)."""
    s1 = s2 = 0.0
    n = 0
    for p1, p2 in slide[len(slide) // 2 :]:
        if math.isfinite(p1) and math.isfinite(p2):
            s1 += p1
            s2 += p2
            n += 1
    return (s1 / n, s2 / n) if n else (math.nan, math.nan)
