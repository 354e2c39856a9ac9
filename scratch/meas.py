"""Squares' figures of the default from no knowledge with fine settings (nominal lip seal), per seed set.

.venv/bin/python scratch/meas.py FINE_JSON SEEDS(a-b,...)
"""

import json
import sys

import numpy as np

sys.path.insert(0, "benchmarks")
from friction_comp import nominal_one

fine = json.loads(sys.argv[1])
seeds = []
for part in sys.argv[2].split(","):
    a, _, b = part.partition("-")
    seeds += list(range(int(a), int(b or a) + 1))
cyl = sys.argv[3] if len(sys.argv) > 3 else "lip-seal"
for amp in (2.5, 5.0, 15.0):
    rows = [nominal_one(cyl, ("square", amp, 0.25), s, True, {}, fine) for s in seeds]
    os_ = np.array([r["overshoot_pct"] for r in rows])
    med = np.array([r["steady_error_mm"] for r in rows])
    mx = np.array([r["steady_max_mm"] for r in rows])
    ring = np.array([r["ringing_kpa"] for r in rows])
    du = np.array([r["hold_du_rms_kpa"] for r in rows])
    print(
        f"sq{amp:4}: os max {os_.max():.2f}%  median {med.min():.3f}-{med.max():.3f} (ok {np.sum(med <= 0.05)}/{len(seeds)})"
        f"  max {mx.min():.3f}-{mx.max():.3f} (ok {np.sum(mx <= 0.2)})  ring mean {ring.mean():.3f} max {ring.max():.2f}"
        f"  du mean {du.mean():.2f}"
    )
    if amp == 15.0:
        print("  med", " ".join(f"{s}:{v:.3f}" for s, v in zip(seeds, med) if v > 0.05))
        print("  max", " ".join(f"{s}:{v:.3f}" for s, v in zip(seeds, mx) if v > 0.2))
