"""The rig backends: the loop's lifecycle (`pneutune.loop.backend`) in front of a rig TOML.

`SimBackend` (here: the twin in-process behind the rig TOML's scaling; the loop's clock paces it) and
`ModbusBackend` (`pneutune.runtime.modbus_backend`: a Modbus TCP client speaking the LabJack T-series map:
AIN# FLOAT32 big-endian at register 2*#, DAC0/DAC1 at 1000/1002; device check, AIN settings and the
T7's watchdog around the loop), both on the rig base `pneutune.runtime.rig_backend.Backend`.  Both turn
sensor voltages into engineering units through the rig TOML's scaling, so the supervisor sees the same
voltages either way.  The lifecycle (states, `safe_state`, the errors) and `TwinBackend` (a simulation's
own twin) live in `pneutune.loop.backend`; all are re-exported here.  Which --backend text builds which
class: the bring-up's table, `pneutune.runtime.bringup.BACKENDS`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from pneutune.loop.backend import BackendIOError, LifecycleError, LifecycleState, TwinBackend
from pneutune.measurement import Measurement
from pneutune.runtime.config import SENSOR_ROLES, RigConfig
from pneutune.runtime.faults import FaultInjector, FaultSpec, set_blocked, set_supply
from pneutune.runtime.modbus_backend import ModbusBackend
from pneutune.runtime.rig_backend import (
    Backend,
    DeviceCheckError,
    floats_to_registers,
    measurement_from_volts,
    registers_to_floats,
)

if TYPE_CHECKING:
    from pneutune.rig import Rig, RigParams

__all__ = [
    "Backend",
    "BackendIOError",
    "DeviceCheckError",
    "LifecycleError",
    "LifecycleState",
    "ModbusBackend",
    "SimBackend",
    "TwinBackend",
    "floats_to_registers",
    "measurement_from_volts",
    "parse_backend_spec",
    "registers_to_floats",
    "retime_params",
]


class SimBackend(Backend):
    """The physics twin in-process, behaving like a DAQ in front of a rig.

    Each `read` after the first advances the twin by one sample with the voltages
    last written held (zero-order hold), then returns its sensors — exactly the step
    protocol of `pneutune.simulation.run_closed_loop`, and of `rig-server --lockstep` (a
    sensor read after a DAC write steps its twin); the voltages are held as FLOAT32, as a
    T7 and the rig server store them, so a run here and one over a lockstep server on
    loopback are the same samples.  The loop's clock paces it: a
    `MonotonicClock` runs it in real time, a `FakeClock` as fast as possible.  Sensor
    voltages go through `faults` and the rig TOML's scaling, as on hardware.

    `period_s`, when it differs from the preset's ``sample_time``, re-times the twin
    (`retime_params`: one step per period, RK4 sub-step kept) — for timing benchmarks at
    other rates; the controllers' designs assume the preset's rate.
    """

    spec_form = "sim"
    injects_faults = True

    def __init__(
        self,
        params,
        config: RigConfig,
        safe_volts: tuple[float, float],
        *,
        seed: int = 0,
        start_position_mm: float | None = None,
        faults: FaultInjector | None = None,
        period_s: float | None = None,
    ) -> None:
        super().__init__(config, safe_volts)
        self.params = params
        self.seed = seed
        self.start_position_mm = params.mid_stroke_mm if start_position_mm is None else float(start_position_mm)
        self.faults = faults or FaultInjector()
        self.period_s = period_s
        self.rig: Rig | None = None  #: the twin, between configure and cleanup
        self._held = self.safe_volts
        self._fresh = True
        self._supply_applied = False
        self._blocked_applied = False

    @classmethod
    def parse_spec(cls, spec: str, config: RigConfig) -> dict[str, Any]:
        """``sim`` only: the twin in process has no address."""
        if spec.strip() != "sim":
            raise ValueError(f"--backend {spec!r}: expected sim (the twin in process takes no address)")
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
    ) -> SimBackend:
        """The twin of `params` (`Backend.from_spec`), re-timed to `period_s` when it differs from the preset's."""
        cls.parse_spec(spec, config)
        return cls(
            params,
            config,
            safe_volts,
            seed=seed,
            faults=FaultInjector(list(faults)),
            start_position_mm=start_position_mm,
            period_s=period_s,
        )

    def _on_configure(self) -> None:
        from pneutune.rig import Rig

        params = self.params
        if self.period_s is not None and abs(self.period_s - params.sample_time) > 1e-12:
            params = retime_params(params, self.period_s)
        rig = Rig(params, seed=self.seed)
        rig.reset(position_mm=self.start_position_mm)
        self.rig = rig
        self._held = self.safe_volts
        self._fresh = True

    def _on_cleanup(self) -> None:
        self.rig = None

    def _read(self) -> Measurement:
        rig = self.rig
        if rig is None:
            raise LifecycleError("read() after cleanup()")
        if not self._fresh:
            rig.step(*self.faults.apply_dacs(*self._held))  # a crossed or unplugged line changes what the twin gets
        self._fresh = False
        m = rig.last_measurement
        self.faults.advance(m.time)
        if self.faults.supply_lost and not self._supply_applied:
            set_supply(rig, 0.0)
            self._supply_applied = True
        if self.faults.blocked and not self._blocked_applied:
            set_blocked(rig)
            self._blocked_applied = True
        volts = {r: _twin_volts(m, r, self.config) for r in SENSOR_ROLES}
        return measurement_from_volts(self.faults.apply_volts(volts), self.config, m.time)

    def _write(self, u1_volts: float, u2_volts: float) -> None:
        # held as the DAQ stores them: a T7's DAC0/DAC1 (and the rig server's) are FLOAT32 registers, so the twin
        # in process gets the same volts as the lockstep server's (docs/runtime.md, "The two paths")
        v1, v2 = registers_to_floats(floats_to_registers((u1_volts, u2_volts)))
        self._held = (v1, v2)

    def describe(self) -> str:
        """'sim'."""
        return "sim"


