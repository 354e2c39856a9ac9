"""Helpers shared by the rig tests (imported as a plain module: pytest puts this folder on sys.path)."""

from pneutune.control import ProportionalController, ValveMap


def PBalance(kp, balance_kpa):
    """u' = Kp (r - y) + Bp (eq. 3): the library's P controller, for closed-loop tests."""
    return ProportionalController(kp, balance_kpa=balance_kpa)


def valve_map(params):
    """The paper's valve mapping for a preset (Peq mid choked range)."""
    return ValveMap.for_rig(params)
