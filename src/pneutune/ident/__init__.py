"""Batch identification: the paper's integrating model (eqs. 4-7, 11), general ARX with AIC, and seal
friction from the force balance (issue 22)."""

from pneutune.ident.arx import ArxModel, fit_arx
from pneutune.ident.friction import (
    FrictionExcitation,
    FrictionFit,
    FrictionObservation,
    excitation_problem,
    fit_friction,
    implausible_friction,
    observe_friction,
)
from pneutune.ident.models import (
    HOLDOUT_FRACTION,
    SLIDING_SPEED_MM_S,
    HoldoutFit,
    IntegratingModel,
    PlantFit,
    fit_integrating_model,
    fit_percent,
    fit_plant_model,
    fit_rows,
    fit_sliding_model,
    held_share,
    holdout_fit,
    longest_finite_run,
    predict_velocity,
    sliding_rows,
)

__all__ = [
    "HOLDOUT_FRACTION",
    "SLIDING_SPEED_MM_S",
    "ArxModel",
    "FrictionExcitation",
    "FrictionFit",
    "FrictionObservation",
    "HoldoutFit",
    "IntegratingModel",
    "PlantFit",
    "excitation_problem",
    "fit_arx",
    "fit_friction",
    "fit_integrating_model",
    "fit_percent",
    "fit_plant_model",
    "fit_rows",
    "fit_sliding_model",
    "held_share",
    "holdout_fit",
    "implausible_friction",
    "longest_finite_run",
    "observe_friction",
    "predict_velocity",
    "sliding_rows",
]
