"""The rig server's T7 register emulation: a LabJack T7's register map, its rules and refusals, over the twin.

`T7Emulation` is the part of `pneutune.runtime.server.RigServer` that answers as the device: what each register
reads now (`_live`), which requests the T7 refuses (`_span`, `_validate`), what a write does (`_apply`), one
request handled whole (`_handle`), the T7's watchdog (`watchdog_check`) and the register blocks pymodbus serves
(`_device`).  It stands on the twin (`pneutune.runtime.server_twin.TwinStepping`); the Modbus transport is
`pneutune.runtime.server`.

Register map: a LabJack T7 as LabJack documents it (`pneutune.runtime.t7`, from
``ljm_constants.json``), big-endian, 32-bit values high word first; holding registers
(FC3 / FC4 read, FC16 writes, FC6 only on 16-bit values):

=============  =====================================  ====  ================================
register       name                                   r/w   served as
=============  =====================================  ====  ================================
0 + 2*#        AIN# (# = 0..15)                        r     sensor voltage (V); AIN14 the
                                                              T7's temperature sensor, AIN15 GND
1000 / 1002    DAC0 / DAC1                             r/w   regulator commands (V), clipped 0-5 V
40000 + 2*#    AIN#_RANGE (FLOAT32)                    r/w   0, 10, 1, 0.1, 0.01 (else 2370)
41000 + #      AIN#_NEGATIVE_CH (UINT16)               r/w   199, or # + 1 for even # <= 12 (2373)
41500 + #      AIN#_RESOLUTION_INDEX (UINT16)          r/w   0-8 (2375)
42000 + 2*#    AIN#_SETTLING_US (FLOAT32)              r/w   0-50 000 (2371)
43900-43905    AIN_ALL_RANGE / _NEGATIVE_CH /          r/w   write all; read the common value
               _RESOLUTION_INDEX / _SETTLING_US               (-9999 / 0xFFFF if mixed)
55000          LAST_ERR_DETAIL (UINT16)                r     the last LabJack error code
55100          TEST (UINT32)                           r     0x00112233
55110-55125    TEST_UINT16/_UINT32/_INT32/_FLOAT32     r/w   0x0011, 0x00112233, 0x8899AABB, -9999
60000-60006    PRODUCT_ID, HARDWARE_, FIRMWARE_,       r     7, 1.3, 1.0299, 0.94 (FLOAT32)
               BOOTLOADER_VERSION
60010          HARDWARE_INSTALLED (UINT32)             r     0 (a T7, not a -Pro)
60028          SERIAL_NUMBER (UINT32)                  r     470010000 (``--serial``)
61600-61653    WATCHDOG_* (UINT32; DAC#_DEFAULT        r/w   the T7's watchdog, with its effect
               FLOAT32)                                       on DAC0/DAC1 (below)
=============  =====================================  ====  ================================

The T7's refusals are served too: a read or write that starts inside a 32-bit value, ends
inside one, or writes one with FC6 is refused with LabJack error 2315
MODBUS_NUM_REGS_MUST_BE_EVEN (TEST alone may be read a word at a time: LabJack's own
quirk check reads 55101 as one register); addresses outside the map, writes to read-only
registers and configuration writes while the watchdog is enabled (2671 SWDT_ENABLED) are
refused too, and so is a read of the write-only WATCHDOG_STRICT_CLEAR (61614).  The Modbus
exception sent is 2 (illegal data address) for what the request addresses and 3 (illegal data
value) for what it writes; the LabJack code is in LAST_ERR_DETAIL (55000), as on the device.  The
bit functions (FC1 read coils, FC2 read discrete inputs, FC5 / FC15 write coils) are answered
with exception 1 (illegal function): a T7 has holding registers only.

The watchdog: enabled with a timeout of T whole seconds, a server that receives no request
for T s sets DAC0 / DAC1 to WATCHDOG_DAC#_DEFAULT (when WATCHDOG_DAC#_ENABLE_DEFAULT is 1)
and counts it in WATCHDOG_FIRES; the timer restarts.  Reset, DIO and strict-mode actions are
stored but not acted on.

pneutune's own registers (USER_RAM area; harmless on a real T7), FLOAT32:

=========  =====================  ====  ==============================================
register   name                   r/w   meaning
=========  =====================  ====  ==============================================
46000+2*#  FAULT_AIN# (# = 0..3)  r/w   0 healthy, 1 NaN, 2 stuck, 3 wire break (0 V)
46008      SUPPLY_KPA             r/w   twin supply pressure (kPa gauge); write 0 to lose it
46010      TWIN_TIME_S            r     twin time since start / reset (s)
46012      TRUE_POSITION_MM       r     the twin's true position (mm)
46014      TRUE_BALANCE_KPA       r     the twin's true static balance u' (kPa)
46016      LATE_TICKS             r     ticks the server ran late (caught up)
46018      COMMAND                w     1 = reset the twin (start position, faults
                                        cleared, supply restored, DACs at the balance)
46020      DAC_WRITES             r     write requests that touched DAC0/DAC1 so far
46022      WATCHDOG_FIRES         r     times the T7 watchdog set the DACs
46024      LOCKSTEP_STEP_S        r     lockstep: twin time stepped per sensor read after
                                        a write (s, the preset's sample time); 0 real time
=========  =====================  ====  ==============================================

46000-46025 lie in the T7's USER_RAM area, so a client written for this server is harmless on a real T7.
"""

