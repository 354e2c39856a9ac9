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


@pytest.mark.parametrize("controller", ["self-tuning", "p", "pole-placement"])
def test_simulate_with_the_c_loop_matches_python(tmp_path, controller):
    """`--impl c` runs the whole loop in C (the C twin, the controller's C port, issue 27); it logs the Python
    loop's run (the numba twin and the C twin agree to rounding, the CSV's 10 digits print them alike)."""
    out = {}
    for impl in ("python", "c"):
        out[impl] = tmp_path / f"{impl}.csv"
        r = _cli(
            "simulate",
            "--controller",
            controller,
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


def _fitted(stdout: str) -> tuple[float, float]:
    """(a1, b2) from identify's output."""
    vals = {line.split()[0]: float(line.split()[1]) for line in stdout.splitlines() if line.startswith(("a1", "b2"))}
    return vals["a1"], vals["b2"]


@pytest.fixture(scope="module")
def commissioning(tmp_path_factory):
    """A commissioning on the twin (fast): its session and its log."""
    import json

    d = tmp_path_factory.mktemp("commission")
    r = _cli("commission", "--backend", "sim", "--fast", "--out", str(d / "session.json"), "--quiet")
    assert r.returncode == 0, r.stderr
    return json.loads((d / "session.json").read_text()), d / "session.log.csv"


def test_identify_on_a_commissioning_log_fits_its_identification_phase(commissioning):
    session, log = commissioning
    r = _cli("identify", str(log))
    assert r.returncode == 0, r.stderr
    a1, b2 = _fitted(r.stdout)
    m = session["model"]
    assert abs(b2 - m["b2"]) <= 0.10 * m["b2"] and abs(a1 - m["a1"]) <= 0.02  # issue 23's acceptance
    assert "selection    phase identification-" in r.stdout and "warning" not in r.stderr


def test_identify_warns_on_the_whole_commissioning_log(commissioning):
    session, log = commissioning
    r = _cli("identify", str(log), "--phase", "all", "--fit", "plain")
    assert r.returncode == 0, r.stderr
    _, b2 = _fitted(r.stdout)
    assert b2 < 0.1 * session["model"]["b2"]  # rest, lift-off and balance search mixed in: a wrong gain...
    assert "warning: b2 = " in r.stderr and "what gravity predicts" in r.stderr  # ...and said so
    assert "warning: poor fit: the model explains" in r.stderr
    # the default fit leaves out the rows where the load was held still (on the stop, at rest): the plant's gain
    r = _cli("identify", str(log), "--phase", "all")
    assert r.returncode == 0, r.stderr
    _, b2 = _fitted(r.stdout)
    assert (
        b2 == pytest.approx(session["model"]["b2"], rel=0.05) and "fitted on the rows where the load slid" in r.stdout
    )


def test_identify_phase_and_time_window(commissioning):
    session, log = commissioning
    r = _cli("identify", str(log), "--phase", "balance")
    assert r.returncode == 0 and "selection    phase balance, rows" in r.stdout, r.stderr
    ident = next(p for p in session["phases"] if p["name"].startswith("identification"))
    r = _cli("identify", str(log), "--start", str(ident["start_s"] + 5.0), "--end", str(ident["end_s"]))
    assert r.returncode == 0, r.stderr
    a1, b2 = _fitted(r.stdout)
    assert abs(b2 - session["model"]["b2"]) <= 0.10 * session["model"]["b2"] and abs(a1 - session["model"]["a1"]) < 0.03
    n = int(next(line.split()[1] for line in r.stdout.splitlines() if line.startswith("samples")))
    assert abs(n - (ident["end_s"] - ident["start_s"] - 5.0) / session["rig"]["sample_time_s"]) <= 2


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--phase", "bogus"], "--phase 'bogus': not a phase of"),
        (["--start", "500"], "no sample of"),
        (["--start", "5", "--end", "2"], "--end 2 s: must be after --start 5 s"),
        (["--start", "nan"], "--start"),
    ],
)
def test_identify_selection_errors_are_one_line(commissioning, args, needle):
    _, log = commissioning
    r = _cli("identify", str(log), *args)
    assert r.returncode == 2 and needle in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_identify_phase_on_a_log_without_phases(tmp_path):
    csv = tmp_path / "run.csv"
    assert _cli("simulate", "--controller", "p", "--duration", "3", "--out", str(csv)).returncode == 0
    r = _cli("identify", str(csv), "--phase", "balance")
    assert r.returncode == 2 and "has no phases" in r.stderr


# --- issue 26: identify --json, the held-out fit %, the transfer function, --plot ----------------------------------


@pytest.fixture(scope="module")
def square_log(tmp_path_factory):
    from pneutune import cli

    csv = tmp_path_factory.mktemp("ident") / "run.csv"
    argv = ["simulate", "--controller", "p", "--reference", "square:5@0.25", "--duration", "16", "--out", str(csv)]
    assert cli.main(argv) == 0
    return csv


