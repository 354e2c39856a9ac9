"""The real protocol on loopback: `pneutune rig-server` in a subprocess, the Modbus backend against it.

No mock of pymodbus anywhere: every exchange is a Modbus TCP request over a socket.
"""

import json
import math
import os
import signal
import subprocess
import time

import numpy as np
import pytest
from _runtime_helpers import CLI, ServerProcess, WriteRecorder, run_cli
from pymodbus.client import ModbusTcpClient

from pneutune.loop.clock import FakeClock
from pneutune.rig import AIRPEL
from pneutune.runtime.backends import floats_to_registers, registers_to_floats
from pneutune.runtime.log import read_log, read_sidecar
from pneutune.runtime.server import DAC_REGISTERS, REG_COMMAND, REG_DAC_WRITES, REG_FAULT, REG_SUPPLY, REG_TRUE_BALANCE
from pneutune.runtime.session import prepare_run

START_MM = 12.0
#: The convergence test's step: its first command stays inside the valve span (a +10 mm step
#: saturates it, and a client stall of ~0.1 s at saturation — seen on a loaded VM — carries the
#: load into the soft stroke limit, a correct trip but not what this test is about).
STEP = "step:5"
T = AIRPEL.sample_time
#: --controller-args of the convergence run: a setting from the command line (the Airpel's run is the default's).
ARGS = '{"fine_positioning": false}'


def read_floats(port, address, n):
    c = ModbusTcpClient("127.0.0.1", port=port, timeout=2)
    assert c.connect()
    try:
        rr = c.read_holding_registers(address, count=2 * n, device_id=1)
        assert not rr.isError(), rr
        return registers_to_floats(rr.registers)
    finally:
        c.close()


def write_float(port, address, value):
    c = ModbusTcpClient("127.0.0.1", port=port, timeout=2)
    assert c.connect()
    try:
        rr = c.write_registers(address, floats_to_registers([value]), device_id=1)
        assert not rr.isError(), rr
    finally:
        c.close()


def one_line(stderr: str) -> str:
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in stderr, stderr
    return lines[0]


def test_self_tuning_over_modbus_converges_as_in_process(tmp_path, patient_config):
    """The STR over a real socket for 12 s against the lockstep twin: the run of the in-process sim.

    Lockstep keeps the physics independent of this VM's stalls (the paper's design sits near
    its stability margin: a 65 ms stall of the client is two samples of delay); the real-time
    twin is exercised by the watchdog and dry-run tests below.  With --controller-args (a setting given on
    the command line, the in-process run given it too), recorded in the sidecar.
    """
    srv = ServerProcess("--lockstep", "--start-position", str(START_MM))
    try:
        log = tmp_path / "modbus.csv"
        r = run_cli(
            "run",
            "--controller",
            "self-tuning",
            "--backend",
            srv.url,
            "--arm",
            "--reference",
            STEP,
            "--duration",
            "12",
            "--log",
            str(log),
            "--quiet",
            "--config",
            str(patient_config),
            "--controller-args",
            ARGS,
        )
        true_balance = read_floats(srv.port, REG_TRUE_BALANCE, 1)[0]
    finally:
        srv.stop()
    assert r.returncode == 0, r.stderr
    # nothing on stderr but, on a loaded machine, the timing probe's warning (said rightly before arming)
    assert "armed" in r.stdout and all("this host's timing" in ln for ln in r.stderr.splitlines() if ln.strip())
    d = read_log(log)
    n = int(round(12.0 / T))
    assert len(d["time_s"]) == n  # every sample is in the log...
    assert np.diff(d["time_s"]) == pytest.approx(np.full(n - 1, T))  # ...on the schedule, none skipped
    assert set(d["supervisor_state"]) <= {"ok", "io-miss"} and np.all(d["armed"] == 1)
    assert np.isfinite(d["io_read_s"]).all()

    ref = prepare_run(
        controller="self-tuning",
        reference=STEP,
        duration_s=12.0,
        clock=FakeClock(),
        start_position_mm=START_MM,
        log_path=tmp_path / "inproc.csv",
        controller_args=json.loads(ARGS),
    )
    assert ref.runner.run().ok
    e = read_log(tmp_path / "inproc.csv")
    # the same estimates as in-process: without an I/O miss the same samples bit for bit
    # (test_lockstep_same_twin.py); the tolerances allow this run's real clock an exchange or two lost on a
    # loaded machine (before the two paths were made one, seen: a1 -0.819 vs -0.812, b2 0.0371 vs 0.0365)
    assert d["balance_kpa"][-1] == pytest.approx(true_balance, rel=0.01)
    assert d["balance_kpa"][-1] == pytest.approx(e["balance_kpa"][-1], rel=0.005)
    assert d["a1"][-1] == pytest.approx(e["a1"][-1], abs=0.05)
    assert d["b2"][-1] == pytest.approx(e["b2"][-1], rel=0.1)
    assert (d["supervisor_state"] == "io-miss").mean() < 0.02  # a loaded machine may cost an exchange or two
    late = d["time_s"] > 10.0
    assert np.nanmean(np.abs(e["position_mm"][late] - e["reference_mm"][late])) < 0.1
    assert np.nanmean(np.abs(d["position_mm"][late] - d["reference_mm"][late])) < 0.1
    meta = read_sidecar(log)
    assert meta["backend"] == srv.url
    assert meta["controller_args"] == json.loads(ARGS) and meta["controller_description"].endswith(ARGS)


