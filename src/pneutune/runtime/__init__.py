"""Real-time runner: rig backends with a lifecycle, Modbus TCP (LabJack T-series map), the rig
server, the safety supervisor and crash-safe logs (docs/runtime.md).

    from pneutune.runtime import prepare_run
    setup = prepare_run(controller="self-tuning", backend="modbus://127.0.0.1:5020", arm=True,
                        reference="step:10", duration_s=20, log_path="run.csv")
    result = setup.runner.run()          # RunResult: samples, overruns, trip, ...

Submodules: `backends`, `clock`, `config`, `faults`, `log`, `runner`, `server`, `session`,
`supervisor`, `cli` (the `run` and `rig-server` commands).
"""

from pneutune.runtime.backends import (
    Backend,
    BackendIOError,
    LifecycleError,
    LifecycleState,
    ModbusBackend,
    SimBackend,
    parse_backend_spec,
)
from pneutune.runtime.clock import DeadlineScheduler, FakeClock, MonotonicClock, OverrunPolicy, Tick
from pneutune.runtime.config import RigConfig, load_rig_config
from pneutune.runtime.faults import FaultInjector, FaultSpec, parse_fault
from pneutune.runtime.log import LOG_COLUMNS, RunLogger, read_log, read_sidecar
from pneutune.runtime.runner import Runner, RunResult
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