def test_identify_json_holds_the_model_the_fit_and_the_transfer_function(square_log, capsys, tmp_path):
    """`identify --json`: one JSON object, the same model as the text, the held-out fit % as `holdout_fit`
    computes it on the same samples, the TransferFunction's coefficients; the plot is drawn too."""
    import json

    import numpy as np

    from pneutune import cli
    from pneutune.ident import fit_integrating_model, holdout_fit

    capsys.readouterr()
    png = tmp_path / "resid.png"
    assert cli.main(["identify", str(square_log), "--json", "--plot", str(png)]) == 0
    data = json.loads(capsys.readouterr().out)
    log = np.genfromtxt(square_log, delimiter=",", names=True)
    y, u = log["position_mm"], log["u_prime_kpa"]
    m = fit_integrating_model(y, u, sample_time=data["sample_time_s"])
    assert data["model"]["a1"] == m.a1 and data["model"]["b2"] == m.b2 and data["samples"] == len(y)
    h = holdout_fit(y, u)
    assert data["fit_pct_holdout"] == h.fit_pct and data["holdout_samples"] == h.n_holdout == round(0.3 * len(y))
    assert 50.0 < data["fit_pct_holdout"] < 100.0
    tf = data["transfer_function"]
    assert tf["num"] == [m.b2] and tf["den"] == [1.0, m.a1 - 1.0, -m.a1] and tf["output"] == "position_mm"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    # the text form says the same
    assert cli.main(["identify", str(square_log), "--holdout", "0.5"]) == 0
    out = capsys.readouterr().out
    h5 = holdout_fit(y, u, holdout=0.5)
    assert f"fit          {h5.fit_pct:.1f} % on held-out data" in out, out
    assert "python-control TransferFunction from u' (kPa) to y (mm)" in out and "z^2 - 1." in out


def test_identify_states_the_sample_time_to_the_microsecond(square_log, capsys):
    """The sample time is the median step of time_s rounded to 1 µs, in the JSON (sample_time_s, the transfer
    function's dt) and in the text: 0.0365, not the float median 0.0365000000000002 of the logged times."""
    import json

    import numpy as np

    from pneutune import cli
    from pneutune.experiments.cli_identify import SAMPLE_TIME_DECIMALS

    t = np.genfromtxt(square_log, delimiter=",", names=True)["time_s"]
    median = float(np.median(np.diff(t)))
    assert median != 0.0365 and abs(median - 0.0365) < 1e-12  # what was printed before
    capsys.readouterr()
    assert cli.main(["identify", str(square_log), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert SAMPLE_TIME_DECIMALS == 6
    assert data["sample_time_s"] == 0.0365 and data["transfer_function"]["dt"] == 0.0365
    assert cli.main(["identify", str(square_log)]) == 0
    out = capsys.readouterr().out
    assert " at 36.5 ms" in out and "Ts = 36.5 ms" in out and "Ts 36.5 ms" in out, out


def test_identify_without_python_control_says_how_to_get_it(square_log, capsys, monkeypatch):
    import builtins

    from pneutune import cli

    real = builtins.__import__

    def no_control(name, *args, **kwargs):
        if name == "control" or name.startswith("control."):
            raise ImportError("No module named 'control'")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_control)
    capsys.readouterr()
    assert cli.main(["identify", str(square_log)]) == 0
    out = capsys.readouterr().out
    assert "transfer fn  install the control extra (pip install 'pneutune[control]')" in out
    assert cli.main(["identify", str(square_log), "--json"]) == 0
    import json

    data = json.loads(capsys.readouterr().out)
    assert data["transfer_function"] is None and "pneutune[control]" in data["transfer_function_note"]


@pytest.mark.parametrize(
    "args,needle",
    [
        (["--holdout", "0.99"], "--holdout 0.99: must be <= 0.9"),
        (["--plot", "/no/such/dir/r.png"], "--plot /no/such/dir/r.png"),
        (["--plot", ""], "--plot"),
    ],
)
def test_identify_option_errors(square_log, args, needle):
    r = _cli("identify", str(square_log), *args)
    assert r.returncode == 2 and needle in r.stderr and r.stderr.count("\n") == 1, r.stderr


def test_identify_fits_a_sealed_cylinder_on_its_sliding_rows(tmp_path, capsys):
    """A lip-seal log (the seal holds the load most of the time): `identify` fits it as the commissioning does, on
    the rows where the load slid with a Coulomb term (`fit_plant_model`), says so, and `--fit plain` gives eq. (11)
    on every row, with the smaller b2 the held rows bias it to; `run --model LOG` loads the same model."""
    import json

    from pneutune import cli
    from pneutune.runtime.run_controller import load_model

    csv = tmp_path / "lip.csv"
    argv = ["simulate", "--cylinder", "lip-seal", "--reference", "square:5@0.25", "--duration", "20", "--out", str(csv)]
    assert cli.main(argv) == 0
    capsys.readouterr()
    assert cli.main(["identify", str(csv), "--json"]) == 0
    auto = json.loads(capsys.readouterr().out)
    assert auto["fit"] == "sliding" and auto["held_share"] > 0.1 and auto["model"]["coulomb_kpa"] > 5.0
    assert cli.main(["identify", str(csv), "--json", "--fit", "plain"]) == 0
    plain = json.loads(capsys.readouterr().out)
    assert plain["fit"] == "plain" and plain["model"]["coulomb_kpa"] is None
    assert plain["model"]["b2"] < 0.8 * auto["model"]["b2"]
    assert cli.main(["identify", str(csv)]) == 0
    assert "held         fitted on the rows where the load slid" in capsys.readouterr().out
    model = load_model(csv, sample_time=auto["sample_time_s"], balance_kpa=0.0)
    assert model.b2 == pytest.approx(auto["model"]["b2"]) and model.coulomb_kpa == pytest.approx(
        auto["model"]["coulomb_kpa"]
    )
