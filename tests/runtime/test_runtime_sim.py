"""The runner on the in-process twin (as fast as possible): lifecycle, convergence, faults -> safe state."""

import math

import numpy as np
import pytest
from _runtime_helpers import WriteRecorder

from pneutune.loop.clock import FakeClock
from pneutune.runtime.backends import LifecycleError, LifecycleState, SimBackend
from pneutune.runtime.log import read_log, read_sidecar
from pneutune.runtime.session import prepare_run

START_MM = 12.0  # low enough that the self-tuning transient of a +10 mm step stays inside the soft limits


def fast_run(tmp_path, **kw):
    kw.setdefault("start_position_mm", START_MM)
    kw.setdefault("log_path", tmp_path / "run.csv")
    return prepare_run(backend="sim", clock=FakeClock(), **kw)


def test_lifecycle_outputs_only_while_active(config):
    from pneutune.rig import AIRPEL

    be = SimBackend(AIRPEL, config, (2.3, 1.6))
    with pytest.raises(LifecycleError):
        be.read()
    be.configure()
    assert be.state is LifecycleState.inactive
    be.read()  # reading while inactive is allowed (dry runs)
    with pytest.raises(LifecycleError, match="only while active"):
        be.write(2.0, 2.0)
    assert be.safe_state() is False  # inactive: nothing is driven
    be.activate()
    be.write(2.5, 1.5)
    assert be._held == (2.5, 1.5)
    with pytest.raises(ValueError, match="u2_volts"):
        be.write(2.5, math.nan)
    be.set_safe_volts(2.2, 1.7)
    be.deactivate()  # through the safe state
    # held as FLOAT32, as a T7's DAC registers (and the lockstep server) store them: 2.2 V is 2.2000000477 V
    assert be._held == tuple(float(np.float32(v)) for v in (2.2, 1.7)) and be._held != (2.2, 1.7)
    assert be.state is LifecycleState.inactive
    be.cleanup()
    assert be.state is LifecycleState.unconfigured and be.rig is None


def test_self_tuning_converges_in_process_and_logs_every_sample(tmp_path):
    setup = fast_run(tmp_path, controller="self-tuning", reference="step:10", duration_s=12.0)
    res = setup.runner.run()
    assert res.ok, res.trip
    log = read_log(tmp_path / "run.csv")
    n = setup.runner.n_samples
    assert res.samples == n == len(log["time_s"])
    assert np.all(log["supervisor_state"] == "ok")
    true_balance = setup.params.nominal_balance_kpa
    assert log["balance_kpa"][-1] == pytest.approx(true_balance, rel=0.02)
    late = log["time_s"] > 10.0
    assert np.abs(log["position_mm"][late] - log["reference_mm"][late]).mean() < 0.3
    assert log["reference_mm"][-1] == pytest.approx(START_MM + 10.0, abs=0.05)
    side = read_sidecar(tmp_path / "run.csv")
    assert side["outcome"]["samples"] == n and side["outcome"]["trip"] is None


