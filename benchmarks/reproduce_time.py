"""Wall time of the full `pneutune reproduce` (all figures, both cylinders), printed, not asserted.

Runs the real command in a fresh process twice: the first run may pay numba's one-off
compilation into its on-disk cache; the second is what a user sees on every later run.
Goal (issue 4): <= 60 s on a 2-core machine.
"""

from __future__ import annotations

import resource
import subprocess
import sys
import tempfile
import time

GOAL_S = 60.0


def main() -> None:
    """Time two full reproductions and print each against the goal."""
    for label in ("first run (may compile)", "warm run"):
        with tempfile.TemporaryDirectory() as out:
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            t0 = time.perf_counter()
            r = subprocess.run(
                [sys.executable, "-m", "pneutune.cli", "reproduce", "--out", out], capture_output=True, text=True
            )
            wall = time.perf_counter() - t0
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
        # CPU time (user + system of the command and the processes it starts): near the wall time of a machine
        # that runs nothing else (less where processes run in parallel), whatever else shares this one
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        status = "ok" if r.returncode == 0 else f"FAILED ({r.returncode}): {r.stderr.strip()[-300:]}"
        print(
            f"reproduce {label:<24} {wall:6.1f} s wall, {cpu:6.1f} s CPU   goal <= {GOAL_S:.0f} s   "
            f"ratio {wall / GOAL_S:.2f}   {status}"
        )


if __name__ == "__main__":
    main()
