"""Command-line names shared by the rooms (a neutral module: the CLI of each room imports it, not `pneutune.cli`).

`Cylinder` names the paper's two cylinders (Table I); `ControllerKind` the built-in controllers by name: the
names of the one table `pneutune.factory.CONTROLLERS` as shipped (tests/test_factory_table.py checks that each is
one).  The commands read the table itself (`simulate`, `run`, `sweep`, their help and shell completion), so a
controller added to the table needs no member here.  `pneutune.cli` re-exports both under their old names.
"""

from __future__ import annotations

import enum


class Cylinder(str, enum.Enum):
    """The paper's two cylinders (Table I), by command-line name."""

    airpel = "airpel"
    lip_seal = "lip-seal"


class ControllerKind(str, enum.Enum):
    """The built-in controllers by command-line name: the paper's three, its self-tuner as published, the self-tuners
    on the C99 core and the fixed baselines (PID, pole placement with an observer pole) — names of the table."""

    p = "p"
    pole_placement = "pole-placement"
    self_tuning = "self-tuning"
    self_tuning_paper = "self-tuning-paper"
    self_tuning_c = "self-tuning-c"
    self_tuning_paper_c = "self-tuning-paper-c"
    pid = "pid"
    pole_placement_commissioned = "pole-placement-commissioned"
