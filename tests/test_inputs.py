"""Issue 14: every malformed input answered by one line naming the option, file, row or column; exit 2.

The cases run in process through `pneutune.cli.main` (the console script's own error path);
`test_cli.py` runs the real process for --version, -h and a traceback check.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pneutune import cli


def _main(capsys, *argv):
    rc = cli.main(list(argv))
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def _one_line_error(capsys, *argv, must=()):
    rc, out, err = _main(capsys, *argv)
    assert rc == 2, (rc, out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("pneutune: "), err
    assert "Traceback" not in err
    for word in must:
        assert word in err, (word, err)
    return err


@pytest.mark.parametrize(
    "argv,must",
    [
        (["--duration", "inf"], ["--duration", "inf", "finite"]),
        (["--duration", "nan"], ["--duration", "nan"]),
        (["--duration", "1e9"], ["--duration", "memory", "choose <="]),
        (["--duration", "0.01"], ["--duration", "0.01", "one sample"]),
        (["--duration", "-1"], ["--duration", "> 0"]),
        (["--reference", "step:100"], ["--reference", "step:100", "stroke"]),
        (["--reference", "step:-100"], ["--reference", "step:-100", "stroke"]),
        (["--reference", "sine:8@1000"], ["--reference", "Nyquist", "13.7 Hz"]),
        (["--reference", "square:20@0.2"], ["--reference", "stroke"]),
        (["--reference", "step:"], ["step:A needs a number"]),
        (["--reference", "ramp:3"], ["expected step:A"]),
        (["--reference", "move:25@100,2000"], ["--reference", "move:25@100,2000", "outside the stroke"]),
        (["--reference", "moves:+10,+10@100,2000"], ["--reference", "outside the stroke"]),
        (["--reference", "move:10@0,2000"], ["move:10@0,2000", "velocity V", "> 0 mm/s", "got 0"]),
        (["--reference", "move:10@100,inf"], ["acceleration A", "finite", "got inf"]),
        (["--reference", "move:10@100,2000,-1"], ["jerk J", "got -1"]),
        (["--reference", "move:0@100,2000"], ["distance D", "!= 0"]),
        (["--reference", "move:10@100"], ["2 or 3 limits V,A[,J], got 1"]),
        (["--reference", "move:10"], ["expected move:D@V,A[,J]"]),
        (["--reference", "move:5,5@100,2000"], ["one distance D", "moves:"]),
        (["--reference", "move:x@100,2000"], ["D needs numbers", "'x'"]),
        (["--reference", "moves:5,-5@100,2000/-1"], ["dwell W", ">= 0 s", "got -1"]),
        (["--reference", "moves:5,-5@100,2000/soon"], ["dwell W needs a number", "'soon'"]),
        (["--reference", "csv:"], ["expected csv:PATH"]),
        (["--reference", "csv:/nonexistent/t.csv"], ["cannot read /nonexistent/t.csv"]),
        (["--band", "-1"], ["--band", "-1", ">= 0 mm"]),
        (["--band", "inf"], ["--band", "finite"]),
        (["--monitoring", "nan"], ["--monitoring"]),
        (["--seed", "-1"], ["--seed"]),
        (["--out", ""], ["--out", "empty"]),
        (["--plot", ""], ["--plot", "empty"]),
        # issue 26: the plant options, each error blaming the option at fault
        (["--sample-time", "36.5"], ["--sample-time 36.5 s", "<= 1 s", "36.5 ms is 0.0365 s"]),
        (["--sample-time", "0"], ["--sample-time", "> 0"]),
        (["--sample-time", "0.5", "--duration", "0.1"], ["--duration", "one sample", "500 ms"]),
        (["--mass-kg", "0"], ["--mass-kg 0 kg", "> 0 kg"]),
        (["--mass-kg", "nan"], ["--mass-kg", "finite"]),
        (["--mass-kg", "1000"], ["--mass-kg 1000 kg", "<= 100 kg"]),
        (["--supply-kpa", "-5"], ["--supply-kpa -5 kPa", "> 0 kPa"]),
        (["--mass-kg", "7", "--supply-kpa", "200"], ["the plant (mass-kg 7, supply-kpa 200)", "cannot be delivered"]),
        (["--conductance-scale", "0"], ["--conductance-scale 0", "> 0"]),
        (["--noise-scale", "-1"], ["--noise-scale -1", ">= 0"]),
        (["--friction-scale", "inf"], ["--friction-scale", "finite"]),
        (["--delay-samples", "-1"], ["--delay-samples -1", ">= 0"]),
        (["--delay-samples", "50"], ["--delay-samples 50", "<= 20"]),
        (["--sample-time", "0.2"], ["--controller self-tuning on the plant (sample-time 0.2)"]),
        (["--controller", "selftuning"], ["--controller 'selftuning'", "did you mean 'self-tuning'?"]),
        (["--controller", "pid", "--impl", "c"], ["--impl c", "self-tuning-c"]),
    ],
)
def test_simulate_refuses(capsys, tmp_path, argv, must):
    args = ["simulate", "--out", str(tmp_path / "o.csv"), *argv]
    err = _one_line_error(capsys, *args, must=must)
    assert "frequency must be numbers" not in err
    assert not (tmp_path / "o.csv").exists()


@pytest.mark.parametrize(
    "argv,must",
    [
        (["--duration", "0.001"], ["--duration", "one sample"]),
        (["--duration", "inf"], ["--duration", "finite"]),
        (["--sample-time", "0.5", "--duration", "0.1"], ["--duration", "one sample", "500 ms"]),
        (["--sample-time", "36.5"], ["--sample-time 36.5 s", "<= 1 s", "36.5 ms is 0.0365 s"]),
        (["--controller", "selftuning"], ["--controller 'selftuning'", "did you mean 'self-tuning'?"]),
        (["--sample-time", "0"], ["--sample-time", "> 0"]),
        (["--sample-time", "nan"], ["--sample-time"]),
        (["--reference", "step:100"], ["--reference", "stroke"]),
        (["--reference", "sine:8@1000"], ["--reference", "Nyquist"]),
        (["--reference", "moves:+15,+5@100,2000"], ["--reference", "moves:+15,+5@100,2000/1", "stroke"]),
        (["--reference", "move:5@100,2000,nan"], ["jerk J", "finite"]),
        (["--kp", "nan"], ["--kp"]),
        (["--seed", "-1"], ["--seed"]),
        (["--log", ""], ["--log", "empty"]),
        (["--centre", "100"], ["--centre", "<= 35"]),
        (["--centre", "nan"], ["--centre"]),
        (["--centre", "4", "--reference", "square:5@0.25"], ["--reference", "stroke"]),
    ],
)
def test_run_refuses(capsys, tmp_path, argv, must):
    _one_line_error(capsys, "run", "--fast", "--quiet", "--log", str(tmp_path / "r.csv"), *argv, must=must)
    assert not (tmp_path / "r.csv").exists()


@pytest.mark.parametrize(
    "toml,must",
    [
        ("[rig]\nsuply_kpa = 600.0\n", ["[rig] suply_kpa = 600.0: unknown key (did you mean 'supply_kpa'?)"]),
        ("[rig]\nstroke_mm = -3.0\n", ["[rig] stroke_mm = -3.0", "> 0"]),
        ("[loop]\nsample_time_s = 36.5\n", ["[loop] sample_time_s = 36.5 s", "<= 1 s"]),
        ("[rig]\nsupply_kpa = 150.0\n", ["the plant (supply_kpa 150 from", "cannot be delivered"]),
    ],
)
def test_simulate_config_refuses(capsys, tmp_path, toml, must):
    """`simulate --config rig.toml`: a bad key or value is blamed on the file and the key (issue 26)."""
    cfg = tmp_path / "rig.toml"
    cfg.write_text(toml)
    _one_line_error(capsys, "simulate", "--config", str(cfg), "--out", str(tmp_path / "o.csv"), must=[str(cfg), *must])
    assert not (tmp_path / "o.csv").exists()


def test_run_on_hardware_checks_the_span_without_a_start(capsys, tmp_path):
    # the start is only known once read: a span larger than the stroke is refused before connecting
    _one_line_error(
        capsys,
        "run",
        "--backend",
        "modbus://127.0.0.1:1",
        "--reference",
        "sine:30@0.2",
        "--log",
        str(tmp_path / "r.csv"),
        must=["--reference", "spans"],
    )


def test_run_binary_config_names_the_file(capsys, tmp_path):
    p = tmp_path / "bin.toml"
    p.write_bytes(bytes(range(256)))
    _one_line_error(capsys, "run", "--fast", "--config", str(p), "--log", str(tmp_path / "r.csv"), must=[str(p)])


@pytest.mark.parametrize(
    "argv,must",
    [
        (["--seed", "-1"], ["--seed"]),
        (["--out", ""], ["--out", "empty"]),
        (["--only", "nope"], ["nope", "fig05"]),
    ],
)
def test_reproduce_refuses_before_running(capsys, tmp_path, monkeypatch, argv, must):
    monkeypatch.chdir(tmp_path)
    _one_line_error(capsys, "reproduce", *argv, must=must)
    assert list(tmp_path.iterdir()) == []  # nothing written, not even into the current directory


@pytest.mark.parametrize(
    "argv,must",
    [
        (["--tick", "0"], ["--tick"]),
        (["--tick", "inf"], ["--tick"]),
        (["--duration", "nan"], ["--duration"]),
        (["--start-position", "500"], ["--start-position", "<= 38"]),
        (["--host", "no-such-host.invalid"], ["--host", "no-such-host.invalid", "resolve"]),
        (["--host", "192.0.2.1"], ["--host", "192.0.2.1", "not an address of this machine"]),
        (["--seed", "-1"], ["--seed"]),
        (["--port", "70000"], ["--port"]),
        (["--reply-delay", "30"], ["--reply-delay", "MS:FRACTION"]),
        (["--reply-delay", "x:0.1"], ["--reply-delay", "MS:FRACTION"]),
        (["--reply-delay", "30:0"], ["--reply-delay", "FRACTION", "(0, 1]"]),
        (["--reply-delay", "-5:0.5"], ["--reply-delay", "MS", "(0, 10000]"]),
    ],
)
def test_rig_server_refuses(capsys, argv, must):
    _one_line_error(capsys, "rig-server", "--port", "0", "--duration", "0.1", *argv, must=must)


def test_rig_server_names_a_privileged_port(capsys, monkeypatch):
    import socket

    def deny(self, addr):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(socket.socket, "bind", deny)
    _one_line_error(
        capsys, "rig-server", "--port", "502", "--duration", "0.1", must=["--port 502", "permission denied", "5020"]
    )


def test_rig_server_names_a_port_in_use(capsys):
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        _one_line_error(
            capsys, "rig-server", "--port", str(port), "--duration", "0.1", must=[f"--port {port}", "in use"]
        )


# --- identify: file, line and column ------------------------------------------------------------


@pytest.fixture(scope="module")
def good_log(tmp_path_factory):
    from pneutune.experiments.runs import make_controller, simulate_run
    from pneutune.reference import parse_reference

    ctrl, params, vm = make_controller("p", "airpel")
    tr = simulate_run(params, ctrl, vm, parse_reference("square:4@0.5"), 5.0)
    p = tmp_path_factory.mktemp("logs") / "good.csv"
    tr.to_csv(p)
    return p


def _edit(src, dst, fn):
    lines = src.read_text().splitlines()
    header, rows = lines[0], [r.split(",") for r in lines[1:]]
    cols = header.split(",")
    fn(cols, rows)
    dst.write_text("\n".join([",".join(cols)] + [",".join(r) for r in rows]) + "\n")
    return dst


def test_identify_prints_a_readable_model(capsys, good_log):
    rc, out, err = _main(capsys, "identify", str(good_log))
    assert rc == 0, err
    assert "A(z^-1)      1 - 1.7" in out and "z^-2" in out
    assert "Inputs (1)" not in out and "dt = " not in out  # no raw python-control repr


def test_identify_names_row_and_column_of_text(capsys, good_log, tmp_path):
    def put(cols, rows):
        rows[9][cols.index("position_mm")] = "abc"

    p = _edit(good_log, tmp_path / "t.csv", put)
    _one_line_error(capsys, "identify", str(p), must=[str(p), "line 11", "'position_mm'", "'abc'"])


def test_identify_refuses_time_running_backwards(capsys, good_log, tmp_path):
    def rev(cols, rows):
        j = cols.index("time_s")
        ts = [r[j] for r in rows][::-1]
        for r, t in zip(rows, ts, strict=True):
            r[j] = t

    p = _edit(good_log, tmp_path / "rev.csv", rev)
    rc, out, err = _main(capsys, "identify", str(p))
    assert rc == 2 and out == "", out  # no fit printed before the error
    assert "line 3" in err and "'time_s'" in err and "does not increase" in err


def test_identify_refuses_non_uniform_time(capsys, good_log, tmp_path):
    def jitter(cols, rows):
        j = cols.index("time_s")
        rng = np.random.default_rng(1)
        t = np.cumsum(0.0365 * (1 + 0.3 * rng.random(len(rows))))
        for r, v in zip(rows, t, strict=True):
            r[j] = repr(float(v))

    p = _edit(good_log, tmp_path / "j.csv", jitter)
    _one_line_error(capsys, "identify", str(p), must=["'time_s'", "uniform", "line "])


def test_identify_splits_at_a_skipped_deadline(capsys, good_log, tmp_path):
    def skip(cols, rows):
        j = cols.index("time_s")
        for r in rows[40:]:
            r[j] = repr(float(r[j]) + 0.0365)

    p = _edit(good_log, tmp_path / "s.csv", skip)
    rc, out, err = _main(capsys, "identify", str(p))
    assert rc == 0, err
    assert "longest unbroken stretch" in out


def test_identify_missing_column_and_text_time(capsys, good_log, tmp_path):
    def drop(cols, rows):
        cols[cols.index("u_prime_kpa")] = "u"

    _one_line_error(capsys, "identify", str(_edit(good_log, tmp_path / "m.csv", drop)), must=["'u_prime_kpa'"])

    def text_time(cols, rows):
        rows[4][cols.index("time_s")] = "noon"

    _one_line_error(
        capsys, "identify", str(_edit(good_log, tmp_path / "tt.csv", text_time)), must=["line 6", "'time_s'", "'noon'"]
    )


def test_identify_binary_and_empty(capsys, tmp_path):
    b = tmp_path / "b.csv"
    b.write_bytes(bytes(range(256)) * 4)
    _one_line_error(capsys, "identify", str(b), must=[str(b)])
    e = tmp_path / "e.csv"
    e.write_text("")
    _one_line_error(capsys, "identify", str(e), must=[str(e), "empty"])


def test_pole_placement_model_log_names_the_flag(capsys, good_log, tmp_path):
    def put(cols, rows):
        rows[2][cols.index("u_prime_kpa")] = "x"

    p = _edit(good_log, tmp_path / "bad.csv", put)
    _one_line_error(
        capsys,
        "run",
        "--fast",
        "--controller",
        "pole-placement",
        "--model",
        str(p),
        "--log",
        str(tmp_path / "r.csv"),
        must=["--model", "line 4", "'u_prime_kpa'"],
    )


# --- the library ---------------------------------------------------------------------------------


def test_simulate_run_names_duration():
    from pneutune.experiments.runs import make_controller, simulate_run
    from pneutune.reference import parse_reference

    ctrl, params, vm = make_controller("p", "airpel")
    ref = parse_reference("step:2")
    for bad in (-1, 0.0, math.inf, math.nan, 0.001, 1e12):
        with pytest.raises(ValueError, match="duration_s"):
            simulate_run(params, ctrl, vm, ref, bad)
    with pytest.raises(TypeError, match="duration_s"):
        simulate_run(params, ctrl, vm, ref, "10")
    with pytest.raises(TypeError, match="reference"):
        simulate_run(params, ctrl, vm, "step:2", 1.0)


@pytest.mark.parametrize("bad", [5, None, 2.5, b"step:1", ["step:1"]])
def test_parse_reference_type(bad):
    from pneutune.reference import parse_reference

    with pytest.raises(TypeError, match="reference"):
        parse_reference(bad)


def test_check_reference():
    from pneutune.reference import check_reference, parse_reference

    kw = dict(stroke_mm=38.0, sample_time_s=0.0365, start_mm=19.0)
    assert check_reference(parse_reference("step:17"), **kw)
    assert check_reference(parse_reference("sine:8@13"), **kw)
    for bad in ("step:18.5", "step:-18.5", "sine:8@13.7", "square:19@0.2"):
        with pytest.raises(ValueError, match="--reference"):
            check_reference(parse_reference(bad), **kw)
    # unknown start (hardware): only the span must fit
    assert check_reference(parse_reference("step:30"), stroke_mm=38.0, sample_time_s=0.0365)
    with pytest.raises(ValueError, match="spans"):
        check_reference(parse_reference("sine:18.5@0.1"), stroke_mm=38.0, sample_time_s=0.0365)


@pytest.mark.parametrize(
    "text,must",
    [
        ("", ["needs at least 2 points", "got 0"]),
        ("time_s,position_mm\n0,0\n", ["needs at least 2 points", "got 1"]),
        ("0,0\n1,1\n1,2\n", ["point 3", "increase strictly", "1 s after 1 s"]),
        ("0,0\n2,1\n1,2\n", ["point 3", "increase strictly"]),
        ("0,0\n1,nan\n", ["point 2", "position_mm must be finite", "nan"]),
        ("0,0\ninf,1\n", ["point 2", "time_s must be finite"]),
        ("-1,0\n1,1\n", ["point 1", "time_s must be >= 0 s", "got -1"]),
        ("0,0\n1,x\n", ["line 2", "position_mm 'x' is not a number"]),
        ("0,0,3\n", ["line 1", "expected 2 columns", "got 3"]),
        ("t,y\n0,0\n", ["line 1", "expected the header time_s,position_mm", "'t,y'"]),
        ("time_s,position_mm\ntime_s,position_mm\n", ["line 2", "time_s 'time_s' is not a number"]),
    ],
)
def test_csv_trajectory_refuses(capsys, tmp_path, text, must):
    f = tmp_path / "traj.csv"
    f.write_text(text)
    _one_line_error(
        capsys, "simulate", "--out", str(tmp_path / "o.csv"), "--reference", f"csv:{f}", must=[f"csv:{f}", *must]
    )
    assert not (tmp_path / "o.csv").exists()


def test_csv_trajectory_outside_the_stroke(capsys, tmp_path):
    f = tmp_path / "traj.csv"
    f.write_text("time_s,position_mm\n0,0\n1,-19\n")
    _one_line_error(
        capsys, "simulate", "--out", str(tmp_path / "o.csv"), "--reference", f"csv:{f}", must=["outside the stroke"]
    )


def test_motion_profiles_in_python_refuse_in_one_line():
    from pneutune.reference import MotionProfile, Trajectory, TrapezoidalMove

    for args, word in (
        ((10, math.nan, 2000), "velocity V"),
        ((10, 100, 0), "acceleration A"),
        ((10, 100, 2000, 0.0), "jerk J"),
        ((math.inf, 100, 2000), "distance D"),
    ):
        with pytest.raises(ValueError, match=word) as exc:
            TrapezoidalMove(*args)
        assert "\n" not in str(exc.value)
    with pytest.raises(ValueError, match="start time"):
        TrapezoidalMove(10, 100, 2000, start_s=-1)
    with pytest.raises(ValueError, match="one or more TrapezoidalMove"):
        MotionProfile(())
    with pytest.raises(ValueError, match="dwell W"):
        MotionProfile((TrapezoidalMove(1, 100, 2000),), dwell_s=math.nan)
    with pytest.raises(ValueError, match="2 times but 3 positions"):
        Trajectory([0, 1], [0, 1, 2])


def test_validate_helpers():
    from pneutune.validate import number, sample_count, whole

    assert number("x", 3) == 3.0
    for bad, exc in ((True, TypeError), ("1", TypeError), (math.nan, ValueError), (-1, ValueError)):
        with pytest.raises(exc, match="^x"):
            number("x", bad, ge=0)
    assert whole("n", 4.0) == 4
    with pytest.raises(ValueError, match="whole"):
        whole("n", 4.5)
    assert sample_count("d", 1.0, 0.0365) == 27


def test_rig_toml_ain_outside_the_t7(capsys, tmp_path):
    p = tmp_path / "rig.toml"
    p.write_text("[sensors.p1]\nain = 99\n")
    _one_line_error(
        capsys,
        "run",
        "--fast",
        "--config",
        str(p),
        "--log",
        str(tmp_path / "r.csv"),
        must=[str(p), "[sensors.p1] ain = 99", "<= 13"],
    )


def test_sweep_refuses_an_empty_out(capsys, tmp_path, monkeypatch):
    from pathlib import Path

    monkeypatch.chdir(tmp_path)
    spec = Path(__file__).resolve().parents[1] / "examples" / "sweeps" / "quick.toml"
    _one_line_error(capsys, "sweep", str(spec), "--out", "", "--quiet", must=["--out", "empty"])
    assert list(tmp_path.iterdir()) == []


def test_a_duration_too_long_to_count_is_refused_not_overflowed():
    """A finite duration whose sample count overflows to inf (hypothesis found 6.6e306 s) is a ConfigError."""
    from pneutune.validate import ConfigError, sample_count

    with pytest.raises(ConfigError, match="too long to count"):
        sample_count("--duration", 6.561579942247453e306, 0.0365)
