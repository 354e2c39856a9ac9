"""The `pneutune` command line (typer).

Each room registers its own commands (see `_register`); this module only builds the
app and turns expected errors into one line on stderr and a non-zero exit.
"""

from __future__ import annotations

import os
import sys

import typer
import typer.core

from pneutune import __version__, native

#: Exit code of an unexpected error (one line; PNEUTUNE_DEBUG=1 shows the traceback).
EXIT_INTERNAL = 4

app = typer.Typer(
    name="pneutune",
    help="Self-tuning control of pneumatic servo actuators.",
    no_args_is_help=True,
    add_completion=True,  # --install-completion / --show-completion for bash, zsh, fish, PowerShell
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)


def _flag_type_blank(display_type_rich):
    """Flags take no value: the help shows no type for them (typer would print ``<bool>``)."""

    def display(self, ctx):
        if getattr(self, "is_flag", False) and self.metavar is None:
            return None
        return display_type_rich(self, ctx)

    display.__wrapped__ = display_type_rich
    return display


if hasattr(typer.core.TyperOption, "display_type_rich") and not hasattr(
    typer.core.TyperOption.display_type_rich, "__wrapped__"
):
    # a patch of typer's help rendering (see _flag_type_blank): assigning to the method is the point
    typer.core.TyperOption.display_type_rich = _flag_type_blank(  # type: ignore[method-assign]
        typer.core.TyperOption.display_type_rich
    )


# The enums live in the neutral pneutune.names (the rooms' CLIs import them from there, so no room
# imports this module back); kept here under their old names.
from pneutune.names import ControllerKind, Cylinder  # noqa: E402,F401


def _print_version(value: bool) -> None:
    if value:
        typer.echo(__version__)
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(
        False, "--version", "-V", help="Print the pneutune version and exit.", callback=_print_version, is_eager=True
    ),
    debug: bool = typer.Option(
        False, "--debug", help="On an internal error, print the traceback (as PNEUTUNE_DEBUG=1 does)."
    ),
) -> None:
    """Self-tuning control of pneumatic servo actuators."""
    if debug:
        os.environ["PNEUTUNE_DEBUG"] = "1"


@app.command()
def version() -> None:
    """Print the pneutune version."""
    typer.echo(__version__)


_registered = False


def _register() -> None:
    """Attach the commands that live next to the code they drive (once)."""
    global _registered
    if _registered:
        return
    from pneutune.experiments import cli as experiments_cli
    from pneutune.fmu import cli as fmu_cli
    from pneutune.runtime import cli as runtime_cli
    from pneutune.sweep import cli as sweep_cli

    experiments_cli.register(app)
    fmu_cli.register(app)
    runtime_cli.register(app)
    sweep_cli.register(app)
    _registered = True


def main(argv: list[str] | None = None) -> int:
    """Entry point: run the app; a usage or config error is one line on stderr, exit 2."""
    _register()
    try:
        # Without standalone mode click returns typer.Exit's code instead of exiting.
        rc = app(args=argv, prog_name="pneutune", standalone_mode=False)
        return rc if isinstance(rc, int) else 0
    except SystemExit as exc:
        return int(exc.code or 0)
    except typer.Abort:
        typer.echo("pneutune: aborted", err=True)
        return 130
    except typer.TyperException as exc:  # click usage errors (vendored by typer)
        if type(exc).__name__ == "NoArgsIsHelpError":
            return 0
        msg = exc.format_message() if hasattr(exc, "format_message") else str(exc)
        typer.echo(f"pneutune: {_choice_hint(msg)}", err=True)
        return int(getattr(exc, "exit_code", 2) or 2)
    except KeyboardInterrupt:
        typer.echo("pneutune: interrupted", err=True)
        return 130
    except (ValueError, OSError, native.LibraryNotBuilt) as exc:
        # a user's input or file, or an installation to fix (LibraryNotBuilt's message says how). A TypeError or
        # KeyError is a bug, not the user's: it is an internal error below, so it is not hidden as one.
        typer.echo(f"pneutune: {_one_line(exc)}", err=True)
        return 2
    except Exception as exc:  # never a traceback for the user
        if os.environ.get("PNEUTUNE_DEBUG"):
            raise
        typer.echo(
            f"pneutune: internal error: {type(exc).__name__}: {_one_line(exc)} "
            "(run with --debug, or PNEUTUNE_DEBUG=1, for the traceback)",
            err=True,
        )
        return EXIT_INTERNAL


def _choice_hint(msg: str) -> str:
    """A refused choice (typer's "Value error, 'airpl' is not one of 'airpel', 'lip-seal'.") as one plain line with
    the closest choice: "Invalid value for '--cylinder': 'airpl' (did you mean 'airpel'?); choose airpel, lip-seal"."""
    import re

    from pneutune.errors import did_you_mean

    m = re.search(r"(?:Value error, )?'([^']*)' is not one of ((?:'[^']*'(?:, )?)+)\.?$", msg)
    if m is None:
        return msg
    value, choices = m.group(1), re.findall(r"'([^']*)'", m.group(2))
    return f"{msg[: m.start()]}{value!r}{did_you_mean(value, choices)}; choose {', '.join(choices)}"


def _one_line(exc: BaseException) -> str:
    """The message of `exc` on one line (KeyError quotes its key; keep it readable)."""
    msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else str(exc)
    return " ".join(str(msg).split()) or type(exc).__name__


def run() -> None:
    """Console-script wrapper: exit with `main()`'s code."""
    sys.exit(main())


if __name__ == "__main__":
    run()
