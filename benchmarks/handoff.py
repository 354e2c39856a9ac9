"""The commission -> run hand-off through `rig-server --lockstep`, counted: how many runs trip.

For each load and seed: a fresh `rig-server --lockstep --vented --start-position 0 --mass-kg M --seed K`,
`commission` (in process, `FakeClock`: the protocol is real, the physics does not depend on this machine's
stalls), then `run --session --reference square:5@0.25 --duration 20` with pole placement and with the
self-tuner.  Prints per load and controller: runs, trips, the lowest / highest position and the RMS of r - y.

With ``--reply-delay MS:FRACTION`` it commissions instead in real time (`MonotonicClock`) through a real-time
server answering that fraction of the replies late (not `--lockstep`: against it the loop waits the setup timeout,
docs/runtime.md "Lockstep waits"),
and prints each outcome (finished / trip / fault) with the I/O misses and the read timeout the loop ran
at (the backend's setup has its own patient timeout, the rig TOML's ``setup_timeout_s``; the loop the per-sample
one).

    python benchmarks/handoff.py --runs 10
    python benchmarks/handoff.py --reply-delay 30:0.05 --runs 3
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "runtime"))
from _runtime_helpers import ServerProcess

from pneutune.loop.clock import FakeClock, MonotonicClock
from pneutune.runtime.commission import prepare_commission
from pneutune.runtime.log import read_log
from pneutune.runtime.session import prepare_run
from pneutune.runtime.session_file import write_session


def _record_loop_timeout(backend, out: dict) -> None:
    """Note the client's timeout at the first sample read in the loop (the backend's per-sample one: its setup and
    wind-down have their own patient timeout, `ModbusBackend.setup_timeout_s`), so the figure says what it ran at."""
    read = backend.read

    def first_read():
        if "s" not in out and backend.client is not None:
            out["s"] = backend.client.timeout_s
        return read()

    backend.read = first_read


def handoff(loads: list[float], runs: int, tmp: Path) -> None:
    for mass in loads:
        stats: dict[str, list] = {"pole-placement": [], "self-tuning": []}
        commissioned = 0
        for seed in range(runs):
            srv = ServerProcess(
                "--lockstep", "--start-position", "0", "--vented", "--mass-kg", str(mass), "--seed", str(seed)
            )
            try:
                st = prepare_commission(backend=srv.url, clock=FakeClock(), log_path=tmp / "c.csv")
                res = st.commissioner.run()
                st.logger.close(res.summary())
                if not res.ok:
                    print(f"  {mass} kg seed {seed}: commissioning did not finish: {res.fault or res.trip}")
                    continue
                commissioned += 1
                session = tmp / "s.json"
                write_session(session, res.session)
                for ctrl in stats:
                    log = tmp / f"{ctrl}.csv"
                    setup = prepare_run(
                        controller=ctrl,
                        backend=srv.url,
                        arm=True,
                        reference="square:5@0.25",
                        duration_s=20.0,
                        session_path=session,
                        clock=FakeClock(),
                        log_path=log,
                    )
                    out = setup.runner.run()
                    d = read_log(log)
                    y, r = d["position_mm"], d["reference_mm"]
                    rms = float(np.sqrt(np.nanmean((r - y) ** 2)))
                    stats[ctrl].append((out.trip, float(np.nanmin(y)), float(np.nanmax(y)), rms))
            finally:
                srv.stop()
        for ctrl, rows in stats.items():
            trips = [t for t, *_ in rows if t is not None]
            lo = min((row[1] for row in rows), default=math.nan)
            hi = max((row[2] for row in rows), default=math.nan)
            rms = [row[3] for row in rows]
            print(
                f"{mass:4.1f} kg {ctrl:15s}: {len(rows)} runs ({commissioned}/{runs} commissioned), "
                f"{len(trips)} trips; "
                f"position {lo:.2f}..{hi:.2f} mm; RMS r-y {np.mean(rms):.2f} mm (max {np.max(rms):.2f})"
                + (f"; first trip: {trips[0].reason}" if trips else "")
            )


def delayed(spec: str, runs: int, tmp: Path) -> None:
    for seed in range(runs):
        srv = ServerProcess("--start-position", "0", "--vented", "--reply-delay", spec, "--seed", str(seed))
        try:
            st = prepare_commission(backend=srv.url, clock=MonotonicClock(), log_path=tmp / "d.csv")
            loop_timeout = {}
            _record_loop_timeout(st.backend, loop_timeout)
            res = st.commissioner.run()
            st.logger.close(res.summary())
            d = read_log(tmp / "d.csv")
            misses = int(np.sum(d["supervisor_state"] == "io-miss"))
            what = "finished" if res.ok else f"trip: {res.trip.reason}" if res.trip else f"fault: {res.fault}"
            if res.ok:
                m = res.session["model"]
                what += f" (balance {m['balance_kpa']:.1f} kPa, a1 {m['a1']:.3f}, b2 {m['b2']:.4f})"
            timeout_ms = loop_timeout.get("s", math.nan) * 1e3
            print(
                f"reply delay {spec} seed {seed}: {what}; {res.samples} rows, {misses} io-miss, {res.wall_s:.1f} s "
                f"(the loop's read timeout {timeout_ms:.1f} ms)"
            )
        finally:
            srv.stop()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--loads", default="2,4.5,9")
    ap.add_argument("--reply-delay", default=None)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        if a.reply_delay:
            delayed(a.reply_delay, a.runs, Path(d))
        else:
            handoff([float(x) for x in a.loads.split(",")], a.runs, Path(d))


if __name__ == "__main__":
    main()
