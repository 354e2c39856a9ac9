"""What a browser on the dashboard costs the loop (issue 15), printed; nothing asserted.

    python benchmarks/dashboard_load.py [--seconds 10] [--rate-hz 1000] [--browsers 0,1,3] [--rounds 2]

Each configuration is one `pneutune run` (paced sim, P controller, real time) of the same
length on the same machine: without a dashboard, then with ``--dashboard`` and 0, 1 or 3 pages
of headless Chromium (Playwright, the system's Chromium) connected for the whole run.  Rounds
interleave the configurations with the order rotated, so a machine that gets busier over time
does not favour one of them.  From the log: p50 / p99 / max period error and overruns; from the
pages: the view latency (sample left the loop -> message handled by the page, same machine's
clock), median and p95.  Goals (issue 15): no overrun added, p99 within 5 % of the unconnected
run's, median view latency <= 100 ms.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from pneutune.runtime.log import read_log

CLI = [sys.executable, "-m", "pneutune.cli"]


def one_run(
    seconds: float, rate_hz: float, pages: int | None, browser, tmp: Path, tag: str, rt_priority: int = 0
) -> dict:
    """One run; `pages` None = no dashboard at all."""
    log = tmp / f"{tag}.csv"
    args = [
        *CLI,
        "run",
        "--controller",
        "p",
        "--reference",
        "sine:5@0.5",
        "--duration",
        str(seconds),
        "--sample-time",
        str(1.0 / rate_hz),
        "--log",
        str(log),
        "--quiet",
    ]
    if pages is not None:
        args += ["--dashboard", "0"]
    if rt_priority:
        cfg = tmp / "rt.toml"
        cfg.write_text(f"[loop]\nrt_priority = {rt_priority}\n")
        args += ["--config", str(cfg)]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    opened, context = [], None
    if pages is not None:
        url = None
        for line in proc.stderr:
            m = re.search(r"dashboard: (http\S+)", line)
            if m:
                url = m.group(1)
                break
        if url and pages:
            context = browser.new_context()
            for _ in range(pages):
                p = context.new_page()
                p.goto(url)
                opened.append(p)
    _, err = proc.communicate(timeout=seconds * 3 + 60)
    if not log.exists():
        raise SystemExit(f"the run failed: {err.strip()[-800:]}")
    lat = []
    for p in opened:
        try:
            p.wait_for_function("window.__dash.ended() !== null", timeout=20_000)
        except Exception:  # noqa: BLE001 - a page that missed the end still has its latencies
            pass
        lat += p.evaluate("window.__dash.latencies()")
    if context is not None:
        context.close()
    rows = read_log(log)
    pe = rows["period_error_s"]
    pe = np.abs(pe[np.isfinite(pe)])
    return {
        "p50_us": float(np.percentile(pe, 50) * 1e6),
        "p99_us": float(np.percentile(pe, 99) * 1e6),
        "max_ms": float(pe.max() * 1e3),
        "overruns": int(rows["overruns"][-1]),
        "samples": len(rows["time_s"]),
        "lat_ms": [x * 1e3 for x in lat],
        "load": os.getloadavg()[0],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--rate-hz", type=float, default=1000.0)
    ap.add_argument(
        "--browsers", default="0,1,3", help="page counts with --dashboard (a run without it is always measured)"
    )
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument(
        "--rt-priority", type=int, default=0, help="[loop] rt_priority of the runs (SCHED_FIFO; needs root)"
    )
    a = ap.parse_args()
    counts = [int(x) for x in a.browsers.split(",") if x.strip()]
    configs: list[int | None] = [None, *counts]
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    from playwright.sync_api import sync_playwright

    results: dict = {c: [] for c in configs}
    with sync_playwright() as pw, tempfile.TemporaryDirectory() as tmp:
        browser = pw.chromium.launch(executable_path=chromium, args=["--no-sandbox", "--disable-gpu"])
        for r in range(a.rounds):
            order = configs[r % len(configs) :] + configs[: r % len(configs)]
            for c in order:
                res = one_run(a.seconds, a.rate_hz, c, browser, Path(tmp), f"r{r}_{c}", a.rt_priority)
                results[c].append(res)
                label = "no dashboard" if c is None else f"{c} page(s)"
                print(
                    f"round {r + 1}: {label:>13}: p99 {res['p99_us']:8.1f} us, "
                    f"max {res['max_ms']:6.2f} ms, overruns {res['overruns']:4d}, load {res['load']:.1f}",
                    flush=True,
                )
                time.sleep(0.5)
        browser.close()
    print(
        f"\n{a.seconds:g} s runs at {a.rate_hz:g} Hz (paced sim, P), {a.rounds} round(s), interleaved; "
        f"{os.cpu_count()} CPUs"
    )
    base = statistics.median(x["p99_us"] for x in results[None])
    base_ovr = statistics.median(x["overruns"] for x in results[None])
    print(
        f"{'configuration':>16} | {'p50 us':>7} | {'p99 us (median of rounds)':>26} | {'p99 / none':>10} | "
        f"{'overruns':>8} | view latency median / p95"
    )
    for c in configs:
        rs = results[c]
        p99 = statistics.median(x["p99_us"] for x in rs)
        p50 = statistics.median(x["p50_us"] for x in rs)
        ovr = statistics.median(x["overruns"] for x in rs)
        lat = sorted(v for x in rs for v in x["lat_ms"])
        lat_s = f"{lat[len(lat) // 2]:.1f} / {lat[int(len(lat) * 0.95)]:.1f} ms" if lat else "-"
        name = "no dashboard" if c is None else f"dashboard, {c} page{'s' if c != 1 else ''}"
        print(f"{name:>16} | {p50:7.1f} | {p99:26.1f} | {p99 / base:10.2f} | {ovr:8g} | {lat_s}")
    print(
        f"goals: overruns not above {base_ovr:g} (no dashboard), p99 within 5 % of {base:.1f} us, "
        "view latency median <= 100 ms"
    )


if __name__ == "__main__":
    main()
