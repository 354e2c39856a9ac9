"""What every experiment returns and the shared context that caches runs.

The figures' step-response metrics (`StepMetrics`, `step_metrics`, `rms`) live in `pneutune.metrics`
(`pneutune.metrics.step_response`, with their definitions) and are re-exported here; every number says the
step direction (up = lifting the load, filling the cap side).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pneutune.metrics.step_response import StepMetrics, rms, step_metrics


@dataclass
class ExperimentResult:
    """One experiment's outcome: numbers, the paper's claim and whether it holds, traces, plots."""

    key: str  #: e.g. "fig05"
    title: str  #: heading in the report
    caption: str  #: what the experiment's figures show and how they were made
    claim: str  #: the paper's claim (or, beyond the paper, the question asked)
    metrics: dict[str, Mapping[str, Any]]  #: metrics.json groups (e.g. "fig05") -> name -> value (a float or a str)
    holds: bool | None  #: whether the claim holds on our numbers (None: no claim to test)
    verdict: str  #: one sentence: our numbers against the claim
    traces: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)  #: name -> columns
    plot: Callable[[ExperimentResult, Path], list[Path]] | None = None  #: writes the PNGs
    figures: list[Path] = field(default_factory=list)  #: PNGs written by `plot`
    captions: dict[str, str] = field(default_factory=dict)  #: figure stem (e.g. "fig15") -> its own caption
    #: the study's tables as the report draws them (`pneutune.report.tables.Matrix.to_json`); none: its
    #: metrics key by key
    tables: list[dict] = field(default_factory=list)


@dataclass
class Context:
    """Options shared by one reproduction, and a cache so each run is simulated once.

    `quick` shortens the runs (for tests); `seed` seeds every rig's sensor noise.
    """

    quick: bool = False
    seed: int = 0
    cache: dict[str, object] = field(default_factory=dict)

    def once(self, key: str, make: Callable[[], object]):
        """Return the cached value for `key`, computing it with `make()` the first time."""
        if key not in self.cache:
            self.cache[key] = make()
        return self.cache[key]


__all__ = ["Context", "ExperimentResult", "StepMetrics", "rms", "step_metrics"]
