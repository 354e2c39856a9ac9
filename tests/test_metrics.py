"""pneutune.metrics against hand-built traces whose answers are known by construction."""

import math

import numpy as np
import pytest

from pneutune.metrics import (
    METRIC_NAMES,
    SPECS,
    Spec,
    classify,
    compute_metrics,
    crossing_time,
    rise_time,
    step_segments,
)
from pneutune.reference import Reference
from pneutune.simulation import Trace

TS = 0.01  # s


def square_trace(duration_s=20.0, amp=5.0, mid=20.0, freq=0.25, response=None):
    """A square reference about `mid` and a position that follows it exactly unless `response` edits it."""
    t = np.arange(int(round(duration_s / TS))) * TS
    ref = Reference("square", amp, freq)
    r = mid + np.array([ref(x) for x in t])
    y = r.copy()
    if response is not None:
        y = response(t, r, y)
    return {"time_s": t, "reference_mm": r, "position_mm": y.copy(), "true_position_mm": y}


def test_step_segments_of_a_square_wave():
    d = square_trace(duration_s=20.0)
    steps = step_segments(d)
    # changes at 1, 3, ..., 19 s; the hold from 19 s is cut to 1 s by the end of the trace: dropped
    assert [round(s.t_s, 6) for s in steps] == [1.0 + 2 * i for i in range(9)]
    assert steps[0].from_mm == 20.0 and steps[0].to_mm == 25.0
    assert steps[1].from_mm == 25.0 and steps[1].to_mm == 15.0 and steps[1].size_mm == -10.0
    assert all(s.k_end - s.k == 200 for s in steps)


def test_a_sine_has_no_steps_and_no_step_metrics():
    t = np.arange(1000) * TS
    r = 20 + 3 * np.sin(2 * np.pi * 0.5 * t)
    m = compute_metrics({"time_s": t, "reference_mm": r, "position_mm": r}, settle_s=0.0)
    assert step_segments({"time_s": t, "reference_mm": r}) == []
    assert math.isnan(m["overshoot_up_pct"]) and math.isnan(m["steady_error_mm"])
    assert m["rms_error_mm"] == 0.0 and m["steps_after_settle"] == 0


def _overshooting(t, r, y):
    """After each change: a linear run to 20 % (up) / 10 % (down) past the new level in 0.5 s, then back."""
    y = y.copy()
    for s in step_segments({"time_s": t, "reference_mm": r}):
        peak = s.to_mm + s.size_mm * (0.2 if s.size_mm > 0 else 0.1)
        n_up, n_back = 50, 50
        y[s.k : s.k + n_up] = np.linspace(s.from_mm, peak, n_up + 1)[1:]
        y[s.k + n_up : s.k + n_up + n_back] = np.linspace(peak, s.to_mm, n_back + 1)[1:]
    return y


def test_known_overshoot_and_rise_time():
    d = square_trace(duration_s=30.0, response=_overshooting)
    m = compute_metrics(d, settle_s=10.0)
    assert m["overshoot_up_pct"] == pytest.approx(20.0)
    assert m["overshoot_down_pct"] == pytest.approx(10.0)
    assert m["steady_error_mm"] == pytest.approx(0.0, abs=1e-12)
    # up: 10 mm to a 12 mm peak in 50 samples; 10 % and 90 % of 10 mm first reached at samples 5 and 38
    assert m["rise_time_up_s"] == pytest.approx(33 * TS, abs=1e-9)
    # down: 11 mm in 50 samples; 1 mm and 9 mm first covered at samples ceil(50/11) = 5 and ceil(450/11) = 41
    assert m["rise_time_down_s"] == pytest.approx((math.ceil(9 / 11 * 50) - math.ceil(1 / 11 * 50)) * TS, abs=1e-9)
    hard, spec_fail, reasons = classify(m, Spec(max_overshoot_pct=15.0))
    assert not hard and spec_fail and reasons == ["overshoot up 20 % > 15 %"]
    assert classify(m, Spec(max_overshoot_pct=25.0)) == (False, False, [])


