"""`pneutune rig-server`: the physics twin behind a Modbus TCP server with the LabJack T-series map.

The server is three parts: the Modbus transport here (`RigServer`: binding, the reply delay, the serving
loop), the T7 register emulation (`pneutune.runtime.server_t7`: the register map, the T7's rules
and refusals, its watchdog) and the twin stepping (`pneutune.runtime.server_twin`: the twin held at the
DAC values and stepped tick by tick, the faults).

``--reply-delay MS:FRACTION`` answers that fraction of the requests MS ms late (which ones: a
`random.Random` of the server's seed, so a run repeats), the request itself handled on time: a
client's patience — its timeouts, how it drops a late answer, its watchdog — tested on loopback.

The register map (`pneutune.runtime.server_t7`) and the twin's timing (`pneutune.runtime.server_twin`) are
documented in those modules and in docs/runtime.md.
"""

from __future__ import annotations

import asyncio
import math
import random
import signal
import sys
import time
from typing import TYPE_CHECKING

from pneutune.runtime import t7
from pneutune.runtime.config import RigConfig
from pneutune.runtime.faults import FaultSpec
from pneutune.runtime.server_t7 import (
    AIN14_KELVIN,
    DAC_REGISTERS,
    FAULT_BASE,
    N_AIN,
    N_AIN_SERVED,
    REG_COMMAND,
    REG_DAC_WRITES,
    REG_FAULT,
    REG_LATE,
    REG_SUPPLY,
    REG_TIME,
    REG_TRUE_BALANCE,
    REG_TRUE_POSITION,
    REG_WATCHDOG_FIRES,
    T7Emulation,
    _pneutune_registers,
    _RegistersOnly,
)
from pneutune.runtime.server_twin import SETTLE_S, VENT_S, TwinStepping

if TYPE_CHECKING:
    from pymodbus.server import ModbusTcpServer

__all__ = [
    "AIN14_KELVIN",
    "DAC_REGISTERS",
    "FAULT_BASE",
    "N_AIN",
    "N_AIN_SERVED",
    "REG_COMMAND",
    "REG_DAC_WRITES",
    "REG_FAULT",
    "REG_LATE",
    "REG_SUPPLY",
    "REG_TIME",
    "REG_TRUE_BALANCE",
    "REG_TRUE_POSITION",
    "REG_WATCHDOG_FIRES",
    "SETTLE_S",
    "VENT_S",
    "RigServer",
    "T7Emulation",
    "TwinStepping",
    "parse_reply_delay",
    "serve",
]


