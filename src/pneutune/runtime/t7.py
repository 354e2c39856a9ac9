"""The LabJack T-series Modbus map: the registers pneutune reads, writes or serves, as LabJack documents them.

Source: LabJack's ``ljm_constants.json`` (github.com/labjack/ljm_constants, version
2025.12.18.A) — addresses, types, read/write access, defaults, error codes — and the
T-series "Protocol Details [Direct Modbus TCP]" page: every value is big-endian, a 32-bit
value takes two 16-bit Modbus registers, most significant word first (AIN0 is the MSW at
address 0 and the LSW at 1).

The backend (`ModbusBackend`) uses these to check the device, set its analog inputs and
arm its watchdog; the rig server (`pneutune rig-server`) serves them with the T7's types,
defaults and refusals.  One table, so the two cannot drift apart; the tests check both
against an independent reading of LabJack's documentation.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

# ---------------------------------------------------------------- identity and test registers

PRODUCT_ID = 60000  #: FLOAT32 R: 4 (T4), 7 (T7 / T7-Pro), 8 (T8)
HARDWARE_VERSION = 60002  #: FLOAT32 R
FIRMWARE_VERSION = 60004  #: FLOAT32 R
BOOTLOADER_VERSION = 60006  #: FLOAT32 R
HARDWARE_INSTALLED = 60010  #: UINT32 R: bit0 high-resolution ADC (a -Pro), bit1 WiFi, bit2 RTC, bit3 microSD
SERIAL_NUMBER = 60028  #: UINT32 R
#: FLOAT32 R, pneutune's (T7 USER_RAM12_F32, 0 at a T7's power-up): `rig-server --lockstep` serves the twin time
#: it steps per sensor read after a DAC write (s), the real-time server 0, so a client knows a reply's wait is not
#: the rig's time (`ModbusBackend.loop_timeout_s`)
LOCKSTEP_STEP_S = 46024
TEST = 55100  #: UINT32 R: always 0x00112233 (0x22330011 = the client swaps words)
TEST_VALUE = 0x00112233
TEST_UINT16 = 55110  #: UINT16 RW, default 0x0011
TEST_UINT32 = 55120  #: UINT32 RW, default 0x00112233
TEST_INT32 = 55122  #: INT32 RW, default 0x8899AABB
TEST_FLOAT32 = 55124  #: FLOAT32 RW, default -9999.0
LAST_ERR_DETAIL = 55000  #: UINT16 R: the last LabJack error code the device saw

#: Product names by PRODUCT_ID.
PRODUCTS = {4: "T4", 7: "T7", 8: "T8"}

# ---------------------------------------------------------------- analog inputs and outputs

AIN0 = 0  #: AIN# FLOAT32 R at 2*#
AIN_RANGE = 40000  #: AIN#_RANGE FLOAT32 RW at 40000 + 2*#; T7: 0 (default = +-10 V), 10, 1, 0.1, 0.01
AIN_NEGATIVE_CH = 41000  #: AIN#_NEGATIVE_CH UINT16 RW at 41000 + #; 199 = single-ended (default)
AIN_RESOLUTION_INDEX = 41500  #: AIN#_RESOLUTION_INDEX UINT16 RW at 41500 + #; T7 0-8, T7-Pro 0-12; 0 = default
AIN_SETTLING_US = 42000  #: AIN#_SETTLING_US FLOAT32 RW at 42000 + 2*#; 0 = auto, T7 max 50 000
AIN_ALL_RANGE = 43900  #: FLOAT32 RW: writes every AIN#_RANGE; reads -9999 unless all agree
AIN_ALL_NEGATIVE_CH = 43902  #: UINT16 RW: 199 all single-ended, 1 all differential; 0xFFFF if mixed
AIN_ALL_RESOLUTION_INDEX = 43903  #: UINT16 RW; 0xFFFF if mixed
AIN_ALL_SETTLING_US = 43904  #: FLOAT32 RW; -9999 if mixed
DAC0, DAC1 = 1000, 1002  #: DAC# FLOAT32 RW (V)

T7_AIN_RANGES = (0.0, 10.0, 1.0, 0.1, 0.01)  #: AIN#_RANGE values a T7 accepts
T7_MAX_RESOLUTION, T7_PRO_MAX_RESOLUTION = 8, 12
T7_MAX_SETTLING_US = 50000.0
SINGLE_ENDED = 199
#: A T7's AIN14 is its internal LM94021 temperature sensor: TEMPERATURE_DEVICE_K = -92.6 V + 467.6
#: (T7 datasheet, "Internal Temperature Sensor"); AIN15 is tied to GND.
AIN14_K_PER_V, AIN14_K_AT_0V = -92.6, 467.6

# ---------------------------------------------------------------- the watchdog (T7 firmware >= 1.0016)

#: All UINT32 except WATCHDOG_DAC#_DEFAULT (FLOAT32).  "The watchdog must be disabled before
#: writing any of the other watchdog registers (except for WATCHDOG_STRICT_CLEAR)."  The timer is
#: cleared by any communication; when it is not cleared within WATCHDOG_TIMEOUT_S_DEFAULT (whole
#: seconds) the enabled actions run — here DAC0/DAC1 set to WATCHDOG_DAC#_DEFAULT.
WATCHDOG_ENABLE_DEFAULT = 61600
WATCHDOG_ADVANCED_DEFAULT = 61602
WATCHDOG_TIMEOUT_S_DEFAULT = 61604
WATCHDOG_STARTUP_DELAY_S_DEFAULT = 61606
WATCHDOG_STRICT_ENABLE_DEFAULT = 61610
WATCHDOG_STRICT_KEY_DEFAULT = 61612
WATCHDOG_STRICT_CLEAR = 61614
WATCHDOG_RESET_ENABLE_DEFAULT = 61620
WATCHDOG_DIO_ENABLE_DEFAULT = 61630
WATCHDOG_DIO_STATE_DEFAULT = 61632
WATCHDOG_DIO_DIRECTION_DEFAULT = 61634
WATCHDOG_DIO_INHIBIT_DEFAULT = 61636
WATCHDOG_DAC0_ENABLE_DEFAULT = 61640
WATCHDOG_DAC0_DEFAULT = 61642
WATCHDOG_DAC1_ENABLE_DEFAULT = 61650
WATCHDOG_DAC1_DEFAULT = 61652

# ---------------------------------------------------------------- LabJack error codes (LAST_ERR_DETAIL)

ERR_INVALID_NUM_REGISTERS = 2313  #: MODBUS_INVALID_NUM_REGISTERS
ERR_NUM_REGS_MUST_BE_EVEN = 2315  #: MODBUS_NUM_REGS_MUST_BE_EVEN: a 32-bit value read or written in part
ERR_AIN_RANGE_INVALID = 2370
ERR_AIN_SETTLING_INVALID = 2371
ERR_AIN_NEGATIVE_CHANNEL_INVALID = 2373
ERR_AIN_RESOLUTION_INVALID = 2375
ERR_SWDT_ROLLT_INVALID = 2670  #: the watchdog timeout is too short
ERR_SWDT_ENABLED = 2671  #: the watchdog must be disabled first
ERR_SWDT_DAC_SETTINGS_INVALID = (2673, 2674)  #: DAC0 / DAC1 watchdog settings invalid
ERROR_NAMES = {
    2313: "MODBUS_INVALID_NUM_REGISTERS",
    2315: "MODBUS_NUM_REGS_MUST_BE_EVEN",
    2370: "AIN_RANGE_INVALID",
    2371: "AIN_SETTLING_INVALID",
    2373: "AIN_NEGATIVE_CHANNEL_INVALID",
    2375: "AIN_RESOLUTION_INVALID",
    2670: "SWDT_ROLLT_INVALID",
    2671: "SWDT_ENABLED",
    2673: "SWDT_DAC0_SETTINGS_INVALID",
    2674: "SWDT_DAC1_SETTINGS_INVALID",
}


@dataclass(frozen=True)
class Register:
    """One named value of the map: address, LabJack type, access, power-up default."""

    name: str
    address: int
    type: str  #: UINT16 | UINT32 | INT32 | FLOAT32
    access: str  #: R | W | RW
    default: float | int = 0

    @property
    def width(self) -> int:
        """Modbus registers it takes (1 or 2)."""
        return 1 if self.type == "UINT16" else 2


def registers_of(reg: Register, value) -> list[int]:
    """`value` encoded as `reg`'s type: 16-bit registers, most significant word first."""
    if reg.type == "UINT16":
        return [int(value) & 0xFFFF]
    fmt = {"UINT32": ">I", "INT32": ">i", "FLOAT32": ">f"}[reg.type]
    v = float(value) if reg.type == "FLOAT32" else int(value)
    return list(struct.unpack(">2H", struct.pack(fmt, v)))


