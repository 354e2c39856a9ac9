"""Issue 22: the self-tuner's seal-friction compensation (`pneutune.control.friction_comp`).

The kernel's rules on hand-made inputs, the settings' checks, the default (off without a prior, on with one),
the bit-for-bit identity of the law with it off, and what it does on the twins: the lip seal's overshoot and
tracking with a session's prior, against the self-tuner without it on the same seeds (squares: both without fine
positioning, the default's mode since issue 22); the Airpel unchanged.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pneutune.control import SelfTuningController, ValveMap
from pneutune.control import friction_comp as FR
from pneutune.control.controllers import FRICTION_PRIOR_FRACTION, PAPER_AREA_MM2, SelfTuningConfig, friction_array
from pneutune.experiments.runs import simulate_run
from pneutune.metrics import compute_metrics
from pneutune.reference import Reference
from pneutune.rig import AIRPEL, LIP_SEAL


def _fr(**kw):
    cfg = SelfTuningConfig(**{"friction_compensation": True, **kw})
    return friction_array(cfg)


def test_off_returns_zero_and_keeps_its_state():
    fr = friction_array(SelfTuningConfig())
    assert fr[FR.FR_ON] == 0.0
    before = fr.copy()
    assert FR.friction_step(fr, 10.0, 0.0, 0.0, 50.0) == 0.0
    np.testing.assert_array_equal(fr, before)


def test_direction_follows_the_target_then_turns_only_at_rest_outside_the_band():
    fr = _fr(
        friction_coulomb_n=(10.0, 5.0), friction_area_mm2=100.0, friction_slew_kpa_s=1e9, friction_prior_fraction=1.0
    )  # 100 / 50 kPa
    gate = fr[FR.FR_GATE]
    assert FR.friction_step(fr, 0.0, 0.0, 0.0, 0.0) == 0.0  # no direction yet, on target
    assert FR.friction_step(fr, 1.0, 0.0, 0.0, 0.0) == 100.0  # the target moved up
    # the load slips past the target (moving): the direction stays up
    assert FR.friction_step(fr, 1.0, 1.5, 2.0 * gate, 0.0) == 100.0
    # at rest past it, but inside the band: stays up
    assert FR.friction_step(fr, 1.0, 1.05, 0.0, 0.0) == 100.0
    # at rest past it, outside the band: turns down
    assert FR.friction_step(fr, 1.0, 1.5, 0.0, 0.0) == -50.0
    # the target moves down while the load is below it: the target's direction wins
    assert FR.friction_step(fr, 0.9, 0.0, 0.0, 0.0) == -50.0


def _sine_target(n: int, amp: float = 5.0, period: int = 20) -> list[float]:
    return [amp * math.sin(2 * math.pi * k / period) for k in range(n)]


def test_lead_turns_the_direction_before_the_moving_target_reverses():
    """friction_lead_samples: while the target moves, the direction is the sign of its velocity extrapolated by
    the lead (d + lead (d - d_prev)); without the lead it turns the sample the target does."""
    kw = dict(friction_coulomb_n=(10.0, 10.0), friction_area_mm2=100.0, friction_slew_kpa_s=1e9)
    targets = _sine_target(12)  # peaks at sample 5 (of 20 per period): the change turns negative at sample 6

    def turn(fr):
        cs = [FR.friction_step(fr, t, 0.0, 1.0, 0.0) for t in targets]
        return next(k for k, c in enumerate(cs) if c < 0)

    assert turn(_fr(**kw)) == 6
    assert turn(_fr(**kw, friction_lead_samples=1.0)) == 5  # one sample sooner: on time for the regulators
    assert turn(_fr(**kw, friction_lead_samples=2.0)) == 4
    # a square's jump (the target moved once) is no velocity to extrapolate: the jump's own direction
    fr = _fr(**kw, friction_lead_samples=2.0)
    FR.friction_step(fr, 0.0, 0.0, 0.0, 0.0)
    assert FR.friction_step(fr, 5.0, 0.0, 0.0, 0.0) > 0.0


def test_tracking_fraction_applies_once_the_target_has_moved_four_samples_running():
    """friction_tracking_fraction: that fraction of the prior while the target has moved in each of the last
    TRACKING_SAMPLES samples (a sine, a ramp), the prior fraction otherwise (a square's jump, at rest)."""
    fr = _fr(
        friction_coulomb_n=(10.0, 10.0),
        friction_area_mm2=100.0,
        friction_slew_kpa_s=1e9,
        friction_prior_fraction=0.5,
        friction_tracking_fraction=1.0,
    )
    assert fr[FR.FR_TGAIN] == 2.0
    cs = [FR.friction_step(fr, 0.1 * k, 0.0, 1.0, 0.0) for k in range(8)]
    assert cs[1 : FR.TRACKING_SAMPLES] == [50.0] * (FR.TRACKING_SAMPLES - 1)  # half the prior: not yet tracking
    assert cs[FR.TRACKING_SAMPLES :] == [100.0] * (8 - FR.TRACKING_SAMPLES)  # the whole prior
    assert FR.friction_step(fr, 0.1 * 7, 0.0, 1.0, 0.0) == 50.0  # the target stops: the prior fraction again
    prior = dict(friction_coulomb_n=(10.0, 10.0), friction_area_mm2=100.0)
    assert _fr(**prior)[FR.FR_TGAIN] == 1.0 and _fr(**prior)[FR.FR_LEAD] == 0.0  # a prior's defaults: no change
    assert _fr()[FR.FR_TGAIN] == 2.0 and _fr()[FR.FR_LEAD] == 1.0  # no prior: the default observer's (whole, lead 1)


def test_smooth_reversal_scales_the_level_by_the_previewed_speed_while_tracking():
    """friction_reversal_speed_mm_s (v0): while tracking, the level x min(|v| / v0, 1) of the target's velocity
    extrapolated by the lead, so it passes through 0 at the previewed reversal instead of flipping sign (a 2 Fc
    step in u'); before tracking (a square's jump, the first samples of a move) and at 0 (the default): the sign."""
    kw = dict(friction_coulomb_n=(10.0, 10.0), friction_area_mm2=100.0, friction_slew_kpa_s=1e9)
    ts = SelfTuningConfig().sample_time_s
    v0 = 0.5 / ts  # mm/s: 0.5 mm per sample
    targets = _sine_target(40)  # 5 mm amplitude, 20 samples a period: up to 1.57 mm per sample
    flip = _fr(**kw, friction_lead_samples=1.0)
    smooth = _fr(**kw, friction_lead_samples=1.0, friction_reversal_speed_mm_s=v0)
    assert smooth[FR.FR_REVERSAL] == pytest.approx(0.5)
    cf = [FR.friction_step(flip, t, 0.0, 1.0, 0.0) for t in targets]
    cs = [FR.friction_step(smooth, t, 0.0, 1.0, 0.0) for t in targets]
    level = 10.0 / 100.0 * 1e3 * FRICTION_PRIOR_FRACTION
    assert set(cf[1:]) == {level, -level}  # the sign flip: two values only
    assert cs[: FR.TRACKING_SAMPLES] == cf[: FR.TRACKING_SAMPLES]  # not tracking yet: unchanged
    for k in range(FR.TRACKING_SAMPLES, 40):
        d = targets[k] - targets[k - 1]
        pred = d + 1.0 * (d - (targets[k - 1] - targets[k - 2]))
        assert cs[k] == pytest.approx(cf[k] * min(abs(pred) / 0.5, 1.0), abs=1e-12)
    assert 0 < min(abs(c) for c in cs[FR.TRACKING_SAMPLES :]) < 0.5 * level  # small near the reversals
    jumps = np.abs(np.diff(cs[FR.TRACKING_SAMPLES :]))
    assert jumps.max() < 0.9 * np.abs(np.diff(cf[FR.TRACKING_SAMPLES :])).max()  # no 2 Fc step
    # a ramp (constant speed above v0) keeps the whole level; the default is off
    ramp = _fr(**kw, friction_reversal_speed_mm_s=v0)
    assert [FR.friction_step(ramp, 0.6 * k, 0.0, 1.0, 0.0) for k in range(8)][1:] == [level] * 7
    assert _fr(**kw)[FR.FR_REVERSAL] == 0.0  # a prior's default: the sign flip
    assert _fr()[FR.FR_REVERSAL] == pytest.approx(12.0 * ts)  # no prior: the default observer's 12 mm/s


def test_the_feed_forward_is_slew_limited():
    fr = _fr(friction_coulomb_n=(20.0, 20.0), friction_area_mm2=100.0, friction_slew_kpa_s=100.0)
    step = fr[FR.FR_SLEW]  # 100 kPa/s x Ts per sample, towards 100 kPa
    c1 = FR.friction_step(fr, 1.0, 0.0, 0.0, 0.0)
    c2 = FR.friction_step(fr, 2.0, 0.0, 0.0, 0.0)
    assert c1 == pytest.approx(step) and c2 == pytest.approx(2 * step)


def test_levels_adapt_only_while_moving_in_the_direction_and_stay_bounded():
    fr = _fr(friction_time_constant_s=0.0365, friction_max_kpa=30.0)  # rate 1 per sample
    gate = fr[FR.FR_GATE]
    FR.friction_step(fr, 1.0, 0.0, 0.0, 5.0)  # driving up, not moving: no adaptation
    assert fr[FR.FR_CU] == 0.0
    FR.friction_step(fr, 2.0, 0.5, 2 * gate, 5.0)  # moving up with effort 5 kPa
    assert fr[FR.FR_CU] == 5.0 and fr[FR.FR_CD] == 0.0
    FR.friction_step(fr, 3.0, 1.0, 2 * gate, 100.0)
    assert fr[FR.FR_CU] == 30.0  # bounded
    FR.friction_step(fr, 4.0, 1.5, 2 * gate, -100.0)
    assert fr[FR.FR_CU] == 0.0  # and never below zero


def test_breakaway_ramp_rises_while_stuck_and_drops_when_it_moves():
    fr = _fr(friction_ramp_kpa_s=100.0, friction_time_constant_s=0.0)
    ramp = fr[FR.FR_RAMP]
    gate = fr[FR.FR_GATE]
    FR.friction_step(fr, 1.0, 0.0, 0.0, 0.0)
    assert FR.friction_step(fr, 1.0, 0.0, 0.0, 0.0) == pytest.approx(2 * ramp)
    assert FR.friction_step(fr, 1.0, 0.2, 2 * gate, 0.0) == 0.0  # moving: dropped


def test_default_is_off_without_a_prior_and_on_with_one():
    assert SelfTuningConfig().friction_compensation is False
    cfg = SelfTuningConfig(friction_coulomb_n=(6.0, 5.0))
    assert cfg.friction_compensation is True
    assert cfg.friction_area_mm2 == PAPER_AREA_MM2 and cfg.friction_time_constant_s == 0.0
    fr = friction_array(cfg)
    assert fr[FR.FR_C_UP0] == pytest.approx(0.5 * 6.0 / PAPER_AREA_MM2 * 1e3)  # half the prior
    assert SelfTuningConfig(friction_compensation=True).friction_time_constant_s == 2.0
    assert SelfTuningConfig(friction_coulomb_n=(6.0, 5.0), friction_compensation=False).friction_compensation is False


@pytest.mark.parametrize(
    "kwargs,field",
    [
        (dict(friction_coulomb_n=(-1.0, 2.0)), "friction_coulomb_n"),
        (dict(friction_coulomb_n=(1.0, math.nan)), "friction_coulomb_n"),
        (dict(friction_coulomb_n="x"), "friction_coulomb_n"),
        (dict(friction_area_mm2=0.0), "friction_area_mm2"),
        (dict(friction_time_constant_s=-1.0), "friction_time_constant_s"),
        (dict(friction_band_mm=-0.1), "friction_band_mm"),
        (dict(friction_max_kpa=-5.0), "friction_max_kpa"),
        (dict(friction_slew_kpa_s=0.0), "friction_slew_kpa_s"),
        (dict(friction_ramp_kpa_s=-1.0), "friction_ramp_kpa_s"),
        (dict(friction_prior_fraction=1.5), "friction_prior_fraction"),
        (dict(friction_lead_samples=-0.5), "friction_lead_samples"),
        (dict(friction_lead_samples=math.inf), "friction_lead_samples"),
        (dict(friction_tracking_fraction=1.2), "friction_tracking_fraction"),
        (dict(friction_tracking_fraction=math.nan), "friction_tracking_fraction"),
        (dict(friction_reversal_speed_mm_s=-1.0), "friction_reversal_speed_mm_s"),
        (dict(friction_reversal_speed_mm_s=math.inf), "friction_reversal_speed_mm_s"),
    ],
)
def test_bad_settings_are_one_clear_error(kwargs, field):
    with pytest.raises(ValueError, match=field):
        SelfTuningController(**kwargs)


#: The runs of this module were measured before the estimator's hold on a seal's caution
#: (`SelfTuningConfig.cautious_seal_hold`, tests/control/test_seal_caution_hold.py): off, they stay those runs.
RECORDED = {"cautious_seal_hold": False}


def _run(params, reference, seed, **kw):
    vm = ValveMap.for_rig(params, choked=False)
    c = SelfTuningController(sample_time_s=params.sample_time, limits_kpa=vm.limits_kpa, **{**RECORDED, **kw})
    tr = simulate_run(params, c, vm, reference, 30.0, seed=seed)
    return tr, compute_metrics(tr, settle_s=10.0, stroke_mm=params.stroke_mm), c


def test_off_is_the_law_without_it_bit_for_bit():
    ref = Reference("square", 2.5, 0.25)
    a, _, _ = _run(LIP_SEAL, ref, 1)
    b, _, _ = _run(LIP_SEAL, ref, 1, friction_coulomb_n=(6.7, 6.7), friction_compensation=False)
    np.testing.assert_array_equal(a.data["u_prime_kpa"], b.data["u_prime_kpa"])


#: The nominal lip seal's Coulomb level at the run's pressures (2.5 N + 0.010 N/kPa x ~420 kPa, docs/rig.md):
#: what a session's fit gives (the fit is within -1.6 % .. +6.6 % of it, issue 22's groundwork).
LIP_PRIOR = dict(friction_coulomb_n=(6.7, 6.7), friction_area_mm2=LIP_SEAL.area_cap_mm2)


#: The feed-forward's own effect is measured on the self-tuner without fine positioning (the default before issue
#: 22 made the mode the default; docs/control.md, "Friction"): the mode takes the holds over.
NO_FINE = dict(fine_positioning=False)


@pytest.mark.parametrize("seed", [0, 1])
def test_lip_seal_squares_with_a_prior(seed):
    """Without fine positioning (`NO_FINE`): +-5 mm: the worst overshoot after 10 s falls (measured 40-43 % ->
    17-25 % over seeds 0-2, benchmarks/friction_comp.py); +-15 mm: the median steady error falls (0.75-0.85 mm ->
    0.36-0.47 mm); neither hunts, and the regulators' ringing (`metrics` ringing_kpa) is not above the law's alone."""
    ref = Reference("square", 5.0, 0.25)
    _, base, _ = _run(LIP_SEAL, ref, seed, **NO_FINE)
    _, comp, c = _run(LIP_SEAL, ref, seed, **LIP_PRIOR, **NO_FINE)
    worst = max(comp["overshoot_up_pct"], comp["overshoot_down_pct"])
    assert worst <= 30.0  # stick-slip is chaotic: a 1e-5 change of the prior moved one run 13 -> 25 %
    assert worst < max(base["overshoot_up_pct"], base["overshoot_down_pct"]) - 10.0
    assert c.friction.up_kpa == pytest.approx(0.5 * 6.7 / LIP_SEAL.area_cap_mm2 * 1e3)  # half the prior, kept
    ref = Reference("square", 15.0, 0.25)
    _, base15, _ = _run(LIP_SEAL, ref, seed, **NO_FINE)
    _, comp15, _ = _run(LIP_SEAL, ref, seed, **LIP_PRIOR, **NO_FINE)
    assert comp15["steady_error_mm"] < base15["steady_error_mm"] - 0.1
    for b, m in ((base, comp), (base15, comp15)):
        assert m["limit_cycle_mm"] <= 0.05  # no hunting about the target
        assert m["ringing_kpa"] <= 1.1 * b["ringing_kpa"]


def test_lip_seal_fast_sine_tracks_better_with_a_prior():
    """sine 30 mm @ 0.5 Hz: the max error after 10 s falls (measured 4.5 mm -> 3.1 mm over seeds 0-2)."""
    ref = Reference("sine", 30.0, 0.5)
    _, base, _ = _run(LIP_SEAL, ref, 0, friction_observer=False)  # without the default's observer
    _, comp, _ = _run(LIP_SEAL, ref, 0, **LIP_PRIOR)
    assert comp["max_abs_error_mm"] <= 3.5 < base["max_abs_error_mm"]


#: Issue 22's tracking settings (opt-in): the whole prior while tracking, the direction one sample ahead.
TRACKING = dict(friction_tracking_fraction=1.0, friction_lead_samples=1.0)


def test_lip_seal_fast_sine_meets_the_goal_with_the_tracking_settings():
    """sine 30 mm @ 0.5 Hz with a session's prior and `TRACKING`: max error after 10 s <= 2.0 mm (issue 22's
    goal; measured 1.81-1.87 mm over seeds 0-2 against 3.1 mm with the prior alone, benchmarks/friction_comp.py);
    each setting alone does less (the whole level: 2.07-2.16 mm)."""
    ref = Reference("sine", 30.0, 0.5)
    _, prior, _ = _run(LIP_SEAL, ref, 1, **LIP_PRIOR)
    _, whole, _ = _run(LIP_SEAL, ref, 1, **LIP_PRIOR, friction_tracking_fraction=1.0)
    _, both, _ = _run(LIP_SEAL, ref, 1, **LIP_PRIOR, **TRACKING)
    assert both["max_abs_error_mm"] <= 2.0 < whole["max_abs_error_mm"] < prior["max_abs_error_mm"]


def test_tracking_settings_off_are_the_law_without_them_bit_for_bit():
    """The defaults (lead 0, no tracking fraction) are today's compensation, bit for bit."""
    ref = Reference("sine", 30.0, 0.5)
    a, _, _ = _run(LIP_SEAL, ref, 2, **LIP_PRIOR)
    b, _, _ = _run(LIP_SEAL, ref, 2, **LIP_PRIOR, friction_lead_samples=0.0, friction_tracking_fraction=0.5)
    np.testing.assert_array_equal(a.data["u_prime_kpa"], b.data["u_prime_kpa"])


def test_airpel_with_its_prior_is_as_today():
    """The air bearing's fit (~0.02 N, 0.08 kPa): the compensation does next to nothing."""
    for ref in (Reference("square", 2.5, 0.25), Reference("sine", 8.0, 0.1)):
        a, base, _ = _run(AIRPEL, ref, 0)
        b, comp, _ = _run(AIRPEL, ref, 0, friction_coulomb_n=(0.02, 0.02), friction_area_mm2=AIRPEL.area_cap_mm2)
        for key in ("overshoot_up_pct", "overshoot_down_pct", "steady_error_mm", "rms_error_mm"):
            if math.isnan(base[key]):  # a sine has no steps
                assert math.isnan(comp[key])
                continue
            assert comp[key] == pytest.approx(base[key], rel=0.1, abs=0.003), key
        assert np.max(np.abs(np.asarray(a.data["u_prime_kpa"]) - b.data["u_prime_kpa"])) < 2.0


def test_the_default_with_a_prior_meets_the_5mm_goals():
    """What `run --session` gives a sealed cylinder since fine positioning became the default: the prior's
    feed-forward plus the mode. Measured (seeds 0-2, benchmarks/friction_comp.py --str '{"fine_positioning": true}'):
    +-5 mm worst overshoot 1.3-2.6 %, median steady error 0.012-0.026 mm (issue 22's goals: 10 %, 0.05 mm)."""
    _, m, c = _run(LIP_SEAL, Reference("square", 5.0, 0.25), 0, **LIP_PRIOR)
    assert c.config.fine_positioning and c.fine_law is not None and c.fine_law.pulses > 0
    assert max(m["overshoot_up_pct"], m["overshoot_down_pct"]) <= 10.0
    assert m["steady_error_mm"] <= 0.05