@pytest.mark.parametrize(
    "spec, check, reason",
    [
        ("nan:p1@2", "sensor-nan", "p1 sensor reads nan"),
        ("wire-break:p2@2", "sensor-range", "wire break"),
        ("stuck:position@2", "sensor-stuck", "position sensor stuck"),
        ("supply-loss@2", "supply", "supply lost"),
    ],
)
def test_injected_fault_drives_safe_state_within_one_sample(tmp_path, spec, check, reason):
    setup = fast_run(tmp_path, controller="self-tuning", reference="step:5", duration_s=6.0, faults=[spec])
    rec = WriteRecorder(setup)
    res = setup.runner.run()
    assert res.trip is not None and res.trip.check == check, res.trip
    log = read_log(tmp_path / "run.csv")
    trip_row = len(log["time_s"]) - 1
    assert log["supervisor_state"][trip_row] == "tripped" and reason in log["trip_reason"][trip_row]
    assert np.all(log["supervisor_state"][:trip_row] == "ok")
    # the first sample that can show the fault: the twin's reading at t >= 2 s
    first = int(np.argmax(log["time_s"] >= 2.0 - 1e-9))
    if check == "sensor-stuck":
        n = setup.config.supervisor.stuck_samples
        assert first + n - 2 <= trip_row <= first + n - 1
        assert np.all(log["position_v"][trip_row - n + 2 : trip_row + 1] == log["position_v"][trip_row])
    elif check == "supply":
        # the supply goes at t = 2 s; the chambers show it at the next reading, one sample on
        assert trip_row == first + 1
    else:
        assert trip_row == first  # seen and acted on in the very sample it appears
    # the safe state reached the outputs during the trip sample, before any later sample
    safe = setup.valve_map.volts(setup.supervisor.safe_balance_kpa)
    in_trip_sample = [w for w in rec.writes if w[0] == trip_row]
    assert in_trip_sample and in_trip_sample[0][1:] == pytest.approx(safe)
    assert (log["u1_volts"][trip_row], log["u2_volts"][trip_row]) == pytest.approx(safe)
    assert all(w[1:] == pytest.approx(safe) for w in rec.writes if w[0] >= trip_row)  # and nothing else after
    # the safe balance is the estimate validated before the fault (the STR had converged close to truth)
    assert setup.supervisor.safe_balance_kpa == pytest.approx(setup.params.nominal_balance_kpa, rel=0.05)


def test_interrupt_leaves_safe_state_and_closes_log(tmp_path):
    setup = fast_run(tmp_path, controller="p", duration_s=3.0)
    inner = setup.runner.controller
    calls = {"n": 0}

    class Interrupting:
        def step(self, r, y):
            calls["n"] += 1
            if calls["n"] == 20:
                raise KeyboardInterrupt
            return inner.step(r, y)

    setup.runner.controller = Interrupting()
    rec = WriteRecorder(setup)
    res = setup.runner.run()
    assert res.interrupted and res.samples == 19 and res.safe_state_written
    safe = setup.valve_map.volts(setup.balance_kpa)
    assert rec.writes[-1][1:] == pytest.approx(safe)
    assert read_sidecar(tmp_path / "run.csv")["outcome"]["interrupted"] is True


def test_internal_error_goes_through_safe_state(tmp_path):
    setup = fast_run(tmp_path, controller="p", duration_s=3.0)

    class Broken:
        def step(self, r, y):
            raise ZeroDivisionError("bug")

    setup.runner.controller = Broken()
    rec = WriteRecorder(setup)
    with pytest.raises(ZeroDivisionError):
        setup.runner.run()
    assert rec.writes[-1][1:] == pytest.approx(setup.valve_map.volts(setup.balance_kpa))
    assert setup.backend.state is LifecycleState.unconfigured


@pytest.mark.parametrize("controller", ["p", "pole-placement"])
def test_fixed_controllers_run(tmp_path, controller):
    setup = fast_run(tmp_path, controller=controller, reference="step:5", duration_s=6.0)
    res = setup.runner.run()
    assert res.ok, res.trip
    log = read_log(tmp_path / "run.csv")
    assert np.isnan(log["a1"]).all()  # no estimator
    assert abs(log["position_mm"][-20:].mean() - (START_MM + 5.0)) < 1.0


def test_pole_placement_model_from_a_logged_run(tmp_path):
    # identify from a P-control run's log, as the paper does (Section III-B)
    ident = fast_run(
        tmp_path,
        controller="p",
        reference="square:5@0.25",
        duration_s=16.0,
        log_path=tmp_path / "p.csv",
        start_position_mm=19.0,
    )
    assert ident.runner.run().ok
    setup = fast_run(
        tmp_path, controller="pole-placement", model_path=tmp_path / "p.csv", reference="step:5", duration_s=4.0
    )
    assert "the model from" in setup.meta["controller_description"]
    assert -0.95 < setup.controller.A[1] + 1 < 0  # A = [1, a1 - 1, -a1]: a1 in (-0.95, 0)