def test_known_limit_cycle_on_every_level_is_a_hard_failure():
    def cycling(t, r, y):
        return y + 0.5 * np.sin(2 * np.pi * 5.0 * t)  # 1 mm peak-to-peak, 10 periods per hold

    m = compute_metrics(square_trace(duration_s=30.0, response=cycling), settle_s=10.0)
    assert m["limit_cycle_mm"] == pytest.approx(1.0, abs=0.01)
    assert m["limit_cycle_min_level_mm"] == pytest.approx(1.0, abs=0.01)
    hard, _, reasons = classify(m, SPECS["airpel"])
    assert hard and any(r.startswith("limit cycle on every level") for r in reasons)
    # the lip seal's allowance (2 mm peak-to-peak) tolerates it
    assert not classify(m, SPECS["lip-seal"])[0]


def test_a_limit_cycle_on_one_level_only_is_not_a_hard_failure():
    def cycling_up(t, r, y):
        return y + np.where(r > 20.0, 0.5 * np.sin(2 * np.pi * 5.0 * t), 0.0)

    m = compute_metrics(square_trace(duration_s=30.0, response=cycling_up), settle_s=10.0)
    assert m["limit_cycle_min_level_mm"] == pytest.approx(0.0, abs=1e-12)
    assert not classify(m, SPECS["airpel"])[0]


def test_stop_contact_after_settling_is_a_hard_failure_before_it_is_not():
    def dips(at_s):
        def f(t, r, y):
            y = y.copy()
            y[(t >= at_s) & (t < at_s + 0.3)] = 0.02  # within 0.05 mm of the bottom stop
            return y

        return f

    late = compute_metrics(square_trace(duration_s=20.0, response=dips(12.0)), settle_s=10.0, stroke_mm=38.0)
    assert late["stop_contacts"] == 1 and late["stop_contact_after_settle"]
    assert late["last_stop_contact_s"] == pytest.approx(12.29)
    hard, _, reasons = classify(late)
    assert hard and reasons[0].startswith("stop contact after settling")
    early = compute_metrics(square_trace(duration_s=20.0, response=dips(4.0)), settle_s=10.0, stroke_mm=38.0)
    assert early["stop_contacts"] == 1 and not early["stop_contact_after_settle"]
    assert not classify(early)[0]


def test_top_stop_needs_the_stroke():
    d = square_trace(duration_s=12.0, response=lambda t, r, y: np.where(t > 11.0, 37.99, y))
    assert compute_metrics(d, settle_s=10.0, stroke_mm=38.0)["stop_contact_after_settle"]
    assert not compute_metrics(d, settle_s=10.0)["stop_contact_after_settle"]


def test_diverged_run():
    nan = square_trace(duration_s=12.0, response=lambda t, r, y: np.where(t > 11.0, np.nan, y))
    m = compute_metrics(nan, settle_s=10.0)
    assert m["diverged"]
    assert classify(m)[:2] == (True, True) and "diverged" in classify(m)[2]
    far = square_trace(duration_s=12.0)
    far["reference_mm"] = far["reference_mm"] + np.where(far["time_s"] > 11.0, 50.0, 0.0)
    assert compute_metrics(far, settle_s=10.0, stroke_mm=38.0)["diverged"]
    assert not compute_metrics(far, settle_s=10.0)["diverged"]  # no stroke: nothing to compare with


def test_stuck_load_is_a_hard_failure():
    d = square_trace(duration_s=20.0, response=lambda t, r, y: np.full_like(y, 20.0))
    m = compute_metrics(d, settle_s=10.0)
    assert m["steps_followed_frac"] == 0 and m["steps_after_settle"] == 4
    hard, _, reasons = classify(m)
    assert hard and reasons[0].startswith("stuck")


def test_steady_error_is_the_median_of_the_holds_last_quarter():
    d = square_trace(duration_s=30.0, response=lambda t, r, y: y + 0.3)
    m = compute_metrics(d, settle_s=10.0)
    assert m["steady_error_mm"] == pytest.approx(0.3)
    assert m["rms_error_mm"] == pytest.approx(0.3)
    assert classify(m, SPECS["airpel"]) == (False, True, ["steady error 0.3 mm > 0.2 mm"])
    assert classify(m, SPECS["lip-seal"]) == (False, False, [])


