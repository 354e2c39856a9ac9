"""Rig parameters: frozen dataclasses that never change during a run (state lives in `Rig`).

Every field states its unit and where its value comes from: Table I of the paper, a
datasheet, a textbook, an assumption, or "calibrated to ..." (docs/rig.md has the
calibration).  Pressures are kPa gauge unless the name ends in `_abs`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from pneutune.devices import GRAVITY_M_S2, LVDT, P_ATM_KPA_ABS
from pneutune.operating_point import CRITICAL_RATIO, ROD_GAIN

#: A1/A2: the paper's gain of 1.1 on the P2 command "compensates for differences in
#: piston area" (Sec. II-A), so the rod-side annulus is taken as exactly A1/1.1.
AREA_RATIO = ROD_GAIN
#: Specific gas constant of dry air (J/(kg K)).
R_AIR = 287.05
#: ISO 8778 standard reference atmosphere (ANR) for sonic conductance: 20 degC, 100 kPa.
T_REF_K = 293.15
RHO_REF_KG_M3 = 1.185  # density of air at the ISO 8778 reference (kg/m^3), ISO 6358-1


#: The RigParams fields a friction scale multiplies together (issue 22: "friction x0.5-x2, Coulomb and
#: breakaway"): both levels and both pressure slopes, so breakaway >= Coulomb holds for any factor
#: (a sweep's ``friction_scale``, `pneutune simulate --friction-scale`).
FRICTION_FIELDS = ("coulomb_n", "breakaway_n", "coulomb_n_per_kpa", "breakaway_n_per_kpa")


#: The RigParams fields that must be > 0 (sizes, times, scales) and >= 0 (masses, conductances, friction, noise):
#: checked here, and declared as the plant FMU's min (`pneutune.fmu.variables.FIELD_RANGES`).
POSITIVE_FIELDS = (
    "bore_mm",
    "stroke_mm",
    "sample_time",
    "mass_kg",
    "supply_kpa",
    "temperature_k",
    "dead_volume_cap_cm3",
    "dead_volume_rod_cm3",
    "regulator_lag_s",
    "opening_band_kpa",
    "stribeck_velocity_mm_s",
    "smooth_velocity_mm_s",
    "adc_range_v",
)
NON_NEGATIVE_FIELDS = (
    "piston_mass_kg",
    "sonic_conductance_dm3_s_bar",
    "coulomb_n",
    "breakaway_n",
    "coulomb_n_per_kpa",
    "breakaway_n_per_kpa",
    "viscous_n_s_m",
    "position_noise_mm",
    "pressure_noise_kpa",
    "force_noise_n",
)


@dataclass(frozen=True)
class RigParams:
    """Physical parameters of one cylinder rig (see docs/rig.md for every source).

    Use `dataclasses.replace` to derive a variant (heavier load, other supply...).
    Impossible values raise ValueError naming the field and the value.
    """

    # fmt: off
    # One line per field with its `#:` doc on that line, however long: pneutune.fmu.variables.field_docs reads
    # these comments from the source into the FMU's variable descriptions.
    name: str  #: label used in logs and figures
    bore_mm: float  #: piston bore (mm), Table I
    stroke_mm: float  #: stroke (mm), Table I; position 0 is the bottom end stop
    # --- timing -------------------------------------------------------------------
    sample_time: float = 0.0365  #: controller sample interval Ts (s), calibrated to b2 = 0.0591 (docs/rig.md)
    substeps: int = 73  #: RK4 sub-steps per sample (0.5 ms); stability/accuracy study in docs/rig.md
    # --- masses ---------------------------------------------------------------------
    mass_kg: float = 4.5  #: load mass M (kg), Table I
    piston_mass_kg: float = 0.1  #: piston + rod + coupling + half the force cell (kg), assumed (physics notes)
    # --- air and chambers -------------------------------------------------------------
    supply_kpa: float = 700.0  #: supply pressure (kPa gauge), typical shop air, 7 bar g
    temperature_k: float = 293.15  #: supply and chamber air temperature (K), 20 degC (quasi-isothermal walls)
    polytropic_n: float = 1.2  #: polytropic index of the chamber air (-), between isothermal 1 and adiabatic 1.4 (Richer & Hurmuzlu 2000)
    dead_volume_cap_cm3: float = 5.0  #: cap-side volume at x = 0 (cm^3): port + 0.5 m tube + regulator cavity, assumed
    dead_volume_rod_cm3: float = 5.0  #: rod-side volume at x = stroke (cm^3), assumed as the cap side
    # --- regulators (SMC VY1100, one per chamber) -------------------------------------
    regulator_lag_s: float = 0.020  #: first-order lag of the set-point/pilot loop (s), ~20 ms (physics notes)
    sonic_conductance_dm3_s_bar: float = 0.195  #: ISO 6358 C of the main stage fully open (dm^3/(s bar)), calibrated to a1
    critical_ratio: float = CRITICAL_RATIO  #: ISO 6358 critical pressure ratio b (-), ideal nozzle value for air (0.528)
    opening_band_kpa: float = 100.0  #: pressure error at which the main stage is ~fully open (kPa), tanh scale; only C/band matters (notes)
    # --- friction ----------------------------------------------------------------------
    stiction: bool = False  #: True: stick/slip state machine (seals); False: smooth tanh law (air bearing)
    coulomb_n: float = 0.02  #: Coulomb friction at zero gauge pressure (N); Airpel: assumed, 'well under 0.1 N' (physics notes, Airpot air bearing)
    breakaway_n: float = 0.02  #: static (breakaway) friction at zero gauge pressure (N), >= coulomb_n; Airpel: = Coulomb (air bearing: starting ~ running friction, issue 2)
    coulomb_n_per_kpa: float = 0.0  #: rise of Coulomb friction per kPa of (p1 + p2) gauge (N/kPa): seal lip load; 0 for the air bearing (no lip)
    breakaway_n_per_kpa: float = 0.0  #: rise of breakaway friction per kPa of (p1 + p2) gauge (N/kPa); 0 for the air bearing
    stribeck_velocity_mm_s: float = 5.0  #: Stribeck velocity (mm/s) of exp(-(v/vs)^2) decay from breakaway to Coulomb; assumed (a few mm/s is typical of seals, Armstrong-Helouvry 1994); inert when breakaway = Coulomb
    viscous_n_s_m: float = 0.3  #: viscous friction coefficient (N s/m); Airpel: assumed, air-film shear of order 0.1-1 N s/m keeps it < 0.1 N at the rig's speeds
    smooth_velocity_mm_s: float = 1.0  #: tanh velocity scale of the smooth (stiction=False) Coulomb term (mm/s); numerical: keeps the right-hand side smooth for RK4, small against the rig's ~10 mm/s speeds
    # --- sensors (Table I accuracies are bounds; the noise std is well inside) ----------
    position_noise_mm: float = 0.01  #: LVDT noise std (mm); Table I linearity +-0.6 mm is a bound
    pressure_noise_kpa: float = 0.1  #: pressure transducer noise std (kPa); Table I accuracy +-0.6 kPa
    force_noise_n: float = 0.4  #: force transducer noise std (N); Table I accuracy +-4.45 N
    adc_bits: int = 16  #: DAQ resolution (bits), LabJack T7 effective resolution at low gain
    adc_range_v: float = 10.0  #: DAQ input range +- (V), LabJack T7 +-10 V
    # fmt: on

    def __post_init__(self) -> None:
        self._check_finite()
        self._check_signs()
        self._check_ranges()

    def _bad(self, field_name: str, why: str) -> ValueError:
        return ValueError(f"RigParams.{field_name} {why}, got {getattr(self, field_name)!r}")

    def _check_finite(self) -> None:
        """Every field but the name and the friction law is a finite number (bool refused)."""
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name in ("name", "stiction"):
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise self._bad(f.name, "must be a finite number")

    def _check_signs(self) -> None:
        """Sizes, times and scales > 0; masses, conductances, friction and noise >= 0; counts whole and >= 1."""
        for name in POSITIVE_FIELDS:
            if not getattr(self, name) > 0:
                raise self._bad(name, "must be > 0")
        for name in NON_NEGATIVE_FIELDS:
            if not getattr(self, name) >= 0:
                raise self._bad(name, "must be >= 0")
        for name in ("substeps", "adc_bits"):
            v = getattr(self, name)
            if int(v) != v or v < 1:
                raise self._bad(name, "must be a whole number >= 1")

    def _check_ranges(self) -> None:
        """Bounded fields and the friction pairs (breakaway >= Coulomb)."""
        if self.adc_bits > 32:
            raise self._bad("adc_bits", "must be <= 32")
        if not 0.0 < self.critical_ratio < 1.0:
            raise self._bad("critical_ratio", "must lie in (0, 1)")
        if not 1.0 <= self.polytropic_n <= 1.4:
            raise self._bad("polytropic_n", "must lie between 1 (isothermal) and 1.4 (adiabatic air)")
        if self.breakaway_n < self.coulomb_n:
            raise self._bad("breakaway_n", f"must be >= coulomb_n ({self.coulomb_n})")
        if self.breakaway_n_per_kpa < self.coulomb_n_per_kpa:
            raise self._bad("breakaway_n_per_kpa", f"must be >= coulomb_n_per_kpa ({self.coulomb_n_per_kpa})")

    # --- derived quantities ----------------------------------------------------------
    @property
    def area_cap_mm2(self) -> float:
        """Cap-side (lifting) piston area A1 (mm^2) from the bore."""
        return math.pi * self.bore_mm**2 / 4.0

    @property
    def area_rod_mm2(self) -> float:
        """Rod-side annulus area A2 = A1/1.1 (mm^2), the paper's area compensation."""
        return self.area_cap_mm2 / AREA_RATIO

    @property
    def rod_diameter_mm(self) -> float:
        """Rod diameter (mm) implied by A2 = A1/1.1: sqrt(4 (A1 - A2) / pi)."""
        return math.sqrt(4.0 * (self.area_cap_mm2 - self.area_rod_mm2) / math.pi)

    @property
    def moving_mass_kg(self) -> float:
        """Everything that moves with the piston (kg): load + piston/rod."""
        return self.mass_kg + self.piston_mass_kg

    @property
    def position_resolution_mm(self) -> float:
        """One ADC count of the LVDT channel (mm): its scaling (`devices.LVDT`, 15 mm/V) times the DAQ's step
        2 adc_range_v / 2^adc_bits (0.0046 mm for 16 bits over +-10 V), as the twin quantizes it."""
        mm_per_v = (LVDT.hi - LVDT.lo) / (LVDT.v_hi - LVDT.v_lo)
        return abs(mm_per_v) * 2.0 * self.adc_range_v / 2.0**self.adc_bits

    @property
    def nominal_balance_kpa(self) -> float:
        """Static balance u' = moving mass * g / A1 (kPa).

        With gauge pressures the atmosphere's push on the rod cancels (p1g A1 - p2g A2
        is the net pneumatic force), and with A2 = A1/1.1 the set-point force of eqs.
        (1)-(3) is A1 u' whatever Peq; friction is zero at rest.
        """
        return self.moving_mass_kg * GRAVITY_M_S2 / self.area_cap_mm2 * 1e3

    @property
    def supply_kpa_abs(self) -> float:
        """Supply pressure (kPa absolute)."""
        return self.supply_kpa + P_ATM_KPA_ABS

    @property
    def mid_stroke_mm(self) -> float:
        """Middle of the stroke (mm): where runs start and references are centred by default."""
        return 0.5 * self.stroke_mm

    def packed(self) -> np.ndarray:
        """SI parameter vector for the compiled core (indices in `pneutune.rig.core`)."""
        from pneutune.rig import core

        p = np.zeros(core.NPARAM)
        p[core.I_A1] = self.area_cap_mm2 * 1e-6
        p[core.I_A2] = self.area_rod_mm2 * 1e-6
        p[core.I_L] = self.stroke_mm * 1e-3
        p[core.I_V01] = self.dead_volume_cap_cm3 * 1e-6
        p[core.I_V02] = self.dead_volume_rod_cm3 * 1e-6
        p[core.I_M] = self.moving_mass_kg
        p[core.I_G] = GRAVITY_M_S2
        p[core.I_PS] = self.supply_kpa_abs * 1e3
        p[core.I_PA] = P_ATM_KPA_ABS * 1e3
        p[core.I_RT] = R_AIR * self.temperature_k
        p[core.I_N] = self.polytropic_n
        p[core.I_TAU] = self.regulator_lag_s
        # ISO 6358: qm = C p_up rho0 sqrt(T0/T_up) psi; C from dm^3/(s bar) to m^3/(s Pa)
        p[core.I_KFLOW] = (
            self.sonic_conductance_dm3_s_bar * 1e-3 / 1e5 * RHO_REF_KG_M3 * math.sqrt(T_REF_K / self.temperature_k)
        )
        p[core.I_B] = self.critical_ratio
        p[core.I_EB] = self.opening_band_kpa * 1e3
        p[core.I_EW] = core.BLEND_PA
        p[core.I_STIC] = 1.0 if self.stiction else 0.0
        p[core.I_FC0] = self.coulomb_n
        p[core.I_FS0] = self.breakaway_n
        p[core.I_KC] = self.coulomb_n_per_kpa * 1e-3
        p[core.I_KS] = self.breakaway_n_per_kpa * 1e-3
        p[core.I_VS] = self.stribeck_velocity_mm_s * 1e-3
        p[core.I_SIG2] = self.viscous_n_s_m
        p[core.I_VT] = self.smooth_velocity_mm_s * 1e-3
        return p


