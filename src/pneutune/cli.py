"""The `pneutune` command line (typer).

Each room registers its own commands (see `_register`); this module only builds the
app and turns expected errors into one line on stderr and a non-zero exit.
"""

from __future__ import annotations

import sys

import typer

from pneutune import __version__

app = typer.Typer(
    name="pneutune",
    help="Self-tuning control of pneumatic servo actuators.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


@app.callback()
def _root() -> None:
    """Self-tuning control of pneumatic servo actuators."""


@app.command()
def version() -> None:
    """Print the pneutune version."""
    typer.echo(__version__)


def _register() -> None:
    """Attach the commands that live next to the code they drive."""
    import importlib

    for mod in ("pneutune.experiments.cli", "pneutune.runtime.cli"):
        try:
            m = importlib.import_module(mod)
        except ModuleNotFoundError as exc:  # room not built yet
            if exc.name != mod:
                raise
            continue
        m.register(app)


def main(argv: list[str] | None = None) -> int:
    """Entry point: run the app; a usage or config error is one line on stderr, exit 2."""
    _register()
    try:
        app(args=argv, prog_name="pneutune", standalone_mode=False)
    except SystemExit as exc:
        return int(exc.code or 0)
    except typer.Abort:
        typer.echo("pneutune: aborted", err=True)
        return 130
    except typer.TyperException as exc:  # click usage errors (vendored by typer)
        if type(exc).__name__ == "NoArgsIsHelpError":
            return 0
        msg = exc.format_message() if hasattr(exc, "format_message") else str(exc)
        typer.echo(f"pneutune: {msg}", err=True)
        return int(getattr(exc, "exit_code", 2) or 2)
    except (ValueError, OSError, KeyError) as exc:
        typer.echo(f"pneutune: {exc}", err=True)
        return 2
    return 0


def run() -> None:
    """Console-script wrapper: exit with `main()`'s code."""
    sys.exit(main())


if __name__ == "__main__":
    run()
