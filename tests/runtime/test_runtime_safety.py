"""Issue 11's safety gaps, on hand-made inputs: write liveness apart from reads, a load starting on its end stop."""

import dataclasses

import numpy as np
import pytest
from test_runtime_supervisor import BAL, CFG, VM, make, reading

from pneutune.loop.clock import FakeClock
from pneutune.rig import AIRPEL
from pneutune.runtime.backends import BackendIOError, SimBackend
from pneutune.runtime.log import read_log
from pneutune.runtime.session import prepare_run

ERR = BackendIOError("DAC write from modbus://x failed: Modbus exception 4")


def test_failed_writes_trip_although_reads_succeed():
    s = make()
    s.start(0.0)
    t = 0.0
    for _k in range(CFG.supervisor.max_write_failures - 1):
        t += 0.0365
        s.io_ok(t, "read")
        assert s.io_failed(ERR, t + 0.001, t, "write") is None
    trip = s.io_failed(ERR, t + 0.04, t + 0.0365, "write")
    assert trip.check == "watchdog" and "DAC writes failed in a row" in trip.reason and "exception 4" in trip.reason


def test_an_accepted_write_resets_the_failure_count_but_not_the_silence():
    s = make(max_write_failures=100, watchdog_timeout_s=0.25)
    s.start(0.0)
    s.io_ok(0.01, "write")
    t = 0.01
    while t < 0.25:  # every read good, every write refused: the write timer runs out
        t += 0.0365
        s.io_ok(t, "read")
        trip = s.io_failed(ERR, t, t, "write")
        if trip:
            break
    assert trip is not None and "no accepted DAC write for" in trip.reason
    assert 0.25 <= t - 0.01 < 0.25 + 0.0365


def test_reads_alone_keep_the_old_behaviour():
    s = make()
    s.start(10.0)
    assert s.io_failed(ERR, 10.2, 1.0) is None  # kind defaults to a read
    assert "no valid reading" in s.io_failed(ERR, 10.26, 1.1).reason


def test_load_on_the_bottom_stop_lifts_off_then_the_soft_limits_apply():
    s = make()
    assert s.check_measurement(reading(0, position_mm=-0.004), 0.0) is None  # on the stop, not a trip
    assert s.lifting_off
    assert s.check_measurement(reading(1, position_mm=0.6), 0.5) is None
    assert s.check_measurement(reading(2, position_mm=1.5), 0.6) is None  # inside: lift-off done
    assert not s.lifting_off and s.liftoff_done_s == 0.6
    trip = s.check_measurement(reading(3, position_mm=0.8), 0.7)  # back below the soft limit: trip
    assert trip.check == "stroke" and "soft stroke limits" in trip.reason


def test_lift_off_has_its_own_time_limit_and_no_leave_beyond_the_stop():
    s = make(liftoff_timeout_s=1.0)
    assert s.check_measurement(reading(0, position_mm=0.0), 0.0) is None
    assert s.check_measurement(reading(1, position_mm=0.1), 0.9) is None
    trip = s.check_measurement(reading(2, position_mm=0.1), 1.05)
    assert trip.check == "stroke" and "has not left the end stop" in trip.reason
    s = make()
    assert s.check_measurement(reading(0, position_mm=0.0), 0.0) is None
    assert "beyond the end stops" in s.check_measurement(reading(1, position_mm=-3.0), 0.1).reason


def test_a_start_outside_the_limits_but_not_on_a_stop_trips_at_once():
    trip = make().check_measurement(reading(0, position_mm=-5.0), 0.0)
    assert trip.check == "stroke" and "soft stroke limits" in trip.reason


class _RefusingWrites(SimBackend):
    """The twin whose DAC refuses every write after `ok` writes (with `takes_safe`: every write but of the
    safe voltages), while reads keep working."""

    def __init__(self, *a, ok: int = 20, takes_safe: bool = False, **kw):
        super().__init__(*a, **kw)
        self.ok, self.writes, self.takes_safe = ok, 0, takes_safe

    def _write(self, v1, v2):
        self.writes += 1
        if self.writes > self.ok and not (self.takes_safe and (v1, v2) == self.safe_volts):
            raise BackendIOError("DAC write failed: refused")
        super()._write(v1, v2)


