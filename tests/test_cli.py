"""The CLI shell: version, and errors as one line with a non-zero exit."""

import subprocess
import sys


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "pneutune.cli", *args], capture_output=True, text=True)


def test_version():
    r = _cli("version")
    assert r.returncode == 0 and r.stdout.strip()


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
