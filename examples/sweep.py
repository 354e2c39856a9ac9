"""A small robustness study from Python: two controllers on six plants around the nominal Airpel.

The spec is the TOML of `pneutune sweep` as a dict (docs/sweeps.md), checked by `parse_spec`; each row is what a
sweep's worker computes from the spec and a (plant, controller) index (`run_one`: `pneutune.metrics` per run, the
hard / spec failure classes), here in this process.  `pneutune.sweep.engine.run_sweep(spec, OUT_DIR)` runs the
same rows on a process pool or a Dask cluster and writes the study's report.  Why P control fails:
its 61 % overshoot (Fig. 5) breaks the 25 % spec on every plant, and on the heavier loads its ring has not
died out at the end of a 2 s hold — the "limit cycle on every level" hard failure.

    python examples/sweep.py
"""

from pneutune.sweep.spec import parse_spec
from pneutune.sweep.worker import run_one

spec = {
    "sweep": {"runs": 4, "seed": 1, "duration_s": 8.0, "settle_s": 3.0, "map": ["mass_kg", "supply_kpa"]},
    "plant": {
        "cylinder": "airpel",
        "mass_kg": {"dist": "uniform", "low": 2.0, "high": 5.0},
        "supply_kpa": {"dist": "uniform", "low": 500.0, "high": 800.0},
    },
    "reference": {"default": "square:5@0.25"},
    "controllers": [{"name": "p"}, {"name": "self-tuning"}],
}
data = parse_spec(spec).data  # every key checked, as for a TOML file
rows = [run_one(data, plant, j) for plant in range(data["sweep"]["runs"]) for j in range(len(data["controllers"]))]
for label in ("p", "self-tuning"):
    mine = [r for r in rows if r["controller"] == label]
    hard = sum(r["hard_failure"] for r in mine)
    soft = sum(r["spec_failure"] for r in mine)
    worst = max(max(r["overshoot_up_pct"], r["overshoot_down_pct"]) for r in mine)
    print(
        f"{label:<12} hard failures {hard}/{len(mine)}, spec failures {soft}/{len(mine)}, worst overshoot {worst:.0f} %"
    )
for r in rows:
    if r["reasons"]:
        print(f"  {r['run_id']:<14} {r['mass_kg']:.1f} kg, {r['supply_kpa']:.0f} kPa: {r['reasons']}")
