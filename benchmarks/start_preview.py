"""Issue 21's figures: the first seconds from no knowledge and the tracking errors of the default before issue 21
(start and preview off), of the preview alone and of today's default (start and preview; and the settings
``--str`` names), printed; nothing asserted.

First seconds: a fresh twin at rest at mid-stroke (chambers holding it), the reference held 1 s then a
step of +-5 or +-10 mm, 5 s; counted on the twin's true position: stop contacts (within
`pneutune.metrics.STOP_BAND_MM` of a stop), passages of the soft limits (1 mm inside each stop), the
first step's overshoot (% of the step).  On the nominal Airpel and lip seal, and on a seeded sample of
issue 9's envelope (`benchmarks/envelope.py`'s draws; the step +-5 or +-10 mm drawn per plant).
Tracking, nominal Airpel, after 10 s of 20 s: sine 8 mm @ 0.5 Hz max error, 8 mm @ 0.1 Hz RMS, 5 mm @ 1 Hz max,
each over the twin's seeds `--tracking-seeds` (the worst printed, and the median): the default's seeds include 51
and 52, two on which the cautious start used to end late and the fast sine missed its goal (0.156, 0.150 mm).

    python benchmarks/start_preview.py --runs 40 --workers 2
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from envelope import params_of, sample_plants

#: The default before issue 21 (its start and preview off), printed beside today's default.
BEFORE = {"bumpless_start": False, "cautious_rate_mm_s": 0.0, "preview": False}
SOFT_MM = 1.0


def first_seconds(params, step_mm: float, seed: int, str_kwargs: dict) -> dict:
    """One start: stop contact, soft-limit passage, first-step overshoot (%); the step and its target (mm), the
    times (s) and true positions (mm) for a caller's own figures (`benchmarks/seal_first_step.py`'s arrivals)."""
    from pneutune.control import SelfTuningController, ValveMap
    from pneutune.experiments.runs import simulate_run
    from pneutune.metrics import STOP_BAND_MM
    from pneutune.reference import Reference

    vm = ValveMap.for_rig(params, choked=False)
    c = SelfTuningController(sample_time_s=params.sample_time, limits_kpa=vm.limits_kpa, **str_kwargs)
    tr = simulate_run(params, c, vm, Reference("step", step_mm), 5.0, seed=seed)
    y, t, y0 = tr["true_position_mm"], tr["time_s"], params.mid_stroke_mm
    s = math.copysign(1.0, step_mm)
    return {
        "contact": bool(((y <= STOP_BAND_MM) | (y >= params.stroke_mm - STOP_BAND_MM)).any()),
        "soft": bool(((y < SOFT_MM) | (y > params.stroke_mm - SOFT_MM)).any()),
        "overshoot_pct": max(0.0, float(np.max(s * (y[t >= 1.0] - y0 - step_mm)))) / abs(step_mm) * 100.0,
        "step_mm": step_mm,
        "target_mm": y0 + step_mm,
        "t": np.asarray(t),
        "y": np.asarray(y),
    }


def envelope_start(d: dict, str_kwargs: dict) -> dict | None:
    """One envelope draw's start (None: a plant no controller can hold)."""
    from pneutune.sweep.worker import infeasible_reason

    p = params_of(d)
    if infeasible_reason(p) is not None:
        return None
    rng = np.random.default_rng(d["seed"])
    step = float(rng.choice([-10.0, -5.0, 5.0, 10.0]))
    return first_seconds(p, step, d["seed"], str_kwargs)


#: The twin's seeds the tracking figures are taken over: seed 0 and four unseen ones, 51 and 52 among them (the
#: cautious start ended at 1.53 s on those before a crossing counted as a meeting; docs/control.md)
TRACKING_SEEDS = (0, 51, 52, 53, 54)


