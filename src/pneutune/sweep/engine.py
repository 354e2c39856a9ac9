"""Running a study: the tasks, the executors (in-process, joblib/loky, Dask distributed), the journal.

Layout of an output directory::

    DIR/spec.json        the checked spec (what the rows were computed from)
    DIR/spec.toml        the TOML it was read from, when there was one
    DIR/batches/*.parquet  the journal: rows as they arrive, one file per batch, written
                         atomically (temporary file + rename), so a killed study loses at most
                         the rows not yet flushed
    DIR/runs.parquet     every row, sorted by plant then controller (rebuilt from the journal)
    DIR/summary.json, DIR/index.html, DIR/*.png   the summary and the report

Re-running into DIR skips every (plant, controller) already in the journal; a spec whose rows
would differ (anything but `EXECUTION_KEYS`) is refused.
"""

from __future__ import annotations

import json
import logging
import os
import subprocess
import sys
import time
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from pneutune.errors import ConfigError
from pneutune.sweep.spec import FORMAT, SweepSpec, load_spec, parse_spec
from pneutune.sweep.worker import parse_run_id, row_schema, run_chunk, run_one

#: Most runs sent to a worker in one task (~0.5 s of work: the scheduler's few ms per task stay small).
MAX_CHUNK = 8


def _as_spec(spec) -> SweepSpec:
    """A SweepSpec from itself, a path (a Path, or a str ending in .toml), TOML text or a dict."""
    if isinstance(spec, os.PathLike) or (isinstance(spec, str) and "\n" not in spec and spec.endswith(".toml")):
        return load_spec(spec)
    return parse_spec(spec)


def _first_difference(a, b, path: str = "") -> str:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if a.get(k) != b.get(k):
                return _first_difference(a.get(k), b.get(k), f"{path}.{k}" if path else k)
    return f"{path}: {json.dumps(a)} there, {json.dumps(b)} here"


class Journal:
    """The rows of a study on disk (module docstring): what is done, and appending batches."""

    def __init__(self, out_dir: Path, spec: SweepSpec) -> None:
        self.dir = Path(out_dir)
        self.batches = self.dir / "batches"
        self.schema = row_schema(spec.data)
        stored = self.dir / "spec.json"
        try:
            self.batches.mkdir(parents=True, exist_ok=True)
            if stored.exists():
                old = SweepSpec(json.loads(stored.read_text(encoding="utf-8")))
                if old.identity() != spec.identity():
                    raise ConfigError(
                        f"--out {self.dir} holds a study of another spec ("
                        f"{_first_difference(old.identity(), spec.identity())}); "
                        "choose another --out or remove it"
                    )
            elif any(self.batches.iterdir()):
                raise ConfigError(
                    f"--out {self.dir} has batches/ but no spec.json: not a sweep directory this "
                    "pneutune wrote; choose another --out"
                )
            _atomic_write(stored, spec.to_json().encode("utf-8"))
            if spec.text is not None:
                _atomic_write(self.dir / "spec.toml", spec.text.encode("utf-8"))
        except json.JSONDecodeError as exc:
            raise ConfigError(f"--out {self.dir}: spec.json is not valid JSON ({exc}); choose another --out") from None
        except OSError as exc:
            raise OSError(f"cannot write to --out {self.dir}: {exc.strerror or exc}") from None
        self._rows: dict[tuple[int, int], dict] = {}
        self._next = 0
        for f in self.batches.glob("*.tmp"):
            f.unlink()  # a batch whose writing was cut short: its rows were never counted as done
        for f in sorted(self.batches.glob("*.parquet")):
            if not f.stem.isdigit():
                continue
            self._next = max(self._next, int(f.stem) + 1)
            for row in pq.read_table(f).to_pylist():
                self._rows.setdefault((row["plant_id"], row["controller_index"]), row)
        self._pending: list[dict] = []

    @property
    def done(self) -> set[tuple[int, int]]:
        """(plant_id, controller_index) of every row on disk or pending."""
        return set(self._rows)

    def add(self, rows: Iterable[dict]) -> None:
        """Keep rows for the next `flush` (a row already held is ignored: no duplicates)."""
        for row in rows:
            key = (row["plant_id"], row["controller_index"])
            if key not in self._rows:
                self._rows[key] = row
                self._pending.append(row)

    @property
    def pending(self) -> int:
        """Rows not yet on disk."""
        return len(self._pending)

    def flush(self) -> None:
        """Write the pending rows as the next batch file (atomically)."""
        if not self._pending:
            return
        table = pa.Table.from_pylist(self._pending, schema=self.schema)
        path = self.batches / f"{self._next:06d}.parquet"
        tmp = path.with_suffix(".tmp")
        pq.write_table(table, tmp)
        os.replace(tmp, path)
        self._next += 1
        self._pending = []

    def table(self, runs: int) -> pa.Table:
        """Every row of plants 0..runs-1, sorted by plant then controller."""
        keys = sorted(k for k in self._rows if k[0] < runs)
        return pa.Table.from_pylist([self._rows[k] for k in keys], schema=self.schema)


