"""The backend lifecycle the loop drives (after ros2_control's hardware interface), and the twin's own backend.

States and transitions::

    unconfigured --configure()--> inactive --activate()--> active
         ^                          |  ^                     |
         +-------cleanup()----------+  +----deactivate()-----+   (deactivate drives the safe state)

- `read()` works in ``inactive`` and ``active`` (a dry run reads without arming);
- `write(u1_volts, u2_volts)` only in ``active`` (outputs are driven only while active);
- `safe_state()` writes the safe voltages — the balance command through the valve map,
  set by the runner with `set_safe_volts` — if the outputs are active, and never
  raises (it is the error path); `deactivate()` and `on_error()` go through it.

`TwinBackend` is a simulation's backend: a `Rig` read and driven directly.  The rig backends
(`pneutune.runtime.SimBackend`, `pneutune.runtime.ModbusBackend`) build on `Backend` with a rig TOML.
"""

from __future__ import annotations

import enum
import math
import time
from collections import deque
from collections.abc import Callable
from typing import TYPE_CHECKING

from pneutune.measurement import Measurement

if TYPE_CHECKING:
    from pneutune.rig import Rig, RigTruth


class LifecycleState(str, enum.Enum):
    """Backend lifecycle states (ros2_control's primary states, minus finalized)."""

    unconfigured = "unconfigured"
    inactive = "inactive"
    active = "active"


class LifecycleError(RuntimeError):
    """A lifecycle call in the wrong state (e.g. `write` while not active)."""


class BackendIOError(OSError):
    """An exchange with the rig failed (timeout, disconnect, Modbus exception)."""


class Backend:
    """Base of the rig backends: the lifecycle state machine around `_on_*` / `_read` / `_write` hooks."""

    #: True for backends that drive real outputs (a run needs --arm to write to them).
    hardware = False

    def __init__(
        self, safe_volts: tuple[float, float], *, dac_range_v: tuple[float, float] = (-math.inf, math.inf)
    ) -> None:
        self.dac_range_v = (float(dac_range_v[0]), float(dac_range_v[1]))  #: what the outputs can drive (V)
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
        self._on_activate()
        self.state = LifecycleState.active

    def deactivate(self) -> None:
        """active -> inactive through the safe state (the outputs keep holding it)."""
        if self.state is not LifecycleState.active:
            raise LifecycleError(f"deactivate() in state {self.state.value}")
        self.safe_state()
        self._on_deactivate()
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

    def __enter__(self) -> Backend:
        return self

    def __exit__(self, *exc: object) -> None:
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
        """Both commands finite (ValueError naming the first that is not), clipped to the DAC's range."""
        v1, v2 = float(v1), float(v2)
        if not math.isfinite(v1):
            raise ValueError(f"u1_volts must be finite, got {v1!r}")
        if not math.isfinite(v2):
            raise ValueError(f"u2_volts must be finite, got {v2!r}")
        lo, hi = self.dac_range_v
        return min(hi, max(lo, v1)), min(hi, max(lo, v2))  # the DAC cannot go further anyway

    # ------------------------------------------------------------------ hooks

    def _on_configure(self) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def _on_cleanup(self) -> None:
        pass

    def _on_activate(self) -> None:
        """After the safe voltages are written, before commands follow (the Modbus backend arms the T7's watchdog)."""

    def _on_deactivate(self) -> None:
        """After the safe state at a clean deactivate (the Modbus backend disarms the T7's watchdog); never raises."""

    def _read(self) -> Measurement:  # pragma: no cover - abstract
        raise NotImplementedError

    def _write(self, u1_volts: float, u2_volts: float) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def describe(self) -> str:
        """Short name for logs: sim or modbus://host:port."""
        return type(self).__name__


class TwinBackend(Backend):
    """A `Rig` the caller owns, read and driven directly: the backend of `pneutune.simulation`.

    Unlike `pneutune.runtime.SimBackend` it builds no twin and scales no voltages through a rig TOML (and
    clips no voltage: the twin's regulators check their own 0-10 V input): the
    measurement is the twin's own (``rig.last_measurement``), and the twin advances one sample
    each time a command is written (zero-order hold), so a run leaves the rig one sample past
    its last command and a chain of runs on one rig continues where the last one stopped.

    `delay_samples` is a transport delay of the actuation: the voltage pair written at sample k
    reaches the twin at sample k + delay_samples (a FIFO first filled with the first command, so
    the twin holds it until the delayed ones arrive).  `before_read(k, rig)` is called before
    sample k is read (to change the plant mid-run).  `truth` and `read_time_s` are the twin's
    true state and time (s) at the last read, for a trace.
    """

    def __init__(
        self,
        rig: Rig,
        *,
        delay_samples: int = 0,
        before_read: Callable[[int, Rig], None] | None = None,
    ) -> None:
        if isinstance(delay_samples, bool) or int(delay_samples) != delay_samples or delay_samples < 0:
            raise ValueError(f"delay_samples must be a whole number >= 0, got {delay_samples!r}")
        super().__init__((0.0, 0.0))
        self.rig = rig
        self.delay_samples = int(delay_samples)
        self.before_read = before_read
        self.reads = 0  #: samples read so far
        self.truth: RigTruth | None = None
        self.read_time_s = math.nan
        self._held = self.safe_volts
        self._fifo: deque[tuple[float, float]] = deque()

    def _on_configure(self) -> None:
        """The caller's rig is already reset: nothing to build."""

    def _read(self) -> Measurement:
        if self.before_read is not None:
            self.before_read(self.reads, self.rig)
        self.reads += 1
        self.truth = self.rig.truth
        self.read_time_s = self.rig.time
        return self.rig.last_measurement

    def _write(self, u1_volts: float, u2_volts: float) -> None:
        self._held = (u1_volts, u2_volts)  # the safe state only holds: it does not advance the twin

    def write(self, u1_volts: float, u2_volts: float) -> None:
        """Apply a command: hold it (through the delay FIFO) for one sample of the twin."""
        super().write(u1_volts, u2_volts)
        v = self._held
        if self.delay_samples:
            if not self._fifo:
                self._fifo.extend([v] * self.delay_samples)
            self._fifo.append(v)
            v = self._fifo.popleft()
        self.rig.step(*v)

    def describe(self) -> str:
        """'twin'."""
        return "twin"
