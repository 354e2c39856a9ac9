"""Helpers shared by the rig tests (imported as a plain module: pytest puts this folder on sys.path)."""

from pneutune.control.valves import ValveMap


class PBalance:
    """u' = Kp (r - y) + Bp: a P controller with the balance (eq. 3), for closed-loop tests."""

    def __init__(self, kp, balance_kpa):
        self.kp, self.balance_kpa = kp, balance_kpa

    def step(self, reference_mm, position_mm):
        return self.kp * (reference_mm - position_mm) + self.balance_kpa


def valve_map(params):
    """The paper's valve mapping for a preset (Peq mid choked range)."""
    return ValveMap.for_rig(params)
