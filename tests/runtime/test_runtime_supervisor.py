"""Supervisor checks one by one, on hand-made measurements (thresholds from the default TOML)."""

import dataclasses
import math

import pytest

from pneutune.control import ValveMap
from pneutune.loop.supervisor import Supervisor
from pneutune.measurement import Measurement
from pneutune.rig import AIRPEL
from pneutune.runtime.backends import measurement_from_volts
from pneutune.runtime.config import load_rig_config

CFG = load_rig_config()
VM = ValveMap.for_rig(AIRPEL)
BAL = AIRPEL.nominal_balance_kpa


def make(**over):
    cfg = dataclasses.replace(CFG.supervisor, **over)
    return Supervisor(cfg, CFG.transducers(), AIRPEL.stroke_mm, VM.limits_kpa, BAL, VM.p_eq_kpa, VM.rod_gain)


def reading(k=0, position_mm=19.0, p1_kpa=290.0, p2_kpa=125.0, force_n=44.0, volts=None) -> Measurement:
    """A healthy reading (or with `volts` overriding some sensors' voltages); `k` adds a
    little noise so the stuck check does not fire."""
    t = CFG.transducers()
    eps = 1e-4 * (k % 7)
    v = {
        "position": t["position"].to_volts(position_mm) + eps,
        "p1": t["p1"].to_volts(p1_kpa) + eps,
        "p2": t["p2"].to_volts(p2_kpa) + eps,
        "force": t["force"].to_volts(force_n) + eps,
    }
    v.update(volts or {})
    return measurement_from_volts(v, CFG, 0.036 * k)


def test_healthy_readings_pass():
    s = make()
    for k in range(200):
        assert s.check_measurement(reading(k), 0.036 * k) is None
    assert s.state == "ok" and not s.tripped


@pytest.mark.parametrize("role", ["position", "p1", "p2", "force"])
def test_nan_trips_naming_the_sensor(role):
    s = make()
    trip = s.check_measurement(reading(volts={role: math.nan}), 1.0)
    assert trip.check == "sensor-nan" and role in trip.reason and s.tripped
    assert s.trip is trip and trip.time_s == 1.0


def test_wire_break_on_live_zero_pressure_is_out_of_range():
    trip = make().check_measurement(reading(volts={"p2": 0.0}), 0.0)
    assert trip.check == "sensor-range" and "p2" in trip.reason and "wire break" in trip.reason
    # inside the margin is still a valid voltage: 0.8 V reads -30 kPa (the range check
    # passes; only the pressure limits judge the value)
    s = make(p_min_kpa=-40.0)
    assert s.check_measurement(reading(p1_kpa=-30.0, p2_kpa=460.0), 0.0) is None


def test_stuck_needs_n_identical_samples():
    s = make(stuck_samples=5)
    frozen = reading(3).position_v
    for k in range(4):
        assert s.check_measurement(reading(k, volts={"position": frozen}), 0.0) is None
    trip = s.check_measurement(reading(9, volts={"position": frozen}), 0.0)
    assert trip.check == "sensor-stuck" and "position" in trip.reason and "5 samples" in trip.reason


def test_stuck_counter_restarts_on_change():
    s = make(stuck_samples=3)
    v = reading(1).force_v
    seq = [v, v, v + 1e-3, v, v]
    assert all(s.check_measurement(reading(k, volts={"force": x}), 0.0) is None for k, x in enumerate(seq))


def test_soft_stroke_limits():
    s = make(stroke_margin_mm=2.0)
    assert s.check_measurement(reading(position_mm=2.5), 0.0) is None
    trip = make(stroke_margin_mm=2.0).check_measurement(reading(position_mm=36.5), 0.0)
    assert trip.check == "stroke" and "36.50 mm" in trip.reason and "[2.00, 36.00]" in trip.reason


def test_pressure_limits_and_supply_check():
    trip = make().check_measurement(reading(p1_kpa=590.0), 0.0)
    assert trip.check == "pressure" and "p1 = 590.0" in trip.reason
    # a saturated command drives one set-point to 0 by design: a low p2 alone is fine...
    assert make().check_measurement(reading(p1_kpa=404.0, p2_kpa=0.0), 0.0) is None
    # ...but both chambers collapsing together is a lost supply
    trip = make().check_measurement(reading(p1_kpa=130.0, p2_kpa=55.0), 0.0)
    assert trip.check == "supply" and "supply lost" in trip.reason


