"""`pneutune simulate` and `pneutune identify` end to end, and the CLI's one-line errors."""

import subprocess
import sys

import pytest


def _cli(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "pneutune.cli", *args], capture_output=True, text=True, cwd=cwd, timeout=600
    )


def test_simulate_then_identify(tmp_path):
    csv = tmp_path / "run.csv"
    png = tmp_path / "run.png"
    r = _cli(
        "simulate",
        "--controller",
        "p",
        "--cylinder",
        "airpel",
        "--reference",
        "square:5@0.25",
        "--duration",
        "16",
        "--out",
        str(csv),
        "--plot",
        str(png),
    )
    assert r.returncode == 0, r.stderr
    assert png.stat().st_size > 1000
    header = csv.read_text().splitlines()[0].split(",")
    assert {"time_s", "position_mm", "u_prime_kpa", "reference_mm"} <= set(header)
    r = _cli("identify", str(csv))
    assert r.returncode == 0, r.stderr
    a1 = float(next(line.split()[1] for line in r.stdout.splitlines() if line.startswith("a1")))
    assert -0.85 < a1 < -0.65


@pytest.mark.parametrize(
    "args,needle",
    [
        (["reproduce", "--only", "fig99", "--out", "x"], "fig99"),
        (["simulate", "--reference", "ramp:3", "--out", "x.csv"], "ramp:3"),
        (["simulate", "--cylinder", "rubber", "--out", "x.csv"], "rubber"),
        (["reproduce", "--only", "fig05", "--out", "/proc/forbidden"], "/proc/forbidden"),
        (["identify", "no-such-file.csv"], "no-such-file.csv"),
        (["identify", sys.executable], "not a text CSV"),
        (["simulate", "--duration", "1", "--out", "x.csv", "--plot", "/no/such/dir/x.png"], "--plot"),
    ],
)
def test_errors_are_one_line(args, needle, tmp_path):
    r = _cli(*args, cwd=tmp_path)
    assert r.returncode != 0
    assert "Traceback" not in r.stderr
    lines = [ln for ln in r.stderr.strip().splitlines() if ln.strip()]
    assert len(lines) == 1, r.stderr
    assert needle in lines[0]


def test_identify_fits_the_longest_unbroken_stretch_of_a_log_with_gaps(tmp_path):
    csv = tmp_path / "run.csv"
    r = _cli("simulate", "--controller", "p", "--reference", "square:5@0.25", "--duration", "24", "--out", str(csv))
    assert r.returncode == 0, r.stderr
    lines = csv.read_text().splitlines()
    cols = lines[0].split(",")
    j = cols.index("position_mm")
    row = lines[30].split(",")
    row[j] = "nan"  # an I/O miss, as a run log records it
    lines[30] = ",".join(row)
    csv.write_text("\n".join(lines) + "\n")
    r = _cli("identify", str(csv))
    assert r.returncode == 0, r.stderr
    assert "longest unbroken stretch" in r.stdout
    a1 = float(next(line.split()[1] for line in r.stdout.splitlines() if line.startswith("a1")))
    assert -0.85 < a1 < -0.65


def test_simulate_with_the_c_core_matches_python(tmp_path):
    """Software in the loop: `--impl c` runs the C core against the twin; double precision logs the same run."""
    out = {}
    for impl in ("python", "c"):
        out[impl] = tmp_path / f"{impl}.csv"
        r = _cli(
            "simulate",
            "--controller",
            "self-tuning",
            "--impl",
            impl,
            "--reference",
            "square:5@0.25",
            "--duration",
            "8",
            "--out",
            str(out[impl]),
        )
        assert r.returncode == 0, r.stderr
    assert out["python"].read_text() == out["c"].read_text()
    r = _cli("simulate", "--controller", "p", "--impl", "c", "--out", str(tmp_path / "x.csv"))
    assert r.returncode == 2 and "self-tuning and self-tuning-paper only" in r.stderr
