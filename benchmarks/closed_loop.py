"""What the one closed loop costs: `run_closed_loop` (the runtime's `Runner` with a `TwinBackend`,
a `FakeClock` and no supervisor) against a bare loop doing only read -> controller -> clip ->
valve map -> twin step, and the whole loop in C (`run_closed_loop(..., impl="c")`, issue 27), in one process.

The same 20 s run (the default self-tuner, +-2.5 mm square wave at mid-stroke on the Airpel
preset) through each: the bare loop and the Python loop on the numba twin with the Python self-tuner, the
Python loop on the C twin with the C self-tuner (`CSelfTuningController`), and the C loop (the same parts, one
C call: its time includes evaluating the reference and drawing the noise in Python). Prints microseconds per
sample and the real-time factor (simulated seconds per second), by wall clock and by this process's CPU time
(the machine is shared: CPU time is what one core pays, the wall clock also what other jobs take), and checks
that the C loop gives the Python loop's trace on the same parts bit for bit.  Goals (issue 27): real-time factor
of the C loop >= 2000x on one core, and >= 2x the Python loop over the same C twin and C controller.  Printed,
not asserted.

    .venv/bin/python benchmarks/closed_loop.py [--repeat N]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from pneutune.control import SelfTuningController, ValveMap
from pneutune.embedded import CSelfTuningController
from pneutune.experiments.runs import OffsetReference
from pneutune.reference import Reference
from pneutune.rig import AIRPEL, Rig
from pneutune.simulation import TRACE_COLUMNS, run_closed_loop

DURATION_S = 20.0
GOAL_RTF = 2000.0
GOAL_RATIO = 2.0


def _setup(c_parts: bool = False):
    params = AIRPEL
    rig = Rig(params, seed=0, integrator="c" if c_parts else "numba")
    y0 = params.mid_stroke_mm
    rig.reset(position_mm=y0)
    vm = ValveMap.for_rig(params)
    cls = CSelfTuningController if c_parts else SelfTuningController
    ctrl = cls(sample_time_s=params.sample_time, limits_kpa=vm.limits_kpa)
    # the reference as simulate_run hands it to the loop (the C loop evaluates it at once: Reference.values)
    return rig, vm, ctrl, OffsetReference(y0, Reference("square", 2.5, 0.25))


def bare_loop():
    """The minimum a closed loop must do per sample in Python; (wall s, cpu s, commands)."""
    rig, vm, ctrl, ref = _setup()
    ts = rig.params.sample_time
    n = round(DURATION_S / ts)
    u_log = np.empty(n)
    t0, c0 = time.perf_counter(), time.process_time()
    for k in range(n):
        u = vm.clip(ctrl.step(ref(k * ts), rig.last_measurement.position_mm))
        u_log[k] = u
        rig.step(*vm.volts(u))
    return time.perf_counter() - t0, time.process_time() - c0, u_log


def one_loop(c_parts: bool = False, impl: str = "python"):
    """`run_closed_loop`; (wall s, cpu s, trace)."""
    rig, vm, ctrl, ref = _setup(c_parts)
    t0, c0 = time.perf_counter(), time.process_time()
    tr = run_closed_loop(rig, ctrl, vm, ref, DURATION_S, impl=impl)
    return time.perf_counter() - t0, time.process_time() - c0, tr


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="runs of each; the fastest counts (default 5)")
    args = ap.parse_args()
    cases = {
        "bare loop (numba twin, Python STR)": bare_loop,
        "run_closed_loop (numba twin, Python STR)": lambda: one_loop(),
        "run_closed_loop (C twin, C STR)": lambda: one_loop(c_parts=True),
        "run_closed_loop impl='c' (whole loop in C)": lambda: one_loop(c_parts=True, impl="c"),
    }
    for fn in cases.values():
        fn()  # compile / load the numba caches and the C libraries outside the timing
    best = {}
    for name, fn in cases.items():
        runs = [fn() for _ in range(args.repeat)]
        best[name] = (min(r[0] for r in runs), min(r[1] for r in runs), runs[0][2])
    n = len(best["run_closed_loop impl='c' (whole loop in C)"][2])
    print(f"{DURATION_S:g} s closed loop ({n} samples), default self-tuner on the Airpel twin, best of {args.repeat}")
    print(f"{'':<44} {'wall us/sample':>14} {'RTF':>7}   {'cpu us/sample':>13} {'RTF':>7}")
    for name, (wall, cpu, _) in best.items():
        us_wall, us_cpu = wall / n * 1e6, cpu / n * 1e6
        print(f"{name:<44} {us_wall:14.1f} {DURATION_S / wall:6.0f}x   {us_cpu:13.1f} {DURATION_S / cpu:6.0f}x")
    bare, one = best["bare loop (numba twin, Python STR)"], best["run_closed_loop (numba twin, Python STR)"]
    py_c, c = best["run_closed_loop (C twin, C STR)"], best["run_closed_loop impl='c' (whole loop in C)"]
    print(f"run_closed_loop / bare loop (numba)          {one[0] / bare[0]:6.2f}x (wall)")
    print(
        f"C loop real-time factor                      {DURATION_S / c[1]:6.0f}x cpu, {DURATION_S / c[0]:.0f}x wall"
        f"   goal >= {GOAL_RTF:.0f}x"
    )
    print(
        f"C loop / Python loop on the same C parts     {py_c[1] / c[1]:6.2f}x cpu, {py_c[0] / c[0]:.2f}x wall"
        f"   goal >= {GOAL_RATIO:g}x"
    )
    same = all(np.array_equal(py_c[2][col], c[2][col], equal_nan=True) for col in TRACE_COLUMNS)
    print(f"C loop = Python loop on the C parts, every trace column bit for bit: {same}")
    same_bare = np.array_equal(bare[2], one[2]["u_prime_kpa"])
    # (the bare loop calls no start or preview: the default self-tuner's commands differ from the loop's, issue 21)
    print(f"bare loop = run_closed_loop (numba), commands bit for bit: {same_bare}")


if __name__ == "__main__":
    main()
