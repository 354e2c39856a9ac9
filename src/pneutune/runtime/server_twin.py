"""The rig server's twin stepping: the physics twin held at the DAC values, stepped tick by tick, faults applied.

`TwinStepping` is the part of `pneutune.runtime.server.RigServer` that owns the twin: its reset (at the balance,
or vented as after power-up), one tick (`step_twin`: the DAC values held over it, then the sensors published),
the real-time ticking at absolute deadlines, the fault schedule and the supply.  What the register map shows of
it is `pneutune.runtime.server_t7`; the Modbus transport, `pneutune.runtime.server`.

The twin starts at rest at mid-stroke with both DACs at the
balance command (as if a controller had been holding the load) and is stepped in real
time every `tick_s` (default 1 ms, the twin's own RK4 step; a client sampling at the preset's ~36 ms
then sees at most ~1 ms of staleness plus ~1 ms of write latency):
at each tick the DAC values present are held over the next tick and the sensors show
the state at the tick — a plant that, seen from such a client, behaves
like the continuous rig with at most one tick of extra latency (measured: a 5 ms tick's
extra ~5 ms of loop delay visibly worsens the self-tuning transient).
"""

from __future__ import annotations

import asyncio
from typing import TYPE_CHECKING, Any

from pneutune.runtime.backends import retime_params
from pneutune.runtime.config import SENSOR_ROLES, RigConfig
from pneutune.runtime.faults import FaultInjector, FaultSpec, set_blocked, set_supply

if TYPE_CHECKING:
    from pneutune.rig import Rig

#: Twin time (s) a vented start runs with both DACs at 0 V before serving: the chambers empty.
VENT_S = 3.0

#: Lockstep: twin time (s) that passes between two clients (`TwinStepping.settle`), the DACs held as last written.
#: Between two runs on a rig at least this passes (a run's start-up: config, device check, activation), and the
#: seal's friction stops a load left at ~110 mm/s well within it (tests/runtime/test_lockstep_settle.py; the
#: session path's ±2.5 mm runs without a session: 50-78 % overshoot without it, 12-22 % with it, docs/runtime.md).
SETTLE_S = 1.0


class TwinStepping:
    """The twin of a rig server (module docstring); `RigServer.__init__` sets the attributes below."""

    params: Any  #: the preset (`RigParams`)
    config: RigConfig
    seed: int
    tick_s: float  #: one tick of the twin (s)
    start_position_mm: float
    vented: bool
    settle_s: float  #: lockstep: twin time (s) stepped when a client connects after another (`settle`)
    settles: int  #: lockstep: settles so far
    schedule: list[FaultSpec]  #: the faults to inject, in twin time
    steps: int  #: ticks so far
    late_ticks: int  #: ticks run late (caught up)
    on_step: Any  #: called with the server after each tick, or None
    rig: Rig
    faults: FaultInjector
    dac_volts: list[float]  #: [DAC0, DAC1] (V)
    sensor_volts: dict[str, float]  #: role -> the voltage the next read shows (V, faults applied)

    # ------------------------------------------------------------------ twin

    def _reset_twin(self) -> None:
        from pneutune.control import ValveMap
        from pneutune.rig import Rig

        self.tick_params = retime_params(self.params, self.tick_s)
        self.rig = Rig(self.tick_params, seed=self.seed)
        self.rig.reset(position_mm=self.start_position_mm)
        vm = ValveMap.for_rig(self.params, choked=False)  # as Rig.reset: heavy rigs too
        self.balance_volts = vm.volts(self.rig.balance_kpa)  # (u1, u2)
        self.dac_volts = [0.0, 0.0]  # [DAC0, DAC1]
        self.dac_volts[self.config.regulators.u1_dac] = self.balance_volts[0]
        self.dac_volts[self.config.regulators.u2_dac] = self.balance_volts[1]
        self.faults = FaultInjector(self.schedule)
        self._blocked_applied = False
        self.supply_kpa = self.params.supply_kpa
        self.twin_time_s = 0.0
        self._advance_faults()  # faults at t = 0 (wiring faults) show from the first reading
        if self.vented:  # a rig at power-up: DACs at 0 V, regulators vented, the load settled on its stop
            self.dac_volts = [0.0, 0.0]
            for _ in range(int(round(VENT_S / self.tick_s))):
                self.rig.step(0.0, 0.0)
        self.twin_time_s = 0.0
        self._written_since_read = False  # lockstep (`T7Emulation._lockstep_read`): the first read shows the start
        self._read_since_reset = False
        self._stepped_since_settle = False  # lockstep: the twin moved since its start, reset or last settle
        self._publish()

    def _warm_twin(self) -> None:
        """Step a scratch twin once, so the first step of the served one does not pay for loading the compiled
        kernels (~0.5-1 s here: the first lockstep sample, or the activation's write, timed out without it)."""
        from pneutune.rig import Rig

        scratch = Rig(self.tick_params, seed=self.seed)
        scratch.reset(position_mm=self.start_position_mm)
        scratch.step(*self.balance_volts)

    def settle(self) -> None:
        """Lockstep: let `settle_s` of twin time pass under the DACs as last written (what the previous client's
        safe state left), as on a rig where time runs between two runs; the next sensor read shows the end of it
        (no extra sample).  Nothing to do when the twin has not moved since its start, reset or last settle (a
        probe that connected and left): its state there is the start's, at rest."""
        if not self._stepped_since_settle:
            return
        for _ in range(int(round(self.settle_s / self.tick_s))):
            self.step_twin()
        self.settles += 1
        self._written_since_read = False
        self._stepped_since_settle = False

    def _publish(self) -> None:
        """The sensor voltages of the twin's state now, by role, faults applied (`sensor_volts`); the register
        layer (`pneutune.runtime.server_t7`) extends it to the T7's analog inputs."""
        m = self.rig.last_measurement
        self.sensor_volts = self.faults.apply_volts({r: m.volts(r) for r in SENSOR_ROLES})

    def _set_supply(self, supply_kpa: float) -> None:
        """Give the twin a new supply pressure (kPa gauge; 0 = lost)."""
        self.supply_kpa = supply_kpa
        set_supply(self.rig, supply_kpa)

    def _advance_faults(self) -> None:
        for f in self.faults.advance(self.twin_time_s):
            if f.kind == "supply-loss":
                self._set_supply(0.0)
        if self.faults.blocked and not self._blocked_applied:
            set_blocked(self.rig)
            self._blocked_applied = True

    def step_twin(self) -> None:
        """One tick: hold the DAC values over it, then publish the sensors (public for tests)."""
        self._advance_faults()
        u1 = self.dac_volts[self.config.regulators.u1_dac]
        u2 = self.dac_volts[self.config.regulators.u2_dac]
        self.rig.step(*self.faults.apply_dacs(u1, u2))  # a crossed or unplugged line changes what the twin gets
        self.steps += 1
        self.twin_time_s += self.tick_s
        self._stepped_since_settle = True
        self._publish()
        if self.on_step is not None:
            self.on_step(self)

    async def _run_twin(self) -> None:
        loop = asyncio.get_running_loop()
        t0 = loop.time()
        k = 0
        while True:
            k += 1
            deadline = t0 + k * self.tick_s  # absolute deadlines: no drift
            delay = deadline - loop.time()
            if delay > 0:
                await asyncio.sleep(delay)
            elif delay < -self.tick_s:
                self.late_ticks += 1
            self.step_twin()
