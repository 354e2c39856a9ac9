"""The one table of the self-tuner's settings across the C boundary (issue 24: one settings schema).

Each row names one number `pack_config` resolves from a `SelfTuningConfig` (its name in ``x``/``flags``), the
``pt_str_config`` member of include/pneutune.h it sets, and its C type.  Everything else is read from here:

- `STR_X` / `STR_FLAGS` (the order of pt_ffi_str_init's ``x`` and ``flags`` arrays, `pneutune.embedded._ffi`);
- ``embedded/src/pt_config_fields.h``, written by `c_header` (``embedded/tools/gen_config_fields.py``; a test
  fails when the committed file is stale): the ``X_*`` / ``FL_*`` enums and the X-macros pt_ffi.c unpacks with;
- the controller FMU's ``str_configs.h`` (`pneutune.fmu.export`, `c_member`).

`pneutune.embedded.CONFIG_TO_C` says which `SelfTuningConfig` field feeds which row (tests/embedded checks
both directions), and tests/embedded checks this table against ``pt_str_config``'s members in the header.
"""

from __future__ import annotations

from typing import NamedTuple

from pneutune.control.fine_positioning import (
    FINE_FIELDS,
    FINE_LATE_FIELDS,
    FINE_QUIET_FIELDS,
    FINE_START_FIELDS,
    FINE_WHOLE,
)


class CField(NamedTuple):
    """One packed setting: its name, the ``pt_str_config`` member it sets, its C type."""

    name: str
    member: str
    ctype: str  # "pt_real" (in x; "uint32_t" for fine positioning's whole numbers), "int" or "uint32_t" (in flags)

    @property
    def ident(self) -> str:
        """The C enum's stem: ``u_min_kpa`` -> ``U_MIN_KPA`` (X_U_MIN_KPA, FL_DELAY_SAMPLES)."""
        return self.name.upper()


#: fine_settings' track_* settings as pt_pulse_params holds them: (packed name after ``fine_``, member, C type);
#: ``track_speed_mm`` is track_speed_mm_s x sample_time_s (mm per sample, as `PulseTracker` compares it).
TRACK_C: tuple[tuple[str, str, str], ...] = (
    ("track_speed_mm", "speed_mm", "pt_real"),
    ("track_window", "window", "uint32_t"),
    ("track_lead_samples", "lead_samples", "uint32_t"),
    ("track_enter_mm", "enter_mm", "pt_real"),
    ("track_tol_mm", "tol_mm", "pt_real"),
    ("track_rest_ptp_mm", "rest_ptp_mm", "pt_real"),
    ("track_aim", "aim", "pt_real"),
    ("track_max_move_mm", "max_move_mm", "pt_real"),
    ("track_exit_mm", "exit_mm", "pt_real"),
    ("track_max_up_kpa", "max_up_kpa", "pt_real"),
)


def _x(name: str, member: str | None = None) -> CField:
    return CField(name, member or name, "pt_real")


def _fine(name: str) -> CField:
    """A FinePositioningConfig field as pt_fine_params holds it (its whole numbers uint32_t)."""
    return CField(f"fine_{name}", f"fine.{name}", "uint32_t" if name in FINE_WHOLE else "pt_real")


#: pt_ffi_str_init's x: the real settings, in order (covariance0 row-major, then issue 22's friction and fine
#: positioning).
X_FIELDS: tuple[CField, ...] = (
    _x("u_min_kpa"),
    _x("u_max_kpa"),
    _x("a1_0"),
    _x("b2_0"),
    _x("balance0_kpa"),
    _x("forgetting"),
    _x("max_trace"),  # 0 = n (PT_RLS_TRACE_N)
    _x("dead_zone_mm"),
    _x("a1_lo"),
    _x("a1_hi"),
    _x("b2_lo"),
    _x("b2_hi"),
    _x("balance_lo_kpa"),
    _x("balance_hi_kpa"),
    _x("max_condition"),
    _x("controller_radius"),
    _x("robust_band_lo"),  # (0, 0): off
    _x("robust_band_hi"),
    _x("stuck_gate_mm"),
    _x("cautious_step_mm"),
    _x("trust_travel_mm"),
    _x("preview_authority"),
    _x("preview_max_accel_mm"),
    *(_x(f"cov{i}{j}", f"covariance0[{i}][{j}]") for i in range(3) for j in range(3)),
    # issue 22: the friction compensation (pt_friction_params inside pt_str_config; per sample)
    _x("friction_c_up0_kpa", "friction.c_up0"),
    _x("friction_c_down0_kpa", "friction.c_down0"),
    _x("friction_rate", "friction.rate"),
    _x("friction_band_mm", "friction.band"),
    _x("friction_gate_mm", "friction.gate"),
    _x("friction_max_kpa", "friction.c_max"),
    _x("friction_slew_kpa", "friction.slew"),
    _x("friction_ramp_kpa", "friction.ramp"),
    _x("friction_lead", "friction.lead"),
    _x("friction_track_gain", "friction.track_gain"),
    # issue 22: fine positioning at rest (pt_fine_params inside pt_str_config; FinePositioningConfig's fields in
    # FINE_FIELDS' order; the whole numbers are uint32_t members, range-checked by pt_ffi_str_init before the cast)
    *(_fine(n) for n in FINE_FIELDS),
    # issue 22: the Coulomb level observed from the pressures (pt_observer_params inside pt_str_config)
    _x("observer_fraction", "observer.fraction"),
    _x("observer_sample_time_s", "observer.ts_s"),
    # issue 22: slow tracking by pulses (pt_pulse_params inside pt_str_config; fine_settings' track_* fields, the
    # speed per sample; the whole numbers uint32_t, range-checked by pt_ffi_str_init before the cast)
    *(CField(f"fine_{n}", f"pulse.{member}", ctype) for n, member, ctype in TRACK_C),
    # issue 22: the friction compensation's smooth reversal while tracking (pt_friction_params.reversal, per sample)
    _x("friction_reversal_mm", "friction.reversal"),
    # issue 22: fine positioning's settings added since (FINE_LATE_FIELDS; the columns before them keep their places)
    *(_fine(n) for n in FINE_LATE_FIELDS),
    # issue 22: a session's start on a seal (SelfTuningConfig.start_hold_kpa, pt_str_config.start_hold_kpa)
    _x("start_hold_kpa"),
    # issue 22: fine positioning's quiet test (FINE_QUIET_FIELDS; FineLaw._quiet, fine_quiet in pt_fine.c)
    *(_fine(n) for n in FINE_QUIET_FIELDS),
    # issue 21's start acceptance: fine positioning's entry waits for the law's own target (FINE_START_FIELDS)
    *(_fine(n) for n in FINE_START_FIELDS),
    # issue 22's squares' ringing: the law's jumps spread with a seal known (SelfTuningConfig.jump_spread_*)
    CField("jump_spread_samples", "jump_spread_samples", "uint32_t"),
    _x("jump_spread_max_mm"),
    # the cautious start's slew once a seal is known (SelfTuningConfig.cautious_seal_rate_mm_s, per sample)
    _x("cautious_seal_step_mm"),
)

