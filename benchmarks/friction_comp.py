"""Issue 22's friction compensation and fine positioning against the self-tuner without either: the nominal twins
and the lip-seal envelope, printed.

The columns: ``base`` is the self-tuner without fine positioning or a prior (``fine_positioning=False``: the
default before issue 22 made fine positioning the default); ``prior`` the prior's feed-forward, also without fine
positioning unless ``--str '{"fine_positioning": true}'`` (then what ``run --session`` gives a sealed cylinder
now); ``fine`` (``--fine '{}'``) fine positioning from no knowledge: the default now.

Nominal (`--nominal`): the lip seal (and the Airpel) after 10 s of 30 s runs, seeds given: squares +-2.5, +-5,
+-15 mm at 0.25 Hz (worst overshoot both ways, median steady error, limit cycle, `ringing_kpa`, and the RMS of
the sample-to-sample change of u' over the holds' last quarters after 20 s), sines 8 mm @ 0.1 Hz (RMS) and
30 mm @ 0.5 Hz (max).  With the compensation, each cylinder's prior is the twin's Coulomb level at the run's
pressures (lip seal 6.7 N: 2.5 N + 0.010 N/kPa x ~420 kPa, docs/rig.md; Airpel 0.02 N), as a session's fit
gives it.  Goals (issue 22): overshoot <= 10 %, steady error <= 0.05 mm, sine 8 RMS <= 0.3 mm, sine 30 max
<= 2.0 mm.

Envelope (`--envelope N`): N lip-seal plants drawn as examples/sweeps/envelope-lipseal.toml draws them (1-11 kg,
4-8 bar, conductance x0.5-x2, friction x0.5-x2, Stribeck 1-20 mm/s, noise x0-x3, Ts 20-50 ms, +-5 or +-15 mm),
each run with the self-tuner without fine positioning (``base``) and with its own prior (its Coulomb level at the
first run's mean p1 + p2);
spec: worst overshoot <= 25 %, median steady error <= 0.2 mm, limit cycle <= 0.4 mm (goal: <= 10 % failing).

    python benchmarks/friction_comp.py --nominal --seeds 0,1,2
    python benchmarks/friction_comp.py --envelope 40 --seed 2022
    python benchmarks/friction_comp.py --nominal --fine '{}'   # fine positioning (fine_positioning=True), no prior
    python benchmarks/friction_comp.py --nominal --observer --str '{"friction_tracking_fraction": 1.0,
        "friction_lead_samples": 1.0}'   # no prior: the level observed from the pressures (friction_observer)
    python benchmarks/friction_comp.py --envelope 40 --envelope-sines lip-seal --observer --str '{...}'  # the sines
    python benchmarks/friction_comp.py --nominal --cylinders lip-seal --session s.json  # run --session's controller

`--session FILE` (nominal, one cylinder: the file's): ``sess`` is the controller `run --session FILE` builds
(`pneutune.runtime.run_controller.build_controller`: the session's estimates and covariance, its friction prior at
the commissioned pressures and what comes with it), ``none`` the default from no knowledge (fine positioning on).
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import replace

import numpy as np

CASES = [("square", 2.5, 0.25), ("square", 5.0, 0.25), ("square", 15.0, 0.25), ("sine", 8.0, 0.1), ("sine", 30.0, 0.5)]
PRIORS_N = {"lip-seal": 6.7, "airpel": 0.02}


def _hold_delta_rms(tr) -> float:
    """RMS of u'(t) - u'(t-1) over the last quarter of each hold starting after 20 s (kPa)."""
    from pneutune.metrics import _last_quarter, step_segments

    u = np.asarray(tr.data["u_prime_kpa"])
    parts = [np.diff(u[_last_quarter(s)]) for s in step_segments(tr) if s.t_s >= 20.0]
    du = np.concatenate(parts) if parts else np.array([math.nan])
    return float(np.sqrt(np.mean(du * du)))


def nominal_one(
    cyl: str,
    case: tuple,
    seed: int,
    comp: bool,
    extra: dict,
    fine: dict | None = None,
    observer: bool = False,
    session: str = "",
) -> dict:
    """One nominal run's figures; `fine` (settings, or None): with `comp`, the default from no knowledge with fine
    positioning (``fine_positioning=True``, ``fine_settings=fine``; no prior) instead of the prior's feed-forward;
    without `comp`, the self-tuner without fine positioning.  `observer`: with `comp`, no prior but
    ``friction_observer=True`` and `extra` (from no knowledge; with `fine` as well when given).  `session` (a
    session file's path): with `comp`, the controller `run --session` builds from it (`pneutune.runtime.
    run_controller.build_controller`, the default self-tuner: its estimates, covariance and friction prior);
    without, the default from no knowledge (fine positioning on)."""
    from pneutune.control import SelfTuningController, ValveMap
    from pneutune.experiments.runs import simulate_run
    from pneutune.metrics import compute_metrics
    from pneutune.reference import Reference
    from pneutune.rig import preset

    p = preset(cyl)
    vm = ValveMap.for_rig(p, choked=False)
    kw: dict = dict(sample_time_s=p.sample_time, limits_kpa=vm.limits_kpa, fine_positioning=False)
    if session:
        kw.pop("fine_positioning")
    if comp and session:
        from pneutune.runtime.run_controller import build_controller
        from pneutune.runtime.session_file import load_session

        ctrl, _ = build_controller(
            "self-tuning", vm, p.nominal_balance_kpa, p.sample_time, session=load_session(session), params=p
        )
    else:
        if comp and observer:
            kw.update(friction_observer=True, **extra)
        elif comp and fine is None:
            fc = PRIORS_N[cyl]
            kw.update(friction_coulomb_n=(fc, fc), friction_area_mm2=p.area_cap_mm2, **extra)
        if comp and fine is not None:  # --str's settings too (the law's, e.g. jump_spread_samples)
            kw.update(fine_positioning=True, fine_settings=fine, **extra)
        ctrl = SelfTuningController(**kw)
    tr = simulate_run(p, ctrl, vm, Reference(*case), 30.0, seed=seed)
    m = compute_metrics(tr, settle_s=10.0, stroke_mm=p.stroke_mm)
    out = {k: m[k] for k in ("steady_error_mm", "limit_cycle_mm", "ringing_kpa", "rms_error_mm", "max_abs_error_mm")}
    out["overshoot_pct"] = max(m["overshoot_up_pct"], m["overshoot_down_pct"])
    out["hold_du_rms_kpa"] = _hold_delta_rms(tr) if case[0] == "square" else math.nan
    out["steady_max_mm"] = _steady_max(tr) if case[0] == "square" else math.nan
    return out


def _steady_max(tr) -> float:
    """The largest steady error of a hold starting after 10 s (mm): |mean of y - r| over its last quarter, y the
    twin's true position (as `compute_metrics`' median)."""
    from pneutune.metrics import _last_quarter, step_segments

    y = np.asarray(tr.data["true_position_mm"])
    r = np.asarray(tr.data["reference_mm"])
    errs = [abs(float(np.mean(y[q] - r[q]))) for s in step_segments(tr) if s.t_s >= 10.0 for q in [_last_quarter(s)]]
    return max(errs) if errs else math.nan


def envelope_draws(n: int, seed: int) -> list[dict]:
    """`n` lip-seal plants (module docstring)."""
    rng = np.random.default_rng(seed)

    def lu(a: float, b: float) -> float:
        return float(math.exp(rng.uniform(math.log(a), math.log(b))))

    return [
        dict(
            mass=float(rng.uniform(1, 11)),
            supply=float(rng.uniform(400, 800)),
            cx=lu(0.5, 2),
            fs=lu(0.5, 2),
            vs=lu(1, 20),
            nx=float(rng.uniform(0, 3)),
            ts=float(rng.uniform(0.02, 0.05)),
            amp=[5.0, 15.0][int(rng.integers(2))],
            seed=int(rng.integers(2**31)),
        )
        for _ in range(n)
    ]


def envelope_one(d: dict, extra: dict, fine: dict | None = None, observer: bool = False) -> dict | None:
    """Today's default and the compensation with the plant's prior (or, with `fine`, the default from no knowledge
    with fine positioning, ``fine_settings=fine``) on one draw; None when infeasible."""
    from pneutune.control import SelfTuningController, ValveMap
    from pneutune.experiments.runs import simulate_run
    from pneutune.metrics import compute_metrics
    from pneutune.reference import Reference
    from pneutune.rig import LIP_SEAL
    from pneutune.sweep.spec import scale_friction
    from pneutune.sweep.worker import infeasible_reason

    p = replace(
        scale_friction(LIP_SEAL, d["fs"]),
        mass_kg=d["mass"],
        supply_kpa=d["supply"],
        sonic_conductance_dm3_s_bar=LIP_SEAL.sonic_conductance_dm3_s_bar * d["cx"],
        stribeck_velocity_mm_s=d["vs"],
        position_noise_mm=LIP_SEAL.position_noise_mm * d["nx"],
        sample_time=d["ts"],
        substeps=max(1, round(d["ts"] / 0.0005)),
    )
    if infeasible_reason(p) is not None:
        return None
    vm = ValveMap.for_rig(p, choked=False)
    res: dict = {}
    psum = 0.0
    for name in ("today", "comp"):
        kw: dict = dict(sample_time_s=p.sample_time, limits_kpa=vm.limits_kpa, fine_positioning=False)
        if name == "comp" and observer:
            kw.update(friction_observer=True, **extra)
        elif name == "comp" and fine is None:
            fc = p.coulomb_n + p.coulomb_n_per_kpa * psum
            kw.update(friction_coulomb_n=(fc, fc), friction_area_mm2=p.area_cap_mm2, **extra)
        if name == "comp" and fine is not None:  # --str's settings too (the law's, e.g. jump_spread_samples)
            kw.update(fine_positioning=True, fine_settings=fine, **extra)
        ctrl = SelfTuningController(**kw)
        tr = simulate_run(p, ctrl, vm, Reference("square", d["amp"], 0.25), 30.0, seed=d["seed"])
        if name == "today":
            psum = float(np.mean(np.asarray(tr.data["p1_kpa"]) + np.asarray(tr.data["p2_kpa"])))
        m = compute_metrics(tr, settle_s=10.0, stroke_mm=p.stroke_mm)
        os_ = max(m["overshoot_up_pct"], m["overshoot_down_pct"])
        res[name] = dict(
            hard=bool(m["diverged"] or m["stop_contact_after_settle"]),
            spec=bool(os_ > 25.0 or m["steady_error_mm"] > 0.2 or m["limit_cycle_mm"] > 0.4),
            os=os_,
            st=m["steady_error_mm"],
            lc=m["limit_cycle_mm"],
            rg=m["ringing_kpa"],
        )
    return res


def envelope_sines_one(d: dict, extra: dict, observer: bool, base: str) -> list | None:
    """The draw `d` on the two sines (instead of its square), today's default and the comparison (`observer`: no
    prior, ``friction_observer=True``; else the plant's own prior at the draw's nominal pressures 420 kPa), both
    with `extra`; `base` "lip-seal" (the draw's friction scale and Stribeck velocity) or "airpel" (its own
    friction); [(case, today's (max, RMS), the comparison's (max, RMS))], None when infeasible."""
    from pneutune.control import SelfTuningController, ValveMap
    from pneutune.experiments.runs import simulate_run
    from pneutune.metrics import compute_metrics
    from pneutune.reference import Reference
    from pneutune.rig import AIRPEL, LIP_SEAL
    from pneutune.sweep.spec import scale_friction
    from pneutune.sweep.worker import infeasible_reason

    lip = base == "lip-seal"
    b = scale_friction(LIP_SEAL, d["fs"]) if lip else AIRPEL
    p = replace(
        b,
        mass_kg=d["mass"],
        supply_kpa=d["supply"],
        sonic_conductance_dm3_s_bar=b.sonic_conductance_dm3_s_bar * d["cx"],
        stribeck_velocity_mm_s=d["vs"] if lip else b.stribeck_velocity_mm_s,
        position_noise_mm=b.position_noise_mm * d["nx"],
        sample_time=d["ts"],
        substeps=max(1, round(d["ts"] / 0.0005)),
    )
    if infeasible_reason(p) is not None:
        return None
    vm = ValveMap.for_rig(p, choked=False)
    out = []
    for case in [c for c in CASES if c[0] == "sine"]:
        res = []
        for comp in (False, True):
            kw: dict = {"sample_time_s": p.sample_time, "limits_kpa": vm.limits_kpa, "fine_positioning": False, **extra}
            if comp and observer:
                kw["friction_observer"] = True
            elif comp:
                fc = p.coulomb_n + p.coulomb_n_per_kpa * 420.0
                kw.update(friction_coulomb_n=(fc, fc), friction_area_mm2=p.area_cap_mm2)
            tr = simulate_run(p, SelfTuningController(**kw), vm, Reference(*case), 30.0, seed=d["seed"])
            m = compute_metrics(tr, settle_s=10.0, stroke_mm=p.stroke_mm)
            res.append((m["max_abs_error_mm"], m["rms_error_mm"]))
        out.append((case, res[0], res[1]))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--nominal", action="store_true", help="the nominal twins' figures")
    ap.add_argument("--cylinders", default="lip-seal,airpel")
    ap.add_argument("--seeds", default="0,1,2", help="nominal: noise seeds")
    ap.add_argument("--envelope", type=int, default=0, help="lip-seal plants drawn (0: none)")
    ap.add_argument("--seed", type=int, default=2022, help="envelope: the draw's seed")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument(
        "--fine",
        type=json.loads,
        default=None,
        help="compare with fine positioning (fine_settings as JSON, {} for its defaults) instead of the prior",
    )
    ap.add_argument(
        "--observer",
        action="store_true",
        help="no prior: the Coulomb level observed from the pressures (friction_observer=True) with the --str settings",
    )
    ap.add_argument(
        "--envelope-sines",
        default="",
        choices=("", "lip-seal", "airpel"),
        help="with --envelope: the draws on the two sines (the lip seal's, or the Airpel's own friction)",
    )
    ap.add_argument(
        "--str", dest="extra", type=json.loads, default={}, help="extra settings as JSON (friction; with --fine any)"
    )
    ap.add_argument(
        "--session",
        default="",
        help="nominal: a session file (one cylinder); the controller run --session builds from it against the "
        "default from no knowledge",
    )
    args = ap.parse_args()
    from joblib import Parallel, delayed

    if args.nominal:
        seeds = [int(s) for s in args.seeds.split(",")]
        cyls = args.cylinders.split(",")
        jobs = [(c, case, s, comp) for c in cyls for case in CASES for comp in (False, True) for s in seeds]
        rows = Parallel(n_jobs=args.workers)(
            delayed(nominal_one)(c, case, s, comp, args.extra, args.fine, args.observer, args.session)
            for c, case, s, comp in jobs
        )
        res = dict(zip(jobs, rows, strict=True))
        keys = {
            "square": (
                "overshoot_pct",
                "steady_error_mm",
                "steady_max_mm",
                "limit_cycle_mm",
                "ringing_kpa",
                "hold_du_rms_kpa",
            )
        }
        keys["sine"] = ("rms_error_mm", "max_abs_error_mm", "ringing_kpa")
        for c in cyls:
            for case in CASES:
                for comp in (False, True):
                    vals = [res[c, case, s, comp] for s in seeds]
                    text = "  ".join(f"{k} " + "/".join(f"{v[k]:.3g}" for v in vals) for k in keys[case[0]])
                    tag = ("obs" if args.observer else "fine" if args.fine is not None else "prior") if comp else "base"
                    if args.session:
                        tag = "sess" if comp else "none"
                    print(f"{c:8s} {case[0]} {case[1]:g} mm @ {case[2]:g} Hz  {tag:5s}  {text}")
    if args.envelope and args.envelope_sines:
        draws = envelope_draws(args.envelope, args.seed)
        got = Parallel(n_jobs=args.workers)(
            delayed(envelope_sines_one)(d, args.extra, args.observer, args.envelope_sines) for d in draws
        )
        rows = [r for r in got if r]
        print(f"{args.envelope_sines} envelope, sines: {len(rows)} feasible of {len(draws)} plants (seed {args.seed})")
        for i, case in enumerate([c for c in CASES if c[0] == "sine"]):
            t = np.array([r[i][1] for r in rows])
            c = np.array([r[i][2] for r in rows])
            for j, name in ((0, "max"), (1, "RMS")):
                worse, better = int(np.sum(c[:, j] > 1.05 * t[:, j])), int(np.sum(c[:, j] < 0.95 * t[:, j]))
                print(
                    f"  sine {case[1]:g} mm @ {case[2]:g} Hz {name}: today median {np.median(t[:, j]):.3f} p90 "
                    f"{np.percentile(t[:, j], 90):.3f} mm; comp median {np.median(c[:, j]):.3f} p90 "
                    f"{np.percentile(c[:, j], 90):.3f} mm; comp > 1.05 x today on {worse}, < 0.95 x on {better}; "
                    f"worst ratio {np.max(c[:, j] / t[:, j]):.2f}"
                )
    elif args.envelope:
        draws = envelope_draws(args.envelope, args.seed)
        rows = [
            r
            for r in Parallel(n_jobs=args.workers)(
                delayed(envelope_one)(d, args.extra, args.fine, args.observer) for d in draws
            )
            if r
        ]
        print(f"lip-seal envelope: {len(rows)} feasible of {len(draws)} plants (seed {args.seed}); goal <= 10 % spec")
        for name in ("today", "comp"):
            rs = [r[name] for r in rows]
            tag = "base" if name == "today" else ("fine" if args.fine is not None else "prior")
            oss = [r["os"] for r in rs]
            print(
                f"  {tag:5s} hard {sum(r['hard'] for r in rs)}  spec {sum(r['spec'] for r in rs)} / {len(rs)}  "
                f"overshoot median {np.median(oss):.1f} % p90 {np.percentile(oss, 90):.1f} %  "
                f"steady median {np.median([r['st'] for r in rs]):.3f} mm  limit cycles > 0.4 mm "
                f"{sum(r['lc'] > 0.4 for r in rs)}  ringing median {np.median([r['rg'] for r in rs]):.1f} kPa"
            )


if __name__ == "__main__":
    main()
