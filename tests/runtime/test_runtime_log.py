"""Run logs: the shared trace column names, per-row flushing, the sidecar, the reader."""

import json
import math

import numpy as np
import pytest

from pneutune.runtime.log import LOG_COLUMNS, RunLogger, read_log, read_sidecar, sidecar_path
from pneutune.simulation import TRACE_COLUMNS

#: The quantities a rig can measure, named as in simulated traces (the `identify` contract).
SHARED = (
    "time_s",
    "reference_mm",
    "position_mm",
    "p1_kpa",
    "p2_kpa",
    "force_n",
    "u_prime_kpa",
    "u1_volts",
    "u2_volts",
    "a1",
    "b2",
    "balance_kpa",
    "rejected_designs",
)


def test_trace_columns_share_names_with_simulation():
    assert set(SHARED) <= set(TRACE_COLUMNS)
    assert SHARED == tuple(c for c in TRACE_COLUMNS if not c.startswith("true_"))  # all a rig can measure
    assert LOG_COLUMNS[: len(SHARED)] == SHARED
    for extra in ("period_error_s", "compute_time_s", "supervisor_state", "trip_reason"):
        assert extra in LOG_COLUMNS


def test_rows_are_on_disk_before_close(tmp_path):
    path = tmp_path / "run.csv"
    log = RunLogger(path, {"controller": "p"})
    for k in range(5):
        log.write({"time_s": 0.036 * k, "position_mm": 19.0 + k, "supervisor_state": "ok", "a1": math.nan})
        # another reader (as after a kill) sees every row written so far
        assert len(read_log(path)["time_s"]) == k + 1
    side = read_sidecar(path)
    assert side["controller"] == "p" and side["columns"] == list(LOG_COLUMNS)
    assert "numpy" in side["versions"] and side["start_time_unix_s"] > 0
    log.close({"samples": 5, "trip": None})
    side = json.loads(sidecar_path(path).read_text())
    assert side["outcome"]["samples"] == 5 and side["outcome"]["rows"] == 5


def test_reader_types_and_truncated_row(tmp_path):
    path = tmp_path / "run.csv"
    log = RunLogger(path)
    log.write({"time_s": 0.0, "position_mm": 1.5, "armed": True, "overruns": 2, "supervisor_state": "ok"})
    log.write({"time_s": 0.036, "supervisor_state": "tripped", "trip_reason": "p1 sensor reads nan V, (not a number)"})
    log.close()
    with open(path, "a") as f:
        f.write("0.072,19.0,1")  # a row cut short by a crash mid-write
    d = read_log(path)
    assert d["position_mm"].dtype == float and math.isnan(d["position_mm"][1])
    assert d["armed"][0] == 1.0 and d["overruns"][0] == 2.0
    assert list(d["supervisor_state"]) == ["ok", "tripped"]
    assert d["trip_reason"][1] == "p1 sensor reads nan V, (not a number)"  # commas survive quoting
    assert len(d["time_s"]) == 2


def test_log_name_must_not_collide_with_sidecar(tmp_path):
    with pytest.raises(ValueError, match="sidecar"):
        RunLogger(tmp_path / "run.json")


def test_read_log_reads_a_simulated_trace(tmp_path):
    from pneutune.simulation import Trace

    n = 4
    tr = Trace({c: np.arange(n, dtype=float) for c in TRACE_COLUMNS}, 0.036)
    tr.to_csv(tmp_path / "sim.csv")
    d = read_log(tmp_path / "sim.csv")
    assert set(d) == set(TRACE_COLUMNS) and d["u_prime_kpa"] == pytest.approx(np.arange(n))
