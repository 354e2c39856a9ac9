"""Issue 22, item 4 for tracking: the floor the lip seal's stick-slip sets on its sines, and where the error lies
(`pneutune.experiments.tracking_floor`)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pneutune.control import SelfTuningController, ValveMap
from pneutune.experiments.runs import simulate_run
from pneutune.experiments.stick_slip import stick_slip_floor
from pneutune.experiments.tracking_floor import (
    error_by_phase,
    oracle_feedforward_tracking,
    pulse_staircase_tracking,
    ratio_to_floor,
)
from pneutune.metrics import compute_metrics
from pneutune.reference import Reference
from pneutune.rig import LIP_SEAL


@pytest.fixture(scope="module")
def floor():
    return stick_slip_floor(LIP_SEAL)


def _default(reference, **kw):
    vm = ValveMap.for_rig(LIP_SEAL, choked=False)
    kw = {"friction_observer": False, **kw}  # the default before its observed level (the floor's 'today')
    c = SelfTuningController(sample_time_s=LIP_SEAL.sample_time, limits_kpa=vm.limits_kpa, **kw)
    return simulate_run(LIP_SEAL, c, vm, reference, 30.0, seed=0)


def test_slow_sine_goal_is_above_the_pulse_floor_but_below_any_feed_forward(floor):
    """8 mm @ 0.1 Hz: the twin's own friction fed forward rides the stick-slip (measured RMS 1.26-1.31 mm), a
    staircase of the floor's breakaway pulses tracks within issue 22's 0.3 mm (measured 0.18 mm): the goal is not
    below the floor, but no feed-forward reaches it."""
    ff = oracle_feedforward_tracking(LIP_SEAL, 8.0, 0.1, seed=0)
    st = pulse_staircase_tracking(LIP_SEAL, floor, 8.0, 0.1, lead_samples=6)
    assert st.rms_error_mm <= 0.3 < ff.rms_error_mm
    assert ratio_to_floor(0.3, st.rms_error_mm) > 1.0 > ratio_to_floor(0.3, ff.rms_error_mm)


def test_fast_sine_twin_friction_fed_forward_meets_the_goal():
    """30 mm @ 0.5 Hz: with the twin's friction fed forward the max error after 10 s is within 2.0 mm (measured
    1.74-1.92 mm over seeds 0-2), against today's default's 4.4-4.6 mm."""
    ff = oracle_feedforward_tracking(LIP_SEAL, 30.0, 0.5, seed=0)
    base = compute_metrics(_default(Reference("sine", 30.0, 0.5)), settle_s=10.0, stroke_mm=LIP_SEAL.stroke_mm)
    assert ff.max_error_mm <= 2.0 < base["max_abs_error_mm"]


def test_error_by_phase_slow_sine_all_along_fast_sine_after_the_reversals():
    """Question 1: on the slow sine the stick-slip error is in every phase bin (none below 0.5 mm RMS); on the
    fast sine with a prior fed forward whole and on time, the largest bin is just after a reversal."""
    _, rms, _ = error_by_phase(_default(Reference("sine", 8.0, 0.1)), 0.1)
    assert np.all(rms > 0.5)
    kw = dict(
        friction_coulomb_n=(6.7, 6.7),
        friction_area_mm2=LIP_SEAL.area_cap_mm2,
        friction_tracking_fraction=1.0,
        friction_lead_samples=1.0,
    )
    ph, rms, _ = error_by_phase(_default(Reference("sine", 30.0, 0.5), **kw), 0.5)
    worst = float(ph[int(np.argmax(rms))])
    assert 0.25 <= worst < 0.35 or 0.75 <= worst < 0.85


def test_bad_arguments_are_one_clear_error(floor):
    with pytest.raises(ValueError, match="amplitude_mm"):
        oracle_feedforward_tracking(LIP_SEAL, -1.0, 0.1)
    with pytest.raises(ValueError, match="settle_s"):
        oracle_feedforward_tracking(LIP_SEAL, 8.0, 0.1, duration_s=5.0, settle_s=10.0)
    with pytest.raises(ValueError, match="lead_samples"):
        pulse_staircase_tracking(LIP_SEAL, floor, 8.0, 0.1, lead_samples=-1)
    with pytest.raises(ValueError, match="tolerance_mm"):
        pulse_staircase_tracking(LIP_SEAL, floor, 8.0, 0.1, tolerance_mm=math.nan)
    with pytest.raises(ValueError, match="bins"):
        error_by_phase(None, 0.1, bins=0)
    assert math.isnan(ratio_to_floor(0.3, 0.0))


def test_the_staircase_on_the_sensors_stick_state_needs_the_after_slip_waited_out(floor):
    """Issue 22, slow tracking: with the stick state read from the noisy LVDT, firing on the reading just after a
    pulse stacks pulses on a load still sliding out of the last one (measured 15-17 a run, 1.22-1.53 mm RMS over
    seeds 0-2); waiting one sample more fires none on a sliding load (0.44-0.51 mm)."""
    eager = pulse_staircase_tracking(LIP_SEAL, floor, 8.0, 0.1, stick_from="sensor", seed=0, wait_samples=0)
    waited = pulse_staircase_tracking(LIP_SEAL, floor, 8.0, 0.1, stick_from="sensor", seed=0, wait_samples=1)
    assert eager.sliding_pulses >= 5 and waited.sliding_pulses == 0
    assert waited.rms_error_mm < 0.6 < eager.rms_error_mm
    truth = pulse_staircase_tracking(LIP_SEAL, floor, 8.0, 0.1, lead_samples=6)
    assert truth.sliding_pulses == 0 and truth.rms_error_mm < waited.rms_error_mm  # the bound stays below


@pytest.mark.parametrize(
    ("kw", "word"),
    [
        ({"stick_from": "lvdt"}, "stick_from must be 'truth' or 'sensor'"),
        ({"rest_readings": 0}, "rest_readings must be a whole number >= 1"),
        ({"wait_samples": -1}, "wait_samples must be a whole number >= 0"),
    ],
)
def test_the_staircase_refuses_bad_sensor_settings(floor, kw, word):
    with pytest.raises(ValueError, match=word):
        pulse_staircase_tracking(LIP_SEAL, floor, 8.0, 0.1, **kw)
