"""Issue 23's safety item: the T7's own watchdog stays armed unless the safe state was written and read back.

The peer is `TwinT7`: `MiniT7` (test_runtime_t7: a T-series server written from LabJack's documentation on
pyModbusTCP's server, no pneutune server code) with the twin behind it, stepped in real time in a thread,
and the T7's watchdog acting as LabJack documents it (register names of ljm_constants.json): enabled with
WATCHDOG_TIMEOUT_S_DEFAULT = T, a device that hears no request for T s sets DAC0 / DAC1 to
WATCHDOG_DAC#_DEFAULT.  From a chosen DAC write on it refuses every DAC write with Modbus exception 4
(server device failure; a T7 does so e.g. with error 2523 when stream-out holds the DAC) and answers
everything else: the run trips on the refused writes, its safe write is refused too, and only the
device's watchdog can bring the valves back to the balance.
"""

import threading
import time

import pytest
from _runtime_helpers import free_port, run_cli
from pyModbusTCP.constants import EXP_NONE, EXP_SLAVE_DEVICE_FAILURE
from pyModbusTCP.server import DataHandler, ModbusServer
from test_runtime_t7 import DAC0, DAC1, LAST_ERR_DETAIL, SAFE, MiniT7, backend, f32_regs, regs_f32, regs_u32

from pneutune.rig import AIRPEL, Rig
from pneutune.runtime.backends import retime_params
from pneutune.runtime.log import read_log, read_sidecar

# ljm_constants.json 2025.12.18.A, transcribed (UINT32 but the two DAC values, FLOAT32)
WATCHDOG_ENABLE_DEFAULT, WATCHDOG_TIMEOUT_S_DEFAULT = 61600, 61604
WATCHDOG_DAC0_ENABLE_DEFAULT, WATCHDOG_DAC0_DEFAULT = 61640, 61642
WATCHDOG_DAC1_ENABLE_DEFAULT, WATCHDOG_DAC1_DEFAULT = 61650, 61652
TICK_S = 0.002  # the twin's step in real time (s)


