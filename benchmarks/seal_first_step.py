"""A sealed cylinder's first step from no knowledge (brief s37_b): how soon it arrives, printed; nothing asserted.

The default self-tuner (and the settings ``--str`` names over it) on the nominal lip seal, at rest at mid-stroke with
the chambers holding it, the reference held 1 s then a step of +10, -10, +5 or -5 mm, 5 s, per seed: the time after
the step to within 5 % of it and to within 0.1 mm (on the twin's true position; "-": not within the 4 s), the
first-step overshoot, stop contacts and soft-limit passages (`start_preview.first_seconds`' counts).  With
``--envelope N``: start_preview's envelope draws (seed 2121) the same way, and how many Airpel draws ran the same
samples as with ``cautious_seal_rate_mm_s`` 0 (the quarter slew).

    python benchmarks/seal_first_step.py --seeds 0-9 [--str '{"cautious_seal_rate_mm_s": 0}'] [--envelope 40]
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
from start_preview import SOFT_MM


def first_step(params, step_mm: float, seed: int, kw: dict) -> dict:
    """One start: arrival within 5 % and within 0.1 mm (s after the step; inf: not within the run), overshoot (%),
    stop contact, soft-limit passage, the true positions."""
    from pneutune.control import SelfTuningController, ValveMap
    from pneutune.experiments.runs import simulate_run
    from pneutune.metrics import STOP_BAND_MM
    from pneutune.reference import Reference

    vm = ValveMap.for_rig(params, choked=False)
    c = SelfTuningController(sample_time_s=params.sample_time, limits_kpa=vm.limits_kpa, **kw)
    tr = simulate_run(params, c, vm, Reference("step", step_mm), 5.0, seed=seed)
    y, t = np.asarray(tr.data["true_position_mm"]), np.asarray(tr.data["time_s"])
    target, after = params.mid_stroke_mm + step_mm, t >= 1.0

    def arrive(tol_mm: float) -> float:
        idx = np.nonzero(after & (np.abs(y - target) <= tol_mm))[0]
        return float(t[idx[0]] - 1.0) if len(idx) else math.inf

    return {
        "t5": arrive(0.05 * abs(step_mm)),
        "t01": arrive(0.1),
        "os": max(0.0, float(np.max(math.copysign(1.0, step_mm) * (y[after] - target)))) / abs(step_mm) * 100.0,
        "contact": bool(((y <= STOP_BAND_MM) | (y >= params.stroke_mm - STOP_BAND_MM)).any()),
        "soft": bool(((y < SOFT_MM) | (y > params.stroke_mm - SOFT_MM)).any()),
        "y": y,
    }


def _span(v: np.ndarray) -> str:
    f = v[np.isfinite(v)]
    text = f"{f.min():.2f}-{f.max():.2f} s" if len(f) else "-"
    return text + (f" ({np.isinf(v).sum()} not within 4 s)" if np.isinf(v).any() else "")


def seed_range(text: str) -> list[int]:
    """``--seeds``: ``0-9`` or ``0,1,2`` (a one-line error otherwise)."""
    try:
        if "-" in text:
            a, b = (int(s) for s in text.split("-"))
            return list(range(a, b + 1))
        return [int(s) for s in text.split(",")]
    except ValueError:
        msg = f"--seeds must be A-B or comma-separated whole numbers, got {text!r}"
        raise argparse.ArgumentTypeError(msg) from None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--seeds", type=seed_range, default=list(range(10)))
    ap.add_argument("--str", dest="kw", type=json.loads, default={}, help="settings over the default (JSON)")
    ap.add_argument("--envelope", type=int, default=0, help="start_preview's envelope draws (0: none)")
    args = ap.parse_args()

    from pneutune.rig import LIP_SEAL
    from pneutune.sweep.worker import infeasible_reason

    print(f"nominal lip seal, first step from no knowledge; settings: {json.dumps(args.kw)}")
    for step in (10.0, -10.0, 5.0, -5.0):
        rows = [first_step(LIP_SEAL, step, s, args.kw) for s in args.seeds]
        os_ = np.array([r["os"] for r in rows])
        print(
            f"  {step:+.0f} mm: within 5 % {_span(np.array([r['t5'] for r in rows]))}; within 0.1 mm "
            f"{_span(np.array([r['t01'] for r in rows]))}; overshoot median {np.median(os_):.1f} max {os_.max():.1f} %;"
            f" contacts {sum(r['contact'] for r in rows)}, soft-limit passages {sum(r['soft'] for r in rows)}"
        )
    if args.envelope:
        rows, same, airpels = [], 0, 0
        for d in sample_plants(args.envelope, 2121):
            p = params_of(d)
            if infeasible_reason(p) is not None:
                continue
            step = float(np.random.default_rng(d["seed"]).choice([-10.0, -5.0, 5.0, 10.0]))
            r = first_step(p, step, d["seed"], args.kw)
            rows.append(r)
            if d["cylinder"] == "airpel":
                airpels += 1
                old = first_step(p, step, d["seed"], {**args.kw, "cautious_seal_rate_mm_s": 0.0})
                same += bool(np.array_equal(r["y"], old["y"]))
        os_, t5 = np.array([r["os"] for r in rows]), np.array([r["t5"] for r in rows])
        print(
            f"envelope n={len(rows)}: stop contacts {sum(r['contact'] for r in rows)}, soft-limit passages "
            f"{sum(r['soft'] for r in rows)}, overshoot median {np.median(os_):.2f} %, p90 "
            f"{np.percentile(os_, 90):.2f} %, max {os_.max():.1f} %; within 5 %: median {np.median(t5):.2f} s, "
            f"{np.isinf(t5).sum()} not within 4 s;"
            f" Airpel draws the same samples as with the quarter slew: {same} of {airpels}"
        )


if __name__ == "__main__":
    main()
