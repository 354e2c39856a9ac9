"""Real-time runner: rig backends with a lifecycle, Modbus TCP (LabJack T-series map), the rig
server, the safety supervisor and crash-safe logs (docs/runtime.md).

    from pneutune.runtime import prepare_run
    setup = prepare_run(controller="self-tuning", backend="modbus://127.0.0.1:5020", arm=True,
                        reference="step:10", duration_s=20, log_path="run.csv")
    result = setup.runner.run()          # RunResult: samples, overruns, trip, ...

Submodules: `bringup` (preset + rig TOML -> params, period, faults, and the backend table `BACKENDS`),
`backends` (`rig_backend`, `modbus_backend`), `config`, `faults`, `log`, `server`, `session`, `supervisor`,
`commission`, `cli` (the `run` and `rig-server` commands).  The loop, its clocks and its `Runner` live in
`pneutune.loop` (re-exported here), and so does the safety supervisor (`pneutune.loop.supervisor`: it needs
only devices, the measurement and the operating point); the old submodules ``pneutune.runtime.runner``,
``pneutune.runtime.clock`` and ``pneutune.runtime.supervisor`` are gone, importable still as deprecated aliases of
their new homes (a DeprecationWarning names it), and so are the names only they exported.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import sys
import warnings
from typing import Any

from pneutune.loop.clock import DeadlineScheduler, FakeClock, MonotonicClock, OverrunPolicy, Tick
from pneutune.loop.protocols import Trip
from pneutune.loop.runner import Runner, RunResult
from pneutune.loop.supervisor import Supervisor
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
    "supervisor": "pneutune.loop.supervisor",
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
    whole = name in _MOVED_MODULES
    new = target if whole else f"{target}.{name}"
    warnings.warn(f"pneutune.runtime.{name} is deprecated: use {new}", DeprecationWarning, stacklevel=2)
    return module if whole else getattr(module, name)


#: The removed submodules, for ``import pneutune.runtime.supervisor`` and ``from pneutune.runtime.runner import X``
#: (an import of a dotted module never asks the package's ``__getattr__``).
_MOVED_MODULES = ("runner", "clock", "supervisor")


class _MovedModuleFinder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Answers an import of a removed ``pneutune.runtime.<name>`` with its new module (the same object, so
    ``isinstance`` and monkeypatching see one class), after a DeprecationWarning naming it."""

    def find_spec(self, fullname: str, path: Any, target: Any = None) -> importlib.machinery.ModuleSpec | None:
        head, _, name = fullname.rpartition(".")
        if head != __name__ or name not in _MOVED_MODULES:
            return None
        return importlib.util.spec_from_loader(fullname, self)

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> Any:
        target = _MOVED[spec.name.rpartition(".")[2]]
        warnings.warn(f"{spec.name} is deprecated: use {target}", DeprecationWarning, stacklevel=2)
        module = importlib.import_module(target)
        self._spec = module.__spec__  # the import system sets the alias's spec on it next: put back in exec_module
        return module

    def exec_module(self, module: Any) -> None:
        """Nothing to run (the module is the new one, already imported): its own spec back."""
        module.__spec__ = self._spec


if not any(isinstance(f, _MovedModuleFinder) for f in sys.meta_path):
    sys.meta_path.append(_MovedModuleFinder())