class TwinT7(MiniT7):
    """`MiniT7` with the Airpel twin on AIN0-AIN3 / DAC0-DAC1, its watchdog, and DAC writes refused after
    `dac_writes_ok` (exception 4).  `refuse_safe=False` accepts a write of the safe voltages."""

    def __init__(self, *, dac_writes_ok: int, refuse_safe: bool = True):
        super().__init__()
        self.refuse_after, self.refuse_safe, self.dac_requests = dac_writes_ok, refuse_safe, 0
        self.rig = Rig(retime_params(AIRPEL, TICK_S), seed=3)
        self.rig.reset(position_mm=AIRPEL.mid_stroke_mm)
        for addr, v in ((DAC0, SAFE[0]), (DAC1, SAFE[1])):  # as if a controller had held the load
            self.regs[addr], self.regs[addr + 1] = f32_regs(v)
        self.last_request = time.monotonic()
        self.last_host_request = self.last_request  #: the host's last request (a fire restarts the timer, not this)
        self.fires: list[float] = []  #: monotonic times the watchdog set the DACs
        self.truth: list[tuple[float, float]] = []  #: (monotonic time, true position mm), every tick
        self.refused_at: float | None = None
        self.before_fire: list[float] = []  #: DAC0, DAC1 (V) when the watchdog first fired
        self._publish()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _u32(self, a):
        return regs_u32([self.regs[a], self.regs[a + 1]])

    def _f32(self, a):
        return regs_f32([self.regs[a], self.regs[a + 1]])

    def _publish(self):
        m = self.rig.last_measurement
        self.ain_volts = (m.position_v, m.p1_v, m.p2_v, m.force_v)  # MiniT7 serves them on AIN0-AIN3

    def _watchdog(self, now):
        if not (self._u32(WATCHDOG_ENABLE_DEFAULT) and self._u32(WATCHDOG_TIMEOUT_S_DEFAULT)):
            return
        if now - self.last_request < self._u32(WATCHDOG_TIMEOUT_S_DEFAULT):
            return
        if not self.fires:
            self.before_fire = [self._f32(DAC0), self._f32(DAC1)]
        for en, val, dac in (
            (WATCHDOG_DAC0_ENABLE_DEFAULT, WATCHDOG_DAC0_DEFAULT, DAC0),
            (WATCHDOG_DAC1_ENABLE_DEFAULT, WATCHDOG_DAC1_DEFAULT, DAC1),
        ):
            if self._u32(en):
                self.regs[dac], self.regs[dac + 1] = self.regs[val], self.regs[val + 1]
        self.fires.append(now)
        self.last_request = now  # the timer restarts

    def _run(self):
        t0, k = time.monotonic(), 0
        while not self._stop.is_set():
            k += 1
            delay = t0 + k * TICK_S - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            with self.lock:
                now = time.monotonic()
                self._watchdog(now)
                self.rig.step(self._f32(DAC0), self._f32(DAC1))  # u1 on DAC0, u2 on DAC1 (the default TOML)
                self._publish()
                self.truth.append((now, self.rig.truth.position_mm))

    def stop(self):
        self._stop.set()
        self._thread.join(timeout=5)

    def read_h_regs(self, address, count, srv_info):
        with self.lock:
            self.last_request = self.last_host_request = time.monotonic()  # any communication clears the timer
        return super().read_h_regs(address, count, srv_info)

    def write_h_regs(self, address, words_l, srv_info):
        with self.lock:
            self.last_request = self.last_host_request = time.monotonic()
            if address in (DAC0, DAC1):
                self.dac_requests += 1
                safe = len(words_l) == 4 and [regs_f32(words_l[:2]), regs_f32(words_l[2:])] == pytest.approx(
                    SAFE, abs=1e-6
                )
                if self.dac_requests > self.refuse_after and (self.refuse_safe or not safe):
                    if self.refused_at is None:
                        self.refused_at = self.last_request
                    self.regs[LAST_ERR_DETAIL] = 2523  # the code the T7 answered
                    return DataHandler.Return(exp_code=EXP_SLAVE_DEVICE_FAILURE)
        return super().write_h_regs(address, words_l, srv_info)


@pytest.fixture
def twin_t7():
    made = []

    def start(**kw):
        hdl = TwinT7(**kw)
        port = free_port()
        srv = ModbusServer(host="127.0.0.1", port=port, no_block=True, data_hdl=hdl)
        srv.start()
        made.append((srv, hdl))
        return hdl, port

    yield start
    for srv, hdl in made:
        srv.stop()
        hdl.stop()


def run_p(port, log, tmp_path, reference="step:3"):
    cfg = tmp_path / "patient.toml"  # the subject is the refused writes, not this VM's stalls
    cfg.write_text("[daq]\ntimeout_s = 0.5\n[supervisor]\nwatchdog_timeout_s = 5.0\n")
    return run_cli(
        "run", "--backend", f"modbus://127.0.0.1:{port}", "--arm", "--controller", "p", "--reference", reference,
        "--duration", "20", "--log", str(log), "--quiet", "--config", str(cfg),
    )  # fmt: skip


