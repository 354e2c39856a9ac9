"""Batch identification: the paper's integrating model (eqs. 4-7, 11)."""

from pneutune.ident.models import IntegratingModel, fit_integrating_model

__all__ = ["IntegratingModel", "fit_integrating_model"]
