"""Issues 21/22: a run that starts away from its centre (`run --centre`, the approach along the lift-off ramp) on
the lip seal — the estimator held through the slide without a session, the balance restarted from the slide's
pressures less the session's sliding friction with one (docs/runtime.md, "The two paths")."""

import dataclasses
import math

import numpy as np
import pytest

from pneutune.control import SelfTuningController
from pneutune.ident.friction import FrictionFit
from pneutune.loop.clock import FakeClock
from pneutune.metrics import compute_metrics
from pneutune.rig import preset
from pneutune.runtime.log import read_log
from pneutune.runtime.run_controller import approach_friction_kpa
from pneutune.runtime.session import prepare_run

CENTRE_MM = 40.0  # the nominal lip seal's mid-stroke


def worst_overshoot(tmp_path, start_mm: float) -> tuple[float, float]:
    """The worst overshoot (%) of a 20 s square +-2.5 mm @ 0.25 Hz about 40 mm after 8 s (three periods in), and
    the balance estimate at the end (kPa): default self-tuner, no session, seed 0, in process."""
    log = tmp_path / f"{start_mm:g}.csv"
    setup = prepare_run(
        cylinder="lip-seal",
        reference="square:2.5@0.25",
        duration_s=20.0,
        clock=FakeClock(),
        start_position_mm=start_mm,
        centre_mm=CENTRE_MM,
        log_path=log,
    )
    res = setup.runner.run()
    assert res.ok, res.trip
    d = read_log(log)
    m = compute_metrics(d, settle_s=8.0, stroke_mm=preset("lip-seal").stroke_mm)
    return max(float(m["overshoot_up_pct"]), float(m["overshoot_down_pct"])), float(d["balance_kpa"][-1])


def test_an_off_centre_start_overshoots_no_more_than_a_centred_one(tmp_path):
    """From 4.3 mm above or below the centre the approach is a slow slide against the seal; before the estimator
    was held through it, every later step one way overshot 26-52 % and the balance kept 6-11 kPa of friction."""
    centred, bal0 = worst_overshoot(tmp_path, CENTRE_MM)
    for start in (CENTRE_MM + 4.3, CENTRE_MM - 4.3):
        off, bal = worst_overshoot(tmp_path, start)
        assert off <= max(2.0 * centred, centred + 5.0), (start, off, centred)
        assert bal == pytest.approx(bal0, abs=3.0), (start, bal, bal0)  # no sliding friction kept in it


def _fit(**kw) -> FrictionFit:
    """A whole `FrictionFit` (the lip seal's commissioned figures, rounded) with `kw` over them."""
    base = dict(
        coulomb_up_n=6.65,
        coulomb_down_n=6.64,
        coulomb_n_per_kpa=0.0,
        pressure_sum_kpa=421.8,
        breakaway_n=9.32,
        breakaway_held_n=9.32,
        viscous_n_s_m=41.3,
        stribeck_velocity_mm_s=4.46,
        pressure_dependent=False,
        residual_std_n=0.41,
        samples_up=139,
        samples_down=137,
        speed_min_mm_s=4.4,
        speed_max_mm_s=207.0,
        pressure_min_kpa=415.0,
        pressure_max_kpa=441.0,
        onsets=28,
        stuck_fraction=0.8,
        used_force_channel=True,
        sample_time=0.0365,
        window=3,
        excitation_problem=None,
    )
    return FrictionFit(**{**base, **kw})


def test_approach_friction_is_the_sessions_whole_law_at_the_ramps_speed():
    fit = _fit()
    session = {"friction": {"usable": True, "fit": dataclasses.asdict(fit)}, "end": {}}
    up, down = approach_friction_kpa(session, 5.0, 314.16)
    # Coulomb + the Stribeck rise + viscous at 5 mm/s, over A1: 7.61 N / 314 mm^2 ~ 24.2 kPa each way
    assert up == pytest.approx(fit.friction_at(5.0) / 314.16 * 1e3)
    assert down == pytest.approx(-fit.friction_at(-5.0) / 314.16 * 1e3)
    assert 23.0 < down < up < 25.0
    assert approach_friction_kpa({"friction": {"usable": False}}, 5.0, 314.16) is None
    assert approach_friction_kpa(session, 0.0, 314.16) is None


