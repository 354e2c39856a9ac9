"""Real-time runner: rig backends with a lifecycle, Modbus TCP (LabJack T-series map), the rig
server, the safety supervisor and crash-safe logs (docs/runtime.md).

    from pneutune.runtime import prepare_run
    setup = prepare_run(controller="self-tuning", backend="modbus://127.0.0.1:5020", arm=True,
                        reference="step:10", duration_s=20, log_path="run.csv")
    result = setup.runner.run()          # RunResult: samples, overruns, trip, ...

Submodules: `bringup` (preset + rig TOML -> params, period, faults, and the backend table `BACKENDS`),
`backends` (`rig_backend`, `modbus_backend`), `config`, `faults`, `log`, `server`, `session`, `supervisor`,
`commission`, `cli` (the `run` and `rig-server` commands).  The loop, its clocks and its `Runner` live in
`pneutune.loop` (re-exported here); the old submodules ``pneutune.runtime.runner`` and ``pneutune.runtime.clock``
are gone, their names reachable from here as deprecated aliases (a DeprecationWarning names the new home).
"""

from __future__ import annotations

import importlib
import warnings
from typing import Any

from pneutune.loop.clock import DeadlineScheduler, FakeClock, MonotonicClock, OverrunPolicy, Tick
from pneutune.loop.runner import Runner, RunResult
from pneutune.runtime.backends import (
    Backend,
    BackendIOError,
    LifecycleError,
    LifecycleState,
    ModbusBackend,
    SimBackend,
    parse_backend_spec,
)
from pneutune.runtime.config import RigConfig, load_rig_config
from pneutune.runtime.faults import FaultInjector, FaultSpec, parse_fault
from pneutune.runtime.log import LOG_COLUMNS, RunLogger, read_log, read_sidecar
from pneutune.runtime.session import RunSetup, prepare_run
from pneutune.runtime.supervisor import Supervisor, Trip

__all__ = [
    "LOG_COLUMNS",
    "Backend",
    "BackendIOError",
    "DeadlineScheduler",
    "FakeClock",
    "FaultInjector",
    "FaultSpec",
    "LifecycleError",
    "LifecycleState",
    "ModbusBackend",
    "MonotonicClock",
    "OverrunPolicy",
    "RigConfig",
    "RunLogger",
    "RunResult",
    "RunSetup",
    "Runner",
    "SimBackend",
    "Supervisor",
    "Tick",
    "Trip",
    "load_rig_config",
    "parse_backend_spec",
    "parse_fault",
    "prepare_run",
    "read_log",
    "read_sidecar",
]

#: The deprecated addresses: the removed shim modules ``runtime.runner`` / ``runtime.clock`` and the names only
#: they exported, each -> the module that holds it now.
_MOVED = {
    "runner": "pneutune.loop.runner",
    "clock": "pneutune.loop.clock",
    "Clock": "pneutune.loop.clock",
    "TimingProbe": "pneutune.loop.clock",
    "probe_timing": "pneutune.loop.clock",
    "Controller": "pneutune.loop.runner",
    "LoopSupervisor": "pneutune.loop.runner",
    "RowSink": "pneutune.loop.runner",
    "RunInterrupted": "pneutune.loop.runner",
    "Unsupervised": "pneutune.loop.runner",
}


def __getattr__(name: str) -> Any:
    """The deprecated aliases of `_MOVED` (``pneutune.runtime.runner`` is `pneutune.loop.runner`), with a
    DeprecationWarning naming the new address."""
    target = _MOVED.get(name)
    if target is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    module = importlib.import_module(target)
    new = target if name in ("runner", "clock") else f"{target}.{name}"
    warnings.warn(f"pneutune.runtime.{name} is deprecated: use {new}", DeprecationWarning, stacklevel=2)
    return module if name in ("runner", "clock") else getattr(module, name)
