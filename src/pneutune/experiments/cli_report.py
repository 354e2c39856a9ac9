"""`pneutune report`: one run log drawn and scored (`pneutune.metrics`) into an HTML page."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer

from pneutune.experiments.cli_common import _writable_dir
from pneutune.metrics import MOVE_BAND_MM, MOVE_MONITORING_S
from pneutune.names import Cylinder


def report(
    log: Path = typer.Argument(
        ...,
        metavar="LOG.csv",
        help="A run log: `simulate --out`, `run --log` or `commission --log` (any CSV with "
        "time_s, reference_mm, position_mm; its .json sidecar, when there is one, says the plant and the run).",
    ),
    out: str = typer.Option(..., "--out", metavar="DIR", help="Directory for index.html, the PNGs and metrics.json."),
    cylinder: Cylinder | None = typer.Option(
        None,
        "--cylinder",
        help="The plant's preset (stroke, spec thresholds) when the log has no sidecar; default the sidecar's, "
        "else airpel.",
    ),
    settle: float = typer.Option(
        0.0, "--settle", metavar="S", help="Judge tracking and steps after this time (s, >= 0), as a sweep's settle_s."
    ),
    band: float = typer.Option(
        MOVE_BAND_MM, "--band", metavar="MM", help="Move complete: tolerance band about each target (mm, >= 0)."
    ),
    monitoring: float = typer.Option(
        MOVE_MONITORING_S, "--monitoring", metavar="S", help="Move complete: time the load stays in the band (s)."
    ),
) -> None:
    """Draw and score one run log (simulated or from a rig) into OUT: the report's figures and metrics as an HTML
    page with PNGs, and metrics.json.

    The metrics are `pneutune.metrics`' (docs/sweeps.md): tracking, steps, "move complete", the start,
    end-stop contacts, the estimator, and the hard / spec failure classes of the cylinder's spec.
    """
    from pneutune.metrics import SPECS, Spec
    from pneutune.report.log_report import write_log_report
    from pneutune.runtime.log import read_log, read_sidecar, sidecar_path
    from pneutune.validate import nonempty_path, number

    number("--settle", settle, ge=0.0, unit="s")
    number("--band", band, ge=0.0, unit="mm")
    number("--monitoring", monitoring, ge=0.0, unit="s")
    path = Path(nonempty_path("LOG", str(log)))
    if not path.is_file():
        raise ValueError(f"LOG {str(path)!r}: no such file")
    cols = read_log(path, numeric=("time_s", "reference_mm", "position_mm"))
    meta: dict[str, Any] = {}
    if sidecar_path(path).exists():
        try:
            meta = read_sidecar(path)
        except (OSError, ValueError) as exc:
            typer.echo(f"pneutune: warning: {sidecar_path(path)} not read ({exc}); the log alone is scored", err=True)
    name, params, true_balance, recorded = _plant(meta, cylinder)
    out_dir = _writable_dir(Path(nonempty_path("--out", out)))
    about = _about(path, meta, params, recorded)
    res = write_log_report(
        cols,
        out_dir,
        title=f"pneutune report: {path.name}",
        figure_title=path.name,
        stroke_mm=params.stroke_mm,
        settle_s=settle,
        true_balance_kpa=true_balance,
        spec=SPECS.get(name, Spec()),
        band_mm=band,
        monitoring_s=monitoring,
        about=about,
    )
    m = res.metrics
    verdict = "hard failure" if m["hard_failure"] else "outside the spec" if m["spec_failure"] else "within the spec"
    why = f" ({'; '.join(m['reasons'])})" if m["reasons"] else ""
    typer.echo(
        f"wrote {res.index} ({len(res.figures)} figures, metrics.json): {m['samples_scored']} samples, RMS error "
        f"{m['rms_error_mm']:.3g} mm after {settle:g} s; {verdict}{why}"
    )


def _plant(meta: dict[str, Any], cylinder: Cylinder | None) -> tuple[str, Any, float | None, bool]:
    """(cylinder name, RigParams, the twin's true balance or None, whether the params were recorded) of a log: its
    sidecar's plant when it has one, else the --cylinder preset (default the sidecar's cylinder, else airpel)."""
    from pneutune.rig import RigParams, preset

    name = cylinder.value if cylinder is not None else str(meta.get("cylinder") or "airpel")
    params = preset(name if name in ("airpel", "lip-seal") else "airpel")
    true_balance = None
    recorded = False
    if isinstance(meta.get("params"), dict):
        try:
            params = RigParams(**meta["params"])
            recorded = True
            if meta.get("backend") == "sim":  # the twin's own balance: known only where the plant is the twin
                true_balance = params.nominal_balance_kpa
        except (TypeError, ValueError):
            pass
    return name, params, true_balance, recorded


def _about(path: Path, meta: dict[str, Any], params: Any, recorded: bool) -> list[tuple[str, str]]:
    """The report's "about" lines: the log, what its sidecar says of the run, and the plant (or what is assumed)."""
    about = [("log", str(path))]
    for key, label in (
        ("command", "made by"),
        ("controller_description", "controller"),
        ("backend", "backend"),
        ("reference", "reference"),
        ("start_time_iso", "started"),
    ):
        if meta.get(key) not in (None, ""):
            about.append((label, str(meta[key])))
    if recorded:
        about.append(("plant", f"{params.name}, {params.mass_kg:g} kg, {params.supply_kpa:g} kPa supply"))
    else:  # a trace of `simulate` has no sidecar: say what is assumed, not a load it may not have had
        assumed = f"not recorded with the log; the stroke and spec of the {params.name} preset (--cylinder)"
        about.append(("plant", assumed))
    return about
