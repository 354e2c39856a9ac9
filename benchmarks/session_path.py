"""Issue 22's second acceptance line, end to end: `pneutune commission` on the twin over `rig-server --lockstep`
(the Modbus protocol real, loopback), then `run --session` on issue 22's figures, against the same runs without
the session (the no-knowledge default), and the fitted Coulomb friction against the twin's at the runs' pressures.

    python benchmarks/session_path.py --seeds 0,1,2 [--cylinder lip-seal] [--controller self-tuning]

Per seed: a fresh `rig-server --lockstep --vented --start-position 0 --seed K` (the twin's sensor noise), one
commissioning (`prepare_commission`, a `FakeClock`: the runner's own code at full speed), the session written,
then on the same server, one after another, 30 s runs of the squares +-2.5, +-5, +-15 mm at 0.25 Hz and the sines
8 mm @ 0.1 Hz and 30 mm @ 0.5 Hz about the session's centre (`prepare_run(session_path=...)`, as `run --session`
builds it), and the same five without the session (``--centre`` the session's centre).  Figures after 10 s, from
each run's log (`pneutune.metrics.compute_metrics` on the logged LVDT position; the twin's truth is not on a rig's
log): worst overshoot both ways, median and max steady error (the largest hold's |mean error| over its last
quarter), RMS and max error on the sines.  The Coulomb check: `friction_prior_n` at each run's mean p1 + p2 after
10 s against the twin's 2.5 N + 0.010 N/kPa x (p1 + p2) (docs/rig.md), the worst ratio printed.
Nothing is asserted.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

CASES = [
    ("square", 2.5, 0.25),
    ("square", 5.0, 0.25),
    ("square", 15.0, 0.25),
    ("sine", 8.0, 0.1),
    ("sine", 30.0, 0.5),
]


def _server(cylinder: str, seed: int) -> tuple[subprocess.Popen, str]:
    """`rig-server --lockstep` on a free loopback port, started vented on its bottom stop; (process, url)."""
    cmd = [sys.executable, "-m", "pneutune.cli", "rig-server", "--port", "0", "--lockstep", "--cylinder", cylinder]
    cmd += ["--vented", "--start-position", "0", "--seed", str(seed)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = proc.stdout.readline() if proc.stdout else ""
    m = re.search(r" on 127\.0\.0\.1:(\d+) ", line)
    if not m:
        proc.kill()
        raise RuntimeError(f"rig-server did not start: {line!r}")
    return proc, f"modbus://127.0.0.1:{m.group(1)}"


def _steady_max(d: dict, settle_s: float) -> float:
    """The largest |mean of y - r| over a hold's last quarter, holds starting after `settle_s` (mm)."""
    from pneutune.metrics import step_segments
    from pneutune.metrics.run import _last_quarter

    y, r = np.asarray(d["position_mm"]), np.asarray(d["reference_mm"])
    errs = [abs(float(np.mean(y[q] - r[q]))) for s in step_segments(d) if s.t_s >= settle_s for q in [_last_quarter(s)]]
    return max(errs) if errs else math.nan


def run_case(url: str, cylinder: str, controller: str, case: tuple, log: Path, session: Path | None, centre: float):
    """One 30 s run (`prepare_run` as `pneutune run` builds it); (figures, controller description, mean p1 + p2)."""
    from pneutune.loop.clock import FakeClock
    from pneutune.metrics import compute_metrics
    from pneutune.rig import preset
    from pneutune.runtime.log import read_log
    from pneutune.runtime.session import prepare_run

    kind, amp, f = case
    setup = prepare_run(
        controller=controller,
        cylinder=cylinder,
        backend=url,
        arm=True,
        reference=f"{kind}:{amp:g}@{f:g}",
        duration_s=30.0,
        session_path=session,
        centre_mm=None if session is not None else centre,
        clock=FakeClock(),
        log_path=log,
    )
    desc = setup.meta["controller_description"]
    res = setup.runner.run()
    if not res.ok:
        return {"trip": str(res.trip)}, desc, math.nan
    d = read_log(log)
    m = compute_metrics(d, settle_s=10.0, stroke_mm=preset(cylinder).stroke_mm)
    t = np.asarray(d["time_s"])
    late = t >= 10.0
    psum = float(np.nanmean(np.asarray(d["p1_kpa"])[late] + np.asarray(d["p2_kpa"])[late]))
    out = {
        "overshoot_pct": max(float(m["overshoot_up_pct"]), float(m["overshoot_down_pct"])),
        "steady_error_mm": float(m["steady_error_mm"]),
        "steady_max_mm": _steady_max(d, 10.0) if kind == "square" else math.nan,
        "rms_error_mm": float(m["rms_error_mm"]),
        "max_abs_error_mm": float(m["max_abs_error_mm"]),
        "ringing_kpa": float(m["ringing_kpa"]),
    }
    return out, desc, psum