def test_end_approach_restarts_the_balance_from_the_slide_less_its_friction():
    c = SelfTuningController(sample_time_s=0.0365, limits_kpa=(-400.0, 400.0))
    p1, p2 = 262.7, 156.5  # sliding down: the chambers hold 120.4 kPa of u', the seal the rest
    held = p1 - p2 / 1.1
    c.end_approach(p1, p2, -1, 24.2)
    assert c.estimate.balance_kpa == pytest.approx(held + 24.2)
    th = c.rls.theta
    assert -th[2] / th[1] == pytest.approx(held + 24.2)  # the estimator's d = -b2 Bp (eq. 12) with it
    before = c.estimate.balance_kpa
    for args in ((p1, p2, 0, 24.2), (p1, p2, 1, math.nan), (math.nan, p2, 1, 24.2), (1.0, 2.0, 1, 24.2)):
        c.end_approach(*args)  # no direction, no friction, a NaN reading, vented chambers: nothing changes
        assert c.estimate.balance_kpa == before
    assert np.isfinite(c.step(40.0, 40.0))


class _Recorder:
    """The run's controller, its gaps and `end_approach` calls counted (every other attribute passed through)."""

    def __init__(self, inner):
        self._inner = inner
        self.gaps: list[int] = []
        self.ends: list[tuple] = []
        self.steps = 0

    def __getattr__(self, name):
        return getattr(self._inner, name)

    def step(self, r, y):
        self.steps += 1
        return self._inner.step(r, y)

    def mark_gap(self):
        self.gaps.append(self.steps)
        self._inner.mark_gap()

    def end_approach(self, *args):
        self.ends.append((self.steps, *args))
        self._inner.end_approach(*args)


def _recorded(tmp_path, start_mm, friction, reference="square:2.5@0.25"):
    setup = prepare_run(
        cylinder="lip-seal",
        reference=reference,
        duration_s=3.0,
        clock=FakeClock(),
        start_position_mm=start_mm,
        centre_mm=CENTRE_MM,
        log_path=tmp_path / "r.csv",
    )
    rec = _Recorder(setup.runner.controller)
    setup.runner.controller = rec
    setup.runner.approach_friction_kpa = friction
    assert setup.runner.run().ok
    return rec, setup.runner.scheduler.period_s


def test_the_runner_holds_the_estimator_through_a_slide_or_restarts_its_balance_after(tmp_path):
    # no friction known: a gap on each sample of the 4.3 mm slide at 5 mm/s (~0.86 s), none after, no restart
    rec, ts = _recorded(tmp_path, CENTRE_MM + 4.3, None)
    assert rec.ends == []
    assert len(rec.gaps) == pytest.approx(4.3 / 5.0 / ts, abs=2) and max(rec.gaps) < 1.0 / ts
    # known: no gap, one restart at the slide's end, sliding down with the down friction
    rec, ts = _recorded(tmp_path, CENTRE_MM + 4.3, (24.0, 23.0))
    assert rec.gaps == [] and len(rec.ends) == 1
    k, p1, p2, direction, friction = rec.ends[0]
    assert k == pytest.approx(4.3 / 5.0 / ts, abs=2) and (direction, friction) == (-1, 23.0)
    assert 100.0 < p1 - p2 / 1.1 < 145.0  # the chambers hold less than the load: the seal carries the rest
    rec, _ = _recorded(tmp_path, CENTRE_MM - 4.3, (24.0, 23.0))
    assert [e[3:] for e in rec.ends] == [(1, 24.0)]
    # a slide under MIN_APPROACH_MM is not held; a sine is met tracking: neither held nor restarted
    assert _recorded(tmp_path, CENTRE_MM + 0.5, None)[0].gaps == []
    assert _recorded(tmp_path, CENTRE_MM + 0.5, (24.0, 23.0))[0].ends == []
    rec, _ = _recorded(tmp_path, CENTRE_MM + 4.3, (24.0, 23.0), "sine:30@0.5")
    assert rec.gaps == [] and rec.ends == []
    assert _recorded(tmp_path, CENTRE_MM + 4.3, None, "sine:30@0.5")[0].gaps == []
