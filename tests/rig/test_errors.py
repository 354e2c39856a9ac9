"""Bad inputs raise ValueError naming the argument; the regulator span saturates as documented."""

import math

import pytest

from pneutune.rig import AIRPEL, Rig


@pytest.fixture
def rig():
    r = Rig(AIRPEL, seed=0)
    r.reset(position_mm=19.0)
    return r


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf"), -0.01, 10.01])
def test_bad_voltages(rig, bad):
    with pytest.raises(ValueError, match="u1_volts"):
        rig.step(bad, 2.0)
    with pytest.raises(ValueError, match="u2_volts"):
        rig.step(2.0, bad)


@pytest.mark.parametrize("pos", [-0.001, 38.001, float("nan"), float("inf")])
def test_reset_outside_stroke(pos):
    with pytest.raises(ValueError, match="position_mm"):
        Rig(AIRPEL).reset(position_mm=pos)


def test_reset_takes_numpy_scalars():
    import numpy as np

    assert Rig(AIRPEL).reset(position_mm=np.float32(19.0)).position_mm == pytest.approx(19.0, abs=0.05)
    assert Rig(AIRPEL).reset(position_mm=np.int64(19)).position_mm == pytest.approx(19.0, abs=0.05)


def test_reset_at_the_stops_is_allowed():
    rig = Rig(AIRPEL)
    assert rig.reset(position_mm=0.0).position_mm == pytest.approx(0.0, abs=0.05)
    assert rig.reset(position_mm=38.0).position_mm == pytest.approx(38.0, abs=0.05)


def test_step_before_reset_and_bad_integrator():
    with pytest.raises(RuntimeError):
        Rig(AIRPEL).step(2.0, 2.0)
    with pytest.raises(ValueError, match="integrator"):
        Rig(AIRPEL, integrator="euler")


def test_set_params_outside_new_stroke(rig):
    from dataclasses import replace

    with pytest.raises(ValueError, match="stroke"):
        rig.set_params(replace(AIRPEL, stroke_mm=10.0))


def test_regulator_span_saturates(rig):
    # below 1 V -> 0 bar; above 5 V -> 8.8 bar, limited by the 7 bar supply
    for _ in range(40):
        rig.step(0.0, 9.9)
    t = rig.truth
    assert t.p1_pilot_kpa == pytest.approx(0.0, abs=1e-6)
    assert t.p2_pilot_kpa == pytest.approx(AIRPEL.supply_kpa, rel=1e-6)
    assert math.isfinite(t.position_mm) and t.position_mm == 0.0  # pushed onto the bottom stop
