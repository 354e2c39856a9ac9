"""The Coulomb level observed from the measured pressures (issue 22, `pneutune.control.friction_observer`).

Twin runs on the nominal cylinders, 30 s, metrics after 10 s, as benchmarks/friction_comp.py --observer measures.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pneutune.control import SelfTuningController, ValveMap
from pneutune.control import friction_observer as FO
from pneutune.experiments.runs import simulate_run
from pneutune.metrics import compute_metrics
from pneutune.reference import Reference
from pneutune.rig import AIRPEL, LIP_SEAL

TRACKING = {"friction_tracking_fraction": 1.0, "friction_lead_samples": 1.0}


def _run(p, ref: Reference, seed: int, **kw):
    vm = ValveMap.for_rig(p, choked=False)
    ctrl = SelfTuningController(sample_time_s=p.sample_time, limits_kpa=vm.limits_kpa, **kw)
    tr = simulate_run(p, ctrl, vm, ref, 30.0, seed=seed)
    return tr, compute_metrics(tr, settle_s=10.0, stroke_mm=p.stroke_mm), ctrl


def test_off_by_default_and_bad_settings_refused():
    assert SelfTuningController().friction_observer is not None  # the default's, from no knowledge
    assert SelfTuningController(friction_coulomb_n=(6.7, 6.7), friction_area_mm2=314.0).friction_observer is None
    assert SelfTuningController.paper().friction_observer is None
    assert SelfTuningController(friction_observer=False).friction_observer is None
    with pytest.raises(ValueError, match="friction_observer must be True or False, got 'yes'"):
        SelfTuningController(friction_observer="yes")
    with pytest.raises(ValueError, match="not with friction_coulomb_n"):
        SelfTuningController(friction_observer=True, friction_coulomb_n=(6.7, 6.7), friction_area_mm2=314.0)
    with pytest.raises(ValueError, match="exclusive"):
        SelfTuningController(friction_observer=True, fine_positioning=True, fine_settings={"observe_friction": True})


def test_the_fit_recovers_the_coulomb_level_and_skips_samples_straddling_a_stop():
    """Noise-free readings of a load sliding to and fro with a stop at each end (a clipped sine): sliding, u' =
    20 sign y' + 0.13 y' (mm/s) + 145 + 0.015 a; in a sample next to a stop the seal holds part of its force
    (u' = 145 + 5 sign y'), which a central-difference gate alone fits (FineLaw.observe's: 8.1 kPa): the level is
    20 kPa."""
    obs = FO.FrictionObserver(1.0)
    ts = 0.0365
    t = np.arange(800) * ts
    y = np.clip(36.0 * np.sin(2 * math.pi * 0.5 * t), -30.0, 30.0)
    v = np.gradient(y, ts)
    a = np.gradient(v, ts)
    stop = np.abs(np.diff(y, prepend=y[0])) < 1e-12
    for k in range(len(t)):
        u = 20.0 * math.copysign(1.0, v[k]) + 0.13 * v[k] + 145.0 + 0.015 * a[k]
        if stop[k] or (k + 1 < len(t) and stop[k + 1]):  # at a stop or entering one: the seal holds
            u = 145.0 + 5.0 * math.copysign(1.0, v[k])
        obs.observe(u, float(y[k]), ts)
    assert obs.ready
    assert obs.coulomb_kpa == pytest.approx(20.0, rel=0.02)


def test_from_no_knowledge_the_fast_sine_meets_its_goal_with_the_twins_level():
    """Nominal lip seal, sine 30 mm @ 0.5 Hz, seed 0: the level fitted within 7 % of the twin's Coulomb level at the
    run's pressures (docs/rig.md; measured +0.5 ... +6.5 %, seeds 0-6) and the max error <= 2.0 mm (issue 22's goal;
    measured 1.59-1.76 mm against today's 4.37-4.56 mm)."""
    tr, m, ctrl = _run(LIP_SEAL, Reference("sine", 30.0, 0.5), 0, friction_observer=True, **TRACKING)
    obs = ctrl.friction_observer
    assert obs is not None and obs.ready
    psum = float(np.mean(np.asarray(tr.data["p1_kpa"]) + np.asarray(tr.data["p2_kpa"])))
    twin_kpa = (LIP_SEAL.coulomb_n + LIP_SEAL.coulomb_n_per_kpa * psum) / LIP_SEAL.area_cap_mm2 * 1e3
    assert obs.coulomb_kpa == pytest.approx(twin_kpa, rel=0.07)
    assert m["max_abs_error_mm"] <= 2.0
    _, m_today, _ = _run(LIP_SEAL, Reference("sine", 30.0, 0.5), 0, friction_observer=False)
    assert m["rms_error_mm"] < 0.5 * m_today["rms_error_mm"]


@pytest.mark.parametrize(
    ("p", "ref"), [(LIP_SEAL, Reference("square", 5.0, 0.25)), (AIRPEL, Reference("sine", 8.0, 0.1))]
)
def test_squares_and_the_air_bearing_are_todays_bit_for_bit(p, ref):
    """The level acts only while the reference tracks (none on a square) and not below `MIN_KPA` (the Airpel's
    fits): the commands are today's default's."""
    tr, _, ctrl = _run(p, ref, 1, friction_observer=True, **TRACKING)
    today, _, _ = _run(p, ref, 1, **TRACKING)
    np.testing.assert_array_equal(np.asarray(tr.data["u_prime_kpa"]), np.asarray(today.data["u_prime_kpa"]))
    assert ctrl.friction_observer is not None and math.isfinite(ctrl.friction_observer.coulomb_kpa)


def test_reset_forgets_the_level():
    _, _, ctrl = _run(LIP_SEAL, Reference("sine", 30.0, 0.5), 0, friction_observer=True, **TRACKING)
    assert ctrl.friction_observer is not None and ctrl.friction_observer.ready and ctrl.friction.up_kpa > 0
    ctrl.reset()
    assert not ctrl.friction_observer.ready and ctrl.friction.up_kpa == 0.0


def test_the_c_binding_packs_it():
    """The C core has it too (pt_observer.c; lockstep in tests/embedded/test_observer_lockstep.py): packed, not
    refused, with the fraction the Python observer feeds forward while tracking."""
    from pneutune.control.self_tuning_config import SelfTuningConfig
    from pneutune.embedded import pack_config
    from pneutune.embedded.config_fields import STR_FLAGS, STR_X

    packed = pack_config(SelfTuningConfig(friction_observer=True, friction_tracking_fraction=1.0))
    assert packed["flags"][STR_FLAGS.index("friction_observer")] == 1
    assert packed["x"][STR_X.index("observer_fraction")] == 1.0
