"""Throughput of `pneutune sweep`: local pool against Dask, and against a bare loop of the twin.

In one process: the same study (examples/sweeps/envelope.toml, the default self-tuner, N plants)
as a bare loop of `run_one` (no executor, no journal), then through `run_sweep` on 1 and 2 local
worker processes (joblib/loky), then on a Dask LocalCluster of 1 and 2 worker processes.
Pools and clusters are warmed up first (workers load numba's cache once, ~3 s each), so the
numbers are steady-state throughput.  It also measures the Dask scheduler's task rate (no-op
tasks) and the journal's cost per row, which bound a cluster; from those it projects 64 and 512
cores.  Printed, not asserted.  Goals (issue 10): Dask overhead <= 10 % at 2 workers (ratio
Dask/joblib >= 0.9), parallel efficiency >= 90 % (runs/s per worker against the bare loop).

Both loops (issue 27): ``[sweep] impl = "python"`` (the Python loop, numba twin, Python self-tuner) and ``"c"``
(the whole loop in C), each with its bare loop (runs/s per core, us per sample, real-time factor), its loky and
Dask figures and its Dask/joblib ratio at 2 workers; then the ratio of the C path's runs/s per core to the numba
path's (goal >= 3x) and whether its rows equal the Python loop's on the C parts.

    .venv/bin/python benchmarks/sweep_scaling.py [--runs 40] [--repeat 3] [--impl both|python|c]
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import tempfile
import time
from pathlib import Path

from pneutune.sweep import parse_spec, run_one, run_sweep, sample_plant
from pneutune.sweep.engine import MAX_CHUNK, Journal, _ignore_sigint
from pneutune.sweep.worker import warm_cache

SPEC = Path(__file__).parents[1] / "examples" / "sweeps" / "envelope.toml"


def _noop(x):
    return x


def _spin(n: int) -> int:
    """Pure CPU work (no I/O, no numpy): what two processes can do at once on this machine right now."""
    x = 0
    for i in range(n):
        x = (x * 31 + i) % 1000003
    return x


def _warm_worker(data: dict) -> None:
    """One short run (the worker loads the kernels), then hold the worker so its siblings get a task too."""
    warm_cache(data)
    time.sleep(1.0)


def best(fn, repeat: int) -> float:
    """Shortest wall time (s) of `repeat` calls: the machine's other load only ever slows a run down."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def rate(label: str, runs: int, seconds: float, per_core_of: float | None = None, cores: int = 1) -> float:
    r = runs / seconds
    extra = f"   efficiency {r / (cores * per_core_of) * 100:5.1f} %" if per_core_of else ""
    print(f"{label:<34} {r:7.2f} runs/s  ({runs} runs in {seconds:6.2f} s){extra}")
    return r


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=40, help="plants per measurement (default 40)")
    ap.add_argument("--repeat", type=int, default=3, help="timed repetitions, the best kept (default 3)")
    ap.add_argument("--impl", choices=("both", "python", "c"), default="both", help="the loops measured")
    args = ap.parse_args()
    impls = ("python", "c") if args.impl == "both" else (args.impl,)
    bare_rates = {}
    for impl in impls:
        print(f"== [sweep] impl = {impl!r}")
        bare_rates[impl] = measure(impl, args)
    if len(impls) == 2:
        ratio = bare_rates["c"] / bare_rates["python"]
        print(f"C path / numba path, runs/s per core (bare loop, CPU time)   {ratio:5.2f}x   (goal >= 3x)")
        spec = _spec("c", args.runs)
        same = all(
            _same(run_one(spec.data, i, j), run_one(spec.data, i, j, impl="python", c_parts=True))
            for i in range(min(spec.runs, 8))
            for j in range(len(spec.labels))
        )
        print(f"impl 'c' rows = the Python loop's on the C twin and C self-tuner, bit for bit: {same}")


def _same(a: dict, b: dict) -> bool:
    """Two rows equal, NaN equal to NaN."""
    return all(v == b[k] or (isinstance(v, float) and math.isnan(v) and math.isnan(b[k])) for k, v in a.items())


def _spec(impl: str, runs: int):
    """The shipped envelope spec with [sweep] impl = `impl` and `runs` plants."""
    text = SPEC.read_text().replace("[sweep]", f"[sweep]\nimpl = {impl!r}", 1)
    return parse_spec(text, source=str(SPEC)).with_runs(runs)