def test_refused_safe_write_leaves_the_watchdog_armed_and_it_drives_the_safe_voltages(twin_t7, tmp_path):
    hdl, port = twin_t7(dac_writes_ok=110)  # ~4 s of P control on a sine, then every DAC write refused
    log = tmp_path / "run.csv"
    r = run_p(port, log, tmp_path, "sine:3@0.5")
    assert r.returncode == 3, r.stderr
    assert "DAC writes failed in a row" in r.stderr and "exception 4" in r.stderr
    assert "safe state NOT written" in r.stderr
    assert "safe write failed: hardware watchdog left armed, it will drive DAC0" in r.stderr
    wd = read_sidecar(log)["outcome"]["hw_watchdog"]
    assert wd["armed"] and wd["disarmed"] is False and wd["status"].startswith("safe write failed: hardware")
    with hdl.lock:  # the host's last request: the watchdog may already have fired (and restarted its timer)
        last_request = hdl.last_host_request
    time.sleep(max(0.0, last_request + 1.0 + 1.5 - time.monotonic()))  # the 1 s watchdog, then the load settles
    with hdl.lock:
        fires, dac = list(hdl.fires), [hdl._f32(DAC0), hdl._f32(DAC1)]
        truth = list(hdl.truth)
    assert fires and fires[0] - last_request == pytest.approx(1.0, abs=0.05)  # it fired 1 s after the host fell silent
    after = [y for t, y in truth if t >= hdl.refused_at]
    assert hdl.before_fire != pytest.approx(SAFE, abs=1e-3)  # the valves held the last command until then...
    assert dac == pytest.approx(SAFE, abs=1e-5)  # ...and then the safe voltages
    # the load reached no stop (measured: 18.0-31.3 mm over 4 runs; with the watchdog disarmed, as before issue
    # 23, the held command's ~2 kPa ran it onto the 38 mm stop and no watchdog fired)
    assert 0.5 < min(after) and max(after) < AIRPEL.stroke_mm - 0.5
    late = [y for t, y in truth if t >= fires[0] + 1.0]
    assert max(late) - min(late) < 1.0  # held at the balance
    d = read_log(log)
    assert d["supervisor_state"][-1] == "tripped" and len(d["time_s"]) >= 110


def test_watchdog_disarmed_once_the_safe_state_reads_back(twin_t7, tmp_path):
    hdl, port = twin_t7(dac_writes_ok=60, refuse_safe=False)  # commands refused, the safe voltages taken
    log = tmp_path / "run.csv"
    r = run_p(port, log, tmp_path)
    assert r.returncode == 3 and "safe state written and verified; watchdog disarmed" in r.stderr, r.stderr
    wd = read_sidecar(log)["outcome"]["hw_watchdog"]
    assert wd["disarmed"] is True and wd["status"] == "safe state written and verified; watchdog disarmed"
    with hdl.lock:
        assert hdl._u32(WATCHDOG_ENABLE_DEFAULT) == 0 and [hdl._f32(DAC0), hdl._f32(DAC1)] == pytest.approx(SAFE)


class _IgnoresDacs(MiniT7):
    """Acknowledges DAC writes after the first `n` but keeps the old value (a DAC that does not follow)."""

    def __init__(self, n):
        super().__init__()
        self.n, self.k = n, 0

    def write_h_regs(self, address, words_l, srv_info):
        if address in (DAC0, DAC1):
            self.k += 1
            if self.k > self.n:
                return DataHandler.Return(exp_code=EXP_NONE)
        return super().write_h_regs(address, words_l, srv_info)


def test_a_safe_write_that_does_not_read_back_keeps_the_watchdog_armed():
    hdl = _IgnoresDacs(1)  # the activation's safe write is taken; later writes are acknowledged, ignored
    port = free_port()
    srv = ModbusServer(host="127.0.0.1", port=port, no_block=True, data_hdl=hdl)
    srv.start()
    try:
        be = backend(port)
        be.configure()
        be.activate()
        be.write(SAFE[0] + 0.3, SAFE[1])  # acknowledged, not applied: DAC0 keeps the safe value...
        be.set_safe_volts(SAFE[0] + 0.1, SAFE[1])  # ...which is no longer the safe state
        be.deactivate()
        wd = be.hw_watchdog
        assert wd["disarmed"] is False and wd["status"].startswith("safe state not verified: hardware watchdog left")
        assert f"DAC0 {SAFE[0]:.4f} V" in wd["status"]  # what it read back
        assert regs_u32([hdl.regs[WATCHDOG_ENABLE_DEFAULT], hdl.regs[WATCHDOG_ENABLE_DEFAULT + 1]]) == 1
        be.cleanup()
    finally:
        srv.stop()