def test_killed_server_trips_watchdog_and_keeps_every_sample(tmp_path, server):
    log = tmp_path / "run.csv"
    # a patient per-request timeout (a loaded VM stalls the client for tens of ms: three slow writes
    # in a row would trip before the kill), the shipped watchdog time: the watchdog is the subject
    cfg = tmp_path / "io.toml"
    cfg.write_text("[daq]\ntimeout_s = 1.0\n")
    run = subprocess.Popen(
        [
            *CLI,
            "run",
            "--backend",
            server.url,
            "--arm",
            "--controller",
            "p",
            "--reference",
            "step:3",
            "--duration",
            "30",
            "--log",
            str(log),
            "--quiet",
            "--config",
            str(cfg),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            if log.exists() and log.read_text().count("\n") > 60:
                break
            time.sleep(0.05)
        seen_before_kill = log.read_text().count("\n") - 1
        assert seen_before_kill >= 60, run.poll() is not None and run.communicate(timeout=5)
        os.kill(server.proc.pid, signal.SIGKILL)
        server.proc.wait(timeout=5)
        out, err = run.communicate(timeout=20)
    finally:
        if run.poll() is None:
            os.kill(run.pid, signal.SIGKILL)
            run.wait()
    assert run.returncode == 3
    line = one_line(err)
    assert "tripped" in line and "watchdog" in line and str(log) in line
    d = read_log(log)
    state = d["supervisor_state"]
    k = len(state)
    assert k > seen_before_kill  # nothing written before the kill is lost...
    assert d["time_s"] == pytest.approx(np.arange(k) * T)  # ...every sample up to the trip, in order
    assert state[-1] == "tripped" and "watchdog" in d["trip_reason"][-1]
    last_ok = int(np.flatnonzero(state == "ok")[-1])
    assert last_ok >= seen_before_kill - 1
    assert set(state[last_ok + 1 : -1]) <= {"io-miss"}  # after the kill: misses, then the trip
    timeout = read_sidecar(log)["supervisor"]["watchdog_timeout_s"]
    silent = d["wake_time_s"][-1] - d["wake_time_s"][last_ok]
    assert timeout <= silent + T  # it waited for the timeout...
    assert silent <= timeout + 2 * T + 0.1  # ...and tripped within it (plus the sample it noticed in)
    assert read_sidecar(log)["outcome"]["trip"]["check"] == "watchdog"


def test_dry_run_reads_and_logs_but_writes_nothing(tmp_path, server):
    log = tmp_path / "dry.csv"
    dac_before = read_floats(server.port, DAC_REGISTERS[0], 2)
    r = run_cli(
        "run", "--backend", server.url, "--controller", "self-tuning", "--duration", "1.5", "--log", str(log), "--quiet"
    )
    assert r.returncode == 0, r.stderr
    assert "dry run" in r.stdout
    assert read_floats(server.port, REG_DAC_WRITES, 1)[0] == 0.0
    assert read_floats(server.port, DAC_REGISTERS[0], 2) == pytest.approx(dac_before)
    d = read_log(log)
    assert len(d["time_s"]) == int(round(1.5 / T)) and np.all(d["armed"] == 0)
    ok = d["supervisor_state"] == "ok"
    assert ok.mean() > 0.95  # (a loaded machine may cost an exchange: io-miss, no command)
    assert np.isfinite(d["u_prime_kpa"][ok]).all() and np.isnan(d["io_write_s"]).all()


def test_server_stops_cleanly_on_sigterm_and_sigint():
    for sig in (signal.SIGTERM, signal.SIGINT):
        srv = ServerProcess()
        rc, out, err = srv.stop(sig)
        assert rc == 0 and "stopped after" in out and "Traceback" not in err


def test_server_rejects_bad_writes(server):
    c = ModbusTcpClient("127.0.0.1", port=server.port, timeout=2)
    assert c.connect()
    try:
        assert c.write_registers(0, floats_to_registers([1.0]), device_id=1).isError()  # AIN is read-only
        assert c.write_registers(REG_FAULT[1], floats_to_registers([7.0]), device_id=1).isError()  # no such mode
        assert c.write_registers(DAC_REGISTERS[0], floats_to_registers([math.nan]), device_id=1).isError()
        assert not c.write_registers(DAC_REGISTERS[0], floats_to_registers([9.0, -1.0]), device_id=1).isError()
        rr = c.read_holding_registers(DAC_REGISTERS[0], count=4, device_id=1)
        assert registers_to_floats(rr.registers) == [5.0, 0.0]  # clipped to the T7's 0-5 V like a DAC
    finally:
        c.close()


AT_ROW = 30


@pytest.mark.parametrize(
    "register, value, check, reason",
    [
        (REG_FAULT[1], 1.0, "sensor-nan", "p1 sensor reads nan"),
        (REG_FAULT[2], 3.0, "sensor-range", "wire break"),
        (REG_FAULT[0], 2.0, "sensor-stuck", "position sensor stuck"),
        (REG_SUPPLY, 0.0, "supply", "supply lost"),
    ],
    ids=["nan", "wire-break", "stuck", "supply-loss"],
)
def test_injected_faults_over_modbus_reach_safe_state_within_one_sample(
    tmp_path, shared_server, patient_config, register, value, check, reason
):
    port = shared_server.port
    write_float(port, REG_COMMAND, 1.0)  # fresh twin: mid-stroke, healthy, full supply
    log = tmp_path / "run.csv"
    setup = prepare_run(
        controller="self-tuning",
        backend=shared_server.url,
        arm=True,
        reference="step:3",
        duration_s=4.0,
        log_path=log,
        config=patient_config,
    )
    rec = WriteRecorder(setup)
    injector = ModbusTcpClient("127.0.0.1", port=port, timeout=2)
    assert injector.connect()

    def inject(row):
        if setup.runner.logger.rows == AT_ROW:  # right after row AT_ROW - 1 is logged
            injector.write_registers(register, floats_to_registers([value]), device_id=1)

    setup.runner.on_sample = inject
    try:
        res = setup.runner.run()
        dac = read_floats(port, DAC_REGISTERS[0], 2)
    finally:
        injector.close()
    assert res.trip is not None and res.trip.check == check, res.trip
    d = read_log(log)
    state = d["supervisor_state"]
    trip_row = len(state) - 1
    assert state[trip_row] == "tripped" and reason in d["trip_reason"][trip_row]
    # healthy until the fault (a loaded machine may cost an exchange: io-miss, tolerated)
    assert set(state[:AT_ROW]) <= {"ok", "io-miss"}
    misses = np.cumsum(state == "io-miss")
    first = AT_ROW + int(np.argmax(state[AT_ROW:] != "io-miss"))  # first reading after the injection
    if check == "sensor-stuck":
        n = setup.config.supervisor.stuck_samples
        seen = trip_row - first + 1 - (misses[trip_row] - misses[first])
        assert n - 1 <= seen <= n  # n identical readings (the last healthy one may be the frozen value)
    elif check == "supply":
        # the chambers collapse within a sample of the loss; a late server tick may add one
        assert first <= trip_row <= first + 2
    else:
        assert trip_row == first  # the first reading that shows it
    safe = setup.valve_map.volts(setup.supervisor.safe_balance_kpa)
    in_trip_sample = [w for w in rec.writes if w[0] == trip_row]
    assert in_trip_sample and in_trip_sample[0][1:] == pytest.approx(safe)
    assert all(w[1:] == pytest.approx(safe) for w in rec.writes if w[0] >= trip_row)
    assert dac == pytest.approx(safe, abs=1e-6)  # FLOAT32 on the wire


def test_run_stops_on_sigterm_through_safe_state(tmp_path):
    log = tmp_path / "run.csv"
    run = subprocess.Popen(
        [*CLI, "run", "--backend", "sim", "--controller", "p", "--duration", "30", "--log", str(log), "--quiet"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and not (log.exists() and log.read_text().count("\n") > 20):
            time.sleep(0.05)
        os.kill(run.pid, signal.SIGTERM)
        out, err = run.communicate(timeout=20)
    finally:
        if run.poll() is None:
            os.kill(run.pid, signal.SIGKILL)
            run.wait()
    assert run.returncode == 130
    assert "interrupted" in one_line(err)
    side = read_sidecar(log)
    assert side["outcome"]["interrupted"] is True and side["outcome"]["safe_state_written"] is True
    assert side["outcome"]["rows"] == len(read_log(log)["time_s"]) >= 20


def test_nothing_listening_is_one_line_exit_2(tmp_path):
    from _runtime_helpers import free_port

    r = run_cli(
        "run", "--backend", f"modbus://127.0.0.1:{free_port()}", "--duration", "1", "--log", str(tmp_path / "r.csv")
    )
    assert r.returncode == 2 and "cannot connect" in one_line(r.stderr)
    assert not list(tmp_path.iterdir())  # nothing logged: no log, no sidecar, no part file (issue 23)


def test_a_dry_run_against_a_lockstep_twin_says_what_it_is(tmp_path, shared_server, patient_config):
    write_float(shared_server.port, REG_COMMAND, 1.0)
    log = tmp_path / "dry.csv"
    r = run_cli(
        "run", "--backend", shared_server.url, "--controller", "p", "--duration", "3", "--log", str(log),
        "--quiet", "--config", str(patient_config),
    )  # fmt: skip
    assert r.returncode == 3
    assert "readings frozen: every sensor unchanged for 25 samples" in r.stderr and "dry run (no --arm)" in r.stderr
    assert "position sensor stuck" not in r.stderr