def test_ringing_is_the_amplitude_of_a_nyquist_chatter():
    d = square_trace(duration_s=12.0)
    k = np.arange(len(d["time_s"]))
    d["u_prime_kpa"] = 170.0 + 7.0 * (-1.0) ** k
    assert compute_metrics(d, settle_s=10.0)["ringing_kpa"] == pytest.approx(7.0)
    d["u_prime_kpa"] = np.full(len(k), 170.0)
    assert compute_metrics(d, settle_s=10.0)["ringing_kpa"] == 0.0


def test_refused_redesigns_and_balance_error():
    d = square_trace(duration_s=12.0)
    t = d["time_s"]
    d["rejected_designs"] = np.floor(np.minimum(t, 11.0))  # one refusal per second until 11 s
    d["balance_kpa"] = np.full(len(t), 180.0)
    m = compute_metrics(d, settle_s=10.0, true_balance_kpa=200.0)
    assert m["refused_redesigns"] == 11 and m["refused_after_settle"] == 2
    assert m["refused_after_s"] == pytest.approx(11.0)
    assert m["balance_error_pct"] == pytest.approx(-10.0)
    none = compute_metrics(square_trace(duration_s=12.0), settle_s=10.0)
    assert math.isnan(none["refused_redesigns"]) and math.isnan(none["balance_error_pct"])


def test_trace_dict_and_bare_arrays_agree():
    d = square_trace(duration_s=16.0, response=_overshooting)
    from_trace = compute_metrics(Trace(d, TS), settle_s=5.0)
    from_dict = compute_metrics(d, settle_s=5.0)
    bare = {k: v for k, v in d.items() if k != "time_s"}
    from_arrays = compute_metrics(bare, settle_s=5.0, sample_time_s=TS)
    assert list(from_trace) == list(METRIC_NAMES)
    for name in METRIC_NAMES:
        assert from_trace[name] == from_dict[name] or (math.isnan(from_trace[name]) and math.isnan(from_dict[name]))
        assert from_arrays[name] == pytest.approx(from_dict[name], nan_ok=True)


def test_bad_inputs_name_the_problem():
    with pytest.raises(ValueError, match="reference_mm"):
        compute_metrics({"time_s": np.arange(3.0)})
    with pytest.raises(ValueError, match="time_s"):
        compute_metrics({"reference_mm": np.zeros(3), "position_mm": np.zeros(3)})
    with pytest.raises(ValueError, match="max_overshoot_pct"):
        Spec(max_overshoot_pct=-1.0)


def test_a_slow_creep_is_not_a_limit_cycle():
    def creeping(t, r, y):
        out = y.copy()
        for s in step_segments({"time_s": t, "reference_mm": r}):
            tau = t[s.k : s.k_end] - s.t_s
            out[s.k : s.k_end] -= s.size_mm * np.exp(-tau / 1.0)  # still ~1.4 mm short after 2 s
        return out

    creep = compute_metrics(square_trace(duration_s=30.0, response=creeping), settle_s=10.0)
    assert creep["limit_cycle_mm"] < 0.1 and creep["steady_error_mm"] > 1.0  # raw peak-to-peak: 1.2 mm
    assert classify(creep, SPECS["airpel"])[:2] == (False, True)


# --- moves and "move complete" (issue 21) ------------------------------------------------------------


def _ramp_and_step_trace():
    """Hold 0 (100 samples), ramp 1..10 mm over samples 100-109, hold 10 (200 samples), step to 0 at 310.

    The load lags the ramp by 0.3 mm, overshoots to 10.4 (samples 110-114), is 0.05 off (115-119) and
    0.01 off from 120 on; after the step it is at 0.5 mm, then -0.1 mm, then on target.
    """
    n = 500
    t = np.arange(n) * TS
    r = np.zeros(n)
    r[100:110] = np.arange(1, 11)
    r[110:310] = 10.0
    y = r.copy()
    y[100:110] -= 0.3
    y[110:115] = 10.4
    y[115:120] = 10.05
    y[120:310] = 10.01
    y[310], y[311] = 0.5, -0.1
    return {"time_s": t, "reference_mm": r, "position_mm": y.copy(), "true_position_mm": y}


