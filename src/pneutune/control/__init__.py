"""Controllers, the valve mapping and recursive estimation (the paper's Sections II-C, III)."""

from pneutune.control.valves import CRITICAL_RATIO, ValveMap

__all__ = ["CRITICAL_RATIO", "ValveMap"]
