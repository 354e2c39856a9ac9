"""One bring-up of a rig for every command that drives one: preset + rig TOML -> params, loop period, faults, backend.

`pneutune run` (`pneutune.runtime.session.prepare_run`), `pneutune commission`
(`pneutune.runtime.commission.prepare_commission` and the unarmed look of `commission_cli`) and
`pneutune rig-server` start here, so a rig is brought up one way:

- the rig TOML (`rig_config`) and the backend its --backend text names (`backend_class`: the table
  `BACKENDS`, keyed by the text's scheme — ``sim``, ``modbus://HOST:PORT`` -> ``modbus``; an unknown name is
  refused naming the choices);
- the --fault schedule (`fault_specs`: refused on a backend that does not inject it);
- the plant (`rig_params`: the cylinder preset with the TOML's ``[rig]`` stroke and supply; `twin_params`: a
  twin's true load and supply, --mass-kg / --supply-kpa) and the loop period (`loop_period`: --sample-time,
  else ``[loop] sample_time_s``, else the preset's);
- then, once the caller knows its safe voltages, the backend itself (`BringUp.backend`: the class's
  `from_spec`), whether the run is armed (`BringUp.armed`) and the clock that paces it (`BringUp.clock`).

Adding a DAQ is one class (a `pneutune.runtime.rig_backend.Backend` with `from_spec`, and `parse_spec` if its
--backend text carries options), one entry in `BACKENDS` and a test (tests/runtime/test_bringup.py runs `run`
through an extra backend registered here).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pneutune.errors import did_you_mean
from pneutune.loop.clock import Clock, FakeClock, MonotonicClock
from pneutune.rig import RigParams, preset
from pneutune.runtime.backends import SimBackend
from pneutune.runtime.config import RigConfig, load_rig_config
from pneutune.runtime.faults import FaultSpec, parse_fault
from pneutune.runtime.modbus_backend import ModbusBackend
from pneutune.runtime.rig_backend import Backend

__all__ = [
    "BACKENDS",
    "BringUp",
    "backend_class",
    "backend_kind",
    "bring_up",
    "fault_specs",
    "loop_period",
    "rig_config",
    "rig_params",
    "twin_params",
    "vent_volts",
]

#: The backends by the scheme of their --backend text: ``sim`` (the twin in process), ``modbus://HOST:PORT``
#: (a LabJack T-series, or `pneutune rig-server`, over Modbus TCP).  A new DAQ is one entry here.
BACKENDS: dict[str, type[Backend]] = {"sim": SimBackend, "modbus": ModbusBackend}


def backend_kind(spec: str) -> str:
    """The table name a --backend text starts with: its scheme (``modbus://h:p`` -> ``modbus``), else the text."""
    s = spec.strip()
    return s.split("://", 1)[0] if "://" in s else s


def backend_class(spec: str, config: RigConfig) -> type[Backend]:
    """The class of `BACKENDS` the --backend text `spec` names, its options checked (`Backend.parse_spec`);
    ValueError (one line naming the choices) for a name the table does not hold."""
    kind = backend_kind(spec)
    cls = BACKENDS.get(kind)
    if cls is None:
        forms = [c.spec_form or name for name, c in BACKENDS.items()]
        choices = " or ".join(forms) if len(forms) <= 2 else ", ".join(forms[:-1]) + " or " + forms[-1]
        raise ValueError(f"--backend {spec!r}: expected {choices}{did_you_mean(kind, BACKENDS)}")
    cls.parse_spec(spec, config)
    return cls


def rig_config(config: str | Path | RigConfig | None) -> RigConfig:
    """The rig TOML: `config` as given when it is one already, else `load_rig_config` of the path (None: the
    defaults)."""
    return config if isinstance(config, RigConfig) else load_rig_config(config)


def fault_specs(
    faults: Sequence[str | FaultSpec], backend_cls: type[Backend] | None = None, *, hint: str = ""
) -> list[FaultSpec]:
    """The --fault options parsed (`parse_fault`); refused on a backend that does not inject them (on a
    hardware backend the rig-server does; `hint` adds where else to inject them)."""
    specs = [f if isinstance(f, FaultSpec) else parse_fault(f) for f in faults]
    if specs and backend_cls is not None and not backend_cls.injects_faults:
        raise ValueError(f"--fault works with --backend sim; on modbus use `pneutune rig-server --fault`{hint}")
    return specs


def rig_params(cylinder: str, config: RigConfig) -> RigParams:
    """The cylinder preset with the rig TOML's [rig] stroke_mm and supply_kpa overrides."""
    params = preset(cylinder)
    over: dict[str, Any] = {
        k: v for k, v in (("stroke_mm", config.rig.stroke_mm), ("supply_kpa", config.rig.supply_kpa)) if v is not None
    }
    return dataclasses.replace(params, **over) if over else params


def twin_params(base: RigParams, mass_kg: float | None, supply_kpa: float | None) -> RigParams:
    """`base` with a twin's true load (--mass-kg, (0, 100] kg) and supply (--supply-kpa, (0, 1000] kPa gauge):
    what a simulated rig is without the commissioning or the client being told."""
    from pneutune.validate import number

    over: dict[str, Any] = {}
    if mass_kg is not None:
        over["mass_kg"] = number("--mass-kg", mass_kg, gt=0.0, le=100.0, unit="kg")
    if supply_kpa is not None:
        over["supply_kpa"] = number("--supply-kpa", supply_kpa, gt=0.0, le=1000.0, unit="kPa")
    return dataclasses.replace(base, **over) if over else base


def loop_period(
    config: RigConfig, params: RigParams, sample_time_s: float | None = None, duration_s: float | None = None
) -> float:
    """The loop period (s): `sample_time_s` (--sample-time), else the rig TOML's [loop] sample_time_s, else the
    preset's; `duration_s` (--duration), when given, must hold at least one sample of it."""
    from pneutune.validate import sample_count

    period = sample_time_s if sample_time_s is not None else config.loop.sample_time_s or params.sample_time
    if not (math.isfinite(period) and period > 0):
        raise ValueError(f"--sample-time must be > 0 s, got {period}")
    if duration_s is not None:
        sample_count("--duration", duration_s, period)
    return period


def vent_volts(config: RigConfig) -> tuple[float, float]:
    """Both regulators' commands for 0 kPa gauge (V): the safe state before a balance is known."""
    return (config.regulators.regulator().volts(0.0),) * 2


@dataclass(frozen=True)
class BringUp:
    """A rig brought up from the command line's choices (`bring_up`): everything but the backend, which needs
    the safe voltages the caller computes from it."""

    spec: str  #: the --backend text
    backend_cls: type[Backend]  #: its class in `BACKENDS`
    config: RigConfig
    params: RigParams  #: the preset with the rig TOML's overrides
    period_s: float  #: the loop period (s)
    faults: list[FaultSpec]  #: the --fault schedule (empty on hardware)

    @property
    def hardware(self) -> bool:
        """True when the backend drives real outputs: armed only with --arm, paced by the real clock, its start
        unknown until read; False for the twin in process."""
        return self.backend_cls.hardware

    def backend(
        self,
        safe_volts: tuple[float, float],
        *,
        params: RigParams | None = None,
        seed: int = 0,
        start_position_mm: float | None = None,
    ) -> Backend:
        """The backend (`from_spec`), driving `safe_volts` (V) as its safe state; `params` (default the bring-up's)
        the twin's true plant."""
        return self.backend_cls.from_spec(
            self.spec,
            self.config,
            self.params if params is None else params,
            safe_volts=safe_volts,
            period_s=self.period_s,
            seed=seed,
            faults=self.faults,
            start_position_mm=start_position_mm,
        )

    def armed(self, arm: bool) -> bool:
        """Whether commands reach the outputs: with --arm on hardware; always on the twin (nothing to protect)."""
        return bool(arm) or not self.hardware

    def clock(self, *, realtime: bool = True, clock: Clock | None = None) -> Clock:
        """`clock` if given, else real time (`MonotonicClock` with the TOML's spin) on hardware or with
        `realtime`, else a `FakeClock` (the twin as fast as it computes)."""
        if clock is not None:
            return clock
        return MonotonicClock(self.config.loop.spin_s) if realtime or self.hardware else FakeClock()


def bring_up(
    backend: str,
    cylinder: str,
    config: str | Path | RigConfig | None,
    faults: Sequence[str | FaultSpec] = (),
    *,
    sample_time_s: float | None = None,
    duration_s: float | None = None,
    fault_hint: str = "",
) -> BringUp:
    """The rig TOML, the backend class, the fault schedule, the plant and the loop period, in that order (so the
    first wrong option is the one named)."""
    cfg = rig_config(config)
    cls = backend_class(backend, cfg)
    specs = fault_specs(faults, cls, hint=fault_hint)
    params = rig_params(cylinder, cfg)
    period = loop_period(cfg, params, sample_time_s, duration_s)
    return BringUp(backend, cls, cfg, params, period, specs)