def test_moves_of_a_hand_built_trace():
    from pneutune.metrics import move_metrics, move_results, move_segments

    d = _ramp_and_step_trace()
    moves = move_segments(d)
    assert [(m.k0, m.k_end, m.k_hold_end) for m in moves] == [(100, 109, 310), (310, 310, 500)]
    assert moves[0].from_mm == 0.0 and moves[0].to_mm == 10.0 and moves[1].size_mm == -10.0
    ramp, step = move_results(d, band_mm=0.02, monitoring_s=0.1)
    assert ramp.error_max_mm == pytest.approx(0.3)  # the lag while the profile moves
    assert ramp.overshoot_mm == pytest.approx(0.4)
    assert ramp.settling_time_s == pytest.approx(0.11)  # into +-0.02 mm at sample 120, 11 samples after the end
    assert math.isnan(step.error_max_mm)  # a step does not move: nothing to judge
    assert step.overshoot_mm == pytest.approx(0.1)
    assert step.settling_time_s == pytest.approx(0.02)
    # a wider band holds the ramp's target from its end on; the 10.4 peak leaves a 0.3 mm band
    assert move_results(d, band_mm=0.5)[0].settling_time_s == 0.0
    assert move_results(d, band_mm=0.3)[0].settling_time_s == pytest.approx(0.06)
    m = move_metrics(d)
    assert m["moves"] == 2 and m["moves_completed"] == 2
    assert m["move_error_during_mm"] == pytest.approx(0.3) and m["move_overshoot_mm"] == pytest.approx(0.4)
    assert m["move_settling_time_s"] == pytest.approx(0.11)
    # only the moves from settle_s on; a monitoring time longer than the hold: never complete
    assert move_metrics(d, settle_s=2.0)["moves"] == 1
    late = move_metrics(d, monitoring_s=2.5)
    assert late["moves_completed"] == 0 and math.isnan(late["move_settling_time_s"])


def test_a_sampled_trapezoidal_move_followed_exactly():
    from pneutune.metrics import MOVE_METRIC_NAMES, move_metrics
    from pneutune.reference import TrapezoidalMove

    mv = TrapezoidalMove(10.0, 100.0, 2000.0)
    t = np.arange(300) * TS
    r = 20.0 + np.array([mv(x) for x in t])
    d = {"time_s": t, "reference_mm": r, "position_mm": r}
    m = move_metrics(d)
    assert tuple(m) == MOVE_METRIC_NAMES
    assert m["moves"] == 1 and m["move_error_during_mm"] == 0.0 and m["move_overshoot_mm"] == 0.0
    assert m["move_settling_time_s"] == 0.0
    # the profile is no step: the step metrics have nothing to judge
    assert math.isnan(compute_metrics(d, settle_s=0.0)["overshoot_up_pct"])
    # a sine has no holds: no moves
    s = {"time_s": t, "reference_mm": 20 + np.sin(t), "position_mm": 20 + np.sin(t)}
    assert move_metrics(s)["moves"] == 0 and math.isnan(move_metrics(s)["move_error_during_mm"])


@pytest.mark.parametrize("bad", [-1.0, math.nan, math.inf, "0.1", True])
def test_move_metrics_refuse_bad_settings(bad):
    from pneutune.metrics import move_metrics

    with pytest.raises(ValueError, match="band_mm"):
        move_metrics(_ramp_and_step_trace(), band_mm=bad)