def retime_params(params, step_s: float):
    """`params` with sample_time = `step_s` and as many RK4 sub-steps as keep the preset's sub-step length."""
    import dataclasses

    h = params.sample_time / params.substeps
    return dataclasses.replace(params, sample_time=float(step_s), substeps=max(1, round(step_s / h)))


def _twin_volts(m: Measurement, role: str, config: RigConfig) -> float:
    """The twin's sensor voltage, or (if the twin gives none) its value through the TOML scaling."""
    v = m.volts(role)
    if math.isnan(v):
        val = m.value(role)
        if math.isfinite(val):
            return config.sensors[role].transducer().to_volts(val)
    return v


def parse_backend_spec(spec: str, default_port: int = 502) -> tuple[str, str | None, int | None]:
    """``sim`` -> ("sim", None, None); ``modbus://HOST[:PORT]`` -> ("modbus", host, port).

    Deprecated: the bring-up looks a spec up in its backend table (`pneutune.runtime.bringup.backend_class`) and
    the class reads its own options (`Backend.parse_spec`); kept for the callers of the two-backend tuple.
    """
    import warnings

    warnings.warn(
        "parse_backend_spec is deprecated: use pneutune.runtime.bringup.backend_class(spec, config)",
        DeprecationWarning,
        stacklevel=2,
    )
    s = spec.strip()
    if s == "sim":
        return "sim", None, None
    if s.startswith("modbus://"):
        from pneutune.runtime.config import DaqConfig, RigConfig

        where = ModbusBackend.parse_spec(s, RigConfig(daq=DaqConfig(port=default_port)))
        return "modbus", where["host"], where["port"]
    raise ValueError(f"--backend {spec!r}: expected sim or modbus://HOST:PORT")
