"""The two paths are one twin: `run` over `rig-server --lockstep` on loopback gives the samples of `run --backend sim`.

Issue 22's lip seal was judged both ways and looked different; sample by sample the two differed from the first
reading (the activation's safe write stepped the lockstep twin, so its noise draws ran one sample ahead) and, once
that was fixed, from the first ADC step a FLOAT32 DAC value flipped (4 s in).  With the lockstep twin stepped by the
sensor read after a write and the in-process DAC held as FLOAT32, they are equal bit for bit: the sensor volts the
twin quantizes (multiples of 20 V / 2^16) are exact in FLOAT32, and both twins get the same FLOAT32 DAC volts.
"""

import math

import numpy as np
import pytest
from _runtime_helpers import ServerProcess
from pymodbus.client import ModbusTcpClient

from pneutune.loop.clock import FakeClock
from pneutune.rig import LIP_SEAL
from pneutune.runtime.backends import registers_to_floats
from pneutune.runtime.server import REG_TIME, SETTLE_S
from pneutune.runtime.session import prepare_run

#: The columns that must agree: the reading (volts and units), the command, its volts and the estimates.
COLUMNS = (
    "position_mm",
    "p1_kpa",
    "p2_kpa",
    "force_n",
    "position_v",
    "p1_v",
    "p2_v",
    "force_v",
    "reference_mm",
    "u_prime_kpa",
    "u1_volts",
    "u2_volts",
    "a1",
    "b2",
    "balance_kpa",
)
SEED = 1
DURATION_S = 5.0  # 137 samples: the first divergence before the fix came at sample 0, the FLOAT32 one at 109


def _rows(setup) -> dict[str, np.ndarray]:
    rows: list[dict] = []
    setup.runner.on_sample = lambda r: rows.append(dict(r))
    assert setup.runner.run().ok
    return {c: np.array([float(r.get(c, math.nan)) for r in rows]) for c in COLUMNS} | {
        "state": np.array([r["supervisor_state"] for r in rows])
    }


def _twin_time_s(port: int) -> float:
    c = ModbusTcpClient("127.0.0.1", port=port, timeout=2)
    assert c.connect()
    try:
        rr = c.read_holding_registers(REG_TIME, count=2, device_id=1)
        assert not rr.isError(), rr
        return registers_to_floats(rr.registers)[0]
    finally:
        c.close()


def test_a_lockstep_run_over_loopback_is_the_in_process_run_bit_for_bit(patient_config):
    """The default self-tuner on the lip seal, square +-2.5 mm, 5 s, the same seed: every sample equal."""
    kw = dict(controller="self-tuning", cylinder="lip-seal", reference="square:2.5@0.25", duration_s=DURATION_S)
    local = _rows(prepare_run(backend="sim", seed=SEED, clock=FakeClock(), config=patient_config, **kw))
    srv = ServerProcess("--lockstep", "--cylinder", "lip-seal", "--seed", str(SEED))
    try:
        # the protocol real, the clock fake: lockstep's physics does not depend on the pace, and the patient
        # per-request timeout keeps a stall of this VM from turning a sample into an I/O miss
        remote = _rows(prepare_run(backend=srv.url, arm=True, clock=FakeClock(), config=patient_config, **kw))
        twin_time = _twin_time_s(srv.port)
    finally:
        srv.stop()
    n = int(round(DURATION_S / LIP_SEAL.sample_time))
    assert len(local["position_mm"]) == len(remote["position_mm"]) == n
    assert set(remote["state"]) == {"ok"}
    for c in COLUMNS:
        assert np.array_equal(local[c], remote[c], equal_nan=True), (
            c,
            int(np.argmax(local[c] != remote[c])),
        )
    # one twin step per sample after the first: the activation's and the end's safe writes moved no time; the
    # read of the twin time is a second client, which first lets the settle (SETTLE_S) pass between clients
    settle = int(round(SETTLE_S / LIP_SEAL.sample_time))
    assert twin_time == pytest.approx((n - 1 + settle) * LIP_SEAL.sample_time, rel=1e-6)
