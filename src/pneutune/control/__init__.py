"""Controllers, the valve mapping and recursive estimation (the paper's Sections II-C, III).

- `solve_diophantine`, `DiophantineError`: the pole-placement design, eq. (15);
- `RecursiveLeastSquares`: RLS with directional forgetting and safeguards;
- `ProportionalController`, `PolePlacementController`, `SelfTuningController`: the paper's
  three controllers, one step protocol ``step(reference_mm, position_mm) -> u_prime_kpa``;
  `SelfTuningConfig`: the self-tuner's checked settings (shared with the C core's binding);
- `ValveMap`: eqs. (1)-(3).
"""

from pneutune.control.controllers import (
    DEFAULT_BANDWIDTH_RAD_S,
    DEFAULT_DAMPING,
    DEFAULT_LIMITS_KPA,
    DEFAULT_SAMPLE_TIME_S,
    PAPER_A1,
    PAPER_B2,
    PAPER_KP,
    PAPER_POLES,
    PAPER_SETTINGS,
    SEAL_SETTINGS,
    Estimate,
    FrictionState,
    PolePlacementController,
    ProportionalController,
    SelfTuningConfig,
    SelfTuningController,
)
from pneutune.control.pid import PIDController
from pneutune.control.polynomials import (
    DiophantineError,
    conditioning,
    is_schur_stable,
    poly_from_roots,
    solve_diophantine,
    sylvester_matrix,
)
from pneutune.control.rls import RecursiveLeastSquares
from pneutune.control.valves import CRITICAL_RATIO, ValveMap

__all__ = [
    "CRITICAL_RATIO",
    "DEFAULT_BANDWIDTH_RAD_S",
    "DEFAULT_DAMPING",
    "DEFAULT_LIMITS_KPA",
    "DEFAULT_SAMPLE_TIME_S",
    "PAPER_SETTINGS",
    "SEAL_SETTINGS",
    "DiophantineError",
    "Estimate",
    "FrictionState",
    "PAPER_A1",
    "PAPER_B2",
    "PAPER_KP",
    "PAPER_POLES",
    "PIDController",
    "PolePlacementController",
    "ProportionalController",
    "RecursiveLeastSquares",
    "SelfTuningConfig",
    "SelfTuningController",
    "ValveMap",
    "conditioning",
    "is_schur_stable",
    "poly_from_roots",
    "solve_diophantine",
    "sylvester_matrix",
]