from __future__ import annotations

import math
import time

from pneutune.runtime import t7
from pneutune.runtime.faults import FAULT_CODES
from pneutune.runtime.server_twin import TwinStepping

#: AIN channels wired to terminals the rig TOML may assign (T7: AIN0-AIN13).
N_AIN = 14
#: AIN channels served (AIN14 = the T7's temperature sensor, AIN15 = GND).
N_AIN_SERVED = 16
#: DAC0 / DAC1 registers (LabJack T-series).
DAC_REGISTERS = (t7.DAC0, t7.DAC1)
#: First register of the fault-injection / telemetry block (T7 USER_RAM0_F32).
FAULT_BASE = 46000
REG_FAULT = tuple(FAULT_BASE + 2 * i for i in range(4))
REG_SUPPLY = 46008
REG_TIME = 46010
REG_TRUE_POSITION = 46012
REG_TRUE_BALANCE = 46014
REG_LATE = 46016
REG_COMMAND = 46018
REG_DAC_WRITES = 46020
REG_WATCHDOG_FIRES = 46022
#: lockstep's step per sensor read (s), 0 in real time: what `ModbusBackend` reads to wait patiently
REG_LOCKSTEP_STEP = t7.LOCKSTEP_STEP_S
_CODE_TO_MODE = {v: k for k, v in FAULT_CODES.items()}
#: The temperature the served AIN14 shows (K): 25 degC.
AIN14_KELVIN = 298.15
_MIXED_F, _MIXED_U16 = -9999.0, 0xFFFF
#: The AIN_ALL_* registers: a write sets that setting of every served AIN (`RigServer._apply_ain_all`).
_AIN_ALL = (t7.AIN_ALL_RANGE, t7.AIN_ALL_RESOLUTION_INDEX, t7.AIN_ALL_SETTLING_US, t7.AIN_ALL_NEGATIVE_CH)


class _Refused(Exception):
    """A request the T7 refuses: Modbus exception `exc` ("address" or "value"), LabJack error `code`."""

    def __init__(self, kind: str, code: int) -> None:
        super().__init__(kind, code)
        self.kind, self.code = kind, code


#: Modbus functions on bits (read coils, read discrete inputs, write coil(s)): a T7 has none (exception 1).
_BIT_FUNCTIONS = (1, 2, 5, 15)


class _RegistersOnly:
    """The server's datastore as a T7 shows it: the bit functions answered with exception 1 (illegal function),
    before pymodbus' own address checks would answer 2; everything else passed on."""

    def __init__(self, context) -> None:
        self._context = context

    def __getattr__(self, name: str):
        return getattr(self._context, name)

    async def async_getValues(self, device_id: int, func_code: int, address: int, count: int = 1):
        from pymodbus.constants import ExcCodes

        if func_code in _BIT_FUNCTIONS:
            return ExcCodes.ILLEGAL_FUNCTION
        return await self._context.async_getValues(device_id, func_code, address, count)

    async def async_setValues(self, device_id: int, func_code: int, address: int, values):
        from pymodbus.constants import ExcCodes

        if func_code in _BIT_FUNCTIONS:
            return ExcCodes.ILLEGAL_FUNCTION
        return await self._context.async_setValues(device_id, func_code, address, values)


