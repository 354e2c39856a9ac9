"""Commissioning a plant once for the fixed baselines: "identify once, then fixed gains".

`commission_fixed(params, valve_map, kind=...)` runs the paper's identification (Section
III-B: P control with Kp = 2.5 kPa/mm on a square wave, batch least squares on eq. (11)) on
a twin of *that* plant, then designs the fixed controller on the fitted model
(`pneutune.control.baselines`): a SIMC PID or pole placement with an observer pole.  The
balance of both comes from the fit, Bp = -d / b2 (eq. 12).

They live in the controller factory (`pneutune.factory.commissioning`, whose table builds the
``pid`` and ``pole-placement-commissioned`` entries with them); this module keeps the names the
experiments have always imported (the same objects).
"""

from __future__ import annotations

from pneutune.factory.commissioning import (
    IDENT_EXCITATION,
    commission_fixed,
    identification_excitation,
    identify_plant,
)

__all__ = ["IDENT_EXCITATION", "commission_fixed", "identification_excitation", "identify_plant"]
