"""Running a study: rows identical in-process, on joblib and on Dask; crashes as rows; resume; the CLI."""

import json
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pyarrow.parquet as pq
import pytest
from _sweep_specs import QUICK

from pneutune.errors import ConfigError
from pneutune.sweep import parse_spec, run_sweep
from pneutune.sweep.worker import row_schema


def same_rows(a, b) -> bool:
    """Row for row, bit for bit (NaN equal to NaN, which Table.equals does not grant)."""
    if a.schema != b.schema or a.num_rows != b.num_rows:
        return False
    for ra, rb in zip(a.to_pylist(), b.to_pylist(), strict=True):
        for k, va in ra.items():
            vb = rb[k]
            nan = isinstance(va, float) and isinstance(vb, float) and math.isnan(va) and math.isnan(vb)
            if not (nan or va == vb):
                return False
    return True


@pytest.fixture(scope="module")
def serial_table():
    return run_sweep(parse_spec(QUICK), workers=1)


def test_one_row_per_plant_and_controller(serial_table):
    rows = serial_table.to_pylist()
    assert serial_table.schema == row_schema(parse_spec(QUICK).data)
    assert [r["run_id"] for r in rows] == [f"{i}-{lb}" for i in range(4) for lb in ("p", "p-soft")]
    for i in range(4):
        a, b = rows[2 * i], rows[2 * i + 1]
        # the same plant and the same noise for every controller of a plant
        for col in ("seed", "cylinder", "reference", "delay_samples", "mass_kg", "sonic_conductance_dm3_s_bar"):
            assert a[col] == b[col]
    # (a stuck lip seal may give both the same numbers; the controllers differ somewhere)
    assert any(rows[2 * i]["rms_error_mm"] != rows[2 * i + 1]["rms_error_mm"] for i in range(4))
    assert all(r["error"] is None and math.isfinite(r["rms_error_mm"]) for r in rows)


def test_joblib_and_dask_give_the_same_rows_bit_for_bit(serial_table):
    from distributed import LocalCluster

    spec = parse_spec(QUICK)
    assert same_rows(run_sweep(spec, workers=2), serial_table)
    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        on_dask = run_sweep(spec, scheduler=cluster.scheduler_address)
    assert same_rows(on_dask, serial_table)


def test_a_crashing_run_is_a_row_with_its_error():
    spec = parse_spec(
        QUICK.replace("args = { kp = 1.5 }", "args = { kp = 1.5, bogus_kpa = 3 }").replace("runs = 4", "runs = 2")
    )
    rows = run_sweep(spec).to_pylist()
    bad = [r for r in rows if r["controller"] == "p-soft"]
    good = [r for r in rows if r["controller"] == "p"]
    assert len(bad) == 2 and len(good) == 2
    for r in bad:
        assert "TypeError" in r["error"] and "bogus_kpa" in r["error"]
        assert r["hard_failure"] and r["spec_failure"] and r["reasons"].startswith("crashed: TypeError")
        assert math.isnan(r["rms_error_mm"]) and r["mass_kg"] is not None  # the plant is still recorded
    assert all(r["error"] is None for r in good)


def test_results_summary_and_report_on_disk(tmp_path, serial_table):
    out = tmp_path / "study"
    table = run_sweep(parse_spec(QUICK), out)
    assert same_rows(table, serial_table)
    assert same_rows(pq.read_table(out / "runs.parquet"), serial_table)
    summary = json.loads((out / "summary.json").read_text())
    entry = summary["controllers"]["p"]
    assert entry["runs"] == 4 and 0.0 <= entry["hard_failure_rate"] <= 1.0
    rms = [r["rms_error_mm"] for r in serial_table.to_pylist() if r["controller"] == "p"]
    assert entry["metrics"]["rms_error_mm"]["median"] == pytest.approx(float(np.median(rms)))
    assert entry["worst"][0]["rerun"].startswith(f"pneutune sweep --rerun {out} ")
    html = (out / "index.html").read_text()
    assert html.count("data:image/png;base64,") == 3 and "Worst cases" in html
    # the same spec again: nothing to run, the same rows
    assert same_rows(run_sweep(parse_spec(QUICK), out), serial_table)
    # a spec whose rows would differ is refused; more runs extend the study
    with pytest.raises(ConfigError, match=r"holds a study of another spec \(sweep.duration_s: 2.0 there, 3.0 here\)"):
        run_sweep(parse_spec(QUICK.replace("duration_s = 2.0", "duration_s = 3.0")), out)
    longer = run_sweep(parse_spec(QUICK), out, runs=5)
    assert longer.num_rows == 10 and same_rows(longer.slice(0, 8), serial_table)


