"""Crash-safe run logs: one CSV row per sample, flushed as written, plus a JSON sidecar.

The CSV's first columns are the trace columns of `pneutune.simulation.TRACE_COLUMNS`
that a rig can measure (`time_s, reference_mm, position_mm, p1_kpa, p2_kpa, force_n,
u_prime_kpa, u1_volts, u2_volts, a1, b2, balance_kpa, rejected_designs`: all but the twin's
`true_*`), so `pneutune identify` and every
reader of simulated runs read a hardware run unchanged; the runtime's own columns follow
(`LOG_COLUMNS`).  Each row is written and flushed to the operating system before the
next sample starts, so a crash or a kill of the process loses no sample before it
(``fsync=True`` also survives a power cut, at ~1 ms per sample on most disks).

The sidecar ``<log>.json`` (same name, ``.json`` suffix) holds the configuration, the
versions, the start time, and — rewritten atomically when the run ends — the outcome.

Never lost: the log is written to a new hidden file in the same directory
(``.<name>.<pid>-<random>.part``) and renamed over ``<log>`` — with its sidecar — only when the
run's first sample is logged.  A run that fails before that (nothing listening, the dashboard
port in use, a device refused) leaves an existing log and sidecar as they were and removes its
own part file.  `unique_path` gives the timestamped default names (``run-20261220-140501.csv``).
"""

from __future__ import annotations

import csv
import json
import math
import os
import platform
import secrets
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from pneutune._json import json_safe

# The row schema belongs to the loop that fills the rows; re-exported here, where the log's readers find it.
from pneutune.loop.columns import LOG_COLUMNS, RUNTIME_PART, TEXT_COLUMNS, TRACE_PART  # noqa: F401


def sidecar_path(log_path: str | Path) -> Path:
    """The JSON sidecar of a CSV log: same path with a ``.json`` suffix."""
    p = Path(log_path)
    return p.with_suffix(".json")


def versions() -> dict[str, str]:
    """Versions of Python, pneutune and the libraries a run depends on."""
    out = {"python": sys.version.split()[0], "platform": platform.platform()}
    for mod in ("pneutune", "numpy", "pymodbus", "numba", "scipy"):
        try:
            m = __import__(mod)
            out[mod] = str(getattr(m, "__version__", "?"))
        except Exception:  # noqa: BLE001 - a missing optional library is just not listed
            pass
    return out


def part_path(path: str | Path) -> Path:
    """A new hidden file name beside `path` (same directory, so a rename onto `path` is atomic)."""
    p = Path(path)
    return p.with_name(f".{p.name}.{os.getpid()}-{secrets.token_hex(4)}.part")


def write_atomic(path: str | Path, data: bytes | str) -> None:
    """Write `data` to a new file beside `path`, then rename it onto `path`: a reader (or a crash) sees the old
    content or the new one, never a truncated file."""
    p = Path(path)
    tmp = part_path(p)
    try:
        if isinstance(data, str):
            tmp.write_text(data, encoding="utf-8")
        else:
            tmp.write_bytes(data)
        os.replace(tmp, p)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _write_json_atomic(path: Path, data: dict) -> None:
    write_atomic(path, json.dumps(json_safe(data), indent=2) + "\n")


def unique_path(prefix: str, suffix: str = ".csv", directory: str | Path = ".", when: float | None = None) -> Path:
    """``<directory>/<prefix>-YYYYmmdd-HHMMSS<suffix>`` at `when` (default now, local time); ``-2``, ``-3``...
    appended while that name, or its ``.json`` sidecar, exists — a default log name never overwrites a log."""
    stamp = time.strftime("%Y%m%d-%H%M%S", time.localtime(when))
    base = Path(directory) / f"{prefix}-{stamp}"
    path, k = base.with_name(base.name + suffix), 1
    while path.exists() or path.with_suffix(".json").exists():
        k += 1
        path = base.with_name(f"{base.name}-{k}{suffix}")
    return path


