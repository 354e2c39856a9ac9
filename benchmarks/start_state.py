"""The no-knowledge default's ±2.5 mm square from the start states a rig leaves it: in process (`pneutune run
--backend sim`, a `FakeClock`), the nominal lip seal, the reference about `--centre` mm (the runtime's approach
along the lift-off ramp), from rest at `--starts` mm with the chambers holding the load (`--rest` kPa off its
balance), or from where a preceding run (`--after`) left the load.

    python benchmarks/start_state.py --seeds 0,1,2 --starts 30,35,40,45,50 [--rest 0] [--case square:2.5@0.25]
    python benchmarks/start_state.py --seeds 0,1,2 --after sine:30@0.5   # as benchmarks/session_path.py's order
    python benchmarks/start_state.py --seeds 0,1,2 --fine '{"hold_start": 0}'   # fine_settings over the default's

`--after CASE`: the twin first runs CASE from each start about the centre (the same default controller, 30 s), then
`SETTLE_S` (1 s) passes under the safe state's volts that run wrote as it ended (what `rig-server --lockstep`
does between two clients: `pneutune.runtime.server_twin.TwinStepping.settle`), and the run starts there, the
noise stream continued.  Per run: its figures after 10 s from its log (`pneutune.metrics.compute_metrics` on the
logged position, as `benchmarks/session_path.py`): worst overshoot up and down, median steady error; and, at the
first step after 10 s, the estimates (a1, b2, the balance, kPa), the command held before it (the fine
positioning's hold, kPa) and the step's first command (kPa).  Then the worst overshoot per start.
Nothing is asserted.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
from pathlib import Path

import numpy as np

from pneutune.runtime.server_twin import SETTLE_S as SETTLE_AFTER_S  # the lockstep server's time between clients

sys.path.insert(0, str(Path(__file__).resolve().parent))
from approach_start import prepare_start, resting_off_balance


def run_one(
    case: str,
    start_mm: float,
    centre_mm: float,
    seed: int,
    log: Path,
    rest_kpa: float = 0.0,
    twin=None,
    keep=None,
    fine: dict | None = None,
) -> dict:
    """One 30 s run; its figures after 10 s.  `rest_kpa`: the fresh twin's chambers hold u' = its balance +
    `rest_kpa`.  `twin` (a `Rig`): start from that twin instead, after `SETTLE_AFTER_S` under the safe volts.
    `keep` (a list): the run's twin is appended to it at the end.  `fine`: the controller's fine_settings."""
    from pneutune.metrics import compute_metrics, step_segments
    from pneutune.rig import preset
    from pneutune.runtime.backends import SimBackend
    from pneutune.runtime.log import read_log

    setup = prepare_start(case, start_mm, centre_mm, seed, log, fine=fine)
    configure, cleanup = SimBackend._on_configure, SimBackend._on_cleanup

    def _configure(self):
        configure(self)
        if twin is not None:  # the previous run's twin, then the time between two runs under the safe state
            self.rig = twin  # (TwinStepping.settle steps a server's twin under its DACs: not this bare Rig)
            for _ in range(int(round(SETTLE_AFTER_S / twin.params.sample_time))):
                twin.step(*self.safe_volts)
            self._fresh = True

    def _cleanup(self):
        if keep is not None:
            keep.append(self.rig)
        cleanup(self)

    SimBackend._on_configure, SimBackend._on_cleanup = _configure, _cleanup  # type: ignore[method-assign]
    try:
        with resting_off_balance(rest_kpa):
            res = setup.runner.run()
    finally:
        SimBackend._on_configure, SimBackend._on_cleanup = configure, cleanup  # type: ignore[method-assign]
    if not res.ok:
        return {"trip": str(res.trip)}
    d = read_log(log)
    m = compute_metrics(d, settle_s=10.0, stroke_mm=preset("lip-seal").stroke_mm)
    t = np.asarray(d["time_s"])
    first = [s for s in step_segments(d) if s.t_s >= 10.0]
    out = {
        "y0_mm": float(d["position_mm"][0]),
        "overshoot_up_pct": float(m["overshoot_up_pct"]),
        "overshoot_down_pct": float(m["overshoot_down_pct"]),
        "steady_error_mm": float(m["steady_error_mm"]),
    }
    if first:
        i = int(np.searchsorted(t, first[0].t_s))
        out.update(
            a1=float(d["a1"][i - 1]),
            b2=float(d["b2"][i - 1]),
            balance_kpa=float(d["balance_kpa"][i - 1]),
            held_kpa=float(d["u_prime_kpa"][i - 1]),
            first_kpa=float(d["u_prime_kpa"][i]),
        )
    return out


def main() -> None:
    """Print one line per (start, rest, seed), then the worst overshoot per start."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--starts", default="30,35,40,45,50", help="mm, the load at rest there (list)")
    ap.add_argument("--centre", type=float, default=40.0, help="mm: the reference's centre (run --centre)")
    ap.add_argument("--case", default="square:2.5@0.25")
    ap.add_argument("--rest", default="0", help="kPa: the chambers' hold at start off the balance (list)")
    ap.add_argument("--after", default="", help="a reference run first from each start (e.g. sine:30@0.5)")
    ap.add_argument("--fine", default="", help='fine_settings as JSON over the default\'s (e.g. {"hold_start": 0})')
    a = ap.parse_args()
    try:
        fine = json.loads(a.fine) if a.fine else None
    except json.JSONDecodeError as exc:
        ap.error(f"--fine is not JSON: {exc}")
    starts, rests = [float(x) for x in a.starts.split(",")], [float(x) for x in a.rest.split(",")]
    seeds = [int(x) for x in a.seeds.split(",")]
    worst: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as td:
        tmp = Path(td)
        for start, rest, seed in ((s, o, k) for s in starts for o in rests for k in seeds):
            twin = None
            if a.after:
                kept: list = []
                run_one(a.after, start, a.centre, seed, tmp / "pre.csv", rest, keep=kept, fine=fine)
                twin = kept[0]
            fig = run_one(a.case, start, a.centre, seed, tmp / "run.csv", rest, twin=twin, fine=fine)
            head = f"start={start:g}{' after ' + a.after if a.after else ''} rest={rest:+g} seed={seed}"
            text = " ".join(
                f"{k}={v:.4g}" if isinstance(v, float) and math.isfinite(v) else f"{k}={v}" for k, v in fig.items()
            )
            print(f"{head}: {text}", flush=True)
            key = f"start={start:g} rest={rest:+g}"
            ov = max(fig.get("overshoot_up_pct", math.inf), fig.get("overshoot_down_pct", math.inf))
            worst[key] = max(worst.get(key, 0.0), ov)
    for key, ov in worst.items():
        print(f"{key}{' after ' + a.after if a.after else ''}: worst overshoot {ov:.1f} % (seeds {a.seeds})")


if __name__ == "__main__":
    main()