def tracking(str_kwargs: dict, seeds=TRACKING_SEEDS) -> dict:
    """Issue 21's tracking figures on the nominal Airpel after 10 s (mm): for each, (worst, median) over `seeds`."""
    from pneutune.control import SelfTuningController, ValveMap
    from pneutune.experiments.runs import simulate_run
    from pneutune.reference import Reference
    from pneutune.rig import AIRPEL

    out = {}
    vm = ValveMap.for_rig(AIRPEL, choked=False)
    for key, (amp, f, stat) in {
        "sine 8@0.5 max": (8.0, 0.5, "max"),
        "sine 8@0.1 RMS": (8.0, 0.1, "rms"),
        "sine 5@1 max": (5.0, 1.0, "max"),
    }.items():
        vals = []
        for seed in seeds:
            c = SelfTuningController(sample_time_s=AIRPEL.sample_time, limits_kpa=vm.limits_kpa, **str_kwargs)
            tr = simulate_run(AIRPEL, c, vm, Reference("sine", amp, f), 20.0, seed=seed)
            e = (tr["reference_mm"] - tr["true_position_mm"])[tr["time_s"] >= 10.0]
            vals.append(float(np.max(np.abs(e))) if stat == "max" else float(np.sqrt(np.mean(e * e))))
        out[key] = (max(vals), float(np.median(vals)))
    return out


def seed_list(text: str, option: str = "--tracking-seeds") -> tuple[int, ...]:
    """Seeds given as ``A-B`` (A to B inclusive) or comma-separated whole numbers, each >= 0; a one-line error
    naming `option` otherwise."""
    try:
        if "-" in text:
            a, b = (int(s) for s in text.split("-"))
            seeds = tuple(range(a, b + 1))
        else:
            seeds = tuple(int(s) for s in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{option} must be A-B or comma-separated whole numbers, got {text!r}"
        ) from None
    if not seeds or min(seeds) < 0:
        raise argparse.ArgumentTypeError(f"{option} must be >= 0, got {text!r}")
    return seeds


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--runs", type=int, default=40, help="envelope plants (one start each)")
    ap.add_argument("--seed", type=int, default=2121)
    ap.add_argument("--workers", type=int, default=-1, help="joblib processes (-1: all cores)")
    ap.add_argument("--str", dest="str_kwargs", type=json.loads, default={}, help="settings over the default (JSON)")
    ap.add_argument(
        "--tracking-seeds",
        type=seed_list,
        default=TRACKING_SEEDS,
        help="the twin's seeds of the tracking figures, A-B or comma-separated (worst and median printed)",
    )
    args = ap.parse_args()

    from joblib import Parallel, delayed

    from pneutune.rig import AIRPEL, LIP_SEAL

    variants = {
        "before issue 21": BEFORE,
        "the preview alone": {"bumpless_start": False, "cautious_rate_mm_s": 0.0},
        "default (issue 21: start and preview)": {},
    }
    if args.str_kwargs:
        variants["default + --str"] = args.str_kwargs
    draws = sample_plants(args.runs, args.seed)
    print(f"issue 21: first seconds and tracking; settings judged: {json.dumps(args.str_kwargs)}")
    print(
        "goals: nominal no stop / soft-limit, overshoot <= 15 %; envelope 0 / 0, overshoot median <= 10 %, p90 <= 25 %"
    )
    for name, kw in variants.items():
        print(f"\n{name}")
        for p in (AIRPEL, LIP_SEAL):
            cells = []
            for step in (5.0, -5.0, 10.0, -10.0):
                r = first_seconds(p, step, 0, kw)
                flag = ("stop " if r["contact"] else "") + ("soft " if r["soft"] else "")
                cells.append(f"{step:+.0f} mm: {flag}{r['overshoot_pct']:.0f} %")
            print(f"  nominal {p.name:<8s} " + "; ".join(cells))
        rows = [r for r in Parallel(n_jobs=args.workers)(delayed(envelope_start)(d, kw) for d in draws) if r]
        os_ = np.array([r["overshoot_pct"] for r in rows])
        print(
            f"  envelope n={len(rows)}: stop contacts {sum(r['contact'] for r in rows)}, soft-limit passages "
            f"{sum(r['soft'] for r in rows)}, overshoot median {np.median(os_):.1f} %, p90 "
            f"{np.percentile(os_, 90):.1f} %, max {os_.max():.0f} %"
        )
        tr = tracking(kw, args.tracking_seeds)
        goals = {"sine 8@0.5 max": 0.15, "sine 8@0.1 RMS": 0.02, "sine 5@1 max": 0.25}
        print(
            f"  tracking (Airpel, after 10 s; seeds {','.join(map(str, args.tracking_seeds))}: worst / median): "
            + "; ".join(f"{k} {w:.3f} / {m:.3f} mm (goal {goals[k]})" for k, (w, m) in tr.items())
        )


if __name__ == "__main__":
    main()