#: Airpot Airpel air-bearing cylinder (Table I: bore 18 mm, stroke 38 mm) with the 4.5 kg
#: load.  Friction: tiny, starting = running (air film, no contact seal): 0.02 N Coulomb
#: (assumed, well under the < 0.1 N of the issue) plus 0.3 N s/m film shear (assumed:
#: 0.03 N at 100 mm/s).
AIRPEL = RigParams(name="airpel", bore_mm=18.0, stroke_mm=38.0)

#: Conventional lip-seal cylinder (Table I: bore 20 mm, stroke 80 mm), same regulators,
#: tubing and load.  Seal friction (assumed, typical of 20 mm bore lip seals at 2-3 bar):
#: Coulomb 2.5 N + 0.010 N/kPa and breakaway 5 N + 0.011 N/kPa of (p1 + p2) gauge, i.e.
#: about 6.7 N / 9.6 N at the choked operating point (Peq 202 kPa, p1 + p2 ~ 420 kPa);
#: Stribeck 4 mm/s; viscous 40 N s/m.  The breakaway exceeds the 7.9 N a +-5 mm
#: P-control square wave (Kp 2.5, 10 mm error) can apply, by 20 %.
LIP_SEAL = RigParams(
    name="lip-seal",
    bore_mm=20.0,
    stroke_mm=80.0,
    piston_mass_kg=0.15,  # larger steel piston with seals (assumed)
    stiction=True,
    coulomb_n=2.5,
    breakaway_n=5.0,
    coulomb_n_per_kpa=0.010,
    breakaway_n_per_kpa=0.011,
    stribeck_velocity_mm_s=4.0,
    viscous_n_s_m=40.0,
)


#: The presets by their command-line name.
PRESETS: dict[str, RigParams] = {"airpel": AIRPEL, "lip-seal": LIP_SEAL}


def preset(name: str) -> RigParams:
    """The preset for a command-line cylinder name ('airpel' or 'lip-seal'); ValueError names the choices."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown cylinder {name!r}: choose {' or '.join(PRESETS)}") from None
