"""The one sensor reading every backend returns: the twin, the Modbus DAQ, replayed logs."""

from __future__ import annotations

from dataclasses import dataclass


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
