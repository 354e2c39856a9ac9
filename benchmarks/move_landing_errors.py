"""Why the predictive landing brakes wrong: its models' one-sample errors against the twin's truth, per sample of the
landings, and which terms the models lack; printed, nothing asserted.

`move_diagnosis.py`'s run (nominal Airpel, +-10 mm moves at 100 mm/s and 2000 mm/s^2, 1.5 s dwell, 22 s) with the
landing on (``move_landing_samples`` 8 and the feed-forward it needs, or `--str`).  Each sample the landing acts
after 10 s, its models are compared with the twin's true state one sample later, by sample relative to the
profile's end (phase 0: the first sample at the target):

- "as run": the landing's own prediction of y(t+1) (its filtered state, the command it applied) minus the truth;
- "true state": the same models from the twin's true positions and pressures (the model's error alone);
- "load | true p": the load's model (second difference) given the true pressures at t-1, t, t+1;
- "pe | true dy": the chambers' models' effective pressure p1 - p2/1.1 at t+1 given the true motion (kPa).

Then batch least squares on the run's true pressures and positions (all samples the landing acted, after 5 s):
the chambers' structures (eq. of `pneutune.control.move_feedforward._ChamberFit`, base and ``rich``) and the
load's (`_AccelFit`, base and ``rich``), residual RMS and max.

    python benchmarks/move_landing_errors.py [--seed 0] [--mass-kg 9] [--sample-time-s 0.025] [--str '{...}']
        [--base-models]   (the landing on the models before the volume, pilot and command-change terms)
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import replace

import numpy as np

LANDING = {
    "move_hold_accel_mm_s2": 1000,
    "pneumatic_feedforward": True,
    "pneumatic_position_gain": 1,
    "move_landing_samples": 8,
}
JUDGE_FROM_S = 10.0
PHASES = range(-3, 4)
RICH_DU_KPA = 5.0  # as move_feedforward.RICH_FIT_DU_KPA


def _stats(v: list[float]) -> str:
    a = np.abs(np.asarray(v, dtype=float))
    return f"{math.sqrt(float(np.mean(a * a))):.4f}/{float(np.max(a)):.4f}" if len(a) else "-"


def _phase_table(recs: dict, y: dict, pe: dict, ends: list[int]) -> None:
    """The one-sample errors by phase relative to the profile's end (module docstring)."""
    print("  phase | y(t+1) as run | true state | load | true p (mm) | pe | true dy (kPa): RMS/max")
    for ph in PHASES:
        run, ts_err, load, pe_err = [], [], [], []
        for e in ends:
            k = e + ph
            R = recs.get(k)
            if R is None or any(j not in y for j in (k - 1, k, k + 1)):
                continue
            w0, w1, w2, w3 = (float(v) for v in R["w"])
            w4, w5 = R["cw"]
            um, umm = R["ul"]
            dterm = w4 * (R["u"] - um) + w5 * (um - umm) if math.isfinite(um + umm) else 0.0
            bal = R["bal"]
            dy = y[k + 1] - y[k]
            (a1, a2), (g1, g2) = R["a"], R["g"]
            pe_true_dy = (a1 + g1 * dy) - (a2 + g2 * dy) / 1.1
            pe_err.append(pe_true_dy - pe[k + 1])
            d2 = w0 * (pe[k - 1] - bal) + w1 * (pe[k] - bal) + w2 * (pe[k + 1] - bal) + w3 + dterm
            load.append(d2 - (y[k + 1] - 2 * y[k] + y[k - 1]))
            base = (y[k] - y[k - 1]) + w0 * (pe[k - 1] - bal) + w1 * (pe[k] - bal) + w3 + dterm
            base += w2 * ((a1 - a2 / 1.1) - bal)
            den = 1.0 - w2 * (g1 - g2 / 1.1)
            ts_err.append(y[k] + base / den - y[k + 1])
            run.append(R["pred"] - y[k + 1])
        print(f"  {ph:+d}    | {_stats(run)} | {_stats(ts_err)} | {_stats(load)} | {_stats(pe_err)}")


