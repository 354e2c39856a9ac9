"""What the one closed loop costs: `run_closed_loop` (the runtime's `Runner` with a `TwinBackend`,
a `FakeClock` and no supervisor) against a bare loop doing only read -> controller -> clip ->
valve map -> twin step, in one process.

The same 20 s run (the default self-tuner, +-2.5 mm square wave at mid-stroke on the Airpel
preset) through both; prints microseconds per sample and the ratio, and checks that the two give
the same commands bit for bit.  Printed, not asserted.

    .venv/bin/python benchmarks/closed_loop.py [--repeat N]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from pneutune.control import SelfTuningController, ValveMap
from pneutune.reference import Reference
from pneutune.rig import AIRPEL, Rig
from pneutune.simulation import run_closed_loop

DURATION_S = 20.0


def _setup():
    params = AIRPEL
    rig = Rig(params, seed=0)
    y0 = params.mid_stroke_mm
    rig.reset(position_mm=y0)
    vm = ValveMap.for_rig(params)
    ctrl = SelfTuningController(sample_time_s=params.sample_time, limits_kpa=vm.limits_kpa)
    ref = Reference("square", 2.5, 0.25)
    return rig, vm, ctrl, (lambda t: y0 + ref(t))


def bare_loop() -> tuple[float, np.ndarray]:
    """The minimum a closed loop must do per sample; (seconds, commands)."""
    rig, vm, ctrl, ref = _setup()
    ts = rig.params.sample_time
    n = round(DURATION_S / ts)
    u_log = np.empty(n)
    t0 = time.perf_counter()
    for k in range(n):
        u = vm.clip(ctrl.step(ref(k * ts), rig.last_measurement.position_mm))
        u_log[k] = u
        rig.step(*vm.volts(u))
    return time.perf_counter() - t0, u_log


def one_loop() -> tuple[float, np.ndarray]:
    """`run_closed_loop`; (seconds, commands)."""
    rig, vm, ctrl, ref = _setup()
    t0 = time.perf_counter()
    tr = run_closed_loop(rig, ctrl, vm, ref, DURATION_S)
    return time.perf_counter() - t0, tr["u_prime_kpa"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="runs of each; the fastest counts (default 3)")
    args = ap.parse_args()
    bare_loop(), one_loop()  # compile / load the numba caches outside the timing
    bare = min((bare_loop() for _ in range(args.repeat)), key=lambda r: r[0])
    one = min((one_loop() for _ in range(args.repeat)), key=lambda r: r[0])
    n = len(one[1])
    same = np.array_equal(bare[1], one[1])
    print(f"{DURATION_S:g} s closed loop ({n} samples), default self-tuner on the Airpel twin")
    print(f"bare loop        : {bare[0] / n * 1e6:6.1f} us/sample")
    print(f"run_closed_loop  : {one[0] / n * 1e6:6.1f} us/sample   ratio {one[0] / bare[0]:.2f}x")
    print(f"same commands bit for bit: {same}")


if __name__ == "__main__":
    main()
