"""Issue 22: slow tracking by breakaway pulses (`fine_settings={"track_slow": True}`,
`pneutune.control.pulse_tracking`).

Its settings' checks; the nominal lip seal's slow sine (8 mm @ 0.1 Hz, from no knowledge, RMS after 10 s:
measured 0.220-0.229 mm on seeds 0-4; 0.805-0.829 mm today, seeds 0-2); the cases it must leave alone bit for bit
(the fast sine, the squares, the Airpel: the staircase never takes over there); the hand-back when a slow move
ends (the load does not move at the switch); the C binding packing it (the C core's port, pt_pulse.c, in lockstep:
tests/embedded/test_pulse_lockstep.py).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pneutune.control import SelfTuningController, ValveMap
from pneutune.experiments.runs import simulate_run
from pneutune.metrics import compute_metrics
from pneutune.reference import Reference, TrapezoidalMove
from pneutune.rig import AIRPEL, LIP_SEAL

TRACK = {"track_slow": True}


def _ctrl(p, **settings):
    vm = ValveMap.for_rig(p, choked=False)
    ctrl = SelfTuningController(
        sample_time_s=p.sample_time, limits_kpa=vm.limits_kpa, fine_positioning=True, fine_settings=settings
    )
    return ctrl, vm


def _run(p, ref, seed, duration_s=30.0, **settings):
    ctrl, vm = _ctrl(p, **settings)
    return simulate_run(p, ctrl, vm, ref, duration_s, seed=seed), ctrl


@pytest.mark.parametrize(
    ("kw", "word"),
    [
        ({"track_slow": 1}, "fine_settings.track_slow must be true or false"),
        ({"track_lead_samples": 0}, "fine_settings.track_lead_samples must be > 0"),
        ({"track_window": 2.5}, "fine_settings.track_window must be a whole number"),
        ({"track_speed_mm_s": math.inf}, "fine_settings.track_speed_mm_s must be a finite number"),
        ({"track_max_move_mm": -1.0}, "fine_settings.track_max_move_mm must be > 0"),
    ],
)
def test_bad_track_settings_are_refused_in_one_line(kw, word):
    with pytest.raises(ValueError, match=word) as err:
        _ctrl(LIP_SEAL, **kw)
    assert "\n" not in str(err.value)


def test_the_lip_seals_slow_sine_meets_the_goal_from_no_knowledge():
    tr, ctrl = _run(LIP_SEAL, Reference("sine", 8.0, 0.1), seed=0, **TRACK)
    m = compute_metrics(tr, settle_s=10.0, stroke_mm=LIP_SEAL.stroke_mm)
    today, _ = _run(LIP_SEAL, Reference("sine", 8.0, 0.1), seed=0)
    m0 = compute_metrics(today, settle_s=10.0, stroke_mm=LIP_SEAL.stroke_mm)
    assert m["rms_error_mm"] <= 0.3  # issue 22's goal (measured 0.220)
    assert m0["rms_error_mm"] > 0.7  # fine positioning alone leaves the sine to the self-tuner (measured 0.83)
    assert ctrl.pulse_tracker is not None and ctrl.pulse_tracker.pulses > 100
    up, down = ctrl.pulse_tracker.heights_kpa
    assert up > 25.0 and down > 25.0  # learnt above the initial height (the seal's threshold)


def test_ramped_pulse_edges_cut_the_slow_sines_ringing():
    """`ramp_samples` (shared with fine positioning at rest): the staircase's pulses (h/2, h, h/2) with
    ``pulse_samples`` 1; on the slow sine the ringing falls well below the square pulse's (measured 9.11 -> 5.98
    kPa, seed 0) while the tracking stays near the goal (0.220 -> 0.313 mm RMS)."""
    sine = Reference("sine", 8.0, 0.1)
    square, _ = _run(LIP_SEAL, sine, seed=0, **TRACK)
    ramped, ctrl = _run(LIP_SEAL, sine, seed=0, ramp_samples=1, pulse_samples=1, **TRACK)
    m0 = compute_metrics(square, settle_s=10.0, stroke_mm=LIP_SEAL.stroke_mm)
    m = compute_metrics(ramped, settle_s=10.0, stroke_mm=LIP_SEAL.stroke_mm)
    assert ctrl.pulse_tracker is not None and ctrl.pulse_tracker.pulses > 100
    assert ctrl.pulse_tracker._shape(1) == 0.5 and ctrl.pulse_tracker._shape(2) == 1.0
    assert m["ringing_kpa"] < 0.75 * m0["ringing_kpa"]
    assert m["rms_error_mm"] <= 0.35


@pytest.mark.parametrize(
    ("p", "ref"),
    [
        (LIP_SEAL, Reference("sine", 30.0, 0.5)),  # 94 mm/s: never slow
        (LIP_SEAL, Reference("square", 5.0, 0.25)),  # a jump, then at rest: fine positioning's
        (AIRPEL, Reference("sine", 8.0, 0.1)),  # slow, but the load never sticks
    ],
)
def test_it_leaves_fast_references_squares_and_the_air_bearing_alone_bit_for_bit(p, ref):
    a, ca = _run(p, ref, seed=1, duration_s=16.0)
    b, cb = _run(p, ref, seed=1, duration_s=16.0, **TRACK)
    assert cb.pulse_tracker is not None and cb.pulse_tracker.pulses == 0
    np.testing.assert_array_equal(np.asarray(a.data["u_prime_kpa"]), np.asarray(b.data["u_prime_kpa"]))


def test_a_slow_move_is_tracked_and_handed_back_without_a_bump():
    ref = TrapezoidalMove(-10.0, 4.0, 40.0, start_s=4.0)  # 4 mm/s, from rest to rest
    tr, ctrl = _run(LIP_SEAL, ref, seed=0, duration_s=12.0, **TRACK)
    base, _ = _run(LIP_SEAL, ref, seed=0, duration_s=12.0)
    t = np.asarray(tr.data["time_s"])
    e = np.asarray(tr.data["true_position_mm"]) - np.asarray(tr.data["reference_mm"])
    e0 = np.asarray(base.data["true_position_mm"]) - np.asarray(base.data["reference_mm"])
    assert ctrl.pulse_tracker is not None and ctrl.pulse_tracker.pulses > 10
    assert not ctrl.pulse_tracker.active  # handed back once the reference stood still
    after = t > 7.0  # the move ends at 6.6 s
    # measured: 0.73 mm against 2.41 mm without it, and no move at the switch (the load stays where the last
    # pulse left it until fine positioning at rest takes it)
    assert np.abs(e[after]).max() < 0.5 * np.abs(e0[after]).max()
    assert abs(e[-1]) < 0.05


def test_the_c_binding_packs_it():
    from pneutune.embedded import pack_config
    from pneutune.embedded._ffi import STR_FLAGS, STR_X

    ctrl, _ = _ctrl(LIP_SEAL, **TRACK)
    packed = pack_config(ctrl.config)  # no longer refused (issue 22: pt_pulse.c)
    assert packed["flags"][STR_FLAGS.index("track_slow")] == 1
    ts = ctrl.config.sample_time_s
    assert packed["x"][STR_X.index("fine_track_speed_mm")] == ctrl.config.fine_settings.track_speed_mm_s * ts
