"""Issue 22's sines on the nominal lip seal: where the error lies, and the floor the twin's stick-slip sets.

1. The error by the reference's phase (20 bins, after 10 s; the reversals at 0.25 and 0.75), seed 0: today's
   default, a session's prior (half of it, the default with one), and the prior with the tracking settings
   (``friction_tracking_fraction`` 1.0, ``friction_lead_samples`` 1.0).
2. The floor (`pneutune.experiments.tracking_floor`): the twin's own friction fed forward (seeds given), a
   staircase of breakaway pulses from `stick_slip_floor`'s table (slow sine; on the true stick state, and on the
   LVDT's with 2-4 readings at rest and 0-1 samples waited after a pulse, seeds given), and issue 22's goals as
   ratios.

    python benchmarks/tracking_floor.py
    python benchmarks/tracking_floor.py --seeds 0,1,2,3,4
"""

from __future__ import annotations

import argparse

import numpy as np

TRACKING = {"friction_tracking_fraction": 1.0, "friction_lead_samples": 1.0}
SINES = ((8.0, 0.1), (30.0, 0.5))
GOALS = {(8.0, 0.1): ("rms", 0.3), (30.0, 0.5): ("max", 2.0)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--seeds", default="0,1,2", help="noise seeds of the oracle feed-forward")
    args = ap.parse_args()
    from pneutune.control import SelfTuningController, ValveMap
    from pneutune.experiments.runs import simulate_run
    from pneutune.experiments.stick_slip import stick_slip_floor
    from pneutune.experiments.tracking_floor import (
        error_by_phase,
        oracle_feedforward_tracking,
        pulse_staircase_tracking,
        ratio_to_floor,
    )
    from pneutune.reference import Reference
    from pneutune.rig import preset

    p = preset("lip-seal")
    vm = ValveMap.for_rig(p, choked=False)
    prior = {"friction_coulomb_n": (6.7, 6.7), "friction_area_mm2": p.area_cap_mm2}
    modes = {"default": {}, "prior": prior, "prior+tracking": {**prior, **TRACKING}}
    print("1. error y - r by the reference's phase, seed 0 (RMS / mean per bin, mm)")
    for amp, f in SINES:
        for name, kw in modes.items():
            c = SelfTuningController(sample_time_s=p.sample_time, limits_kpa=vm.limits_kpa, **kw)
            tr = simulate_run(p, c, vm, Reference("sine", amp, f), 30.0, seed=0)
            ph, rms, mean = error_by_phase(tr, f)
            cells = " ".join(f"{a:.2f}:{r:.2f}/{m:+.2f}" for a, r, m in zip(ph, rms, mean, strict=True))
            print(f"  sine {amp:g} mm @ {f:g} Hz {name:15s} {cells}")
    seeds = [int(s) for s in args.seeds.split(",")]
    print("2. the floor")
    floor = stick_slip_floor(p)
    for amp, f in SINES:
        kind, goal = GOALS[amp, f]
        ff = [oracle_feedforward_tracking(p, amp, f, seed=s) for s in seeds]
        vals = [t.rms_error_mm if kind == "rms" else t.max_error_mm for t in ff]
        print(
            f"  sine {amp:g} mm @ {f:g} Hz, the twin's friction fed forward, {kind} "
            + "/".join(f"{v:.3f}" for v in vals)
            + f" mm (goal {goal:g}: {ratio_to_floor(goal, float(np.min(vals))):.2f} x the best)"
        )
        if (amp, f) == (8.0, 0.1):
            for lead in (4, 6):
                st = pulse_staircase_tracking(p, floor, amp, f, lead_samples=lead)
                print(
                    f"  sine {amp:g} mm @ {f:g} Hz, pulse staircase (lead {lead} samples), rms {st.rms_error_mm:.3f}"
                    f" max {st.max_error_mm:.3f} mm (goal {goal:g}: {ratio_to_floor(goal, st.rms_error_mm):.2f} x)"
                )
            for rest, wait in ((2, 0), (2, 1), (3, 1), (4, 1)):  # the stick state from the LVDT (issue 22)
                sens = [
                    pulse_staircase_tracking(
                        p, floor, amp, f, stick_from="sensor", seed=s, rest_readings=rest, wait_samples=wait
                    )
                    for s in seeds
                ]
                print(
                    f"  sine {amp:g} mm @ {f:g} Hz, pulse staircase on the LVDT's stick state ({rest} readings, "
                    f"wait {wait}), rms " + "/".join(f"{t.rms_error_mm:.3f}" for t in sens) + " mm, pulses on a "
                    "sliding load " + "/".join(str(t.sliding_pulses) for t in sens)
                )


if __name__ == "__main__":
    main()
