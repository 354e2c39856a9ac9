"""Rig backends with a hardware lifecycle after ros2_control's hardware interface.

States and transitions::

    unconfigured --configure()--> inactive --activate()--> active
         ^                          |  ^                     |
         +-------cleanup()----------+  +----deactivate()-----+   (deactivate drives the safe state)

- `read()` works in ``inactive`` and ``active`` (a dry run reads without arming);
- `write(u1_volts, u2_volts)` only in ``active`` (outputs are driven only while active);
- `safe_state()` writes the safe voltages — the balance command through the valve map,
  set by the runner with `set_safe_volts` — if the outputs are active, and never
  raises (it is the error path); `deactivate()` and `on_error()` go through it.

Two backends: `SimBackend` (the twin in-process; the loop's clock paces it) and
`ModbusBackend` (a pymodbus TCP client speaking the LabJack T-series map: AIN# FLOAT32
big-endian at register 2*#, DAC0/DAC1 at 1000/1002).  Both turn sensor voltages into
engineering units through the rig TOML's scaling, so the supervisor sees the same
voltages either way.
"""

from __future__ import annotations

import enum
import math
import struct
import time
from urllib.parse import urlsplit

from pneutune.measurement import Measurement
from pneutune.runtime.config import SENSOR_ROLES, RigConfig
from pneutune.runtime.faults import FaultInjector, set_supply

_VOLT_FIELD = {"position": "position_v", "p1": "p1_v", "p2": "p2_v", "force": "force_v"}
_VALUE_FIELD = {"position": "position_mm", "p1": "p1_kpa", "p2": "p2_kpa", "force": "force_n"}


class LifecycleState(str, enum.Enum):
    """Backend lifecycle states (ros2_control's primary states, minus finalized)."""

    unconfigured = "unconfigured"
    inactive = "inactive"
    active = "active"


class LifecycleError(RuntimeError):
    """A lifecycle call in the wrong state (e.g. `write` while not active)."""


class BackendIOError(OSError):
    """An exchange with the rig failed (timeout, disconnect, Modbus exception)."""


def measurement_from_volts(volts: dict[str, float], config: RigConfig, time_s: float) -> Measurement:
    """Scale a role -> volts dict into a `Measurement` with the rig TOML's sensor maps."""
    vals = {}
    for role in SENSOR_ROLES:
        v = volts[role]
        vals[_VALUE_FIELD[role]] = config.sensors[role].transducer().from_volts(v) if math.isfinite(v) else math.nan
    return Measurement(
        time=time_s,
        **vals,
        position_v=volts["position"],
        p1_v=volts["p1"],
        p2_v=volts["p2"],
        force_v=volts["force"],
    )


