"""The rig TOML: DAQ register map, channel assignment, volts <-> units scaling, supervisor limits.

The default ships as package data (`pneutune/data/rig_t7.toml`, documented in
docs/runtime.md); a user file is merged over it key by key, so it only needs what
differs.  Every malformed entry raises `ConfigError` naming the field (``[section] key``)
and the offending value; unknown keys are errors too (a typo must not silently fall
back to a default on a rig that holds a load).
"""

from __future__ import annotations

import copy
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from pneutune.devices import VY1100, Regulator, Transducer
from pneutune.errors import ConfigError, did_you_mean
from pneutune.loop.supervisor import SupervisorConfig
from pneutune.measurement import SENSOR_ROLES
from pneutune.operating_point import ROD_GAIN

#: Package-data name of the default rig configuration.
DEFAULT_CONFIG_NAME = "rig_t7.toml"
#: Sensor roles every configuration must assign.
_UNITS = {"position": "mm", "p1": "kPa", "p2": "kPa", "force": "N"}


def default_config_text() -> str:
    """The text of the shipped default rig TOML."""
    return resources.files("pneutune").joinpath("data", DEFAULT_CONFIG_NAME).read_text(encoding="utf-8")


def io_timeout_for(sample_time_s: float) -> float:
    """Default I/O timeout: 0.4 x the sample time (a timed-out read and a timed-out write
    then still end inside the sample, so one timeout never overruns), at most 50 ms."""
    return min(0.05, 0.4 * float(sample_time_s))


#: Default timeout of one exchange during setup (device check, AIN settings, the watchdog's programming
#: and disarming; s): patient, as nothing is being controlled yet.  LabJack's published command-response
#: times are ~1.0-1.1 ms over Ethernet and ~6.5 ms over WiFi (T-series datasheet, "Communication
#: Performance"): 0.5 s is ~75 WiFi replies, and accepts a device or a network 20-100x slower than that.
SETUP_TIMEOUT_S = 0.5


#: AIN#_RANGE values a T7 accepts (V; 0 = the default, +-10 V) — ljm_constants.json.
T7_AIN_RANGES = (0.0, 10.0, 1.0, 0.1, 0.01)
#: AIN#_NEGATIVE_CH value for a single-ended input (the T-series default).
SINGLE_ENDED = 199


#: Highest analog input on a T7's own terminals (AIN0-AIN13; extended channels need a mux board).
T7_MAX_AIN = 13


@dataclass(frozen=True)
class DaqConfig:
    """The DAQ's Modbus TCP map (LabJack T-series by default)."""

    port: int = 502  #: TCP port of the DAQ
    device_id: int = 1  #: Modbus unit id
    timeout_s: float | None = None  #: per-sample transaction timeout (s); None = `io_timeout_for(sample time)`
    #: transaction timeout during setup and wind-down (s); never less than the per-sample one
    setup_timeout_s: float = SETUP_TIMEOUT_S
    ain_base_register: int = 0  #: AIN# is FLOAT32 at ain_base_register + 2*#
    dac_registers: tuple[int, int] = (1000, 1002)  #: DAC0, DAC1 FLOAT32 registers
    dac_min_v: float = 0.0  #: lowest DAC output (V)
    dac_max_v: float = 5.0  #: highest DAC output (V)
    product_ids: tuple[int, ...] = (
        4,
        7,
        8,
    )  #: PRODUCT_ID values accepted at configure (T4, T7, T8); () = no device check
    hw_watchdog_timeout_s: int = 1  #: the T7's own watchdog (whole s, >= 1); 0 = leave it alone

    def io_timeout_s(self, sample_time_s: float) -> float:
        """The per-transaction timeout: `timeout_s` if set, else `io_timeout_for(sample_time_s)`."""
        return self.timeout_s if self.timeout_s is not None else io_timeout_for(sample_time_s)

    def ain_register(self, ain: int) -> int:
        """First register of AIN `ain`."""
        return self.ain_base_register + 2 * ain


