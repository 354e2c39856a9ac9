"""What if the load were 7 kg on a 5 bar supply?  One closed-loop run on the twin, in Python.

The same as ``pneutune simulate --mass-kg 7 --supply-kpa 500 --reference square:5@0.25 --duration 10``:
a plant is a preset with fields replaced (`dataclasses.replace`, as a sweep makes its plants), a controller
comes from the one table of names (`pneutune.factory.build_controller`), `simulate_run` closes the loop.

    python examples/simulate.py [OUT_DIR]      # prints the metrics, writes OUT_DIR/simulate.png
"""

import sys
from dataclasses import replace
from pathlib import Path

from pneutune.control import ValveMap
from pneutune.experiments.runs import plot_run, simulate_run
from pneutune.factory import build_controller
from pneutune.metrics import compute_metrics
from pneutune.reference import parse_reference
from pneutune.rig import AIRPEL

out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(".")
reference = parse_reference("square:5@0.25")  # +-5 mm about mid-stroke at 0.25 Hz, first edge at 1 s

for label, plant in (
    ("nominal 4.5 kg, 7 bar", AIRPEL),
    ("7 kg, 5 bar", replace(AIRPEL, mass_kg=7.0, supply_kpa=500.0)),
):
    vm = ValveMap.for_rig(plant, choked=False)  # eqs. (1)-(3); Peq in the choked range where there is one
    controller = build_controller("self-tuning", plant, vm)  # the default self-tuner: no plant knowledge
    trace = simulate_run(plant, controller, vm, reference, duration_s=10.0)
    m = compute_metrics(trace, settle_s=3.0, stroke_mm=plant.stroke_mm, true_balance_kpa=plant.nominal_balance_kpa)
    print(
        f"{label:<22} RMS error {m['rms_error_mm']:.2f} mm, overshoot {m['overshoot_up_pct']:.1f} % up / "
        f"{m['overshoot_down_pct']:.1f} % down, balance estimate {trace['balance_kpa'][-1]:.1f} kPa "
        f"(true {plant.nominal_balance_kpa:.1f}, {m['balance_error_pct']:+.2f} %)"
    )

png = plot_run(trace, out / "simulate.png", "self-tuning, 7 kg on 5 bar, square:5@0.25")
print(f"wrote {png}")