class Backend:
    """Base of the rig backends: the lifecycle state machine around `_on_*` / `_read` / `_write` hooks."""

    #: True for backends that drive real outputs (a run needs --arm to write to them).
    hardware = False

    def __init__(self, config: RigConfig, safe_volts: tuple[float, float]) -> None:
        self.config = config
        self.state = LifecycleState.unconfigured
        self.safe_volts = self._checked_volts(*safe_volts)
        self.last_read_s = math.nan  #: duration of the last read (s)
        self.last_write_s = math.nan  #: duration of the last write (s)
        self.safe_state_error: BaseException | None = None  #: why the last safe_state() could not write

    # ------------------------------------------------------------------ lifecycle

    def configure(self) -> None:
        """unconfigured -> inactive: connect / build the twin; outputs stay untouched."""
        if self.state is not LifecycleState.unconfigured:
            raise LifecycleError(f"configure() in state {self.state.value}")
        self._on_configure()
        self.state = LifecycleState.inactive

    def activate(self) -> None:
        """inactive -> active: outputs start at the safe voltages, then follow `write`."""
        if self.state is not LifecycleState.inactive:
            raise LifecycleError(f"activate() in state {self.state.value}")
        self._write(*self.safe_volts)
        self.state = LifecycleState.active

    def deactivate(self) -> None:
        """active -> inactive through the safe state (the outputs keep holding it)."""
        if self.state is not LifecycleState.active:
            raise LifecycleError(f"deactivate() in state {self.state.value}")
        self.safe_state()
        self.state = LifecycleState.inactive

    def on_error(self) -> None:
        """Error transition from any state: safe state, then inactive (or unconfigured if never configured)."""
        self.safe_state()
        if self.state is LifecycleState.active:
            self.state = LifecycleState.inactive

    def cleanup(self) -> None:
        """inactive -> unconfigured: release the connection / twin (outputs keep their last value)."""
        if self.state is LifecycleState.active:
            self.deactivate()
        if self.state is LifecycleState.inactive:
            self._on_cleanup()
        self.state = LifecycleState.unconfigured

    def __enter__(self) -> "Backend":
        return self

    def __exit__(self, *exc) -> None:
        try:
            self.cleanup()
        except Exception:  # noqa: BLE001 - never mask the error that got us here
            pass

    # ------------------------------------------------------------------ I/O

    def read(self) -> Measurement:
        """One sample of every sensor (inactive or active); BackendIOError when the exchange fails."""
        if self.state is LifecycleState.unconfigured:
            raise LifecycleError("read() before configure()")
        t0 = time.perf_counter()
        try:
            return self._read()
        finally:
            self.last_read_s = time.perf_counter() - t0

    def write(self, u1_volts: float, u2_volts: float) -> None:
        """Drive the two regulator commands (V); only while active."""
        if self.state is not LifecycleState.active:
            raise LifecycleError(f"write() in state {self.state.value}: outputs are driven only while active")
        v1, v2 = self._checked_volts(u1_volts, u2_volts)
        t0 = time.perf_counter()
        try:
            self._write(v1, v2)
        finally:
            self.last_write_s = time.perf_counter() - t0

    def set_safe_volts(self, u1_volts: float, u2_volts: float) -> None:
        """Set the voltages the safe state drives (the runner keeps them at the validated balance)."""
        self.safe_volts = self._checked_volts(u1_volts, u2_volts)

    def safe_state(self) -> bool:
        """Drive the safe voltages if the outputs are active; True if written.  Never raises."""
        if self.state is not LifecycleState.active:
            return False
        try:
            self._write(*self.safe_volts)
        except Exception as exc:  # noqa: BLE001 - the error path must not raise
            self.safe_state_error = exc
            return False
        self.safe_state_error = None
        return True

    def _checked_volts(self, v1: float, v2: float) -> tuple[float, float]:
        lo, hi = self.config.daq.dac_min_v, self.config.daq.dac_max_v
        out = []
        for name, v in (("u1_volts", v1), ("u2_volts", v2)):
            v = float(v)
            if not math.isfinite(v):
                raise ValueError(f"{name} must be finite, got {v!r}")
            out.append(min(hi, max(lo, v)))  # the DAC cannot go further anyway
        return out[0], out[1]

    # ------------------------------------------------------------------ hooks

    def _on_configure(self) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def _on_cleanup(self) -> None:
        pass

    def _read(self) -> Measurement:  # pragma: no cover - abstract
        raise NotImplementedError

    def _write(self, u1_volts: float, u2_volts: float) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def describe(self) -> str:
        """Short name for logs: sim or modbus://host:port."""
        return type(self).__name__


class SimBackend(Backend):
    """The physics twin in-process, behaving like a DAQ in front of a rig.

    Each `read` after the first advances the twin by one sample with the voltages
    last written held (zero-order hold), then returns its sensors — exactly the step
    protocol of `pneutune.simulation.run_closed_loop`.  The loop's clock paces it: a
    `MonotonicClock` runs it in real time, a `FakeClock` as fast as possible.  Sensor
    voltages go through `faults` and the rig TOML's scaling, as on hardware.

    `period_s`, when it differs from the preset's ``sample_time``, re-times the twin
    (`retime_params`: one step per period, RK4 sub-step kept) — for timing benchmarks at
    other rates; the controllers' designs assume the preset's rate.
    """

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
        self.rig = None
        self._held = self.safe_volts
        self._fresh = True
        self._supply_applied = False

    def _on_configure(self) -> None:
        from pneutune.rig import Rig

        params = self.params
        if self.period_s is not None and abs(self.period_s - params.sample_time) > 1e-12:
            params = retime_params(params, self.period_s)
        self.rig = Rig(params, seed=self.seed)
        self.rig.reset(position_mm=self.start_position_mm)
        self._held = self.safe_volts
        self._fresh = True

    def _on_cleanup(self) -> None:
        self.rig = None

    def _read(self) -> Measurement:
        rig = self.rig
        if not self._fresh:
            rig.step(*self._held)
        self._fresh = False
        m = rig.last_measurement
        self.faults.advance(m.time)
        if self.faults.supply_lost and not self._supply_applied:
            set_supply(rig, 0.0)
            self._supply_applied = True
        volts = {r: _twin_volts(m, r, self.config) for r in SENSOR_ROLES}
        return measurement_from_volts(self.faults.apply_volts(volts), self.config, m.time)

    def _write(self, u1_volts: float, u2_volts: float) -> None:
        self._held = (u1_volts, u2_volts)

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
    v = getattr(m, _VOLT_FIELD[role])
    if math.isnan(v):
        val = getattr(m, _VALUE_FIELD[role])
        if math.isfinite(val):
            return config.sensors[role].transducer().to_volts(val)
    return v


def registers_to_floats(registers: list[int]) -> list[float]:
    """Big-endian FLOAT32 values from pairs of 16-bit registers (high word first, LabJack order)."""
    n = len(registers) // 2
    return list(struct.unpack(f">{n}f", struct.pack(f">{2 * n}H", *registers[: 2 * n])))


