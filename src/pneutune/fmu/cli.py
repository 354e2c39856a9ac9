"""`pneutune fmu export plant|controller|system --out DIR [--cylinder airpel|lip-seal] [--fmi 2|3]`.

Builds an FMI co-simulation FMU (C sources and a binary for this platform) of the twin or of the
self-tuner, or (``system``) both as FMI 2.0 FMUs with the SSP 1.0 package that connects them in a loop;
prints the path. Errors (an unknown cylinder, no C compiler, ``system`` with ``--fmi 3``) are one line, exit 2.
"""

from __future__ import annotations

import enum

import typer

from pneutune.names import Cylinder

fmu_app = typer.Typer(
    name="fmu",
    help="FMI 2.0 / 3.0 co-simulation FMUs of the twin and the self-tuner.",
    no_args_is_help=True,
    context_settings={"help_option_names": ["-h", "--help"]},
)


class Kind(str, enum.Enum):
    """What to export."""

    plant = "plant"
    controller = "controller"
    system = "system"


class FmiVersion(str, enum.Enum):
    """FMI version of the FMU."""

    v2 = "2"
    v3 = "3"


@fmu_app.command("export")
def export(
    kind: Kind = typer.Argument(
        ...,
        help="plant: the physics twin; controller: the self-tuner (pt_str_*); system: both (FMI 2) in an SSP 1.0 "
        "loop (.ssp).",
    ),
    out: str = typer.Option(..., "--out", metavar="DIR", help="Directory for the .fmu (created if missing)."),
    cylinder: Cylinder = typer.Option(Cylinder.airpel, "--cylinder", help="Cylinder preset (RigParams)."),
    fmi: FmiVersion = typer.Option(FmiVersion.v2, "--fmi", help="FMI version: 2 (2.0) or 3 (3.0)."),
) -> None:
    """Build a co-simulation FMU with its C sources and a binary for this platform, or the loop as an SSP
    (docs/fmu.md)."""
    from pneutune.fmu import export_fmu
    from pneutune.validate import nonempty_path

    out_dir = nonempty_path("--out", out)
    if kind is Kind.system:
        from pneutune.fmu.ssp import export_system

        if fmi is FmiVersion.v3:
            raise ValueError("--fmi 3: the system is FMI 2.0 (SSP 1.0 masters such as FMPy's simulate_ssp run FMI 2)")
        path = export_system(out_dir, cylinder=cylinder.value)
    else:
        path = export_fmu(kind.value, out_dir, cylinder=cylinder.value, fmi_version=fmi.value)
    typer.echo(str(path))


def register(app: typer.Typer) -> None:
    """Attach this room's commands to the `pneutune` app."""
    app.add_typer(fmu_app, name="fmu")