class RunLogger:
    """Append-only CSV run log with a JSON sidecar; every row is flushed when written.

    ``RunLogger(path, meta)`` opens a new part file beside `path` and writes the header; the
    first `write(row)` (one sample: a dict, missing columns empty) renames it onto `path` and
    writes the sidecar (`placed` turns True); `close(outcome)` adds the outcome to the sidecar —
    or, when no row was logged, removes the part file and leaves `path` and its sidecar untouched.
    """

    def __init__(self, path: str | Path, meta: dict | None = None, *, fsync: bool = False) -> None:
        self.path = Path(path)
        if self.path.suffix.lower() == ".json":
            raise ValueError(f"--log {self.path}: use a .csv name; the .json name is taken by the sidecar")
        self.sidecar = sidecar_path(self.path)
        self.fsync = fsync
        self.rows = 0
        self.meta = dict(meta or {})
        self.meta.setdefault("log_format", "pneutune-run-log/1")
        self.meta.setdefault("columns", list(LOG_COLUMNS))
        self.meta.setdefault("versions", versions())
        self.meta.setdefault("start_time_unix_s", time.time())
        self.meta.setdefault("start_time_iso", time.strftime("%Y-%m-%dT%H:%M:%S%z"))
        self.placed = False  #: the first row is logged: the file is at `path`, its sidecar beside it
        self._part = part_path(self.path)
        try:
            self._f = open(self._part, "x", newline="", encoding="utf-8")
        except OSError as exc:
            raise OSError(f"cannot write --log {self.path}: {exc.strerror or exc}") from None
        self._w = csv.writer(self._f, lineterminator="\n")
        self._w.writerow(LOG_COLUMNS)
        self._flush()

    def _place(self) -> None:
        """The first row is on disk: the log takes its name (replacing an older one) and gets its sidecar."""
        try:
            os.replace(self._part, self.path)
            self.placed = True
            _write_json_atomic(self.sidecar, self.meta)
        except OSError as exc:
            raise OSError(f"cannot write --log {self.path}: {exc.strerror or exc}") from None

    def _flush(self) -> None:
        self._f.flush()
        if self.fsync:
            os.fsync(self._f.fileno())

    @staticmethod
    def _cell(v: Any) -> str:
        if v is None:
            return ""
        if isinstance(v, str):
            return v
        if isinstance(v, bool):
            return "1" if v else "0"
        if isinstance(v, int):
            return str(v)
        f = float(v)
        return "nan" if math.isnan(f) else repr(f)

    def write(self, row: dict[str, Any]) -> None:
        """Append one sample and flush it to the OS (a kill after this keeps the row).

        A quantity the sample does not have (no reading after an I/O failure) is
        written ``nan``, so every numeric column parses as floats in any reader.
        """
        self._w.writerow([self._cell(row.get(c, "" if c in TEXT_COLUMNS else math.nan)) for c in LOG_COLUMNS])
        self._flush()
        self.rows += 1
        if not self.placed:
            self._place()

    def close(self, outcome: dict | None = None) -> None:
        """Close the CSV and rewrite the sidecar with `outcome` (samples, overruns, trip...); with no row logged,
        remove the part file instead (an existing log of that name is kept as it was).  Idempotent."""
        if not self._f.closed:
            self._f.close()
        if not self.placed:
            self._part.unlink(missing_ok=True)
            if outcome is not None:
                self.meta["outcome"] = dict(outcome, rows=0, end_time_unix_s=time.time())
            return
        if outcome is not None:
            self.meta["outcome"] = dict(outcome, rows=self.rows, end_time_unix_s=time.time())
            _write_json_atomic(self.sidecar, self.meta)

    def __enter__(self) -> RunLogger:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def read_log(path: str | Path, numeric: tuple[str, ...] | list[str] = ()) -> dict[str, np.ndarray]:
    """Read a run log (or any CSV with a header row) into column name -> array.

    Numeric columns become float arrays (empty cells NaN); `TEXT_COLUMNS` stay arrays
    of str.  A row cut short by a crash mid-write is dropped.  The columns named in
    `numeric` must exist and hold numbers: else ValueError naming the file, line and column.
    """
    return read_log_lines(path, numeric)[0]


def read_log_lines(
    path: str | Path, numeric: tuple[str, ...] | list[str] = (), numeric_if_present: tuple[str, ...] | list[str] = ()
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """`read_log` and, per row kept, its line number in the file (the header is line 1).

    Columns in `numeric_if_present` need not exist, but when they do they must hold numbers.
    """
    p = Path(path)
    try:
        f = open(p, newline="", encoding="utf-8")
    except OSError as exc:
        raise OSError(f"cannot read log {p}: {exc.strerror or exc}") from None
    lines: list[int] = []
    with f:
        reader = csv.reader(f)
        try:
            header = next(reader)
            rows = []
            for r in reader:
                if len(r) == len(header):
                    rows.append(r)
                    lines.append(reader.line_num)
        except StopIteration:
            raise ValueError(f"log {p} is empty (no header row)") from None
        except UnicodeDecodeError:
            raise ValueError(f"log {p} is not a text CSV") from None
        except csv.Error as exc:
            raise ValueError(f"log {p}: line {reader.line_num}: not a CSV row ({exc})") from None
    header = [h.strip() for h in header]
    for need in numeric:
        if need not in header:
            raise ValueError(f"log {p}: no column {need!r} (found: {', '.join(h for h in header if h) or 'none'})")
    out: dict[str, np.ndarray] = {}
    for j, name in enumerate(header):
        col = [r[j] for r in rows]
        if name in TEXT_COLUMNS:
            out[name] = np.array(col, dtype=str)
            continue
        try:
            out[name] = np.array([float(c) if c.strip() != "" else math.nan for c in col], dtype=float)
        except ValueError:
            if name in numeric or name in numeric_if_present:
                for i, c in enumerate(col):
                    try:
                        float(c) if c.strip() != "" else None
                    except ValueError:
                        raise ValueError(f"log {p}: line {lines[i]}, column {name!r}: {c!r} is not a number") from None
            out[name] = np.array(col, dtype=str)
    return out, np.array(lines, dtype=int)


def read_sidecar(path: str | Path) -> dict:
    """The JSON sidecar of the log at `path` (or the sidecar file itself)."""
    p = Path(path)
    sc = p if p.suffix.lower() == ".json" else sidecar_path(p)
    try:
        return json.loads(sc.read_text(encoding="utf-8"))
    except OSError as exc:
        raise OSError(f"cannot read log sidecar {sc}: {exc.strerror or exc}") from None
