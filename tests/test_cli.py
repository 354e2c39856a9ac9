"""The CLI shell: version, and errors as one line with a non-zero exit."""

import re
import subprocess
import sys


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "pneutune.cli", *args], capture_output=True, text=True)


def test_version():
    """`pneutune version` prints the one version: the package's, which the installed metadata reads."""
    from importlib.metadata import version

    from pneutune import __version__

    r = _cli("version")
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == __version__, r.stdout
    assert re.fullmatch(r"\d+\.\d+\.\d+", __version__), __version__  # PT_VERSION_* holds three numbers
    assert version("pneutune") == __version__, "installed metadata is stale: reinstall (make test does)"


def test_unknown_command_is_one_line():
    r = _cli("no-such-command")
    assert r.returncode != 0
    assert "Traceback" not in r.stderr


def test_typer_exit_code_passes_through():
    import typer

    from pneutune import cli

    @cli.app.command("exit-probe", hidden=True)
    def _probe() -> None:
        raise typer.Exit(code=3)

    assert cli.main(["exit-probe"]) == 3


# --- issue 14: --version, -h, every --help, every documented example ------------------------------

import shlex  # noqa: E402
import tomllib  # noqa: E402
from pathlib import Path  # noqa: E402

import pytest  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
EXAMPLES = tomllib.loads((ROOT / "docs" / "examples.toml").read_text())["example"]
SUBCOMMANDS = [
    "version",
    "reproduce",
    "simulate",
    "identify",
    "report",
    "run",
    "rig-server",
    "sweep",
    "fmu",
    "dashboard",
    "commission",
]


def test_version_and_short_help_flags():
    from pneutune import __version__

    for flag in ("--version", "-V"):
        r = _cli(flag)
        assert r.returncode == 0 and r.stdout.strip() == __version__, (flag, r.stdout, r.stderr)
    r = _cli("-h")
    assert r.returncode == 0 and "Usage: pneutune" in r.stdout, r.stderr
    r = _cli("simulate", "-h")
    assert r.returncode == 0 and "--reference" in r.stdout, r.stderr


@pytest.mark.parametrize("sub", SUBCOMMANDS)
def test_every_help(sub, capsys):
    from pneutune import cli

    assert cli.main([sub, "--help"]) == 0
    out = capsys.readouterr().out
    assert f"Usage: pneutune {sub}" in out
    assert "<bool>" not in out  # a flag takes no value: no type shown
    assert "Traceback" not in out


def _documented_commands() -> set[str]:
    cmds = set()
    for doc in DOCS:
        text = doc.read_text(encoding="utf-8")
        for block in re.findall(r"```[a-z]*\n(.*?)```", text, flags=re.S):
            joined = re.sub(r"\\\n\s*", " ", block)
            for line in joined.splitlines():
                line = line.split("#", 1)[0].strip().rstrip("&").strip()
                line = re.sub(r"^\.venv/bin/", "", line)
                if line.startswith("pneutune "):
                    cmds.add(" ".join(line.split()))
        for span in re.findall(r"`(pneutune [^`]+)`", text):
            if len(span.split()) >= 3:
                cmds.add(" ".join(span.split()))
    return cmds


def _parse(argv: list[str]) -> None:
    """Parse `argv` against the CLI as click would before running it (no command is run)."""
    import typer.main

    from pneutune import cli

    cli._register()
    group = typer.main.get_command(cli.app)
    ctx = group.make_context("pneutune", list(argv), resilient_parsing=False)
    head = list(getattr(ctx, "_protected_args", None) or [])  # click >= 8.2 (protected_args is deprecated)
    name, sub, rest = group.resolve_command(ctx, head + list(ctx.args))
    sub.make_context(name, rest, parent=ctx)


def test_documented_examples_are_listed_as_data():
    listed = {" ".join(e["cmd"].split()) for e in EXAMPLES}
    missing = _documented_commands() - listed
    assert not missing, f"add these to docs/examples.toml: {sorted(missing)}"


