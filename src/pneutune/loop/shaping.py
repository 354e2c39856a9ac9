"""Reference shaping: the reference a controller is given, from the run's reference signal and the first reading.

``origin + reference(t)`` (`ReferenceShaper.raw`: what the supervisor's ``check_input`` checks), kept inside the
soft limits and ramped for a load that lifts off an end stop (`ReferenceShaper.shape`: what the controller gets).
"""

from __future__ import annotations

import math
from collections.abc import Callable


class ReferenceShaper:
    """The reference the controller is given at run time t.

    ``origin + reference(t)``, the origin being the first position read (a rig run's references
    are offsets from where the load stands) or a fixed one (0 mm: an absolute reference); kept
    within ``[lo, hi]`` so the controller is never asked to go where the supervisor trips; and a
    load that starts on an end stop lifts off along a ramp at `rate_mm_s` from its first reading
    until it meets that reference (an approach also where a moving reference crosses the ramp: `_ramp_step`).
    """

    def __init__(
        self,
        reference: Callable[[float], float],
        lo: float,
        hi: float,
        origin_mm: float | None,
        rate_mm_s: float,
        approach: bool = False,
    ) -> None:
        self.reference = reference
        self.approach = approach  #: ramp from the first reading to the reference wherever the load starts
        self.lo, self.hi = lo, hi
        self.origin_mm = math.nan if origin_mm is None else float(origin_mm)
        self.first_mm = math.nan  #: the first finite position read (mm)
        self.rate_mm_s = rate_mm_s
        self.ramp_mm: float | None = None  #: None before the first call; inf once the ramp has met the reference
        #: the reference (after the limits) of the last `shape` call on the ramp, and its step from the one before
        self._last = (math.nan, math.nan)

    def observe(self, position_mm: float) -> bool:
        """Note a reading; True when it is the first finite one (it fixes a free origin)."""
        if not (math.isnan(self.first_mm) and math.isfinite(position_mm)):
            return False
        self.first_mm = position_mm
        if math.isnan(self.origin_mm):
            self.origin_mm = position_mm
        return True

    def raw(self, t: float) -> float:
        """The reference (mm) for run time `t` (s) before any limit: ``origin + reference(t)``.

        `shape` keeps a finite one finite and passes a non-finite one through unchanged, so checking this value
        is checking the controller's."""
        return self.origin_mm + self.reference(t)

    def shape(self, r: float, lifting_off: bool, period_s: float) -> float:
        """The raw reference `r` (mm) kept inside ``[lo, hi]`` and, from the first call, along the lift-off ramp."""
        if not math.isfinite(r):  # left as it is for the supervisor: clamping would turn a NaN into a limit
            return r
        r = min(self.hi, max(self.lo, r))
        if self.ramp_mm is None:  # first reading: a load on an end stop (or any, approaching) moves along a ramp
            self.ramp_mm = self.first_mm if (lifting_off or self.approach) else math.inf
        if math.isfinite(self.ramp_mm):  # ...at the lift-off rate until it meets the reference
            raw = r
            r, self.ramp_mm = _ramp_step(self.ramp_mm, r, self._last, self.rate_mm_s * period_s, self.approach)
            self._last = (raw, raw - self._last[0])
        return r

    @property
    def approaching(self) -> bool:
        """True while an approach (``approach``) still moves the reference along the ramp to the run's start.

        After a `shape` call: the reference just given was on the ramp and the next one will be too.  A slow,
        constant-speed slide: on a sealed cylinder the seal's sliding friction acts against it all along.
        """
        return self.approach and self.ramp_mm is not None and math.isfinite(self.ramp_mm)

    def __call__(self, t: float, lifting_off: bool, period_s: float) -> float:
        """The reference (mm) for run time `t` (s): `raw`, then `shape`."""
        return self.shape(self.raw(t), lifting_off, period_s)

    def ahead(self, t: float, n: int, period_s: float) -> tuple[float, ...]:
        """The reference of the `n` samples after run time `t` (s), as `__call__` will give it (no state changed).

        Called after `__call__` for `t`: the lift-off ramp, if still running, is continued from where it is.
        """
        out = []
        ramp, last = self.ramp_mm, self._last
        dr = self.rate_mm_s * period_s
        for i in range(1, n + 1):
            r = self.origin_mm + self.reference(t + i * period_s)
            if math.isfinite(r):
                r = min(self.hi, max(self.lo, r))
                if ramp is not None and math.isfinite(ramp):
                    raw = r
                    r, ramp = _ramp_step(ramp, r, last, dr, self.approach)
                    last = (raw, raw - last[0])
            out.append(r)
        return tuple(out)


def _ramp_step(ramp: float, r: float, last: tuple[float, float], dr: float, approach: bool) -> tuple[float, float]:
    """One sample of the ramp at `ramp` (mm) towards the reference `r` by at most `dr`: (the reference given, the
    ramp after it, inf once it has met `r`).  `last`: the reference of the sample before and its step from the one
    before that.

    It meets `r` when it reaches it; an approach (``approach``) also when a moving reference has passed the ramp
    since the last sample: a fast reference (issue 22's sine 30 mm @ 0.5 Hz, 3.4 mm per sample past a ramp of
    0.18) lands within `dr` of the ramp seldom, and the approach chased it along a small triangle for 14-16 s of
    the run; handed over at the crossing, the reference steps by less than its own move over that sample.
    "Moving": its step changed by less than half of itself since the sample before (a sine's, by its phase
    advance, 0.11 of itself at the crossing); a reference that jumps across the ramp (a square's step, from a
    still one) is not met there, the approach keeps the ramp's speed to it, as before."""
    prev, step = last
    crossed = approach and math.isfinite(prev) and (r - ramp) * (prev - ramp) < 0.0
    if crossed:
        now = r - prev
        crossed = math.isfinite(step) and abs(now - step) < 0.5 * abs(now)
    nxt = min(ramp + dr, r) if r >= ramp else max(ramp - dr, r)
    if crossed or nxt == r:
        return r, math.inf
    return nxt, nxt
