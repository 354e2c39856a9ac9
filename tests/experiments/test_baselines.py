"""The fixed baselines: commissioned once on the twin, then fixed gains (issue 9, part 2)."""

from dataclasses import replace

import numpy as np
import pytest

from pneutune.control import PIDController, PolePlacementController, ValveMap, poly_from_roots
from pneutune.control.baselines import (
    FIXED_OBSERVER_POLES,
    FIXED_POLES,
    POLES_SAMPLE_TIME_S,
    fixed_controller,
    scaled_poles,
)
from pneutune.experiments.base import step_metrics
from pneutune.experiments.runs import IDENT_EXCITATION, simulate_run
from pneutune.factory import commission_fixed, identification_excitation, identify_plant
from pneutune.ident import IntegratingModel
from pneutune.reference import Reference
from pneutune.rig import AIRPEL, LIP_SEAL

VM = ValveMap.for_rig(AIRPEL, choked=False)


@pytest.fixture(scope="module")
def airpel_model():
    return identify_plant(AIRPEL, VM)[0]


@pytest.mark.parametrize(("kind", "max_overshoot_pct"), [("pid", 20.0), ("pole-placement", 12.0)])
def test_commissioned_baselines_track_a_square_wave_on_the_nominal_airpel(kind, max_overshoot_pct):
    """+-2.5 mm at 0.25 Hz about mid-stroke: bounded overshoot both ways, small steady error, no stop contact.

    Measured (seed 0): PID 10-11 % overshoot, 0.03-0.04 mm; pole placement 4-5 %, 0.03 mm.
    """
    ctrl = commission_fixed(AIRPEL, VM, kind=kind)
    tr = simulate_run(AIRPEL, ctrl, VM, Reference("square", 2.5, 0.25), 9.0)
    t, y, r = tr["time_s"], tr["position_mm"], tr["reference_mm"]
    steps = [step_metrics(t, y, r, ts, ts + 2.0) for ts in (3.0, 5.0, 7.0)]  # full 5 mm steps: down, up, down
    assert [m.direction for m in steps] == ["down", "up", "down"]
    for m in steps:
        assert m.overshoot_pct <= max_overshoot_pct
        assert m.steady_state_error_mm <= 0.1
        assert m.rise_time_s <= 0.4
    assert 10.0 < y.min() and y.max() < 28.0  # nowhere near the stops (0 and 38 mm)


def test_commissioned_controllers_are_the_documented_designs(airpel_model):
    pid = commission_fixed(AIRPEL, VM, kind="pid")
    assert isinstance(pid, PIDController)
    ref = PIDController.from_model(airpel_model, sample_time_s=AIRPEL.sample_time, limits_kpa=VM.limits_kpa)
    assert (pid.kp, pid.ti_s, pid.td_s, pid.setpoint_weight) == (ref.kp, ref.ti_s, ref.td_s, ref.setpoint_weight)
    assert pid.limits_kpa == VM.limits_kpa and pid.sample_time_s == AIRPEL.sample_time
    pp = commission_fixed(AIRPEL, VM, kind="pole-placement")
    assert isinstance(pp, PolePlacementController)
    # closed loop on the fitted model: the paper's poles and the observer pole, F's root well inside
    cl = np.polyadd(np.convolve(pp.F, airpel_model.A)[::-1], np.convolve(pp.G, airpel_model.B)[::-1])[::-1]
    am = np.convolve(poly_from_roots(FIXED_POLES), poly_from_roots(FIXED_OBSERVER_POLES))
    np.testing.assert_allclose(cl[: len(am)], am, atol=1e-9)
    np.testing.assert_allclose(cl[len(am) :], 0.0, atol=1e-9)
    assert np.all(np.abs(pp.controller_poles) < 0.5)  # the paper's design has -0.95 here


def test_the_balance_comes_from_the_fit_not_from_the_excitation_guess():
    true_bal = AIRPEL.nominal_balance_kpa
    for guess in (0.9 * true_bal, 1.1 * true_bal):
        pid = commission_fixed(AIRPEL, VM, kind="pid", ident_balance_kpa=guess)
        assert abs(pid.balance_kpa - true_bal) < 0.01 * true_bal
        assert abs(pid.balance_kpa - guess) > 0.05 * true_bal
    heavy = replace(AIRPEL, mass_kg=9.0)  # no choked Peq: the default valve map is choked=False
    pp = commission_fixed(heavy, kind="pole-placement")
    assert pp.balance_kpa == pytest.approx(heavy.nominal_balance_kpa, rel=0.01)
    assert pp.limits_kpa == ValveMap.for_rig(heavy, choked=False).limits_kpa


def test_identification_excitation_per_cylinder():
    assert identification_excitation(AIRPEL) == IDENT_EXCITATION["airpel"]
    assert identification_excitation(LIP_SEAL) == IDENT_EXCITATION["lip-seal"]
    # a renamed seal cylinder still gets the larger excitation; a short stroke caps the amplitude
    assert identification_excitation(replace(LIP_SEAL, name="x"))[0] == IDENT_EXCITATION["lip-seal"][0]
    assert identification_excitation(replace(LIP_SEAL, name="x", stroke_mm=40.0))[0] == 10.0


def test_scaled_poles_keep_the_continuous_poles():
    assert scaled_poles(FIXED_POLES, POLES_SAMPLE_TIME_S) == pytest.approx(FIXED_POLES)
    doubled = scaled_poles((0.4 + 0.1j, 0.4 - 0.1j, 0.7, 0.0), 2 * POLES_SAMPLE_TIME_S)
    assert doubled == pytest.approx(((0.4 + 0.1j) ** 2, (0.4 - 0.1j) ** 2, 0.49, 0.0))
    assert isinstance(doubled[2], float)
    with pytest.raises(ValueError, match="negative real pole"):
        scaled_poles((-0.5,), 0.02)
    with pytest.raises(ValueError, match="sample_time_s"):
        scaled_poles(FIXED_POLES, 0.0)


def test_fixed_controller_places_the_default_poles_at_the_plants_sample_time():
    h = 0.02
    model = IntegratingModel(a1=-0.88, b2=0.018, d=-0.018 * 177.0, balance_kpa=177.0, residual_std=0.0, sample_time=h)
    pp = fixed_controller(model, "pole-placement", limits_kpa=VM.limits_kpa)
    expected = np.convolve(
        poly_from_roots(scaled_poles(FIXED_POLES, h)), poly_from_roots(scaled_poles(FIXED_OBSERVER_POLES, h))
    )
    np.testing.assert_allclose(pp.Am, expected, atol=1e-12)
    with pytest.raises(ValueError, match="kind"):
        fixed_controller(model, "lqr")
    with pytest.raises(ValueError, match="kind"):
        commission_fixed(AIRPEL, VM, kind="self-tuning")
    with pytest.raises(ValueError, match="sample_time_s"):
        fixed_controller(replace(model, sample_time=None), "pole-placement")
