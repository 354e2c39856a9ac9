"""Runs over `rig-server --lockstep` while the machine is loaded: do they repeat, and which timeout fires?

Per trial: `--load N` busy-loop processes (nice 0, each ended after the trial; none outlives the script), a fresh
`rig-server --lockstep --seed K`, one armed run (`prepare_run`, a `FakeClock`: the physics and the loop's time do not
depend on this machine, only the transport's timeouts do) of `--reference` for `--duration` s.  Prints per trial the
I/O misses, the first failed exchange's message (which timeout fired, and at what sample time), the loop's read
timeout and whether the log (every column but the measured I/O durations `io_read_s`, `io_write_s`) equals the first
trial's byte for byte.  `--today` runs the client as before the lockstep patience (it does not read the server's
LOCKSTEP_STEP_S: the per-sample timeout against the lockstep server too).  Nothing is asserted.

    python benchmarks/lockstep_load.py --load 2 --trials 3 [--today] [--reply-delay 30:0.05]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "runtime"))
from _runtime_helpers import ServerProcess, log_without_io_times

from pneutune.loop.clock import FakeClock
from pneutune.runtime.log import read_log
from pneutune.runtime.modbus_backend import ModbusBackend
from pneutune.runtime.session import prepare_run


def _spin(stop_at: float) -> None:
    """A busy loop until `stop_at` (time.time()): one core's worth of load, bounded."""
    while time.time() < stop_at:
        pass


def trial(args, k: int, tmp: Path) -> tuple[str, str]:
    """One loaded run; (its line, its log without the I/O durations)."""
    extra = ("--reply-delay", args.reply_delay) if args.reply_delay else ()
    srv = ServerProcess("--lockstep", "--seed", str(args.seed), *extra)
    spinners = [mp.Process(target=_spin, args=(time.time() + args.max_s,), daemon=True) for _ in range(args.load)]
    for p in spinners:
        p.start()
    try:
        log = tmp / f"t{k}.csv"
        setup = prepare_run(
            controller=args.controller,
            backend=srv.url,
            arm=True,
            reference=args.reference,
            duration_s=args.duration,
            seed=args.seed,
            clock=FakeClock(),
            log_path=log,
        )
        be = setup.backend
        errors: list[str] = []
        inner_read, inner_write = be._read, be._write

        def read():
            try:
                return inner_read()
            except OSError as exc:
                errors.append(f"read at {setup.runner.clock.now():.3f} s: {exc}")
                raise

        def write(u1, u2):
            try:
                inner_write(u1, u2)
            except OSError as exc:
                errors.append(f"write at {setup.runner.clock.now():.3f} s: {exc}")
                raise

        be._read, be._write = read, write
        res = setup.runner.run()
        d = read_log(log)
        misses = int((d["supervisor_state"] == "io-miss").sum())
        assert isinstance(be, ModbusBackend)
        line = (
            f"trial {k}: {'ok' if res.ok else f'trip {res.trip}'}; {len(d['time_s'])} rows, {misses} io-miss, "
            f"loop timeout {be.loop_timeout_s * 1e3:.1f} ms, lockstep step {be.lockstep_step_s * 1e3:.1f} ms"
            + (f"; first failure: {errors[0]}" if errors else "")
        )
        return line, log_without_io_times(log)
    finally:
        for p in spinners:
            p.terminate()
            p.join(5)
        srv.stop()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--load", type=int, default=2, help="busy-loop processes during each trial")
    ap.add_argument("--trials", type=int, default=3)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--controller", default="self-tuning")
    ap.add_argument("--reference", default="square:5@0.25")
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--reply-delay", default=None, help="the server's MS:FRACTION late replies")
    ap.add_argument("--today", action="store_true", help="the client before the lockstep patience (per-sample timeout)")
    ap.add_argument("--max-s", type=float, default=300.0, help="a busy loop ends after this long whatever happens")
    a = ap.parse_args()
    if a.today:
        ModbusBackend._read_lockstep = lambda self: None  # type: ignore[method-assign]
    first = None
    with tempfile.TemporaryDirectory() as d:
        for k in range(a.trials):
            line, text = trial(a, k, Path(d))
            first = text if first is None else first
            print(f"{line}; log {'identical to trial 0' if text == first else 'DIFFERS from trial 0'}", flush=True)


if __name__ == "__main__":
    main()