def test_start_metrics_of_a_hand_built_trace():
    """Held at 19 mm for 1 s: the load falls to 0.5 mm (soft limit, no stop), back, touches the top at 0.6 s."""
    from pneutune.metrics import SOFT_LIMIT_MARGIN_MM, START_METRIC_NAMES, start_metrics
    from pneutune.runtime.config import SupervisorConfig

    assert SOFT_LIMIT_MARGIN_MM == SupervisorConfig().stroke_margin_mm  # the runtime's soft limits
    n = 300
    t = np.arange(n) * TS
    r = np.where(t < 1.0, 19.0, 24.0)
    y = r.copy()
    y[10:20] = 0.5  # below the 1 mm soft limit, above the 0.05 mm stop band
    y[60:62] = 38.0  # on the top stop (also past the top soft limit)
    y[200:205] = 37.5  # after the first step: counts for the whole run only
    m = start_metrics({"time_s": t, "reference_mm": r, "position_mm": y}, stroke_mm=38.0)
    assert tuple(m) == START_METRIC_NAMES
    assert m["start_window_s"] == pytest.approx(1.0)
    assert m["start_stop_contacts"] == 1 and m["start_soft_limit_passages"] == 2
    assert m["start_max_excursion_mm"] == pytest.approx(19.0)
    assert m["soft_limit_passages"] == 3
    # a window of its own; a reference that never changes: the whole run
    assert (
        start_metrics({"time_s": t, "reference_mm": r, "position_mm": y}, stroke_mm=38.0, until_s=0.5)[
            "start_soft_limit_passages"
        ]
        == 1
    )
    flat = start_metrics({"time_s": t, "reference_mm": np.full(n, 19.0), "position_mm": y}, stroke_mm=38.0)
    assert flat["start_soft_limit_passages"] == 3 and flat["start_window_s"] == pytest.approx(t[-1])


def test_one_rise_time_counted_in_samples_or_interpolated():
    # A first-order response, time constant 0.3 s, sampled every 0.1 s: 10-90 % takes 0.3 ln 9 = 0.659 s;
    # counted, from the first samples at or past each level (0.1 s: 28 %, 0.7 s: 90.3 %), 0.6 s.
    t = np.arange(0.0, 3.0, 0.1)
    frac = 1.0 - np.exp(-t / 0.3)
    assert rise_time(t, frac) == pytest.approx(0.6)
    assert rise_time(t, frac, interpolate=True) == pytest.approx(0.3 * math.log(9.0), abs=0.03)
    assert math.isnan(rise_time(t, 0.5 * frac))  # 90 % never reached
    # The figures' step metrics use the interpolated one, the sweeps' the counted one.
    from pneutune.experiments.base import step_metrics

    y = 10.0 * frac
    m = step_metrics(t, y, np.full_like(t, 10.0), 0.0, 3.0)
    assert m.rise_time_s == rise_time(t, frac, interpolate=True)


def test_interpolated_rise_is_an_explicit_option_of_compute_metrics():
    # issue 24: one definition, two ways to read the crossings; the counted one stays the default (the sweeps')
    d = square_trace(duration_s=30.0, response=_overshooting)
    counted = compute_metrics(d, settle_s=10.0)
    fine = compute_metrics(d, settle_s=10.0, interpolate_rise=True)
    # up: 1.2 x the 10 mm step in 50 samples, 0.024 of it per sample: 10 % to 90 % in 0.8 / 0.024 samples
    assert fine["rise_time_up_s"] == pytest.approx(0.8 / 0.024 * TS, abs=1e-9)
    assert fine["rise_time_down_s"] == pytest.approx(0.8 / 0.022 * TS, abs=1e-9)  # 1.1 x 10 mm in 50 samples
    assert counted["rise_time_up_s"] == pytest.approx(33 * TS, abs=1e-9)
    rises = {"rise_time_s", "rise_time_up_s", "rise_time_down_s"}
    assert {k: v for k, v in fine.items() if k not in rises} == {k: v for k, v in counted.items() if k not in rises}


def test_crossing_time_counted_or_interpolated():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    s = np.array([0.0, 0.2, 0.6, 1.0])
    assert crossing_time(t, s, 0.4) == 2.0
    assert crossing_time(t, s, 0.4, interpolate=True) == pytest.approx(1.5)
    assert crossing_time(t, s, 0.0, interpolate=True) == 0.0  # at the first sample: nothing to interpolate
    assert math.isnan(crossing_time(t, s, 1.5))
    assert rise_time(t, s, interpolate=True) == crossing_time(t, s, 0.9, interpolate=True) - crossing_time(
        t, s, 0.1, interpolate=True
    )
