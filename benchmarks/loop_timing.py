"""Loop timing of `pneutune.runtime` (printed, not asserted).

1. 1 kHz on the paced sim backend (P control, the twin re-timed to 1 ms steps): p50 / p99 /
   max period error, wake latency, compute time, overruns.   Goal: p99 period error <= 200 us.
2. 100 Hz on the paced sim backend: overruns.                   Goal: 0 overruns.
3. The self-tuning controller over Modbus TCP on loopback against `pneutune rig-server`
   at the preset's sample rate: p50 / p99 / max I/O round trip. Goal: p99 <= 2 ms.
4. The client's per-sample cost against the protocol's: the backend's read + write round
   trip beside a bare third-party client (pyModbusTCP: FC3 of the same 8 registers, FC16 of
   the same 4) and pymodbus' sync client, interleaved on the same server in the same run
   (the order alternates: the first request after a pause pays the server's wake-up).
   Goal: median <= 1.2 x the bare client's.
5. The runner's added period error over the machine's floor: a bare deadline loop (same
   clock, same period, no work) and the runner (paced sim, P control) in alternating 1 s
   chunks of the same run.  Goal: p99 added <= 50 us.

Period error = measured interval between consecutive wake-ups minus the nominal period.
The loop sleeps to ~`spin_s` before each absolute deadline and busy-waits the rest (the
usual way to sub-millisecond jitter in Python): at 1 kHz that is one core spinning.

    python benchmarks/loop_timing.py [--seconds 60] [--spin-ms 1.0] [--rt-priority 0]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from pneutune.runtime.config import load_rig_config
from pneutune.runtime.log import read_log
from pneutune.runtime.session import prepare_run


def _us(x) -> str:
    return f"{x * 1e6:8.1f} us"


def _stats(name: str, x: np.ndarray) -> str:
    x = np.abs(x[np.isfinite(x)])
    return f"{name:<22} p50 {_us(np.percentile(x, 50))}  p99 {_us(np.percentile(x, 99))}  max {_us(x.max())}"


def spin_probe(seconds: float = 2.0, gap_s: float = 200e-6) -> None:
    """Print how often a bare spin loop loses the CPU for more than `gap_s`: the machine's floor."""
    gaps = []
    last = t0 = time.perf_counter()
    while last - t0 < seconds:
        now = time.perf_counter()
        if now - last > gap_s:
            gaps.append(now - last)
        last = now
    g = np.array(gaps) if gaps else np.zeros(1)
    print(
        f"machine floor: a bare spin loop lost the CPU > {gap_s * 1e6:.0f} us {len(gaps)} times in {seconds:g} s "
        f"(max {g.max() * 1e3:.2f} ms): no loop here can beat that"
    )


def paced_sim(rate_hz: float, seconds: float, spin_s: float, tmp: Path, rt_priority: int = 0) -> dict:
    """Run P control on the paced sim backend at `rate_hz` for `seconds`; returns the numbers."""
    cfg = load_rig_config()
    cfg = dataclasses.replace(cfg, loop=dataclasses.replace(cfg.loop, spin_s=spin_s, rt_priority=rt_priority))
    log = tmp / f"sim_{int(rate_hz)}hz.csv"
    setup = prepare_run(
        controller="p",
        backend="sim",
        reference="step:2",
        duration_s=seconds,
        sample_time_s=1.0 / rate_hz,
        config=cfg,
        log_path=log,
        realtime=True,
    )
    res = setup.runner.run()
    d = read_log(log)
    sched = setup.runner.rt_note or "normal scheduling"
    print(
        f"\n== paced sim, {rate_hz:g} Hz, {seconds:g} s, {sched} "
        f"({res.samples} samples{'' if res.ok else ', STOPPED: ' + str(res.trip)})"
    )
    print(_stats("period error", d["period_error_s"]))
    print(_stats("wake latency", d["wake_latency_s"]))
    print(_stats("compute time", d["compute_time_s"]))
    print(f"{'overruns':<22} {res.overruns}")
    return {"p99_period_error_s": float(np.nanpercentile(np.abs(d["period_error_s"]), 99)), "overruns": res.overruns}


