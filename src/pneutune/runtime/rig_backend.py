"""The rig backends' base: the loop's lifecycle (`pneutune.loop.backend`) in front of a rig TOML.

`Backend` (the DAC range of the rig TOML bounds every output; `from_spec`, `parse_spec`: how the bring-up's
backend table builds one from the --backend text), `measurement_from_volts` (sensor voltages through the rig
TOML's scaling, so the supervisor sees the same voltages on every backend), `DeviceCheckError` and the
LabJack FLOAT32 register order.  `SimBackend` (`pneutune.runtime.backends`) and `ModbusBackend`
(`pneutune.runtime.modbus_backend`) build on it; `pneutune.runtime.backends` re-exports them all.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from pneutune.loop.backend import Backend as LoopBackend
from pneutune.loop.backend import BackendIOError
from pneutune.measurement import ROLE_FIELDS, Measurement
from pneutune.runtime.config import SENSOR_ROLES, RigConfig

if TYPE_CHECKING:
    from pneutune.rig import RigParams
    from pneutune.runtime.faults import FaultSpec

__all__ = ["Backend", "DeviceCheckError", "floats_to_registers", "measurement_from_volts", "registers_to_floats"]


class DeviceCheckError(BackendIOError):
    """The DAQ is not what the rig TOML says (not a T-series, AIN settings not taken, no watchdog)."""


def measurement_from_volts(volts: dict[str, float], config: RigConfig, time_s: float) -> Measurement:
    """Scale a role -> volts dict into a `Measurement` with the rig TOML's sensor maps (each role's value and
    voltage fields from `ROLE_FIELDS`; NaN where the voltage is not finite)."""
    fields = {}
    for role in SENSOR_ROLES:
        v = volts[role]
        value_field, volt_field = ROLE_FIELDS[role]
        fields[value_field] = config.sensors[role].transducer().from_volts(v) if math.isfinite(v) else math.nan
        fields[volt_field] = v
    return Measurement(time=time_s, **fields)


class Backend(LoopBackend):
    """Base of the rig backends: the loop's lifecycle (`pneutune.loop.backend.Backend`) with the rig TOML,
    whose DAC range bounds every output.

    A backend of `pneutune.runtime.bringup.BACKENDS` builds itself from the --backend text (`from_spec`);
    `parse_spec` checks that text before anything is built.  `hardware` (False: a twin in process, always
    armed, paced by the run's clock and started where the run says) and `injects_faults` (--fault works on
    it) tell the bring-up how to treat it.
    """

    #: The --backend form the errors name (``modbus://HOST:PORT``); empty: the table's name alone.
    spec_form = ""
    #: True for a backend that injects the --fault schedule itself (the twin in process).
    injects_faults = False

    def __init__(self, config: RigConfig, safe_volts: tuple[float, float]) -> None:
        self.config = config
        super().__init__(safe_volts, dac_range_v=(config.daq.dac_min_v, config.daq.dac_max_v))

    @classmethod
    def parse_spec(cls, spec: str, config: RigConfig) -> dict[str, Any]:
        """The options the --backend text `spec` carries for this backend (an address ...), checked: ValueError
        (one line naming --backend) for a malformed one.  The default: no options."""
        return {}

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
    ) -> Backend:
        """The backend `spec` names, in front of the rig `params` with the rig TOML `config`, at the loop period
        `period_s` (s), driving `safe_volts` (V) as its safe state; `seed`, `faults` and `start_position_mm`
        are the twin's (a hardware backend ignores them)."""
        raise NotImplementedError(f"{cls.__name__}.from_spec")

    def describe(self) -> str:
        """Short name for logs: sim or modbus://host:port."""
        return type(self).__name__


def registers_to_floats(registers: list[int]) -> list[float]:
    """Big-endian FLOAT32 values from pairs of 16-bit registers (high word first, LabJack order)."""
    n = len(registers) // 2
    return list(struct.unpack(f">{n}f", struct.pack(f">{2 * n}H", *registers[: 2 * n])))


def floats_to_registers(values) -> list[int]:
    """16-bit registers (high word first) holding `values` as big-endian FLOAT32."""
    values = list(values)
    return list(struct.unpack(f">{2 * len(values)}H", struct.pack(f">{len(values)}f", *values)))
