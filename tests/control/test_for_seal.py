"""`SelfTuningController.for_seal` and the table's ``self-tuning-seal`` (issue 22): the default self-tuner with
what a sealed cylinder needs, composed of parts tested on their own (fine positioning, slow tracking by pulses,
the friction observer, the tracking feed-forward).  Twin runs, 30 s, metrics after 10 s."""

from __future__ import annotations

import pytest

from pneutune.control import SEAL_SETTINGS, SelfTuningController, ValveMap
from pneutune.experiments.runs import simulate_run
from pneutune.factory import C_LOOP_CONTROLLERS, CONTROLLERS, FMU_CONTROLLERS, RIG_CONTROLLERS, build_controller
from pneutune.metrics import compute_metrics
from pneutune.reference import Reference
from pneutune.rig import AIRPEL, LIP_SEAL


def test_its_settings_and_a_prior_in_place_of_the_observer():
    c = SelfTuningController.for_seal(sample_time_s=0.0365)
    assert c.config.fine_positioning and c.config.friction_observer and c.pulse_tracker is not None
    assert c.config.friction_tracking_fraction == SEAL_SETTINGS["friction_tracking_fraction"] == 1.0
    prior = SelfTuningController.for_seal(friction_coulomb_n=(6.7, 6.7), friction_area_mm2=314.16)
    assert not prior.config.friction_observer and prior.config.friction_coulomb_n == (6.7, 6.7)
    assert SelfTuningController.for_seal(fine_positioning=False).pulse_tracker is None  # keywords override
    with pytest.raises(ValueError, match="not with friction_coulomb_n"):  # asked for both: refused, not dropped
        SelfTuningController.for_seal(friction_observer=True, friction_coulomb_n=(6.7, 6.7), friction_area_mm2=314.0)


def test_the_table_holds_it_for_simulation_a_rig_c_and_the_fmu():
    """Its C port ``self-tuning-seal-c`` runs inside the C loop, the controller FMU's ``seal`` holds both
    (tests/embedded/test_seal_lockstep.py: the lockstep)."""
    assert "self-tuning-seal" in CONTROLLERS and "self-tuning-seal" in RIG_CONTROLLERS
    assert "self-tuning-seal" in C_LOOP_CONTROLLERS and "self-tuning-seal" in FMU_CONTROLLERS
    assert (
        CONTROLLERS["self-tuning-seal"].c_port == "self-tuning-seal-c" and CONTROLLERS["self-tuning-seal"].fmu == "seal"
    )
    vm = ValveMap.for_rig(LIP_SEAL, choked=False)
    c = build_controller("self-tuning-seal", LIP_SEAL, vm)
    assert c.config.sample_time_s == LIP_SEAL.sample_time and c.config.limits_kpa == vm.limits_kpa


def _metrics(p, ctrl, ref: Reference):
    vm = ValveMap.for_rig(p, choked=False)
    tr = simulate_run(p, ctrl, vm, ref, 30.0, seed=0)
    return tr, compute_metrics(tr, settle_s=10.0, stroke_mm=p.stroke_mm)


def test_on_the_lip_seal_both_sines_meet_issue_22s_goals_from_no_knowledge():
    """Nominal lip seal, seed 0 (measured, seeds 0-2: slow sine RMS 0.220-0.229 mm, fast sine max 1.60-1.61 mm;
    the default without these parts 0.81-0.83 and 4.45-4.50 mm)."""
    vm = ValveMap.for_rig(LIP_SEAL, choked=False)
    _, slow = _metrics(LIP_SEAL, build_controller("self-tuning-seal", LIP_SEAL, vm), Reference("sine", 8.0, 0.1))
    _, fast = _metrics(LIP_SEAL, build_controller("self-tuning-seal", LIP_SEAL, vm), Reference("sine", 30.0, 0.5))
    assert slow["rms_error_mm"] <= 0.3 and fast["max_abs_error_mm"] <= 2.0


def test_on_the_air_bearing_it_is_fine_positioning_alone_bit_for_bit():
    """No part of it engages on the Airpel: the observed level stays under its floor, the command never winds
    against a held load."""
    vm = ValveMap.for_rig(AIRPEL, choked=False)
    ref = Reference("square", 5.0, 0.25)
    seal, _ = _metrics(AIRPEL, build_controller("self-tuning-seal", AIRPEL, vm), ref)
    kw = dict(sample_time_s=AIRPEL.sample_time, limits_kpa=vm.limits_kpa, fine_positioning=True)
    fine, _ = _metrics(AIRPEL, SelfTuningController(**kw), ref)
    assert seal.data["u_prime_kpa"].tolist() == fine.data["u_prime_kpa"].tolist()