@dataclass(frozen=True)
class RegulatorConfig:
    """The two regulators: which DAC drives each and their set-point span."""

    u1_dac: int = 0  #: DAC index of the cap-side regulator
    u2_dac: int = 1  #: DAC index of the rod-side regulator
    v_min: float = VY1100.v_min  #: command at zero set-point (V)
    v_max: float = VY1100.v_max  #: command at full set-point (V)
    p_max_kpa: float = VY1100.p_max_kpa  #: full-scale set-point (kPa gauge)
    rod_gain: float = ROD_GAIN  #: gain on the rod-side set-point (the paper's 1.1)

    def regulator(self) -> Regulator:
        """The `pneutune.devices.Regulator` map of these settings."""
        return Regulator(v_min=self.v_min, v_max=self.v_max, p_max_kpa=self.p_max_kpa)


@dataclass(frozen=True)
class SensorConfig:
    """One sensor's AIN channel and its linear volts <-> units map."""

    role: str  #: position, p1, p2 or force
    ain: int  #: analog input index
    lo: float  #: value at v_lo
    hi: float  #: value at v_hi
    v_lo: float  #: volts at lo
    v_hi: float  #: volts at hi
    v_margin: float = 0.25  #: tolerated over/under-range (V)
    range_v: float = 10.0  #: AIN#_RANGE written at configure (T7: 10, 1, 0.1, 0.01 V; 0 = default +-10 V)
    resolution_index: int = 8  #: AIN#_RESOLUTION_INDEX (T7 0-8, T7-Pro 0-12; 0 = default, 8 on a T7)
    settling_us: float = 0.0  #: AIN#_SETTLING_US (0 = auto; T7 max 50 000)
    negative_ch: int = SINGLE_ENDED  #: AIN#_NEGATIVE_CH (199 = single-ended)

    def transducer(self) -> Transducer:
        """This scaling as a `pneutune.devices.Transducer` (accuracy unknown here: 0).

        Built once and kept (both are frozen): the loop scales every sample through it.
        """
        t = self.__dict__.get("_transducer")
        if t is None:
            t = Transducer(self.role, _UNITS[self.role], self.lo, self.hi, self.v_lo, self.v_hi, 0.0, self.v_margin)
            object.__setattr__(self, "_transducer", t)
        return t


@dataclass(frozen=True)
class RigOverrides:
    """Optional values that replace the --cylinder preset's (None = the preset's)."""

    stroke_mm: float | None = None  #: usable stroke (mm)
    supply_kpa: float | None = None  #: supply pressure (kPa gauge)
    balance_kpa: float | None = None  #: static balance u' (kPa)


@dataclass(frozen=True)
class LoopConfig:
    """Loop timing."""

    sample_time_s: float | None = None  #: sample interval (s); None = the preset's
    spin_s: float = 1e-3  #: busy-wait tail before each deadline (s)
    rt_priority: int = 0  #: SCHED_FIFO priority of the loop (1-99), 0 = normal scheduling


@dataclass(frozen=True)
class RigConfig:
    """A whole rig configuration (see `load_rig_config`)."""

    daq: DaqConfig = field(default_factory=DaqConfig)
    regulators: RegulatorConfig = field(default_factory=RegulatorConfig)
    sensors: dict[str, SensorConfig] = field(default_factory=dict)
    rig: RigOverrides = field(default_factory=RigOverrides)
    supervisor: SupervisorConfig = field(default_factory=SupervisorConfig)
    loop: LoopConfig = field(default_factory=LoopConfig)
    source: str = "<default>"  #: where it came from (file path or "<default>")
    raw: dict = field(default_factory=dict, repr=False)  #: the merged TOML table (for the log sidecar)

    def transducers(self) -> dict[str, Transducer]:
        """Role -> Transducer of every sensor."""
        return {role: s.transducer() for role, s in self.sensors.items()}

    @property
    def max_ain(self) -> int:
        """Highest AIN index in use."""
        return max(s.ain for s in self.sensors.values())