def value_of(reg: Register, registers: list[int]):
    """The value `registers` hold as `reg`'s type (float for FLOAT32, int otherwise)."""
    if reg.type == "UINT16":
        return int(registers[0])
    fmt = {"UINT32": ">I", "INT32": ">i", "FLOAT32": ">f"}[reg.type]
    return struct.unpack(fmt, struct.pack(">2H", *registers[:2]))[0]


def uint32(registers: list[int]) -> int:
    """A UINT32 from two registers, high word first."""
    return (int(registers[0]) << 16) | int(registers[1])


def float32(registers: list[int]) -> float:
    """A FLOAT32 from two registers, high word first."""
    return struct.unpack(">f", struct.pack(">2H", int(registers[0]), int(registers[1])))[0]


def watchdog_registers() -> list[Register]:
    """The WATCHDOG_* block 61600-61653 (defaults: all off)."""
    u = "UINT32"
    return [
        Register("WATCHDOG_ENABLE_DEFAULT", WATCHDOG_ENABLE_DEFAULT, u, "RW"),
        Register("WATCHDOG_ADVANCED_DEFAULT", WATCHDOG_ADVANCED_DEFAULT, u, "RW"),
        Register("WATCHDOG_TIMEOUT_S_DEFAULT", WATCHDOG_TIMEOUT_S_DEFAULT, u, "RW"),
        Register("WATCHDOG_STARTUP_DELAY_S_DEFAULT", WATCHDOG_STARTUP_DELAY_S_DEFAULT, u, "RW"),
        Register("WATCHDOG_STRICT_ENABLE_DEFAULT", WATCHDOG_STRICT_ENABLE_DEFAULT, u, "RW"),
        Register("WATCHDOG_STRICT_KEY_DEFAULT", WATCHDOG_STRICT_KEY_DEFAULT, u, "RW"),
        Register("WATCHDOG_STRICT_CLEAR", WATCHDOG_STRICT_CLEAR, u, "W"),
        Register("WATCHDOG_RESET_ENABLE_DEFAULT", WATCHDOG_RESET_ENABLE_DEFAULT, u, "RW"),
        Register("WATCHDOG_DIO_ENABLE_DEFAULT", WATCHDOG_DIO_ENABLE_DEFAULT, u, "RW"),
        Register("WATCHDOG_DIO_STATE_DEFAULT", WATCHDOG_DIO_STATE_DEFAULT, u, "RW"),
        Register("WATCHDOG_DIO_DIRECTION_DEFAULT", WATCHDOG_DIO_DIRECTION_DEFAULT, u, "RW"),
        Register("WATCHDOG_DIO_INHIBIT_DEFAULT", WATCHDOG_DIO_INHIBIT_DEFAULT, u, "RW"),
        Register("WATCHDOG_DAC0_ENABLE_DEFAULT", WATCHDOG_DAC0_ENABLE_DEFAULT, u, "RW"),
        Register("WATCHDOG_DAC0_DEFAULT", WATCHDOG_DAC0_DEFAULT, "FLOAT32", "RW"),
        Register("WATCHDOG_DAC1_ENABLE_DEFAULT", WATCHDOG_DAC1_ENABLE_DEFAULT, u, "RW"),
        Register("WATCHDOG_DAC1_DEFAULT", WATCHDOG_DAC1_DEFAULT, "FLOAT32", "RW"),
    ]