def test_bad_options_are_value_errors(tmp_path):
    for kw, msg in (
        ({"backend": "serial:/dev/ttyS0"}, "--backend"),
        ({"backend": "modbus://:99999"}, "--backend"),
        ({"reference": "ramp:3"}, "reference"),
        ({"duration_s": -1.0}, "--duration"),
        (
            {"controller": "selftuning"},
            r"--controller 'selftuning': unknown controller \(did you mean 'self-tuning'\?\)",
        ),
        ({"faults": ["melt:p1@1"]}, "--fault"),
        ({"faults": ["nan:p3@1"]}, "--fault"),
    ):
        with pytest.raises(ValueError, match=msg):
            prepare_run(log_path=None, **kw)
    with pytest.raises(ValueError, match="--fault works with --backend sim"):
        prepare_run(backend="modbus://127.0.0.1:5020", faults=["nan:p1"])
    with pytest.raises(OSError, match="does not exist"):
        prepare_run(log_path=tmp_path / "no" / "run.csv")


def test_pole_placement_model_from_json(tmp_path):
    import json

    p = tmp_path / "model.json"
    p.write_text(json.dumps({"a1": -0.7, "b2": 0.05, "balance_kpa": 170.0}))
    setup = fast_run(tmp_path, controller="pole-placement", model_path=p, duration_s=1.0)
    assert setup.controller.A == pytest.approx([1.0, -1.7, 0.7]) and setup.controller.balance_kpa == 170.0
    p.write_text('{"a1": "steep"}')
    with pytest.raises(ValueError, match="needs numeric a1 and b2"):
        fast_run(tmp_path, controller="pole-placement", model_path=p, duration_s=1.0)


def _flaky_reads(setup, bad_rows):
    """Make the backend's read fail (BackendIOError) at the given sample numbers."""
    from pneutune.runtime.backends import BackendIOError

    be, n = setup.backend, {"k": -1}
    inner = be._read

    def read():
        n["k"] += 1
        m = inner()  # the twin still advances: the plant does not wait for the DAQ
        if n["k"] in bad_rows:
            raise BackendIOError("AIN read timed out")
        return m

    be._read = read


def test_io_miss_drives_the_balance_then_resumes(tmp_path):
    setup = fast_run(tmp_path, controller="self-tuning", reference="step:5", duration_s=4.0)
    _flaky_reads(setup, {40, 41, 42})  # 3 x 36.5 ms: inside the 0.25 s watchdog
    rec = WriteRecorder(setup)
    res = setup.runner.run()
    assert res.ok and res.io_misses == 3
    log = read_log(tmp_path / "run.csv")
    assert list(log["supervisor_state"][39:44]) == ["ok", "io-miss", "io-miss", "io-miss", "ok"]
    assert np.isnan(log["position_mm"][40:43]).all()
    safe = setup.valve_map.volts(setup.balance_kpa)  # still in warm-up: the configured balance
    for row in (40, 41, 42):
        assert [w[1:] for w in rec.writes if w[0] == row] == [pytest.approx(safe)]
        assert log["u_prime_kpa"][row] == pytest.approx(setup.balance_kpa)
    assert len(log["time_s"]) == setup.runner.n_samples
    # the STR was told: no estimator update may regress across the gap
    # 2 at the start, 2 after the gap, and those the stuck gate skipped (the bumpless start holds the load still)
    ctrl = setup.controller
    assert ctrl.rls.n_updates == ctrl.samples - 4 - ctrl.stuck_skips


def test_io_misses_past_the_watchdog_timeout_trip(tmp_path):
    setup = fast_run(tmp_path, controller="p", duration_s=4.0)
    _flaky_reads(setup, set(range(30, 200)))
    res = setup.runner.run()
    assert res.trip is not None and res.trip.check == "watchdog"
    log = read_log(tmp_path / "run.csv")
    period = setup.runner.scheduler.period_s
    timeout = setup.config.supervisor.watchdog_timeout_s
    # the last good exchange was sample 29; the trip comes at the first sample >= timeout after it
    assert len(log["time_s"]) - 1 == 29 + int(np.ceil(timeout / period - 1e-9))
    assert "AIN read timed out" in log["trip_reason"][-1]