def _atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


# --- executors ------------------------------------------------------------------------------


def _chunks(tasks: list[tuple[int, int]], n_workers: int, chunk_size: int) -> list[list[tuple[int, int]]]:
    # at least ~8 tasks per worker, so runs of unequal length (Ts 20-50 ms) even out at the end
    size = chunk_size or max(1, min(MAX_CHUNK, len(tasks) // max(1, 8 * n_workers)))
    return [tasks[i : i + size] for i in range(0, len(tasks), size)]


def _error_rows(data: dict, chunk, exc: BaseException) -> list[dict]:
    """Rows for the runs of a task whose worker failed (lost, killed): each with the error."""
    from pneutune.sweep.worker import run_id

    msg = f"worker failed: {type(exc).__name__}: {exc}".splitlines()[0][:500]
    return [
        {
            "run_id": run_id(i, data["controllers"][j]["label"]),
            "plant_id": i,
            "controller": data["controllers"][j]["label"],
            "controller_index": j,
            "hard_failure": True,
            "spec_failure": True,
            "reasons": f"crashed: {msg}",
            "error": msg,
            "infeasible": False,
        }
        for i, j in chunk
    ]


_warmed: set[str] = set()


def _c_loop_only(name: str) -> bool:
    """True when a run of controller `name` with ``[sweep] impl = "c"`` calls no numba kernel: the whole loop in C
    (`pneutune.factory.C_LOOP_CONTROLLERS`), and no model identified on the (numba) twin first."""
    from pneutune.factory import C_LOOP_CONTROLLERS, controller_entry

    return name in C_LOOP_CONTROLLERS and not controller_entry(name).identifies


def __getattr__(name: str) -> Any:
    """`C_LOOP_ONLY` (the old tuple of `_c_loop_only` names), read from the table when asked for: importing the
    table costs the factory's imports, which a sweep's start does not need."""
    if name == "C_LOOP_ONLY":
        from pneutune.factory import CONTROLLERS

        return tuple(n for n in CONTROLLERS if _c_loop_only(n))
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _no_numba(data: dict) -> bool:
    """True when no run of the spec calls a numba kernel (nothing to warm): impl "c" and `_c_loop_only` controllers."""
    return data["sweep"].get("impl") == "c" and all(_c_loop_only(c["name"]) for c in data["controllers"])


def _warm(data: dict) -> None:
    """Warm numba's cache for the spec's controllers in a subprocess, once per process and set of
    controllers (worker module docstring: why rows are computed only in processes started after)."""
    key = json.dumps(sorted({c["name"] for c in data["controllers"]}))
    if key in _warmed or _no_numba(data):
        return
    r = subprocess.run(
        [sys.executable, "-m", "pneutune.sweep.worker", "-"], input=json.dumps(data), text=True, capture_output=True
    )
    if r.returncode != 0:  # not fatal: the runs themselves will say what is wrong, row by row
        logging.getLogger(__name__).warning("warming numba's cache failed: %s", r.stderr.strip()[-500:])
    _warmed.add(key)


def _local(data: dict, tasks, workers: int, chunk_size: int) -> Iterator[list[dict]]:
    """A pool of `workers` processes (joblib's loky, reused across studies): never this process."""
    from concurrent.futures import as_completed

    from joblib.externals.loky import get_reusable_executor

    # the workers ignore SIGINT: Ctrl-C reaches the whole process group, and is this process's to handle
    # (a worker killed by it prints a KeyboardInterrupt traceback, even when idle after the study ended)
    executor = get_reusable_executor(max_workers=workers, initializer=_ignore_sigint)
    chunks = _chunks(tasks, workers, chunk_size)
    futures = {executor.submit(run_chunk, data, c): c for c in chunks}
    try:
        for fut in as_completed(futures):
            try:
                yield fut.result()
            except Exception as exc:  # noqa: BLE001 - a lost worker's runs become error rows
                yield _error_rows(data, futures[fut], exc)
    except (KeyboardInterrupt, GeneratorExit):  # Ctrl-C, here or in the consumer (which then closes us)
        # do not wait for the chunks in flight; loky fails the pending futures itself (cancelling them
        # first races with it and prints its manager thread's traceback)
        executor.shutdown(wait=False, kill_workers=True)
        raise


def _ignore_sigint() -> None:
    """A worker's initializer: SIGINT ignored (the parent handles Ctrl-C and keeps the rows done)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _dask(data: dict, tasks, scheduler: str, chunk_size: int) -> Iterator[list[dict]]:
    """Connect now (errors before any progress is shown); the rows come from the returned stream."""
    from distributed import Client, LocalCluster

    cluster = None
    if scheduler.startswith("local:"):
        n = scheduler.partition(":")[2]
        if not n.isdigit() or int(n) < 1:
            raise ConfigError(f"--scheduler {scheduler!r}: expected local:N with N >= 1 workers")
        cluster = LocalCluster(
            n_workers=int(n),
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            silence_logs=logging.ERROR,
        )
        client = Client(cluster)
    else:
        try:
            client = Client(scheduler, timeout=10)
        except (OSError, ValueError, TypeError) as exc:
            raise ConfigError(f"--scheduler {scheduler!r}: cannot connect: {exc}") from None
    return _dask_stream(client, cluster, data, tasks, chunk_size)


def _dask_stream(client, cluster, data: dict, tasks, chunk_size: int) -> Iterator[list[dict]]:
    from distributed import as_completed

    try:
        n_workers = max(1, len(client.scheduler_info().get("workers", {})))
        chunks = _chunks(tasks, n_workers, chunk_size)
        # the spec travels once to each worker (scattered), then each task names it and its runs
        [spec_future] = client.scatter([data], broadcast=True)
        futures = client.map(run_chunk, [spec_future] * len(chunks), chunks, pure=False)
        chunk_of = {f.key: c for f, c in zip(futures, chunks, strict=True)}
        try:
            for fut in as_completed(futures):
                try:
                    yield fut.result()
                except Exception as exc:  # noqa: BLE001 - a lost worker's runs become error rows
                    yield _error_rows(data, chunk_of[fut.key], exc)
        finally:
            client.cancel(futures)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


# --- the study --------------------------------------------------------------------------------


def run_sweep(
    spec,
    out_dir=None,
    *,
    workers: int = 1,
    scheduler: str | None = None,
    runs: int | None = None,
    on_progress: Callable[[int, int], None] | None = None,
    report: bool = True,
) -> pa.Table:
    """Run a study; return every row (pyarrow Table, sorted by plant then controller).

    `spec`: a `SweepSpec`, a path to its TOML, TOML text or a dict.  `out_dir`: write the
    journal, runs.parquet, summary.json and index.html there and resume what is on disk (None:
    in memory only).  `workers`: processes of the local joblib/loky pool (rows are never computed
    in this process: see `pneutune.sweep.worker` on identical rows).
    `scheduler`: ``"local:N"`` (a Dask LocalCluster of N processes) or the address of a running
    Dask scheduler (``"tcp://host:8786"``); then `workers` is not used.  `runs` overrides the
    spec's number of runs.  `on_progress(done, total)` is called as rows arrive.
    """
    spec = _as_spec(spec)
    if runs is not None:
        spec = spec.with_runs(runs)
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ConfigError(f"--workers must be a whole number >= 1, got {workers!r}")
    data = spec.data
    n_ctrl = len(data["controllers"])
    all_tasks = [(i, j) for i in range(spec.runs) for j in range(n_ctrl)]
    journal = Journal(Path(out_dir), spec) if out_dir is not None else None
    memory: dict[tuple[int, int], dict] = {}
    done = journal.done if journal is not None else set()
    tasks = [t for t in all_tasks if t not in done]
    total, count = len(all_tasks), len(all_tasks) - len(tasks)
    batch = data["sweep"]["batch_size"]
    if tasks:
        _warm(data)
    if scheduler:
        stream = _dask(data, tasks, scheduler, data["sweep"]["chunk_size"])
    else:
        stream = _local(data, tasks, workers, data["sweep"]["chunk_size"])
    if on_progress is not None:
        on_progress(count, total)
    last_flush = time.monotonic()
    try:
        for rows in stream:
            count += len(rows)
            if journal is None:
                memory.update({(r["plant_id"], r["controller_index"]): r for r in rows})
            else:
                journal.add(rows)
                # flush by size, and at least every 10 s so a slow study keeps little in memory
                if journal.pending >= batch or time.monotonic() - last_flush > 10.0:
                    journal.flush()
                    last_flush = time.monotonic()
            if on_progress is not None:
                on_progress(count, total)
    finally:
        if hasattr(stream, "close"):
            stream.close()
        if journal is not None:
            journal.flush()
    if journal is None:
        schema = row_schema(data)
        return pa.Table.from_pylist([memory[k] for k in sorted(memory)], schema=schema)
    table = journal.table(spec.runs)
    tmp = journal.dir / "runs.parquet.tmp"
    pq.write_table(table, tmp)
    os.replace(tmp, journal.dir / "runs.parquet")
    if report:
        from pneutune.sweep.report import write_report

        write_report(journal.dir, table, spec)
    return table


def rows_on_disk(out_dir) -> int:
    """How many distinct rows (plant, controller) the journal in `out_dir` holds (0 if none)."""
    keys: set[tuple[int, int]] = set()
    for f in sorted((Path(out_dir) / "batches").glob("*.parquet")):
        t = pq.read_table(f, columns=["plant_id", "controller_index"])
        keys.update(zip(t.column(0).to_pylist(), t.column(1).to_pylist(), strict=True))
    return len(keys)


def load_runs(out_dir) -> pa.Table:
    """DIR/runs.parquet of a finished study (or the journal's rows when it was interrupted)."""
    out_dir = Path(out_dir)
    spec = _stored_spec(out_dir)
    path = out_dir / "runs.parquet"
    if path.exists():
        return pq.read_table(path)
    return Journal(out_dir, spec).table(spec.runs)


def _stored_spec(out_dir: Path) -> SweepSpec:
    path = Path(out_dir) / "spec.json"
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        # checked when it was written: taken as it is, so a re-run draws exactly what the study drew
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise ConfigError(f"{path}: not a sweep spec this pneutune wrote")
        return SweepSpec(data, source=str(path))
    except FileNotFoundError:
        raise ConfigError(f"{out_dir}: no spec.json; not the --out directory of a sweep") from None
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{path}: not valid JSON ({exc})") from None


def rerun(out_dir, run: str):
    """Re-run one row of a study alone: (row, trace, stored row or None).

    The row is computed afresh from DIR/spec.json; `stored` is the same run's row on disk, so
    the caller can check they agree.
    """
    out_dir = Path(out_dir)
    spec = _stored_spec(out_dir)
    plant_id, j = parse_run_id(run, spec.labels)
    if plant_id >= spec.runs:
        raise ConfigError(f"run id {run!r}: the study in {out_dir} has plants 0 to {spec.runs - 1}")
    _warm(spec.data)
    from joblib.externals.loky import get_reusable_executor

    # in a worker process, as the study's row was (pneutune.sweep.worker: identical rows)
    row, trace = get_reusable_executor(max_workers=1).submit(run_one, spec.data, plant_id, j, keep_trace=True).result()
    stored = None
    batches = out_dir / "batches"
    if batches.exists():
        for f in sorted(batches.glob("*.parquet")):
            hit = [r for r in pq.read_table(f).to_pylist() if r["run_id"] == row["run_id"]]
            if hit:
                stored = hit[0]
                break
    return row, trace, stored
