"""The models of the feed-forward from the pneumatics (issue 21's trapezoid, `pneutune.control.move_feedforward`)
fitted by batch least squares on the default's closed-loop moves; printed, nothing asserted.

The run is `benchmarks/move_diagnosis.py`'s (nominal Airpel, +-10 mm moves at 100 mm/s and 2000 mm/s^2, 22 s,
seed 0), the samples after 10 s; measured pressures and position, the commands' set-points from eqs. (1)-(2) with
the valve map's Peq.  Printed:

1. **Each chamber one sample ahead**, p_i(t+1) - p_i(t), on regressors of the regulator (docs/rig.md: a lag into
   an ISO 6358 restriction, filling for e > 0 and exhausting for e < 0) and of the swept volume's compression:
   e+ = max(e, 0), e- = min(e, 0) with e = s(t) - p(t); ds = s(t) - s(t-1) (the pilot's lag); -(p + pa) dy over
   the sample and over the one before.  The residual RMS and largest residual (kPa) per structure.
2. **The load's second difference** y(t+1) - 2 y(t) + y(t-1) on the effective pressure pe = p1 - p2 / 1.1 at
   t-1, t, t+1 (less the balance): the weights over c = Ts^2 g / Bp (Newton with M = A1 Bp / g), beside
   pe linear between samples, (1, 4, 1) / 6; the residual RMS (mm; the LVDT's noise alone gives
   sqrt(6) x 0.01 = 0.024 mm).

    python benchmarks/move_pneumatics.py
"""

from __future__ import annotations

import numpy as np

SETTLE_S = 10.0


def main() -> None:
    from pneutune.control import SelfTuningController, ValveMap
    from pneutune.control.move_feedforward import ATMOSPHERE_KPA, GRAVITY_M_S2
    from pneutune.experiments.runs import simulate_run
    from pneutune.operating_point import ROD_GAIN
    from pneutune.reference import MotionProfile, TrapezoidalMove
    from pneutune.rig import AIRPEL

    p = AIRPEL
    vm = ValveMap.for_rig(p, choked=False)
    c = SelfTuningController(sample_time_s=p.sample_time, limits_kpa=vm.limits_kpa)
    moves = tuple(TrapezoidalMove(dist, 100.0, 2000.0) for dist in [-5.0] + [10.0, -10.0] * 6)
    d = simulate_run(p, c, vm, MotionProfile(moves, dwell_s=1.5), 22.0, seed=0).data
    t, y, u = d["time_s"], d["position_mm"], d["u_prime_kpa"]
    setpoints = {1: vm.p_eq_kpa + u / 2.0, 2: ROD_GAIN * (vm.p_eq_kpa - u / 2.0)}
    pressures = {1: d["p1_kpa"], 2: d["p2_kpa"]}
    k = np.nonzero(t > SETTLE_S)[0][2:-1]
    print(f"nominal Airpel, the default's +-10 mm moves after {SETTLE_S:g} s ({len(k)} samples), Peq {vm.p_eq_kpa:.1f}")
    print("1. each chamber one sample ahead: residual RMS / max (kPa)")
    for ch, sign in ((1, 1.0), (2, -1.0)):  # the rod side's volume shrinks as y rises
        pp, ss = pressures[ch], setpoints[ch]
        e = ss[k] - pp[k]
        ep, em = np.maximum(e, 0.0), np.minimum(e, 0.0)
        ds = ss[k] - ss[k - 1]
        pa = pp[k] + ATMOSPHERE_KPA
        dy, dy0 = sign * (y[k + 1] - y[k]), sign * (y[k] - y[k - 1])
        target = pp[k + 1] - pp[k]
        structures = {
            "e+, e-, compression over the sample": [ep, em, -pa * dy],
            "+ ds (the pilot's lag)": [ep, em, ds, -pa * dy],
            "+ ds + compression over the sample before": [ep, em, ds, -pa * dy, -pa * dy0],
        }
        for name, cols in structures.items():
            X = np.column_stack(cols)
            th, *_ = np.linalg.lstsq(X, target, rcond=None)
            r = target - X @ th
            print(
                f"   chamber {ch}: {name:<44s} {np.sqrt(np.mean(r * r)):.3f} / {np.max(np.abs(r)):.2f}   "
                f"theta {np.array2string(th, precision=4)}"
            )
        print(f"   chamber {ch}: its change per sample, RMS {np.sqrt(np.mean(target * target)):.2f}")
    pe = d["p1_kpa"] - d["p2_kpa"] / ROD_GAIN
    bal = d["balance_kpa"][k]
    cc = p.sample_time**2 * GRAVITY_M_S2 * 1e3 / np.mean(bal)
    d2 = y[k + 1] - 2.0 * y[k] + y[k - 1]
    X = np.column_stack([pe[k - 1] - bal, pe[k] - bal, pe[k + 1] - bal, np.ones(len(k))])
    th, *_ = np.linalg.lstsq(X, d2, rcond=None)
    r = d2 - X @ th
    lin = d2 - cc * (X[:, 0] + 4.0 * X[:, 1] + X[:, 2]) / 6.0
    print("2. the load's second difference on pe(t-1), pe(t), pe(t+1)")
    print(
        f"   fitted weights / c {np.array2string(th[:3] / cc, precision=3)} (sum {th[:3].sum() / cc:.3f}), offset "
        f"{th[3]:.4f} mm: residual {np.sqrt(np.mean(r * r)):.4f} mm;  pe linear between samples (1, 4, 1) / 6: "
        f"{np.sqrt(np.mean(lin * lin)):.4f} mm;  the second difference itself {np.sqrt(np.mean(d2 * d2)):.3f} mm"
    )


if __name__ == "__main__":
    main()