@pytest.mark.parametrize("example", EXAMPLES, ids=lambda e: e["cmd"][9:60])
def test_documented_example_parses(example):
    _parse(shlex.split(example["cmd"])[1:])


def test_documented_examples_run(tmp_path):
    """Each example's fast variant runs in order (identify reads what simulate wrote)."""
    for e in EXAMPLES:
        if "fast" not in e:
            continue
        argv = shlex.split(e["fast"].format(tmp=tmp_path))[1:]
        r = _cli(*argv)
        assert r.returncode == 0, (e["fast"], r.stderr[-2000:])
        assert "Traceback" not in r.stderr


def test_a_missing_c_library_is_one_line_that_says_how_to_build_it(monkeypatch, tmp_path, capsys):
    """`simulate --impl c` without the C core: one line naming the fix, exit 2, not an internal error."""
    from pneutune import cli, native
    from pneutune.embedded import _ffi

    monkeypatch.setattr(native, "search_dirs", lambda: [tmp_path])
    _ffi.load.cache_clear()
    try:
        rc = cli.main(["simulate", "--impl", "c", "--duration", "1", "--out", str(tmp_path / "x.csv")])
    finally:
        _ffi.load.cache_clear()  # later tests load the real library again
    err = capsys.readouterr().err
    assert rc == 2, err
    assert err.count("\n") == 1 and "internal error" not in err, err
    assert "was not found in" in err and "make -C embedded all" in err and "pip install -e ." in err, err
    assert not (tmp_path / "x.csv").exists()


def test_a_bug_is_an_internal_error_not_the_users(monkeypatch, tmp_path, capsys):
    """A TypeError or KeyError inside a command is a bug: exit 4, one line saying "internal error" (not exit 2, which
    blames the user's input); `--debug` shows the traceback instead."""
    from pneutune import cli
    from pneutune.experiments import runs

    def broken(*args, **kwargs):
        raise KeyError("u_prime")

    monkeypatch.setattr(runs, "simulate_run", broken)
    monkeypatch.delenv("PNEUTUNE_DEBUG", raising=False)
    rc = cli.main(["simulate", "--duration", "1", "--out", str(tmp_path / "x.csv")])
    err = capsys.readouterr().err
    assert rc == cli.EXIT_INTERNAL == 4, err
    assert err.count("\n") == 1 and "internal error: KeyError: u_prime" in err and "--debug" in err, err
    with pytest.raises(KeyError):
        cli.main(["--debug", "simulate", "--duration", "1", "--out", str(tmp_path / "x.csv")])
    monkeypatch.delenv("PNEUTUNE_DEBUG", raising=False)


def test_simulate_prints_move_complete(tmp_path, capsys):
    """`simulate` prints the move-complete figures of a move, computed from the run it wrote; none for a sine."""
    import numpy as np

    from pneutune import cli
    from pneutune.metrics import move_metrics

    out = tmp_path / "run.csv"
    argv = ["simulate", "--controller", "p", "--reference", "move:5@100,2000", "--duration", "4", "--out", str(out)]
    assert cli.main([*argv, "--band", "0.5", "--monitoring", "0.2"]) == 0
    text = capsys.readouterr().out
    data = np.genfromtxt(out, delimiter=",", names=True)
    m = move_metrics({k: data[k] for k in data.dtype.names}, band_mm=0.5, monitoring_s=0.2)
    assert m["moves"] == 1
    assert f"1 move: error during the moves max {m['move_error_during_mm']:.3f} mm" in text
    assert f"overshoot past the target max {m['move_overshoot_mm']:.3f} mm" in text
    assert "complete (+-0.5 mm held 0.2 s)" in text
    assert (
        cli.main(["simulate", "--controller", "p", "--reference", "sine:3@0.5", "--duration", "2", "--out", str(out)])
        == 0
    )
    assert " move" not in capsys.readouterr().out.replace(str(out), "")


