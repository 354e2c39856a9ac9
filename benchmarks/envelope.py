"""Issue 9's envelope study of the default self-tuner: failure rates over a seeded random sample, printed.

The envelope (issue 9, "Acceptance"): both cylinders, load 1-11 kg, supply 4-8 bar, regulator
conductance x0.5-x2 (log-uniform, times the preset's), LVDT noise x0-x3 (times the preset's),
sample time 20-50 ms (RK4 sub-steps kept at ~0.5 ms); square wave at 0.25 Hz about mid-stroke,
+-5 mm (the lip seal +-5 or +-15 mm, one of them per run), 30 s, metrics after 10 s
(`pneutune.metrics.compute_metrics`, `classify` with `pneutune.metrics.SPECS`).  Each plant is run
twice: without delay, and with one extra sample of transport delay that the default is told
(`delay_samples=1`).  Goals: no hard failure and <= 20 % spec failures without delay; <= 5 % hard
failures with the delay told.  Also printed: the nominal Airpel's rise-time ratio, the 10-90 %
rise of a +-2.5 mm square wave's upward 5 mm steps over `rise_time_bound_s(step_mm=5)` (goal <= 2).

A plain seeded loop over `simulate_run` (joblib processes), so it does not depend on the sweep
engine's file formats.

    python benchmarks/envelope.py --runs 100 --workers 2
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections import defaultdict
from dataclasses import replace

import numpy as np

SUBSTEP_S = 0.0005  #: RK4 sub-step kept near the preset's 0.5 ms when the sample time changes


def sample_plants(n: int, seed: int) -> list[dict]:
    """`n` plants drawn from the envelope (a dict of the draw per plant)."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        cyl = ["airpel", "lip-seal"][int(rng.integers(2))]
        out.append(
            {
                "i": i,
                "cylinder": cyl,
                "mass_kg": float(rng.uniform(1.0, 11.0)),
                "supply_kpa": float(rng.uniform(400.0, 800.0)),
                "conductance_x": float(math.exp(rng.uniform(math.log(0.5), math.log(2.0)))),
                "noise_x": float(rng.uniform(0.0, 3.0)),
                "sample_time": float(rng.uniform(0.020, 0.050)),
                "amplitude_mm": 5.0 if cyl == "airpel" else float([5.0, 15.0][int(rng.integers(2))]),
                "seed": int(rng.integers(2**31)),
            }
        )
    return out


def params_of(d: dict):
    """The `RigParams` of one draw."""
    from pneutune.rig import preset

    base = preset(d["cylinder"])
    ts = d["sample_time"]
    return replace(
        base,
        mass_kg=d["mass_kg"],
        supply_kpa=d["supply_kpa"],
        sonic_conductance_dm3_s_bar=base.sonic_conductance_dm3_s_bar * d["conductance_x"],
        position_noise_mm=base.position_noise_mm * d["noise_x"],
        sample_time=ts,
        substeps=max(1, int(round(ts / SUBSTEP_S))),
    )


def run_one(
    d: dict, delay: int, duration_s: float = 30.0, settle_s: float = 10.0, str_kwargs: dict | None = None
) -> dict:
    """One run of the default self-tuner (plus `str_kwargs`) on draw `d` with `delay` extra samples (told)."""
    from pneutune.control import SelfTuningController, ValveMap
    from pneutune.experiments.runs import simulate_run
    from pneutune.metrics import SPECS, classify, compute_metrics
    from pneutune.reference import Reference
    from pneutune.sweep.worker import infeasible_reason

    p = params_of(d)
    why = infeasible_reason(p)
    if why is not None:  # no controller can hold this plant: listed, not counted (as pneutune sweep does)
        return {
            **d,
            "delay": delay,
            "hard": False,
            "spec": False,
            "reasons": why,
            "infeasible": True,
            "rms_error_mm": math.nan,
            "overshoot_pct": math.nan,
            "steady_error_mm": math.nan,
        }
    vm = ValveMap.for_rig(p, choked=False)
    ctrl = SelfTuningController(
        sample_time_s=p.sample_time, limits_kpa=vm.limits_kpa, delay_samples=delay, **(str_kwargs or {})
    )
    try:
        tr = simulate_run(
            p, ctrl, vm, Reference("square", d["amplitude_mm"], 0.25), duration_s, seed=d["seed"], delay_samples=delay
        )
        m = compute_metrics(tr, settle_s=settle_s, stroke_mm=p.stroke_mm, true_balance_kpa=p.nominal_balance_kpa)
        hard, spec, reasons = classify(m, SPECS[d["cylinder"]])
    except Exception as exc:  # noqa: BLE001 - a crash is a hard failure, and says why
        m, hard, spec, reasons = {}, True, True, [f"error: {type(exc).__name__}: {exc}"]
    return {
        **d,
        "delay": delay,
        "hard": hard,
        "spec": spec,
        "reasons": "; ".join(reasons),
        "infeasible": False,
        "rms_error_mm": m.get("rms_error_mm", math.nan),
        "overshoot_pct": max(m.get("overshoot_up_pct", math.nan), m.get("overshoot_down_pct", math.nan)),
        "steady_error_mm": m.get("steady_error_mm", math.nan),
    }