def one_seed(cylinder: str, controller: str, seed: int, tmp: Path, without: bool) -> dict:
    """Commission over a fresh lockstep server, then the cases with (and, `without`, without) the session."""
    from pneutune.loop.clock import FakeClock
    from pneutune.rig import preset
    from pneutune.runtime.commission import prepare_commission
    from pneutune.runtime.session import friction_prior_n
    from pneutune.runtime.session_file import load_session, write_session

    proc, url = _server(cylinder, seed)
    try:
        st = prepare_commission(backend=url, cylinder=cylinder, clock=FakeClock(), log_path=tmp / f"c{seed}.csv")
        result = st.commissioner.run()
        st.logger.close(result.summary())
        if not result.ok:
            return {"fault": str(result.fault or result.trip)}
        sp = tmp / f"s{seed}.json"
        write_session(sp, result.session)
        session = load_session(sp)
        centre = float(session["end"]["mid_mm"])
        p = preset(cylinder)
        out: dict = {"with": {}, "without": {}, "coulomb": []}
        for case in CASES:
            fig, desc, psum = run_case(
                url, cylinder, controller, case, tmp / f"r{seed}_{case[0]}{case[1]:g}.csv", sp, centre
            )
            out["with"][case] = fig
            out["desc"] = desc
            prior = friction_prior_n(session, 0.5 * psum, 0.5 * psum) if math.isfinite(psum) else None
            if prior is not None:
                twin = p.coulomb_n + p.coulomb_n_per_kpa * psum
                out["coulomb"].append((psum, prior[0], prior[1], twin))
        if without:
            for case in CASES:
                fig, _, _ = run_case(
                    url, cylinder, controller, case, tmp / f"n{seed}_{case[0]}{case[1]:g}.csv", None, centre
                )
                out["without"][case] = fig
        return out
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()


KEYS = {
    "square": ("overshoot_pct", "steady_error_mm", "steady_max_mm", "ringing_kpa"),
    "sine": ("rms_error_mm", "max_abs_error_mm", "ringing_kpa"),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--seeds", default="0,1,2", help="the twin's noise seeds (one commissioning each)")
    ap.add_argument("--cylinder", default="lip-seal")
    ap.add_argument("--controller", default="self-tuning")
    ap.add_argument("--no-baseline", action="store_true", help="only the runs from the session")
    ap.add_argument("--keep", default="", help="a folder to keep the sessions and logs in (default: a temporary one)")
    args = ap.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    with tempfile.TemporaryDirectory() as d:
        folder = Path(args.keep or d)
        folder.mkdir(parents=True, exist_ok=True)
        got = {s: one_seed(args.cylinder, args.controller, s, folder, not args.no_baseline) for s in seeds}
    for s, g in got.items():
        if "fault" in g:
            print(f"seed {s}: commissioning failed: {g['fault']}")
    ok = [g for g in got.values() if "fault" not in g]
    if not ok:
        return
    print(f"{args.cylinder}, {args.controller}, seeds {args.seeds}: {ok[0].get('desc', '')}")
    for case in CASES:
        for tag in ("with", "without"):
            rows = [g[tag][case] for g in ok if case in g[tag]]
            if not rows:
                continue
            if any("trip" in r for r in rows):
                print(f"{case[0]} {case[1]:g} mm @ {case[2]:g} Hz  {tag:7s}  trips: {[r.get('trip') for r in rows]}")
                continue
            text = "  ".join(f"{k} " + "/".join(f"{r[k]:.3g}" for r in rows) for k in KEYS[case[0]])
            name = "session" if tag == "with" else "none"
            print(f"{case[0]} {case[1]:g} mm @ {case[2]:g} Hz  {name:7s}  {text}")
    ratios = [max(abs(up / tw - 1), abs(dn / tw - 1)) for g in ok for (_, up, dn, tw) in g["coulomb"]]
    sums = [ps for g in ok for (ps, *_rest) in g["coulomb"]]
    if ratios:
        print(
            f"Coulomb fit vs the twin's at the runs' p1 + p2 ({min(sums):.0f}-{max(sums):.0f} kPa): worst "
            f"{100 * max(ratios):.1f} % off; "
            + json.dumps(
                [[round(ps), round(up, 2), round(dn, 2), round(tw, 2)] for g in ok for (ps, up, dn, tw) in g["coulomb"]]
            )
        )


if __name__ == "__main__":
    main()
