"""Batch identification: the paper's integrating model (eqs. 4-7, 11) and general ARX with AIC."""

from pneutune.ident.arx import ArxModel, fit_arx
from pneutune.ident.models import IntegratingModel, fit_integrating_model, longest_finite_run

__all__ = ["ArxModel", "IntegratingModel", "fit_arx", "fit_integrating_model", "longest_finite_run"]
