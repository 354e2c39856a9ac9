"""Lockstep rig server: time passes between clients as on a rig (`RigServer(settle_s=)`, `--settle`).

Two clients one after the other over loopback: the first drives the lip seal's load fast and leaves the DACs at
the balance (what the runtime's safe state writes); the second's first samples show the load at rest after the
settle, still moving without it (`--settle 0`: the twin's time stood still between the two).
"""

from __future__ import annotations

import struct
import time

from _runtime_helpers import ServerProcess
from pyModbusTCP.client import ModbusClient

from pneutune.control import ValveMap
from pneutune.rig import preset
from pneutune.runtime.config import load_rig_config
from pneutune.runtime.server import REG_TRUE_POSITION

LIP_SEAL = preset("lip-seal")


def _f32(regs: list[int]) -> float:
    return struct.unpack(">f", struct.pack(">HH", *regs))[0]


def _words(v: float) -> list[int]:
    return list(struct.unpack(">HH", struct.pack(">f", v)))


class _Client:
    """The loop's exchange by hand: write both DACs, read the sensors (the lockstep sample), read the truth."""

    def __init__(self, port: int) -> None:
        self.c = ModbusClient(host="127.0.0.1", port=port, auto_open=False, timeout=5.0)
        assert self.c.open()
        cfg = load_rig_config()
        self.u1_dac, self.u2_dac = cfg.regulators.u1_dac, cfg.regulators.u2_dac
        self.ains = sorted(s.ain for s in cfg.sensors.values())

    def write(self, u1: float, u2: float) -> None:
        """Both DACs (V)."""
        dacs = [0.0, 0.0]
        dacs[self.u1_dac], dacs[self.u2_dac] = u1, u2
        assert self.c.write_multiple_registers(1000, _words(dacs[0]) + _words(dacs[1]))

    def position(self) -> float:
        """The twin's true position now (mm; reading it steps nothing)."""
        return _f32(self.c.read_holding_registers(REG_TRUE_POSITION, 2))

    def sample(self, u1: float, u2: float) -> float:
        """One sample with (u1, u2) V written; the twin's true position after it (mm)."""
        self.write(u1, u2)
        assert self.c.read_holding_registers(0, 2 * (max(self.ains) + 1)) is not None  # the sensors: a sample
        return self.position()

    def close(self) -> None:
        self.c.close()


def _second_client_speed(*server_args: str) -> tuple[float, float]:
    """(|speed| at the end of the first client, the largest |speed| over the second client's first two samples)
    (mm/s)."""
    srv = ServerProcess("--lockstep", "--cylinder", "lip-seal", *server_args)
    ts = LIP_SEAL.sample_time
    try:
        vm = ValveMap.for_rig(LIP_SEAL, choked=False)
        bal, push = vm.volts(LIP_SEAL.nominal_balance_kpa), vm.volts(LIP_SEAL.nominal_balance_kpa + 60.0)
        a = _Client(srv.port)
        a.sample(*bal)
        xs = [a.sample(*push) for _ in range(6)]
        a.write(*bal)  # the safe state as the client leaves: the balance written, no sample after it
        a.close()
        time.sleep(0.3)  # the server sees the first client go before the second comes
        b = _Client(srv.port)
        ys = [b.position(), *(b.sample(*bal) for _ in range(2))]  # where it stands, then two samples
        b.close()
    finally:
        srv.stop()
    return abs(xs[-1] - xs[-2]) / ts, max(abs(ys[1] - ys[0]), abs(ys[2] - ys[1])) / ts


def test_the_second_client_finds_the_load_at_rest_after_the_settle():
    moving, still = _second_client_speed()
    assert moving > 20.0  # the first client left the load moving fast
    assert still < 1.0, still


def test_without_the_settle_the_second_client_finds_the_load_still_moving():
    moving, after = _second_client_speed("--settle", "0")
    assert moving > 20.0
    assert after > 10.0, after
