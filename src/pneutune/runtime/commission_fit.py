"""The fits of `pneutune commission` and the session's tables they fill (the phases that gather the rows are in
`pneutune.runtime.commission_phases`): the session's valve map for a found balance (eqs. 1-3); an identification
travel's data, eq. (11) by least squares with its conditioning and covariance, the ARX orders compared by AIC and
the tables of an accepted model; the friction phase's passes and gain, and the seal's friction fitted over the
last travel and the passes.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from pneutune.devices import GRAVITY_M_S2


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


def rest_step_mm(settings, period_s: float, position_noise_mm: float) -> float:
    """The largest sample-to-sample change of a still load (mm per sample): `rest_speed_mm_s`, or 3 x the noise of
    a difference of two readings (sqrt 2 x the rest's position noise) when that is larger."""
    noise = position_noise_mm if math.isfinite(position_noise_mm) else 0.0
    return max(settings.rest_speed_mm_s * period_s, 3.0 * math.sqrt(2.0) * noise)


def _fit_sliding(y, u, period_s: float, rest_mm: float):
    """Eq. (11) with a Coulomb term on the rows where the load slides (`pneutune.ident.fit_sliding_model`); as
    `_fit`: (model, condition number of the scaled regressor, covariance of [-a1, b2, d] (the Coulomb term's
    row and column dropped: the self-tuner estimates the three))."""
    from pneutune.ident import fit_sliding_model

    model, phi, _ = fit_sliding_model(y, u, rest_mm, sample_time=period_s)
    scale = np.maximum(np.abs(phi).max(axis=0), 1e-300)
    cond = float(np.linalg.cond(phi / scale))
    cov = model.residual_std**2 * np.linalg.inv(phi.T @ phi)
    return model, cond, cov[:3, :3]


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


def travel_summary(rows: list[dict], skip: int, amplitude: float, overruns: int) -> tuple[Any, Any, slice, dict]:
    """One identification travel's data: (position y, command u', their longest finite run, the travel's entry of
    the session: the amplitude asked and reached, half the 5-95 % spread of y after the first `skip` samples)."""
    from pneutune.ident import longest_finite_run

    y = np.array([r.get("position_mm", math.nan) for r in rows])
    u = np.array([r.get("u_prime_kpa", math.nan) for r in rows])
    yy = y[skip:][np.isfinite(y[skip:])]
    reached = 0.5 * float(np.percentile(yy, 95) - np.percentile(yy, 5)) if yy.size else 0.0
    run = longest_finite_run(y, u)
    perr = np.array([r.get("period_error_s", math.nan) for r in rows], dtype=float)
    info = {
        "amplitude_mm": amplitude,
        "reached_mm": reached,
        "rows": int(run.stop - run.start),
        # late samples put the data off the uniform grid eq. (11) assumes (a stalling machine)
        "overruns": overruns,
        "max_period_error_s": float(np.nanmax(perr)) if np.isfinite(perr).any() else math.nan,
    }
    return y, u, run, info


def session_tables(
    model,
    cond: float,
    cov,
    *,
    order: dict,
    b2_over_gravity: float,
    attempts: list,
    balance: dict,
    rest: dict,
    valve_map,
    settings,
    friction_kpa: float,
    mid_mm: float,
) -> dict:
    """The session's tables of an accepted identification (`pneutune.runtime.session_file`): the model of eq. (11)
    with its conditioning, covariance and ARX orders, the balance (eq. 12), the valve map, the rest's noise and
    the identification travels."""
    s, vm, mid, ratio = settings, valve_map, mid_mm, b2_over_gravity
    # the self-tuner's start: the fit's information over one forgetting window (1/(1 - 0.98) samples)
    return {
        "model": {
            "a1": model.a1,
            "b2": model.b2,
            "d": model.d,
            "balance_kpa": model.balance_kpa,
            "structure": "eq. (11): y'(t) = -a1 y'(t-1) + b2 u'(t-2) + d",
            "residual_std_mm": model.residual_std,
            "condition_number": cond,
            "rows": attempts[-1]["rows"],
            "theta_covariance": cov.tolist(),
            "order": order,
            "b2_over_gravity": ratio,
            # a seal that held the load (stick-slip): the fit on the sliding rows, with the seal's Coulomb term
            **(
                {
                    "structure": "eq. (11) + c sign(y'(t-1)) on the rows where the load slides "
                    "(the seal held it in the others)",
                    "coulomb_kpa": model.coulomb_kpa,
                    "sliding_rows": attempts[-1]["sliding_rows"],
                }
                if "sliding_rows" in attempts[-1]
                else {}
            ),
        },
        "balance": {
            "balance_kpa": model.balance_kpa,
            "hold_kpa": balance["hold_kpa"],
            "liftoff_kpa": balance["liftoff_kpa"],
            "method": "eq. (12) of the identification travel's fit",
        },
        "valve_map": {
            "p_eq_kpa": vm.p_eq_kpa,
            "rod_gain": vm.rod_gain,
            "supply_kpa": vm.supply_kpa,
            "limits_kpa": list(vm.limits_kpa),
        },
        "noise": {f"{k}_std": v for k, v in rest["noise"].items()},
        "identification": {
            "kp": s.kp,
            "friction_kpa": friction_kpa,
            "frequency_hz": s.frequency_hz,
            "travel_s": s.travel_s,
            "mid_mm": mid,
            "travels": attempts,
        },
    }


def friction_passes(settings, params, mid_mm: float, room_mm: float, square_mm: float, friction_kpa: float):
    """The friction phase's excitation and gain: (`FrictionExcitation` about `mid_mm`, its half span (0: no passes,
    the soft limits leave less than `friction_min_span_mm` of `room_mm`), the P gain (kPa/mm))."""
    from pneutune.ident import FrictionExcitation

    s, mid, room = settings, mid_mm, room_mm
    # the passes as far as the stroke allows: FrictionExcitation.for_stroke's span, inside the soft limits
    span = FrictionExcitation.for_stroke(params.stroke_mm).span_mm
    span = min(span, room) if room >= s.friction_min_span_mm else 0.0
    ex = FrictionExcitation(
        centre_mm=mid,
        span_mm=span,
        square_mm=square_mm,
        speeds_mm_s=tuple(float(v) for v in s.friction_speeds_mm_s),
        square_s=0.0,  # the identification travel just ran: it is reused, not repeated
        hold_s=s.friction_hold_s,
    )
    # the gain that moved the travel's load, raised so its amplitude of error applies 1.5 x the lift-off's
    # friction (FrictionExcitation.p_gain_kpa_mm): a stiffer loop sticks for a shorter error
    friction_guess_n = max(0.0, friction_kpa) * params.area_cap_mm2 * 1e-3
    kp = max(s.kp, ex.p_gain_kpa_mm(friction_guess_n, params.area_cap_mm2, floor_kpa_mm=s.kp))
    return ex, span, kp


def friction_table(
    travel_rows: list[dict],
    rows: list[dict],
    *,
    config,
    params,
    period_s: float,
    balance_kpa: float,
    kp: float,
    span_mm: float,
    mid_mm: float,
    excitation,
) -> dict[str, Any]:
    """The seal's friction fitted (`pneutune.ident.fit_friction`) over the last identification travel's `travel_rows`
    and the passes' `rows` (contiguous in time), judged by `implausible_friction`: the session's ``friction`` table
    (a refused fit with its one-line reason)."""
    from pneutune.ident import fit_friction, implausible_friction

    bal, span, mid, ex = balance_kpa, span_mm, mid_mm, excitation
    data = travel_rows + rows
    keys = ("position_mm", "p1_kpa", "p2_kpa")
    col = {k: np.array([r.get(k, math.nan) for r in data], dtype=float) for k in keys}
    use_force = "force" in config.sensors
    force = np.array([r.get("force_n", math.nan) for r in data], dtype=float) if use_force else None
    if force is not None and not np.isfinite(force).any():
        force, use_force = None, False  # declared but never read: the balance without it
    # without the force channel the whole moving mass enters; the commissioning is not told the load, so it
    # is the one eq. (12)'s balance holds: M g = A1 Bp
    moving_mass = bal * params.area_cap_mm2 * 1e-3 / GRAVITY_M_S2
    table: dict[str, Any] = {
        "fit": None,
        "problem": None,
        "usable": False,
        "kp": kp,
        "passes": {
            "span_mm": span,
            "centre_mm": mid,
            "speeds_mm_s": list(ex.speeds_mm_s),
            "hold_s": ex.hold_s,
            "duration_s": ex.passes_s if span > 0 else 0.0,
            "rows": len(rows),
        },
        "travel_rows": len(travel_rows),
        "force_channel": use_force,
        "moving_mass_kg": moving_mass,
        "piston_mass_kg": params.piston_mass_kg,
        "method": "pneutune.ident.fit_friction over the last identification travel and the passes",
    }
    try:
        fit = fit_friction(
            col["position_mm"],
            col["p1_kpa"],
            col["p2_kpa"],
            sample_time=period_s,
            area_cap_mm2=params.area_cap_mm2,
            area_rod_mm2=params.area_rod_mm2,
            moving_mass_kg=moving_mass,
            force_n=force,
            piston_mass_kg=params.piston_mass_kg,
        )
    except ValueError as exc:  # too few samples for the differentiator, a non-positive mass
        table["problem"] = str(exc)
        return table
    why = implausible_friction(fit)
    table.update(fit=dataclasses.asdict(fit), problem=why, usable=why is None)
    return table
