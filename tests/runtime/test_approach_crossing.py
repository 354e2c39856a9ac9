"""Issue 22 (the session path's fast sine): an approach along the lift-off ramp hands over to a fast reference
where it crosses the ramp, not only where it lands within one step of it (`pneutune.loop.ReferenceShaper`)."""

from __future__ import annotations

import math

import pytest

from pneutune.loop import ReferenceShaper

TS = 0.0365  #: the nominal lip seal's sample time (s)
RATE = 5.0  #: the lift-off / approach rate (mm/s, the supervisor's default)


def _fast_sine(t: float) -> float:
    """Issue 22's sine 30 mm @ 0.5 Hz (peak speed 94 mm/s, 3.4 mm per sample)."""
    return 30.0 * math.sin(math.pi * t)


def _given(shaper: ReferenceShaper, n: int) -> list[float]:
    """The references `shaper` gives over `n` samples, each checked against the `ahead` of the sample before."""
    out, ahead = [], None
    for k in range(n):
        r = shaper(k * TS, False, TS)
        if ahead is not None:
            assert r == pytest.approx(ahead[0], abs=1e-12)  # the preview is the next sample's, crossing and all
        ahead = shaper.ahead(k * TS, 3, TS)
        out.append(r)
    return out


def test_an_approach_meets_a_fast_sine_where_it_crosses_the_ramp():
    sh = ReferenceShaper(_fast_sine, -math.inf, math.inf, 0.0, RATE, approach=True)
    sh.observe(1.3)  # the load left 1.3 mm off the centre by the run before
    given = _given(sh, 80)
    done = next(k for k in range(80) if given[k] == pytest.approx(_fast_sine(k * TS), abs=0.0))
    # handed over where the sine passes the ramp moving (two samples of it seen), within its first half period
    assert done * TS < 1.0 and not sh.approaching
    assert abs(given[done] - given[done - 1]) <= abs(_fast_sine(done * TS) - _fast_sine((done - 1) * TS)) + 1e-12
    assert given[done:] == [_fast_sine(k * TS) for k in range(done, 80)]


def test_a_lift_off_without_an_approach_keeps_the_ramp_until_it_lands_on_the_reference():
    """The lift-off from an end stop (no approach: every simulation's start) is today's rule, bit for bit: a
    crossing alone does not end it."""
    sh = ReferenceShaper(_fast_sine, -math.inf, math.inf, 0.0, RATE, approach=False)
    sh.observe(1.3)
    given = [sh(k * TS, True, TS) for k in range(80)]
    ramp, old = 1.3, []
    for k in range(80):  # the rule before issue 22's crossing, written out
        r = _fast_sine(k * TS)
        if math.isfinite(ramp):
            nxt = min(ramp + RATE * TS, r) if r >= ramp else max(ramp - RATE * TS, r)
            r, ramp = nxt, (math.inf if nxt == r else nxt)
        old.append(r)
    assert given == old
    # still on the ramp after 80 samples (2.9 s), chasing the sine along a triangle at the ramp's rate
    steps = [abs(b - a) for a, b in zip(given[:-1], given[1:], strict=True)]
    assert math.isfinite(ramp) and max(steps) <= RATE * TS + 1e-12


def test_an_approach_to_a_still_reference_is_the_ramp_as_before():
    sh = ReferenceShaper(lambda t: 10.0, -math.inf, math.inf, 0.0, RATE, approach=True)
    sh.observe(0.0)
    given = [sh(k * TS, False, TS) for k in range(60)]
    assert given[:5] == pytest.approx([RATE * TS * (k + 1) for k in range(5)])
    assert given[-1] == 10.0 and not sh.approaching


def test_an_approach_keeps_the_ramp_to_a_square_that_jumps_across_it():
    """A jump across the ramp (a square's step from a still reference) is no crossing of a moving reference: the
    approach goes on at the ramp's speed, as before (from no knowledge a 30 mm jump at the approach's end threw the
    load onto the stop)."""
    square = lambda t: 15.0 if (t % 4.0) < 2.0 else -15.0  # noqa: E731  (a +-15 mm square at 0.25 Hz)
    sh = ReferenceShaper(square, -math.inf, math.inf, 0.0, RATE, approach=True)
    sh.observe(14.0)
    given = _given(sh, 120)  # the ramp meets +15 after 0.2 s, then follows the square's jumps
    assert given[10] == 15.0 and not sh.approaching
    sh = ReferenceShaper(square, -math.inf, math.inf, 0.0, RATE, approach=True)
    sh.observe(-14.0)  # below: the ramp climbs 5 mm/s toward +15; the jump to -15 at 2 s passes it
    given = _given(sh, 120)
    assert all(abs(b - a) <= RATE * TS + 1e-12 for a, b in zip(given[:-1], given[1:], strict=True))
    assert sh.approaching or given[-1] == -15.0
