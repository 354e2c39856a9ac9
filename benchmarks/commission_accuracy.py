"""How well `pneutune commission` finds the balance and the model on the twin, and what its session is worth.

    python benchmarks/commission_accuracy.py [--quick]

For each cylinder and load (an unknown load: the commissioning is told the preset, not the mass): the
commissioning's rig time and wall time (in process, as fast as possible), the session's balance against the
twin's true M g / A1, a1 / b2 against the paper's identification repeated on the same twin told the true
balance.  Then a +-5 mm, 0.25 Hz square wave for 20 s from mid-stroke with a fixed pole placement
(0.4 +- 0.1i) designed on the session, against the same design on the paper's model told the true balance,
told 0.8 x it, and against the self-tuner started from the session: RMS tracking error, the share of the run
on an end stop, trips.  Nothing is asserted.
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


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="only the Airpel at 4.5 kg")
    args = ap.parse_args()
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
        ref, _ = identify_under_p_control(
            twin, valve_map=ValveMap.for_rig(twin, choked=False), amplitude_mm=amp, duration_s=20.0
        )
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