def test_resume_after_a_kill_loses_no_row_and_duplicates_none(tmp_path):
    text = QUICK.replace("runs = 4", "runs = 30").replace("duration_s = 2.0", "duration_s = 4.0")
    spec = tmp_path / "spec.toml"
    spec.write_text(text)
    out = tmp_path / "study"
    # the study in a process group of its own, so the kill takes its worker processes too
    proc = subprocess.Popen(
        [sys.executable, "-m", "pneutune.cli", "sweep", str(spec), "--out", str(out), "--workers", "1", "--quiet"],
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 240
    while proc.poll() is None and time.monotonic() < deadline and not list(out.glob("batches/*.parquet")):
        time.sleep(0.005)
    os.killpg(proc.pid, signal.SIGKILL)  # as a power cut would: no clean-up at all
    proc.wait()
    assert proc.returncode == -signal.SIGKILL, "the study finished before the kill"
    on_disk = [row for f in sorted(out.glob("batches/*.parquet")) for row in pq.read_table(f).to_pylist()]
    assert 0 < len(on_disk) < 60 and not (out / "runs.parquet").exists()
    resumed = run_sweep(parse_spec(text), out)
    ids = resumed.column("run_id").to_pylist()
    assert len(ids) == len(set(ids)) == 60
    assert same_rows(resumed, run_sweep(parse_spec(text)))


def test_transport_delay_holds_the_first_command_then_shifts():
    from pneutune.control import ValveMap
    from pneutune.measurement import Measurement
    from pneutune.rig import AIRPEL
    from pneutune.simulation import run_closed_loop

    class Recorder:
        params = AIRPEL
        time = 0.0
        truth = type("T", (), {"position_mm": 19.0, "velocity_mm_s": 0.0, "friction_n": 0.0})()
        last_measurement = Measurement(0.0, 19.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        applied: list = []

        def step(self, v1, v2):
            self.applied.append((v1, v2))

    class Ramp:
        k = 0.0

        def step(self, r, y):
            self.k += 10.0
            return self.k

    vm = ValveMap.for_rig(AIRPEL)
    rig = Recorder()
    tr = run_closed_loop(rig, Ramp(), vm, lambda t: 19.0, 10 * AIRPEL.sample_time, delay_samples=2)
    logged = list(zip(tr["u1_volts"], tr["u2_volts"], strict=True))
    assert rig.applied == logged[:1] * 2 + logged[:-2]
    assert np.isnan(tr["rejected_designs"]).all()
    with pytest.raises(ValueError, match="delay_samples must be a whole number >= 0, got -1"):
        run_closed_loop(rig, Ramp(), vm, lambda t: 19.0, 1.0, delay_samples=-1)


def _cli(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "pneutune.cli", *args], capture_output=True, text=True, cwd=cwd, timeout=300
    )


def test_cli_sweep_rerun_and_one_line_errors(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text(QUICK.replace("runs = 4", "runs = 2"))
    out = tmp_path / "o"
    r = _cli("sweep", str(spec), "--out", str(out), "--workers", "1", "--quiet")
    assert r.returncode == 0, r.stderr
    assert "hard failures" in r.stdout and (out / "runs.parquet").exists()
    r = _cli("sweep", "--rerun", str(out), "1-p-soft", "--plot", str(tmp_path / "run.png"))
    assert r.returncode == 0, r.stderr
    assert "matches the stored row" in r.stdout and (tmp_path / "run.png").stat().st_size > 0
    bad = tmp_path / "bad.toml"
    bad.write_text("[plant.mass_kg]\ndist = 'uniform'\nlow = 'x'\nhigh = 3\n[[controllers]]\nname = 'p'\n")
    for args, msg in (
        (("sweep", str(bad), "--out", str(out)), "[plant.mass_kg] low = 'x': expected a number"),
        (("sweep", "--rerun", str(out), "7-p"), "the study in"),
        (("sweep", str(spec), "--out", str(out), "--workers", "2", "--scheduler", "local:2"), "exclude each other"),
        (("sweep", str(spec), "--out", str(out), "--scheduler", "local:x"), "expected local:N"),
    ):
        r = _cli(*args)
        assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1 and msg in r.stderr, r.stderr


def test_a_plant_no_controller_can_hold_is_recorded_as_infeasible_and_left_out_of_the_rates(tmp_path):
    """11 kg on the Airpel at 4.3 bar: the balance (~430 kPa) exceeds what the valves can deliver, and at
    5 bar the lift headroom is below 10 %: rows marked infeasible, not failures; summary.json counts them apart."""
    spec = QUICK.replace(
        'mass_kg = { dist = "uniform", low = 2.0, high = 6.0 }',
        'mass_kg = 11.0\nsupply_kpa = { dist = "choice", values = [430.0, 470.0] }',
    ).replace('cylinder = { dist = "choice", values = ["airpel", "lip-seal"] }', 'cylinder = "airpel"')
    table = run_sweep(parse_spec(spec), tmp_path, workers=1)
    rows = table.to_pylist()
    assert rows and all(r["infeasible"] and not r["hard_failure"] and r["error"] is None for r in rows)
    assert all(r["reasons"].startswith("infeasible:") for r in rows)
    summary = json.loads((tmp_path / "summary.json").read_text())
    for entry in summary["controllers"].values():
        assert entry["infeasible"] == len(rows) // 2 and entry["runs"] == 0


def test_ctrl_c_keeps_the_rows_says_so_and_prints_no_worker_traceback(tmp_path):
    from pneutune.sweep.engine import rows_on_disk

    text = QUICK.replace("runs = 4", "runs = 30").replace("duration_s = 2.0", "duration_s = 4.0")
    spec = tmp_path / "spec.toml"
    spec.write_text(text)
    out = tmp_path / "study"
    proc = subprocess.Popen(  # a process group of its own: Ctrl-C in a terminal reaches the workers too
        [sys.executable, "-m", "pneutune.cli", "sweep", str(spec), "--out", str(out), "--workers", "1", "--quiet"],
        start_new_session=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 240
    while proc.poll() is None and time.monotonic() < deadline and not list(out.glob("batches/*.parquet")):
        time.sleep(0.005)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    n = rows_on_disk(out)
    assert 0 < n < 60
    assert err.strip() == f"interrupted: {n} rows kept in {out}; run the same command to resume"
    assert "Traceback" not in err and "KeyboardInterrupt" not in err


def test_ctrl_c_just_after_a_study_ends_prints_no_traceback(tmp_path):
    spec = tmp_path / "spec.toml"
    spec.write_text(QUICK)
    out = tmp_path / "study"
    proc = subprocess.Popen(
        [sys.executable, "-m", "pneutune.cli", "sweep", str(spec), "--out", str(out), "--workers", "2", "--quiet"],
        start_new_session=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    first = proc.stdout.readline()  # the study is written: the process is on its way out
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert first.startswith("wrote ") and proc.returncode == 0
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err


@pytest.mark.parametrize("told", [False, True], ids=["as-shipped", "delay-told"])
def test_the_envelope_with_impl_c_gives_the_python_loops_rows_on_the_c_parts(told):
    # issue 27: the shipped envelope spec's rows with [sweep] impl = "c" (the whole loop in C) are those of the
    # Python loop on the C twin with the C self-tuner, bit for bit; airpel and lip-seal plants, every metric
    from pneutune.sweep.study import envelope_spec
    from pneutune.sweep.worker import run_one

    spec = envelope_spec(delay_told=told, runs=200, impl="c")
    assert spec.data["sweep"]["impl"] == "c"
    rows_c, rows_py = [], []
    for i in (0, 3, 9, 27, 95, 168):
        rows_c.append(run_one(spec.data, i, 0))
        rows_py.append(run_one(spec.data, i, 0, impl="python", c_parts=True))
    assert {r["cylinder"] for r in rows_c} == {"airpel", "lip-seal"}
    assert all(r["error"] is None for r in rows_c)
    for a, b in zip(rows_c, rows_py, strict=True):
        for k, va in a.items():
            vb = b[k]
            assert va == vb or (isinstance(va, float) and math.isnan(va) and math.isnan(vb)), (a["run_id"], k)


def test_impl_c_runs_a_controller_without_a_c_port_in_the_python_loop():
    # PID has no C port: with impl = "c" it runs in the Python loop over the C twin (a row, not an error)
    from pneutune.sweep.worker import run_one

    text = QUICK.replace("[sweep]", "[sweep]\nimpl = 'c'", 1) + "\n[[controllers]]\nname = 'pid'\n"
    spec = parse_spec(text)
    j = spec.labels.index("pid")
    row = run_one(spec.data, 0, j)
    assert row["error"] is None and math.isfinite(row["rms_error_mm"])
    other = run_one(spec.data, 0, j, impl="python", c_parts=True)
    for k, va in row.items():
        assert va == other[k] or (isinstance(va, float) and math.isnan(va) and math.isnan(other[k])), k