def nominal_rise_ratio() -> tuple[float, float, float]:
    """(ratio, rise s, bound s): the default on the nominal Airpel, +-2.5 mm, over the 5 mm minimum-time bound."""
    from pneutune.control import SelfTuningController, ValveMap
    from pneutune.experiments.minimum_time import rise_time_bound_s
    from pneutune.experiments.runs import simulate_run
    from pneutune.metrics import compute_metrics
    from pneutune.reference import Reference
    from pneutune.rig import preset

    p = preset("airpel")
    vm = ValveMap.for_rig(p, choked=False)
    ctrl = SelfTuningController(sample_time_s=p.sample_time, limits_kpa=vm.limits_kpa)
    tr = simulate_run(p, ctrl, vm, Reference("square", 2.5, 0.25), 30.0, seed=0)
    rise = compute_metrics(tr, settle_s=10.0, stroke_mm=p.stroke_mm)["rise_time_up_s"]
    bound = rise_time_bound_s(p, step_mm=5.0, direction="up")
    return rise / bound, rise, bound


def _describe(r: dict) -> str:
    return (
        f"#{r['i']:<3d} {r['cylinder']:<8s} {r['mass_kg']:5.1f} kg {r['supply_kpa']:4.0f} kPa "
        f"C x{r['conductance_x']:.2f} noise x{r['noise_x']:.1f} Ts {r['sample_time'] * 1e3:4.1f} ms "
        f"±{r['amplitude_mm']:g} mm delay {r['delay']}: RMS {r['rms_error_mm']:.2f} mm, OS "
        f"{r['overshoot_pct']:.0f} %, steady {r['steady_error_mm']:.3f} mm — {r['reasons'] or 'ok'}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--runs", type=int, default=100, help="plants drawn from the envelope (each run twice)")
    ap.add_argument("--seed", type=int, default=2024)
    ap.add_argument("--workers", type=int, default=-1, help="joblib processes (-1: all cores)")
    ap.add_argument("--worst", type=int, default=8, help="worst cases listed per delay")
    ap.add_argument(
        "--str",
        dest="str_kwargs",
        type=json.loads,
        default={},
        help="extra SelfTuningController arguments as JSON, e.g. '{\"damping\": 1.0}' (a variant to judge)",
    )
    ap.add_argument("--delays", default="0,1", help="extra delays told, comma-separated (default both: 0,1)")
    args = ap.parse_args()
    delays = tuple(int(x) for x in args.delays.split(","))

    from joblib import Parallel, delayed

    draws = sample_plants(args.runs, args.seed)
    t0 = time.perf_counter()
    rows = Parallel(n_jobs=args.workers)(
        delayed(run_one)(d, delay, str_kwargs=args.str_kwargs) for delay in delays for d in draws
    )
    wall = time.perf_counter() - t0
    print(
        f"envelope of issue 9: {args.runs} plants (seed {args.seed}) x delays told {list(delays)}, 30 s each, "
        f"{wall:.1f} s wall"
    )
    goals = defaultdict(str, {0: "goal: 0 % hard, <= 20 % spec", 1: "goal: <= 5 % hard"})
    for delay in delays:
        sub = [r for r in rows if r["delay"] == delay and not r["infeasible"]]
        n_inf = sum(1 for r in rows if r["delay"] == delay and r["infeasible"])
        print(
            f"\ndelay {delay} ({'told' if delay else 'none'}) — {goals[delay]}"
            + (f"; {n_inf} infeasible plants left out" if n_inf else "")
        )
        by = defaultdict(list)
        for r in sub:
            by[r["cylinder"]].append(r)
        by["all"] = sub
        for cyl in ("airpel", "lip-seal", "all"):
            rs = by[cyl]
            if not rs:
                continue
            h = sum(r["hard"] for r in rs)
            s = sum(r["spec"] for r in rs)
            print(
                f"  {cyl:<8s} n={len(rs):<4d} hard failures {h:3d} ({100 * h / len(rs):5.1f} %)   "
                f"spec failures {s:3d} ({100 * s / len(rs):5.1f} %)"
            )
        worst = sorted(
            sub,
            key=lambda r: (
                not r["hard"],
                not r["spec"],
                -(r["overshoot_pct"] if math.isfinite(r["overshoot_pct"]) else 1e9),
            ),
        )
        worst = [r for r in worst if r["spec"]][: args.worst]
        if worst:
            print("  worst cases:")
            for r in worst:
                print("   ", _describe(r))
    ratio, rise, bound = nominal_rise_ratio()
    print(
        f"\nnominal Airpel rise-time ratio: {ratio:.2f} (median upward 10-90 % rise {rise * 1e3:.1f} ms over the "
        f"minimum-time bound {bound * 1e3:.1f} ms, 5 mm step within the valve-map span; goal <= 2)"
    )


if __name__ == "__main__":
    main()