def _pneutune_registers() -> list[t7.Register]:
    f = "FLOAT32"
    regs = [t7.Register(f"FAULT_AIN{i}", a, f, "RW") for i, a in enumerate(REG_FAULT)]
    return regs + [
        t7.Register("SUPPLY_KPA", REG_SUPPLY, f, "RW"),
        t7.Register("TWIN_TIME_S", REG_TIME, f, "R"),
        t7.Register("TRUE_POSITION_MM", REG_TRUE_POSITION, f, "R"),
        t7.Register("TRUE_BALANCE_KPA", REG_TRUE_BALANCE, f, "R"),
        t7.Register("LATE_TICKS", REG_LATE, f, "R"),
        t7.Register("COMMAND", REG_COMMAND, f, "RW"),
        t7.Register("DAC_WRITES", REG_DAC_WRITES, f, "R"),
        t7.Register("WATCHDOG_FIRES", REG_WATCHDOG_FIRES, f, "R"),
        t7.Register("LOCKSTEP_STEP_S", REG_LOCKSTEP_STEP, f, "R"),
    ]


class T7Emulation(TwinStepping):
    """The twin as a LabJack T7 shows it over Modbus (module docstring); `RigServer.__init__` sets the attributes."""

    lockstep: bool  #: a sensor read after a DAC write steps the twin one sample (`_lockstep_read`)
    _written_since_read: bool  #: lockstep: a DAC write came since the last sensor read
    _read_since_reset: bool  #: lockstep: a sensor read came since the twin's start or reset
    registers: list[t7.Register]
    values: dict[int, float]  #: stored (configuration) values by address
    dac_writes: int
    watchdog_fires: int
    ain_volts: list[float]  #: the served AIN0-AIN15 (V)
    _owner: dict[int, t7.Register]  #: every register address -> the value it belongs to
    _ain_of: dict[str, int]  #: sensor role -> its AIN
    _last_request_s: float  #: monotonic time of the last request (the T7's watchdog)

    def _publish(self) -> None:
        """The sensors, then the T7's analog inputs the next read returns: each role on its AIN, AIN14 the
        temperature sensor, AIN15 GND."""
        super()._publish()
        ain = [0.0] * N_AIN_SERVED
        for role, v in self.sensor_volts.items():
            ain[self._ain_of[role]] = v
        ain[14] = (AIN14_KELVIN - t7.AIN14_K_AT_0V) / t7.AIN14_K_PER_V  # the T7's temperature sensor
        ain[15] = 0.0  # GND
        self.ain_volts = ain

    # ------------------------------------------------------------------ the T7's watchdog

    def watchdog_check(self, now_s: float | None = None) -> bool:
        """Fire the watchdog if enabled and no request came for its timeout; True if it fired (public for tests)."""
        v = self.values
        now = time.monotonic() if now_s is None else now_s
        timeout = v[t7.WATCHDOG_TIMEOUT_S_DEFAULT]
        if not (v[t7.WATCHDOG_ENABLE_DEFAULT] and timeout > 0 and now - self._last_request_s >= timeout):
            return False
        lo, hi = self.config.daq.dac_min_v, self.config.daq.dac_max_v
        for i, (en, val) in enumerate(
            (
                (t7.WATCHDOG_DAC0_ENABLE_DEFAULT, t7.WATCHDOG_DAC0_DEFAULT),
                (t7.WATCHDOG_DAC1_ENABLE_DEFAULT, t7.WATCHDOG_DAC1_DEFAULT),
            )
        ):
            if v[en]:
                self.dac_volts[i] = min(hi, max(lo, float(v[val])))
        self.watchdog_fires += 1
        self._last_request_s = now  # the timer restarts
        return True

    # ------------------------------------------------------------------ registers

    def _live(self, reg: t7.Register):
        """The value `reg` reads now."""
        a = reg.address
        if a < 2 * N_AIN_SERVED:
            return self.ain_volts[a // 2]
        if a in DAC_REGISTERS:
            return self.dac_volts[DAC_REGISTERS.index(a)]
        if a in REG_FAULT:
            role = self._role_of_ain(REG_FAULT.index(a))
            return float(FAULT_CODES[self.faults.modes[role]]) if role else 0.0
        live = {
            REG_SUPPLY: self.supply_kpa,
            REG_TIME: self.twin_time_s,
            REG_TRUE_POSITION: self.rig.truth.position_mm,
            REG_TRUE_BALANCE: self.rig.balance_kpa,
            REG_LATE: float(self.late_ticks),
            REG_COMMAND: 0.0,
            REG_DAC_WRITES: float(self.dac_writes),
            REG_WATCHDOG_FIRES: float(self.watchdog_fires),
            REG_LOCKSTEP_STEP: self.tick_s if self.lockstep else 0.0,
            t7.WATCHDOG_STRICT_CLEAR: 0,
        }
        if a in live:
            return live[a]
        if a == t7.AIN_ALL_RANGE:
            return self._common([self.values[t7.AIN_RANGE + 2 * i] for i in range(N_AIN_SERVED)], _MIXED_F)
        if a == t7.AIN_ALL_RESOLUTION_INDEX:
            return self._common([self.values[t7.AIN_RESOLUTION_INDEX + i] for i in range(N_AIN_SERVED)], _MIXED_U16)
        if a == t7.AIN_ALL_SETTLING_US:
            return self._common([self.values[t7.AIN_SETTLING_US + 2 * i] for i in range(N_AIN_SERVED)], _MIXED_F)
        if a == t7.AIN_ALL_NEGATIVE_CH:
            neg = [self.values[t7.AIN_NEGATIVE_CH + i] for i in range(N_AIN_SERVED)]
            if all(n == t7.SINGLE_ENDED for n in neg):
                return t7.SINGLE_ENDED
            return 1 if all(neg[i] == i + 1 for i in range(0, 13, 2)) else _MIXED_U16
        return self.values[a]

    @staticmethod
    def _common(vals, mixed):
        return vals[0] if all(v == vals[0] for v in vals) else mixed

    def _span(self, function_code: int, address: int, count: int) -> list[t7.Register]:
        """The values a request covers; _Refused unless it starts and ends on value boundaries (the T7's rule)."""
        first, last = self._owner.get(address), self._owner.get(address + count - 1)
        if first is None or last is None:
            raise _Refused("address", 0)
        whole = first.address == address and last.address + last.width == address + count
        test_words = function_code in (3, 4) and first is last and first.address == t7.TEST  # LabJack's quirk check
        if not whole and not test_words:
            raise _Refused("address", t7.ERR_NUM_REGS_MUST_BE_EVEN)
        if function_code == 6 and first.width != 1:
            raise _Refused("address", t7.ERR_NUM_REGS_MUST_BE_EVEN)
        regs, a = [], address
        while a < address + count:
            reg = self._owner.get(a)
            if reg is None:
                raise _Refused("address", 0)
            regs.append(reg)
            a = reg.address + reg.width
        return regs

    def _validate(self, reg: t7.Register, v) -> None:
        """_Refused("value", code) for a value the T7 would not take."""
        a, vals = reg.address, self.values
        if reg.type == "FLOAT32" and not math.isfinite(v):
            raise _Refused("value", 0)
        wd_lo, wd_hi = t7.WATCHDOG_ENABLE_DEFAULT, t7.WATCHDOG_DAC1_DEFAULT + 2
        if wd_lo <= a < wd_hi:
            if a not in (t7.WATCHDOG_ENABLE_DEFAULT, t7.WATCHDOG_STRICT_CLEAR) and vals[t7.WATCHDOG_ENABLE_DEFAULT]:
                raise _Refused("value", t7.ERR_SWDT_ENABLED)
            if a == t7.WATCHDOG_ENABLE_DEFAULT and v and vals[t7.WATCHDOG_TIMEOUT_S_DEFAULT] < 1:
                raise _Refused("value", t7.ERR_SWDT_ROLLT_INVALID)
            if a in (t7.WATCHDOG_DAC0_DEFAULT, t7.WATCHDOG_DAC1_DEFAULT) and not 0.0 <= v <= 5.0:
                raise _Refused("value", t7.ERR_SWDT_DAC_SETTINGS_INVALID[a == t7.WATCHDOG_DAC1_DEFAULT])
            return
        kind, ch = self._ain_setting(a)
        if kind == "range" and not any(abs(v - r) <= 1e-6 * max(r, 1e-3) for r in t7.T7_AIN_RANGES):
            raise _Refused("value", t7.ERR_AIN_RANGE_INVALID)
        max_res = t7.T7_PRO_MAX_RESOLUTION if int(vals[t7.HARDWARE_INSTALLED]) & 1 else t7.T7_MAX_RESOLUTION
        if kind == "resolution" and not 0 <= v <= max_res:
            raise _Refused("value", t7.ERR_AIN_RESOLUTION_INVALID)
        if kind == "settling" and not 0.0 <= v <= t7.T7_MAX_SETTLING_US:
            raise _Refused("value", t7.ERR_AIN_SETTLING_INVALID)
        if kind == "negative":
            ok = (
                v == t7.SINGLE_ENDED
                or (ch is None and v == 1)
                or (ch is not None and ch % 2 == 0 and ch <= 12 and v == ch + 1)
            )
            if not ok:
                raise _Refused("value", t7.ERR_AIN_NEGATIVE_CHANNEL_INVALID)
        if a in REG_FAULT and v not in _CODE_TO_MODE:
            raise _Refused("value", 0)
        if a == REG_SUPPLY and not 0.0 <= v <= 1000.0:
            raise _Refused("value", 0)
        if a == REG_COMMAND and v not in (0.0, 1.0):
            raise _Refused("value", 0)

    @staticmethod
    def _ain_setting(a: int) -> tuple[str | None, int | None]:
        """('range' | 'negative' | 'resolution' | 'settling', channel or None for AIN_ALL_*) of register `a`."""
        n = N_AIN_SERVED
        if t7.AIN_RANGE <= a < t7.AIN_RANGE + 2 * n:
            return "range", (a - t7.AIN_RANGE) // 2
        if t7.AIN_NEGATIVE_CH <= a < t7.AIN_NEGATIVE_CH + n:
            return "negative", a - t7.AIN_NEGATIVE_CH
        if t7.AIN_RESOLUTION_INDEX <= a < t7.AIN_RESOLUTION_INDEX + n:
            return "resolution", a - t7.AIN_RESOLUTION_INDEX
        if t7.AIN_SETTLING_US <= a < t7.AIN_SETTLING_US + 2 * n:
            return "settling", (a - t7.AIN_SETTLING_US) // 2
        return {
            t7.AIN_ALL_RANGE: ("range", None),
            t7.AIN_ALL_NEGATIVE_CH: ("negative", None),
            t7.AIN_ALL_RESOLUTION_INDEX: ("resolution", None),
            t7.AIN_ALL_SETTLING_US: ("settling", None),
        }.get(a, (None, None))

    def _apply(self, reg: t7.Register, v) -> None:
        a = reg.address
        if a in DAC_REGISTERS:  # the T7 clips its DAC to the output range
            self.dac_volts[DAC_REGISTERS.index(a)] = min(self.config.daq.dac_max_v, max(self.config.daq.dac_min_v, v))
        elif a in REG_FAULT:
            role = self._role_of_ain(REG_FAULT.index(a))
            if role:
                self.faults.set_mode(role, _CODE_TO_MODE[int(v)])
        elif a == REG_SUPPLY:
            self._set_supply(v)
        elif a == REG_COMMAND:
            if v == 1.0:
                self._reset_twin()
        elif a in _AIN_ALL:
            self._apply_ain_all(a, v)
        elif a == t7.WATCHDOG_STRICT_CLEAR:
            pass  # any request clears the timer already
        else:
            self.values[a] = v

    def _apply_ain_all(self, a: int, v) -> None:
        """A write to an AIN_ALL_* register (`a`): the setting of every served AIN; AIN_ALL_NEGATIVE_CH = 1 makes
        each even channel <= 12 differential against the next one and the others single-ended."""
        if a == t7.AIN_ALL_RANGE:
            for i in range(N_AIN_SERVED):
                self.values[t7.AIN_RANGE + 2 * i] = v
        elif a == t7.AIN_ALL_RESOLUTION_INDEX:
            for i in range(N_AIN_SERVED):
                self.values[t7.AIN_RESOLUTION_INDEX + i] = v
        elif a == t7.AIN_ALL_SETTLING_US:
            for i in range(N_AIN_SERVED):
                self.values[t7.AIN_SETTLING_US + 2 * i] = v
        elif a == t7.AIN_ALL_NEGATIVE_CH:
            for i in range(N_AIN_SERVED):
                self.values[t7.AIN_NEGATIVE_CH + i] = (
                    (i + 1 if i % 2 == 0 and i <= 12 else t7.SINGLE_ENDED) if v == 1 else v
                )

    def _handle(self, function_code, start_address, address, count, registers, set_values):
        """One request as the T7 handles it: None when done, else the Modbus exception code to send."""
        from pymodbus.constants import ExcCodes

        try:
            regs = self._span(function_code, address, count)
            if set_values is None:  # a read: show the current state of every value it covers
                if any(reg.access == "W" for reg in regs):  # WATCHDOG_STRICT_CLEAR: write-only on a T7
                    raise _Refused("address", 0)
                if self.lockstep and self._reads_a_sensor(regs):
                    self._lockstep_read()
                for reg in regs:
                    i = reg.address - start_address
                    registers[i : i + reg.width] = t7.registers_of(reg, self._live(reg))
                return None
            vals = list(set_values)
            decoded = {
                reg: t7.value_of(reg, vals[reg.address - address : reg.address - address + reg.width]) for reg in regs
            }
            for reg, v in decoded.items():  # validate all before applying any
                if reg.access == "R":
                    raise _Refused("address", 0)
                self._validate(reg, v)
        except _Refused as exc:
            self.values[t7.LAST_ERR_DETAIL] = exc.code or self.values[t7.LAST_ERR_DETAIL]
            return ExcCodes.ILLEGAL_ADDRESS if exc.kind == "address" else ExcCodes.ILLEGAL_VALUE
        if any(reg.address in DAC_REGISTERS for reg in decoded):
            self.dac_writes += 1
            self._written_since_read = True  # lockstep: the next sensor read is a new sample
        for reg, v in decoded.items():
            self._apply(reg, v)
        self._publish()  # a fault change shows on the very next read
        return None

    def _reads_a_sensor(self, regs: list[t7.Register]) -> bool:
        """True when a read covers the analog input of a sensor (the loop's per-sample read)."""
        sensor_regs = {2 * ain for ain in self._ain_of.values()}
        return any(reg.address in sensor_regs for reg in regs)

    def _lockstep_read(self) -> None:
        """Lockstep: a sensor read after a DAC write is the next sample — the twin advances one sample interval
        holding the DAC values last written, then the read shows it; the first read after a start or reset shows
        the start.  As `SimBackend` steps its twin (each read after the first), so the two paths are one twin: the
        extra writes of a sample (activation's safe state, the safe state after a missed exchange, a write whose
        answer came late and its safe write) hold the DACs, and only the read that follows moves time on."""
        if self._written_since_read and self._read_since_reset:
            self.step_twin()  # publishes the sensors at the end of the sample
        self._written_since_read = False
        self._read_since_reset = True

    def _role_of_ain(self, ain: int) -> str | None:
        for role, a in self._ain_of.items():
            if a == ain:
                return role
        return None

    def _device(self):
        try:
            from pymodbus.simulator import DataType, SimData, SimDevice
        except ImportError:
            import pymodbus

            raise RuntimeError(
                f"rig-server needs pymodbus >= 3.16 (SimDevice with actions); found {pymodbus.__version__}"
            ) from None

        types = {
            "FLOAT32": DataType.FLOAT32,
            "UINT16": DataType.UINT16,
            "UINT32": DataType.UINT32,
            "INT32": DataType.INT32,
        }
        blocks = []
        for reg in self.registers:
            v = float(reg.default) if reg.type == "FLOAT32" else int(reg.default)
            blocks.append(SimData(reg.address, values=[v], datatype=types[reg.type], readonly=reg.access == "R"))
        return SimDevice(0, simdata=blocks, action=self._action)