def _batch_fits(recs: dict, y: dict, pe: dict, tr: dict, ts: float, yc: float) -> None:
    """Batch least squares of the base and rich structures on the true data (module docstring)."""
    # batch least squares on the true data: which terms the models lack
    ks = [k for k in sorted(recs) if k * ts >= 5.0 and all(j in recs for j in (k - 1, k - 2)) and k + 1 in y]
    pa = 101.325
    for ch, sign in ((0, 1.0), (1, -1.0)):
        X, t = [], []
        for k in ks:
            s, s0, sm = recs[k]["s"][ch], recs[k - 1]["s"][ch], recs[k - 2]["s"][ch]
            pk = tr[k][1 + ch]
            e, pab = s - pk, pk + pa
            c, c0 = -pab * sign * (y[k + 1] - y[k]), -pab * sign * (y[k] - y[k - 1])
            v = sign * (y[k] - yc)
            ep, em = max(e, 0.0), min(e, 0.0)
            X.append([ep, em, s - s0, c, c0, ep * v, em * v, c * v, c0 * v, s0 - sm])
            t.append(tr[k + 1][1 + ch] - pk)
        A, b = np.array(X), np.array(t)
        out = []
        for cols in (range(5), range(10)):
            th, *_ = np.linalg.lstsq(A[:, list(cols)], b, rcond=None)
            r = b - A[:, list(cols)] @ th
            out.append(f"{math.sqrt(float(np.mean(r * r))):.3f}/{float(np.max(np.abs(r))):.2f}")
        print(f"  chamber {ch + 1} one-sample residual (kPa RMS/max): base {out[0]}, rich {out[1]} ({len(b)} samples)")
    X, t = [], []
    bal = recs[ks[-1]]["bal"]
    for k in ks:
        du, du0 = recs[k]["u"] - recs[k - 1]["u"], recs[k - 1]["u"] - recs[k - 2]["u"]
        X.append([pe[k - 1] - bal, pe[k] - bal, pe[k + 1] - bal, 1.0, du, du0])
        t.append(y[k + 1] - 2 * y[k] + y[k - 1])
    A, b = np.array(X), np.array(t)
    out = []
    for cols in (range(4), range(6)):
        th, *_ = np.linalg.lstsq(A[:, list(cols)], b, rcond=None)
        r = b - A[:, list(cols)] @ th
        out.append(f"{math.sqrt(float(np.mean(r * r))):.4f}/{float(np.max(np.abs(r))):.4f}")
    print(f"  load's second difference residual (mm RMS/max): base {out[0]}, rich {out[1]}; weights {np.round(th, 4)}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--str", dest="str_kwargs", type=json.loads, default={}, help="settings over the landing's (JSON)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--mass-kg", type=float, default=None)
    ap.add_argument("--sample-time-s", type=float, default=None)
    ap.add_argument("--base-models", action="store_true", help="the feed-forward's models without the rich terms")
    args = ap.parse_args()

    from pneutune.control import SelfTuningController, ValveMap
    from pneutune.control import move_feedforward as mf
    from pneutune.control import move_landing as ml
    from pneutune.experiments.runs import OffsetReference
    from pneutune.reference import MotionProfile, TrapezoidalMove
    from pneutune.rig import AIRPEL, Rig
    from pneutune.simulation import run_closed_loop

    p = AIRPEL
    if args.mass_kg is not None:
        p = replace(p, mass_kg=args.mass_kg)
    if args.sample_time_s is not None:
        p = replace(p, sample_time=args.sample_time_s)
    ff_init = mf.PneumaticFeedForward.__init__
    if args.base_models:  # the controller's feed-forward built without the rich terms

        def base_init(self, *a, **kw):  # type: ignore[no-untyped-def]
            ff_init(self, *a, **{**kw, "rich_chambers": False})

        mf.PneumaticFeedForward.__init__ = base_init  # type: ignore[method-assign]
    vm = ValveMap.for_rig(p, choked=False)
    c = SelfTuningController(sample_time_s=p.sample_time, limits_kpa=vm.limits_kpa, **{**LANDING, **args.str_kwargs})
    rig = Rig(p, seed=args.seed)
    rig.reset(position_mm=p.mid_stroke_mm)
    truth: list[tuple[float, ...]] = []
    recs: dict[int, dict] = {}
    ts = p.sample_time
    orig = ml.PredictiveLanding.command

    def command(self, r, ahead, bal, u_last, y, window):  # type: ignore[no-untyped-def]
        u = orig(self, r, ahead, bal, u_last, y, window)
        if math.isfinite(u):  # the models' state and the chambers' prediction for the command applied (dy = 0, slope)
            ff = self.ff
            s1, s2 = ff.setpoints(u)
            q1, q2 = ff._s_prev
            d0, yv = ff.y_hist[2] - ff.y_hist[1], ff.y_hist[2] - ff.y_center
            l1, l2 = ff.setpoint_lag()
            f1, f2 = ff.fits
            a1 = f1.predict(ff.p1, s1, q1, 0.0, d0, yv, l1)
            a2 = f2.predict(ff.p2, s2, q2, 0.0, -d0, -yv, l2)
            g1 = f1.predict(ff.p1, s1, q1, 1.0, d0, yv, l1) - a1
            g2 = f2.predict(ff.p2, s2, q2, -1.0, -d0, -yv, l2) - a2
            recs[int(round(rig.time / ts))] = dict(
                u=u, r=r, bal=bal, pred=float(self.predicted[0]), a=(a1, a2), g=(g1, g2), w=ff.weights(bal).copy(),
                cw=ff.command_weights(), ul=ff.last_commands(), peh=ff.pe_hist, s=(s1, s2),
            )  # fmt: skip
        return u

    def before_read(_i: int, rg: Rig) -> None:
        t = rg.truth
        truth.append((t.time, t.position_mm, t.p1_kpa, t.p2_kpa))

    ml.PredictiveLanding.command = command  # type: ignore[method-assign]
    try:
        moves = tuple(TrapezoidalMove(d, 100.0, 2000.0) for d in [-5.0] + [10.0, -10.0] * 6)
        ref = OffsetReference(p.mid_stroke_mm, MotionProfile(moves, dwell_s=1.5))
        run_closed_loop(rig, c, vm, ref, 22.0, on_sample=before_read)
    finally:
        ml.PredictiveLanding.command = orig  # type: ignore[method-assign]
        mf.PneumaticFeedForward.__init__ = ff_init  # type: ignore[method-assign]
    tr = {int(round(t / ts)): row for t, *row in truth}
    y = {k: v[0] for k, v in tr.items()}
    pe = {k: v[1] - v[2] / 1.1 for k, v in tr.items()}

    def is_end(k: int) -> bool:  # the first sample at the target, the reference at rest after it
        if k - 1 not in recs or recs[k]["r"] == recs[k - 1]["r"] or k * ts < JUDGE_FROM_S:
            return False
        return all(recs.get(k + j, {}).get("r") == recs[k]["r"] for j in range(1, 6))

    ends = [k for k in sorted(recs) if is_end(k)]
    print(
        f"landing's one-sample errors on the Airpel ({p.mass_kg:g} kg, Ts {ts:g} s, seed {args.seed}), {len(ends)} "
        f"moves after {JUDGE_FROM_S:g} s; settings {json.dumps({**LANDING, **args.str_kwargs})}"
        + (" (base models)" if args.base_models else "")
    )
    _phase_table(recs, y, pe, ends)
    _batch_fits(recs, y, pe, tr, ts, p.mid_stroke_mm)


if __name__ == "__main__":
    main()