#: pt_ffi_str_init's flags: the integer settings, in order.
FLAG_FIELDS: tuple[CField, ...] = (
    CField("directional", "directional", "int"),
    CField("project", "project", "int"),
    CField("nyquist_zero", "nyquist_zero", "int"),
    CField("anti_windup", "anti_windup", "int"),
    CField("delay_samples", "delay_samples", "uint32_t"),
    CField("integral", "integral", "int"),
    CField("setpoint_filter", "setpoint_filter", "int"),
    CField("preview", "preview", "int"),
    CField("friction", "friction.on", "int"),
    CField("fine_positioning", "fine.on", "int"),  # issue 22
    CField("handback_ends_caution", "handback_ends_caution", "int"),  # issue 22: seal_caution
    CField("friction_observer", "observer.on", "int"),  # issue 22: pt_observer.c
    CField("track_slow", "pulse.on", "int"),  # issue 22: slow tracking by pulses (with fine_positioning)
    CField("cautious_seal_hold", "cautious_seal_hold", "int"),  # no estimator update while a seal's caution slews
)

#: The names of x and flags, in order (what `pack_config` fills and pt_ffi_str_init reads).
STR_X: tuple[str, ...] = tuple(f.name for f in X_FIELDS)
STR_FLAGS: tuple[str, ...] = tuple(f.name for f in FLAG_FIELDS)

#: pt_str_config's members set apart from x and flags (pt_ffi_str_init's am/ao arguments).
POLY_MEMBERS = ("am", "n_am", "ao", "n_ao")

HEADER_PATH = "src/pt_config_fields.h"  # under embedded/


def c_member(name: str) -> str:
    """The ``pt_str_config`` member a packed name sets (``friction_rate`` -> ``friction.rate``)."""
    for f in X_FIELDS + FLAG_FIELDS:
        if f.name == name:
            return f.member
    raise KeyError(f"{name!r} is not a packed self-tuner setting (pneutune.embedded.config_fields)")


def _macro(name: str, rows: list[str]) -> list[str]:
    return [f"#define {name}(F) \\"] + [f"    {r} \\" for r in rows[:-1]] + [f"    {rows[-1]}"]


def c_header() -> str:
    """The text of embedded/src/pt_config_fields.h: the enums and X-macros of this table."""
    x_rows = [f'F({f.ident}, {f.member}, {f.ctype}, "{f.name}")' for f in X_FIELDS]
    fl_rows = [f'F({f.ident}, {f.member}, {f.ctype}, "{f.name}")' for f in FLAG_FIELDS]
    x_enum = ", ".join(f"X_{f.ident}" for f in X_FIELDS)
    fl_enum = ", ".join(f"FL_{f.ident}" for f in FLAG_FIELDS)
    lines = [
        "/* pt_config_fields.h -- written by embedded/tools/gen_config_fields.py from pneutune.embedded.config_fields",
        "   (the one table of the self-tuner's settings across the C boundary). Do not edit: change the table and",
        "   run the tool; tests/embedded fails while this file is stale.",
        "   x[] and flags[] of pt_ffi_str_init, in order: F(ID, member, type, name) per entry, member of",
        "   pt_str_config, type its C type (x: pt_real, or uint32_t for fine positioning's whole numbers), name the",
        "   binding's and the vectors' column. */",
        "#ifndef PT_CONFIG_FIELDS_H",
        "#define PT_CONFIG_FIELDS_H",
        "",
        *_macro("PT_CONFIG_X_FIELDS", x_rows),
        "",
        *_macro("PT_CONFIG_FLAG_FIELDS", fl_rows),
        "",
        f"enum {{ {x_enum}, X_N }};",
        f"enum {{ {fl_enum}, FL_N }};",
        "",
        "#endif /* PT_CONFIG_FIELDS_H */",
        "",
    ]
    return "\n".join(_wrap(line) for line in lines)


def _wrap(line: str, width: int = 118) -> str:
    """An enum line folded at commas (the C style's width)."""
    if len(line) <= width or not line.startswith("enum"):
        return line
    out, cur = [], ""
    for part in line.split(", "):
        if cur and len(cur) + len(part) + 2 > width:
            out.append(cur + ",")
            cur = "    " + part
        else:
            cur = f"{cur}, {part}" if cur else part
    out.append(cur)
    return "\n".join(out)
