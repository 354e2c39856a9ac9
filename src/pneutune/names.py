"""Command-line names shared by the rooms (a neutral module: the CLI of each room imports it, not `pneutune.cli`).

`Cylinder` names the paper's two cylinders (Table I); `ControllerKind` the controllers a run or a
simulation can be started with: the names of the one table `pneutune.factory.CONTROLLERS`
(tests/test_factory_table.py checks that they are the same).  `pneutune.cli` re-exports both under their old names.
"""

from __future__ import annotations

import enum


class Cylinder(str, enum.Enum):
    """The paper's two cylinders (Table I), by command-line name."""

    airpel = "airpel"
    lip_seal = "lip-seal"


class ControllerKind(str, enum.Enum):
    """The controllers by command-line name: the paper's three, its self-tuner as published, the self-tuners on
    the C99 core and the fixed baselines (PID, pole placement with an observer pole) — every name of the table."""

    p = "p"
    pole_placement = "pole-placement"
    self_tuning = "self-tuning"
    self_tuning_paper = "self-tuning-paper"
    self_tuning_c = "self-tuning-c"
    self_tuning_paper_c = "self-tuning-paper-c"
    pid = "pid"
    pole_placement_commissioned = "pole-placement-commissioned"
