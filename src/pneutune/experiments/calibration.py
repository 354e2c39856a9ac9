"""Calibration of the twin against the paper's identified model, eqs. (5)-(6).

The paper identified A = 1 - 1.75 z^-1 + 0.75 z^-2, B = 0.0591 z^-2 by least squares
on data "obtained from proportional control" (Sec. III-B) with Kp = 2.5 kPa/mm (Fig. 5).
`identify_under_p_control` repeats that experiment on the twin (`pneutune.factory.identify_plant`, the
commissioning every fixed design builds on, with the paper's settings): P control around
mid-stroke, a square-wave reference, the paper's valve mapping (eqs. 1-3, Peq in the
choked range), then a batch fit of eq. (11).  The twin's sample time and regulator
conductance were tuned until this returns a1 ~ -0.75, b2 ~ 0.059 (docs/rig.md).
"""

from __future__ import annotations

from pneutune.control import PAPER_KP, ValveMap
from pneutune.factory.commissioning import identify_plant
from pneutune.ident.models import IntegratingModel
from pneutune.rig.params import RigParams
from pneutune.simulation import Trace


def identify_under_p_control(
    params: RigParams,
    seed: int = 0,
    duration_s: float = 40.0,
    amplitude_mm: float = 5.0,
    frequency_hz: float = 0.25,
    kp: float = PAPER_KP,
    position_mm: float | None = None,
    balance_kpa: float | None = None,
    valve_map: ValveMap | None = None,
) -> tuple[IntegratingModel, Trace]:
    """Run P control on a twin of `params` with a square-wave reference and fit eq. (11).

    The reference is `position_mm` (default mid-stroke) + a square wave of
    `amplitude_mm` at `frequency_hz` (starting after `Reference`'s 1 s delay).  The
    controller adds `balance_kpa` (default: the twin's true balance) to Kp (r - y).
    `valve_map` defaults to `ValveMap.for_rig(params)` (Peq in the choked range); pass
    ``ValveMap.for_rig(params, choked=False)`` for a rig with no choked Peq (heavy load).
    Returns the fitted model (on the logged, clipped command u') and the trace.
    """
    vm = ValveMap.for_rig(params) if valve_map is None else valve_map
    excitation = (amplitude_mm, frequency_hz, duration_s)
    return identify_plant(
        params, vm, seed=seed, excitation=excitation, balance_kpa=balance_kpa, kp=kp, position_mm=position_mm
    )
