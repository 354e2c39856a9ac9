"""Issues 21/22: the start a lab engineer meets — `pneutune run` in process (`--backend sim`, a `FakeClock`) on the
nominal lip seal, the default self-tuner, the load at rest at `--start` mm and the reference about `--centre` mm
(the runtime's approach along the lift-off ramp), without and with a session.

    python benchmarks/approach_start.py --seeds 0,1,2 --starts 40,44.3,35.7 [--session PATH] [--case square:2.5@0.25]

Per seed and start: one 30 s run (`prepare_run` as `pneutune run --centre` / `--session` builds it), figures after
10 s from its log (`pneutune.metrics.compute_metrics` on the logged position): worst overshoot both ways, median
steady error, max |error| (a sine's), and the balance estimate at the end.  With `--commission`, a session is first
made in process (`prepare_commission` on the sim backend, seed 0, vented on the bottom stop) and written there.
Nothing is asserted.
"""

from __future__ import annotations

import argparse
import math
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np


def prepare_start(
    case: str, start: float, centre: float, seed: int, log: Path, session: Path | None = None, fine: dict | None = None
) -> Any:
    """The 30 s `pneutune run` in process (`prepare_run` as `pneutune run --centre` / `--session` builds it): the
    default self-tuner on the nominal lip seal's sim twin, a `FakeClock`, the load at rest at `start` mm, the
    reference `case` about `centre` mm, logged to `log`; `fine`: its ``fine_settings`` (``run --controller-args``).
    Also `benchmarks/start_state.py`'s."""
    from pneutune.loop.clock import FakeClock
    from pneutune.runtime.session import prepare_run

    return prepare_run(
        controller="self-tuning",
        cylinder="lip-seal",
        backend="sim",
        reference=case,
        duration_s=30.0,
        realtime=False,
        seed=seed,
        start_position_mm=start,
        session_path=session,
        centre_mm=centre,
        clock=FakeClock(),
        log_path=log,
        controller_args={"fine_settings": fine} if fine else None,
    )


@contextmanager
def resting_off_balance(rest_kpa: float) -> Iterator[None]:
    """Within it a twin's `Rig.reset` sets its chambers to hold u' = its balance + `rest_kpa` (a load a seal holds
    anywhere within its breakaway: where an earlier run left it).  Also `benchmarks/start_state.py`'s."""
    from pneutune.rig.rig import Rig

    prop, reset = Rig.balance_kpa, Rig.reset

    def biased_reset(self, *args, **kwargs):  # the reset's set-points only: the twin's physics keep its balance
        Rig.balance_kpa = property(lambda s: prop.fget(s) + rest_kpa)  # type: ignore[method-assign]
        try:
            return reset(self, *args, **kwargs)
        finally:
            Rig.balance_kpa = prop  # type: ignore[method-assign]

    Rig.reset = biased_reset  # type: ignore[method-assign]
    try:
        yield
    finally:
        Rig.reset = reset  # type: ignore[method-assign]


def run_one(case: str, start: float, centre: float, seed: int, session: Path | None, log: Path, rest: float) -> dict:
    """One 30 s run; its figures after 10 s.  `rest` (kPa): the twin's chambers at start hold u' = its balance +
    `rest` (`resting_off_balance`)."""
    from pneutune.metrics import compute_metrics
    from pneutune.rig import preset
    from pneutune.runtime.log import read_log

    setup = prepare_start(case, start, centre, seed, log, session)
    with resting_off_balance(rest):
        res = setup.runner.run()
    if not res.ok:
        return {"trip": str(res.trip)}
    d = read_log(log)
    m = compute_metrics(d, settle_s=10.0, stroke_mm=preset("lip-seal").stroke_mm)
    bal = np.asarray(d["balance_kpa"])
    return {
        "overshoot_pct": max(float(m["overshoot_up_pct"]), float(m["overshoot_down_pct"])),
        "steady_error_mm": float(m["steady_error_mm"]),
        "max_abs_error_mm": float(m["max_abs_error_mm"]),
        "balance_kpa": float(bal[np.isfinite(bal)][-1]),
    }


def commission(path: Path, tmp: Path) -> Path:
    """A session made in process on the sim twin (seed 0, vented on the bottom stop), written to `path`."""
    from pneutune.loop.clock import FakeClock
    from pneutune.runtime.commission import prepare_commission
    from pneutune.runtime.session_file import write_session

    st = prepare_commission(backend="sim", cylinder="lip-seal", clock=FakeClock(), log_path=tmp / "c.csv")
    result = st.commissioner.run()
    st.logger.close(result.summary())
    if not result.ok:
        raise SystemExit(f"commissioning failed: {result.fault or result.trip}")
    write_session(path, result.session)
    return path


def main() -> None:
    """Print one line per (start, seed)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--starts", default="40,44.3,35.7")
    ap.add_argument("--centre", type=float, default=40.0)
    ap.add_argument("--case", default="square:2.5@0.25")
    ap.add_argument("--rest", default="0", help="kPa: the chambers' hold at start off the balance (list)")
    ap.add_argument("--session", type=Path, default=None)
    ap.add_argument("--commission", action="store_true", help="make the session first (written to --session)")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as td:
        tmp = Path(td)
        session = a.session
        if a.commission:
            session = commission(a.session or tmp / "s.json", tmp)
        starts, rests, seeds = ([float(x) for x in v.split(",")] for v in (a.starts, a.rest, a.seeds))
        for start, rest, seed in ((s, o, int(k)) for s in starts for o in rests for k in seeds):
            fig = run_one(a.case, start, a.centre, seed, session, tmp / f"r{seed}.csv", rest)
            line = " ".join(
                f"{k}={v:.4g}" if isinstance(v, float) and math.isfinite(v) else f"{k}={v}" for k, v in fig.items()
            )
            head = f"start={start:g} rest={rest:+g} seed={seed} {a.case} session={session is not None}"
            print(f"{head}: {line}", flush=True)


if __name__ == "__main__":
    main()