class RigServer(T7Emulation):
    """The twin stepped in real time behind a pymodbus `ModbusTcpServer` that answers as a T7 (module docstring).

    `await server.start()` binds and starts stepping; `server.port` is the bound port
    (useful with port 0); `await server.stop()` shuts both down.

    With ``lockstep=True`` the twin does not run on its own clock: a read of the sensors'
    analog inputs that follows a DAC write advances it by one preset sample interval, holding
    the DAC values last written, as the in-process `SimBackend` steps its twin (each read after
    the first); the first read after the start or a reset shows the start.  The protocol and the
    client's loop stay real; the physics no longer depends on the machine's timing — a
    deterministic hardware-in-the-loop for tests and CI on machines that stall.  Between clients time
    passes as on a rig: a client connecting when none is connected, after the twin has moved, first
    lets `settle_s` of twin time pass under the DACs as last written (`TwinStepping.settle`; 0: none).

    `product_id` and `serial` set what PRODUCT_ID and SERIAL_NUMBER read (a T7: 7).  ``vented=True``
    starts (and resets) the rig as after power-up: DACs at 0 V, chambers vented, the load
    fallen onto its stop unless `start_position_mm` holds it up (use 0: the bottom stop).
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
        product_id: float = 7.0,
        serial: int = 470010000,
        vented: bool = False,
        reply_delay: tuple[float, float] | None = None,
        settle_s: float = SETTLE_S,
    ) -> None:
        self.lockstep = bool(lockstep)
        if not (math.isfinite(settle_s) and 0.0 <= settle_s <= 60.0):
            raise ValueError(f"--settle {settle_s!r} s: must lie in [0, 60] s")
        self.settle_s = float(settle_s)
        self.settles = 0
        self._clients = 0  #: connections open now
        #: (ms, fraction): that fraction of the replies sent that late (`parse_reply_delay`); None: none
        self.reply_delay = None if reply_delay is None else _checked_reply_delay(*reply_delay)
        self._delay_rng = random.Random(seed)
        self.late_replies = 0  #: replies sent late by `reply_delay`
        if self.lockstep:
            tick_s = params.sample_time  # one twin step (the preset's own sub-steps) per sample
        if not (math.isfinite(tick_s) and 1e-4 <= tick_s <= params.sample_time):
            raise ValueError(
                f"--tick {tick_s!r} s: must lie in [0.0001, {params.sample_time}] s (the preset's sample time)"
            )
        self.params = params
        self.config = config
        self.host, self.port = host, int(port)
        self.seed = seed
        self.tick_s = float(tick_s)
        self.start_position_mm = params.mid_stroke_mm if start_position_mm is None else float(start_position_mm)
        if not 0.0 <= self.start_position_mm <= params.stroke_mm:
            raise ValueError(
                f"--start-position {self.start_position_mm!r} mm lies outside the stroke 0-{params.stroke_mm} mm"
            )
        self.vented = bool(vented)
        self.schedule = list(faults)
        self.late_ticks = 0
        self.steps = 0
        self.dac_writes = 0
        self.watchdog_fires = 0
        self._ain_of = {role: s.ain for role, s in config.sensors.items()}
        for role, ain in self._ain_of.items():
            if ain >= N_AIN:
                raise ValueError(f"[sensors.{role}] ain = {ain}: the server emulates AIN0-AIN{N_AIN - 1}")
        # the register map: every register address -> the value it belongs to
        self.registers = t7.t7_registers(N_AIN_SERVED, serial=int(serial)) + _pneutune_registers()
        self._owner: dict[int, t7.Register] = {}
        for reg in self.registers:
            for a in range(reg.address, reg.address + reg.width):
                self._owner[a] = reg
        self.values: dict[int, float] = {r.address: r.default for r in self.registers}  # stored (configuration) values
        self.values[t7.PRODUCT_ID] = float(product_id)
        self._last_request_s = time.monotonic()
        self._server: ModbusTcpServer | None = None
        self._tasks: list[asyncio.Task] = []
        self.on_step = None  #: called with the server after each tick (`rig-server --dashboard`)
        self._reset_twin()
        self._warm_twin()

    # ------------------------------------------------------------------ transport

    def _on_connect(self, connected: bool) -> None:
        """pymodbus connection callback: in lockstep, a client connecting to a server with none connected is a new
        run; the time a rig would have run since the last one passes first (`settle`)."""
        if connected:
            if self._clients == 0 and self.lockstep and self.settle_s > 0:
                self.settle()
            self._clients += 1
        else:
            self._clients = max(0, self._clients - 1)

    async def _run_watchdog(self) -> None:
        while True:
            await asyncio.sleep(0.005)
            self.watchdog_check()

    async def _action(self, function_code, start_address, address, count, registers, set_values):
        """pymodbus device action: the T7's rules, then refresh registers before a read or apply a write; the
        reply held back when the reply delay picks it."""
        self._last_request_s = time.monotonic()  # any communication clears the T7's watchdog
        code = self._handle(function_code, start_address, address, count, registers, set_values)
        await self._late()
        return code

    async def _late(self) -> None:
        """Hold this reply back by the reply delay, for the fraction of replies it names."""
        if self.reply_delay is None:
            return
        ms, fraction = self.reply_delay
        if self._delay_rng.random() < fraction:
            self.late_replies += 1
            await asyncio.sleep(ms * 1e-3)

    # ------------------------------------------------------------------ serving

    async def start(self) -> None:
        """Bind the Modbus server and start stepping the twin in real time."""
        import logging

        from pymodbus.server import ModbusTcpServer

        logging.getLogger("pymodbus").setLevel(logging.CRITICAL)
        self._server = server = ModbusTcpServer(
            self._device(), address=(self.host, self.port), trace_connect=self._on_connect
        )
        server.context = _RegistersOnly(server.context)  # type: ignore[assignment]  # duck-typed proxy
        try:
            await server.serve_forever(background=True)
        except RuntimeError:
            raise OSError(
                f"rig-server: cannot listen on {self.host}:{self.port} (port in use or address not local?)"
            ) from None
        socks = getattr(server.transport, "sockets", None)
        if socks:
            self.port = socks[0].getsockname()[1]
        loop = asyncio.get_running_loop()
        self._last_request_s = time.monotonic()
        self._tasks = [loop.create_task(self._run_watchdog())]
        if not self.lockstep:
            self._tasks.append(loop.create_task(self._run_twin()))

    async def stop(self) -> None:
        """Stop stepping and close the server (clients see the connection drop)."""
        for task in self._tasks:
            task.cancel()
            try:
                await task
            except asyncio.CancelledError:
                pass
        self._tasks = []
        if self._server is not None:
            await self._server.shutdown()
            self._server = None


def _checked_reply_delay(ms: float, fraction: float) -> tuple[float, float]:
    if not (math.isfinite(ms) and 0.0 < ms <= 10_000.0):
        raise ValueError(f"--reply-delay {ms:g}:{fraction:g}: MS must lie in (0, 10000] ms")
    if not (math.isfinite(fraction) and 0.0 < fraction <= 1.0):
        raise ValueError(f"--reply-delay {ms:g}:{fraction:g}: FRACTION must lie in (0, 1]")
    return float(ms), float(fraction)


def parse_reply_delay(spec: str) -> tuple[float, float]:
    """``MS:FRACTION`` (``30:0.05``: 5 % of the replies 30 ms late) -> (ms, fraction); ValueError naming the
    option otherwise."""
    ms_s, sep, frac_s = spec.partition(":")
    try:
        if not sep:
            raise ValueError
        ms, fraction = float(ms_s), float(frac_s)
    except ValueError:
        raise ValueError(f"--reply-delay {spec!r}: expected MS:FRACTION, e.g. 30:0.05") from None
    return _checked_reply_delay(ms, fraction)


def serve(server: RigServer, duration_s: float | None = None, out=sys.stdout) -> int:
    """Run `server` until SIGINT/SIGTERM (or `duration_s`); prints one line when ready and one when stopped."""

    async def main() -> None:
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, stop.set)
        await server.start()
        pace = (
            "lockstep: one sample per read after a DAC write" if server.lockstep else f"tick {server.tick_s * 1e3:g} ms"
        )
        print(
            f"rig-server: {server.params.name} twin on {server.host}:{server.port} "
            f"({pace}, "
            f"balance {server.rig.balance_kpa:.1f} kPa"
            + (
                ""
                if server.reply_delay is None
                else f"; {server.reply_delay[1]:g} of the replies {server.reply_delay[0]:g} ms late"
            )
            + "); Ctrl-C stops",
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
                except TimeoutError:
                    pass
        finally:
            await server.stop()
        print(
            f"rig-server: stopped after {time.monotonic() - t0:.1f} s ({server.steps} ticks, {server.late_ticks} late"
            + ("" if server.reply_delay is None else f", {server.late_replies} replies delayed")
            + (f", {server.settles} settles between clients" if server.lockstep else "")
            + ")",
            file=out,
            flush=True,
        )

    asyncio.run(main())
    return 0