def test_estimator_sanity_and_validated_balance():
    s = make(estimator_warmup_samples=3)
    for k in range(3):
        assert s.check_estimate(-0.8, 0.04, 170.0 + k, 0.0) is None
        assert s.safe_balance_kpa == BAL  # still warming up: the configured balance
    assert s.check_estimate(-0.8, 0.04, 175.0, 0.0) is None
    assert s.safe_balance_kpa == 175.0
    for bad, what in (
        ((-0.8, -0.01, 175.0), "b2"),
        ((-1.0, 0.04, 175.0), "a1"),
        ((-0.8, 0.04, VM.u_prime_max_kpa + 1), "balance"),
        ((math.nan, 0.04, 1.0), "a1"),
    ):
        s = make()
        trip = s.check_estimate(*bad, 2.0)
        assert trip.check == "estimator" and what in trip.reason
        assert s.safe_balance_kpa == BAL  # an insane estimate never becomes the safe state


def test_watchdog_tolerates_misses_until_timeout():
    s = make(watchdog_timeout_s=0.25)
    s.start(10.0)
    s.io_ok(10.0)
    err = ConnectionError("Connection reset by peer\n (errno 104)")
    assert s.io_failed(err, 10.1, 1.0) is None
    assert s.io_failed(err, 10.2, 1.1) is None
    trip = s.io_failed(err, 10.26, 1.2)
    assert trip.check == "watchdog" and "260 ms" in trip.reason and "\n" not in trip.reason
    assert s.io_misses == 3
    # a success in between restarts the count
    s = make(watchdog_timeout_s=0.25)
    s.start(0.0)
    assert s.io_failed(err, 0.2, 0.0) is None
    s.io_ok(0.21)
    assert s.io_failed(err, 0.4, 0.0) is None


def test_trip_is_latched_first_reason_wins():
    s = make()
    first = s.check_measurement(reading(volts={"p1": math.nan}), 0.0)
    s.force_trip("overrun", "later", 1.0)
    assert s.trip is first


def test_bad_construction():
    with pytest.raises(ValueError, match="initial balance"):
        Supervisor(CFG.supervisor, CFG.transducers(), 38.0, (-10.0, 10.0), BAL, VM.p_eq_kpa)
    with pytest.raises(ValueError, match="stroke_mm"):
        Supervisor(CFG.supervisor, CFG.transducers(), 1.5, VM.limits_kpa, BAL, VM.p_eq_kpa)


@pytest.mark.parametrize(
    "volts, words",
    [
        ({"p1": 1e30}, "p1 sensor reads 1e+30 V, outside"),
        ({"position": -1e30}, "position sensor reads -1e+30 V"),
        ({"force": 3.0e7}, "force sensor reads 3e+07 V"),
    ],
)
def test_huge_numbers_print_readably(volts, words):
    trip = make().check_measurement(reading(volts=volts), 0.0)
    assert words in trip.reason and len(trip.reason) < 100 and "000000" not in trip.reason


def test_a_huge_pressure_value_prints_readably():
    from pneutune.loop.supervisor import _num

    assert _num(1e30, ".1f") == "1e+30" and _num(12.345, ".1f") == "12.3" and _num(-2.5e6, ".2f") == "-2.5e+06"
    assert _num(float("inf"), ".1f") == "inf"


@pytest.mark.parametrize("armed", [False, True])
def test_frozen_readings_are_not_one_stuck_sensor(armed):
    s = make()
    s.armed = armed
    frozen = reading(0)
    trip = None
    for k in range(CFG.supervisor.stuck_samples):
        trip = s.check_measurement(frozen, 0.036 * k)
    assert trip is not None and trip.check == "sensor-stuck"
    assert "readings frozen: every sensor unchanged" in trip.reason
    assert ("dry run (no --arm) against `pneutune rig-server --lockstep`" in trip.reason) is (not armed)
    assert "position sensor stuck" not in trip.reason


def test_one_stuck_sensor_is_still_named():
    s = make()
    trip = None
    for k in range(CFG.supervisor.stuck_samples):
        trip = s.check_measurement(reading(k, volts={"p2": 1.7}), 0.036 * k)
    assert trip is not None and trip.reason.startswith("p2 sensor stuck at 1.7 V")