def measure(impl: str, args) -> float:
    """Every figure of one loop; returns the bare loop's runs/s per core by CPU time."""
    from distributed import Client, LocalCluster

    spec = _spec(impl, args.runs)
    warm = spec.with_runs(4)
    n = spec.runs * len(spec.labels)
    print(
        f"spec {SPEC.name}: {n} runs of {spec.data['sweep']['duration_s']:g} s, controllers {', '.join(spec.labels)}; "
        f"{os.cpu_count()} cores on this machine"
    )

    for i in range(2):  # numba cache and controller kernels loaded outside the timing
        run_one(spec.data, i, 0)

    def bare_loop() -> None:
        for i in range(spec.runs):
            for j in range(len(spec.labels)):
                run_one(spec.data, i, j)

    c0 = time.process_time()
    bare = rate("bare loop, 1 process", n, best(bare_loop, args.repeat))
    cpu_per_run = (time.process_time() - c0) / (n * args.repeat)  # this process's CPU: what one core pays
    print(f"{'bare loop by CPU time':<34} {1.0 / cpu_per_run:7.2f} runs/s per core  ({cpu_per_run * 1e3:.1f} ms/run)")
    duration = spec.data["sweep"]["duration_s"]
    samples = sum(duration / sample_plant(spec.data, i).params().sample_time for i in range(spec.runs)) / spec.runs
    print(
        f"{'bare loop per sample':<34} {1e6 / (bare * samples):7.1f} us/sample   real-time factor "
        f"{bare * duration:5.0f}x   ({samples:.0f} samples per run on average)"
    )
    from joblib.externals.loky import get_reusable_executor

    pool = get_reusable_executor(max_workers=2, initializer=_ignore_sigint)
    list(pool.map(_spin, [10, 10]))
    t_one = best(lambda: [_spin(3_000_000) for _ in range(2)], args.repeat)
    t_two = best(lambda: list(pool.map(_spin, [3_000_000, 3_000_000])), args.repeat)
    print(
        f"cores available now (2 CPU-bound processes vs 1): {t_one / t_two:4.2f} of 2 "
        "(other jobs on this machine take the rest)"
    )

    with tempfile.TemporaryDirectory() as tmp:
        results = {}
        fresh = iter(range(10**6))  # a new output directory per timed study: nothing to resume

        def study(**kw):
            return lambda: run_sweep(spec, Path(tmp) / f"s{next(fresh)}", report=False, **kw)

        for workers in (1, 2):
            run_sweep(warm, workers=workers)  # warms numba's cache, sizes the reusable loky pool
            # every worker of the pool up and its kernels loaded before the timing (the pool run_sweep uses: the same
            # initializer, or loky would start a new one inside the timing)
            pool_n = get_reusable_executor(max_workers=workers, initializer=_ignore_sigint)
            list(pool_n.map(_warm_worker, [spec.data] * (2 * workers)))
            name = f"run_sweep, {workers} worker{'s' if workers > 1 else ''} (joblib/loky)"
            results[("joblib", workers)] = rate(name, n, best(study(workers=workers), args.repeat), bare, workers)
        for workers in (1, 2):
            with LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address=None,
                silence_logs=logging.ERROR,
            ) as cluster:
                with Client(cluster) as client:
                    client.run(warm_cache, spec.data)  # on every worker: kernels loaded before the timing
                results[("dask", workers)] = rate(
                    f"run_sweep, Dask LocalCluster {workers}",
                    n,
                    best(study(scheduler=cluster.scheduler_address), args.repeat),
                    bare,
                    workers,
                )
                if workers == 2:
                    with Client(cluster) as client:
                        client.gather(client.map(_noop, range(200), pure=False))
                        t0 = time.perf_counter()
                        client.gather(client.map(_noop, range(2000), pure=False))
                        sched_tasks_s = 2000 / (time.perf_counter() - t0)
                        last_dir = Path(tmp) / "with-report"
                        run_sweep(spec, last_dir, scheduler=cluster.scheduler_address, report=False)
        # the client's cost per row: the journal (parquet batches of 32 rows) on rows of this study
        rows = run_sweep(spec.with_runs(2), report=False).to_pylist()
        journal = Journal(Path(tmp) / "journal", spec)
        many = [
            dict(r, plant_id=k // len(rows), controller_index=k % len(rows))
            for k, r in zip(range(3200), rows * 1600, strict=False)
        ]
        t0 = time.perf_counter()
        for k in range(0, len(many), 32):
            journal.add(many[k : k + 32])
            journal.flush()
        journal_per_row_s = (time.perf_counter() - t0) / len(many)
        t0 = time.perf_counter()
        run_sweep(spec, last_dir)  # everything on disk: only the report is written
        report_s = time.perf_counter() - t0
    logging.getLogger("distributed").setLevel(logging.CRITICAL)  # the clusters' shutdown chatter

    ratio = results[("dask", 2)] / results[("joblib", 2)]
    eff = results[("dask", 2)] / (2 * bare)
    print(f"Dask / joblib at 2 workers         {ratio:7.3f}   (goal >= 0.90: Dask overhead <= 10 %)")
    print(f"parallel efficiency, Dask 2        {eff * 100:6.1f} %  (goal >= 90 %)")
    per_run_s = 1.0 / bare
    chunk_runs = MAX_CHUNK
    print(f"Dask scheduler, no-op tasks        {sched_tasks_s:7.0f} tasks/s   (a task carries up to {chunk_runs} runs)")
    print(f"journal per row (client side)      {journal_per_row_s * 1e3:7.3f} ms")
    print(f"report (summary, plots, html)      {report_s:7.2f} s once per study (not in the rates above)")
    for cores in (64, 512):
        compute = cores * bare * eff
        scheduler_cap = sched_tasks_s * chunk_runs
        client_cap = 1.0 / journal_per_row_s
        proj = min(compute, scheduler_cap, client_cap)
        bound = "compute" if proj == compute else "scheduler" if proj == scheduler_cap else "client journal"
        print(
            f"projection {cores:>3} cores                {proj:7.0f} runs/s  (bound: {bound}; compute {compute:.0f}, "
            f"scheduler {scheduler_cap:.0f}, client {client_cap:.0f}; {per_run_s * 1e3:.0f} ms per run)"
        )
    return 1.0 / cpu_per_run


if __name__ == "__main__":
    main()