def floats_to_registers(values) -> list[int]:
    """16-bit registers (high word first) holding `values` as big-endian FLOAT32."""
    values = list(values)
    return list(struct.unpack(f">{2 * len(values)}H", struct.pack(f">{len(values)}f", *values)))


class ModbusBackend(Backend):
    """A Modbus TCP DAQ with the LabJack T-series map (a T7, or `pneutune rig-server`).

    One FC3 request reads AIN0..AIN<max> in a block; one FC16 request writes DAC0 and
    DAC1 (two, if the TOML places them apart).  Any Modbus or socket error becomes
    `BackendIOError`; the supervisor's watchdog decides when that trips.
    """

    hardware = True

    def __init__(self, host: str, port: int, config: RigConfig, safe_volts: tuple[float, float]) -> None:
        super().__init__(config, safe_volts)
        self.host, self.port = host, int(port)
        self.client = None
        self._t0 = 0.0
        daq = config.daq
        self._ain_base = daq.ain_base_register
        self._ain_count = 2 * (config.max_ain + 1)
        self._dac_u1 = daq.dac_registers[config.regulators.u1_dac]
        self._dac_u2 = daq.dac_registers[config.regulators.u2_dac]

    def describe(self) -> str:
        """modbus://host:port."""
        return f"modbus://{self.host}:{self.port}"

    def _on_configure(self) -> None:
        import logging

        from pymodbus.client import ModbusTcpClient

        # pymodbus logs every failed request at ERROR; the supervisor reports them instead
        logging.getLogger("pymodbus").setLevel(logging.CRITICAL)
        self.client = ModbusTcpClient(
            self.host, port=self.port, timeout=self.config.daq.timeout_s, retries=0, reconnect_delay=0
        )
        if not self.client.connect():
            self.client.close()
            self.client = None
            raise BackendIOError(f"cannot connect to {self.describe()} (is the DAQ or `pneutune rig-server` running?)")
        self._t0 = time.perf_counter()

    def _on_cleanup(self) -> None:
        if self.client is not None:
            self.client.close()
            self.client = None

    def _exchange(self, what: str, fn, *args, **kwargs):
        from pymodbus.exceptions import ModbusException

        try:
            rr = fn(*args, **kwargs)
        except (ModbusException, OSError) as exc:
            raise BackendIOError(f"{what} from {self.describe()} failed: {' '.join(str(exc).split())}") from None
        if rr is None or rr.isError():
            raise BackendIOError(f"{what} from {self.describe()} failed: {rr}")
        return rr

    def _read(self) -> Measurement:
        dev = self.config.daq.device_id
        rr = self._exchange(
            "AIN read", self.client.read_holding_registers, self._ain_base, count=self._ain_count, device_id=dev
        )
        if len(rr.registers) != self._ain_count:
            raise BackendIOError(f"AIN read from {self.describe()}: {len(rr.registers)} registers, expected {self._ain_count}")
        floats = registers_to_floats(rr.registers)
        volts = {role: floats[s.ain] for role, s in self.config.sensors.items()}
        return measurement_from_volts(volts, self.config, time.perf_counter() - self._t0)

    def _write(self, u1_volts: float, u2_volts: float) -> None:
        dev = self.config.daq.device_id
        a, b = self._dac_u1, self._dac_u2
        if abs(a - b) == 2:  # adjacent: one request for both DACs
            lo, vals = (a, (u1_volts, u2_volts)) if a < b else (b, (u2_volts, u1_volts))
            self._exchange("DAC write", self.client.write_registers, lo, floats_to_registers(vals), device_id=dev)
        else:
            self._exchange("DAC write", self.client.write_registers, a, floats_to_registers([u1_volts]), device_id=dev)
            self._exchange("DAC write", self.client.write_registers, b, floats_to_registers([u2_volts]), device_id=dev)


def parse_backend_spec(spec: str, default_port: int = 502) -> tuple[str, str | None, int | None]:
    """``sim`` -> ("sim", None, None); ``modbus://HOST[:PORT]`` -> ("modbus", host, port)."""
    s = spec.strip()
    if s == "sim":
        return "sim", None, None
    if s.startswith("modbus://"):
        u = urlsplit(s)
        try:
            port = u.port
        except ValueError:
            raise ValueError(f"--backend {spec!r}: the port must be a number in 1..65535") from None
        if not u.hostname or (u.path not in ("", "/")):
            raise ValueError(f"--backend {spec!r}: expected modbus://HOST:PORT, e.g. modbus://127.0.0.1:5020")
        return "modbus", u.hostname, port if port is not None else default_port
    raise ValueError(f"--backend {spec!r}: expected sim or modbus://HOST:PORT")
