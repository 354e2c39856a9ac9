"""The one sensor reading every backend returns: the twin, the Modbus DAQ, replayed logs."""

from __future__ import annotations

from dataclasses import dataclass

#: The sensor roles of a rig, in the order the rig TOML, the DAQ and the log list them.
SENSOR_ROLES = ("position", "p1", "p2", "force")
#: role -> (engineering field, voltage field) of a `Measurement`: the one map every backend and check reads.
ROLE_FIELDS = {
    "position": ("position_mm", "position_v"),
    "p1": ("p1_kpa", "p1_v"),
    "p2": ("p2_kpa", "p2_v"),
    "force": ("force_n", "force_v"),
}


@dataclass(frozen=True, slots=True)
class Measurement:
    """One sample of the rig's sensors, in engineering units and as the voltages read.

    Engineering values are what the sensors report (noisy, quantized), not the truth.
    """

    time: float  #: sample time (s) since reset / start of run
    position_mm: float  #: LVDT position (mm), 0 at the bottom of the stroke
    p1_kpa: float  #: cap-side (lifting) chamber pressure (kPa gauge)
    p2_kpa: float  #: rod-side chamber pressure (kPa gauge)
    force_n: float  #: rod force between cylinder and load (N), positive when the cylinder pushes the load up
    position_v: float = float("nan")  #: LVDT conditioner output (V)
    p1_v: float = float("nan")  #: cap-side pressure transducer output (V)
    p2_v: float = float("nan")  #: rod-side pressure transducer output (V)
    force_v: float = float("nan")  #: force transducer amplifier output (V)

    def value(self, role: str) -> float:
        """The engineering value of a sensor role (mm, kPa gauge or N)."""
        return float(getattr(self, ROLE_FIELDS[role][0]))

    def volts(self, role: str) -> float:
        """The voltage read for a sensor role (V; NaN where the source gives none)."""
        return float(getattr(self, ROLE_FIELDS[role][1]))
