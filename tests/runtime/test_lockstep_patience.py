"""Issue 36: the lockstep path is deterministic on a loaded machine; the real-time path keeps its per-sample timeout.

`rig-server --lockstep` steps its twin only at a sensor read after a DAC write, so a reply's wall-clock wait there
measures this machine's scheduler, not the rig: the server states its step in LOCKSTEP_STEP_S (46024) and
`ModbusBackend` waits the patient setup timeout per exchange against it.  A late reply (`--reply-delay`, the request
taking effect on time, only the answer late) then leaves the run's log byte for byte that of an undelayed run; the
client as before (the per-sample timeout, 14.6 ms at the Airpel) logs I/O misses on the same server.  Against the
real-time server the per-sample timeout stands, and a late reply is still a miss.  All on loopback, a few seconds.
"""

import math
import os
import signal
import subprocess
import time

import numpy as np
import pytest
from _runtime_helpers import CLI, ServerProcess, log_without_io_times

from pneutune.loop.clock import FakeClock, MonotonicClock
from pneutune.runtime.config import SETUP_TIMEOUT_S
from pneutune.runtime.log import read_log
from pneutune.runtime.modbus_backend import ModbusBackend
from pneutune.runtime.session import prepare_run

SEED = 1
DURATION_S = 4.0  # 110 samples
#: one reply in ten 30 ms late: twice the per-sample timeout, well inside the setup timeout (0.5 s)
LATE = "30:0.1"


def _run(url: str, log, *, clock=None, duration_s: float = DURATION_S):
    setup = prepare_run(
        controller="self-tuning",
        backend=url,
        arm=True,
        reference="square:2.5@0.25",
        duration_s=duration_s,
        seed=SEED,
        clock=clock or FakeClock(),
        log_path=log,
    )
    res = setup.runner.run()
    return setup, res


def _lockstep_run(tmp_path, name: str, *extra: str):
    srv = ServerProcess("--lockstep", "--seed", str(SEED), *extra)
    try:
        setup, res = _run(srv.url, tmp_path / f"{name}.csv")
    finally:
        _, out, _ = srv.stop()
    return setup, res, out


def test_lockstep_server_states_its_step_and_the_client_waits_the_setup_timeout(tmp_path):
    """LOCKSTEP_STEP_S reads the preset's sample time on a lockstep server; the client's loop timeout is then the
    setup timeout, its per-sample `timeout_s` unchanged (the sidecar's figure)."""
    setup, res, _ = _lockstep_run(tmp_path, "a")
    be = setup.backend
    assert isinstance(be, ModbusBackend) and res.ok, res.trip
    assert be.lockstep_step_s == pytest.approx(setup.runner.scheduler.period_s, rel=1e-6)
    assert be.loop_timeout_s == be.setup_timeout_s == SETUP_TIMEOUT_S
    assert be.timeout_s == pytest.approx(0.4 * setup.runner.scheduler.period_s)
    assert be.device_info["lockstep_step_s"] == be.lockstep_step_s


def test_late_replies_on_lockstep_leave_the_log_of_an_undelayed_run(tmp_path, monkeypatch):
    """The same seed and run, one reply in ten 30 ms late: the log is byte for byte the undelayed run's (every
    column but the measured I/O durations); today's client (it does not read LOCKSTEP_STEP_S) logs I/O misses."""
    _, res0, _ = _lockstep_run(tmp_path, "undelayed")
    _, res1, out = _lockstep_run(tmp_path, "delayed", "--reply-delay", LATE)
    assert res0.ok and res1.ok, (res0.trip, res1.trip)
    late = int(out.split(" replies delayed")[0].rsplit(" ", 1)[-1])
    assert late >= 10, out  # the server did delay replies (its stop line counts them)
    assert log_without_io_times(tmp_path / "delayed.csv") == log_without_io_times(tmp_path / "undelayed.csv")
    assert set(read_log(tmp_path / "delayed.csv")["supervisor_state"]) == {"ok"}

    monkeypatch.setattr(ModbusBackend, "_read_lockstep", lambda self: None)  # the client before the lockstep patience
    setup, _, _ = _lockstep_run(tmp_path, "today", "--reply-delay", LATE)
    assert setup.backend.loop_timeout_s == setup.backend.timeout_s < 0.03
    d = read_log(tmp_path / "today.csv")
    assert int(np.sum(d["supervisor_state"] == "io-miss")) >= 1
    assert log_without_io_times(tmp_path / "today.csv") != log_without_io_times(tmp_path / "undelayed.csv")


