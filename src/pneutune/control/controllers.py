"""The paper's three controllers: proportional (Fig. 4), pole placement (Fig. 6), self-tuning (Fig. 8).

Re-exports every name of the modules they live in since issue 24 (the old address keeps working):

- `pneutune.control.fixed`: `ProportionalController`, `PolePlacementController`, the paper's constants
  (`PAPER_POLES`, `PAPER_KP`, `PAPER_A1`, `PAPER_B2`, `DEFAULT_LIMITS_KPA`), `PolynomialModel`, the
  control structure and its anti-windup form (that module's docstring);
- `pneutune.control.self_tuning_config`: `SelfTuningConfig`, `PAPER_SETTINGS`, `friction_array` and the
  self-tuner's defaults;
- `pneutune.control.self_tuning`: `SelfTuningController`, `Estimate`, `FrictionState`, `held_balance_kpa`.
"""

from __future__ import annotations

from pneutune.control.fixed import (
    DEFAULT_LIMITS_KPA,
    PAPER_A1,
    PAPER_B2,
    PAPER_KP,
    PAPER_POLES,
    PolePlacementController,
    PolynomialModel,
    ProportionalController,
)

# the private helpers other modules imported from here: at their old address too (``as``: a re-export)
from pneutune.control.fixed import _check_step as _check_step
from pneutune.control.fixed import _closed_loop as _closed_loop
from pneutune.control.fixed import _finite as _finite
from pneutune.control.fixed import _limits as _limits
from pneutune.control.fixed import _pair as _pair
from pneutune.control.self_tuning import (
    VENTED_KPA,
    Estimate,
    FrictionState,
    SelfTuningController,
    held_balance_kpa,
)
from pneutune.control.self_tuning_config import (
    DEFAULT_BANDWIDTH_RAD_S,
    DEFAULT_DAMPING,
    DEFAULT_SAMPLE_TIME_S,
    FRICTION_MAX_FRACTION,
    FRICTION_PRIOR_FRACTION,
    FRICTION_TIME_CONSTANT_S,
    PAPER_AREA_MM2,
    PAPER_SETTINGS,
    SEAL_SETTINGS,
    SelfTuningConfig,
    friction_array,
)
from pneutune.control.self_tuning_config import _poles_from_bandwidth as _poles_from_bandwidth
from pneutune.control.self_tuning_config import _read_only as _read_only

__all__ = [
    "DEFAULT_BANDWIDTH_RAD_S",
    "DEFAULT_DAMPING",
    "DEFAULT_LIMITS_KPA",
    "DEFAULT_SAMPLE_TIME_S",
    "FRICTION_MAX_FRACTION",
    "FRICTION_PRIOR_FRACTION",
    "FRICTION_TIME_CONSTANT_S",
    "PAPER_A1",
    "PAPER_AREA_MM2",
    "PAPER_B2",
    "PAPER_KP",
    "PAPER_POLES",
    "PAPER_SETTINGS",
    "SEAL_SETTINGS",
    "VENTED_KPA",
    "Estimate",
    "FrictionState",
    "PolePlacementController",
    "PolynomialModel",
    "ProportionalController",
    "SelfTuningConfig",
    "SelfTuningController",
    "friction_array",
    "held_balance_kpa",
]