def t7_registers(n_ain: int = 16, *, serial: int = 470010000, firmware: float = 1.0299) -> list[Register]:
    """The T7's registers the rig server serves, with their power-up defaults (AIN values, DACs set live)."""
    f, u16, u32 = "FLOAT32", "UINT16", "UINT32"
    regs = [
        Register("PRODUCT_ID", PRODUCT_ID, f, "R", 7.0),
        Register("HARDWARE_VERSION", HARDWARE_VERSION, f, "R", 1.3),
        Register("FIRMWARE_VERSION", FIRMWARE_VERSION, f, "R", firmware),
        Register("BOOTLOADER_VERSION", BOOTLOADER_VERSION, f, "R", 0.94),
        Register("HARDWARE_INSTALLED", HARDWARE_INSTALLED, u32, "R", 0),
        Register("SERIAL_NUMBER", SERIAL_NUMBER, u32, "R", serial),
        Register("TEST", TEST, u32, "R", TEST_VALUE),
        Register("TEST_UINT16", TEST_UINT16, u16, "RW", 0x0011),
        Register("TEST_UINT32", TEST_UINT32, u32, "RW", TEST_VALUE),
        Register("TEST_INT32", TEST_INT32, "INT32", "RW", -2003195205),
        Register("TEST_FLOAT32", TEST_FLOAT32, f, "RW", -9999.0),
        Register("LAST_ERR_DETAIL", LAST_ERR_DETAIL, u16, "R", 0),
        Register("DAC0", DAC0, f, "RW", 0.0),
        Register("DAC1", DAC1, f, "RW", 0.0),
        Register("AIN_ALL_RANGE", AIN_ALL_RANGE, f, "RW", 0.0),
        Register("AIN_ALL_NEGATIVE_CH", AIN_ALL_NEGATIVE_CH, u16, "RW", SINGLE_ENDED),
        Register("AIN_ALL_RESOLUTION_INDEX", AIN_ALL_RESOLUTION_INDEX, u16, "RW", 0),
        Register("AIN_ALL_SETTLING_US", AIN_ALL_SETTLING_US, f, "RW", 0.0),
    ]
    for i in range(n_ain):
        regs += [
            Register(f"AIN{i}", AIN0 + 2 * i, f, "R", 0.0),
            Register(f"AIN{i}_RANGE", AIN_RANGE + 2 * i, f, "RW", 0.0),
            Register(f"AIN{i}_NEGATIVE_CH", AIN_NEGATIVE_CH + i, u16, "RW", SINGLE_ENDED),
            Register(f"AIN{i}_RESOLUTION_INDEX", AIN_RESOLUTION_INDEX + i, u16, "RW", 0),
            Register(f"AIN{i}_SETTLING_US", AIN_SETTLING_US + 2 * i, f, "RW", 0.0),
        ]
    return regs + watchdog_registers()
