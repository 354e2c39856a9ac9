"""Speed of the C twin against the numba twin, and of the FMU loop in FMPy against `pneutune simulate`.

1. The same 10 s closed-loop run (P control, Kp = 2.5, +-5 mm square wave, the paper's valve map) on
   `Rig(integrator="numba")` and `Rig(integrator="c")`: wall time, real-time factor, the ratio, and
   the largest difference of the true position (both paths are bit for bit equal). Also the bare
   integration (Rig.step alone with fixed voltages) on each.
2. 20 s of the default self-tuner on a +-10 mm square: the plant + controller FMUs in a co-simulation
   loop driven through FMPy's FMU2Slave (tests/fmu/_master.py) against `simulate_run` (what
   `pneutune simulate` runs). Printed, not asserted.

    .venv/bin/python benchmarks/fmu_speed.py [--preset airpel|lip-seal] [--repeat N]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from pneutune.control import PAPER_KP, ProportionalController
from pneutune.control.valves import ValveMap
from pneutune.reference import Reference, parse_reference
from pneutune.rig import AIRPEL, LIP_SEAL, Rig
from pneutune.simulation import run_closed_loop

QUIET = dict(position_noise_mm=0.0, pressure_noise_kpa=0.0, force_noise_n=0.0)


def closed_loop(params, integrator):
    rig = Rig(params, seed=0, integrator=integrator)
    y0 = params.mid_stroke_mm
    rig.reset(y0)
    ref = Reference("square", 5.0, 0.25)
    ctrl = ProportionalController(PAPER_KP, balance_kpa=rig.balance_kpa)
    t0 = time.perf_counter()
    tr = run_closed_loop(rig, ctrl, ValveMap.for_rig(params), lambda t: y0 + ref(t), 10.0)
    return time.perf_counter() - t0, tr


def bare_steps(params, integrator, n=2000):
    rig = Rig(params, seed=0, integrator=integrator)
    rig.reset(params.mid_stroke_mm)
    v1, v2 = ValveMap.for_rig(params).volts(params.nominal_balance_kpa)
    t0 = time.perf_counter()
    for k in range(n):
        rig.step(v1 + (0.05 if (k // 50) % 2 else -0.05), v2)
    return (time.perf_counter() - t0) / n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", choices=("airpel", "lip-seal"), default="airpel")
    ap.add_argument("--repeat", type=int, default=5, help="best of N timings")
    args = ap.parse_args()
    params = AIRPEL if args.preset == "airpel" else LIP_SEAL
    ts = params.sample_time

    for integ in ("numba", "c"):  # warm up (numba's compile or cache load, the C library's load)
        closed_loop(params, integ)
    times, traces = {}, {}
    for integ in ("numba", "c"):
        best = min(closed_loop(params, integ)[0] for _ in range(args.repeat))
        times[integ], traces[integ] = best, closed_loop(params, integ)[1]
    dx = np.abs(traces["numba"]["true_position_mm"] - traces["c"]["true_position_mm"]).max()
    print(f"preset {params.name}: 10 s closed loop (P, +-5 mm square), {params.substeps} RK4 sub-steps per sample")
    for integ in ("numba", "c"):
        print(f"  {integ:<6} twin : {times[integ] * 1e3:8.1f} ms  real-time factor {10.0 / times[integ]:7.0f}x")
    print(f"  C / numba speed   : {times['numba'] / times['c']:.2f}x   max |dx| {dx:.3g} mm")
    for integ in ("numba", "c"):
        per = min(bare_steps(params, integ) for _ in range(args.repeat))
        print(f"  Rig.step alone ({integ:<5}): {per * 1e6:6.1f} us per sample, real-time factor {ts / per:7.0f}x")

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "fmu"))
    from _master import cosimulate

    from pneutune.experiments.runs import make_controller, simulate_run
    from pneutune.fmu import export_fmu

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        plant = export_fmu("plant", tmp, cylinder=args.preset)
        ctrl_fmu = export_fmu("controller", tmp, cylinder=args.preset)
        build = time.perf_counter() - t0
        ref = parse_reference("square:10@0.25")
        y0 = params.mid_stroke_mm
        n = int(round(20.0 / ts))
        quiet = replace(params, **QUIET)
        t_py, t_fmu = [], []
        for _ in range(args.repeat):
            controller, _, vm = make_controller("self-tuning", args.preset)
            t0 = time.perf_counter()
            tr = simulate_run(quiet, controller, vm, ref, 20.0)
            t_py.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            co = cosimulate(plant, ctrl_fmu, lambda t: y0 + ref(t), n, ts, plant_start=QUIET)
            t_fmu.append(time.perf_counter() - t0)
        dx = np.abs(co["true_position_mm"] - tr["true_position_mm"]).max()
    print(f"20 s of the default self-tuner (+-10 mm square), noise off; FMUs built in {build:.1f} s")
    print(
        f"  pneutune simulate (simulate_run, numba twin + Python STR): {min(t_py) * 1e3:7.1f} ms "
        f"(real-time factor {20.0 / min(t_py):5.0f}x)"
    )
    print(
        f"  FMU loop in FMPy (plant + controller FMUs, FMU2Slave)    : {min(t_fmu) * 1e3:7.1f} ms "
        f"(real-time factor {20.0 / min(t_fmu):5.0f}x, incl. instantiation)"
    )
    print(f"  FMU / simulate time ratio: {min(t_fmu) / min(t_py):.2f}   max |dx| {dx:.3g} mm")


if __name__ == "__main__":
    main()
