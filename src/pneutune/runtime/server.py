"""`pneutune rig-server`: the physics twin behind a Modbus TCP server with the LabJack T-series map.

Register map (all FLOAT32, big-endian, high word first, two registers each; holding
registers, FC3 to read and FC16 to write — FC4 reads the same registers):

=========  =====================  ====  ==============================================
register   name                   r/w   meaning
=========  =====================  ====  ==============================================
0 + 2*#    AIN# (# = 0..13)       r     sensor voltage (V); AIN0-3 = position, p1, p2,
                                        force by default (the rig TOML assigns them)
1000       DAC0                   r/w   cap-side regulator command (V), clipped 0-5 V
1002       DAC1                   r/w   rod-side regulator command (V), clipped 0-5 V
46000+2*#  FAULT_AIN# (# = 0..3)  r/w   0 healthy, 1 NaN, 2 stuck, 3 wire break (0 V)
46008      SUPPLY_KPA             r/w   twin supply pressure (kPa gauge); write 0 to lose it
46010      TWIN_TIME_S            r     twin time since start / reset (s)
46012      TRUE_POSITION_MM       r     the twin's true position (mm)
46014      TRUE_BALANCE_KPA       r     the twin's true static balance u' (kPa)
46016      LATE_TICKS             r     ticks the server ran late (caught up)
46018      COMMAND                w     1 = reset the twin (start position, faults
                                        cleared, supply restored, DACs at the balance)
46020      DAC_WRITES             r     write requests that touched DAC0/DAC1 so far
=========  =====================  ====  ==============================================

46000-46021 lie in the T7's USER_RAM area, so a client written for this server is
harmless on a real T7.  The twin starts at rest at mid-stroke with both DACs at the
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
import math
import signal
import sys
import time

from pneutune.runtime.backends import floats_to_registers, registers_to_floats, retime_params
from pneutune.runtime.config import SENSOR_ROLES, RigConfig
from pneutune.runtime.faults import FAULT_CODES, FaultInjector, FaultSpec, set_supply

#: Number of AIN channels the server emulates (T7: AIN0-AIN13).
N_AIN = 14
#: DAC0 / DAC1 registers (LabJack T-series).
DAC_REGISTERS = (1000, 1002)
#: First register of the fault-injection / telemetry block (T7 USER_RAM0_F32).
FAULT_BASE = 46000
REG_FAULT = tuple(FAULT_BASE + 2 * i for i in range(4))
REG_SUPPLY = 46008
REG_TIME = 46010
REG_TRUE_POSITION = 46012
REG_TRUE_BALANCE = 46014
REG_LATE = 46016
REG_COMMAND = 46018
REG_DAC_WRITES = 46020
_CODE_TO_MODE = {v: k for k, v in FAULT_CODES.items()}
_VOLT_FIELD = {"position": "position_v", "p1": "p1_v", "p2": "p2_v", "force": "force_v"}


class RigServer:
    """The twin stepped in real time behind a pymodbus `ModbusTcpServer` (see the module docstring).

    `await server.start()` binds and starts stepping; `server.port` is the bound port
    (useful with port 0); `await server.stop()` shuts both down.

    With ``lockstep=True`` the twin does not run on its own clock: each write that sets
    the u2 DAC (the runner writes u2 last, or both DACs in one request) advances it by one
    preset sample interval, as the in-process simulation does.  The protocol and the
    client's loop stay real; the physics no longer depends on the machine's timing — a
    deterministic hardware-in-the-loop for tests and CI on machines that stall.
    """

    def __init__(
        self,
        params,
        config: RigConfig,
        *,
        host: str = "127.0.0.1",
        port: int = 5020,
        seed: int = 0,
        tick_s: float = 0.001,
        faults: list[FaultSpec] | tuple[FaultSpec, ...] = (),
        start_position_mm: float | None = None,
        lockstep: bool = False,
    ) -> None:
        self.lockstep = bool(lockstep)
        if self.lockstep:
            tick_s = params.sample_time  # one twin step (the preset's own sub-steps) per sample
        if not (math.isfinite(tick_s) and 1e-4 <= tick_s <= params.sample_time):
            raise ValueError(f"--tick {tick_s!r} s: must lie in [0.0001, {params.sample_time}] s (the preset's sample time)")
        self.params = params
        self.config = config
        self.host, self.port = host, int(port)
        self.seed = seed
        self.tick_s = float(tick_s)
        self.start_position_mm = params.mid_stroke_mm if start_position_mm is None else float(start_position_mm)
        if not 0.0 <= self.start_position_mm <= params.stroke_mm:
            raise ValueError(f"--start-position {self.start_position_mm!r} mm lies outside the stroke 0-{params.stroke_mm} mm")
        self.schedule = list(faults)
        self.late_ticks = 0
        self.steps = 0
        self.dac_writes = 0
        self._ain_of = {role: s.ain for role, s in config.sensors.items()}
        for role, ain in self._ain_of.items():
            if ain >= N_AIN:
                raise ValueError(f"[sensors.{role}] ain = {ain}: the server emulates AIN0-AIN{N_AIN - 1}")
        self._server = None
        self._task: asyncio.Task | None = None
        self._reset_twin()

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
        self.supply_kpa = self.params.supply_kpa
        self.twin_time_s = 0.0
        self._publish()

    def _publish(self) -> None:
        """Sensor voltages the next read returns (faults applied)."""
        m = self.rig.last_measurement
        healthy = {r: getattr(m, _VOLT_FIELD[r]) for r in SENSOR_ROLES}
        volts = self.faults.apply_volts(healthy)
        ain = [0.0] * N_AIN
        for role, v in volts.items():
            ain[self._ain_of[role]] = v
        self.ain_volts = ain

    def _set_supply(self, supply_kpa: float) -> None:
        """Give the twin a new supply pressure (kPa gauge; 0 = lost)."""
        self.supply_kpa = supply_kpa
        set_supply(self.rig, supply_kpa)

    def step_twin(self) -> None:
        """One tick: hold the DAC values over it, then publish the sensors (public for tests)."""
        for f in self.faults.advance(self.twin_time_s):
            if f.kind == "supply-loss":
                self._set_supply(0.0)
        u1 = self.dac_volts[self.config.regulators.u1_dac]
        u2 = self.dac_volts[self.config.regulators.u2_dac]
        self.rig.step(u1, u2)
        self.steps += 1
        self.twin_time_s += self.tick_s
        self._publish()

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

    # ------------------------------------------------------------------ registers

    def _telemetry(self) -> dict[int, float]:
        return {
            REG_SUPPLY: self.supply_kpa,
            REG_TIME: self.twin_time_s,
            REG_TRUE_POSITION: self.rig.truth.position_mm,
            REG_TRUE_BALANCE: self.rig.balance_kpa,
            REG_LATE: float(self.late_ticks),
            REG_COMMAND: 0.0,
            REG_DAC_WRITES: float(self.dac_writes),
        }

    async def _action(self, function_code, start_address, address, count, registers, set_values):
        """pymodbus device action: refresh registers before a read, apply DAC/fault writes."""
        from pymodbus.constants import ExcCodes

        def put(reg: int, values) -> None:
            i = reg - start_address
            registers[i : i + 2 * len(values)] = floats_to_registers(values)

        if set_values is None:  # a read: show the current state
            put(0, self.ain_volts)
            put(DAC_REGISTERS[0], self.dac_volts)
            put(FAULT_BASE, [self._fault_code(i) for i in range(4)])
            for reg, v in self._telemetry().items():
                put(reg, [v])
            return None
        # a write: decode every FLOAT32 slot it touches, as it will read after the write
        vals = list(set_values)
        end = address + len(vals)

        def reg_after(r: int) -> int:
            return vals[r - address] if address <= r < end else registers[r - start_address]

        def float_after(r: int) -> float:
            return registers_to_floats([reg_after(r), reg_after(r + 1)])[0]

        touched = [r for r in (*DAC_REGISTERS, *REG_FAULT, REG_SUPPLY, REG_COMMAND) if r < end and address < r + 2]
        decoded = {r: float_after(r) for r in touched}
        for r, v in decoded.items():  # validate all before applying any
            if not math.isfinite(v):
                return ExcCodes.ILLEGAL_VALUE
            if r in REG_FAULT and v not in _CODE_TO_MODE:
                return ExcCodes.ILLEGAL_VALUE
            if r == REG_SUPPLY and not 0.0 <= v <= 1000.0:
                return ExcCodes.ILLEGAL_VALUE
            if r == REG_COMMAND and v not in (0.0, 1.0):
                return ExcCodes.ILLEGAL_VALUE
        if any(r in DAC_REGISTERS for r in decoded):
            self.dac_writes += 1
        u2_register = DAC_REGISTERS[self.config.regulators.u2_dac]
        for r, v in decoded.items():
            if r in DAC_REGISTERS:
                # the T7 clips its DAC to the output range
                self.dac_volts[DAC_REGISTERS.index(r)] = min(self.config.daq.dac_max_v, max(self.config.daq.dac_min_v, v))
            elif r in REG_FAULT:
                role = self._role_of_ain(REG_FAULT.index(r))
                if role:
                    self.faults.set_mode(role, _CODE_TO_MODE[int(v)])
            elif r == REG_SUPPLY:
                self._set_supply(v)
            elif r == REG_COMMAND and v == 1.0:
                self._reset_twin()
        if self.lockstep and u2_register in decoded:
            self.step_twin()  # publishes the sensors at the end of the sample
            return None
        self._publish()  # a fault change shows on the very next read
        return None

    def _fault_code(self, ain: int) -> float:
        role = self._role_of_ain(ain)
        return float(FAULT_CODES[self.faults.modes[role]]) if role else 0.0

    def _role_of_ain(self, ain: int) -> str | None:
        for role, a in self._ain_of.items():
            if a == ain:
                return role
        return None

    def _device(self):
        try:
            from pymodbus.simulator import DataType, SimData, SimDevice
        except ImportError:
            import pymodbus

            raise RuntimeError(f"rig-server needs pymodbus >= 3.16 (SimDevice with actions); found {pymodbus.__version__}") from None

        blocks = [
            SimData(0, values=[0.0] * N_AIN, datatype=DataType.FLOAT32, readonly=True),
            SimData(DAC_REGISTERS[0], values=list(self.dac_volts), datatype=DataType.FLOAT32),
            SimData(FAULT_BASE, values=[0.0] * 5, datatype=DataType.FLOAT32),  # FAULT_AIN0-3, SUPPLY_KPA
            SimData(REG_TIME, values=[0.0] * 4, datatype=DataType.FLOAT32, readonly=True),
            SimData(REG_COMMAND, values=[0.0], datatype=DataType.FLOAT32),
            SimData(REG_DAC_WRITES, values=[0.0], datatype=DataType.FLOAT32, readonly=True),
        ]
        return SimDevice(0, simdata=blocks, action=self._action)

    # ------------------------------------------------------------------ serving

    async def start(self) -> None:
        """Bind the Modbus server and start stepping the twin in real time."""
        import logging

        from pymodbus.server import ModbusTcpServer

        logging.getLogger("pymodbus").setLevel(logging.CRITICAL)
        self._server = ModbusTcpServer(self._device(), address=(self.host, self.port))
        try:
            await self._server.serve_forever(background=True)
        except RuntimeError:
            raise OSError(f"rig-server: cannot listen on {self.host}:{self.port} (port in use or address not local?)") from None
        socks = getattr(self._server.transport, "sockets", None)
        if socks:
            self.port = socks[0].getsockname()[1]
        if not self.lockstep:
            self._task = asyncio.get_running_loop().create_task(self._run_twin())

    async def stop(self) -> None:
        """Stop stepping and close the server (clients see the connection drop)."""
        if self._task is not None:
            self._task.cancel()
            try:
                await self._task
            except asyncio.CancelledError:
                pass
            self._task = None
        if self._server is not None:
            await self._server.shutdown()
            self._server = None


def serve(server: RigServer, duration_s: float | None = None, out=sys.stdout) -> int:
    """Run `server` until SIGINT/SIGTERM (or `duration_s`); prints one line when ready and one when stopped."""

    async def main() -> None:
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, stop.set)
        await server.start()
        print(
            f"rig-server: {server.params.name} twin on {server.host}:{server.port} "
            f"({'lockstep: one sample per DAC write' if server.lockstep else f'tick {server.tick_s * 1e3:g} ms'}, "
            f"balance {server.rig.balance_kpa:.1f} kPa); Ctrl-C stops",
            file=out,
            flush=True,
        )
        t0 = time.monotonic()
        try:
            if duration_s is None:
                await stop.wait()
            else:
                try:
                    await asyncio.wait_for(stop.wait(), timeout=duration_s)
                except asyncio.TimeoutError:
                    pass
        finally:
            await server.stop()
        print(
            f"rig-server: stopped after {time.monotonic() - t0:.1f} s ({server.steps} ticks, {server.late_ticks} late)",
            file=out,
            flush=True,
        )

    asyncio.run(main())
    return 0
