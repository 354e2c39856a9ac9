"""Why the default misses issue 21's trapezoidal-move goals: the move figures and what the load does after
the profile ends, printed; nothing asserted.

Nominal Airpel, a fresh twin at rest at mid-stroke, moves of 10 mm (100 mm/s, 2000 mm/s^2, the first one
-5 mm) with 1.5 s of dwell, 22 s; the moves starting after 10 s are judged (`pneutune.metrics.move_results`):
the error during the move, the overshoot, the settling into +-0.02 mm held 0.1 s (goals 0.2 mm, 0.05 mm,
0.25 s after the profile's end).  Per move also: the sag, how far the load falls back towards where it came
from within 0.5 s after the profile's end (on the twin's true position), and the identified b2.  Last, the lag
of the effective pressure p1 - p2 / 1.1 (eqs. 1-3: what the command u' asks for at rest) behind u' over the
moves: the samples of delay at which their cross-correlation of first differences peaks, and the part of a
command change that reaches the chambers within one sample.

    python benchmarks/move_diagnosis.py [--str '{"preview_max_accel_mm_s2": 3000}'] [--seed 0]
        [--mass-kg 9] [--sample-time-s 0.025]   (another plant: the Airpel changed, as move_inverse.py)
        [--position-noise-mm 0]   (the LVDT's noise std; the Airpel's 0.01 mm by default)
        [--pressure-noise-kpa 0]   (the pressure transducers' noise std; the Airpel's 0.1 kPa by default)

Also printed: how many of the moves meet each goal, the settling judged on the measured position (the
LVDT's reading, as a rig would judge it) beside the true one `pneutune.metrics` uses on the twin, and the hold's
spread: the std of the true position about the target from `HOLD_FROM_SAMPLES` after the profile's end to the
next move, the mean over the moves (the hold's wander, apart from the landing).
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace

import numpy as np

DWELL_S = 1.5
SETTLE_S = 10.0
#: The hold's spread is taken from this many samples after the profile's end (past the landing's 2-6 samples).
HOLD_FROM_SAMPLES = 15


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--str", dest="str_kwargs", type=json.loads, default={}, help="settings over the default (JSON)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--mass-kg", type=float, default=None, help="load mass (default the Airpel's 4.5 kg)")
    ap.add_argument("--sample-time-s", type=float, default=None, help="sample interval (default the Airpel's)")
    ap.add_argument("--position-noise-mm", type=float, default=None, help="LVDT noise std (default the Airpel's)")
    ap.add_argument(
        "--pressure-noise-kpa", type=float, default=None, help="pressure transducers' noise std (default the Airpel's)"
    )
    args = ap.parse_args()

    from pneutune.control import SelfTuningController, ValveMap
    from pneutune.experiments.runs import simulate_run
    from pneutune.metrics import move_metrics, move_results
    from pneutune.reference import MotionProfile, TrapezoidalMove
    from pneutune.rig import AIRPEL

    p = AIRPEL
    if args.mass_kg is not None:
        p = replace(p, mass_kg=args.mass_kg)
    if args.sample_time_s is not None:
        p = replace(p, sample_time=args.sample_time_s)
    if args.position_noise_mm is not None:
        p = replace(p, position_noise_mm=args.position_noise_mm)
    if args.pressure_noise_kpa is not None:
        p = replace(p, pressure_noise_kpa=args.pressure_noise_kpa)
    vm = ValveMap.for_rig(p, choked=False)
    c = SelfTuningController(sample_time_s=p.sample_time, limits_kpa=vm.limits_kpa, **args.str_kwargs)
    moves = tuple(TrapezoidalMove(dist, 100.0, 2000.0) for dist in [-5.0] + [10.0, -10.0] * 6)
    tr = simulate_run(p, c, vm, MotionProfile(moves, dwell_s=DWELL_S), 22.0, seed=args.seed)
    d = tr.data
    t, y, b2 = d["time_s"], d["true_position_mm"], d["b2"]
    print(
        f"trapezoidal moves on the Airpel ({p.mass_kg:g} kg, Ts {p.sample_time:g} s, seed {args.seed}) after "
        f"{SETTLE_S:g} s; settings {json.dumps(args.str_kwargs)}"
    )
    m = move_metrics(tr, settle_s=SETTLE_S, sample_time_s=p.sample_time)
    print(
        f"  worst: error during {m['move_error_during_mm']:.3f} mm (goal 0.2), overshoot "
        f"{m['move_overshoot_mm']:.3f} mm (goal 0.05), settling {m['move_settling_time_s']:.3f} s "
        f"after the profile's end ({m['moves_completed']:.0f} of {m['moves']:.0f} completed)"
    )
    late = [r for r in move_results(tr, sample_time_s=p.sample_time) if r.move.t_start_s >= SETTLE_S]
    ok = [
        (r.error_max_mm <= 0.2, r.overshoot_mm <= 0.05, r.settling_time_s <= 0.25)  # NaN (never settled): False
        for r in late
    ]
    print(
        f"  moves meeting the goals: during {sum(o[0] for o in ok)}, overshoot {sum(o[1] for o in ok)}, settling "
        f"{sum(o[2] for o in ok)}, all three {sum(all(o) for o in ok)} of {len(ok)}"
    )
    spread = [float(np.std(y[r.move.k_end + HOLD_FROM_SAMPLES : r.move.k_hold_end] - r.move.to_mm)) for r in late]
    print(
        f"  the hold's spread (std of the true position about the target from {HOLD_FROM_SAMPLES} samples after the "
        f"end to the next move, mean of the moves): {float(np.mean(spread)):.4f} mm"
    )
    measured = {k: v for k, v in d.items() if k != "true_position_mm"}  # the metrics then judge the LVDT's reading
    mm = move_metrics(measured, settle_s=SETTLE_S, sample_time_s=p.sample_time)
    print(
        f"  on the measured position (LVDT noise {p.position_noise_mm:g} mm): settling "
        f"{mm['move_settling_time_s']:.3f} s ({mm['moves_completed']:.0f} of {mm['moves']:.0f} completed)"
    )
    for r in move_results(tr, sample_time_s=p.sample_time):
        mv = r.move
        if mv.t_start_s < SETTLE_S:
            continue
        sign = 1.0 if mv.size_mm > 0 else -1.0
        after = (t >= mv.t_end_s) & (t <= mv.t_end_s + 0.5)
        sag = float(np.max(sign * (mv.to_mm - y[after]))) if after.any() else float("nan")
        i_end = int(np.searchsorted(t, mv.t_end_s))
        print(
            f"  move at {mv.t_start_s:5.2f} s ({mv.size_mm:+.0f} mm): error during {r.error_max_mm:.3f} mm, overshoot "
            f"{r.overshoot_mm:.3f} mm, settled {r.settling_time_s:.2f} s after the end, sag after the end "
            f"{sag:.2f} mm, b2 {b2[min(i_end, len(b2) - 1)]:.4f}"
        )
    # the chambers behind the command: first differences, over the moves after SETTLE_S
    k = t >= SETTLE_S
    du = np.diff(d["u_prime_kpa"][k])
    dp = np.diff((d["p1_kpa"] - d["p2_kpa"] / 1.1)[k])
    xc = [float(np.dot(du[: len(du) - lag], dp[lag:])) for lag in range(4)]
    lag = int(np.argmax(xc))
    one = float(np.dot(du[:-1], dp[1:]) / np.dot(du[:-1], du[:-1]))
    print(
        f"  effective pressure behind u': correlation peaks {lag} sample(s) later; one sample later it carries "
        f"{one:.2f} of a command change (the model's B = b2 z^-(2+d) holds it a pure delay)"
    )


if __name__ == "__main__":
    main()
