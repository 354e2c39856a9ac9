"""How well `pneutune commission` finds the balance and the model on the twin, and what its session is worth.

    python benchmarks/commission_accuracy.py [--quick]
    python benchmarks/commission_accuracy.py --envelope 8 --seed 2022

For each cylinder and load (an unknown load: the commissioning is told the preset, not the mass): the
commissioning's rig time and wall time (in process, as fast as possible), the session's balance against the
twin's true M g / A1, a1 / b2 against the paper's identification repeated on the same twin told the true
balance.  Then a +-5 mm, 0.25 Hz square wave for 20 s from mid-stroke with a fixed pole placement
(0.4 +- 0.1i) designed on the session, against the same design on the paper's model told the true balance,
told 0.8 x it, and against the self-tuner started from the session: RMS tracking error, the share of the run
on an end stop, trips.  On the lip seal the reference a1 / b2 are those of the same twin without its seal's
friction (what eq. (11) describes while the load slides: the commissioning fits the sliding rows when the seal
held the load, docs/commissioning.md).

`--envelope N`: the lip seal's nominal plant, the seeded plants of tests/ident/test_friction_fit.py and N plants
drawn as examples/sweeps/envelope-lipseal.toml draws them (`benchmarks/friction_comp.py`'s `envelope_draws`: 1-11
kg, 4-8 bar, conductance x0.5-x2, friction x0.5-x2, Stribeck 1-20 mm/s, noise x0-x3, Ts 20-50 ms), each told its
supply and sample time by a rig TOML: whether it commissions (or the check that refused it), a1 / b2 / balance
against the twin's, then `run --session` (sim, the twin of that plant, the default self-tuner) on a +-5 mm,
0.25 Hz square for 30 s: trip, RMS error after 10 s, the median |r - y| over each half period's last 0.5 s.
Nothing is asserted.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from pneutune.control import ValveMap
from pneutune.experiments.calibration import identify_under_p_control
from pneutune.loop.clock import FakeClock
from pneutune.rig import preset
from pneutune.runtime.commission import prepare_commission
from pneutune.runtime.log import read_log
from pneutune.runtime.session import prepare_run
from pneutune.runtime.session_file import write_session


def run_one(twin, tmp: Path, name: str, *, controller: str, session=None, balance=None, model=None):
    """A 20 s square wave on `twin` (told only its preset, the session or the balance); (RMS mm, share on a stop,
    trip)."""
    cfg = tmp / f"{name}.toml"
    cfg.write_text("" if balance is None else f"[rig]\nbalance_kpa = {balance:.6f}\n")
    log = tmp / f"{name}.csv"
    setup = prepare_run(
        controller=controller,
        backend="sim",
        reference="square:5@0.25",
        duration_s=20.0,
        log_path=log,
        config=cfg,
        session_path=session,
        cylinder=twin.name,
        model_path=model,
        clock=FakeClock(),
        realtime=False,
    )
    setup.backend.params = twin  # the twin's true plant (the run is told only the preset and the session)
    res = setup.runner.run()
    d = read_log(log)
    y, r = d["position_mm"], d["reference_mm"]
    ok = np.isfinite(y) & np.isfinite(r)
    rms = float(np.sqrt(np.mean((r[ok] - y[ok]) ** 2)))
    on_stop = float(np.mean((y[ok] < 0.5) | (y[ok] > twin.stroke_mm - 0.5)))
    return rms, on_stop, res.trip.check if res.trip else ""


def sliding_reference(twin, amplitude_mm: float):
    """The paper's identification on `twin` told its true balance; on a sealed twin, without its seal's friction."""
    from pneutune.sweep.spec import scale_friction

    plant = scale_friction(twin, 0.0) if twin.coulomb_n_per_kpa > 0 else twin
    ref, _ = identify_under_p_control(
        plant, valve_map=ValveMap.for_rig(plant, choked=False), amplitude_mm=amplitude_mm, duration_s=20.0
    )
    return ref


def envelope_plants(n: int, seed: int) -> dict:
    """The lip seal's nominal plant, tests/ident's seeded variants and `n` drawn plants (module docstring)."""
    import sys

    sys.path.insert(0, str(Path(__file__).parent))
    from friction_comp import envelope_draws
    from pneutune.rig import LIP_SEAL
    from pneutune.sweep.spec import scale_friction

    r = dataclasses.replace
    plants = {
        "nominal": LIP_SEAL,
        "x0.5-2kg": r(scale_friction(LIP_SEAL, 0.5), mass_kg=2.0, stribeck_velocity_mm_s=15.0),
        "x2-9kg": r(scale_friction(LIP_SEAL, 2.0), mass_kg=9.0, stribeck_velocity_mm_s=1.5),
        "x1.4-5bar-25ms": r(
            scale_friction(LIP_SEAL, 1.4), mass_kg=6.0, stribeck_velocity_mm_s=8.0, supply_kpa=500.0, sample_time=0.025
        ),
        "x0.7-1kg-50ms": r(
            scale_friction(LIP_SEAL, 0.7), mass_kg=1.0, stribeck_velocity_mm_s=20.0, supply_kpa=800.0, sample_time=0.05
        ),
    }
    for i, d in enumerate(envelope_draws(n, seed)):
        plants[f"draw{i} {d['mass']:.1f}kg x{d['fs']:.2f} {1000 * d['ts']:.0f}ms"] = r(
            scale_friction(LIP_SEAL, d["fs"]),
            mass_kg=d["mass"],
            supply_kpa=d["supply"],
            sonic_conductance_dm3_s_bar=LIP_SEAL.sonic_conductance_dm3_s_bar * d["cx"],
            stribeck_velocity_mm_s=d["vs"],
            position_noise_mm=LIP_SEAL.position_noise_mm * d["nx"],
            sample_time=d["ts"],
        )
    return plants


def envelope(n: int, seed: int) -> None:
    """`--envelope`: commission each plant, then run from its session (module docstring)."""
    from pneutune.runtime.session import prepare_run

    tmp = Path(tempfile.mkdtemp())
    print(
        "plant                      commissioned        a1 (twin)        b2 (twin)         balance (twin)   "
        "b2/grav  fit      | run: trip  RMS    steady"
    )
    done = 0
    plants = envelope_plants(n, seed)
    for name, twin in plants.items():
        cfg = tmp / f"{len(list(tmp.iterdir()))}.toml"
        cfg.write_text(f"[rig]\nsupply_kpa = {twin.supply_kpa}\n[loop]\nsample_time_s = {twin.sample_time}\n")
        res = prepare_commission(cylinder="lip-seal", realtime=False, twin_params=twin, config=cfg).commissioner.run()
        ref = sliding_reference(twin, 5.0)
        if not res.ok:
            why = res.fault.check if res.fault else f"trip {res.trip.check if res.trip else '?'}"
            print(f"{name:26s} refused: {why:9s} (twin a1 {ref.a1:+.3f}, b2 {ref.b2:.4f})")
            continue
        done += 1
        s, m = res.session, res.session["model"]
        sp = cfg.with_suffix(".json")
        write_session(sp, s)
        log = cfg.with_suffix(".csv")
        setup = prepare_run(
            controller="self-tuning",
            backend="sim",
            reference="square:5@0.25",
            duration_s=30.0,
            log_path=log,
            config=cfg,
            session_path=sp,
            cylinder="lip-seal",
            clock=FakeClock(),
            realtime=False,
        )
        setup.backend.params = twin
        run = setup.runner.run()
        d = read_log(log)
        y, r, t = d["position_mm"], d["reference_mm"], d["time_s"]
        k = np.isfinite(y) & np.isfinite(r) & (t > 10.0)
        rms = float(np.sqrt(np.mean((r[k] - y[k]) ** 2)))
        held = k & (np.mod(t, 2.0) > 1.5)
        steady = float(np.median(np.abs(r[held] - y[held])))
        fit = "sliding" if "sliding_rows" in s["identification"]["travels"][-1] else "plain"
        print(
            f"{name:26s} yes                 {m['a1']:+.3f} ({ref.a1:+.3f})  {m['b2']:.4f} ({ref.b2:.4f})  "
            f"{m['balance_kpa']:6.1f} ({twin.nominal_balance_kpa:6.1f})  {m['b2_over_gravity']:5.2f}   {fit:8s} | "
            f"{run.trip.check if run.trip else '-':5s}  {rms:.2f}   {steady:.2f} mm"
        )
    print(f"commissioned {done} of {len(plants)}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="only the Airpel at 4.5 kg")
    ap.add_argument("--envelope", type=int, default=None, metavar="N", help="the lip-seal envelope: N drawn plants")
    ap.add_argument("--seed", type=int, default=2022, help="the envelope's draws")
    args = ap.parse_args()
    if args.envelope is not None:
        envelope(args.envelope, args.seed)
        return
    cases = (
        [("airpel", 4.5)]
        if args.quick
        else [("airpel", 2.0), ("airpel", 4.5), ("airpel", 9.0), ("lip-seal", 4.5), ("lip-seal", 9.0)]
    )
    tmp = Path(tempfile.mkdtemp())
    print("cylinder  load  rig s  wall s  balance found / true (err)   hold err  a1 (ref)        b2 (ref)")
    rows = []
    for cyl, mass in cases:
        twin = dataclasses.replace(preset(cyl), mass_kg=mass)
        st = prepare_commission(cylinder=cyl, realtime=False, twin_params=twin)
        t0 = time.perf_counter()
        res = st.commissioner.run()
        wall = time.perf_counter() - t0
        if not res.ok:
            print(f"{cyl:9s} {mass:4.1f}  FAILED: {res.fault.message if res.fault else res.trip}")
            continue
        s = res.session
        m = s["model"]
        true = twin.nominal_balance_kpa
        amp = s["identification"]["travels"][-1]["amplitude_mm"]
        ref = sliding_reference(twin, amp)
        print(
            f"{cyl:9s} {mass:4.1f}  {s['duration_s']:5.1f}  {wall:5.2f}   {m['balance_kpa']:6.1f} / {true:6.1f} "
            f"({100 * (m['balance_kpa'] / true - 1):+5.2f} %)   {100 * (s['balance']['hold_kpa'] / true - 1):+6.2f} %  "
            f"{m['a1']:+.3f} ({ref.a1:+.3f})  {m['b2']:.4f} ({ref.b2:.4f})"
        )
        sp = tmp / f"{cyl}-{mass}.json"
        write_session(sp, s)
        paper = tmp / "paper.json"
        paper.write_text(json.dumps({"a1": -0.75, "b2": 0.0591}))
        for label, kw in (
            ("pole placement on the session", dict(controller="pole-placement", session=sp)),
            ("paper's model, told the true balance", dict(controller="pole-placement", balance=true)),
            ("paper's model, told 0.8 x the balance", dict(controller="pole-placement", balance=0.8 * true)),
            ("self-tuner from the session", dict(controller="self-tuning", session=sp)),
            ("self-tuner, told the true balance", dict(controller="self-tuning", balance=true)),
        ):
            rows.append((cyl, mass, label, *run_one(twin, tmp, f"{cyl}-{mass}-{len(rows)}", **kw)))
    print()
    print("cylinder  load  controller                               RMS error  on a stop  trip")
    for cyl, mass, label, rms, stop, trip in rows:
        print(f"{cyl:9s} {mass:4.1f}  {label:40s} {rms:6.2f} mm  {100 * stop:6.1f} %  {trip}")


if __name__ == "__main__":
    main()
