"""Every controller of the table on the same plant and the same reference, side by side.

P control (the paper's Fig. 5), pole placement on the model identified under P control (Fig. 7), PID
tuned once from a commissioning fit, the paper's self-tuner and the default self-tuner: the numbers a
control engineer compares (`pneutune.metrics`: overshoot both ways, 10-90 % rise, steady error, RMS).

    python examples/compare_controllers.py
"""

from pneutune.control import ValveMap
from pneutune.experiments.runs import simulate_run
from pneutune.factory import CONTROLLERS, build_controller
from pneutune.metrics import compute_metrics
from pneutune.reference import parse_reference
from pneutune.rig import AIRPEL as plant

reference = parse_reference("square:5@0.25")
vm = ValveMap.for_rig(plant, choked=False)
names = ["p", "pole-placement", "pid", "self-tuning-paper", "self-tuning"]
print(f"{'controller':<18} {'overshoot up/down (%)':>22} {'rise (s)':>9} {'steady (mm)':>12} {'RMS (mm)':>9}")
for name in names:
    trace = simulate_run(plant, build_controller(name, plant, vm), vm, reference, duration_s=12.0)
    m = compute_metrics(trace, settle_s=4.0, stroke_mm=plant.stroke_mm)
    print(
        f"{name:<18} {m['overshoot_up_pct']:>10.1f} / {m['overshoot_down_pct']:<9.1f} {m['rise_time_s']:>9.3f} "
        f"{m['steady_error_mm']:>12.4f} {m['rms_error_mm']:>9.2f}"
    )
print(f"({len(CONTROLLERS)} names in the table: {', '.join(CONTROLLERS)})")