def modbus_str(seconds: float, tmp: Path) -> dict:
    """The STR over Modbus loopback against a rig-server subprocess; returns the round-trip numbers."""
    srv = subprocess.Popen(
        [sys.executable, "-m", "pneutune.cli", "rig-server", "--port", "0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = srv.stdout.readline()
        m = re.search(r" on 127\.0\.0\.1:(\d+) ", line)
        if not m:
            raise RuntimeError(f"rig-server did not start: {line!r}")
        log = tmp / "modbus.csv"
        setup = prepare_run(
            controller="self-tuning",
            backend=f"modbus://127.0.0.1:{m.group(1)}",
            arm=True,
            reference="sine:5@0.2",
            duration_s=seconds,
            log_path=log,
        )
        res = setup.runner.run()
    finally:
        os.kill(srv.pid, signal.SIGINT)
        srv.communicate(timeout=10)
    d = read_log(log)
    period = setup.runner.scheduler.period_s
    print(
        f"\n== self-tuning over Modbus TCP loopback, {1 / period:.1f} Hz, {seconds:g} s "
        f"({res.samples} samples{'' if res.ok else ', STOPPED: ' + str(res.trip)})"
    )
    print(_stats("read round trip", d["io_read_s"]))
    print(_stats("write round trip", d["io_write_s"]))
    print(_stats("compute (incl. I/O)", d["compute_time_s"]))
    print(_stats("period error", d["period_error_s"]))
    print(f"{'overruns / I/O misses':<22} {res.overruns} / {res.io_misses}")
    fin = res.last
    print(
        f"{'final estimates':<22} a1 {fin.get('a1', float('nan')):.3f}  b2 {fin.get('b2', float('nan')):.4f}  "
        f"balance {fin.get('balance_kpa', float('nan')):.1f} kPa (true {setup.params.nominal_balance_kpa:.1f})"
    )
    return {
        "p99_read_s": float(np.nanpercentile(d["io_read_s"], 99)),
        "p99_write_s": float(np.nanpercentile(d["io_write_s"], 99)),
    }


def client_vs_bare(seconds: float) -> dict:
    """Measurement 4: read + write round trips of the backend, pymodbus and pyModbusTCP, interleaved."""
    from pymodbus.client import ModbusTcpClient as PymodbusClient
    from pyModbusTCP.client import ModbusClient

    from pneutune.control import ValveMap
    from pneutune.rig import AIRPEL
    from pneutune.runtime.backends import ModbusBackend, floats_to_registers

    srv = subprocess.Popen(
        [sys.executable, "-m", "pneutune.cli", "rig-server", "--port", "0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        port = int(re.search(r" on 127\.0\.0\.1:(\d+) ", srv.stdout.readline()).group(1))
        safe = ValveMap.for_rig(AIRPEL, choked=False).volts(AIRPEL.nominal_balance_kpa)
        be = ModbusBackend("127.0.0.1", port, load_rig_config(), safe, timeout_s=0.5)
        be.configure()
        be.activate()
        bare = ModbusClient(host="127.0.0.1", port=port, auto_open=True, timeout=0.5)
        bare.open()
        pym = PymodbusClient("127.0.0.1", port=port, timeout=0.5, retries=0)
        pym.connect()
        regs = floats_to_registers(safe)

        def ours():
            be.read()
            be.write(*safe)

        def third():
            bare.read_holding_registers(0, 8)
            bare.write_multiple_registers(1000, regs)

        def pymodbus_():
            pym.read_holding_registers(0, count=8, device_id=1)
            pym.write_registers(1000, regs, device_id=1)

        fns = {"pneutune backend": ours, "pyModbusTCP (bare)": third, "pymodbus sync client": pymodbus_}
        times: dict[str, list[float]] = {k: [] for k in fns}
        order = list(fns)
        t_end = time.perf_counter() + seconds
        k = 0
        while time.perf_counter() < t_end:
            k += 1
            for name in order[k % 3 :] + order[: k % 3]:  # rotate who goes first after the pause
                t0 = time.perf_counter()
                fns[name]()
                times[name].append(time.perf_counter() - t0)
            time.sleep(0.002)
        be.cleanup()
        bare.close()
        pym.close()
    finally:
        os.kill(srv.pid, signal.SIGINT)
        srv.communicate(timeout=10)
    print(f"\n== read + write round trip on one rig-server, interleaved ({k} rounds, {seconds:g} s)")
    for name, x in times.items():
        print(_stats(name, np.array(x)))
    med = {n: float(np.median(x)) for n, x in times.items()}
    return {
        "ratio": med["pneutune backend"] / med["pyModbusTCP (bare)"],
        "pymodbus_ratio": med["pymodbus sync client"] / med["pyModbusTCP (bare)"],
        "medians_s": med,
    }


def runner_over_floor(rate_hz: float, seconds: float, spin_s: float, tmp: Path, chunks: int = 6) -> dict:
    """Measurement 5: p99 period error of the runner minus a bare deadline loop's, alternating chunks."""
    from pneutune.loop.clock import DeadlineScheduler, MonotonicClock

    period = 1.0 / rate_hz
    chunk_s = max(0.5, seconds / (2 * chunks))
    bare_err, run_err = [], []
    cfg = load_rig_config()
    cfg = dataclasses.replace(cfg, loop=dataclasses.replace(cfg.loop, spin_s=spin_s))
    for i in range(chunks):
        sched = DeadlineScheduler(period, MonotonicClock(spin_s), "warn")
        sched.start()
        for _ in range(int(chunk_s * rate_hz)):
            tick = sched.wait()
            bare_err.append(tick.period_error_s)
            sched.finish(tick)
        log = tmp / f"floor_{i}.csv"
        setup = prepare_run(
            controller="p",
            backend="sim",
            reference="step:2",
            duration_s=chunk_s,
            sample_time_s=period,
            config=cfg,
            log_path=log,
            realtime=True,
        )
        setup.runner.run()
        run_err.extend(read_log(log)["period_error_s"])
    b, r = np.abs(np.array(bare_err)), np.abs(np.array(run_err))
    b, r = b[np.isfinite(b)], r[np.isfinite(r)]
    print(f"\n== runner over the machine's floor, {rate_hz:g} Hz, {chunks} x {chunk_s:g} s chunks of each, alternating")
    print(_stats("bare deadline loop", b))
    print(_stats("runner (paced sim, P)", r))
    added = {q: float(np.percentile(r, q) - np.percentile(b, q)) for q in (50, 99)}
    print(f"{'added':<22} p50 {_us(added[50])}  p99 {_us(added[99])}")
    return {"added_p99_s": added[99], "added_p50_s": added[50]}


def main() -> None:
    """Run the three measurements and print them against the goals."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=60.0, help="length of each measurement (s), default 60")
    ap.add_argument("--spin-ms", type=float, default=1.0, help="busy-wait tail before each deadline (ms), default 1")
    ap.add_argument(
        "--rt-priority",
        type=int,
        default=0,
        help="SCHED_FIFO priority for the sim loops (needs root; holds a core), default 0 = normal",
    )
    ap.add_argument(
        "--only",
        default="sim,modbus,client,floor",
        help="comma-separated subset of sim (1 and 2), modbus (3), client (4), floor (5); default all",
    )
    args = ap.parse_args()
    only = set(args.only.split(","))
    if not args.seconds > 0:
        ap.error("--seconds must be > 0")
    print(
        f"loop timing, {args.seconds:g} s per measurement, busy-wait tail {args.spin_ms:g} ms, "
        f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}"
    )
    spin_probe()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        if "sim" in only:
            k1 = paced_sim(1000.0, args.seconds, args.spin_ms * 1e-3, tmp, args.rt_priority)
            k100 = paced_sim(100.0, args.seconds, args.spin_ms * 1e-3, tmp, args.rt_priority)
        if "modbus" in only:
            mb = modbus_str(args.seconds, tmp)
        if "client" in only:
            cb = client_vs_bare(min(args.seconds, 20.0))
        if "floor" in only:
            fl = runner_over_floor(1000.0, min(args.seconds, 12.0), args.spin_ms * 1e-3, tmp)
    print("\n== against the goals")
    if "sim" in only:
        print(f"p99 period error at 1 kHz  {k1['p99_period_error_s'] * 1e6:8.1f} us   (goal <= 200 us)")
        print(f"overruns at 100 Hz         {k100['overruns']:8d}      (goal 0)")
    if "modbus" in only:
        print(
            f"p99 Modbus round trip      {max(mb['p99_read_s'], mb['p99_write_s']) * 1e3:8.3f} ms   "
            "(goal <= 2 ms; read "
            f"{mb['p99_read_s'] * 1e3:.3f}, write {mb['p99_write_s'] * 1e3:.3f})"
        )
    if "client" in only:
        print(
            f"client / bare client       {cb['ratio']:8.2f} x    (goal <= 1.2 x median; pymodbus' sync client "
            f"{cb['pymodbus_ratio']:.2f} x)"
        )
    if "floor" in only:
        print(
            f"runner over the floor      {fl['added_p99_s'] * 1e6:8.1f} us   (goal p99 <= 50 us at 1 kHz; p50 "
            f"{fl['added_p50_s'] * 1e6:.1f} us)"
        )


if __name__ == "__main__":
    main()