# --- issue 26: the plant options of `simulate`, every controller name, completion, the reference warning ----------


def _csv(path):
    import numpy as np

    data = np.genfromtxt(path, delimiter=",", names=True)
    return {k: data[k] for k in data.dtype.names}


def test_simulate_plant_options_are_the_plant(tmp_path, capsys):
    """`--mass-kg 7 --supply-kpa 500 --sample-time 0.03` runs the twin of that plant: the same trace, bit for bit,
    as `simulate_run` on the preset with those fields replaced (the sweep's way of making a plant), to the CSV's
    10 significant digits."""
    import dataclasses

    import numpy as np

    from pneutune import cli
    from pneutune.control import ValveMap
    from pneutune.experiments.runs import simulate_run
    from pneutune.factory import build_controller
    from pneutune.reference import parse_reference
    from pneutune.rig import preset

    out = tmp_path / "heavy.csv"
    argv = ["simulate", "--controller", "p", "--mass-kg", "7", "--supply-kpa", "500", "--sample-time", "0.03"]
    assert cli.main([*argv, "--duration", "3", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "at 30.0 ms" in text and "(mass-kg 7, supply-kpa 500, sample-time 0.03)" in text, text
    params = dataclasses.replace(preset("airpel"), mass_kg=7.0, supply_kpa=500.0, sample_time=0.03)
    vm = ValveMap.for_rig(params, choked=False)
    trace = simulate_run(params, build_controller("p", params, vm), vm, parse_reference("step:10"), 3.0)
    got = _csv(out)
    assert np.allclose(got["position_mm"], trace["position_mm"], rtol=1e-9, atol=0)
    assert np.allclose(got["u_prime_kpa"], trace["u_prime_kpa"], rtol=1e-9, atol=0)
    # and it is another plant than the preset's: P control holds the heavier load at a higher command
    assert cli.main(["simulate", "--controller", "p", "--duration", "3", "--out", str(tmp_path / "nominal.csv")]) == 0
    nominal = _csv(tmp_path / "nominal.csv")
    assert got["u_prime_kpa"][-1] > nominal["u_prime_kpa"][-1] + 50.0


def test_simulate_scales_and_config(tmp_path, capsys):
    """--noise-scale 0 gives noiseless sensors; --config's [rig] and [loop] set the plant as the options do."""
    import numpy as np

    from pneutune import cli

    quiet = tmp_path / "quiet.csv"
    base = ["simulate", "--controller", "p", "--reference", "step:0", "--duration", "2"]
    assert cli.main([*base, "--noise-scale", "0", "--out", str(quiet)]) == 0
    assert cli.main([*base, "--noise-scale", "0", "--seed", "7", "--out", str(tmp_path / "quiet7.csv")]) == 0
    # no noise: the seed changes nothing
    assert np.array_equal(_csv(quiet)["position_mm"], _csv(tmp_path / "quiet7.csv")["position_mm"])
    assert cli.main([*base, "--out", str(tmp_path / "noisy.csv")]) == 0
    assert not np.array_equal(_csv(quiet)["position_mm"], _csv(tmp_path / "noisy.csv")["position_mm"])
    cfg = tmp_path / "rig.toml"
    cfg.write_text("[rig]\nsupply_kpa = 600.0\n[loop]\nsample_time_s = 0.025\n")
    capsys.readouterr()
    assert cli.main([*base, "--config", str(cfg), "--out", str(tmp_path / "cfg.csv")]) == 0
    assert f"supply_kpa 600 from {cfg}" in capsys.readouterr().out
    opt = ["--supply-kpa", "600", "--sample-time", "0.025"]
    assert cli.main([*base, *opt, "--out", str(tmp_path / "opt.csv")]) == 0
    assert np.array_equal(_csv(tmp_path / "cfg.csv")["position_mm"], _csv(tmp_path / "opt.csv")["position_mm"])
    # an option overrides the file
    assert cli.main([*base, "--config", str(cfg), "--sample-time", "0.03", "--out", str(tmp_path / "o.csv")]) == 0
    assert "at 30.0 ms" in capsys.readouterr().out


@pytest.mark.parametrize("name", ["pid", "pole-placement-commissioned", "self-tuning-c", "STR"])
def test_every_table_name_simulates_and_runs(name, tmp_path, capsys):
    """`--controller` of `simulate` and `run` takes the table's names (and aliases), PID included."""
    from _c_core import require_library
    from pneutune import cli

    if name.endswith("-c"):
        require_library()
    assert cli.main(["simulate", "--controller", name, "--duration", "2", "--out", str(tmp_path / "s.csv")]) == 0
    log = tmp_path / "r.csv"
    assert cli.main(["run", "--fast", "--quiet", "--controller", name, "--duration", "2", "--log", str(log)]) == 0
    out = capsys.readouterr().out
    assert "run: 55 samples (armed) on sim" in out, out
    import json

    meta = json.loads(log.with_suffix(".json").read_text())
    assert meta["controller"] == name.lower().replace("str", "self-tuning")


def test_reference_in_metres_is_warned(tmp_path, capsys):
    """`--reference step:0.005` (5 mm typed in metres) runs, with a warning naming the sensor's resolution."""
    from pneutune import cli

    out = tmp_path / "m.csv"
    assert cli.main(["simulate", "--reference", "step:0.005", "--duration", "2", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "warning: --reference step:0.005 moves at most 0.005 mm" in err
    assert "resolution 0.0046 mm" in err and "typed in metres? 0.005 m is 5 mm" in err
    assert out.exists()
    log = tmp_path / "r.csv"
    assert (
        cli.main(["run", "--fast", "--quiet", "--reference", "step:0.005", "--duration", "1", "--log", str(log)]) == 0
    )
    assert "typed in metres?" in capsys.readouterr().err
    assert cli.main(["simulate", "--reference", "step:0.5", "--duration", "2", "--out", str(out)]) == 0
    assert "warning" not in capsys.readouterr().err


def test_shell_completion(tmp_path):
    """Completion (typer's): the commands, and --controller's names from the table."""
    import os

    env = dict(
        os.environ, _PNEUTUNE_COMPLETE="complete_bash", COMP_WORDS="pneutune simulate --controller pole", COMP_CWORD="3"
    )
    exe = Path(sys.executable).parent / "pneutune"
    r = subprocess.run([str(exe)], env=env, capture_output=True, text=True, timeout=60)
    assert r.stdout.split() == ["pole-placement", "pole-placement-commissioned"], (r.stdout, r.stderr)
    env.update(COMP_WORDS="pneutune sim", COMP_CWORD="1")
    r = subprocess.run([str(exe)], env=env, capture_output=True, text=True, timeout=60)
    assert r.stdout.split() == ["simulate"], r.stdout
    r = _cli("--show-completion", "bash")
    assert r.returncode == 0 and "_PNEUTUNE_COMPLETE" in r.stdout, (r.stdout, r.stderr)


@pytest.mark.parametrize(
    "argv,line",
    [
        (["simulate", "--cylinder", "airpl"], "Invalid value for '--cylinder': 'airpl' (did you mean 'airpel'?); "),
        (["simulate", "--impl", "cc"], "Invalid value for '--impl': 'cc' (did you mean 'c'?); choose python, c"),
        (["simulate", "--cylinder", "zzz"], "Invalid value for '--cylinder': 'zzz'; choose airpel, lip-seal"),
    ],
)
def test_a_refused_choice_says_what_was_meant(argv, line, capsys):
    """typer's "Value error, 'x' is not one of ..." becomes one plain line with the closest choice (issue 26)."""
    from pneutune import cli

    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"pneutune: {line}") and err.count("\n") == 1 and "Value error" not in err, err
