"""`ModbusBackend`: a Modbus TCP DAQ with the LabJack T-series map (a T7, or `pneutune rig-server`).

AIN# FLOAT32 big-endian at register 2*#, DAC0/DAC1 at 1000/1002, over the bare client of
`pneutune.runtime.mbtcp`; the device check, the AIN settings and the T7's watchdog around the loop
(the class docstring; docs/runtime.md lists the register writes).
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any
from urllib.parse import urlsplit

from pneutune.loop.backend import BackendIOError
from pneutune.measurement import Measurement
from pneutune.runtime import t7
from pneutune.runtime.config import RigConfig
from pneutune.runtime.rig_backend import (
    Backend,
    DeviceCheckError,
    floats_to_registers,
    measurement_from_volts,
    registers_to_floats,
)

if TYPE_CHECKING:
    from pneutune.rig import RigParams
    from pneutune.runtime.faults import FaultSpec
    from pneutune.runtime.mbtcp import ModbusTcpClient

__all__ = ["ModbusBackend"]


class ModbusBackend(Backend):
    """A Modbus TCP DAQ with the LabJack T-series map (a T7, or `pneutune rig-server`).

    Per sample, one FC3 request reads AIN0..AIN<max> in a block and one FC16 request writes
    DAC0 and DAC1 (two, if the TOML places them apart), over `pneutune.runtime.mbtcp` (a
    bare socket client: the per-sample cost is the protocol's).  Any Modbus or socket error
    becomes `BackendIOError`; the supervisor's watchdog decides when that trips.

    At configure (unless ``[daq] product_ids = []``) it checks the device — PRODUCT_ID
    accepted, TEST reads 0x00112233, serial, firmware and bootloader recorded in
    `device_info` — and writes each sensor's AIN range, resolution index, settling and
    negative channel, reads them back and refuses a mismatch (`DeviceCheckError`, one line).
    At activate it programs the T7's own watchdog (``[daq] hw_watchdog_timeout_s``): host
    silent that long and the T7 itself sets DAC0/DAC1 to the safe voltages; a clean
    deactivate disables it again (docs/runtime.md lists the register writes).
    """

    hardware = True
    spec_form = "modbus://HOST:PORT"

    def __init__(
        self,
        host: str,
        port: int,
        config: RigConfig,
        safe_volts: tuple[float, float],
        *,
        timeout_s: float | None = None,
        sample_time_s: float = 0.0365,
    ) -> None:
        super().__init__(config, safe_volts)
        self.host, self.port = host, int(port)
        self.timeout_s = float(timeout_s) if timeout_s is not None else config.daq.io_timeout_s(sample_time_s)
        #: the patient timeout of setup and wind-down (s): the rig TOML's, never below the per-sample one
        self.setup_timeout_s = max(config.daq.setup_timeout_s, self.timeout_s)
        #: the twin time a `rig-server --lockstep` steps per sensor read (s, its LOCKSTEP_STEP_S register), read at
        #: configure; 0 for the real-time server, a T7 (USER_RAM, 0 at power-up) or without the device check
        self.lockstep_step_s = 0.0
        self.client: ModbusTcpClient | None = None  #: the connection, between configure and cleanup
        self._t0 = 0.0
        daq = config.daq
        self._ain_base = daq.ain_base_register
        self._ain_count = 2 * (config.max_ain + 1)
        self._dac_u1 = daq.dac_registers[config.regulators.u1_dac]
        self._dac_u2 = daq.dac_registers[config.regulators.u2_dac]
        self.device_info: dict = {}  #: what the device check read (sidecar)
        self.hw_watchdog: dict = {}  #: the T7 watchdog as programmed at activate, and its disarming (sidecar)

    def describe(self) -> str:
        """modbus://host:port."""
        return f"modbus://{self.host}:{self.port}"

    @classmethod
    def parse_spec(cls, spec: str, config: RigConfig) -> dict[str, Any]:
        """``modbus://HOST[:PORT]`` -> {"host": HOST, "port": PORT} (default the rig TOML's ``[daq] port``)."""
        s = spec.strip()
        u = urlsplit(s)
        try:
            port = u.port
        except ValueError:
            raise ValueError(f"--backend {spec!r}: the port must be a number in 1..65535") from None
        if u.scheme != "modbus" or not u.hostname or (u.path not in ("", "/")):
            raise ValueError(f"--backend {spec!r}: expected modbus://HOST:PORT, e.g. modbus://127.0.0.1:5020")
        return {"host": u.hostname, "port": port if port is not None else config.daq.port}

    @classmethod
    def from_spec(
        cls,
        spec: str,
        config: RigConfig,
        params: RigParams,
        *,
        safe_volts: tuple[float, float],
        period_s: float,
        seed: int = 0,
        faults: Sequence[FaultSpec] = (),
        start_position_mm: float | None = None,
    ) -> ModbusBackend:
        """The DAQ at the spec's address (`Backend.from_spec`), its per-sample timeout from the rig TOML or the
        loop period; nothing is connected before `configure`."""
        where = cls.parse_spec(spec, config)
        return cls(
            where["host"], where["port"], config, safe_volts, timeout_s=config.daq.timeout_s, sample_time_s=period_s
        )

    # ------------------------------------------------------------------ configure: connect, check, set the AINs

    def _on_configure(self) -> None:
        from pneutune.runtime.mbtcp import ModbusTcpClient, ModbusTcpError

        client = ModbusTcpClient(self.host, self.port, timeout_s=self.setup_timeout_s, unit=self.config.daq.device_id)
        self.client = client
        try:
            client.connect()
        except ModbusTcpError:
            self.client = None
            raise BackendIOError(
                f"cannot connect to {self.describe()} (is the DAQ or `pneutune rig-server` running?)"
            ) from None
        try:
            if self.config.daq.product_ids:
                self._check_device()
                self._configure_ains()
                self._read_lockstep()
                client.on_reconnect = self._recheck_identity
            else:
                self.device_info = {"checked": False}
        except BaseException:
            client.close()
            self.client = None
            raise
        client.set_timeout(self.loop_timeout_s)  # from here on, the loop's patience
        self._t0 = time.perf_counter()

    @property
    def loop_timeout_s(self) -> float:
        """The timeout of one exchange in the loop (s): the per-sample `timeout_s` against a real-time device; against
        a lockstep server the setup timeout, since there a reply's wait is this machine's scheduler, not the rig's
        time (its twin steps only when the client reads after a write), and a dead server still times out."""
        return self.setup_timeout_s if self.lockstep_step_s > 0.0 else self.timeout_s

    def _read_lockstep(self) -> None:
        """LOCKSTEP_STEP_S (46024) into `lockstep_step_s` (0 if refused or not a positive finite number, as on a T7
        whose USER_RAM a script may have written: only a sample-sized step counts), recorded in `device_info`."""
        try:
            step = t7.float32(self._regs("LOCKSTEP_STEP_S read", t7.LOCKSTEP_STEP_S, 2))
        except BackendIOError:
            step = 0.0
        # a lockstep step is a sample interval: 0.1 ms .. 1 s (the server's own bounds lie inside)
        self.lockstep_step_s = step if math.isfinite(step) and 1e-4 <= step <= 1.0 else 0.0
        self.device_info["lockstep_step_s"] = self.lockstep_step_s

    @contextmanager
    def _patient(self) -> Iterator[None]:
        """The setup timeout for the exchanges inside (activate and deactivate: the watchdog), then the one before."""
        client = self.client
        if client is None:
            yield
            return
        before = client.timeout_s
        client.set_timeout(self.setup_timeout_s)
        try:
            yield
        finally:
            client.set_timeout(before)

    def _recheck_identity(self) -> None:
        """After a dropped connection: the device reconnected to is the one checked at configure (PRODUCT_ID,
        serial number), else `ModbusTcpError` (the client closes again; nothing is written to it)."""
        from pneutune.runtime.mbtcp import ModbusTcpError

        client = self._conn
        info = self.device_info
        pid = t7.float32(client.read_holding(t7.PRODUCT_ID, 2))
        serial = t7.uint32(client.read_holding(t7.SERIAL_NUMBER, 2))
        info["reconnects"] = int(info.get("reconnects", 0)) + 1
        if pid != info.get("product_id") or serial != info.get("serial_number"):
            raise ModbusTcpError(
                f"reconnected to another device: PRODUCT_ID {pid:g}, serial {serial} "
                f"(configured: PRODUCT_ID {info.get('product_id')}, serial {info.get('serial_number')})"
            )

    @property
    def _conn(self) -> ModbusTcpClient:
        """The open connection (BackendIOError outside configure ... cleanup)."""
        if self.client is None:
            raise BackendIOError(f"{self.describe()}: not connected")
        return self.client

    def _regs(self, what: str, address: int, count: int) -> list[int]:
        """`count` holding registers from `address` (a patient timeout: configuration, not the loop)."""
        return self._exchange(what, self._conn.read_holding, address, count)

    def _put(self, what: str, address: int, registers: list[int]) -> None:
        try:
            self._exchange(what, self._conn.write_multiple, address, registers)
        except BackendIOError as exc:
            raise DeviceCheckError(f"{exc}{self._last_error_detail()}") from None

    def _last_error_detail(self) -> str:
        """'; LabJack error 2371 AIN_SETTLING_INVALID' from LAST_ERR_DETAIL, or '' if unreadable."""
        try:
            code = self._regs("LAST_ERR_DETAIL", t7.LAST_ERR_DETAIL, 1)[0]
        except BackendIOError:
            return ""
        return f"; LabJack error {code} {t7.ERROR_NAMES.get(code, '')}".rstrip() if code else ""

    def _check_device(self) -> None:
        where = self.describe()
        try:
            ident = self._regs("PRODUCT_ID read", t7.PRODUCT_ID, 8)  # PRODUCT_ID, HARDWARE, FIRMWARE, BOOTLOADER
        except BackendIOError as exc:
            raise DeviceCheckError(
                f"{where} is not a LabJack T-series device: PRODUCT_ID (register 60000) unreadable ({exc})"
            ) from None
        pid, hw, fw, boot = (t7.float32(ident[i : i + 2]) for i in range(0, 8, 2))
        accepted = self.config.daq.product_ids
        if not (math.isfinite(pid) and pid == round(pid) and int(pid) in accepted):
            raise DeviceCheckError(
                f"{where}: PRODUCT_ID reads {pid:g}, not a LabJack T-series device the rig TOML "
                f"accepts ([daq] product_ids = {list(accepted)})"
            )
        test = t7.uint32(self._regs("TEST read", t7.TEST, 2))
        if test != t7.TEST_VALUE:
            hint = " (words swapped: the client reads 32-bit values low word first)" if test == 0x22330011 else ""
            raise DeviceCheckError(f"{where}: TEST (register 55100) reads 0x{test:08X}, expected 0x00112233{hint}")
        serial = t7.uint32(self._regs("SERIAL_NUMBER read", t7.SERIAL_NUMBER, 2))
        installed = t7.uint32(self._regs("HARDWARE_INSTALLED read", t7.HARDWARE_INSTALLED, 2))
        self.device_info = {
            "checked": True,
            "product_id": int(pid),
            "product": t7.PRODUCTS.get(int(pid), str(int(pid))) + ("-Pro" if int(pid) == 7 and installed & 1 else ""),
            "serial_number": serial,
            "hardware_version": round(hw, 4),
            "firmware_version": round(fw, 4),
            "bootloader_version": round(boot, 4),
            "hardware_installed": installed,
            "test": f"0x{test:08X}",
        }
        if self.config.daq.hw_watchdog_timeout_s and int(pid) == 7 and fw < 1.0016 - 1e-6:
            raise DeviceCheckError(
                f"{where}: T7 firmware {fw:.4f} has no watchdog (needs >= 1.0016): update the "
                f"firmware or set [daq] hw_watchdog_timeout_s = 0"
            )

    def _configure_ains(self) -> None:
        """Write each sensor's AIN settings, read them back, refuse a mismatch."""
        want = []
        for role, sc in self.config.sensors.items():
            a = sc.ain
            want += [
                (role, f"AIN{a}_RANGE", t7.AIN_RANGE + 2 * a, "FLOAT32", sc.range_v),
                (role, f"AIN{a}_NEGATIVE_CH", t7.AIN_NEGATIVE_CH + a, "UINT16", sc.negative_ch),
                (role, f"AIN{a}_RESOLUTION_INDEX", t7.AIN_RESOLUTION_INDEX + a, "UINT16", sc.resolution_index),
                (role, f"AIN{a}_SETTLING_US", t7.AIN_SETTLING_US + 2 * a, "FLOAT32", sc.settling_us),
            ]
        for role, name, addr, typ, v in want:
            reg = t7.Register(name, addr, typ, "RW")
            try:
                self._put(f"{name} = {v:g} ([sensors.{role}])", addr, t7.registers_of(reg, v))
            except DeviceCheckError as exc:
                raise DeviceCheckError(f"{exc} — the device refused the rig TOML's AIN setting") from None
        got = {}
        for role, name, addr, typ, v in want:
            reg = t7.Register(name, addr, typ, "RW")
            back = t7.value_of(reg, self._regs(f"{name} read-back", addr, reg.width))
            if not (abs(back - v) <= 1e-6 * max(1.0, abs(v))):
                raise DeviceCheckError(
                    f"{self.describe()}: {name} reads back {back:g} after writing {v:g} "
                    f"([sensors.{role}]): the device did not take the setting"
                )
            got[name] = back
        self.device_info["ain_config"] = got

    # ------------------------------------------------------------------ activate / deactivate: the T7's watchdog

    def _watchdog_plan(self) -> dict[int, tuple[str, str, float]]:
        """address -> (name, type, value) of what `_on_activate` programs (enable last)."""
        dac = [0.0, 0.0]
        dac[self.config.regulators.u1_dac], dac[self.config.regulators.u2_dac] = self.safe_volts
        u, f = "UINT32", "FLOAT32"
        return {
            t7.WATCHDOG_ADVANCED_DEFAULT: ("WATCHDOG_ADVANCED_DEFAULT", u, 0),
            t7.WATCHDOG_TIMEOUT_S_DEFAULT: ("WATCHDOG_TIMEOUT_S_DEFAULT", u, self.config.daq.hw_watchdog_timeout_s),
            t7.WATCHDOG_STRICT_ENABLE_DEFAULT: ("WATCHDOG_STRICT_ENABLE_DEFAULT", u, 0),
            t7.WATCHDOG_RESET_ENABLE_DEFAULT: ("WATCHDOG_RESET_ENABLE_DEFAULT", u, 0),
            t7.WATCHDOG_DIO_ENABLE_DEFAULT: ("WATCHDOG_DIO_ENABLE_DEFAULT", u, 0),
            t7.WATCHDOG_DAC0_ENABLE_DEFAULT: ("WATCHDOG_DAC0_ENABLE_DEFAULT", u, 1),
            t7.WATCHDOG_DAC0_DEFAULT: ("WATCHDOG_DAC0_DEFAULT", f, dac[0]),
            t7.WATCHDOG_DAC1_ENABLE_DEFAULT: ("WATCHDOG_DAC1_ENABLE_DEFAULT", u, 1),
            t7.WATCHDOG_DAC1_DEFAULT: ("WATCHDOG_DAC1_DEFAULT", f, dac[1]),
        }

    def _watchdog_value(self, addr: int, typ: str):
        reg = t7.Register("", addr, typ, "RW")
        return t7.value_of(reg, self._regs(f"watchdog register {addr} read", addr, 2))

    def activate(self) -> None:
        """`Backend.activate` (the safe voltages, then the watchdog armed) with the setup timeout."""
        with self._patient():
            super().activate()

    def deactivate(self) -> None:
        """`Backend.deactivate` (the safe state, its read-back, the watchdog disarmed) with the setup timeout."""
        with self._patient():
            super().deactivate()

    def _on_activate(self) -> None:
        """Program the T7's watchdog: disable, set what differs, enable; read it all back (LabJack's order)."""
        if not (self.config.daq.product_ids and self.config.daq.hw_watchdog_timeout_s):
            self.hw_watchdog = {"armed": False}
            return
        en = t7.Register("WATCHDOG_ENABLE_DEFAULT", t7.WATCHDOG_ENABLE_DEFAULT, "UINT32", "RW")
        # "The watchdog must be disabled before writing any of the other watchdog registers"
        self._put("WATCHDOG_ENABLE_DEFAULT = 0", en.address, t7.registers_of(en, 0))
        plan = self._watchdog_plan()
        written = []
        for addr, (name, typ, v) in plan.items():
            cur = self._watchdog_value(addr, typ)
            if abs(cur - v) > 1e-6:  # the *_DEFAULT registers live in flash: write only what differs
                self._put(f"{name} = {v:g}", addr, t7.registers_of(t7.Register(name, addr, typ, "RW"), v))
                written.append(name)
        self._put("WATCHDOG_ENABLE_DEFAULT = 1", en.address, t7.registers_of(en, 1))
        for addr, (name, typ, v) in plan.items():
            back = self._watchdog_value(addr, typ)
            if abs(back - v) > 1e-5 * max(1.0, abs(v)):
                raise DeviceCheckError(
                    f"{self.describe()}: {name} reads back {back:g}, programmed {v:g}: "
                    f"the T7's watchdog is not set as asked"
                )
        if self._watchdog_value(en.address, "UINT32") != 1:
            raise DeviceCheckError(f"{self.describe()}: WATCHDOG_ENABLE_DEFAULT did not read back 1 after enabling")
        self.hw_watchdog = {
            "armed": True,
            "timeout_s": self.config.daq.hw_watchdog_timeout_s,
            "dac_volts": [plan[t7.WATCHDOG_DAC0_DEFAULT][2], plan[t7.WATCHDOG_DAC1_DEFAULT][2]],
            "written": written,
        }

    def _on_deactivate(self) -> None:
        """Disarm the T7's watchdog only once the safe state is written and reads back: else it stays armed
        and sets its safe voltages itself when the host falls silent (`hw_watchdog["status"]` says which).
        Never raises (every exchange's failure is a BackendIOError, caught)."""
        wd = self.hw_watchdog
        if not wd.get("armed"):
            return
        why = self._safe_state_unverified()
        if why is not None:
            what, detail = why
            wd.update(disarmed=False, left_armed_reason=f"{what} ({detail})")
            wd["status"] = f"{what}: {self._left_armed()} ({detail})"
            return
        en = t7.Register("WATCHDOG_ENABLE_DEFAULT", t7.WATCHDOG_ENABLE_DEFAULT, "UINT32", "RW")
        try:
            self._put("WATCHDOG_ENABLE_DEFAULT = 0", en.address, t7.registers_of(en, 0))
        except BackendIOError as exc:  # it stays armed: it will set the same safe voltages
            wd.update(disarmed=False, disarm_error=" ".join(str(exc).split()))
            wd["status"] = f"safe state written and verified; disarming failed: {self._left_armed()}"
            return
        wd.update(disarmed=True, status="safe state written and verified; watchdog disarmed")

    def _left_armed(self) -> str:
        """What the watchdog left armed will do (its programmed voltages and timeout)."""
        d0, d1 = self.hw_watchdog.get("dac_volts", [math.nan, math.nan])
        t = self.hw_watchdog.get("timeout_s", self.config.daq.hw_watchdog_timeout_s)
        return f"hardware watchdog left armed, it will drive DAC0 {d0:.4f} V, DAC1 {d1:.4f} V within {t:g} s"

    def _safe_state_unverified(self) -> tuple[str, str] | None:
        """None when the last safe state was written and DAC0/DAC1 read it back (to FLOAT32 precision); else
        (what failed, the detail)."""
        if self.safe_state_error is not None:
            return "safe write failed", f"last error: {' '.join(str(self.safe_state_error).split())}"
        want = [0.0, 0.0]
        want[self.config.regulators.u1_dac], want[self.config.regulators.u2_dac] = self.safe_volts
        try:
            regs = self.config.daq.dac_registers
            back = [t7.float32(self._regs(f"DAC{i} read-back", regs[i], 2)) for i in (0, 1)]
        except BackendIOError as exc:
            return "safe state not verified", f"read-back failed: {' '.join(str(exc).split())}"
        if any(not abs(b - w) <= 1e-4 for b, w in zip(back, want, strict=True)):
            return "safe state not verified", (
                f"DAC0 {back[0]:.4f} V, DAC1 {back[1]:.4f} V read back, safe {want[0]:.4f} V, {want[1]:.4f} V"
            )
        return None

    def on_error(self) -> None:
        """The error transition (`Backend.on_error`): the safe state, the watchdog left armed (it was never
        disarmed on this path) and said so."""
        super().on_error()
        wd = self.hw_watchdog
        if wd.get("armed") and "disarmed" not in wd:
            wd.update(disarmed=False, status=f"run ended on an error: {self._left_armed()}")

    def _on_cleanup(self) -> None:
        if self.client is not None:
            self.client.close()
            self.client = None

    # ------------------------------------------------------------------ per sample

    def _exchange(self, what: str, fn, *args):
        try:
            return fn(*args)
        except OSError as exc:  # ModbusTcpError and its exception responses
            raise BackendIOError(f"{what} from {self.describe()} failed: {' '.join(str(exc).split())}") from None

    def _read(self) -> Measurement:
        floats = registers_to_floats(
            self._exchange("AIN read", self._conn.read_holding, self._ain_base, self._ain_count)
        )
        volts = {role: floats[s.ain] for role, s in self.config.sensors.items()}
        return measurement_from_volts(volts, self.config, time.perf_counter() - self._t0)

    def _write(self, u1_volts: float, u2_volts: float) -> None:
        a, b = self._dac_u1, self._dac_u2
        if abs(a - b) == 2:  # adjacent: one request for both DACs
            lo, vals = (a, (u1_volts, u2_volts)) if a < b else (b, (u2_volts, u1_volts))
            self._exchange("DAC write", self._conn.write_multiple, lo, floats_to_registers(vals))
        else:
            self._exchange("DAC write", self._conn.write_multiple, a, floats_to_registers([u1_volts]))
            self._exchange("DAC write", self._conn.write_multiple, b, floats_to_registers([u2_volts]))
