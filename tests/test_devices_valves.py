"""Datasheet maps and the paper's valve mapping, eqs. (1)-(3)."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pneutune.control import CRITICAL_RATIO, ValveMap
from pneutune.devices import FORCE, LVDT, P_ATM_KPA_ABS, PRESSURE, VY1100


def test_regulator_span_matches_table_one():
    assert VY1100.setpoint_kpa(1.0) == 0.0
    assert VY1100.setpoint_kpa(5.0) == pytest.approx(880.0)
    assert VY1100.setpoint_kpa(3.0) == pytest.approx(440.0)
    assert VY1100.setpoint_kpa(0.2) == 0.0 and VY1100.setpoint_kpa(9.0) == pytest.approx(880.0)
    assert VY1100.volts(VY1100.setpoint_kpa(2.7)) == pytest.approx(2.7)


@pytest.mark.parametrize("t,value", [(LVDT, 19.0), (PRESSURE, 350.0), (FORCE, -44.0)])
def test_transducers_round_trip(t, value):
    v = t.to_volts(value)
    assert t.volts_valid(v)
    assert t.from_volts(v) == pytest.approx(value)


def test_wire_break_is_invalid_for_live_zero_pressure():
    assert not PRESSURE.volts_valid(0.0)
    assert not PRESSURE.volts_valid(math.nan)
    assert FORCE.accuracy == pytest.approx(4.45)


def test_choked_range_holds_both_conditions():
    lo, hi = ValveMap.choked_p_eq_range(177.0, 700.0)
    ps = 700.0 + P_ATM_KPA_ABS
    for peq in (lo + 1e-6, hi - 1e-6, 0.5 * (lo + hi)):
        p1 = peq + 88.5
        p2 = 1.1 * (peq - 88.5)
        for p in (p1, p2):
            assert (p + P_ATM_KPA_ABS) / ps <= CRITICAL_RATIO  # filling choked
            assert P_ATM_KPA_ABS / (p + P_ATM_KPA_ABS) <= CRITICAL_RATIO  # exhausting choked


@settings(max_examples=200, deadline=None, derandomize=True)
@given(st.floats(-2000, 2000))
def test_force_asked_is_a1_times_u_prime(u):
    vm = ValveMap(p_eq_kpa=202.0, supply_kpa=700.0)
    p1, p2 = vm.setpoints_kpa(u)
    applied = vm.clip(u)
    # A1*p1 - (A1/1.1)*p2 = A1*u' (per unit A1)
    assert p1 - p2 / 1.1 == pytest.approx(applied, abs=1e-9)
    assert vm.u_prime_from_volts(*vm.volts(u)) == pytest.approx(applied, abs=1e-9)
    assert vm.u_prime_min_kpa <= applied <= vm.u_prime_max_kpa


def test_bad_valve_map_names_field():
    with pytest.raises(ValueError, match="p_eq_kpa"):
        ValveMap(p_eq_kpa=-1.0)
    with pytest.raises(ValueError, match="u_prime_kpa"):
        ValveMap(p_eq_kpa=200.0).volts(math.nan)


def test_heavy_rig_gets_a_deliverable_peq_when_asked():
    class Heavy:
        supply_kpa = 700.0
        nominal_balance_kpa = 274.0  # 7 kg on the Airpel: no Peq keeps both regulators choked

    with pytest.raises(ValueError, match="choked"):
        ValveMap.for_rig(Heavy())
    vm = ValveMap.for_rig(Heavy(), choked=False)
    p1, p2 = vm.setpoints_kpa(274.0)
    assert 0.0 < p1 <= 700.0 and 0.0 < p2 <= 700.0
    assert vm.clip(274.0) == 274.0
