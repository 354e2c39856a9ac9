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
from envelope import sample_plants
from start_preview import envelope_start, first_seconds, seed_list


def first_step(params, step_mm: float, seed: int, kw: dict) -> dict:
    """One start (`start_preview.first_seconds`) with its arrivals: within 5 % and within 0.1 mm (s after the
    step; inf: not within the run)."""
    return _arrivals(first_seconds(params, step_mm, seed, kw))


def _arrivals(r: dict) -> dict:
    """`r` (a `first_seconds` row) with "t5" and "t01": the first time after the step (s) within 5 % of it and
    within 0.1 mm of its target (inf: never)."""
    t, y = r["t"], r["y"]
    after = t >= 1.0

    def arrive(tol_mm: float) -> float:
        idx = np.nonzero(after & (np.abs(y - r["target_mm"]) <= tol_mm))[0]
        return float(t[idx[0]] - 1.0) if len(idx) else math.inf

    return {**r, "t5": arrive(0.05 * abs(r["step_mm"])), "t01": arrive(0.1)}


def _span(v: np.ndarray) -> str:
    f = v[np.isfinite(v)]
    text = f"{f.min():.2f}-{f.max():.2f} s" if len(f) else "-"
    return text + (f" ({np.isinf(v).sum()} not within 4 s)" if np.isinf(v).any() else "")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--seeds", type=lambda text: seed_list(text, "--seeds"), default=tuple(range(10)))
    ap.add_argument("--str", dest="kw", type=json.loads, default={}, help="settings over the default (JSON)")
    ap.add_argument("--envelope", type=int, default=0, help="start_preview's envelope draws (0: none)")
    args = ap.parse_args()

    from pneutune.rig import LIP_SEAL

    print(f"nominal lip seal, first step from no knowledge; settings: {json.dumps(args.kw)}")
    for step in (10.0, -10.0, 5.0, -5.0):
        rows = [first_step(LIP_SEAL, step, s, args.kw) for s in args.seeds]
        os_ = np.array([r["overshoot_pct"] for r in rows])
        print(
            f"  {step:+.0f} mm: within 5 % {_span(np.array([r['t5'] for r in rows]))}; within 0.1 mm "
            f"{_span(np.array([r['t01'] for r in rows]))}; overshoot median {np.median(os_):.1f} max {os_.max():.1f} %;"
            f" contacts {sum(r['contact'] for r in rows)}, soft-limit passages {sum(r['soft'] for r in rows)}"
        )
    if args.envelope:
        rows, same, airpels = [], 0, 0
        for d in sample_plants(args.envelope, 2121):
            start = envelope_start(d, args.kw)
            if start is None:
                continue
            rows.append(r := _arrivals(start))
            if d["cylinder"] == "airpel":
                airpels += 1
                old = envelope_start(d, {**args.kw, "cautious_seal_rate_mm_s": 0.0})
                same += bool(old is not None and np.array_equal(r["y"], old["y"]))
        os_, t5 = np.array([r["overshoot_pct"] for r in rows]), np.array([r["t5"] for r in rows])
        print(
            f"envelope n={len(rows)}: stop contacts {sum(r['contact'] for r in rows)}, soft-limit passages "
            f"{sum(r['soft'] for r in rows)}, overshoot median {np.median(os_):.2f} %, p90 "
            f"{np.percentile(os_, 90):.2f} %, max {os_.max():.1f} %; within 5 %: median {np.median(t5):.2f} s, "
            f"{np.isinf(t5).sum()} not within 4 s;"
            f" Airpel draws the same samples as with the quarter slew: {same} of {airpels}"
        )


if __name__ == "__main__":
    main()
