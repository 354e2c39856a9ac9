"""The FMUs' variables: one table per FMU, from which modelDescription.xml and the C header model_vars.h
are both written (so the value references, start values and causalities cannot drift apart).

Plant: the `RigParams` fields as parameters (their units and their `#:` documentation), the initial
position and Peq of `Rig.reset`, the noise seed; inputs u1_volts, u2_volts; outputs the sensor
readings and the truth. Controller: the self-tuner (`paper` selects SelfTuningController.paper()),
inputs reference_mm and position_mm, outputs u', the valve volts and the estimates.
"""

from __future__ import annotations

import dataclasses
import inspect
import re
from dataclasses import dataclass

from pneutune.rig.params import NON_NEGATIVE_FIELDS, POSITIVE_FIELDS

#: Units used by the FMUs: name -> SI base-unit exponents, factor and offset (FMI <BaseUnit>:
#: value_SI = factor * value + offset). A gauge pressure is ``kPa_gauge`` (offset: the standard
#: atmosphere, 101.325 kPa, the twin's PT_RIG_P_ATM_KPA_ABS); a pressure difference is plain ``kPa``.
UNITS: dict[str, dict[str, float]] = {
    "s": {"s": 1},
    "mm": {"m": 1, "factor": 1e-3},
    "mm/s": {"m": 1, "s": -1, "factor": 1e-3},
    "mm/s2": {"m": 1, "s": -2, "factor": 1e-3},
    "kPa": {"kg": 1, "m": -1, "s": -2, "factor": 1e3},
    "kPa_gauge": {"kg": 1, "m": -1, "s": -2, "factor": 1e3, "offset": 101325.0},
    "kg": {"kg": 1},
    "K": {"K": 1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N/kPa": {"m": 2, "factor": 1e-3},
    "N.s/m": {"kg": 1, "s": -1},
    "V": {"kg": 1, "m": 2, "s": -3, "A": -1},
    "cm3": {"m": 3, "factor": 1e-6},
    "dm3/(s.bar)": {"kg": -1, "m": 4, "s": 1, "factor": 1e-8},
}

#: The FMU's name of a RigParams field where the field's own name breaks the FMUs' one naming rule
#: (a unit suffix on every dimensioned name, as the controller's ``sample_time_s``).
FMU_NAMES = {"sample_time": "sample_time_s"}

#: The range of each RigParams field as the C twin's pt_rig_params_init checks it (embedded/src/pt_rig.c):
#: (min, max, min exclusive, max exclusive); None: unbounded on that side. Declared as FMI min/max and
#: checked by the FMU's setters, so a bad value is refused by name.
_POS = (0.0, None, True, False)
_NONNEG = (0.0, None, False, False)
FIELD_RANGES: dict[str, tuple[float | None, float | None, bool, bool]] = {
    **{k: _POS for k in POSITIVE_FIELDS},
    **{k: _NONNEG for k in NON_NEGATIVE_FIELDS},
    "substeps": (1, 1_000_000, False, False),
    "critical_ratio": (0.0, 1.0, True, True),
    "polytropic_n": (1.0, 1.4, False, False),
    "adc_bits": (1, 32, False, False),
}

#: The unit of each RigParams field (None: dimensionless or a count).
FIELD_UNITS = {
    "bore_mm": "mm",
    "stroke_mm": "mm",
    "sample_time": "s",
    "substeps": None,
    "mass_kg": "kg",
    "piston_mass_kg": "kg",
    "supply_kpa": "kPa_gauge",
    "temperature_k": "K",
    "polytropic_n": None,
    "dead_volume_cap_cm3": "cm3",
    "dead_volume_rod_cm3": "cm3",
    "regulator_lag_s": "s",
    "sonic_conductance_dm3_s_bar": "dm3/(s.bar)",
    "critical_ratio": None,
    "opening_band_kpa": "kPa",
    "stiction": None,
    "coulomb_n": "N",
    "breakaway_n": "N",
    "coulomb_n_per_kpa": "N/kPa",
    "breakaway_n_per_kpa": "N/kPa",
    "stribeck_velocity_mm_s": "mm/s",
    "viscous_n_s_m": "N.s/m",
    "smooth_velocity_mm_s": "mm/s",
    "position_noise_mm": "mm",
    "pressure_noise_kpa": "kPa",
    "force_noise_n": "N",
    "adc_bits": None,
    "adc_range_v": "V",
}


@dataclass(frozen=True)
class Var:
    """One FMU variable. ``type`` is "Real", "Integer" or "Boolean" (FMI 2 names; Float64, Int32, Boolean in 3)."""

    name: str
    type: str
    causality: str  #: independent, parameter, calculatedParameter, input, output
    variability: str  #: fixed, tunable, discrete, continuous
    description: str
    unit: str | None = None
    start: float | int | bool | None = None
    min: float | int | None = None  #: lowest accepted value (FMI min), None: none
    max: float | int | None = None  #: highest accepted value (FMI max), None: none
    min_open: bool = False  #: the minimum itself is refused (x > min); FMI's min is inclusive, the setter checks
    max_open: bool = False  #: the maximum itself is refused (x < max)

    @property
    def c_name(self) -> str:
        """The index macro in model_vars.h: R_/I_/B_ + the name in capitals."""
        return {"Real": "R_", "Integer": "I_", "Boolean": "B_"}[self.type] + self.name.upper()


def field_docs(cls) -> dict[str, str]:
    """The `#:` comment of each dataclass field, from the source (the one place they are written)."""
    docs = {}
    for line in inspect.getsource(cls).splitlines():
        m = re.match(r"\s+(\w+): [\w |]+(?: = [^#]*)?#: (.*)$", line)
        if m:
            docs[m.group(1)] = m.group(2).strip()
    return docs


def _ordered(variables: list[Var]) -> list[Var]:
    """Reals first (time at 0), then integers, then booleans: the value-reference order."""
    order = {"Real": 0, "Integer": 1, "Boolean": 2}
    return sorted(variables, key=lambda v: order[v.type])  # stable: table order within a type


def plant_variables(params, p_eq_kpa: float, balance_volts: tuple[float, float]) -> list[Var]:
    """The plant FMU's variables for a RigParams preset (start values = the preset's)."""
    out = [Var("time", "Real", "independent", "continuous", "simulation time", "s")]
    out += _rig_parameters(params) + _plant_setup(params, p_eq_kpa, balance_volts) + list(_PLANT_OUTPUTS)
    return _ordered(out)


def _rig_parameters(params) -> list[Var]:
    """One parameter per RigParams field of `params` (its documentation, unit, range and value)."""
    from pneutune.rig import RigParams

    docs = field_docs(RigParams)
    out = []
    typ = {bool: "Boolean", int: "Integer", float: "Real"}
    for f in dataclasses.fields(params):
        if f.name == "name":
            continue
        value = getattr(params, f.name)
        t = typ[type(value)] if f.name not in ("substeps", "adc_bits") else "Integer"
        if t == "Real":
            value = float(value)
        lo, hi, lo_open, hi_open = FIELD_RANGES.get(f.name, (None, None, False, False))
        out.append(
            Var(
                FMU_NAMES.get(f.name, f.name),
                t,
                "parameter",
                "fixed",
                f"RigParams.{f.name}: {docs[f.name]}",
                FIELD_UNITS[f.name],
                value,
                lo,
                hi,
                lo_open,
                hi_open,
            )
        )
    return out


def _plant_setup(params, p_eq_kpa: float, balance_volts: tuple[float, float]) -> list[Var]:
    """The plant's start (position, Peq, noise) and its inputs (the regulator volts, at the balance)."""
    return [
        Var(
            "initial_position_mm",
            "Real",
            "parameter",
            "fixed",
            "position at rest at the start (mm), as Rig.reset",
            "mm",
            float(params.mid_stroke_mm),
        ),
        Var(
            "p_eq_kpa",
            "Real",
            "parameter",
            "fixed",
            "Peq (kPa gauge) of the balance set-points the regulators start settled at (Rig.reset; "
            "ValveMap.for_rig(params, choked=False) of the preset)",
            "kPa_gauge",
            float(p_eq_kpa),
            0.0,
        ),
        Var(
            "noise_seed",
            "Integer",
            "parameter",
            "fixed",
            "seed of the sensor noise (splitmix64 + Box-Muller in the FMU, not numpy's stream), 0..2^31-1",
            None,
            0,
            0,
            2**31 - 1,
        ),
        Var(
            "noise",
            "Boolean",
            "parameter",
            "fixed",
            "true: the sensor noise of the three noise parameters; false: none (as `pneutune simulate --noise off`, "
            "for a run compared bit for bit)",
            None,
            True,
        ),
        Var(
            "balance_kpa",
            "Real",
            "calculatedParameter",
            "fixed",
            "static balance u' = M g / A1 (kPa), the twin's exact equilibrium",
            "kPa",
        ),
        Var(
            "u1_volts",
            "Real",
            "input",
            "continuous",
            "cap-side regulator command (V), VY1100 1-5 V <-> 0-880 kPa, held over the step; 0-10 V accepted "
            "(outside it the step is discarded)",
            "V",
            float(balance_volts[0]),
            0.0,
            10.0,
        ),
        Var(
            "u2_volts",
            "Real",
            "input",
            "continuous",
            "rod-side regulator command (V), as u1_volts",
            "V",
            float(balance_volts[1]),
            0.0,
            10.0,
        ),
    ]


#: The plant's outputs: the sensor readings and the truth.
_PLANT_OUTPUTS = (
    Var("position_mm", "Real", "output", "discrete", "LVDT reading (mm): truth + noise, 16-bit ADC", "mm"),
    Var("p1_kpa", "Real", "output", "discrete", "cap-side pressure reading (kPa gauge)", "kPa_gauge"),
    Var("p2_kpa", "Real", "output", "discrete", "rod-side pressure reading (kPa gauge)", "kPa_gauge"),
    Var("force_n", "Real", "output", "discrete", "force-cell reading (N): load mass x (g + a)", "N"),
    Var("true_position_mm", "Real", "output", "continuous", "true piston position (mm), 0 at the bottom stop", "mm"),
    Var("true_velocity_mm_s", "Real", "output", "continuous", "true velocity (mm/s), + up", "mm/s"),
    Var("true_acceleration_mm_s2", "Real", "output", "continuous", "true acceleration (mm/s2), + up", "mm/s2"),
    Var(
        "true_friction_n",
        "Real",
        "output",
        "continuous",
        "friction (N) opposing + motion; while stuck, what holds the load",
        "N",
    ),
    Var("pneumatic_force_n", "Real", "output", "continuous", "p1g A1 - p2g A2 (N), + up", "N"),
    Var("rod_force_n", "Real", "output", "continuous", "true rod-load force (N) = load mass x (g + a)", "N"),
    Var("true_p1_kpa", "Real", "output", "continuous", "true cap-side pressure (kPa gauge)", "kPa_gauge"),
    Var("true_p2_kpa", "Real", "output", "continuous", "true rod-side pressure (kPa gauge)", "kPa_gauge"),
    Var(
        "p1_pilot_kpa",
        "Real",
        "output",
        "continuous",
        "cap-side regulator's lagged set-point (kPa gauge)",
        "kPa_gauge",
    ),
    Var(
        "p2_pilot_kpa",
        "Real",
        "output",
        "continuous",
        "rod-side regulator's lagged set-point (kPa gauge)",
        "kPa_gauge",
    ),
    Var("held", "Boolean", "output", "discrete", "stuck by stiction or resting on an end stop (velocity 0)"),
)


def controller_variables(params) -> list[Var]:
    """The controller FMU's variables (the self-tuner resolved for `params`' sample time; the valve map's numbers
    are calculated parameters the FMU computes)."""
    inputs = _controller_inputs(float(params.mid_stroke_mm))
    return _ordered(
        _controller_parameters()
        + inputs
        + list(_CONTROLLER_OUTPUTS)
        + [_fine_positioning(), _friction_observer()]
        + list(_TRACK_SLOW)
        + [_SEAL]
    )


#: Issue 22: slow tracking by pulses (fine_settings.track_slow; embedded/src/pt_pulse.c), last: its switch, how far
#: ahead its input is and the input, the reference that far ahead, which the FMU keeps for the samples to come (a
#: ring: the tracker reads the whole preview, element i the reference i + 1 samples ahead).
_TRACK_SLOW = (
    Var(
        "track_slow",
        "Boolean",
        "parameter",
        "fixed",
        "true: slow tracking by pulses (SelfTuningConfig.fine_settings.track_slow: a slow reference tracked by a "
        "staircase of learnt breakaway pulses) with fine_positioning; the master sets reference_lead_mm each step; "
        "false (the default): off; ignored with paper = true or fine_positioning = false",
        None,
        False,
    ),
    Var(
        "lead_samples",
        "Integer",
        "calculatedParameter",
        "fixed",
        "how far ahead reference_lead_mm is (samples): max(2 + delay, fine_settings.track_lead_samples) with "
        "track_slow, fine positioning and the preview (use_preview), else 0 (then reference_lead_mm is ignored)",
    ),
    Var(
        "reference_lead_mm",
        "Real",
        "input",
        "discrete",
        "the reference lead_samples samples ahead (mm), used when lead_samples > 0 (slow tracking by pulses: the "
        "FMU keeps the last lead_samples of them, its preview; none until it has them)",
        "mm",
        0.0,
    ),
)


#: Issue 22: the sealed cylinder's configuration (``self-tuning-seal``, `SelfTuningController.for_seal`), last (the
#: value references of the others unchanged).
_SEAL = Var(
    "seal",
    "Boolean",
    "parameter",
    "fixed",
    "true: the sealed cylinder's self-tuner SelfTuningController.for_seal() (SEAL_SETTINGS: fine positioning, slow "
    "tracking by pulses whatever track_slow, the friction observer; the master sets p1_kpa, p2_kpa and "
    "reference_lead_mm each step); false (the default): the product default; ignored with paper = true",
    None,
    False,
)


def _fine_positioning() -> Var:
    """Issue 22: the Boolean parameter fine_positioning, last (the value references of the others unchanged); its
    start the product default's (true); the paper's configuration ignores it."""
    from pneutune.control.self_tuning_config import SelfTuningConfig

    return Var(
        "fine_positioning",
        "Boolean",
        "parameter",
        "fixed",
        "true (the default): fine positioning at rest (breakaway pulses learnt on line, "
        "SelfTuningConfig.fine_positioning) in the default self-tuner; false: off (the previous default); "
        "ignored with paper = true (the paper's algorithm has none)",
        None,
        bool(SelfTuningConfig.fine_positioning),
    )


def _friction_observer() -> Var:
    """Issue 22: the Boolean parameter friction_observer, after fine_positioning (the value references of the
    others unchanged); start true, as `SelfTuningConfig()` resolves it from no knowledge."""
    from pneutune.control.self_tuning_config import SelfTuningConfig

    return Var(
        "friction_observer",
        "Boolean",
        "parameter",
        "fixed",
        "true: the seal's Coulomb level fitted on line from the inputs p1_kpa, p2_kpa and position_mm and fed "
        "forward while the reference tracks (SelfTuningConfig.friction_observer, pt_observer.c; the default's, "
        "with its tracking settings, as the exported configuration resolves it: off when exported with a prior, "
        "and with paper = true); false: off",
        None,
        bool(SelfTuningConfig().friction_observer),
    )


def _controller_parameters() -> list[Var]:
    """The controller's time, parameters and calculated parameters."""
    return [
        Var("time", "Real", "independent", "continuous", "simulation time", "s"),
        Var(
            "paper",
            "Boolean",
            "parameter",
            "fixed",
            "false: the product default SelfTuningController(); true: SelfTuningController.paper() as published",
            None,
            False,
        ),
        Var(
            "use_preview",
            "Boolean",
            "parameter",
            "fixed",
            "true: the preview of the configuration (the master sets reference_ahead_mm each step); false: none",
            None,
            True,
        ),
        Var(
            "sample_time_s",
            "Real",
            "calculatedParameter",
            "fixed",
            "the sample time the design was resolved for (s): the controller samples at start + k sample_time_s "
            "whatever the communication step (several samples inside a longer step, inputs held)",
            "s",
        ),
        Var("p_eq_kpa", "Real", "calculatedParameter", "fixed", "valve map Peq (kPa gauge), eqs. (1)-(2)", "kPa_gauge"),
        Var("rod_gain", "Real", "calculatedParameter", "fixed", "rod-side set-point gain (A1/A2), eq. (2)"),
        Var("u_min_kpa", "Real", "calculatedParameter", "fixed", "lowest deliverable u' (kPa)", "kPa"),
        Var("u_max_kpa", "Real", "calculatedParameter", "fixed", "highest deliverable u' (kPa)", "kPa"),
        Var(
            "preview_samples",
            "Integer",
            "calculatedParameter",
            "fixed",
            "how far ahead reference_ahead_mm is (samples): 2 + delay with the preview, 0 without it or with "
            "use_preview false (then reference_ahead_mm is ignored)",
        ),
    ]


def _controller_inputs(y0: float) -> list[Var]:
    """The controller's inputs, starting at rest at `y0` (mm) with vented chambers."""
    return [
        Var("reference_mm", "Real", "input", "discrete", "reference position r (mm), sampled at each step", "mm", y0),
        Var("position_mm", "Real", "input", "discrete", "measured position y (mm), sampled at each step", "mm", y0),
        Var(
            "reference_ahead_mm",
            "Real",
            "input",
            "discrete",
            "the reference preview_samples samples ahead (mm), used when preview_samples > 0 (issue 21's preview)",
            "mm",
            y0,
        ),
        Var(
            "p1_kpa",
            "Real",
            "input",
            "discrete",
            "cap-side chamber pressure (kPa gauge): at the first step, the bumpless start's balance p1 - p2/1.1",
            "kPa_gauge",
            0.0,
        ),
        Var(
            "p2_kpa",
            "Real",
            "input",
            "discrete",
            "rod-side chamber pressure (kPa gauge), as p1_kpa (both below 10 kPa: vented, no information)",
            "kPa_gauge",
            0.0,
        ),
    ]


#: The controller's outputs.
_CONTROLLER_OUTPUTS = (
    Var(
        "u_prime_kpa",
        "Real",
        "output",
        "discrete",
        "differential command u' (kPa), balance included (eq. 3), clipped to the valve span",
        "kPa",
    ),
    Var("u1_volts", "Real", "output", "discrete", "cap-side regulator command (V), eq. (1)", "V"),
    Var("u2_volts", "Real", "output", "discrete", "rod-side regulator command (V), eq. (2)", "V"),
    Var("a1", "Real", "output", "discrete", "estimated a1 of eq. (7) (dimensionless)"),
    Var("b2", "Real", "output", "discrete", "estimated b2 of eq. (7) (mm per kPa per sample^2)"),
    Var("balance_kpa", "Real", "output", "discrete", "balance Bp in use (kPa), eq. (12)", "kPa"),
    Var("accepted_designs", "Integer", "output", "discrete", "redesigns applied since the start"),
    Var("rejected_designs", "Integer", "output", "discrete", "redesigns refused by the guards since the start"),
    Var("design_ok", "Boolean", "output", "discrete", "the last design attempt was accepted"),
)


def value_references(variables: list[Var]) -> dict[str, int]:
    """name -> value reference: the index over all variables (unique across types, as FMI 3 asks)."""
    return {v.name: i for i, v in enumerate(variables)}