# ---------------------------------------------------------------- parsing helpers


class _Section:
    """Typed access to one TOML table that names `[section] key` in every error."""

    def __init__(self, where: str, name: str, table: Any, allowed: set[str]) -> None:
        self.where, self.name = where, name
        if not isinstance(table, dict):
            raise ConfigError(f"{where}: [{name}] must be a table, got {table!r}")
        unknown = sorted(set(table) - allowed)
        if unknown:
            raise ConfigError(
                f"{where}: [{name}] {unknown[0]} = {table[unknown[0]]!r}: unknown key"
                f"{did_you_mean(unknown[0], allowed)} (known: {', '.join(sorted(allowed))})"
            )
        self.t = table

    def _err(self, key: str, value: Any, why: str) -> ConfigError:
        return ConfigError(f"{self.where}: [{self.name}] {key} = {value!r}: {why}")

    def has(self, key: str) -> bool:
        """True when the table sets `key`."""
        return key in self.t

    def num(self, key: str, *, lo: float | None = None, hi: float | None = None, gt: float | None = None) -> float:
        """`key` as a finite float within the bounds given."""
        v = self.t[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self._err(key, v, "expected a number")
        v = float(v)
        if not math.isfinite(v):
            raise self._err(key, v, "must be finite")
        if gt is not None and not v > gt:
            raise self._err(key, v, f"must be > {gt:g}")
        if lo is not None and v < lo:
            raise self._err(key, v, f"must be >= {lo:g}")
        if hi is not None and v > hi:
            raise self._err(key, v, f"must be <= {hi:g}")
        return v

    def int_(self, key: str, *, lo: int | None = None, hi: int | None = None) -> int:
        """`key` as an integer (not a bool) within the bounds given."""
        v = self.t[key]
        if isinstance(v, bool) or not isinstance(v, int):
            raise self._err(key, v, "expected an integer")
        if lo is not None and v < lo:
            raise self._err(key, v, f"must be >= {lo}")
        if hi is not None and v > hi:
            raise self._err(key, v, f"must be <= {hi}")
        return v

    def str_(self, key: str, choices: tuple[str, ...]) -> str:
        """`key` as one of `choices`."""
        v = self.t[key]
        if not isinstance(v, str) or v not in choices:
            raise self._err(key, v, f"choose one of {', '.join(choices)}")
        return v


def _merge(base: dict, over: dict) -> dict:
    """Deep merge of TOML tables: `over`'s keys replace `base`'s, tables merge recursively."""
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def _parse_text(text: str, where: str) -> dict:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{where}: not valid TOML: {exc}") from None


def parse_rig_config(table: dict, where: str = "<config>") -> RigConfig:
    """Validate a (merged) TOML table into a `RigConfig`; ConfigError names field and value."""
    top = _Section(where, "top level", table, {"daq", "regulators", "sensors", "rig", "supervisor", "loop"})
    for name in ("daq", "regulators", "sensors", "supervisor"):
        if not top.has(name):
            raise ConfigError(f"{where}: missing table [{name}]")
    daq = _parse_daq(table["daq"], where)
    reg = _parse_regulators(table["regulators"], where, daq)
    sensors = _parse_sensors(table["sensors"], where)
    _check_register_map(daq, sensors, where)
    rig = _parse_rig_overrides(table.get("rig", {}), where)
    sup = _parse_supervisor(table["supervisor"], where)
    loop = _parse_loop(table.get("loop", {}), where)
    return RigConfig(daq, reg, sensors, rig, sup, loop, source=where, raw=table)


def _parse_daq(tab: Any, where: str) -> DaqConfig:
    """[daq]: the Modbus map, the product ids accepted at configure and the DAC range."""
    d = _Section(where, "daq", tab, {f.name for f in DaqConfig.__dataclass_fields__.values()})
    pids = d.t.get("product_ids", [4, 7, 8])
    if not isinstance(pids, list) or not all(
        isinstance(x, int) and not isinstance(x, bool) and 0 <= x <= 255 for x in pids
    ):
        raise ConfigError(
            f"{where}: [daq] product_ids = {pids!r}: expected a list of PRODUCT_ID numbers, e.g. [4, 7, 8] "
            "([] = no check)"
        )
    dac_regs = d.t.get("dac_registers")
    if (
        not isinstance(dac_regs, list)
        or len(dac_regs) != 2
        or not all(isinstance(r, int) and not isinstance(r, bool) and 0 <= r <= 65534 for r in dac_regs)
    ):
        raise ConfigError(
            f"{where}: [daq] dac_registers = {dac_regs!r}: expected two register numbers, e.g. [1000, 1002]"
        )
    daq = DaqConfig(
        port=d.int_("port", lo=1, hi=65535),
        device_id=d.int_("device_id", lo=0, hi=255),
        timeout_s=d.num("timeout_s", gt=0.0, hi=10.0) if d.has("timeout_s") else None,
        setup_timeout_s=d.num("setup_timeout_s", gt=0.0, hi=60.0) if d.has("setup_timeout_s") else SETUP_TIMEOUT_S,
        ain_base_register=d.int_("ain_base_register", lo=0, hi=65000),
        dac_registers=(dac_regs[0], dac_regs[1]),
        dac_min_v=d.num("dac_min_v"),
        dac_max_v=d.num("dac_max_v"),
        product_ids=tuple(pids),
        hw_watchdog_timeout_s=d.int_("hw_watchdog_timeout_s", lo=0, hi=86400) if d.has("hw_watchdog_timeout_s") else 1,
    )
    if not daq.dac_min_v < daq.dac_max_v:
        raise ConfigError(f"{where}: [daq] dac_max_v = {daq.dac_max_v!r}: must be > dac_min_v = {daq.dac_min_v!r}")
    return daq


def _parse_regulators(tab: Any, where: str, daq: DaqConfig) -> RegulatorConfig:
    """[regulators]: two different DACs, and a command span inside the DAC's output range."""
    r = _Section(where, "regulators", tab, {f.name for f in RegulatorConfig.__dataclass_fields__.values()})
    reg = RegulatorConfig(
        u1_dac=r.int_("u1_dac", lo=0, hi=1),
        u2_dac=r.int_("u2_dac", lo=0, hi=1),
        v_min=r.num("v_min"),
        v_max=r.num("v_max"),
        p_max_kpa=r.num("p_max_kpa", gt=0.0),
        rod_gain=r.num("rod_gain", gt=0.0),
    )
    if reg.u1_dac == reg.u2_dac:
        raise ConfigError(f"{where}: [regulators] u2_dac = {reg.u2_dac!r}: must differ from u1_dac")
    if not reg.v_min < reg.v_max:
        raise ConfigError(f"{where}: [regulators] v_max = {reg.v_max!r}: must be > v_min = {reg.v_min!r}")
    if reg.v_min < daq.dac_min_v or reg.v_max > daq.dac_max_v:
        raise ConfigError(
            f"{where}: [regulators] v_min..v_max = {reg.v_min!r}..{reg.v_max!r}: outside the DAC range "
            f"{daq.dac_min_v!r}..{daq.dac_max_v!r} V"
        )
    return reg


def _parse_sensors(s_tab: Any, where: str) -> dict[str, SensorConfig]:
    """[sensors.*]: exactly the roles of `SENSOR_ROLES`, each one a `SensorConfig` (`_parse_sensor`)."""
    if not isinstance(s_tab, dict):
        raise ConfigError(f"{where}: [sensors] must be a table, got {s_tab!r}")
    unknown = sorted(set(s_tab) - set(SENSOR_ROLES))
    if unknown:
        raise ConfigError(
            f"{where}: [sensors.{unknown[0]}]: unknown sensor{did_you_mean(unknown[0], SENSOR_ROLES)} "
            f"(known: {', '.join(SENSOR_ROLES)})"
        )
    sensors: dict[str, SensorConfig] = {}
    for role in SENSOR_ROLES:
        if role not in s_tab:
            raise ConfigError(f"{where}: missing table [sensors.{role}]")
        sensors[role] = _parse_sensor(s_tab[role], role, where)
    return sensors


def _parse_sensor(tab: Any, role: str, where: str) -> SensorConfig:
    """[sensors.ROLE]: its AIN, a linear map with distinct ends, and an input range that does not clip it."""
    s = _Section(
        where,
        f"sensors.{role}",
        tab,
        {
            "ain",
            "lo",
            "hi",
            "v_lo",
            "v_hi",
            "v_margin",
            "range_v",
            "resolution_index",
            "settling_us",
            "negative_ch",
        },
    )
    for key in ("ain", "lo", "hi", "v_lo", "v_hi"):
        if not s.has(key):
            raise ConfigError(f"{where}: [sensors.{role}] {key}: missing")
    sc = SensorConfig(
        role=role,
        ain=s.int_("ain", lo=0, hi=T7_MAX_AIN),  # AIN0-AIN13 on the T7's own terminals
        lo=s.num("lo"),
        hi=s.num("hi"),
        v_lo=s.num("v_lo"),
        v_hi=s.num("v_hi"),
        v_margin=s.num("v_margin", lo=0.0) if s.has("v_margin") else 0.25,
        range_v=s.num("range_v", lo=0.0) if s.has("range_v") else 10.0,
        resolution_index=s.int_("resolution_index", lo=0, hi=16) if s.has("resolution_index") else 8,
        settling_us=s.num("settling_us", lo=0.0, hi=50000.0) if s.has("settling_us") else 0.0,
        negative_ch=s.int_("negative_ch", lo=0, hi=199) if s.has("negative_ch") else SINGLE_ENDED,
    )
    if sc.range_v and max(abs(sc.v_lo), abs(sc.v_hi)) > sc.range_v:
        raise ConfigError(
            f"{where}: [sensors.{role}] range_v = {sc.range_v!r}: narrower than the sensor's span "
            f"{sc.v_lo!r}..{sc.v_hi!r} V (the input would clip)"
        )
    if sc.lo == sc.hi:
        raise ConfigError(f"{where}: [sensors.{role}] hi = {sc.hi!r}: must differ from lo")
    if sc.v_lo == sc.v_hi:
        raise ConfigError(f"{where}: [sensors.{role}] v_hi = {sc.v_hi!r}: must differ from v_lo")
    return sc


def _check_register_map(daq: DaqConfig, sensors: dict[str, SensorConfig], where: str) -> None:
    """One AIN per sensor, and DAC registers that overlap neither the AIN registers in use nor each other."""
    seen: dict[int, str] = {}
    for role, sc in sensors.items():
        if sc.ain in seen:
            raise ConfigError(f"{where}: [sensors.{role}] ain = {sc.ain!r}: already used by [sensors.{seen[sc.ain]}]")
        seen[sc.ain] = role
    ain_lo, ain_hi = daq.ain_base_register, daq.ain_register(max(seen)) + 2  # [lo, hi) in registers
    for dac_reg in daq.dac_registers:
        if dac_reg < ain_hi and ain_lo < dac_reg + 2:
            raise ConfigError(
                f"{where}: [daq] dac_registers = {list(daq.dac_registers)!r}: register {dac_reg} overlaps "
                f"the AIN registers {ain_lo}..{ain_hi - 1}"
            )
    if abs(daq.dac_registers[0] - daq.dac_registers[1]) < 2:
        raise ConfigError(f"{where}: [daq] dac_registers = {list(daq.dac_registers)!r}: the two FLOAT32 DACs overlap")


def _parse_rig_overrides(tab: Any, where: str) -> RigOverrides:
    """[rig] (optional): the values that replace the cylinder preset's."""
    rg = _Section(where, "rig", tab, {"stroke_mm", "supply_kpa", "balance_kpa"})
    return RigOverrides(
        stroke_mm=rg.num("stroke_mm", gt=0.0) if rg.has("stroke_mm") else None,
        supply_kpa=rg.num("supply_kpa", gt=0.0) if rg.has("supply_kpa") else None,
        balance_kpa=rg.num("balance_kpa") if rg.has("balance_kpa") else None,
    )


def _parse_supervisor(tab: Any, where: str) -> SupervisorConfig:
    """[supervisor]: the thresholds, with a pressure window that is not empty."""
    sv = _Section(where, "supervisor", tab, {f.name for f in SupervisorConfig.__dataclass_fields__.values()})
    sup = SupervisorConfig(
        stroke_margin_mm=sv.num("stroke_margin_mm", lo=0.0),
        p_min_kpa=sv.num("p_min_kpa"),
        p_max_kpa=sv.num("p_max_kpa"),
        supply_check_fraction=sv.num("supply_check_fraction", lo=0.0, hi=1.0),
        stuck_samples=sv.int_("stuck_samples", lo=2),
        watchdog_timeout_s=sv.num("watchdog_timeout_s", gt=0.0),
        max_write_failures=sv.int_("max_write_failures", lo=1) if sv.has("max_write_failures") else 3,
        liftoff_timeout_s=sv.num("liftoff_timeout_s", gt=0.0) if sv.has("liftoff_timeout_s") else 3.0,
        stop_band_mm=sv.num("stop_band_mm", lo=0.0) if sv.has("stop_band_mm") else 0.5,
        liftoff_rate_mm_s=sv.num("liftoff_rate_mm_s", gt=0.0) if sv.has("liftoff_rate_mm_s") else 5.0,
        reference_margin_mm=sv.num("reference_margin_mm", lo=0.0) if sv.has("reference_margin_mm") else 2.0,
        estimator_warmup_samples=sv.int_("estimator_warmup_samples", lo=0),
        overrun_policy=sv.str_("overrun_policy", ("skip", "warn", "trip")),
        max_overruns=sv.int_("max_overruns", lo=0),
    )
    if not sup.p_min_kpa < sup.p_max_kpa:
        raise ConfigError(
            f"{where}: [supervisor] p_max_kpa = {sup.p_max_kpa!r}: must be > p_min_kpa = {sup.p_min_kpa!r}"
        )
    return sup


def _parse_loop(tab: Any, where: str) -> LoopConfig:
    """[loop] (optional): the sample time, the busy-wait tail and the real-time priority."""
    lp = _Section(where, "loop", tab, {"sample_time_s", "spin_s", "rt_priority"})
    return LoopConfig(
        sample_time_s=lp.num("sample_time_s", gt=0.0) if lp.has("sample_time_s") else None,
        spin_s=lp.num("spin_s", lo=0.0, hi=0.1) if lp.has("spin_s") else 1e-3,
        rt_priority=lp.int_("rt_priority", lo=0, hi=99) if lp.has("rt_priority") else 0,
    )


def load_rig_config(path: str | Path | None = None) -> RigConfig:
    """The default rig configuration, with the TOML file `path` (if any) merged over it.

    Raises `ConfigError` (a ValueError) naming the field and value of any malformed
    entry, and OSError if the file cannot be read.
    """
    base = _parse_text(default_config_text(), f"<default {DEFAULT_CONFIG_NAME}>")
    if path is None:
        return parse_rig_config(base, "<default>")
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise OSError(f"cannot read rig config {p}: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{p}: not a text TOML file (byte {exc.start} is not UTF-8)") from None
    return parse_rig_config(_merge(base, _parse_text(text, str(p))), str(p))
