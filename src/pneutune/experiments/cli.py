"""Commands of the experiments room: `reproduce`, `simulate`, `identify`, `report` (one run log's report).

Each command lives in its own module (`cli_reproduce`, `cli_simulate`, `cli_identify`, `cli_report`); this
module registers them on the `pneutune` app and keeps every name importable from here.
"""

from __future__ import annotations

import typer

from pneutune.experiments import BACKGROUND
from pneutune.experiments.cli_common import _writable_dir
from pneutune.experiments.cli_identify import (
    MIN_EXPLAINED,
    _fit_warnings,
    _identify_json,
    _identify_text,
    _longest_stretch,
    _plot_residuals,
    _poly,
    _selection,
    _timebase,
    _transfer_function,
    identify,
)
from pneutune.experiments.cli_report import report
from pneutune.experiments.cli_reproduce import _in_background, reproduce
from pneutune.experiments.cli_simulate import (
    _MAX_SCALE,
    _PLANT_BOUNDS,
    CONTROLLER_HELP,
    MAX_DELAY_SAMPLES,
    Impl,
    Noise,
    _config_overrides,
    _Override,
    _scale_overrides,
    check_impl_c,
    complete_controller,
    move_summary,
    plant_from_options,
    simulate,
)


def register(app: typer.Typer) -> None:
    """Attach this room's commands to the `pneutune` app."""
    app.command("reproduce")(reproduce)
    app.command("simulate")(simulate)
    app.command("identify")(identify)
    app.command("report")(report)


__all__ = [
    "BACKGROUND",
    "CONTROLLER_HELP",
    "MAX_DELAY_SAMPLES",
    "MIN_EXPLAINED",
    "_MAX_SCALE",
    "_PLANT_BOUNDS",
    "Impl",
    "Noise",
    "_Override",
    "_config_overrides",
    "_fit_warnings",
    "_identify_json",
    "_identify_text",
    "_in_background",
    "_longest_stretch",
    "_plot_residuals",
    "_poly",
    "_scale_overrides",
    "_selection",
    "_timebase",
    "_transfer_function",
    "_writable_dir",
    "check_impl_c",
    "complete_controller",
    "identify",
    "move_summary",
    "plant_from_options",
    "register",
    "report",
    "reproduce",
    "simulate",
]
