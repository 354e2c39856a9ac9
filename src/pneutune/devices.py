"""Datasheet models of the rig's electrical interfaces: regulators and transducers.

Shared by the physics twin (which produces sensor voltages and consumes regulator
voltages), the control side (whose valve mapping turns kPa into regulator volts) and
the runtime (which scales DAQ voltages).  Nothing here has dynamics: these are the
static volts <-> engineering-unit maps of each device, with the source of each number.

Units: pressures in kPa gauge, positions in mm, forces in N, voltages in V.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: Standard atmosphere (kPa absolute), ISO 2533; gauge pressures are relative to it.
P_ATM_KPA_ABS = 101.325
#: Standard gravity (m/s^2), CGPM 1901.
GRAVITY_M_S2 = 9.80665


@dataclass(frozen=True)
class Regulator:
    """Electro-pneumatic pressure regulator set-point map (SMC VY1100 E-P Hyreg).

    Source: Table I of the paper and the SMC VY1 catalogue: 1-5 V command <-> 0-0.88 MPa
    gauge set-point; below the span the set-point is 0, above it the maximum.
    """

    v_min: float = 1.0  #: command at zero set-point (V), Table I
    v_max: float = 5.0  #: command at full set-point (V), Table I
    p_max_kpa: float = 880.0  #: full-scale set-point (kPa gauge), Table I (8.8 bar)

    def setpoint_kpa(self, volts: float) -> float:
        """Set-point (kPa gauge) commanded by `volts`, saturated to the span."""
        frac = (volts - self.v_min) / (self.v_max - self.v_min)
        return self.p_max_kpa * min(1.0, max(0.0, frac))

    def volts(self, setpoint_kpa: float) -> float:
        """Command voltage (V) for `setpoint_kpa`, clipped to the 1-5 V span."""
        frac = min(1.0, max(0.0, setpoint_kpa / self.p_max_kpa))
        return self.v_min + frac * (self.v_max - self.v_min)


@dataclass(frozen=True)
class Transducer:
    """A linear transducer with a conditioned voltage output.

    `lo..hi` (engineering units) maps linearly onto `v_lo..v_hi` (V).  A reading is
    valid while its voltage lies within the span widened by `v_margin` on each side;
    outside that band it is a wire break or a saturated conditioner.
    """

    name: str
    unit: str
    lo: float  #: engineering value at v_lo
    hi: float  #: engineering value at v_hi
    v_lo: float  #: output voltage at lo (V)
    v_hi: float  #: output voltage at hi (V)
    accuracy_fs: float  #: accuracy as a fraction of full scale (hi - lo)
    v_margin: float = 0.25  #: tolerated over/under-range (V) before a reading is invalid

    @property
    def full_scale(self) -> float:
        """Full-scale range in engineering units (hi - lo)."""
        return self.hi - self.lo

    @property
    def accuracy(self) -> float:
        """Accuracy band (engineering units): accuracy_fs x full scale."""
        return self.accuracy_fs * self.full_scale

    def to_volts(self, value: float) -> float:
        """Output voltage (V) for an engineering value (no clipping: the twin saturates it)."""
        return self.v_lo + (value - self.lo) * (self.v_hi - self.v_lo) / (self.hi - self.lo)

    def from_volts(self, volts: float) -> float:
        """Engineering value for an output voltage."""
        return self.lo + (volts - self.v_lo) * (self.hi - self.lo) / (self.v_hi - self.v_lo)

    def volts_valid(self, volts: float) -> bool:
        """True when `volts` is finite and inside the span widened by `v_margin`."""
        lo, hi = sorted((self.v_lo, self.v_hi))
        return math.isfinite(volts) and lo - self.v_margin <= volts <= hi + self.v_margin


#: LVDT RDP D5/6000 with its conditioner (Table I: +-150 mm linear range, +-0.2 % FS
#: linearity); +-10 V output is the RDP S7AC conditioner's standard range.
LVDT = Transducer("position", "mm", -150.0, 150.0, -10.0, 10.0, 0.002)
#: Pressure transducer RS 249-3959 (Table I: 0-6 bar, +-0.1 % FS).  Assumed wired as
#: 4-20 mA across a 250 ohm shunt, i.e. 1-5 V: the live zero makes a broken wire (0 V)
#: detectable.
PRESSURE = Transducer("pressure", "kPa", 0.0, 600.0, 1.0, 5.0, 0.001)
#: Force transducer RDP 51/1117-01 with its amplifier (Table I: 890 N capacity,
#: +-0.5 % FS = +-4.45 N); +-10 V for +-890 N (tension and compression), so the
#: accuracy is 0.25 % of the 1780 N span used here.
FORCE = Transducer("force", "N", -890.0, 890.0, -10.0, 10.0, 0.005 / 2)

#: The regulator of each chamber (both identical, as the paper assumes).
VY1100 = Regulator()
