"""The fits of `pneutune commission` (the phases are in `pneutune.runtime.commission_phases`): the session's valve
map for a found balance (eqs. 1-3), eq. (11) by least squares with its conditioning and covariance, and the ARX
orders compared by AIC.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np


def session_valve_map(params, balance_kpa: float, rod_gain: float, regulator, p_top_kpa: float):
    """The valve map (eqs. 1-3) for a commissioned balance: `ValveMap.for_rig`'s Peq, unless a command inside its
    span would ask a set-point above `p_top_kpa` (the transducers' top, below a 7 bar supply): then Peq and the span
    are chosen as if the supply were `p_top_kpa` (9 kg on the Airpel at 7 bar: Peq 350 kPa asks p1 = 530 kPa at rest
    and up to 700; capped, Peq 280 kPa, p1 <= 560)."""
    from pneutune.control import ValveMap

    vm = dataclasses.replace(
        ValveMap.for_rig(params, balance_kpa=balance_kpa, rod_gain=rod_gain, choked=False), regulator=regulator
    )
    worst = max(max(vm.setpoints_kpa(u)) for u in vm.limits_kpa)
    if worst > p_top_kpa and params.supply_kpa > p_top_kpa:
        capped = dataclasses.replace(params, supply_kpa=p_top_kpa)
        vm = dataclasses.replace(
            ValveMap.for_rig(capped, balance_kpa=balance_kpa, rod_gain=rod_gain, choked=False), regulator=regulator
        )
    return vm


def _fit(y, u, period_s: float, fit_integrating_model):
    """Eq. (11) by least squares; (model, condition number of the scaled regressor, covariance of [-a1, b2, d])."""
    model = fit_integrating_model(y, u, sample_time=period_s)
    dy = np.diff(y)
    phi = np.column_stack([dy[:-1], u[: len(dy) - 1], np.ones(len(dy) - 1)])
    scale = np.maximum(np.abs(phi).max(axis=0), 1e-300)
    cond = float(np.linalg.cond(phi / scale))
    cov = model.residual_std**2 * np.linalg.inv(phi.T @ phi)
    return model, cond, cov


def _order_selection(y, u, balance_kpa: float) -> dict:
    """ARX orders of the velocity y' against u' - Bp compared by AIC (`pneutune.ident.fit_arx`); eq. (11) is na=1,
    nb=1, nk=2."""
    from pneutune.ident import fit_arx

    dy = np.diff(y)
    try:
        # y'(t) = dy[t-1] and u'(t-2) = u[t-2]: against u[:-1], eq. (11) is na = 1, nb = 1, nk = 1
        best = fit_arx(dy, u[:-1] - balance_kpa, na=range(1, 4), nb=range(1, 3), nk=1)
    except ValueError as exc:
        return {"error": str(exc)}
    table = [{"na": a, "nb": b, "nk": k, "aic": aic} for a, b, k, aic in best.candidates]
    eq11 = next((c["aic"] for c in table if c["na"] == 1 and c["nb"] == 1), math.nan)
    return {
        "best": {"na": best.na, "nb": best.nb, "nk": best.nk, "aic": best.aic},
        "eq11_aic": eq11,
        "candidates": table,
        "used": "eq. (11) (the controllers' structure); orders of y'(t) against u'(t-1) - Bp, "
        "so eq. (11) is na 1, nb 1, nk 1",
    }
