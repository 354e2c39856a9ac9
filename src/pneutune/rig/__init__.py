"""pneutune.rig: the physics twin of the paper's rig (both cylinders), calibrated to its identified model.

    from pneutune.rig import Rig, AIRPEL, LIP_SEAL
    rig = Rig(AIRPEL, seed=0)
    m = rig.reset(position_mm=19.0)
    m = rig.step(u1_volts, u2_volts)

Parameters (`RigParams`, frozen) are apart from the state (held by `Rig`); the physics is
written once in `pneutune.rig.core` (numba) and integrated either by its compiled RK4 or
by scipy's solve_ivp (`pneutune.rig.scipy_path`).  docs/rig.md has equations and sources.
"""

from pneutune.rig.params import AIRPEL, AREA_RATIO, LIP_SEAL, PRESETS, RigParams, preset
from pneutune.rig.rig import Rig, RigTruth

__all__ = ["AIRPEL", "AREA_RATIO", "LIP_SEAL", "PRESETS", "Rig", "RigParams", "RigTruth", "preset"]