def test_runner_trips_on_write_only_failures(tmp_path):
    setup = prepare_run(
        controller="p", reference="step:3", duration_s=5.0, clock=FakeClock(), log_path=tmp_path / "w.csv"
    )
    be = setup.backend
    setup.runner.backend = _RefusingWrites(be.params, be.config, be.safe_volts, ok=20)
    res = setup.runner.run()
    assert res.trip is not None and res.trip.check == "watchdog" and "failed in a row" in res.trip.reason
    d = read_log(tmp_path / "w.csv")
    state = d["supervisor_state"]
    n = setup.config.supervisor.max_write_failures
    assert list(state[-n:]) == ["io-miss"] * (n - 1) + ["tripped"]
    assert len(state) <= 20 + n  # the first refused write is n - 1 samples before the trip


def test_reference_is_kept_inside_the_soft_limits():
    cfg = dataclasses.replace(CFG, supervisor=dataclasses.replace(CFG.supervisor, stroke_margin_mm=1.0))
    setup = prepare_run(controller="p", reference="step:5", duration_s=0.5, clock=FakeClock(), config=cfg)
    setup.runner.reference = lambda t: 100.0  # past the top: the controller is asked for stroke - 2 margins
    rows = []
    setup.runner.on_sample = rows.append
    setup.runner.run()
    margin = setup.config.supervisor.reference_margin_mm + 1.0  # inside the 1 mm soft limit
    assert rows[0]["reference_mm"] == pytest.approx(AIRPEL.stroke_mm - margin)
    assert np.isfinite([r["u_prime_kpa"] for r in rows]).all() and BAL > 0 and VM.p_eq_kpa > 0


class _NaNAfter:
    """A controller that goes wrong: P control, then NaN from sample `k` on."""

    def __init__(self, inner, k: int):
        self.inner, self.k, self.n = inner, k, 0

    def step(self, reference_mm, position_mm):
        self.n += 1
        return float("nan") if self.n > self.k else self.inner.step(reference_mm, position_mm)


def test_a_nan_command_trips_instead_of_going_full_down(tmp_path):
    """Clipped, a NaN would be the valve span's minimum (the load dropped onto its stop) with no trip."""
    setup = prepare_run(
        controller="p", reference="step:2", duration_s=2.0, clock=FakeClock(), log_path=tmp_path / "n.csv"
    )
    setup.runner.controller = _NaNAfter(setup.runner.controller, 10)
    res = setup.runner.run()
    assert res.trip is not None and res.trip.check == "command" and "not a finite number" in res.trip.reason
    d = read_log(tmp_path / "n.csv")
    assert len(d["time_s"]) == 11 and d["supervisor_state"][-1] == "tripped"
    assert d["u_prime_kpa"][-1] == setup.supervisor.safe_balance_kpa and res.safe_state_written
    assert np.isfinite(d["u_prime_kpa"]).all()


def test_a_nan_reference_trips_before_the_controller_sees_it():
    setup = prepare_run(controller="self-tuning", reference="step:2", duration_s=2.0, clock=FakeClock())
    setup.runner.reference = lambda t: float("nan") if t > 0.3 else 0.0
    res = setup.runner.run()
    assert res.trip is not None and res.trip.check == "command" and "reference nan mm" in res.trip.reason


def test_a_missed_write_drives_the_safe_state_and_logs_it(tmp_path):
    """As after a missed read: the safe balance goes out, the row says so, and the misses in a row still trip."""
    setup = prepare_run(
        controller="p", reference="step:3", duration_s=5.0, clock=FakeClock(), log_path=tmp_path / "m.csv"
    )
    be = setup.backend
    setup.runner.backend = _RefusingWrites(be.params, be.config, be.safe_volts, ok=20, takes_safe=True)
    res = setup.runner.run()
    assert res.trip is not None and "failed in a row" in res.trip.reason  # the safe writes do not reset the count
    d = read_log(tmp_path / "m.csv")
    miss = d["supervisor_state"] == "io-miss"
    assert miss.sum() == setup.config.supervisor.max_write_failures - 1
    assert (d["u_prime_kpa"][miss] == d["safe_balance_kpa"][miss]).all()
    assert (d["u1_volts"][miss] == setup.runner.backend.safe_volts[0]).all()
