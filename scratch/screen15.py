"""+-15 mm only: seeds meeting the median / max goals over seed sets (nominal lip seal, default + fine JSON).

.venv/bin/python scratch/screen15.py FINE_JSON [SEEDS]
"""

import json
import sys

import numpy as np

sys.path.insert(0, "benchmarks")
from friction_comp import nominal_one

fine = json.loads(sys.argv[1])
sets = (sys.argv[2] if len(sys.argv) > 2 else "400-419;0-19;20-59").split(";")
out = []
for st in sets:
    a, _, b = st.partition("-")
    seeds = range(int(a), int(b) + 1)
    rows = [nominal_one("lip-seal", ("square", 15.0, 0.25), s, True, {}, fine) for s in seeds]
    med = np.array([r["steady_error_mm"] for r in rows])
    mx = np.array([r["steady_max_mm"] for r in rows])
    os_ = np.array([r["overshoot_pct"] for r in rows])
    out.append(
        f"{st}: med {np.sum(med <= 0.05)}/{len(med)} (mean {med.mean():.4f}) max {np.sum(mx <= 0.2)} "
        f"(worst {mx.max():.2f}) os {os_.max():.2f}"
    )
print(sys.argv[1], " | ".join(out))