def test_real_time_server_keeps_the_per_sample_timeout_and_misses_a_late_reply(tmp_path):
    """The real-time server reads LOCKSTEP_STEP_S 0: the loop keeps today's per-sample timeout (0.4 x the sample
    time), and replies 30 ms late (half of them) are I/O misses."""
    srv = ServerProcess("--seed", str(SEED), "--reply-delay", "30:0.5")
    try:
        setup, _ = _run(srv.url, tmp_path / "rt.csv", clock=MonotonicClock(), duration_s=1.5)
    finally:
        srv.stop()
    be = setup.backend
    assert be.lockstep_step_s == 0.0 and be.loop_timeout_s == be.timeout_s == pytest.approx(0.0146)
    d = read_log(tmp_path / "rt.csv")
    assert int(np.sum(d["supervisor_state"] == "io-miss")) >= 3


def test_a_lockstep_server_that_stops_answering_faults_in_bounded_time(tmp_path):
    """The patience is bounded: a lockstep server frozen (SIGSTOP) mid-run ends the run with a trip in a few
    setup timeouts, every sample logged and the last one the safe state; the CLI says so on one line."""
    srv = ServerProcess("--lockstep", "--seed", str(SEED))
    try:
        log = tmp_path / "dead.csv"
        setup = prepare_run(
            controller="self-tuning",
            backend=srv.url,
            arm=True,
            reference="square:2.5@0.25",
            duration_s=20.0,
            seed=SEED,
            clock=FakeClock(),
            log_path=log,
        )
        frozen: list[float] = []

        def freeze(row):
            if len(frozen) == 0 and row["time_s"] >= 1.0:
                os.kill(srv.proc.pid, signal.SIGSTOP)
                frozen.append(time.monotonic())

        setup.runner.on_sample = freeze
        res = setup.runner.run()
        waited_s = time.monotonic() - frozen[0]
    finally:
        os.kill(srv.proc.pid, signal.SIGCONT)
        srv.stop()
    assert not res.ok and res.trip is not None
    # bounded: the I/O watchdog (0.25 s) is 7 samples of the FakeClock, each a read and its safe write timing out
    # after the setup timeout; a margin of 2 samples and 2 s of a loaded machine, far below the run's 20 s
    samples = math.ceil(setup.config.supervisor.watchdog_timeout_s / setup.runner.scheduler.period_s) + 2
    assert waited_s < samples * 2 * SETUP_TIMEOUT_S + 2.0, waited_s
    assert "I/O watchdog" in str(res.trip), res.trip
    d = read_log(log)
    assert d["supervisor_state"][-1] == "tripped" and "io-miss" in set(d["supervisor_state"])
    assert d["time_s"][-1] < 2.0  # it tripped within a second of samples of the freeze


def test_run_cli_against_a_frozen_lockstep_server_is_one_line_exit_3(tmp_path):
    """`pneutune run` against a lockstep server that never answers after its setup: exit 3, one line."""
    srv = ServerProcess("--lockstep", "--seed", str(SEED))
    try:
        # freeze it once the run's setup (device check, AIN settings) has gone through: the log's first row
        log = tmp_path / "r.csv"
        p = subprocess.Popen(
            [*CLI, "run", "--backend", srv.url, "--arm", "--duration", "20", "--log", str(log), "--quiet"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        t0 = time.monotonic()
        while not log.exists() and time.monotonic() - t0 < 60 and p.poll() is None:
            time.sleep(0.05)
        os.kill(srv.proc.pid, signal.SIGSTOP)
        try:
            _, err = p.communicate(timeout=60)
        finally:
            os.kill(srv.proc.pid, signal.SIGCONT)
    finally:
        srv.stop()
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert p.returncode == 3 and len(lines) == 1, err
    assert read_log(log)["supervisor_state"][-1] == "tripped"
