"""The command-line options `pneutune run` and `pneutune commission` share, declared once.

Each is a `typer.Option` description (immutable): the two commands take it as the default of
their parameter, so the flag, its default and its help cannot drift apart between them.
"""

from __future__ import annotations

from pathlib import Path

import typer

#: --backend: where the loop's reads and writes go.
BACKEND_OPTION: str = typer.Option(
    "sim",
    "--backend",
    help="sim (the twin in-process) or modbus://HOST:PORT (a LabJack T7 or `pneutune rig-server`).",
)
#: --config: the rig TOML.
CONFIG_OPTION: Path | None = typer.Option(None, "--config", help="Rig TOML merged over the default (docs/runtime.md).")
#: --realtime/--fast: the sim backend's pace.
REALTIME_OPTION: bool = typer.Option(
    True, "--realtime/--fast", help="sim: paced in real time (default) or as fast as possible."
)
#: --seed: the twin's sensor noise.
SEED_OPTION: int = typer.Option(0, "--seed", min=0, help="sim: seed of the twin's sensor noise (>= 0).")
